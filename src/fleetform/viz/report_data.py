"""The data of the interactive report (:mod:`fleetform.viz.html`): a run's arrays read from a
result or from its netCDF dataset (:class:`_Run`), downsampled into the page's JSON payload
(compact number text), for quadrotors (3D) and unicycles (the plane)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

from ..geometry.rotations import angle_so3
from .palette import TAB10, TAB10_AGENTS

#: error panels: key, label (HTML text), unit
ERROR_KEYS = ("rho_e", "nu_e", "att_err", "omega_e")
#: the same for unicycles: heading error |φ_e| and rate error |ω_e| on SO(2)
UNICYCLE_ERROR_KEYS = ("rho_e", "nu_e", "phi_e", "omega_e")
#: plot panels (key, label as text, scale) and readout columns (key, header as HTML) of the page
PANELS = {
    "quadrotor": [("rho_e", "‖ρ_e‖ (m)"), ("nu_e", "‖ν_e‖ (m/s)"), ("att_err", "∠R_e (rad)"), ("omega_e", "‖ω_e‖ (rad/s)")],
    "unicycle": [("rho_e", "‖ρ_e‖ (m)"), ("nu_e", "‖ν_e‖ (m/s)"), ("phi_e", "|φ_e| (rad)"), ("omega_e", "|ω_e| (rad/s)")],
}  # fmt: skip
READOUT = {
    "quadrotor": [("rho_e", "‖ρ<sub>e</sub>‖ (m)"), ("nu_e", "‖ν<sub>e</sub>‖ (m/s)"), ("att_err", "∠R<sub>e</sub> (rad)"),
                  ("omega_e", "‖ω<sub>e</sub>‖ (rad/s)"), ("f", "f (N)")],
    "unicycle": [("rho_e", "‖ρ<sub>e</sub>‖ (m)"), ("nu_e", "‖ν<sub>e</sub>‖ (m/s)"), ("phi_e", "|φ<sub>e</sub>| (rad)"),
                 ("omega_e", "|ω<sub>e</sub>| (rad/s)"), ("F_L", "F<sub>L</sub> (N)"), ("F_R", "F<sub>R</sub> (N)")],
}  # fmt: skip
#: at most this many points per error curve (the cursor values use the frames themselves)
MAX_PLOT_POINTS = 2000
#: a large fleet's page: at most this many agent-frames (frames × agents) animated and agent-points
#: (points × agents) per error curve, so that the embedded data stays a few MB (a 200-agent run at the
#: defaults would embed ≈ 600 × 200 frames of 20 numbers, ≈ 20 MB); at least MIN_FRAMES frames and
#: MIN_PLOT_POINTS points are kept. Fleets up to SMALL_FLEET agents are not affected.
AGENT_FRAMES = 12_000
AGENT_POINTS = 40_000
MIN_FRAMES = 60
MIN_PLOT_POINTS = 200
SMALL_FLEET = 20


def budget(n: int, max_frames: int) -> tuple[int, int]:
    """(animated frames, points per error curve) of a page of ``n`` agents that asks for
    ``max_frames`` frames: ``max_frames`` and ``max(MAX_PLOT_POINTS, max_frames)`` up to
    :data:`SMALL_FLEET` agents, else lowered to :data:`AGENT_FRAMES` / :data:`AGENT_POINTS` per
    agent (never below :data:`MIN_FRAMES` / :data:`MIN_PLOT_POINTS`, never above what was asked)."""
    n = max(int(n), 1)
    if n <= SMALL_FLEET:
        return max_frames, max(MAX_PLOT_POINTS, max_frames)
    frames = min(max_frames, max(MIN_FRAMES, AGENT_FRAMES // n))
    points = min(MAX_PLOT_POINTS, max(MIN_PLOT_POINTS, AGENT_POINTS // n))
    return frames, max(points, frames)


# --- numbers as compact JSON -----------------------------------------------------------------------


class _Num:
    """An array to be written as nested JSON lists with ``fmt`` (non-finite values as ``null``)."""

    __slots__ = ("arr", "fmt")

    def __init__(self, arr, fmt: str):
        self.arr = np.asarray(arr, dtype=float)
        self.fmt = fmt


def _num_text(arr: np.ndarray, fmt: str) -> str:
    flat = [format(v, fmt) if math.isfinite(v) else "null" for v in arr.ravel().tolist()]
    if arr.ndim == 0:
        return flat[0]

    def nest(items: list[str], shape: tuple[int, ...]) -> str:
        if len(shape) == 1:
            return "[" + ",".join(items) + "]"
        step = len(items) // shape[0] if shape[0] else 0
        return (
            "[" + ",".join(nest(items[i * step : (i + 1) * step], shape[1:]) for i in range(shape[0])) + "]"
        )

    return nest(flat, arr.shape)


def _to_json(obj) -> str:
    """JSON text of plain data, numpy values and :class:`_Num`; non-finite floats become null."""
    if isinstance(obj, _Num):
        return _num_text(obj.arr, obj.fmt)
    if isinstance(obj, dict):
        return "{" + ",".join(f"{json.dumps(str(k))}:{_to_json(v)}" for k, v in obj.items()) + "}"
    if isinstance(obj, list | tuple):
        return "[" + ",".join(_to_json(v) for v in obj) + "]"
    if isinstance(obj, np.ndarray):
        return _to_json(obj.tolist())
    if isinstance(obj, bool | np.bool_):
        return "true" if obj else "false"
    if isinstance(obj, int | np.integer):
        return str(int(obj))
    if isinstance(obj, float | np.floating):
        v = float(obj)
        return repr(v) if math.isfinite(v) else "null"
    if obj is None:
        return "null"
    return json.dumps(str(obj))


def _script_safe(text: str) -> str:
    """JSON text that cannot end its ``<script>`` element: ``<`` only occurs inside JSON strings,
    where ``\\u003c`` means the same."""
    return text.replace("<", "\\u003c")


# --- the run, whatever it came from ----------------------------------------------------------------


@dataclasses.dataclass
class _Run:
    """The arrays and metadata a report needs (NED, time × agent × …)."""

    t: np.ndarray  # (T,)
    names: list[str]
    rho: np.ndarray  # (T, n, 3)
    R: np.ndarray  # (T, n, 3, 3)
    rho_r: np.ndarray  # (T, n, 3)
    f: np.ndarray  # (T, n)
    errors: dict  # ERROR_KEYS → (T, n)
    analysis: dict
    fault: dict | None
    scenario_name: str
    description: str
    integration: dict
    scenario: object | None  # for the formation frame and the parameters table, when known
    source: str
    vehicle: str = "quadrotor"  # or "unicycle": planar arrays, see _run_from_unicycle
    extra: dict = dataclasses.field(default_factory=dict)  # unicycle: phi, phi_r, F_L, F_R, sat, rho_f, phi_f


def _quiet(fn, *args):
    """fn(*args) without overflow warnings: a diverged run's norms overflow to inf (drawn as gaps)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return fn(*args)


def _is_unicycle_result(result) -> bool:
    return getattr(result, "vehicle", "quadrotor") == "unicycle"


def _run_from_unicycle(result, source: str = "simulation result") -> _Run:
    """The planar arrays of a UnicycleResult: ρ, ρ_r (T, n, 2), headings, wheel forces, ρ_f, φ_f."""
    sc = result.scenario
    integ = sc.integration
    keys = ("dt", "duration", "record_every", "e_max", "v_eps", "on_wheel_saturation")
    norms = _quiet(result.error_norms)

    def arr(x):
        return np.asarray(x, dtype=float)

    extra = {
        "phi": arr(result.phi), "phi_r": arr(result.phi_r), "F_L": arr(result.F_L), "F_R": arr(result.F_R),
        "sat": arr(result.wheel_saturated), "rho_f": arr(result.rho_f), "phi_f": arr(result.phi_f),
        "limits": [float(a.params.wheel_force_max) for a in sc.agents],
    }  # fmt: skip
    return _Run(
        t=arr(result.t), names=list(result.names), rho=arr(result.rho), R=None, rho_r=arr(result.rho_r), f=None,
        errors={k: arr(norms[k]) for k in UNICYCLE_ERROR_KEYS}, analysis=dict(result.analysis or {}),
        fault=result.fault, scenario_name=str(sc.name), description=str(sc.description),
        integration={k: getattr(integ, k) for k in keys}, scenario=sc, source=source, vehicle="unicycle",
        extra=extra,
    )  # fmt: skip


def _run_from_result(result) -> _Run:
    if _is_unicycle_result(result):
        return _run_from_unicycle(result)
    sc = result.scenario
    n = result.X.shape[1]
    agents = getattr(sc, "agents", None)
    names = [a.name for a in agents] if agents else [f"agent{i}" for i in range(n)]
    integ = getattr(sc, "integration", None)
    integration = {}
    if integ is not None:
        integration = {k: getattr(integ, k) for k in ("dt", "duration", "control", "hold", "record_every")}
    return _Run(
        t=np.asarray(result.t, dtype=float), names=names, rho=np.asarray(result.rho, dtype=float),
        R=np.asarray(result.R, dtype=float), rho_r=np.asarray(result.rho_r, dtype=float),
        f=np.asarray(result.f, dtype=float), errors=_quiet(result.error_norms), analysis=dict(result.analysis or {}),
        fault=result.fault, scenario_name=str(getattr(sc, "name", "custom")),
        description=str(getattr(sc, "description", "")), integration=integration, scenario=sc,
        source="simulation result",
    )  # fmt: skip


def _scenario_matching(attrs: dict):
    """The shipped scenario the file was made from, rebuilt from its name and integration
    attributes, if its ``scenario_sha256`` matches exactly; else None."""
    from ..errors import ParameterError
    from ..scenarios import registry
    from ..sim.dataset import scenario_sha256

    name, sha = attrs.get("scenario"), attrs.get("scenario_sha256")
    if not name or not sha:
        return None
    try:
        sc = registry.get(str(name))
        if scenario_sha256(sc) == sha:
            return sc
        sets = [f"{k}={int(attrs['seed'])}" for k in ("seed",) if "seed" in attrs]
        for key, conv in (("dt", float), ("duration", float), ("hold", int), ("record_every", int)):
            if key in attrs:
                sets.append(f"integration.{key}={conv(attrs[key])!r}")
        if "control" in attrs:
            sets.append(f"integration.control={attrs['control']!s}")
        sc = registry.override(sc, sets)
    except (ParameterError, KeyError, ValueError, TypeError):
        return None
    return sc if scenario_sha256(sc) == sha else None


def _run_from_dataset(ds, source: str) -> _Run:
    attrs = dict(ds.attrs)

    def arr(name):
        return np.asarray(ds[name].values, dtype=float)

    def loads(key):
        raw = attrs.get(key, "none")
        return None if raw in (None, "none", "") else json.loads(raw)

    rho_e, nu_e, om_e = arr("rho_e"), arr("nu_e"), arr("omega_e")
    errors = {
        "rho_e": _quiet(np.linalg.norm, rho_e, None, -1),
        "nu_e": _quiet(np.linalg.norm, nu_e, None, -1),
        "att_err": angle_so3(arr("R_e")) if "R_e" in ds else arr("att_err"),  # the file's is float32
        "omega_e": _quiet(np.linalg.norm, om_e, None, -1),
    }
    integration = {}
    for key in ("dt", "duration", "control", "hold", "record_every"):
        if key in attrs:
            v = attrs[key]
            integration[key] = v.item() if hasattr(v, "item") else v
    return _Run(
        t=np.asarray(ds["time"].values, dtype=float), names=[str(x) for x in ds["agent"].values],
        rho=arr("rho"), R=arr("R"), rho_r=arr("rho_r"), f=arr("f"), errors=errors,
        analysis=loads("analysis") or {}, fault=loads("fault"), scenario_name=str(attrs.get("scenario", "custom")),
        description=str(attrs.get("scenario_description", "")), integration=integration,
        scenario=_scenario_matching(attrs), source=source,
    )  # fmt: skip


# --- payload -------------------------------------------------------------------------------------


def _frame_indices(T: int, max_frames: int) -> np.ndarray:
    """At most ``max_frames`` sample indices, evenly spread, first and last included."""
    if T <= max_frames:
        return np.arange(T)
    return np.unique(np.round(np.linspace(0, T - 1, max_frames)).astype(np.int64))


def _colors(n: int) -> list[str]:
    """The agent colours of :mod:`fleetform.viz.plots` (tab10, viridis above 10 agents), as hex;
    matplotlib is imported for viridis only (:mod:`fleetform.viz.palette`)."""
    if n <= TAB10_AGENTS:
        return list(TAB10[:n])
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    cmap = colormaps["viridis"]
    return [to_hex(cmap(x)) for x in np.linspace(0.0, 0.9, n)]


def _formation_frames(scenario, t: np.ndarray):
    """(ρ_f (K, 3), R_f (K, 3, 3)) at the frame times, or None if the scenario has no formation."""
    from ..geometry.rotations import exp_so3

    formation = getattr(scenario, "formation", None)
    if formation is None:
        return None
    try:
        rho_f = np.array([formation.rho_f(float(tk)) for tk in t], dtype=float).reshape(len(t), 3)
        psi = np.array([formation.psi(float(tk))[0] for tk in t], dtype=float)
        axis = np.asarray(formation.axis, dtype=float)
        axis = axis / np.linalg.norm(axis)
    except (AttributeError, TypeError, ValueError, IndexError):
        return None
    return rho_f, exp_so3(psi[:, None] * axis[None, :])


def _edges(run: _Run) -> list:
    pos = {nm: i for i, nm in enumerate(run.names)}
    edges = []
    for e in run.analysis.get("edges", []) or []:
        a, b = e[0], e[1]
        if a in pos and b in pos:
            edges.append(
                [pos[a], pos[b], float(e[2]) if len(e) > 2 else None, float(e[3]) if len(e) > 3 else None]
            )
    return edges


def _panels(vehicle: str) -> list[dict]:
    out = [
        {"key": k, "label": label, "log": True, "series": [{"key": k, "dash": []}]}
        for k, label in PANELS[vehicle]
    ]
    return out


def _unicycle_payload(run: _Run, title: str, max_frames: int) -> dict:
    T = run.t.shape[0]
    frames, points = budget(len(run.names), max_frames)
    idx = _frame_indices(T, frames)
    pidx = _frame_indices(T, points)
    x = run.extra
    c, s = np.cos(x["phi_f"][idx]), np.sin(x["phi_f"][idx])
    z, o = np.zeros_like(c), np.ones_like(c)
    R_f = np.stack([c, -s, z, s, c, z, z, z, o], axis=-1)  # R(φ_f) in the plane's (x, y, z), row-major
    keys = (*UNICYCLE_ERROR_KEYS, "F_L", "F_R")
    series = {**run.errors, "F_L": x["F_L"], "F_R": x["F_R"]}
    panels = _panels("unicycle") + [
        {"key": "wheels", "label": "wheel forces F_L (solid), F_R (dashed) (N); limits ±F_max dotted", "log": False,
         "series": [{"key": "F_L", "dash": []}, {"key": "F_R", "dash": [5, 3]}], "limits": x["limits"]}
    ]  # fmt: skip
    return {
        "title": title,
        "vehicle": "unicycle",
        "scene": "plane",
        "scenario": run.scenario_name,
        "source": run.source,
        "names": run.names,
        "colors": _colors(len(run.names)),
        "t": _Num(run.t[idx], ".9g"),
        "rho": _Num(run.rho[idx], ".7g"),
        "phi": _Num(x["phi"][idx], ".6g"),
        "rho_r": _Num(run.rho_r[idx], ".7g"),
        "phi_r": _Num(x["phi_r"][idx], ".6g"),
        "sat": _Num(x["sat"][idx], ".1g"),
        "limits": x["limits"],
        "ferr": {k: _Num(series[k][idx], ".5g") for k in keys},
        "err": {"t": _Num(run.t[pidx], ".9g"), **{k: _Num(series[k][pidx].T, ".5g") for k in keys}},
        "panels": panels,
        "readout": [k for k, _ in READOUT["unicycle"]],
        "formation": {"rho_f": _Num(x["rho_f"][idx], ".7g"), "R_f": _Num(R_f, ".6g")},
        "edges": _edges(run),
        "fault": run.fault,
        "samples": int(T),
    }


def _payload(run: _Run, title: str, max_frames: int) -> dict:
    if run.vehicle == "unicycle":
        return _unicycle_payload(run, title, max_frames)
    T = run.t.shape[0]
    n = len(run.names)
    frames, points = budget(n, max_frames)
    idx = _frame_indices(T, frames)
    K = idx.size
    pidx = _frame_indices(T, points)
    tk = run.t[idx]
    formation = _formation_frames(run.scenario, tk) if run.scenario is not None else None
    return {
        "title": title,
        "vehicle": "quadrotor",
        "scene": "ned",
        "scenario": run.scenario_name,
        "source": run.source,
        "names": run.names,
        "colors": _colors(n),
        "t": _Num(tk, ".9g"),
        "rho": _Num(run.rho[idx], ".7g"),
        "R": _Num(run.R[idx].reshape(K, n, 9), ".5g"),
        "rho_r": _Num(run.rho_r[idx], ".7g"),
        "f": _Num(run.f[idx], ".5g"),
        "ferr": {k: _Num(run.errors[k][idx], ".5g") for k in ERROR_KEYS},
        "err": {"t": _Num(run.t[pidx], ".9g"), **{k: _Num(run.errors[k][pidx].T, ".5g") for k in ERROR_KEYS}},
        "panels": _panels("quadrotor"),
        "readout": [k for k, _ in READOUT["quadrotor"]],
        "formation": None
        if formation is None
        else {"rho_f": _Num(formation[0], ".7g"), "R_f": _Num(formation[1].reshape(K, 9), ".6g")},
        "edges": _edges(run),
        "fault": run.fault,
        "samples": int(T),
    }


# --- tables --------------------------------------------------------------------------------------
