"""Writing scenario files (the second half of :mod:`fleetform.scenarios.files`): each signal in
the friendliest form that rebuilds it bit for bit, matrices as a number when they are number·I,
floats as ``repr``; :func:`save` writes atomically."""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path

import numpy as np
from pydantic import BaseModel

from .._atomic import write_text
from ..coupling.graph import Coupling
from ..errors import ParameterError
from ..reference import signals as sig
from ..sim.model import Scenario
from ..unicycle import model as U
from ..unicycle.model import UnicycleScenario
from . import schema as S
from .reader import _ERROR_KEYS, _STATE_KEYS, _TERM_SLOTS, HEADER, _signal
from .schema_network import network_out
from .schema_sensing import hardware_out, sensing_out
from .toml_text import LINE, _value

__all__ = ["Inline", "Table", "dumps", "save", "value_text"]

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
    # the same hardware on every agent (more than one) goes to [defaults.hardware]
    hws = [None if a.hardware is None else hardware_out(a.hardware) for a in sc.agents]
    shared_hw = len(hws) > 1 and hws[0] is not None and all(repr(h) == repr(hws[0]) for h in hws)
    if shared_hw:
        out.setdefault("defaults", Table())["hardware"] = Table(hws[0])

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
        if a.hardware is not None and not shared_hw:
            d["hardware"] = Table(hardware_out(a.hardware))
        agents.append(d)
    out["agents"] = agents
    if sc.safety is not None:
        out["safety"] = Table(
            {f.name: _num(getattr(sc.safety, f.name)) for f in dataclasses.fields(sc.safety)}
        )
    if sc.network is not None:
        out["network"] = Table(network_out(sc.network))
    if sc.sensing is not None:
        out["sensing"] = _tables(sensing_out(sc.sensing))
    return out


def _tables(d: dict) -> Table:
    """``d`` with its nested tables written under headers (``[sensing.imu]``)."""
    return Table({k: _tables(v) if isinstance(v, dict) else v for k, v in d.items()})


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
