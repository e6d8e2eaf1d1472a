"""A self-contained interactive HTML report of one run: one file, no network, opens offline.

:func:`write_html_report` writes a single ``.html`` file holding the (downsampled) run as embedded
JSON, a 3D view of the fleet with play/pause and a time slider, the error magnitudes ‖ρ_e‖, ‖ν_e‖,
∠R_e, ‖ω_e‖ per agent with a cursor at the current time, and the analysis of
:func:`fleetform.sim.run.check` as tables (agents, parameters and gains, law, graph edges, K̃ spectra
and condition numbers, thrust margins, fault diagnosis). :func:`report_from_netcdf` builds the same
report from a ``result.nc`` written by :func:`fleetform.sim.dataset.save_netcdf` (or by
:meth:`fleetform.unicycle.result.UnicycleResult.to_netcdf`).

Unicycle runs
-------------
A :class:`~fleetform.unicycle.result.UnicycleResult` gets the same page and controls
(``data.vehicle == "unicycle"``, ``data.scene == "plane"``): the robots in the plane z = 0, drawn
with the thesis's axes (x to the right, y up when seen from above; the default camera looks down
at a tilt), each as a body pointing along its heading φ with its two wheels (drawn red while a
wheel force is clipped at its limit) and a heading arrow; the reference point ρ_r as a ring with
an arrow along the reference heading φ_r; trails, the reference paths, the formation frame
(ρ_f, x_F, y_F from φ_f), the coupling edges; error plots ‖ρ_e‖, ‖ν_e‖, |φ_e|, |ω_e| and a linear
panel of the wheel forces F_L (solid), F_R (dashed) against ±wheel_force_max (dotted); and the
tables of :func:`fleetform.unicycle.run.check`'s analysis (realisation, v_r range, force bounds,
wheel limits and the wheel-force report, parameters and gains, initial state, graph, K̃).

The 3D view
-----------
Each agent is drawn as a ×-configuration quadrotor from its attitude R: two arms along
(e1 ± e2)/√2 of B with rotor rings, its heading (body x, R e1) as a coloured arrow and its thrust axis
(−e3 of B, −R e3) as a dark arrow; its reference point ρ_r as a ring joined to the vehicle by a
thin line (the position error), the travelled trail and the faint reference path; the formation
frame F (origin ρ_f, axes R_f e1, R_f e2, R_f e3 labelled x_F, y_F, z_F) with its path; and the
graph edges of ``analysis["edges"]`` as dashed lines between coupled agents. The NED data (x north,
y east, z down) are shown as east, north, up: **the vertical axis is the altitude −z** (as in
:func:`fleetform.viz.plots.plot_paths`), which the page says beside the view. Drag orbits, the wheel
zooms, a double click resets the view; the slider, the arrow keys and a click on the error plots
move in time.

Why a hand-written canvas-2D view and not plotly (or three.js)
--------------------------------------------------------------
The view is about 300 lines of plain JavaScript on a 2D ``<canvas>``: a camera (azimuth, elevation,
zoom), a mild perspective projection and painter's ordering. The alternatives were weighed:

- plotly's 3D traces (``scatter3d``) render only through WebGL. Headless and remote browsers, VMs,
  CI runners and locked-down machines often have no GPU, and Chromium is retiring the automatic
  software (SwiftShader) fallback for WebGL, so the same report can come up blank on the machines
  where people open CI artefacts. Its offline bundle (``plotly.min.js``) is also about 4.5 MB per
  report, and animating a fleet with a slider means re-sending traces (``Plotly.restyle``/frames)
  for every step, which is slow for tens of agents.
- three.js (and every other 3D scene library) is WebGL as well.
- No good library draws an animated 3D fleet offline without WebGL; the geometry needed here (line
  segments, rings, arrows, a grid) is small enough to project by hand, which also gives exact
  screen positions for testing (``window.fleetformReport.agentScreenPositions()``).

So the report needs no runtime dependency, works in any browser with a 2D canvas, and stays small
(the data dominate: about 15 numbers per agent and frame).

Page interface (stable ids, for users' scripts and the browser test)
-------------------------------------------------------------------
``#view`` (the 3D canvas), ``#play`` (play/pause button), ``#slider`` (frame index 0..nframes−1),
``#time`` (current time text), ``#speed``, ``#trails``, ``#reset-view``, ``#plots`` (error plots
canvas), ``#readout`` (current values per agent), ``#tables``, ``#fleetform-data`` (the JSON), and
``window.fleetformReport = {nframes, setFrame(k), frame(), time(), play(), pause(), playing(),
agentScreenPositions(), camera, data}``. ``document.body.dataset.ready`` is ``"1"`` once drawn.

Files are written atomically: a temporary file in the same directory, then :func:`os.replace`.
"""

from __future__ import annotations

import dataclasses
import html
import json
import math
import re
from pathlib import Path

import numpy as np

from .._atomic import write_text

__all__ = ["report_from_netcdf", "write_html_report"]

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
        "att_err": arr("att_err"),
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
    """The agent colours of :mod:`fleetform.viz.plots` (tab10, viridis above 10 agents), as hex."""
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    if n <= 10:
        cmap = colormaps["tab10"]
        return [to_hex(cmap(i % 10)) for i in range(n)]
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
    idx = _frame_indices(T, max_frames)
    pidx = _frame_indices(T, max(MAX_PLOT_POINTS, max_frames))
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
    idx = _frame_indices(T, max_frames)
    K = idx.size
    pidx = _frame_indices(T, max(MAX_PLOT_POINTS, max_frames))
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


def _f(x) -> str:
    """A number for a table cell: 4 significant digits, ∞, NaN; other values as text."""
    if isinstance(x, bool | np.bool_):
        return "yes" if x else "no"
    if isinstance(x, int | np.integer):
        return str(int(x))
    if isinstance(x, float | np.floating):
        v = float(x)
        if math.isnan(v):
            return "NaN"
        if math.isinf(v):
            return "∞" if v > 0 else "−∞"
        return f"{v:.4g}"
    if isinstance(x, list | tuple | np.ndarray):
        return (
            ", ".join(_f(v) for v in np.asarray(x).ravel().tolist())
            if np.asarray(x).dtype != object
            else str(x)
        )
    return str(x)


def _matrix(M) -> str:
    """Square matrix: ``c I``, ``diag(a, b, …)`` or its rows."""
    M = np.asarray(M, dtype=float)
    if M.ndim != 2 or M.shape[0] != M.shape[1]:
        return _f(M)
    d = np.diag(M)
    if np.array_equal(M, np.diag(d)):
        return f"{_f(d[0])} I" if np.all(d == d[0]) else f"diag({_f(d)})"
    return "[" + "; ".join(_f(r) for r in M) + "]"


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _table(headers: list[str], rows: list[list[str]], tid: str, raw: bool = False) -> str:
    head = "".join(f"<th>{h if raw else _e(h)}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{_e(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f'<div class="scroll"><table id="{tid}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>'


def _tables(run: _Run) -> str:
    if run.vehicle == "unicycle":
        return _unicycle_tables(run)
    a = run.analysis
    out = ["<h2>Run</h2>" + _table(["item", "value"], _run_rows(run), "table-run")]
    # fault
    if run.fault is not None:
        rows = [[str(k), _f(v)] for k, v in run.fault.items()]
        out.append('<h2 class="bad">Fault diagnosis</h2>' + _table(["item", "value"], rows, "table-fault"))
    # agents: thrust margins and errors
    fr, tb, tm = (a.get(k) for k in ("f_r_min", "thrust_bound", "thrust_margin"))
    rows = []
    for i, nm in enumerate(run.names):
        fin = {k: run.errors[k][-1, i] for k in ERROR_KEYS}
        peak = {k: np.nanmax(run.errors[k][:, i]) if np.isfinite(run.errors[k][:, i]).any() else np.nan
                for k in ERROR_KEYS}  # fmt: skip
        row = [nm]
        for seq in (fr, tb, tm):
            seq = None if seq is None else np.asarray(seq, dtype=float).ravel()
            row.append(_f(seq[i]) if seq is not None and i < seq.size else "—")
        row += [f"{_f(fin[k])} / {_f(peak[k])}" for k in ERROR_KEYS]
        rows.append(row)
    heads = ["agent", "f<sub>r</sub><sup>min</sup> (N)", "thrust bound (N)", "thrust margin (N)",
             "‖ρ<sub>e</sub>‖ final / peak (m)", "‖ν<sub>e</sub>‖ final / peak (m/s)",
             "∠R<sub>e</sub> final / peak (rad)", "‖ω<sub>e</sub>‖ final / peak (rad/s)"]  # fmt: skip
    out.append(
        "<h2>Agents: thrust margins and errors</h2>"
        '<p class="note">Thrust margin = f<sub>r</sub><sup>min</sup> − bound; the sufficient condition for f &gt; 0 '
        "and f<sub>d3</sub> &gt; 0 is a margin ≥ 0 (ERRATA.md (4.19), Findings).</p>"
        + _table(heads, rows, "table-agents", raw=True)
    )
    # parameters and gains
    agents = getattr(run.scenario, "agents", None) if run.scenario is not None else None
    if agents:
        rows = []
        for ag in agents:
            p, g = ag.params, ag.gains
            rows.append([ag.name, _f(p.mass), _matrix(p.inertia), _f(p.g), _f(g.k_rho), _matrix(g.K_nu), _f(g.kappa),
                         _f(g.k_s), _matrix(g.K_omega), _f(g.p)])  # fmt: skip
        heads = ["agent", "m (kg)", "J (kg m²)", "g (m/s²)", "k<sub>ρ</sub>", "K<sub>ν</sub>", "κ", "k<sub>s</sub>",
                 "K<sub>ω</sub>", "p"]  # fmt: skip
        out.append("<h2>Parameters and gains</h2>" + _table(heads, rows, "table-params", raw=True))
    else:
        out.append(
            '<h2>Parameters and gains</h2><p class="note" id="table-params">Not stored in the data file, and '
            "no shipped scenario with the same scenario_sha256 was found.</p>"
        )
    out += _coupling_tables(a)
    known = {"agents", "f_r_min", "thrust_bound", "thrust_margin"}
    out += _rest_table(a, known)
    return "\n".join(out)


#: analysis keys shown by the coupling tables
COUPLING_KEYS = {"law", "edges", "components", "equal_position_velocity_gains"} | {
    f"K_tilde_{k}_{w}" for k in ("rho", "nu") for w in ("spectrum", "condition")
}


def _rest_table(a: dict, known: set) -> list[str]:
    """The analysis entries no other table shows, and a note when there is no analysis at all."""
    out = []
    rest = [[str(k), _f(v) if not isinstance(v, dict) else json.dumps(v, default=str)]
            for k, v in a.items() if k not in known | COUPLING_KEYS]  # fmt: skip
    if rest:
        out.append("<h3>Other analysis</h3>" + _table(["key", "value"], rest, "table-other"))
    if not a:
        out.append('<p class="note">No analysis recorded (run without check).</p>')
    return out


def _coupling_tables(a: dict) -> list[str]:
    """Law, connected components, graph edges and the K̃ spectra of the analysis."""
    out = []
    rows = [["law", str(a.get("law", "—"))]]
    if "components" in a:
        rows.append(
            ["connected components", "; ".join("{" + ", ".join(map(str, c)) + "}" for c in a["components"])]
        )
    if "equal_position_velocity_gains" in a:
        rows.append(["k̃_ρ = k̃_ν on every edge", _f(bool(a["equal_position_velocity_gains"]))])
    out.append("<h2>Coupling</h2>" + _table(["item", "value"], rows, "table-law"))
    edges = a.get("edges", []) or []
    if edges:
        rows = [[str(e[0]), str(e[1]), _f(e[2]), _f(e[3])] for e in edges]
        out.append(
            f"<h3>Graph edges ({len(edges)})</h3>"
            + _table(
                ["agent i", "agent j", "k̃<sub>ρ,ij</sub>", "k̃<sub>ν,ij</sub>"], rows, "table-edges", raw=True
            )
        )
    else:
        out.append('<h3>Graph edges</h3><p class="note" id="table-edges">none (independent agents)</p>')
    rows = []
    for key, label in (("rho", "K̃_ρ"), ("nu", "K̃_ν")):
        if f"K_tilde_{key}_spectrum" in a or f"K_tilde_{key}_condition" in a:
            rows.append(
                [label, _f(a.get(f"K_tilde_{key}_spectrum", [])), _f(a.get(f"K_tilde_{key}_condition", "—"))]
            )
    if rows:
        out.append(
            "<h3>K̃ spectra</h3>" + _table(["matrix", "eigenvalues", "condition number"], rows, "table-ktilde")
        )
    return out


def _run_rows(run: _Run) -> list[list[str]]:
    a = run.analysis
    rows = [["scenario", run.scenario_name], ["description", run.description or "—"], ["data", run.source],
            ["agents", str(len(run.names))], ["law", str(a.get("law", "—"))]]  # fmt: skip
    if run.vehicle == "unicycle":
        ctl = getattr(run.scenario, "controller", None)
        rows.append(["realisation", str(a.get("realisation", getattr(ctl, "realisation", "—")))])
        if ctl is not None and ctl.realisation == "offaxle":
            rows.append(["controller.offaxle_distance (m)", _f(ctl.offaxle_distance)])
    rows += [["recorded samples", str(run.t.shape[0])],
             ["time span (s)", f"{_f(run.t[0])} … {_f(run.t[-1])}" if run.t.size else "—"]]  # fmt: skip
    for k, v in run.integration.items():
        rows.append([f"integration.{k}", _f(v)])
    rows.append(["complete", "yes" if run.fault is None else "no (fault, see below)"])
    if "wheel_saturated" in a:
        rows.append(["wheel forces clipped at their limits", _f(bool(a["wheel_saturated"]))])
    return rows


def _per_agent(a: dict, key: str, i: int) -> str:
    seq = a.get(key)
    if seq is None:
        return "—"
    seq = np.asarray(seq, dtype=float).ravel()
    return _f(seq[i]) if i < seq.size else "—"


def _unicycle_tables(run: _Run) -> str:
    """The tables of a unicycle run: the analysis of :func:`fleetform.unicycle.run.check` and the
    wheel-force report of :func:`fleetform.unicycle.run.run`."""
    a = run.analysis
    out = ["<h2>Run</h2>" + _table(["item", "value"], _run_rows(run), "table-run")]
    if run.fault is not None:
        rows = [[str(k), _f(v)] for k, v in run.fault.items()]
        out.append('<h2 class="bad">Fault diagnosis</h2>' + _table(["item", "value"], rows, "table-fault"))
    keys = UNICYCLE_ERROR_KEYS
    rows = []
    for i, nm in enumerate(run.names):
        fin = {k: run.errors[k][-1, i] for k in keys}
        peak = {k: np.nanmax(run.errors[k][:, i]) if np.isfinite(run.errors[k][:, i]).any() else np.nan
                for k in keys}  # fmt: skip
        row = [nm, f"{_per_agent(a, 'v_r_min', i)} … {_per_agent(a, 'v_r_max', i)}",
               f"{_per_agent(a, 'omega_r_min', i)} … {_per_agent(a, 'omega_r_max', i)}",
               _per_agent(a, "f_r_abs_max", i), _per_agent(a, "reference_wheel_force_max", i),
               _per_agent(a, "input_bound", i), _per_agent(a, "force_bound", i), _per_agent(a, "wheel_force_limit", i)]  # fmt: skip
        row += [f"{_f(fin[k])} / {_f(peak[k])}" for k in keys]
        rows.append(row)
    heads = ["agent", "v<sub>r</sub> range (m/s)", "ω<sub>r</sub> range (rad/s)", "|f<sub>r</sub>| max (N)",
             "reference wheel force max (N)", "‖û‖ bound (m/s²)", "force bound (N)", "wheel limit (N)",
             "‖ρ<sub>e</sub>‖ final / peak (m)", "‖ν<sub>e</sub>‖ final / peak (m/s)",
             "|φ<sub>e</sub>| final / peak (rad)", "|ω<sub>e</sub>| final / peak (rad/s)"]  # fmt: skip
    out.append(
        "<h2>Agents: reference, force bounds and errors</h2>"
        '<p class="note">v<sub>r</sub> must stay &gt; 0 (flatness (3.13)); the reference wheel force must stay '
        "within the wheel limit (3.11); force bound: the largest |f| the law can ask (backstepping: "
        "m(‖ρ̈<sub>r</sub>‖ + ‖û‖); τ has no a-priori bound).</p>"
        + _table(heads, rows, "table-agents", raw=True)
    )
    wheel = a.get("wheel") or {}
    if wheel:
        rows = []
        for nm in run.names:
            w = wheel.get(nm, {})
            first = w.get("first_saturation")
            rows.append([nm, _f(w.get("limit", "—")), _f(w.get("peak_demand", "—")), _f(w.get("peak_time", "—")),
                         _f(w.get("saturated_steps", "—")), _f(w.get("saturated_time", "—")),
                         "never" if first is None else _f(first)])  # fmt: skip
        heads = ["agent", "limit F<sub>max</sub> (N)", "peak demand (N)", "at t (s)", "clipped steps",
                 "clipped time (s)", "first clipping at t (s)"]  # fmt: skip
        out.append(
            "<h2>Wheel forces</h2>"
            '<p class="note">Demanded wheel forces ½(f ∓ τ/b) (3.11) against |F<sub>L</sub>|, |F<sub>R</sub>| ≤ '
            "F<sub>max</sub>; beyond it they are clipped (or the run stops, integration.on_wheel_saturation).</p>"
            + _table(heads, rows, "table-wheels", raw=True)
        )
    agents = getattr(run.scenario, "agents", None) if run.scenario is not None else None
    if agents:
        rows = []
        for ag in agents:
            p, g = ag.params, ag.gains
            rows.append([ag.name, _f(p.mass), _f(p.inertia), _f(p.wheel_base), _f(p.wheel_radius),
                         _f(p.wheel_force_max), _f(g.k_rho), _matrix(g.K_nu), _f(g.c_R), _f(g.c_omega),
                         "linear" if g.p is None else _f(g.p)])  # fmt: skip
        heads = ["agent", "m (kg)", "J (kg m²)", "b (m)", "r<sub>w</sub> (m)", "F<sub>max</sub> (N)", "k<sub>ρ</sub>",
                 "K<sub>ν</sub>", "c<sub>R</sub>", "c<sub>ω</sub>", "p"]  # fmt: skip
        out.append("<h2>Parameters and gains</h2>" + _table(heads, rows, "table-params", raw=True))
    init = a.get("initial_state") or {}
    if init:
        rows = [[nm, _f(v.get("rho")), _f(v.get("phi")), _f(v.get("v")), _f(v.get("omega")), _f(v.get("theta_d"))]
                for nm, v in init.items()]  # fmt: skip
        heads = ["agent", "ρ (m)", "φ (rad)", "v (m/s)", "ω (rad/s)", "θ<sub>d</sub> (rad)"]
        out.append("<h3>Initial state</h3>" + _table(heads, rows, "table-initial", raw=True))
    out += _coupling_tables(a)
    known = {"agents", "realisation", "v_r_min", "v_r_max", "omega_r_min", "omega_r_max", "f_r_abs_max",
             "reference_wheel_force_max", "wheel_force_limit", "input_bound", "force_bound", "initial_state",
             "wheel", "wheel_saturated"}  # fmt: skip
    out += _rest_table(a, known)
    return "\n".join(out)


# --- page ----------------------------------------------------------------------------------------

_CSS = r"""
:root { --fg:#1d2330; --muted:#5b6475; --line:#d9dee7; --bg:#ffffff; --panel:#f6f8fb; --bad:#b3261e; }
* { box-sizing: border-box; }
body { margin: 0; font: 14px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; color: var(--fg); background: var(--bg); }
header { padding: 12px 20px 6px; border-bottom: 1px solid var(--line); }
h1 { font-size: 20px; margin: 0 0 2px; }
h2 { font-size: 16px; margin: 22px 0 6px; }
h3 { font-size: 14px; margin: 16px 0 6px; }
.sub, .note { color: var(--muted); margin: 2px 0; }
.bad { color: var(--bad); }
#fault-banner { margin: 8px 0 4px; padding: 6px 10px; border: 1px solid var(--bad); border-radius: 6px; color: var(--bad); background: #fdf0ef; }
main { display: grid; grid-template-columns: minmax(0, 3fr) minmax(0, 2fr); gap: 14px; padding: 12px 20px; }
@media (max-width: 900px) { main { grid-template-columns: minmax(0, 1fr); } }
.card { background: var(--panel); border: 1px solid var(--line); border-radius: 8px; padding: 8px; min-width: 0; }
#view { display: block; width: 100%; height: min(68vh, 620px); min-height: 320px; border-radius: 6px; cursor: grab; touch-action: none; }
#view.dragging { cursor: grabbing; }
#plots { display: block; width: 100%; height: min(68vh, 620px); min-height: 320px; cursor: crosshair; }
.controls { display: flex; flex-wrap: wrap; align-items: center; gap: 8px 12px; margin-top: 8px; }
#slider { flex: 1 1 240px; min-width: 160px; }
#time { font-variant-numeric: tabular-nums; min-width: 15em; }
button { font: inherit; padding: 3px 12px; border: 1px solid #9aa4b5; border-radius: 5px; background: #fff; cursor: pointer; }
button:hover { background: #eef2f8; }
#play { min-width: 5.5em; font-weight: 600; }
#legend { display: flex; flex-wrap: wrap; gap: 4px 12px; margin-top: 6px; color: var(--muted); font-size: 12px; }
#legend span.sw { display: inline-block; width: 10px; height: 10px; border-radius: 2px; margin-right: 4px; vertical-align: -1px; }
#tables { padding: 0 20px 30px; }
.scroll { max-height: 26em; overflow: auto; border: 1px solid var(--line); border-radius: 6px; display: inline-block; max-width: 100%; }
table { border-collapse: collapse; font-size: 13px; }
th, td { padding: 3px 10px; border-bottom: 1px solid var(--line); text-align: left; vertical-align: top; font-variant-numeric: tabular-nums; }
th { background: #eef1f6; position: sticky; top: 0; }
#readout-wrap { max-height: 12em; overflow: auto; margin-top: 8px; }
#readout td, #readout th { padding: 1px 8px; font-size: 12px; }
"""

_JS = r"""
(function () {
  "use strict";
  const D = JSON.parse(document.getElementById("fleetform-data").textContent);
  const K = D.t.length, N = D.names.length;
  // scene coordinates (right, forward, up when the camera is at azimuth 0): NED as east, north, up;
  // the unicycles' plane as x, y, 0 (the thesis's axes: x to the right, y up when seen from above)
  const PLANE = D.scene === "plane";
  const enu = PLANE
    ? (p) => (p && p[0] !== null && p[1] !== null ? [p[0], p[1], 0] : null)
    : (p) => (p && p[0] !== null && p[1] !== null && p[2] !== null ? [p[1], p[0], -p[2]] : null);
  const P = D.rho.map((fr) => fr.map(enu));
  const PR = D.rho_r.map((fr) => fr.map(enu));
  const F = D.formation ? D.formation.rho_f.map(enu) : null;
  const $ = (id) => document.getElementById(id);
  const view = $("view"), ctx = view.getContext("2d");
  const plots = $("plots"), pctx = plots.getContext("2d");
  const slider = $("slider"), playBtn = $("play"), timeEl = $("time"), speedSel = $("speed");
  const trailsBox = $("trails");
  let k = 0, playing = false, simT = K ? D.t[0] : 0, lastTs = null;

  // --- scene extent and sizes ---
  const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  const grow = (p) => { if (!p || !isFinite(p[0] + p[1] + p[2])) return; for (let c = 0; c < 3; c++) { lo[c] = Math.min(lo[c], p[c]); hi[c] = Math.max(hi[c], p[c]); } };
  // the scene box: the references and the formation centre, then the vehicles that stay within
  // ten times that box of it (a diverging run's last samples would shrink the picture to a point;
  // they are still drawn, off the box, and the wheel zooms out)
  PR.forEach((fr) => fr.forEach(grow)); if (F) F.forEach(grow);
  for (let c = 0; c < 3; c++) if (!(hi[c] >= lo[c])) { lo[c] = 0; hi[c] = 0; }
  const rc = [0, 1, 2].map((c) => 0.5 * (lo[c] + hi[c]));
  const rr = Math.max(1, 0.5 * Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]));
  P.forEach((fr) => fr.forEach((p) => { if (p && Math.hypot(p[0] - rc[0], p[1] - rc[1], p[2] - rc[2]) <= 10 * rr) grow(p); }));
  const center = [0, 1, 2].map((c) => 0.5 * (lo[c] + hi[c]));
  const radius = Math.max(0.5, 0.5 * Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]));
  let L = 0.06 * radius;
  if (N > 1 && K) {
    let dmin = Infinity; const r0 = PR[0], m = Math.min(N, 200);
    for (let i = 0; i < m; i++) for (let j = i + 1; j < m; j++) if (r0[i] && r0[j]) dmin = Math.min(dmin, Math.hypot(r0[i][0] - r0[j][0], r0[i][1] - r0[j][1], r0[i][2] - r0[j][2]));
    if (dmin > 0 && isFinite(dmin)) L = Math.min(L, 0.3 * dmin);
  }
  L = Math.max(L, 0.01 * radius);
  const niceStep = (x) => { const e = Math.pow(10, Math.floor(Math.log10(x))), m = x / e; return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * e; };
  // a square ground grid under the whole scene, at its lowest altitude
  const gridHalf = 0.5 * Math.max(hi[0] - lo[0], hi[1] - lo[1], radius);
  const gridStep = niceStep(gridHalf / 3);
  const ge0 = Math.floor((center[0] - gridHalf) / gridStep) * gridStep, ge1 = Math.ceil((center[0] + gridHalf) / gridStep) * gridStep;
  const gn0 = Math.floor((center[1] - gridHalf) / gridStep) * gridStep, gn1 = Math.ceil((center[1] + gridHalf) / gridStep) * gridStep;

  // --- camera ---
  const HOME = PLANE ? { az: 0, el: 1.1, zoom: 1 } : { az: 0.6, el: 0.45, zoom: 1 };
  const cam = Object.assign({}, HOME);
  let W = 1, H = 1, Rt, Up, Fw;
  function basis() {
    const ca = Math.cos(cam.az), sa = Math.sin(cam.az), ce = Math.cos(cam.el), se = Math.sin(cam.el);
    Rt = [ca, -sa, 0]; Fw = [ce * sa, ce * ca, -se]; Up = [se * sa, se * ca, ce];
  }
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  function project(p) {
    const d = [p[0] - center[0], p[1] - center[1], p[2] - center[2]];
    const dist = 4 * radius, z = dot(d, Fw), s = dist / (dist + z);
    const scale = (0.45 * Math.min(W, H) / radius) * cam.zoom * s;
    return [W / 2 + dot(d, Rt) * scale, H / 2 - dot(d, Up) * scale, z, s];
  }
  function fit(c) {
    const r = c.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(r.width * dpr)), h = Math.max(1, Math.round(r.height * dpr));
    const changed = c.width !== w || c.height !== h;
    if (changed) { c.width = w; c.height = h; }
    return [Math.max(1, r.width), Math.max(1, r.height), dpr, changed];
  }
  const add = (a, b, s) => [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]];
  function seg(g, a, b) { if (!a || !b) return; const p = project(a), q = project(b); g.beginPath(); g.moveTo(p[0], p[1]); g.lineTo(q[0], q[1]); g.stroke(); }
  function arrow(g, a, dir, len, color, width) {
    const b = add(a, dir, len), p = project(a), q = project(b);
    g.strokeStyle = color; g.fillStyle = color; g.lineWidth = width;
    g.beginPath(); g.moveTo(p[0], p[1]); g.lineTo(q[0], q[1]); g.stroke();
    const dx = q[0] - p[0], dy = q[1] - p[1], l = Math.hypot(dx, dy);
    if (l < 3) return;
    const ux = dx / l, uy = dy / l, h = Math.min(8, 0.35 * l);
    g.beginPath(); g.moveTo(q[0], q[1]); g.lineTo(q[0] - h * ux + 0.5 * h * uy, q[1] - h * uy - 0.5 * h * ux);
    g.lineTo(q[0] - h * ux - 0.5 * h * uy, q[1] - h * uy + 0.5 * h * ux); g.closePath(); g.fill();
  }
  const col = PLANE
    ? (R9, j) => (R9 && R9[j] !== null ? [R9[j], R9[3 + j], R9[6 + j]] : null)
    : (R9, j) => enu([R9[j], R9[3 + j], R9[6 + j]]);

  function drawView() {
    const [w, h, dpr] = fit(view); W = w; H = h; basis();
    const g = ctx; g.setTransform(dpr, 0, 0, dpr, 0, 0);
    const bg = g.createLinearGradient(0, 0, 0, H); bg.addColorStop(0, "#fbfcfe"); bg.addColorStop(1, "#e9eef5");
    g.fillStyle = bg; g.fillRect(0, 0, W, H);
    // ground grid at the lowest altitude
    g.strokeStyle = "#c9d1dd"; g.lineWidth = 1; g.setLineDash([]);
    const z0 = lo[2], eps = 1e-6 * gridStep;
    for (let x = ge0; x <= ge1 + eps; x += gridStep) seg(g, [x, gn0, z0], [x, gn1, z0]);
    for (let y = gn0; y <= gn1 + eps; y += gridStep) seg(g, [ge0, y, z0], [ge1, y, z0]);
    if (!K) return;
    // paths: formation centre and references (faint), trails up to now
    g.lineWidth = 1; g.setLineDash([4, 4]);
    if (F) { g.strokeStyle = "rgba(90,90,90,0.45)"; poly(g, F, K - 1, (fr) => fr); }
    for (let i = 0; i < N; i++) { g.strokeStyle = hexA(D.colors[i], 0.45); poly(g, PR, K - 1, (fr) => fr[i]); }
    g.setLineDash([]);
    if (trailsBox.checked) for (let i = 0; i < N; i++) { g.strokeStyle = hexA(D.colors[i], 0.75); g.lineWidth = 1.6; poly(g, P, k, (fr) => fr[i]); }
    // graph edges between coupled agents
    g.strokeStyle = "rgba(60,60,80,0.55)"; g.lineWidth = 1.2; g.setLineDash([6, 4]);
    for (const e of D.edges) seg(g, P[k][e[0]], P[k][e[1]]);
    g.setLineDash([]);
    // formation frame
    if (F && F[k]) {
      const Rf = D.formation.R_f[k], o = F[k], len = Math.max(3 * L, 0.18 * radius);
      const names = ["x_F", "y_F", "z_F"], cols = ["#b03a2e", "#1e8449", "#2c3e90"];
      for (let j = 0; j < (PLANE ? 2 : 3); j++) {
        const a = col(Rf, j); if (!a) continue;
        arrow(g, o, a, len, cols[j], 2);
        const q = project(add(o, a, len * 1.12)); g.fillStyle = cols[j]; g.font = "12px sans-serif"; g.fillText(names[j], q[0] + 2, q[1] - 2);
      }
      const q = project(o); g.fillStyle = "#333"; g.beginPath(); g.arc(q[0], q[1], 3, 0, 2 * Math.PI); g.fill();
    }
    // shadows on the ground: where each agent is above the grid (robots in the plane are on it)
    if (!PLANE) for (let i = 0; i < N; i++) {
      const c = P[k][i]; if (!c) continue;
      const gp = [c[0], c[1], z0], q = project(gp);
      g.strokeStyle = "rgba(80,90,110,0.25)"; g.lineWidth = 1; seg(g, c, gp);
      g.fillStyle = "rgba(60,70,90,0.25)"; g.beginPath(); g.ellipse(q[0], q[1], 5, 2.5, 0, 0, 2 * Math.PI); g.fill();
    }
    // agents, far first
    const order = [];
    for (let i = 0; i < N; i++) if (P[k][i]) order.push([project(P[k][i])[2], i]);
    order.sort((a, b) => b[0] - a[0]);
    for (const [, i] of order) (PLANE ? drawRobot : drawAgent)(g, i);
    axesTriad(g);
  }
  function poly(g, arr, upto, pick) {
    g.beginPath(); let pen = false;
    for (let j = 0; j <= upto; j++) { const p = pick(arr[j]); if (!p) { pen = false; continue; } const q = project(p); if (pen) g.lineTo(q[0], q[1]); else { g.moveTo(q[0], q[1]); pen = true; } }
    g.stroke();
  }
  function hexA(hex, a) { const v = parseInt(hex.slice(1), 16); return `rgba(${(v >> 16) & 255},${(v >> 8) & 255},${v & 255},${a})`; }
  function drawAgent(g, i) {
    const c = P[k][i], r = PR[k][i], R9 = D.R[k][i], color = D.colors[i];
    if (r) { // reference ring and error line
      g.strokeStyle = hexA(color, 0.9); g.lineWidth = 1; seg(g, c, r);
      const q = project(r); g.lineWidth = 1.5; g.beginPath(); g.arc(q[0], q[1], Math.max(3, 0.5 * L * q[3] * scalePx()), 0, 2 * Math.PI); g.stroke();
    }
    const e1 = col(R9, 0), e2 = col(R9, 1), e3 = col(R9, 2);
    if (!e1 || !e2 || !e3) return;
    const s2 = Math.SQRT1_2, a1 = add(e1, e2, 1).map((x) => x * s2), a2 = add(e1, e2, -1).map((x) => x * s2);
    const ends = [add(c, a1, L), add(c, a1, -L), add(c, a2, L), add(c, a2, -L)];
    g.strokeStyle = "#2b2f36"; g.lineWidth = 2.5; seg(g, ends[0], ends[1]); seg(g, ends[2], ends[3]);
    const rr = Math.max(2.5, 0.38 * L * scalePx() * project(c)[3]);
    for (const p of ends) { const q = project(p); g.fillStyle = hexA(color, 0.35); g.strokeStyle = color; g.lineWidth = 1.5; g.beginPath(); g.arc(q[0], q[1], rr, 0, 2 * Math.PI); g.fill(); g.stroke(); }
    arrow(g, c, e1, 1.5 * L, color, 2.5);            // heading: body x
    arrow(g, c, e3.map((x) => -x), 1.8 * L, "#222", 1.5); // thrust axis: -e3 of B
    const q = project(c); g.fillStyle = color; g.beginPath(); g.arc(q[0], q[1], 3, 0, 2 * Math.PI); g.fill();
    if (N <= 12) { g.fillStyle = "#222"; g.font = "12px sans-serif"; g.fillText(D.names[i], q[0] + 6, q[1] + 14); }
  }
  function drawRobot(g, i) {
    const c = P[k][i], r = PR[k][i], color = D.colors[i], ph = D.phi[k][i], phr = D.phi_r[k][i];
    if (r) { // reference ring, its heading, and the error line
      g.strokeStyle = hexA(color, 0.9); g.lineWidth = 1; seg(g, c, r);
      const q = project(r); g.lineWidth = 1.5; g.beginPath(); g.arc(q[0], q[1], Math.max(3, 0.5 * L * q[3] * scalePx()), 0, 2 * Math.PI); g.stroke();
      if (phr !== null) arrow(g, r, [Math.cos(phr), Math.sin(phr), 0], 1.2 * L, hexA(color, 0.8), 1.2);
    }
    if (!c || ph === null) return;
    const hd = [Math.cos(ph), Math.sin(ph), 0], lt = [-Math.sin(ph), Math.cos(ph), 0];
    const at = (a, b) => add(add(c, hd, a * L), lt, b * L);
    // body: a pentagon pointing along the heading (body x)
    const body = [at(-0.8, -0.6), at(0.5, -0.6), at(0.95, 0), at(0.5, 0.6), at(-0.8, 0.6)].map(project);
    g.fillStyle = hexA(color, 0.35); g.strokeStyle = color; g.lineWidth = 1.5; g.beginPath();
    body.forEach((q, m) => (m ? g.lineTo(q[0], q[1]) : g.moveTo(q[0], q[1]))); g.closePath(); g.fill(); g.stroke();
    // wheels: left at +y of B, right at -y of B; red while a wheel force is clipped at its limit
    g.strokeStyle = D.sat[k][i] ? "#d62728" : "#2b2f36"; g.lineWidth = 4;
    seg(g, at(-0.4, 0.75), at(0.4, 0.75)); seg(g, at(-0.4, -0.75), at(0.4, -0.75));
    arrow(g, c, hd, 1.6 * L, color, 2.5); // heading
    const q = project(c); g.fillStyle = color; g.beginPath(); g.arc(q[0], q[1], 3, 0, 2 * Math.PI); g.fill();
    if (N <= 12) { g.fillStyle = "#222"; g.font = "12px sans-serif"; g.fillText(D.names[i], q[0] + 6, q[1] + 14); }
  }
  function scalePx() { return (0.45 * Math.min(W, H) / radius) * cam.zoom; }
  function axesTriad(g) {
    const ox = 46, oy = H - 40, len = 26;
    const lab = PLANE ? [["x", [1, 0, 0]], ["y", [0, 1, 0]]] : [["E", [1, 0, 0]], ["N", [0, 1, 0]], ["Up (−z)", [0, 0, 1]]];
    g.font = "11px sans-serif"; g.lineWidth = 1.5;
    for (const [name, v] of lab) {
      const x = ox + len * dot(v, Rt), y = oy - len * dot(v, Up);
      g.strokeStyle = "#444"; g.beginPath(); g.moveTo(ox, oy); g.lineTo(x, y); g.stroke(); g.fillStyle = "#333"; g.fillText(name, x + 3, y - 2);
    }
  }

  // --- error plots: curves cached, cursor drawn per frame ---
  // panels: {key, label, log, series: [{key, dash}], limits}: log scales for the error magnitudes,
  // a linear one (symmetric about 0, covering the limits ±limits[i]) for the unicycles' wheel forces
  const PANELS = D.panels, NP = PANELS.length;
  const ET = D.err.t, t0 = K ? D.t[0] : 0, t1 = K ? D.t[K - 1] : 1;
  const values = (pn, keep) => { const out = []; for (const sr of pn.series) for (const s of D.err[sr.key]) for (const v of s) if (v !== null && isFinite(v) && keep(v)) out.push(v); return out; };
  const ranges = PANELS.map((pn) => {
    if (!pn.log) {
      let m = 0; for (const v of values(pn, () => true)) m = Math.max(m, Math.abs(v));
      for (const l of pn.limits || []) if (l !== null && isFinite(l)) m = Math.max(m, Math.abs(l));
      if (!(m > 0)) m = 1;
      return { log: false, a: -1.08 * m, b: 1.08 * m };
    }
    let mn = Infinity, mx = -Infinity;
    const pos = values(pn, (v) => v > 0);
    if (!pos.length) return { log: false, a: 0, b: 1 };
    pos.sort((x, y) => x - y);
    // top: the largest value, but at most 1000 × the 98th percentile (a run that diverges in
    // its last samples keeps a readable axis; those samples are drawn at the top edge)
    mn = pos[0]; mx = Math.min(pos[pos.length - 1], 1e3 * pos[Math.floor(0.98 * (pos.length - 1))]);
    mn = Math.max(mn, mx * 1e-12);
    let a = Math.floor(Math.log10(mn)), b = Math.ceil(Math.log10(mx)); if (b <= a) b = a + 1;
    return { log: true, a, b };
  });
  let cache = null, PW = 1, PH = 1;
  const ML = 56, MR = 10, MT = 18, MB = 20;
  const px = (t) => ML + ((t - t0) / (t1 > t0 ? t1 - t0 : 1)) * (PW - ML - MR);
  const pbox = (j) => { const h = PH / NP; return [j * h + MT, h - MT - MB]; };
  const py = (j, v) => {
    const [top, hh] = pbox(j), r = ranges[j];
    if (v === null || !(r.log ? v > 0 : isFinite(v))) return null;
    const u = r.log ? (Math.log10(v) - r.a) / (r.b - r.a) : (v - r.a) / (r.b - r.a);
    return top + (1 - Math.min(1.05, Math.max(-0.05, u))) * hh;
  };
  function buildCache(dpr) {
    cache = document.createElement("canvas"); cache.width = plots.width; cache.height = plots.height;
    const g = cache.getContext("2d"); g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.fillStyle = "#ffffff"; g.fillRect(0, 0, PW, PH); g.font = "11px sans-serif";
    PANELS.forEach((pn, j) => {
      const [top, hh] = pbox(j), r = ranges[j], label = pn.label;
      g.strokeStyle = "#d0d6df"; g.lineWidth = 1; g.strokeRect(ML, top, PW - ML - MR, hh);
      g.fillStyle = "#222"; g.fillText(label, ML, top - 5);
      g.fillStyle = "#555";
      if (r.log) {
        const every = Math.max(1, Math.ceil((r.b - r.a) / 5));
        for (let d = r.a; d <= r.b; d += every) { const y = py(j, Math.pow(10, d)); g.strokeStyle = "#eceff4"; g.beginPath(); g.moveTo(ML, y); g.lineTo(PW - MR, y); g.stroke(); g.fillText("1e" + d, 6, y + 4); }
      } else {
        const ys = niceStep((r.b - r.a) / 4);
        for (let v = Math.ceil(r.a / ys) * ys; v <= r.b + 1e-9 * ys; v += ys) { const y = py(j, v); g.strokeStyle = v === 0 ? "#b8c0cc" : "#eceff4"; g.beginPath(); g.moveTo(ML, y); g.lineTo(PW - MR, y); g.stroke(); g.fillText(+v.toPrecision(4) + "", 6, y + 4); }
      }
      const xs = niceStep(Math.max(t1 - t0, 1e-9) / 6);
      for (let t = Math.ceil(t0 / xs) * xs; t <= t1 + 1e-9; t += xs) { const x = px(t); g.strokeStyle = "#eceff4"; g.beginPath(); g.moveTo(x, top); g.lineTo(x, top + hh); g.stroke(); g.fillStyle = "#555"; g.fillText(+t.toPrecision(6) + "", x - 6, top + hh + 13); }
      if (D.fault && isFinite(D.fault.time)) { const x = px(D.fault.time); g.strokeStyle = "#b3261e"; g.setLineDash([5, 4]); g.beginPath(); g.moveTo(x, top); g.lineTo(x, top + hh); g.stroke(); g.setLineDash([]); }
      g.save(); g.beginPath(); g.rect(ML, top, PW - ML - MR, hh); g.clip();
      (pn.limits || []).forEach((l, i) => { // limits ±l, dotted in the agent's colour
        if (l === null || !isFinite(l)) return;
        g.strokeStyle = hexA(D.colors[i], 0.8); g.lineWidth = 1; g.setLineDash([2, 3]);
        for (const v of [l, -l]) { const y = py(j, v); g.beginPath(); g.moveTo(ML, y); g.lineTo(PW - MR, y); g.stroke(); }
        g.setLineDash([]);
      });
      for (const sr of pn.series) D.err[sr.key].forEach((s, i) => {
        g.strokeStyle = D.colors[i]; g.lineWidth = N > 10 ? 0.8 : 1.4; g.setLineDash(sr.dash || []); g.beginPath(); let pen = false;
        for (let m = 0; m < s.length; m++) { const y = py(j, s[m]); if (y === null) { pen = false; continue; } const x = px(ET[m]); if (pen) g.lineTo(x, y); else { g.moveTo(x, y); pen = true; } }
        g.stroke(); g.setLineDash([]);
      });
      g.restore();
    });
    g.fillStyle = "#555"; g.fillText("t (s)", 8, PH - 6);
  }
  function drawPlots() {
    const [w, h, dpr, changed] = fit(plots); PW = w; PH = h;
    if (changed || !cache) buildCache(dpr);
    const g = pctx; g.setTransform(1, 0, 0, 1, 0, 0); g.drawImage(cache, 0, 0); g.setTransform(dpr, 0, 0, dpr, 0, 0);
    if (!K) return;
    const x = px(D.t[k]);
    PANELS.forEach((pn, j) => {
      const [top, hh] = pbox(j);
      g.strokeStyle = "#111"; g.lineWidth = 1; g.beginPath(); g.moveTo(x, top); g.lineTo(x, top + hh); g.stroke();
      for (const sr of pn.series) {
        const vals = D.ferr[sr.key][k];
        for (let i = 0; i < N; i++) { const y = py(j, vals[i]); if (y === null) continue; g.fillStyle = D.colors[i]; g.beginPath(); g.arc(x, y, 3, 0, 2 * Math.PI); g.fill(); }
      }
    });
  }

  // --- readout of the current values ---
  const fmt = (v) => (v === null || v === undefined ? "—" : Math.abs(v) >= 1e4 || (Math.abs(v) < 1e-3 && v !== 0) ? v.toExponential(2) : v.toFixed(4));
  const rbody = $("readout").querySelector("tbody"), cells = [];
  for (let i = 0; i < Math.min(N, 200); i++) {
    const tr = document.createElement("tr"), nm = document.createElement("td");
    nm.innerHTML = '<span class="sw"></span>'; nm.firstChild.style.cssText = "display:inline-block;width:9px;height:9px;margin-right:4px;background:" + D.colors[i];
    nm.appendChild(document.createTextNode(D.names[i])); tr.appendChild(nm);
    const row = []; for (let c = 0; c < D.readout.length; c++) { const td = document.createElement("td"); tr.appendChild(td); row.push(td); }
    rbody.appendChild(tr); cells.push(row);
  }
  function updateReadout() {
    if (!K) return;
    cells.forEach((row, i) => { D.readout.forEach((key, c) => { const src = D.ferr[key] || D[key]; row[c].textContent = fmt(src[k][i]); }); });
  }

  // --- legend ---
  const leg = $("legend");
  for (let i = 0; i < Math.min(N, 24); i++) { const s = document.createElement("span"); s.innerHTML = '<span class="sw"></span>'; s.firstChild.style.background = D.colors[i]; s.appendChild(document.createTextNode(D.names[i])); leg.appendChild(s); }
  if (N > 24) leg.appendChild(document.createTextNode(`… ${N - 24} more`));
  const gl = document.createElement("span"); gl.textContent = `grid ${+gridStep.toPrecision(3)} m`; leg.appendChild(gl);

  // --- time and playback ---
  function redraw() { drawView(); drawPlots(); }
  function setFrame(j, fromPlay) {
    j = Math.max(0, Math.min(K - 1, Math.round(Number(j)) || 0));
    k = j; slider.value = String(j);
    if (!fromPlay) simT = D.t[k];
    timeEl.textContent = K ? `t = ${D.t[k].toFixed(3)} s of ${D.t[K - 1].toFixed(3)} s (frame ${k + 1}/${K})` : "no samples";
    updateReadout(); redraw();
  }
  function tick(ts) {
    if (!playing) return;
    if (lastTs === null) lastTs = ts;
    simT += ((ts - lastTs) / 1000) * Number(speedSel.value); lastTs = ts;
    let j = k; while (j < K - 1 && D.t[j + 1] <= simT) j++;
    if (j !== k) setFrame(j, true);
    if (k >= K - 1) pause(); else requestAnimationFrame(tick);
  }
  function play() {
    if (playing || K < 2) return;
    if (k >= K - 1) setFrame(0);
    playing = true; simT = D.t[k]; lastTs = null;
    playBtn.textContent = "Pause"; playBtn.setAttribute("aria-pressed", "true");
    requestAnimationFrame(tick);
  }
  function pause() { playing = false; playBtn.textContent = "Play"; playBtn.setAttribute("aria-pressed", "false"); }
  playBtn.addEventListener("click", () => (playing ? pause() : play()));
  slider.addEventListener("input", () => setFrame(slider.value));
  trailsBox.addEventListener("change", redraw);
  $("reset-view").addEventListener("click", () => { Object.assign(cam, HOME); redraw(); });
  // orbit, zoom
  let drag = null;
  view.addEventListener("pointerdown", (ev) => { drag = [ev.clientX, ev.clientY]; view.setPointerCapture(ev.pointerId); view.classList.add("dragging"); });
  view.addEventListener("pointermove", (ev) => {
    if (!drag) return;
    cam.az += (ev.clientX - drag[0]) * 0.01; cam.el = Math.max(-1.55, Math.min(1.55, cam.el + (ev.clientY - drag[1]) * 0.01));
    drag = [ev.clientX, ev.clientY]; drawView();
  });
  const endDrag = () => { drag = null; view.classList.remove("dragging"); };
  view.addEventListener("pointerup", endDrag); view.addEventListener("pointercancel", endDrag);
  view.addEventListener("wheel", (ev) => { ev.preventDefault(); cam.zoom = Math.max(0.2, Math.min(20, cam.zoom * Math.exp(-ev.deltaY * 0.0015))); drawView(); }, { passive: false });
  view.addEventListener("dblclick", () => { Object.assign(cam, HOME); drawView(); });
  // seek from the error plots
  let seeking = false;
  const seek = (ev) => { const r = plots.getBoundingClientRect(), t = t0 + ((ev.clientX - r.left - ML) / Math.max(1, PW - ML - MR)) * (t1 - t0); let j = 0; while (j < K - 1 && D.t[j + 1] <= t) j++; if (j < K - 1 && t - D.t[j] > D.t[j + 1] - t) j++; setFrame(j); };
  plots.addEventListener("pointerdown", (ev) => { seeking = true; plots.setPointerCapture(ev.pointerId); seek(ev); });
  plots.addEventListener("pointermove", (ev) => { if (seeking) seek(ev); });
  plots.addEventListener("pointerup", () => { seeking = false; });
  document.addEventListener("keydown", (ev) => {
    if (ev.target && ["INPUT", "SELECT", "BUTTON"].includes(ev.target.tagName)) return;
    if (ev.key === " ") { ev.preventDefault(); playing ? pause() : play(); }
    else if (ev.key === "ArrowRight") setFrame(k + 1); else if (ev.key === "ArrowLeft") setFrame(k - 1);
  });
  if (window.ResizeObserver) new ResizeObserver(() => redraw()).observe(view); else window.addEventListener("resize", redraw);

  window.fleetformReport = {
    nframes: K, data: D, camera: cam,
    setFrame: (j) => { setFrame(j); return k; }, frame: () => k, time: () => D.t[k],
    play, pause, playing: () => playing,
    agentScreenPositions: () => { basis(); return P[k].map((p, i) => { if (!p) return null; const q = project(p); return { name: D.names[i], x: q[0], y: q[1] }; }); },
  };
  setFrame(0);
  document.body.dataset.ready = "1";
})();
"""

_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="fleetform __VERSION__">
<link rel="icon" href="data:,">
<title>__TITLE__</title>
<style>__CSS__</style>
</head>
<body>
<header>
<h1>__TITLE__</h1>
<p class="sub">__SUBTITLE__</p>
__FAULT__
</header>
<main>
<section class="card" aria-label="3D view">
<canvas id="view" role="img" aria-label="__VIEWLABEL__"></canvas>
<div class="controls">
<button id="play" type="button" aria-pressed="false">Play</button>
<input id="slider" type="range" min="0" max="__KMAX__" step="1" value="0" aria-label="time (frame)">
<span id="time"></span>
<label>speed <select id="speed">
<option value="0.25">0.25×</option><option value="0.5">0.5×</option><option value="1" selected>1×</option>
<option value="2">2×</option><option value="4">4×</option><option value="10">10×</option>
</select></label>
<label><input id="trails" type="checkbox" checked> trails</label>
<button id="reset-view" type="button">Reset view</button>
</div>
<div id="legend"></div>
<p class="note">__VIEWNOTE__ Drag to orbit, wheel to zoom, double-click to reset; space plays, ← → step.</p>
</section>
<section class="card" aria-label="error plots">
<canvas id="plots" role="img" aria-label="error magnitudes over time per agent; click to seek"></canvas>
<div id="readout-wrap"><table id="readout"><thead><tr><th>agent</th>__READOUT__</tr></thead>
<tbody></tbody></table></div>
<p class="note">__PLOTNOTE__; values at the recorded samples (__NPLOT__ points per curve); the cursor and the table
follow the current time. Click or drag on the plots to seek.</p>
</section>
</main>
<section id="tables">
__TABLES__
<p class="note">__FOOTER__</p>
</section>
<script type="application/json" id="fleetform-data">__DATA__</script>
<script>__JS__</script>
</body>
</html>
"""


VIEW_NOTES = {
    "quadrotor": (
        "Inertial frame NED (x north, y east, z down), shown as east, north, up: <b>the vertical axis is the "
        "altitude −z</b>. Each agent: ×-frame from R, coloured arrow = heading (body x), dark arrow = thrust axis "
        "(−e3 of B); ring = reference point ρ<sub>r</sub>, joined to the vehicle; dashed lines = graph edges; "
        "x<sub>F</sub>, y<sub>F</sub>, z<sub>F</sub> = formation frame at ρ<sub>f</sub>."
    ),
    "unicycle": (
        "The robots' plane (z = 0) with the thesis's axes: <b>x to the right, y up</b> when seen from above (the "
        "default view looks down at a tilt; headings φ turn from x towards y). Each robot: body pointing along "
        "its heading (body x), coloured arrow = heading, dark bars = wheels (red while a wheel force is clipped at "
        "its limit), drawn at a schematic size; ring = reference point ρ<sub>r</sub> with an arrow along the "
        "reference heading φ<sub>r</sub>, joined to the robot; dashed lines = graph edges; x<sub>F</sub>, "
        "y<sub>F</sub> = formation frame at ρ<sub>f</sub>."
    ),
}
VIEW_LABELS = {"quadrotor": "3D view of the fleet", "unicycle": "view of the robots in the plane"}
PLOT_NOTES = {"quadrotor": "Log scale", "unicycle": "Errors on log scales, wheel forces on a linear scale"}


def _build_html(run: _Run, title: str | None = None, max_frames: int = 600) -> str:
    """The report page as text (see the module doc)."""
    from .._version import __version__

    if not isinstance(max_frames, int | np.integer) or isinstance(max_frames, bool) or max_frames < 2:
        raise ValueError(f"max_frames: must be an integer ≥ 2, got {max_frames!r}")
    if run.t.shape[0] == 0:
        raise ValueError("the result has no recorded samples; nothing to report")
    title = title if title is not None else f"fleetform: {run.scenario_name}"
    data = _payload(run, title, int(max_frames))
    K = data["t"].arr.shape[0]
    nplot = data["err"]["t"].arr.shape[0]
    law = run.analysis.get("law", "—")
    if run.vehicle == "unicycle":
        law = (
            f"{law} · {run.analysis.get('realisation', getattr(run.scenario.controller, 'realisation', '—'))}"
        )
    sub = (
        f"scenario {run.scenario_name} · law {law} · {len(run.names)} agent{'s' if len(run.names) != 1 else ''} · "
        f"t = {run.t[0]:.4g} … {run.t[-1]:.4g} s · {K} frames of {run.t.shape[0]} samples"
    )
    fault = ""
    if run.fault is not None:
        fl = run.fault
        who = f" (agent {fl.get('agent')})" if fl.get("agent") else ""
        fault = (
            f'<p id="fault-banner">Run stopped by a fault at t = {_f(fl.get("time"))} s{who}: '
            f"{_e(fl.get('what'))}. The data end there.</p>"
        )
    footer = (
        f"Generated by fleetform {__version__} from a {run.source}. Self-contained: no network access; "
        "the data are embedded in this file (element #fleetform-data)."
    )
    parts = {
        "VERSION": _e(__version__),
        "TITLE": _e(title),
        "SUBTITLE": _e(sub),
        "FAULT": fault,
        "CSS": _CSS,
        "KMAX": str(K - 1),
        "NPLOT": str(nplot),
        "VIEWNOTE": VIEW_NOTES[run.vehicle],
        "VIEWLABEL": VIEW_LABELS[run.vehicle],
        "PLOTNOTE": PLOT_NOTES[run.vehicle],
        "READOUT": "".join(f"<th>{h}</th>" for _, h in READOUT[run.vehicle]),
        "TABLES": _tables(run),
        "FOOTER": _e(footer),
        "DATA": _script_safe(_to_json(data)),
        "JS": _JS,
    }
    return re.sub(r"__([A-Z]+)__", lambda m: parts.get(m.group(1), m.group(0)), _PAGE)


def write_html_report(result, path, title: str | None = None, max_frames: int = 600) -> Path:
    """Write the interactive report of a :class:`~fleetform.sim.result.SimResult` or a
    :class:`~fleetform.unicycle.result.UnicycleResult` (robots in the plane) to ``path``
    (one self-contained HTML file, atomically; parent directories are created). At most
    ``max_frames`` evenly spread samples are animated (first and last included); the error plots
    use up to ``max(2000, max_frames)``. Returns the path."""
    path = Path(path)
    write_text(path, _build_html(_run_from_result(result), title, max_frames))
    return path


def report_from_netcdf(nc_path, html_path, title: str | None = None, max_frames: int = 600) -> Path:
    """The same report from a ``result.nc`` of :func:`fleetform.sim.dataset.save_netcdf` (or of
    :meth:`~fleetform.unicycle.result.UnicycleResult.to_netcdf`, which holds its scenario).

    The file holds every array the report draws and the analysis, but not the scenario: the
    formation frame (ρ_f, R_f) and the parameters/gains table are shown when a shipped scenario of
    the same name, with the file's integration settings and seed, has exactly the file's
    ``scenario_sha256``; otherwise the page says they are not stored. Returns ``html_path``."""
    from ..sim.dataset import load_netcdf

    nc_path = Path(nc_path)
    ds = load_netcdf(nc_path)
    if ds.attrs.get("vehicle") == "unicycle":  # the file rebuilds the whole result, scenario included
        from ..unicycle.result import unicycle_result_from_dataset

        run = _run_from_unicycle(
            unicycle_result_from_dataset(ds, str(nc_path)), f"netCDF file {nc_path.name}"
        )
    else:
        run = _run_from_dataset(ds, f"netCDF file {nc_path.name}")
    html_path = Path(html_path)
    write_text(html_path, _build_html(run, title, max_frames))
    return html_path
