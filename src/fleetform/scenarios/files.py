"""Scenario files: TOML in, :class:`~fleetform.sim.model.Scenario` (quadrotors) or
:class:`~fleetform.unicycle.model.UnicycleScenario` (unicycles) out, and back, losslessly.

- :func:`load` / :func:`loads` parse and validate a file (schema: :mod:`fleetform.scenarios.schema`,
  reference: ``docs/scenario-files.md``) and build the frozen objects; the top-level key
  ``vehicle`` (``"quadrotor"``, the default, or ``"unicycle"``) selects the schema. Any problem raises
  :class:`~fleetform.errors.ParameterError` with one line ``FILE: dotted.path: problem, got VALUE``
  (agents by name where the name is usable: ``agents[uav2].params.mass``), before any work starts.
  What needs the whole scenario (K̃ singular, thrust margins, separation) is left to
  :func:`fleetform.sim.run.check` (:func:`fleetform.unicycle.run.check` for unicycles).
- :func:`dumps` / :func:`save` write a scenario (``save`` atomically). Each signal is written in the
  friendliest form that rebuilds it bit for bit (a bare constant, a kind, or the exact
  ``kind = "terms"`` parameter table), matrices as a number when they are number·I, floats as
  ``repr`` and integers as integers, so ``loads(dumps(s))`` equals ``s`` (see :func:`difference`)
  and ``dumps(loads(dumps(s))) == dumps(s)``.
- :func:`export` writes the registry's scenarios (both kinds) as files (the shipped copies live in
  ``scenarios/files/NAME.toml``); :func:`resolve` turns a command-line argument (a shipped name or a
  path) into a scenario.

Not representable, and so refused by :func:`dumps`: ``Agent.printed_forms`` ≠ 0 (negative-control
test flags), an initial state with both ``R`` and a non-zero ``rpy``, and a unicycle's initial that
is neither an ``InitialState`` nor an ``InitialErrors``. The ``agent`` label of
``QuadrotorParams`` / ``QuadrotorGains`` (``UnicycleParams`` / ``UnicycleGains``) is not stored:
loading sets it to the agent's name. A unicycle file writes ``vehicle = "unicycle"``; a quadrotor
file leaves ``vehicle`` out (its default).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import re
import tomllib
import typing
from collections.abc import Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import tomli_w
from pydantic import BaseModel, ValidationError

from .._atomic import write_text
from ..control.robust import RobustOptions
from ..control.safety import SafetyFilter
from ..coupling.graph import Coupling, Edge
from ..coupling.graph import validate as validate_coupling
from ..errors import ParameterError
from ..reference import signals as sig
from ..sim.limits import MAX_AGENTS, check_agent_count
from ..sim.model import Agent, Disturbance, Formation, InitialState, Integration, Scenario
from ..unicycle import model as U
from ..unicycle.model import UnicycleScenario
from ..vehicles.params import QuadrotorGains, QuadrotorParams
from . import schema as S
from .schema_network import network_from_model, network_out

__all__ = [
    "FILE_KINDS",
    "SHIPPED_DIR",
    "difference",
    "dumps",
    "export",
    "load",
    "loads",
    "resolve",
    "save",
    "scenario_path",
    "shipped",
    "value_text",
]

#: the shipped scenario files, one per scenario of the registry (quadrotors and unicycles)
SHIPPED_DIR = Path(__file__).with_name("files")

HEADER = "# fleetform scenario file; every field is described in docs/scenario-files.md\n"
LINE = 100  # longest line written before arrays and signals are broken up


# === reading ====================================================================================


def load(path: str | os.PathLike) -> Scenario | UnicycleScenario:
    """Read, validate and build the scenario in the TOML file ``path`` (name defaults to its stem)."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ParameterError(
                f"{p}: the scenario file has {size:,} bytes, more than the limit of {MAX_FILE_BYTES:,} "
                "(docs/scenario-files.md, Limits)"
            )
        data = p.read_bytes()
    except FileNotFoundError:
        raise ParameterError(f"{p}: no such scenario file") from None
    except IsADirectoryError:
        raise ParameterError(f"{p}: is a directory, not a scenario file") from None
    except OSError as exc:
        raise ParameterError(f"{p}: cannot read the scenario file: {exc.strerror}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParameterError(
            f"{p}: not UTF-8 text: byte {data[exc.start]:#04x} at offset {exc.start}"
        ) from None
    return loads(text, str(p), default_name=p.stem)


def loads(
    text: str, source: str = "<string>", *, default_name: str = "custom"
) -> Scenario | UnicycleScenario:
    """Parse, validate and build a scenario from TOML ``text``; ``source`` names it in messages.
    ``vehicle = "unicycle"`` gives a UnicycleScenario, else (``"quadrotor"`` or left out) a Scenario."""
    headers = len(_AGENT_HEADER.findall(text))  # counted before parsing: a fast answer for huge fleets
    if headers > MAX_AGENTS:
        check_agent_count(headers)
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{source}: {_toml_error(exc)}") from None
    except RecursionError:
        raise ParameterError(
            f"{source}: invalid TOML: arrays or tables nested too deeply to parse "
            f"(a scenario file needs at most {MAX_DEPTH} levels)"
        ) from None
    _check_depth(raw, source)
    if isinstance(raw.get("agents"), list):
        check_agent_count(len(raw["agents"]))
    vehicle = raw.get("vehicle", S.VEHICLES[0])
    if not (isinstance(vehicle, str) and vehicle in S.VEHICLES):
        hint = _suggest(vehicle, S.VEHICLES) if isinstance(vehicle, str) else ""
        known = " or ".join(repr(v) for v in S.VEHICLES)
        raise _err(source, "vehicle", f"must be one of {known}{hint}", vehicle)
    if vehicle == "unicycle":
        model = _validate(S.UnicycleScenarioModel, raw, source, "")
        return _build_unicycle(model, source, default_name)
    model = _validate(S.ScenarioModel, raw, source, "")
    return _build(model, raw, source, default_name)


#: nesting of arrays and tables that a scenario file may use (the schema needs 5)
MAX_DEPTH = 16
#: the largest scenario file read (bytes); MAX_AGENTS agents take a few MB
MAX_FILE_BYTES = 64 * 2**20
_AGENT_HEADER = re.compile(r"^[ \t]*\[\[[ \t]*agents[ \t]*\]\]", re.MULTILINE)


def _check_depth(raw: dict, source: str) -> None:
    """Reject documents nested deeper than MAX_DEPTH (iteratively: no recursion on hostile input).

    Where the deep part starts at a key the schema does not know, the error is that unknown key."""
    stack = [(raw, ())]
    while stack:
        node, loc = stack.pop()
        if len(loc) > MAX_DEPTH:
            raise _deep_error(loc, raw, source)
        items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
        for key, child in items:
            if isinstance(child, dict | list):
                stack.append((child, (*loc, key)))


def _deep_error(loc: tuple, raw: dict, source: str) -> ParameterError:
    vehicle = raw.get("vehicle")
    model = S.UnicycleScenarioModel if vehicle == "unicycle" else S.ScenarioModel
    for k, key in enumerate(loc):
        if isinstance(key, int):
            continue
        m = _model_at(model, loc[:k])
        if m is not None and key not in m.model_fields:
            known = list(m.model_fields)
            hint = _suggest(str(key), known) + f" (known keys: {', '.join(known)})"
            return _err(source, _path("", loc[: k + 1], raw), f"unknown key{hint}")
        if m is None and k > 0:
            break
    shown = _path("", loc[:4], raw)
    return _err(source, shown, f"arrays or tables nested more than {MAX_DEPTH} levels deep")


def _toml_error(exc: tomllib.TOMLDecodeError) -> str:
    msg = " ".join(str(exc).split())
    m = re.search(r"\s*\(at line (\d+), column (\d+)\)$", msg)
    if m:
        return f"line {m.group(1)}, column {m.group(2)}: invalid TOML: {msg[: m.start()]}"
    m = re.search(r"\s*\(at end of document\)$", msg)
    if m:
        return f"end of document: invalid TOML: {msg[: m.start()]}"
    return f"invalid TOML: {msg}"


# --- validation errors as one line --------------------------------------------------------------


def _err(source: str, path: str, problem: str, *value) -> ParameterError:
    got = f", got {_show(value[0])}" if value else ""
    return ParameterError(f"{source}: {path}: {problem}{got}" if path else f"{source}: {problem}{got}")


def _show(v) -> str:
    """A value as the file writes it (TOML: true, "text", [1.0, 2.0], { a = 1 }), shortened."""
    try:
        text = _value(v, flat=True)
    except TypeError:
        text = repr(v)
    except RecursionError:
        text = "a deeply nested value"
    return text if len(text) <= 120 else text[:117] + "…"


def _validate(model: type[BaseModel], raw, source: str, base: str):
    try:
        return model.model_validate(raw)
    except ValidationError as exc:
        raise _from_pydantic(exc, model, raw, source, base) from None


def _label(items: list, k: int) -> str:
    """``uav2`` for agents[k] when its name is usable (valid and unique), else ``k``."""
    name = items[k].get("name") if isinstance(items[k], dict) else None
    if isinstance(name, str) and S.NAME_PATTERN.match(name):
        if sum(isinstance(x, dict) and x.get("name") == name for x in items) == 1:
            return name
    return str(k)


def _path(base: str, loc: tuple, raw) -> str:
    """The dotted path of a pydantic ``loc``, following the raw document (pydantic's internal
    location parts, such as a union member's name, are not in it and are left out)."""
    path, node = base, raw
    for i, key in enumerate(loc):
        last = i == len(loc) - 1
        if isinstance(key, int):
            if isinstance(node, list) and 0 <= key < len(node):
                label = _label(node, key) if path == "agents" else str(key)
                path, node = f"{path}[{label}]", node[key]
            continue
        if isinstance(node, dict) and key in node:
            path, node = (f"{path}.{key}" if path else key), node[key]
        elif last or isinstance(node, dict):  # a missing or an unknown key
            path, node = (f"{path}.{key}" if path else key), None
    return path


def _model_at(model: type[BaseModel], loc: tuple):
    """The model whose table is at ``loc`` (for the known keys of an unknown-key error)."""
    cur = model
    for key in loc:
        if isinstance(key, int):
            continue
        if not (isinstance(cur, type) and issubclass(cur, BaseModel)) or key not in cur.model_fields:
            return None
        cur = cur.model_fields[key].annotation
        while typing.get_origin(cur) is list:
            (cur,) = typing.get_args(cur)
    return cur if isinstance(cur, type) and issubclass(cur, BaseModel) else None


def _suggest(key: str, known: Sequence[str]) -> str:
    """``"; did you mean 'mass'?"`` for the closest known key, or ``""``."""
    lower = {k.lower(): k for k in known}
    best = (
        [lower[key.lower()]]
        if key.lower() in lower
        else difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    )
    return f"; did you mean '{best[0]}'?" if best else ""


def _from_pydantic(exc: ValidationError, model, raw, source: str, base: str) -> ParameterError:
    errors = exc.errors(include_url=False)
    # a misspelt key also makes the right one "missing": report the cause, the unknown key
    e = next((x for x in errors if x["type"] == "extra_forbidden"), errors[0])
    loc, typ, ctx = tuple(e["loc"]), e["type"], e.get("ctx") or {}
    path = _path(base, loc, raw)
    if typ == "missing":
        return _err(source, path, "required key is missing")
    if typ == "extra_forbidden":
        m = _model_at(model, loc[:-1])
        known = [k for k in m.model_fields] if m is not None else []
        key = str(loc[-1])
        hint = _suggest(key, known) + (f" (known keys: {', '.join(known)})" if known else "")
        return _err(source, path, f"unknown key{hint}", e["input"])
    problem = {
        "string_type": "must be a string",
        "bool_type": "must be true or false",
        "int_type": "must be an integer",
        "list_type": "must be an array",
        "model_type": "must be a table",
        "model_attributes_type": "must be a table",
        "dict_type": "must be a table",
        "literal_error": f"must be one of {ctx.get('expected', '')}",
        "too_short": f"must have at least {ctx.get('min_length')} item{'s' * (ctx.get('min_length') != 1)}",
        "too_long": f"must have at most {ctx.get('max_length')} item{'s' * (ctx.get('max_length') != 1)}",
    }.get(typ)
    if problem is None:
        msg = e["msg"]
        problem = msg[:1].lower() + msg[1:]
    return _err(source, path, problem, e["input"])


# --- building the objects -----------------------------------------------------------------------


@contextmanager
def _at(source: str, prefix: str, agent: str | None = None):
    """Re-raise a ParameterError of the dataclasses' own validation as ``source: prefix…``."""
    try:
        yield
    except ParameterError as exc:
        msg = " ".join(str(exc).split())
        if agent is not None:
            msg = msg.removeprefix(f"agent '{agent}': ")
        raise ParameterError(f"{source}: {prefix}{msg}") from None


def _construct(cls, own: dict, shared: dict, source: str, at: str, shared_at: str, agent: str):
    """``cls(**shared, **own, agent=agent)``; an error names where the bad value was written."""
    try:
        return cls(**{**shared, **own}, agent=agent)
    except ParameterError as exc:
        msg = " ".join(str(exc).split()).removeprefix(f"agent '{agent}': ")
        msg = msg.removeprefix(f"{shared_at.rsplit('.', 1)[-1]}.")  # unicycles say "gains.K_nu: …"
        field = msg.split(":", 1)[0]
        where = shared_at if field in shared and field not in own else at
        raise ParameterError(f"{source}: {where}.{msg}") from None


def _tuple(v) -> tuple:
    return tuple(v)


def _names(model, source: str) -> list[str]:
    """The agents' names, which must be unique."""
    names = [a.name for a in model.agents]
    first: dict[str, int] = {}
    for k, nm in enumerate(names):
        if nm in first:
            raise _err(
                source, f"agents[{k}].name", f"duplicate agent name (agents[{first[nm]}] has it too)", nm
            )
        first[nm] = k
    return names


def _agent_common(model, params_cls, gains_cls, ncomp: int, source: str):
    """For each ``[[agents]]`` entry: (model, its dotted prefix, the constructor keywords built so
    far: name, params and gains from the agent's table over ``[defaults]``, and the shape with
    ``ncomp`` components). Shared by the quadrotor and the unicycle files."""
    dflt = model.defaults
    shared_params = dflt.params.given() if dflt is not None and dflt.params is not None else {}
    shared_gains = dflt.gains.given() if dflt is not None and dflt.gains is not None else {}
    for am in model.agents:
        nm = am.name
        at = f"agents[{nm}]"
        kw = {"name": nm}
        own = am.params.given() if am.params is not None else {}
        kw["params"] = _construct(
            params_cls, own, shared_params, source, f"{at}.params", "defaults.params", nm
        )
        own = am.gains.given() if am.gains is not None else {}
        kw["gains"] = _construct(gains_cls, own, shared_gains, source, f"{at}.gains", "defaults.gains", nm)
        if am.shape is not None:
            kw["shape"] = _signal(am.shape, f"{at}.shape", ncomp, source)
        yield am, at, kw


def _build(model: S.ScenarioModel, raw: dict, source: str, default_name: str) -> Scenario:
    names = _names(model, source)

    integration = Integration(**(model.integration.given() if model.integration else {}))
    with _at(source, ""):
        integration.validate()

    fkw = {}
    if model.formation is not None:
        g = model.formation.given()
        for key, m in (("rho_f", 3), ("psi", 1)):
            if key in g:
                fkw[key] = _signal(g[key], f"formation.{key}", m, source)
        if "axis" in g:
            if not any(g["axis"]):
                raise _err(source, "formation.axis", "must be a non-zero vector", g["axis"])
            fkw["axis"] = _tuple(g["axis"])
        if "min_separation" in g:
            fkw["min_separation"] = g["min_separation"]
    formation = Formation(**fkw)

    coupling = _coupling(model.coupling, names, source)

    agents = []
    for am, at, kw in _agent_common(model, QuadrotorParams, QuadrotorGains, 3, source):
        nm = am.name
        if am.initial is not None:
            g = am.initial.given()
            if "R" in g and "rpy" in g:
                raise _err(source, f"{at}.initial", "give rpy or R, not both", {"rpy": g["rpy"], "R": g["R"]})
            ikw = {k: (np.array(v, dtype=float) if k == "R" else _tuple(v)) for k, v in g.items()}
            initial = InitialState(**ikw)
            with _at(source, f"{at}.", nm):
                initial.validate(nm)
            kw["initial"] = initial
        if am.disturbance is not None:
            g = am.disturbance.given()
            dkw = {k: (_tuple(v) if k in ("force", "torque") else v) for k, v in g.items()}
            d = Disturbance(**dkw)
            if not d.t_off > d.t_on:
                raise _err(source, f"{at}.disturbance.t_off", f"must be > t_on = {d.t_on!r}", d.t_off)
            kw["disturbance"] = d
        if am.robust is not None:
            with _at(source, f"{at}.", nm):
                kw["robust"] = RobustOptions(**am.robust.given(), agent=nm)
        agents.append(Agent(**kw))

    skw = {k: v for k, v in model.given().items() if k in ("description", "seed")}
    if model.safety is not None:
        skw["safety"] = SafetyFilter(**model.safety.given())
    return Scenario(
        agents=tuple(agents),
        formation=formation,
        integration=integration,
        coupling=coupling,
        name=model.name if model.name is not None else default_name,
        network=network_from_model(model.network, names),
        **skw,
    )


#: the keys of the two forms of a unicycle's [agents.initial] (phi_e belongs to both)
_STATE_KEYS = ("rho", "phi", "v", "omega")
_ERROR_KEYS = ("rho_e", "nu_e", "omega_e")


def _build_unicycle(model: S.UnicycleScenarioModel, source: str, default_name: str) -> UnicycleScenario:
    names = _names(model, source)

    integration = U.UnicycleIntegration(**(model.integration.given() if model.integration else {}))
    with _at(source, ""):
        integration.validate()

    fkw = {}
    if model.formation is not None:
        g = model.formation.given()
        for key, m in (("rho_f", 2), ("psi", 1)):
            if key in g:
                fkw[key] = _signal(g[key], f"formation.{key}", m, source)
        fkw.update({k: g[k] for k in ("v_min", "min_separation") if k in g})
    formation = U.PlanarFormation(**fkw)

    coupling = _coupling(model.coupling, names, source)
    with _at(source, ""):
        controller = U.UnicycleController(**(model.controller.given() if model.controller else {}))

    agents = []
    for am, at, kw in _agent_common(model, U.UnicycleParams, U.UnicycleGains, 2, source):
        nm = am.name
        if am.initial is not None:
            g = am.initial.given()
            state = [k for k in _STATE_KEYS if k in g]
            errors = [k for k in _ERROR_KEYS if k in g]
            if state and errors:
                raise _err(
                    source,
                    f"{at}.initial",
                    f"give the state ({', '.join(_STATE_KEYS)}) or the errors ({', '.join(_ERROR_KEYS)}), "
                    "not both",
                    {k: g[k] for k in (*state, *errors)},
                )
            cls = U.InitialErrors if errors else U.InitialState
            initial = cls(**{k: (_tuple(v) if isinstance(v, list) else v) for k, v in g.items()})
            with _at(source, f"{at}.", nm):
                initial.validate(nm)
            kw["initial"] = initial
        agents.append(U.UnicycleAgent(**kw))

    skw = {k: v for k, v in model.given().items() if k in ("description", "seed")}
    return UnicycleScenario(
        agents=tuple(agents),
        formation=formation,
        coupling=coupling,
        controller=controller,
        integration=integration,
        name=model.name if model.name is not None else default_name,
        **skw,
    )


def _coupling(cm: S.CouplingModel | None, names: list[str], source: str) -> Coupling:
    if cm is None:
        return Coupling()
    g = cm.given()
    if ("edges" in g or "graph" in g) and "law" not in g:
        raise _err(source, "coupling.law", 'required with edges or graph: "none", "thesis" or "consensus"')
    kw = {k: g[k] for k in ("law", "max_condition") if k in g}
    if "graph" in g:
        if "edges" in g:
            raise _err(source, "coupling.graph", "give edges or graph, not both", g["graph"])
        if "k" not in g:
            raise _err(source, "coupling.k", f"required with coupling.graph = {g['graph']!r}")
        coupling = Coupling.uniform(names, g["graph"], g["k"], k_nu=g.get("k_nu"), **kw)
    else:
        for key in ("k", "k_nu"):
            if key in g:
                raise _err(
                    source,
                    f"coupling.{key}",
                    "only with coupling.graph (edges carry their own gains)",
                    g[key],
                )
        edges = tuple(
            Edge(e.a, e.b, e.k_rho, e.k_nu if "k_nu" in e.model_fields_set else None)
            for e in g.get("edges", ())
        )
        coupling = Coupling(edges=edges, **kw)
    with _at(source, ""):
        validate_coupling(coupling, names)
    return coupling


# --- signals ------------------------------------------------------------------------------------


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _signal(spec, path: str, ncomp: int, source: str) -> sig.Signal:
    """A signal from its file form (already shallowly checked by the schema). Values that overflow
    (a sum or p1 − p0 beyond 1.8e308) end as a "must be finite" error, without a warning."""
    with np.errstate(over="ignore", invalid="ignore"):
        return _signal_unchecked(spec, path, ncomp, source)


def _signal_unchecked(spec, path: str, ncomp: int, source: str) -> sig.Signal:
    if _is_number(spec):
        spec = [spec]
    if isinstance(spec, list) and all(_is_number(x) for x in spec):
        if not all(math.isfinite(x) for x in spec):
            raise _err(source, path, "must be finite numbers", spec)
        s = sig.constant(spec)
    elif isinstance(spec, dict):
        s = _signal_table(spec, path, source)
    else:
        parts = [_signal_table(t, f"{path}[{i}]", source) for i, t in enumerate(spec)]
        s = parts[0]
        for t in parts[1:]:
            with _at(source, f"{path}: "):
                s = s + t
    if s.ncomp != ncomp:
        raise _err(
            source, path, f"must have {ncomp} component{'s' * (ncomp != 1)}, got {s.ncomp}: {_show(spec)}"
        )
    return s


def _signal_table(d: dict, path: str, source: str) -> sig.Signal:
    known = list(S.SIGNAL_KINDS)
    if "kind" not in d:
        raise _err(source, f"{path}.kind", f"required key is missing: one of {', '.join(known)}")
    kind = d["kind"]
    if not isinstance(kind, str) or kind not in S.SIGNAL_KINDS:
        hint = _suggest(kind, known) if isinstance(kind, str) else ""
        raise _err(source, f"{path}.kind", f"unknown signal kind{hint} (known: {', '.join(known)})", kind)
    g = _validate(S.SIGNAL_KINDS[kind], d, source, path).given()
    g.pop("kind")
    desc = g.pop("description", None)

    def same_length(key: str, ref: str):
        if len(g[key]) != len(g[ref]):
            raise _err(source, f"{path}.{key}", f"must have as many values as {ref} ({len(g[ref])})", g[key])

    with _at(source, f"{path}: "):
        if kind == "constant":
            s = sig.constant(g["value"])
        elif kind == "line":
            same_length("v", "p0")
            s = sig.line(g["p0"], g["v"])
        elif kind == "polynomial":
            rows = g["coeffs"]
            for i, r in enumerate(rows):
                if len(r) != len(rows[0]):
                    raise _err(
                        source, f"{path}.coeffs[{i}]", f"must have {len(rows[0])} values like coeffs[0]", r
                    )
            s = sig.polynomial(rows)
        elif kind == "sinusoid":
            args = {k: g.get(k, [0.0]) for k in ("amplitude", "omega", "phase", "offset")}
            m = max(len(v) for v in args.values())
            for k, v in args.items():
                if len(v) not in (1, m):
                    raise _err(source, f"{path}.{k}", f"must have 1 or {m} values", v)
            s = sig.sinusoid(args["amplitude"], args["omega"], args["phase"], args["offset"])
        elif kind in ("helix", "circle"):
            s = (sig.helix if kind == "helix" else sig.circle)(**g)
        elif kind == "thesis_487a":
            s = sig.thesis_487a()
        elif kind == "segment":
            same_length("p1", "p0")
            if not g["t1"] > g["t0"]:
                raise _err(source, f"{path}.t1", f"must be > t0 = {g['t0']!r}", g["t1"])
            s = sig.segment(g["p0"], g["p1"], g["t0"], g["t1"], g.get("k", 5))
        else:
            s = _terms(g, path, source, desc)
    if desc is not None and s.description != desc:
        s = sig.Signal(s.params, desc)
    return s


_TERM_SLOTS = {"poly": (sig.POLY0, sig.NPOLY), "sin": (sig.SIN_A, 3), "segment": (sig.SEG_T0, 4)}


def _terms(g: dict, path: str, source: str, desc: str | None) -> sig.Signal:
    given = [k for k in _TERM_SLOTS if k in g]
    if not given:
        raise _err(source, path, "a terms signal needs at least one of poly, sin, segment")
    m = len(g[given[0]])
    for k in given[1:]:
        if len(g[k]) != m:
            raise _err(source, f"{path}.{k}", f"must have {m} rows (one per component, as {given[0]})", g[k])
    params = np.zeros((m, sig.NPAR))
    for k in given:
        start, _ = _TERM_SLOTS[k]
        for c, row in enumerate(g[k]):
            params[c, start : start + len(row)] = row
    return sig.Signal(params, desc or "")


# === writing ====================================================================================


class Inline(dict):
    """A table written inline (``{ kind = "line", … }``) when it fits on a line."""


class Table(dict):
    """A table written with a header (``[agents.params]``), or in an array of tables."""


def _plus_zero(x: float) -> bool:
    return x == 0.0 and math.copysign(1.0, x) > 0.0


def _num(x):
    if isinstance(x, bool | np.bool_):
        return bool(x)
    if isinstance(x, int | np.integer):
        return int(x)
    return float(x)


def _nums(v) -> list:
    return (
        [_num(x) for x in np.asarray(v).ravel().tolist()]
        if isinstance(v, np.ndarray)
        else [_num(x) for x in v]
    )


def _rebuilds(spec, s: sig.Signal, description: bool = True) -> bool:
    try:
        t = _signal(spec, "", s.ncomp, "")
    except (ParameterError, ValueError, TypeError):
        return False
    return t.params.tobytes() == s.params.tobytes() and (not description or t.description == s.description)


def _candidates(p: np.ndarray) -> list:
    """File forms that may rebuild the parameter table ``p``, friendliest first."""
    with np.errstate(over="ignore", invalid="ignore"):
        return _candidate_list(p)


def _candidate_list(p: np.ndarray) -> list:
    m = p.shape[0]
    col = lambda j: [float(x) for x in p[:, j]]  # noqa: E731
    c0 = col(sig.POLY0)
    cands: list = [c0[0] if m == 1 else c0, {"kind": "constant", "value": c0}, {"kind": "thesis_487a"}]
    cands.append({"kind": "line", "p0": c0, "v": col(sig.POLY0 + 1)})
    if m == 3:
        r, w = float(p[0, sig.SIN_A]), float(p[0, sig.SIN_W])
        phase = float(p[1, sig.SIN_PHI])
        cands.append({"kind": "circle", "center": c0, "radius": r, "omega": w, "phase": phase})
        cands.append({
            "kind": "helix", "center": c0, "radius": r, "omega": w, "phase": phase,
            "climb": float(p[2, sig.POLY0 + 1]), "z_amplitude": float(p[2, sig.SIN_A]),
            "z_phase": float(p[2, sig.SIN_PHI]),
        })  # fmt: skip
    sinus = {
        "kind": "sinusoid",
        "amplitude": col(sig.SIN_A),
        "omega": col(sig.SIN_W),
        "phase": col(sig.SIN_PHI),
    }
    cands.append(sinus if all(_plus_zero(x) for x in c0) else {**sinus, "offset": c0})
    moving = np.flatnonzero(p[:, sig.SEG_DELTA] != 0.0)
    if moving.size:
        c = int(moving[0])
        cands.append({
            "kind": "segment", "p0": c0, "p1": [float(x) for x in p[:, sig.POLY0] + p[:, sig.SEG_DELTA]],
            "t0": float(p[c, sig.SEG_T0]), "t1": float(p[c, sig.SEG_T1]), "k": int(p[c, sig.SEG_K]),
        })  # fmt: skip
    nz = [j for j in range(sig.NPOLY) if not all(_plus_zero(x) for x in p[:, sig.POLY0 + j])]
    cands.append(
        {"kind": "polynomial", "coeffs": [col(sig.POLY0 + j) for j in range(max(nz, default=0) + 1)]}
    )
    return cands


def _signal_out(s: sig.Signal):
    """The friendliest file form that rebuilds ``s`` exactly (params bit for bit, description): a
    bare constant, one kind, a sum of kinds (polynomial + sinusoid + segment), else the terms table."""
    for cand in _candidates(s.params):
        if _rebuilds(cand, s):
            return Inline(cand) if isinstance(cand, dict) else cand
        if isinstance(cand, dict) and _rebuilds({**cand, "description": s.description}, s):
            return Inline({**cand, "description": s.description})
    parts = []
    for start, n in _TERM_SLOTS.values():
        q = np.zeros_like(s.params)
        q[:, start : start + n] = s.params[:, start : start + n]
        if not all(_plus_zero(x) for x in q.ravel()):
            parts.append(sig.Signal(q))
    if len(parts) > 1:
        specs = [next((c for c in _candidates(q.params) if isinstance(c, dict) and _rebuilds(c, q, False)), None)
                 for q in parts]  # fmt: skip
        if all(x is not None for x in specs) and _rebuilds(specs, s):
            return [Inline(x) for x in specs]
    return Inline(_terms_out(s))


def _terms_out(s: sig.Signal) -> dict:
    p = s.params
    out: dict = {"kind": "terms", "poly": []}
    for c in range(s.ncomp):
        row = [float(x) for x in p[c, sig.POLY0 : sig.POLY0 + sig.NPOLY]]
        while len(row) > 1 and _plus_zero(row[-1]):
            row.pop()
        out["poly"].append(row)
    for key in ("sin", "segment"):
        start, n = _TERM_SLOTS[key]
        block = p[:, start : start + n]
        if not all(_plus_zero(x) for x in block.ravel()):
            out[key] = [[float(x) for x in r] for r in block]
    if s.description:
        out["description"] = s.description
    return out


def _matrix_out(M):
    """A number when M = number·I, the diagonal when diagonal, else the rows (exact); square
    matrices of any size (3×3 for quadrotors, 2×2 for unicycles)."""
    M = np.asarray(M, dtype=float)
    if M.ndim != 2 or M.shape[0] != M.shape[1] or M.shape[0] == 0:
        return _nums(M)
    s = float(M[0, 0])
    if (s * np.eye(M.shape[0])).tobytes() == M.tobytes():
        return s
    d = np.diag(np.asarray([float(x) for x in np.diag(M)]))
    if d.tobytes() == M.tobytes():
        return [float(x) for x in np.diag(M)]
    return [[float(x) for x in r] for r in M]


def _param_fields(obj, model: type[BaseModel]) -> dict:
    out = {}
    for k in model.model_fields:
        v = getattr(obj, k)
        if v is None and _accepts_linear(model, k):
            out[k] = "linear"  # UnicycleGains.p = None: the linear virtual input
            continue
        out[k] = (
            _matrix_out(v) if isinstance(v, np.ndarray) else (_nums(v) if isinstance(v, tuple) else _num(v))
        )
    return out


def _accepts_linear(model: type[BaseModel], key: str) -> bool:
    return any(getattr(m, "kind", None) == "order" for m in model.model_fields[key].metadata)


def _coupling_out(c: Coupling, names: list[str]) -> Table:
    out = Table(law=c.law, max_condition=_num(c.max_condition))
    if not c.edges:
        return out
    e0 = c.edges[0]
    for topo in S.GRAPHS:
        try:
            u = Coupling.uniform(
                names, topo, e0.k_rho, law=c.law, k_nu=e0.k_nu, max_condition=c.max_condition
            )
        except (ParameterError, IndexError):
            continue
        if repr(u.edges) == repr(c.edges) and all(isinstance(x, str) for e in c.edges for x in (e.a, e.b)):
            out["graph"] = topo
            out["k"] = _num(e0.k_rho)
            if e0.k_nu is not None:
                out["k_nu"] = _num(e0.k_nu)
            return out
    edges = []
    for e in c.edges:
        d = Inline(a=e.a, b=e.b, k_rho=_num(e.k_rho))
        if e.k_nu is not None:
            d["k_nu"] = _num(e.k_nu)
        edges.append(d)
    out["edges"] = edges
    return out


def _scenario_out(sc: Scenario) -> dict:
    names = [a.name for a in sc.agents]
    out: dict = {"name": sc.name, "description": sc.description, "seed": _num(sc.seed)}
    integ = sc.integration
    out["integration"] = Table(
        {k: (getattr(integ, k) if isinstance(getattr(integ, k), str) else _num(getattr(integ, k)))
         for k in S.IntegrationModel.model_fields}
    )  # fmt: skip
    f = sc.formation
    out["formation"] = Table(
        rho_f=_signal_out(f.rho_f),
        psi=_signal_out(f.psi),
        axis=_nums(f.axis),
        min_separation=_num(f.min_separation),
    )
    out["coupling"] = _coupling_out(sc.coupling, names)

    params, gains, shared = _shared_out(sc, S.ParamsModel, S.GainsModel, out)

    agents = []
    for a, pa, ga in zip(sc.agents, params, gains, strict=True):
        at = f"agents[{a.name}]"
        if a.printed_forms:
            raise ParameterError(
                f"{at}.printed_forms: negative-control flags cannot be written to a scenario file, "
                f"got {a.printed_forms!r}"
            )
        d = Table(name=a.name, shape=_signal_out(a.shape))
        for key, row in (("params", pa), ("gains", ga)):
            own = {k: v for k, v in row.items() if k not in shared[key]}
            if own:
                d[key] = Table(own)
        ini = a.initial
        init = Table(rho=_nums(ini.rho), nu=_nums(ini.nu))
        if ini.R is None:
            init["rpy"] = _nums(ini.rpy)
        elif any(x != 0 for x in ini.rpy):
            raise ParameterError(
                f"{at}.initial.rpy: unused when R is given, so it cannot be written; got {tuple(ini.rpy)!r}"
            )
        else:
            init["R"] = [[float(x) for x in r] for r in np.asarray(ini.R, dtype=float)]
        init["omega"] = _nums(ini.omega)
        d["initial"] = init
        if a.disturbance is not None:
            dist = a.disturbance
            t_off = _num(dist.t_off)
            d["disturbance"] = Table(
                force=_nums(dist.force), torque=_nums(dist.torque), t_on=_num(dist.t_on),
                t_off="inf" if t_off == math.inf else t_off,
            )  # fmt: skip
        if a.robust is not None:
            if a.robust.plant_feels_estimate:
                raise ParameterError(
                    f"{at}.robust.plant_feels_estimate: a test switch cannot be written to a file"
                )
            d["robust"] = Table({f: _num(getattr(a.robust, f)) for f in S.RobustModel.model_fields
                                 if getattr(a.robust, f) is not None})  # fmt: skip
        agents.append(d)
    out["agents"] = agents
    if sc.safety is not None:
        out["safety"] = Table(
            {f.name: _num(getattr(sc.safety, f.name)) for f in dataclasses.fields(sc.safety)}
        )
    if sc.network is not None:
        out["network"] = Table(network_out(sc.network))
    return out


def _shared_out(sc, params_model, gains_model, out: dict):
    """Each agent's params and gains as file fields, and those equal for all agents (more than one),
    which go to ``[defaults]`` (written into ``out``)."""
    params = [_param_fields(a.params, params_model) for a in sc.agents]
    gains = [_param_fields(a.gains, gains_model) for a in sc.agents]
    shared: dict[str, dict] = {"params": {}, "gains": {}}
    if len(sc.agents) > 1:
        for key, rows in (("params", params), ("gains", gains)):
            for k in rows[0]:
                if all(repr(r[k]) == repr(rows[0][k]) for r in rows):
                    shared[key][k] = rows[0][k]
    if shared["params"] or shared["gains"]:
        out["defaults"] = Table({k: Table(v) for k, v in shared.items() if v})
    return params, gains, shared


def _fields_out(obj, model: type[BaseModel], keys=None) -> Table:
    """The fields ``keys`` (default: all of ``model``) of ``obj``: numbers, strings, tuples."""
    out = Table()
    for k in keys if keys is not None else model.model_fields:
        v = getattr(obj, k)
        out[k] = (
            v if isinstance(v, str) else (_nums(v) if isinstance(v, tuple | list | np.ndarray) else _num(v))
        )
    return out


def _unicycle_out(sc: UnicycleScenario) -> dict:
    names = [a.name for a in sc.agents]
    out: dict = {"vehicle": "unicycle", "name": sc.name, "description": sc.description, "seed": _num(sc.seed)}
    out["integration"] = _fields_out(sc.integration, S.UnicycleIntegrationModel)
    f = sc.formation
    out["formation"] = Table(
        rho_f=_signal_out(f.rho_f), psi=_signal_out(f.psi), v_min=_num(f.v_min),
        min_separation=_num(f.min_separation),
    )  # fmt: skip
    out["coupling"] = _coupling_out(sc.coupling, names)
    out["controller"] = _fields_out(sc.controller, S.UnicycleControllerModel)
    params, gains, shared = _shared_out(sc, S.UnicycleParamsModel, S.UnicycleGainsModel, out)
    agents = []
    for a, pa, ga in zip(sc.agents, params, gains, strict=True):
        d = Table(name=a.name, shape=_signal_out(a.shape))
        for key, row in (("params", pa), ("gains", ga)):
            own = {k: v for k, v in row.items() if k not in shared[key]}
            if own:
                d[key] = Table(own)
        ini = a.initial
        if isinstance(ini, U.InitialErrors):
            d["initial"] = _fields_out(ini, S.UnicycleInitialModel, (*_ERROR_KEYS, "phi_e"))
        elif isinstance(ini, U.InitialState):
            d["initial"] = _fields_out(ini, S.UnicycleInitialModel, (*_STATE_KEYS, "phi_e"))
        else:
            raise ParameterError(
                f"agents[{a.name}].initial: must be an InitialState or InitialErrors, got {type(ini).__name__}"
            )
        agents.append(d)
    out["agents"] = agents
    return out


def dumps(scenario: Scenario | UnicycleScenario) -> str:
    """The scenario (quadrotor or unicycle) as a TOML scenario file (see the module doc for what
    is exact)."""
    if isinstance(scenario, UnicycleScenario):
        doc = _unicycle_out(scenario)
    elif isinstance(scenario, Scenario):
        doc = _scenario_out(scenario)
    else:
        raise TypeError(
            "dumps: expected a fleetform.sim.model.Scenario or a fleetform.unicycle.model.UnicycleScenario, "
            f"got {type(scenario).__name__}"
        )
    lines: list[str] = []
    _emit(doc, "", lines, False)
    return HEADER + "\n".join(lines).strip("\n") + "\n"


def save(scenario: Scenario | UnicycleScenario, path: str | os.PathLike) -> Path:
    """Write ``dumps(scenario)`` to ``path`` atomically (temporary file in the same folder, then
    ``os.replace``); returns the path."""
    return write_text(path, dumps(scenario))


# --- a small TOML writer: inline arrays, one row per line for long ones -------------------------


def _scalar(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(float(v))  # round-trips exactly; nan / inf are valid TOML floats
    if isinstance(v, str):
        return tomli_w.dumps({"x": v})[4:-1]
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _value(v, indent: str = "", flat: bool = False) -> str:
    """A TOML value; a long array of arrays or tables gets one item per line (never inside an
    inline table, which TOML keeps on one line)."""
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x, flat=True)}" for k, x in v.items()) + " }" if v else "{}"
    if isinstance(v, list | tuple):
        inner = indent + "    "
        items = [_value(x, inner, flat=True) for x in v]
        one_line = "[" + ", ".join(items) + "]"
        nested = any(isinstance(x, list | tuple | dict) for x in v)
        if flat or not nested or len(one_line) + len(indent) <= LINE - 12:
            return one_line
        return "[\n" + "".join(f"{inner}{x},\n" for x in items) + f"{indent}]"
    return _scalar(v)


def _emit(table: dict, name: str, out: list[str], aot: bool) -> None:
    literals, subtables = [], []
    for k, v in table.items():
        if isinstance(v, Inline):
            text = _value(v)
            if len(k) + len(text) + 3 <= LINE and "\n" not in text:
                literals.append((k, v))
            else:
                subtables.append((k, v, False))
        elif isinstance(v, dict):
            subtables.append((k, v, False))
        elif isinstance(v, list) and v and all(isinstance(x, Table) for x in v):
            subtables.extend((k, x, True) for x in v)
        else:
            literals.append((k, v))
    if aot:
        out.append(f"[[{name}]]")
    elif name and (literals or not subtables):
        out.append(f"[{name}]")
    for k, v in literals:
        out.append(f"{k} = {_value(v)}")
    for k, v, in_aot in subtables:
        if out and out[-1] != "":
            out.append("")
        _emit(v, f"{name}.{k}" if name else k, out, in_aot)


def value_text(v) -> str:
    """The TOML text that :func:`dumps` writes for a field value (used by the reference page)."""
    if isinstance(v, sig.Signal):
        return _value(_signal_out(v))
    if isinstance(v, np.ndarray):
        return _value(_matrix_out(v))
    if isinstance(v, tuple):
        return _value(_nums(v))
    if isinstance(v, float | int) and not isinstance(v, bool):
        return _value(_num(v))
    return _value(v)


# === shipped scenarios and the command line ======================================================


#: the scenario types that have a file form
FILE_KINDS = (Scenario, UnicycleScenario)


def _file_scenarios() -> dict[str, Scenario | UnicycleScenario]:
    """The registry's entries whose builder returns a scenario with a file form (quadrotor or
    unicycle); other scenario types are skipped by type."""
    from . import registry

    out = {}
    for name, (builder, _) in registry.SCENARIOS.items():
        sc = builder()
        if isinstance(sc, FILE_KINDS):
            out[name] = sc
    return out


def shipped() -> dict[str, Path]:
    """Registry name → its shipped file (``scenarios/files/NAME.toml``), for the quadrotor and
    unicycle scenarios."""
    return {name: SHIPPED_DIR / f"{name}.toml" for name in _file_scenarios()}


def export(directory: str | os.PathLike) -> list[Path]:
    """Write every quadrotor and unicycle scenario of the registry to ``directory/NAME.toml``;
    returns the paths."""
    directory = Path(directory)
    return [save(sc, directory / f"{name}.toml") for name, sc in _file_scenarios().items()]


def scenario_path(name: str) -> Path | None:
    """The file that a command-line scenario argument means, or None for a registry name: a
    registry name wins; otherwise an existing path, a ``.toml`` suffix or a path separator make it
    a file."""
    from . import registry

    if name in registry.SCENARIOS:
        return None
    p = Path(name)
    if p.suffix.lower() == ".toml" or p.exists() or "/" in name or os.sep in name:
        return p
    return None


def resolve(name: str) -> Scenario | UnicycleScenario:
    """The scenario that a command-line argument names: a shipped one or a file (:func:`load`)."""
    from . import registry

    path = scenario_path(name)
    if path is not None:
        return load(path)
    try:
        return registry.get(name)
    except ParameterError as exc:
        raise ParameterError(f"{exc}; nor is it a scenario file (a path to a .toml file)") from None


# === comparison ===================================================================================


def _same_number(a, b) -> bool:
    if isinstance(a, int | np.integer) and isinstance(b, int | np.integer):
        return int(a) == int(b)
    x, y = float(a), float(b)
    if math.isnan(x) or math.isnan(y):
        return math.isnan(x) and math.isnan(y)
    return x == y and math.copysign(1.0, x) == math.copysign(1.0, y)


def _is_num(v) -> bool:
    return isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool | np.bool_)


def difference(a, b, path: str = "scenario") -> str | None:
    """The first difference between two scenarios (or any parts of them) as ``"path: a vs b"``,
    or None if they are equal by value: dataclasses field by field, numpy arrays and signal
    parameters bit for bit (so 0.0 and −0.0 differ), signal descriptions, numbers by value (an
    int equals the float of the same value), containers by type and element."""
    if isinstance(a, sig.Signal) or isinstance(b, sig.Signal):
        if not (isinstance(a, sig.Signal) and isinstance(b, sig.Signal)):
            return f"{path}: {type(a).__name__} vs {type(b).__name__}"
        if a.params.shape != b.params.shape:
            return f"{path}.params: shape {a.params.shape} vs {b.params.shape}"
        if a.params.tobytes() != b.params.tobytes():
            c, j = (int(i) for i in np.argwhere(a.params.view(np.uint64) != b.params.view(np.uint64))[0])
            return f"{path}.params[{c}, {sig.SLOT_NAMES[j]}]: {a.params[c, j]!r} vs {b.params[c, j]!r}"
        if a.description != b.description:
            return f"{path}.description: {a.description!r} vs {b.description!r}"
        return None
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        if type(a) is not type(b):
            return f"{path}: {type(a).__name__} vs {type(b).__name__}"
        for f in dataclasses.fields(a):
            d = difference(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
            if d:
                return d
        return None
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        try:
            A, B = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        except (TypeError, ValueError):
            return f"{path}: {a!r} vs {b!r}"
        if A.shape != B.shape or A.tobytes() != B.tobytes():
            return f"{path}: {A.tolist()!r} vs {B.tolist()!r}"
        return None
    if isinstance(a, tuple | list) or isinstance(b, tuple | list):
        if type(a) is not type(b) or len(a) != len(b):
            return f"{path}: {a!r} vs {b!r}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            d = difference(x, y, f"{path}[{i}]")
            if d:
                return d
        return None
    if _is_num(a) and _is_num(b):
        return None if _same_number(a, b) else f"{path}: {a!r} vs {b!r}"
    if type(a) is not type(b) or a != b:
        return f"{path}: {a!r} vs {b!r}"
    return None
