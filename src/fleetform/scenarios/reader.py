"""Reading scenario files (the first half of :mod:`fleetform.scenarios.files`): TOML text in,
validated against :mod:`fleetform.scenarios.schema`, frozen scenario objects out; every problem
one ParameterError line naming the file, the field and the value."""

from __future__ import annotations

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
from pydantic import BaseModel, ValidationError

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
from .schema_network import network_from_model
from .schema_sensing import hardware_from_model, sensing_from_model
from .toml_text import _value

__all__ = ["load", "loads"]

HEADER = "# fleetform scenario file; every field is described in docs/scenario-files.md\n"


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
        if msg.startswith(f"{source}: "):  # already says where (the reader's own _err): as it is
            raise ParameterError(msg) from None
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
    shared_hw = model.defaults.hardware if model.defaults is not None else None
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
        if am.hardware is not None:
            with _at(source, f"{at}.", nm):
                kw["hardware"] = hardware_from_model(am.hardware, nm)
        elif shared_hw is not None:
            with _at(source, "defaults.", nm):
                kw["hardware"] = hardware_from_model(shared_hw, nm)
        agents.append(Agent(**kw))

    skw = {k: v for k, v in model.given().items() if k in ("description", "seed")}
    if model.safety is not None:
        skw["safety"] = SafetyFilter(**model.safety.given())
    if model.sensing is not None:
        with _at(source, "sensing."):
            sensing = sensing_from_model(model.sensing)
        with _at(source, ""):
            sensing.validate(integration.dt, integration.duration)
        skw["sensing"] = sensing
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
