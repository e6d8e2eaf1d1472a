"""The tables of the interactive report (:mod:`fleetform.viz.html`): the scenario's analysis —
agents, parameters and gains, the law and graph, K̃ spectra, thrust or wheel-force margins,
the fault — as HTML."""

from __future__ import annotations

import html
import json
import math

import numpy as np

from .report_data import ERROR_KEYS, UNICYCLE_ERROR_KEYS, _Run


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
        "and f<sub>d3</sub> &gt; 0 is a margin ≥ 0 (docs/thesis-errata.md (4.19), Findings).</p>"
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
    f"K_tilde_{k}_{w}" for k in ("rho", "nu") for w in ("spectrum", "condition", "spectrum_complete")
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
    if "K_tilde_nu_spectrum_complete" in a:
        whole = bool(a["K_tilde_nu_spectrum_complete"])
        rows.append(
            ["K̃ spectra", "every eigenvalue" if whole else "extreme eigenvalues only (sparse, large fleet)"]
        )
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
