"""Seeded fuzzing of scenario files: a few hundred mutations of the shipped files (values of the
wrong type, out of range or huge, keys dropped, misspelt or duplicated, tables nested, text cut
or garbled). Every file is either rejected with a ParameterError naming where the problem is,
or passes ``check``; a sample of those that pass runs a very short integration. Nothing else
may escape."""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path

import numpy as np
import tomli_w

from fleetform import api
from fleetform.errors import ParameterError
from fleetform.scenarios import files, registry

SHIPPED = sorted((Path(files.__file__).parent / "files").glob("*.toml"))
N_FILES = 300
N_RUNS = 6
SOURCE = "<fuzz>"

# where a message says the problem is: a TOML position, a dotted field (agents[uav1].shape, …),
# an agent, or the file as a whole ("invalid TOML" at its end)
LOCATION = re.compile(
    r"^(line \d+, column \d+|end of document|agent '[^']*'|[A-Za-z_][\w]*(\[[^\]]*\])?(\.[\w*]+(\[[^\]]*\])?)*)$"
)

ODD_VALUES = [
    0, -1, 1e308, -1e308, 1e-308, math.inf, -math.inf, math.nan, 2**63 - 1, "text", "", True,
    [], [1.0], [1.0, 2.0, 3.0, 4.0], [[1.0]], {}, {"kind": "nope"}, {"kind": "line"}, 0.5, 10**6,
]  # fmt: skip


def _paths(node, here=()):
    """Every (path, value) of a parsed TOML document."""
    out = [(here, node)]
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, (*here, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, (*here, i))
    return out


def _get_parent(doc, path):
    node = doc
    for k in path[:-1]:
        node = node[k]
    return node


def _mutate_tree(doc: dict, rng: np.random.Generator) -> dict:
    doc = copy.deepcopy(doc)
    for _ in range(int(rng.integers(1, 4))):
        paths = [p for p, _ in _paths(doc) if p]
        path = paths[int(rng.integers(len(paths)))]
        parent, key = _get_parent(doc, path), path[-1]
        op = int(rng.integers(6))
        if op == 0:  # an odd value
            parent[key] = copy.deepcopy(ODD_VALUES[int(rng.integers(len(ODD_VALUES)))])
        elif op == 1 and isinstance(parent, dict):  # drop the key
            del parent[key]
        elif op == 2 and isinstance(parent, dict):  # misspell it
            parent[str(key)[:-1] + "x"] = parent.pop(key)
        elif op == 3:  # scale a number
            v = parent[key]
            if isinstance(v, int | float) and not isinstance(v, bool):
                parent[key] = v * float(rng.choice([-1.0, 0.0, 1e-9, 1e9, 1e300]))
        elif op == 4:  # nest it
            parent[key] = {"x": parent[key]} if rng.random() < 0.5 else [parent[key]]
        elif op == 5 and isinstance(parent, list) and parent:  # duplicate an element (an agent, …)
            parent.append(copy.deepcopy(parent[int(rng.integers(len(parent)))]))
    return doc


def _mutate_text(text: str, rng: np.random.Generator) -> str:
    op = int(rng.integers(3))
    k = int(rng.integers(len(text)))
    if op == 0:
        return text[:k]
    if op == 1:
        junk = "".join(rng.choice(list("[]{}=\"'.,# \n\\0aZ9-+"), size=int(rng.integers(1, 6))))
        return text[:k] + junk + text[k:]
    lines = text.splitlines(keepends=True)
    i = int(rng.integers(len(lines)))
    return "".join(lines[: i + 1] + lines[i:])  # a line twice (duplicate keys)


def _corpus() -> list[str]:
    rng = np.random.default_rng(2026)
    import tomllib

    docs = [(p, p.read_text(encoding="utf-8")) for p in SHIPPED]
    out = []
    for k in range(N_FILES):
        path, text = docs[k % len(docs)]
        if k % 4 == 3:
            out.append(_mutate_text(text, rng))
            continue
        doc = _mutate_tree(tomllib.loads(text), rng)
        try:
            out.append(tomli_w.dumps(doc))
        except (TypeError, ValueError):  # e.g. a mixed array tomli_w refuses: mutate the text instead
            out.append(_mutate_text(text, rng))
    return out


def _assert_names_a_place(exc: ParameterError, text: str) -> None:
    msg = str(exc)
    assert "\n" not in msg and "Traceback" not in msg, msg
    assert msg.startswith(f"{SOURCE}: "), msg
    head = msg.removeprefix(f"{SOURCE}: ").split(": ")[0]
    assert LOCATION.match(head), f"no field named in {msg!r}"


def test_mutated_files_are_rejected_with_a_field_or_pass_check():
    corpus = _corpus()
    assert len(corpus) == N_FILES and len(set(corpus)) > 0.8 * N_FILES
    rejected_at_load = rejected_at_check = passed = ran = 0
    for text in corpus:
        try:
            sc = files.loads(text, SOURCE)
        except ParameterError as exc:
            _assert_names_a_place(exc, text)
            rejected_at_load += 1
            continue
        try:
            api.check(sc)
        except ParameterError as exc:
            msg = str(exc)
            assert "\n" not in msg and LOCATION.match(msg.split(": ")[0]), msg
            rejected_at_check += 1
            continue
        passed += 1
        if ran < N_RUNS:
            dt = sc.integration.dt
            duration = max(dt, min(0.05, 20 * dt))
            if getattr(sc, "sensing", None) is not None:  # a measured run must outlast its camera's delay
                duration = max(duration, sc.sensing.localization.worst_delay_s + 0.1)
            short = registry.override(sc, [f"integration.duration={duration}"])
            result = api.run(short)  # a fault is a diagnosis, not an exception
            assert result.t.shape[0] >= 1
            assert result.fault is None or result.fault["what"]
            ran += 1
    # the fuzzing exercised every outcome
    assert rejected_at_load > 50 and rejected_at_check >= 1 and passed > 20 and ran == N_RUNS, (
        rejected_at_load, rejected_at_check, passed, ran,
    )  # fmt: skip
