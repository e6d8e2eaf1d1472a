"""The shipped scenarios by name: the one list that the command line (``scenarios``, ``run``,
``check``, ``demo``) reads.

:data:`SCENARIOS` maps a name to ``(builder, description)``: ``builder()`` returns a fresh, frozen
:class:`~fleetform.sim.model.Scenario` and ``description`` is one line for listings. The command
line looks names up here at call time, so tests (and plugins) may replace entries.

:func:`override` applies ``KEY=VALUE`` assignments (the ``--set`` option) to a scenario's nested
frozen dataclasses with :func:`dataclasses.replace`, e.g. ``integration.duration=2.0``,
``agents.uav1.params.mass=1.2`` (an agent by name or index; ``agents.*.…`` sets every agent) or
``agents.0.initial.rho=(0.1, 0, 0)``.
"""

from __future__ import annotations

import ast
import dataclasses
import difflib
import functools
import json
import re
from collections.abc import Callable, Sequence

import numpy as np

from ..sim.model import InitialState, Scenario
from ..vehicles.params import ParameterError
from .robust import robust_inverted, robust_mass_error, robust_swap, robust_wind
from .thesis import thesis_line5, thesis_pair, thesis_single
from .unicycle import thesis_34

__all__ = ["SCENARIOS", "describe", "get", "names", "override"]

#: name → (builder returning a Scenario, one-line description)
SCENARIOS: dict[str, tuple[Callable[[], Scenario], str]] = {
    "thesis-4.3-single": (
        thesis_single,
        "one quadrotor from (4.83) tracking the circular formation path (4.87), gains (4.84), 20 s",
    ),
}


def _fleet(name: str, builder: Callable[[], Scenario], text: str) -> None:
    SCENARIOS[name] = (builder, text)


for _law, _sfx in (("thesis", ""), ("consensus", "-consensus")):
    for _k in (0, 1, 5):
        if _k == 0 and _law == "consensus":
            continue
        _fleet(
            f"thesis-4.3-pair-k{_k}{_sfx}",
            lambda k=_k, law=_law: thesis_pair(k, law=law),
            f"two quadrotors (4.83) on (4.87), gains (4.84), {_law} coupling k̃ = {_k} (Figs 4.3–4.5), 30 s",
        )
    if _law == "thesis":
        _fleet(
            "thesis-4.3-line5-uncoupled",
            lambda: thesis_line5(None),
            "five quadrotors on a diagonal line moving +x, uav5 blown off, no coupling (Fig 4.6a), 40 s",
        )
    for _g in ("path", "complete"):
        _fleet(
            f"thesis-4.3-line5-{_g}{_sfx}",
            lambda g=_g, law=_law: thesis_line5(g, law=law),
            f"five quadrotors on a diagonal line, uav5 blown off, {_law} coupling on the {_g} graph, k̃ = 1 (Fig 4.6b), 40 s",
        )
    _fleet(
        f"thesis-4.3-line5-constant{_sfx}",
        lambda law=_law: thesis_line5("path", law=law, constant=True),
        f"five quadrotors on a diagonal line, uav5 blown off and pushed by 0.3 N, {_law} coupling on the path, k̃ = 1 (Fig 4.7), 40 s",
    )


# Appendix A in simulation: sensing, observer, rotor saturation, identification
from .appendix_a import SCENARIOS as _APPENDIX_A  # noqa: E402

SCENARIOS.update(_APPENDIX_A)

# Section 3.4 (unicycles): the builders return a fleetform.unicycle.model.UnicycleScenario
SCENARIOS["thesis-3.4-unicycles"] = (
    lambda: thesis_34(coupled=True),
    "two unicycles from (3.88) on the circle (3.86), shape (3.87), gains (3.89), consensus coupling k̃ = 5 (Fig 3.2), 15 s",
)
SCENARIOS["thesis-3.4-unicycles-uncoupled"] = (
    lambda: thesis_34(coupled=False),
    "two unicycles from (3.88) on the circle (3.86), shape (3.87), gains (3.89), no coupling (Fig 3.2), 15 s",
)

# issue 13 (docs/robust.md): integral action, plant mass error, attitude-aware thrust
SCENARIOS["robust-wind"] = (
    robust_wind,
    "one quadrotor on a line, a 0.6 N inertial push from t = 5 s, integral action, 90 s",
)
SCENARIOS["robust-mass-error"] = (
    robust_mass_error,
    "one quadrotor on a line whose controller believes 20 % less mass than the plant, integral action, 60 s",
)
SCENARIOS["robust-swap"] = (
    robust_swap,
    "four quadrotors swap places through the formation centre, CBF safety filter on û (downwash regions), 20 s",
)
SCENARIOS["robust-inverted"] = (
    robust_inverted,
    "200 quadrotors started upside down (seeded), attitude-aware thrust f = ‖h‖ max(0, α)², 120 s",
)


def names() -> list[str]:
    """Names of the shipped scenarios, in registry order."""
    return list(SCENARIOS)


def _entry(name: str) -> tuple[Callable[[], Scenario], str]:
    try:
        return SCENARIOS[name]
    except (KeyError, TypeError):
        close = difflib.get_close_matches(str(name), list(SCENARIOS), n=1, cutoff=0.6)
        if close:
            raise ParameterError(
                f"scenario: unknown name {name!r}; did you mean '{close[0]}'? ('fleetform scenarios' lists them all)"
            ) from None
        known = ", ".join(SCENARIOS) or "(none)"
        raise ParameterError(f"scenario: unknown name {name!r}; known: {known}") from None


def describe(name: str) -> str:
    """The one-line description of a shipped scenario (ParameterError if the name is unknown)."""
    return _entry(name)[1]


def get(name: str) -> Scenario:
    """Build the shipped scenario ``name`` (a quadrotor :class:`Scenario` or a
    :class:`~fleetform.unicycle.model.UnicycleScenario`); ParameterError naming the known ones if
    it is unknown."""
    from ..unicycle.model import UnicycleScenario

    builder, _ = _entry(name)
    scenario = builder()
    if not isinstance(scenario, Scenario | UnicycleScenario):
        raise TypeError(f"scenario {name!r}: builder returned {type(scenario).__name__}, not a scenario")
    return scenario


# --- KEY=VALUE overrides ------------------------------------------------------------------------

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


def override(scenario: Scenario, assignments: Sequence[str]) -> Scenario:
    """``scenario`` with each ``"dotted.key=value"`` of ``assignments`` applied in order.

    The value is parsed to the type of the field it replaces (bool, int, float, str, a tuple or an
    array as a Python literal such as ``(1, 0, 0)``); the new objects are built with
    :func:`dataclasses.replace`, so their own validation runs. Raises ParameterError naming the key
    for a malformed assignment, an unknown key, a value of the wrong type or an invalid value.
    Checks that need the whole scenario (``integration.dt`` > 0, thrust margins, …) are left to
    :func:`fleetform.sim.run.check`, which names the same dotted key.

    An initial attitude is ``rpy`` or ``R``, not both (as in a file): setting ``initial.rpy``
    clears the agent's ``R``, setting ``initial.R`` (a matrix) resets its ``rpy`` to zero."""
    for item in assignments:
        key, sep, raw = str(item).partition("=")
        key = key.strip()
        if not sep or not key:
            raise ParameterError(f"--set: expected KEY=VALUE, got {item!r}")
        parts = key.split(".")
        if any(not p for p in parts):
            raise ParameterError(f"--set {key}: empty component in the key")
        scenario = _assign(scenario, parts, 0, raw.strip(), key)
    return scenario


def set_field(obj, name: str, raw: str, key: str):
    """``obj`` (a dataclass, e.g. one agent's InitialState) with its field ``name`` set from the
    text ``raw``, parsed and validated as :func:`override` does for the assignment ``key=raw``
    (errors name ``key``). Cheaper than :func:`override` where the caller already holds the group."""
    return _assign(obj, [name], 0, raw, key)


def _assign(obj, parts: list[str], depth: int, raw: str, key: str):
    head = parts[depth]
    here = ".".join(parts[:depth]) or "scenario"
    last = depth == len(parts) - 1
    if isinstance(obj, tuple) and obj and all(dataclasses.is_dataclass(x) for x in obj):
        if last:
            raise ParameterError(f"--set {key}: '{here}' is a list of groups; name an element and a field")
        if head == "*":
            return tuple(_assign(x, parts, depth + 1, raw, key) for x in obj)
        idx = _element(obj, head, here, key)
        items = list(obj)
        items[idx] = _assign(obj[idx], parts, depth + 1, raw, key)
        return tuple(items)
    if not (dataclasses.is_dataclass(obj) and not isinstance(obj, type)):
        what = "not set" if obj is None else f"a {type(obj).__name__}, not a group"
        raise ParameterError(f"--set {key}: unknown key: '{here}' is {what}")
    fields = {f.name: f for f in dataclasses.fields(obj) if f.init}
    if head not in fields:
        raise ParameterError(f"--set {key}: unknown key '{head}' in '{here}'; known: {', '.join(fields)}")
    current = getattr(obj, head)
    if last and _declared_float(fields[head]) and isinstance(current, int) and not isinstance(current, bool):
        current = float(current)  # a float field that a file (or a builder) wrote as ``k = 1`` takes 0.5
    group = _group_type(type(obj), head) if last and current is None else None
    if last and current is None and (group is not None or raw.lstrip().startswith("{")):
        new = _new_group(group, head, _literal(raw, key), key)  # an optional group not set yet
    else:
        new = _assign(current, parts, depth + 1, raw, key) if not last else _parse(current, raw, key)
    changes = {head: new}
    if last and isinstance(obj, InitialState):  # the file's rule: rpy or R, not both
        if head == "rpy":
            changes["R"] = None  # the attitude is now the rpy given (R would override it)
        elif head == "R" and new is not None:
            changes["rpy"] = (0.0, 0.0, 0.0)  # unused with R: cleared so that the scenario is writable
    try:
        return dataclasses.replace(obj, **changes)
    except ParameterError as exc:
        raise ParameterError(f"--set {key}: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"--set {key}: invalid value {raw!r}: {exc}") from None


@functools.cache
def _group_type(owner: type, name: str) -> type | None:
    """The dataclass of field ``name`` of ``owner`` where it is declared ``SomeGroup | None``
    (cached: resolving the annotations is most of an assignment's cost, and a sweep makes one per
    run and axis)."""
    import typing

    try:
        hint = typing.get_type_hints(owner).get(name)
    except (NameError, TypeError):  # an annotation that does not resolve: not a group
        return None
    groups = [t for t in typing.get_args(hint) or (hint,) if dataclasses.is_dataclass(t)]
    return groups[0] if groups else None


def _new_group(group: type | None, name: str, value, key: str, current=None):
    """The group ``name`` from a dict literal of some of its fields, e.g.
    ``--set "agents.0.robust={'thrust_alignment': 2.0}"``: the other fields keep their values in
    ``current``, or their defaults where the group is optional and not set yet (such as an agent's
    ``robust``); its own validation runs. Setting the same dict twice gives the same group."""
    if group is None:
        raise ParameterError(f"--set {key}: '{name}' is not a group; a dict cannot set it")
    if not isinstance(value, dict):
        state = "a group that is not set" if current is None else "a group"
        raise ParameterError(f"--set {key}: is {state}; give its fields as a dict such as "
                             f"{{'name': value}}, got {value!r}")  # fmt: skip
    fields = [f.name for f in dataclasses.fields(group) if f.init]
    unknown = [k for k in value if k not in fields]
    if unknown:
        raise ParameterError(
            f"--set {key}: unknown key '{unknown[0]}' in '{key}'; known: {', '.join(fields)}"
        )
    try:
        return group(**value) if current is None else dataclasses.replace(current, **value)
    except ParameterError as exc:
        raise ParameterError(f"--set {key}: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"--set {key}: invalid value {value!r}: {exc}") from None


def _declared_float(f: dataclasses.Field) -> bool:
    """Whether the field is declared ``float`` (alone or in a union such as ``float | None``)."""
    t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    return "float" in {part.strip() for part in t.split("|")}


def _element(items: tuple, head: str, here: str, key: str) -> int:
    for i, x in enumerate(items):
        if getattr(x, "name", None) == head:
            return i
    try:
        idx = int(head)
    except ValueError:
        idx = None
    if idx is not None and -len(items) <= idx < len(items):
        return idx % len(items)
    known = ", ".join(str(getattr(x, "name", i)) for i, x in enumerate(items))
    raise ParameterError(
        f"--set {key}: unknown key '{head}' in '{here}': not an index 0..{len(items) - 1} or a name ({known})"
    )


#: a literal of numbers in parentheses only (what a sweep writes for a vector or a matrix)
_NUMBERS_IN_PARENS = re.compile(r"[\s0-9.eE+\-(),]*")
_PARENS_TO_BRACKETS = str.maketrans("()", "[]")


def nested_tuples(v):
    """Nested lists (as JSON or ``ndarray.tolist`` give them) as nested tuples."""
    if not isinstance(v, list):
        return v
    return tuple([nested_tuples(x) if isinstance(x, list) else x for x in v])


def _literal(raw: str, key: str):
    """``raw`` as a Python literal (:func:`ast.literal_eval`). Numbers nested in parentheses, the
    form of a sweep's vectors and matrices, are read by the JSON parser (several times faster;
    the same numbers: both round correctly, and a form JSON does not take, such as ``(1,)`` or
    ``.5``, goes to literal_eval)."""
    if _NUMBERS_IN_PARENS.fullmatch(raw):
        try:
            return nested_tuples(json.loads(raw.translate(_PARENS_TO_BRACKETS)))
        except ValueError:
            pass
    try:
        return ast.literal_eval(raw)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        raise ParameterError(f"--set {key}: cannot parse {raw!r} as a Python literal") from None


#: fields that take a number or one of these words (docs/scenario-files.md), with the value each
#: word stands for: --set reads either (the unicycle gains' p = "linear" is p = None, (3.25))
_NUMBER_OR_WORD = {"p": {"linear": None}}


def _parse(current, raw: str, key: str):
    """``raw`` as a value of the type of ``current`` (the field's present value)."""
    if dataclasses.is_dataclass(current) and not isinstance(current, type):
        if raw.lstrip().startswith("{"):  # some fields of the group at once: the others are kept
            return _new_group(type(current), key.rsplit(".", 1)[-1], _literal(raw, key), key, current)
        names = ", ".join(f.name for f in dataclasses.fields(current) if f.init)
        raise ParameterError(
            f"--set {key}: is a group; set one of its fields ({names}), or several as a dict"
        )
    if isinstance(current, bool):
        low = raw.lower()
        if low in _TRUE or low in _FALSE:
            return low in _TRUE
        raise ParameterError(f"--set {key}: expected true or false, got {raw!r}")
    if isinstance(current, int | np.integer):
        try:
            return int(raw)
        except ValueError:
            raise ParameterError(f"--set {key}: expected an integer, got {raw!r}") from None
    unquoted = raw[1:-1] if len(raw) >= 2 and raw[0] == raw[-1] and raw[0] in "'\"" else raw
    words = _NUMBER_OR_WORD.get(key.rsplit(".", 1)[-1], {})  # a number or one of these words
    if isinstance(current, float | np.floating) or (words and current is None):
        try:
            return float(raw)
        except ValueError:
            if unquoted in words:
                return words[unquoted]
            raise ParameterError(f"--set {key}: expected a number, got {raw!r}") from None
    if isinstance(current, str):
        return unquoted
    if isinstance(current, np.ndarray):
        try:
            return np.asarray(_literal(raw, key), dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(f"--set {key}: expected numbers, got {raw!r}") from None
    if isinstance(current, tuple | list):
        value = _literal(raw, key)
        if not isinstance(value, tuple | list):
            raise ParameterError(f"--set {key}: expected a sequence such as (1, 2, 3), got {raw!r}")
        return tuple(value)
    if current is None:  # an optional field: a literal (e.g. a matrix for initial.R)
        value = _literal(raw, key)
        return np.asarray(value, dtype=float) if isinstance(value, tuple | list) else value
    raise ParameterError(
        f"--set {key}: fields of type {type(current).__name__} cannot be set from the command line"
    )
