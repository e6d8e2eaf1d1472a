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

import re
from functools import cache
from importlib.resources import files
from pathlib import Path

import numpy as np

from .._atomic import write_text
from .report_data import (
    READOUT,
    _payload,
    _Run,
    _run_from_dataset,
    _run_from_result,
    _run_from_unicycle,
    _script_safe,
    _to_json,
)
from .report_tables import _e, _f, _tables

__all__ = ["report_from_netcdf", "write_html_report"]


@cache
def asset(name: str) -> str:
    """The text of a report asset (package data ``fleetform/viz/assets/NAME``: the page template
    ``report.html``, its style ``report.css`` and its script ``report.js``)."""
    return files(__package__).joinpath("assets", name).read_text(encoding="utf-8")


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
        "CSS": asset("report.css"),
        "KMAX": str(K - 1),
        "NPLOT": str(nplot),
        "VIEWNOTE": VIEW_NOTES[run.vehicle],
        "VIEWLABEL": VIEW_LABELS[run.vehicle],
        "PLOTNOTE": PLOT_NOTES[run.vehicle],
        "READOUT": "".join(f"<th>{h}</th>" for _, h in READOUT[run.vehicle]),
        "TABLES": _tables(run),
        "FOOTER": _e(footer),
        "DATA": _script_safe(_to_json(data)),
        "JS": asset("report.js"),
    }
    return re.sub(r"__([A-Z]+)__", lambda m: parts.get(m.group(1), m.group(0)), asset("report.html"))


def write_html_report(result, path, title: str | None = None, max_frames: int = 600) -> Path:
    """Write the interactive report of a :class:`~fleetform.sim.result.SimResult` or a
    :class:`~fleetform.unicycle.result.UnicycleResult` (robots in the plane) to ``path``
    (one self-contained HTML file, atomically; parent directories are created). At most
    ``max_frames`` evenly spread samples are animated (first and last included); the error plots
    use up to ``max(2000, max_frames)``; above 20 agents both are lowered to keep the page a few MB
    (:func:`fleetform.viz.report_data.budget`). Returns the path."""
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
