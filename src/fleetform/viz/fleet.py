"""Fleet figures of thesis Section 4.3 from a :class:`~fleetform.sim.result.SimResult`.

- :func:`plot_error_magnitudes` (Figure 4.3): per agent, over time, the magnitudes of the
  generalized coordinates ‖ρ̃_i‖, ‖ν̃_i‖ (4.62), of the tracking errors ‖ρ_i,e‖, ‖ν_i,e‖ (4.90), the
  attitude error angle ∠R_i,e and ‖ω_i,e‖.
- :func:`plot_fleet_paths` (Figures 4.4, 4.6, 4.7): 3D paths of the formation frame origin ρ_f(t),
  every agent's reference ρ_i,r and the agent ρ_i, start markers, and the formation shape at a few
  instants (segments between coupled agents; for an uncoupled fleet between agents in order).
- :func:`plot_tracking_vs_coupling` (Figure 4.5): per agent ‖ρ_i,e‖ (4.90a) and the coupling error
  ‖ρ_i,ε‖ (4.89a), and the fleet's shape error RMS (:func:`~fleetform.analysis.metrics.shape_error_rms`).
- :func:`fleet_figures`: all three into a directory.

Each ``plot_*`` function writes ``<stem>.png`` and ``<stem>.pdf`` atomically with the writer of
:mod:`fleetform.viz.plots` and returns their paths; ``path`` is the stem (a trailing ``.png`` or
``.pdf`` is dropped, other dots are kept). The matching ``*_figure`` function returns the
:class:`matplotlib.figure.Figure` without writing anything (Agg canvas, no pyplot).

Every data line carries a ``gid`` ``"<quantity>:<agent>"`` (``rho_tilde``, ``nu_tilde``, ``rho_e``,
``nu_e``, ``att_err``, ``omega_e``, ``rho_eps``, ``rho``, ``rho_r``), or ``"shape_rms"``,
``"rho_f"``, ``"shape:<k>"`` / ``"shape_r:<k>"`` (actual / reference shape at sample ``k``), so the
plotted data can be read back from the Figure.

Coupling: the scenario's graph (edges with k̃_ρ > 0 or k̃_ν > 0) unless its law is ``"none"``; then
the fleet is uncoupled, ρ̃ = ρ_e, ν̃ = ν_e and ρ_i,ε = 0, and the panels say "no coupling".
NED positions are drawn as east, north, up (−z), a right-handed picture with altitude upward.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..analysis.metrics import agent_coupling_errors, generalized_coordinates, shape_error_rms
from ..coupling.graph import Coupling, edge_pairs
from .decimate import envelope, path
from .plots import (
    DEFAULT_FORMATS,
    LEGEND_MAX_AGENTS,
    SUPTITLE_LINE_IN,
    agent_colors,
    agent_names,
    enu,
    figure_title,
    fixed_layout,
    formation_centre,
    save_figure,
    title_lines,
)

__all__ = [
    "coupled_pairs",
    "error_magnitudes_figure",
    "fleet_figures",
    "fleet_paths_figure",
    "plot_error_magnitudes",
    "plot_fleet_paths",
    "plot_tracking_vs_coupling",
    "tracking_vs_coupling_figure",
]

NO_COUPLING = "no coupling"


# --- helpers -------------------------------------------------------------------------------------


def _coupling(result) -> Coupling:
    """The coupling that acted in the run: the scenario's, or none for law "none" / no scenario."""
    c = getattr(result.scenario, "coupling", None)
    if not isinstance(c, Coupling) or c.law == "none":
        return Coupling()
    return c


def coupled_pairs(result) -> list[tuple[int, int]]:
    """Agent index pairs (i, j) of the coupling edges that act (k̃_ρ > 0 or k̃_ν > 0); empty when
    the fleet is uncoupled (law "none")."""
    c = _coupling(result)
    return [(i, j) for i, j, kr, kn in edge_pairs(c, agent_names(result)) if kr > 0.0 or kn > 0.0]


def _stem(path) -> Path:
    p = Path(path)
    return p.with_suffix("") if p.suffix.lower() in (".png", ".pdf") else p


def _new_figure(figsize) -> Figure:
    """A figure without a layout engine: each figure places its panels with :func:`fixed_layout`
    (margins in inches, widened to the measured y axes), which costs a fraction of the constrained
    layout's two passes over every text (tests/viz/test_layout.py checks the result)."""
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def _mark_fault(ax, result) -> None:
    if result.fault is not None:
        ax.axvline(result.fault["time"], color="red", ls="--", lw=1.0, gid="fault")


def _agent_lines(ax, t, y, names, colors, key) -> None:
    """One curve per agent; a curve equal to an earlier one (the pair's symmetric coupling error)
    is drawn dashed on top of it and the panel says which ones are identical."""
    many = len(names) > LEGEND_MAX_AGENTS
    same: list[str] = []
    for i, nm in enumerate(names):
        twin = None if many else _identical_to(y, i)
        ax.plot(*envelope(t, y[:, i]), color=colors[i], lw=0.7 if many else 1.3, label=None if many else nm,
                ls=(0, (5, 4)) if twin is not None else "-", gid=f"{key}:{nm}")  # fmt: skip
        if twin is not None:
            same.append(f"{nm} = {names[twin]}")
    if same:
        ax.text(0.98, 0.55, "identical curves (dashed on top): " + ", ".join(same), transform=ax.transAxes,
                ha="right", va="center", fontsize=8, color="0.25", gid="identical",
                bbox={"facecolor": "white", "edgecolor": "0.8"})  # fmt: skip


def _identical_to(y: np.ndarray, i: int) -> int | None:
    """The first earlier column of ``y`` (time × agent) equal to column ``i`` to round-off."""
    yi = y[:, i]
    if not np.isfinite(yi).any():
        return None
    scale = float(np.nanmax(np.abs(yi))) or 1.0
    for j in range(i):
        if np.allclose(y[:, j], yi, rtol=0.0, atol=1e-9 * scale, equal_nan=True):
            return j
    return None


def _agent_legend(ax, names) -> None:
    if len(names) > LEGEND_MAX_AGENTS:
        ax.text(0.98, 0.97, f"{len(names)} agents (colour: agent order)", transform=ax.transAxes,
                ha="right", va="top", fontsize=8)  # fmt: skip
    else:
        ax.legend(loc="upper right", fontsize=8)


def _note(ax, text: str) -> None:
    ax.text(0.5, 0.7, text, transform=ax.transAxes, ha="center", va="center", fontsize=11, color="0.35",
            gid="note", bbox={"facecolor": "white", "edgecolor": "0.8"})  # fmt: skip


def _why_uncoupled(result) -> str:
    c = getattr(result.scenario, "coupling", None)
    if isinstance(c, Coupling) and c.law != "none":
        return "no edge with a nonzero gain"
    return "law none"


# --- Figure 4.3 ----------------------------------------------------------------------------------


def error_magnitudes_figure(result) -> Figure:
    """Figure 4.3 as a Figure: 3 × 2 panels over time, one line per agent: ‖ρ̃_i‖ (m), ‖ν̃_i‖ (m/s)
    (4.62); ‖ρ_i,e‖ (m), ‖ν_i,e‖ (m/s) (4.90); ∠R_i,e (rad), ‖ω_i,e‖ (rad/s). Linear axes."""
    t = np.asarray(result.t, dtype=float)
    names = agent_names(result)
    colors = agent_colors(len(names))
    coupled = bool(coupled_pairs(result))
    rho_e = np.asarray(result.rho_e, dtype=float)
    nu_e = np.asarray(result.nu_e, dtype=float)
    rho_t, nu_t = generalized_coordinates(rho_e, nu_e, _coupling(result), names)
    panels = (
        ("rho_tilde", np.linalg.norm(rho_t, axis=-1), r"$\|\tilde\rho_i\|$ (m)", r"generalized coordinate $\tilde\rho$ (4.62)"),
        ("nu_tilde", np.linalg.norm(nu_t, axis=-1), r"$\|\tilde\nu_i\|$ (m/s)", r"generalized coordinate $\tilde\nu$ (4.62)"),
        ("rho_e", np.linalg.norm(rho_e, axis=-1), r"$\|\rho_{i,e}\|$ (m)", "position tracking error (4.90a)"),
        ("nu_e", np.linalg.norm(nu_e, axis=-1), r"$\|\nu_{i,e}\|$ (m/s)", "velocity tracking error (4.90b)"),
        ("att_err", np.asarray(result.att_err, dtype=float), r"$\angle R_{i,e}$ (rad)", "attitude error angle"),
        ("omega_e", np.linalg.norm(result.omega_e, axis=-1), r"$\|\omega_{i,e}\|$ (rad/s)", "angular velocity error"),
    )  # fmt: skip
    fig = _new_figure((11, 9))
    axes = fig.subplots(3, 2, sharex=True).ravel()
    for ax, (key, y, ylabel, what) in zip(axes, panels, strict=True):
        _agent_lines(ax, t, y, names, colors, key)
        ax.set_ylabel(ylabel)
        ax.set_title(what, fontsize=10)
        ax.grid(True, alpha=0.3)
        _mark_fault(ax, result)
    if not coupled:
        for ax in axes[:2]:
            ax.text(0.98, 0.80, f"{NO_COUPLING} ({_why_uncoupled(result)}): generalized = tracking error", transform=ax.transAxes,
                    ha="right", va="top", fontsize=8, color="0.35", gid="note")  # fmt: skip
    for ax in axes[4:]:
        ax.set_xlabel("t (s)")
    _agent_legend(axes[0], names)
    fig.suptitle(figure_title(result, "error magnitudes (cf. thesis Fig. 4.3)"))
    # axes titles (10 pt) over each row; y labels and tick labels left of each column
    fixed_layout(fig, left=0.75, right=0.15, bottom=0.5, top=0.32 + SUPTITLE_LINE_IN * title_lines(fig),
                 col_gap=0.75, row_gap=0.36, measure_y=True)  # fmt: skip
    return fig


def plot_error_magnitudes(result, path, *, formats: Sequence[str] = DEFAULT_FORMATS) -> list[Path]:
    """Write :func:`error_magnitudes_figure` to ``<path>.png`` (and ``.pdf`` if ``formats`` asks); returns the paths."""
    return save_figure(error_magnitudes_figure(result), _stem(path), formats)


# --- Figures 4.4, 4.6, 4.7 -----------------------------------------------------------------------


def _segments(p: np.ndarray, pairs) -> np.ndarray:
    """Points (3 per pair: p_i, p_j, NaN) of the segments between ``pairs`` of rows of p (n, 3)."""
    out = np.full((3 * len(pairs), 3), np.nan)
    for k, (i, j) in enumerate(pairs):
        out[3 * k] = p[i]
        out[3 * k + 1] = p[j]
    return out


def snapshot_indices(nt: int, snapshots: int) -> np.ndarray:
    """Sample indices of ``snapshots`` instants spread evenly over 0 … nt − 1 (first and last included)."""
    if nt == 0 or snapshots <= 0:
        return np.zeros(0, dtype=int)
    return np.unique(np.round(np.linspace(0, nt - 1, min(snapshots, nt))).astype(int))


def _equal_box(ax, arrays, min_fraction: float = 0.25, pad: float = 0.05) -> None:
    """Limits and box aspect of a 3D axes showing the NED ``arrays`` (…, 3) at one scale on all
    three display axes; an axis along which the data hardly extend (a fleet at one altitude) is
    widened to ``min_fraction`` of the largest extent so that it stays readable."""
    pts = (
        np.concatenate([np.asarray(a, dtype=float).reshape(-1, 3) for a in arrays])
        if arrays
        else np.zeros((0, 3))
    )
    pts = pts[np.isfinite(pts).all(axis=1)]
    if not len(pts):
        return
    disp = np.stack(enu(pts), axis=-1)
    lo, hi = disp.min(axis=0), disp.max(axis=0)
    span = hi - lo
    big = float(span.max()) if span.max() > 0 else 1.0
    span = np.maximum(span, min_fraction * big) * (1.0 + 2.0 * pad)
    mid = 0.5 * (lo + hi)
    ax.set_xlim(mid[0] - span[0] / 2, mid[0] + span[0] / 2)
    ax.set_ylim(mid[1] - span[1] / 2, mid[1] + span[1] / 2)
    ax.set_zlim(mid[2] - span[2] / 2, mid[2] + span[2] / 2)
    ax.set_box_aspect(tuple(span))


def fleet_paths_figure(result, snapshots: int = 4) -> Figure:
    """Figures 4.4/4.6/4.7 as a Figure: one 3D axes with the formation path ρ_f (grey, dotted), per
    agent the reference ρ_i,r (dashed, darker) and the agent ρ_i (solid), start markers (○ agent,
    □ reference), end markers (×), and the shape at ``snapshots`` instants: segments between coupled
    agents (black, solid) and between their references (grey, dashed). An uncoupled fleet's shape
    is drawn between agents in order (dotted)."""
    t = np.asarray(result.t, dtype=float)
    rho = np.asarray(result.rho, dtype=float)
    rho_r = np.asarray(result.rho_r, dtype=float)
    names = agent_names(result)
    n = len(names)
    colors = agent_colors(n)
    many = n > LEGEND_MAX_AGENTS
    lw = 0.7 if many else 1.3
    fig = _new_figure((9, 7.5))
    ax = fig.add_subplot(projection="3d")
    handles = []
    centre = formation_centre(result, t)
    if centre is not None:
        (h,) = ax.plot(*enu(path(centre)), color="0.45", ls=":", lw=1.4, gid="rho_f")
        h.set_label(r"formation $\rho_f$")
        handles.append(h)
    for i, nm in enumerate(names):
        c = colors[i]
        dark = tuple(0.55 * x for x in c[:3])
        ax.plot(*enu(path(rho[:, i])), color=c, ls="-", lw=lw + 0.6, alpha=0.75, gid=f"rho:{nm}")
        ax.plot(*enu(path(rho_r[:, i])), color=dark, ls="--", lw=lw, gid=f"rho_r:{nm}")
        if len(t):
            ax.scatter(*enu(rho[0, i]), color=c, marker="o", s=22)
            ax.scatter(*enu(rho_r[0, i]), color=dark, marker="s", s=14)
            ax.scatter(*enu(rho[-1, i]), color=c, marker="x", s=26)
        if not many:
            handles.append(Line2D([], [], color=c, lw=lw + 0.6, label=nm))
    pairs = coupled_pairs(result)
    coupled = bool(pairs)
    if not coupled:
        pairs = [(i, i + 1) for i in range(n - 1)]
    finite_e = np.concatenate([rho[..., 1].ravel(), rho_r[..., 1].ravel()])
    finite_e = finite_e[np.isfinite(finite_e)]
    span_e = float(np.ptp(finite_e)) if finite_e.size else 1.0
    if pairs:
        for k in snapshot_indices(len(t), snapshots):
            ax.plot(*enu(_segments(rho[k], pairs)), color="k", lw=0.9, alpha=0.7, ls="-" if coupled else ":",
                    gid=f"shape:{k}")  # fmt: skip
            ax.plot(*enu(_segments(rho_r[k], pairs)), color="0.5", lw=0.8, ls="--", gid=f"shape_r:{k}")
            ok = np.isfinite(rho[k]).all(axis=1)
            if ok.any():  # beside the snapshot, past its easternmost agent, on a white box over the curves
                pts = rho[k, ok]
                j = int(np.argmax(pts[:, 1]))
                ax.text(pts[j, 1] + 0.04 * span_e, pts[j, 0], float(-pts[j, 2]), f"t = {t[k]:.3g} s", fontsize=7,
                        color="0.2", ha="left", va="center", zorder=10, gid=f"t_label:{k}",
                        bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.85, "pad": 1.0})  # fmt: skip
    handles += [
        Line2D([], [], color="k", ls="-", lw=1.3, label=r"agent $\rho_i$ (○ start, × end)"),
        Line2D([], [], color="k", ls="--", lw=1.0, label=r"reference $\rho_{i,r}$ (□ start)"),
    ]
    if pairs:
        what = "coupled agents" if coupled else f"{NO_COUPLING}: agents in order"
        handles.append(Line2D([], [], color="k", ls="-" if coupled else ":", lw=0.9, label=f"shape ({what})"))
    ax.set_xlabel(r"east $\rho_y$ (m)")
    ax.set_ylabel(r"north $\rho_x$ (m)", labelpad=10)
    ax.set_zlabel(r"altitude $-\rho_z$ (m)")
    _equal_box(ax, [rho, rho_r] + ([centre] if centre is not None else []))
    ax.legend(handles=handles, loc="upper left", fontsize=8)
    fig.suptitle(
        figure_title(
            result,
            "spatial paths (NED as east, north, up; cf. thesis Figs 4.4, 4.6, 4.7)",
            fig.get_figwidth(),
        )
    )
    # a 3D axes draws its labels inside its own box: only the suptitle needs room
    fixed_layout(
        fig, left=0.5, right=0.5, bottom=0.08, top=0.06 + SUPTITLE_LINE_IN * title_lines(fig), fit=True
    )
    return fig


def plot_fleet_paths(
    result, path, snapshots: int = 4, *, formats: Sequence[str] = DEFAULT_FORMATS
) -> list[Path]:
    """Write :func:`fleet_paths_figure` to ``<path>.png`` (and ``.pdf`` if ``formats`` asks); returns the paths."""
    return save_figure(fleet_paths_figure(result, snapshots=snapshots), _stem(path), formats)


# --- Figure 4.5 ----------------------------------------------------------------------------------


def tracking_vs_coupling_figure(result) -> Figure:
    """Figure 4.5 as a Figure: three panels over time: ‖ρ_i,e‖ (4.90a) and ‖ρ_i,ε‖ (4.89a) per agent,
    and the fleet's shape error RMS (m). An uncoupled fleet's ρ_i,ε panel shows zeros and says so."""
    t = np.asarray(result.t, dtype=float)
    names = agent_names(result)
    colors = agent_colors(len(names))
    rho_e = np.asarray(result.rho_e, dtype=float)
    coupling = _coupling(result)
    coupled = bool(coupled_pairs(result))
    eps = agent_coupling_errors(rho_e, coupling, names)
    fig = _new_figure((10, 8.5))
    axes = fig.subplots(3, 1, sharex=True)
    _agent_lines(axes[0], t, np.linalg.norm(rho_e, axis=-1), names, colors, "rho_e")
    axes[0].set_ylabel(r"$\|\rho_{i,e}\|$ (m)")
    axes[0].set_title(
        r"position tracking error $\rho_{i,e} = R_f^\top(\rho_{i,r} - \rho_i)$ (4.90a)", fontsize=10
    )
    _agent_lines(axes[1], t, np.linalg.norm(eps, axis=-1), names, colors, "rho_eps")
    axes[1].set_ylabel(r"$\|\rho_{i,\epsilon}\|$ (m)")
    axes[1].set_title(r"coupling error $\rho_{i,\epsilon} = \Sigma_{j \in N_i}\, (\rho_{j,e} - \rho_{i,e})$ (4.89a)",
                      fontsize=10, pad=6)  # fmt: skip
    if not coupled:
        _note(axes[1], f"{NO_COUPLING} ({_why_uncoupled(result)}): " + r"$\rho_{i,\epsilon} = 0$")
    shape = shape_error_rms(np.asarray(result.rho, dtype=float), np.asarray(result.rho_r, dtype=float))
    axes[2].plot(*envelope(t, shape), color="k", lw=1.3, gid="shape_rms",
                 label=r"RMS$_i$ $\|d_i - \mathrm{mean}_{j \neq i}\, d_j\|$, $d = \rho - \rho_r$")  # fmt: skip
    axes[2].set_ylabel("shape error RMS (m)")
    axes[2].set_title("formation shape error (mean relative position to the others, actual − desired)",
                      fontsize=10)  # fmt: skip
    axes[2].legend(loc="upper right", fontsize=9)
    if len(names) < 2:
        _note(axes[2], "one agent: no shape")
    axes[2].set_xlabel("t (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        _mark_fault(ax, result)
    _agent_legend(axes[0], names)
    fig.suptitle(figure_title(result, "tracking and coupling errors (cf. thesis Fig. 4.5)"))
    fixed_layout(fig, left=0.75, right=0.15, bottom=0.5, top=0.32 + SUPTITLE_LINE_IN * title_lines(fig),
                 row_gap=0.4, measure_y=True)  # fmt: skip
    return fig


def plot_tracking_vs_coupling(result, path, *, formats: Sequence[str] = DEFAULT_FORMATS) -> list[Path]:
    """Write :func:`tracking_vs_coupling_figure` to ``<path>.png`` (and ``.pdf`` if ``formats`` asks); returns the paths."""
    return save_figure(tracking_vs_coupling_figure(result), _stem(path), formats)


# --- all of them ---------------------------------------------------------------------------------

#: file-name suffix → writer, in the order :func:`fleet_figures` writes them
FLEET_FIGURES = {
    "error-magnitudes": plot_error_magnitudes,
    "paths": plot_fleet_paths,
    "tracking-coupling": plot_tracking_vs_coupling,
}


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "run"


def fleet_figures(
    result, outdir, prefix: str | None = None, *, formats: Sequence[str] = DEFAULT_FORMATS
) -> list[Path]:
    """Write every fleet figure into ``outdir`` (created) as ``<prefix>-<kind>.png`` and ``.pdf``,
    kinds ``error-magnitudes``, ``paths``, ``tracking-coupling``; ``prefix`` defaults to the
    scenario name (characters other than letters, digits, ``.``, ``_``, ``-`` become ``_``).
    Returns the paths written, PNG before PDF, in that order."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    base = _safe(str(prefix if prefix is not None else getattr(result.scenario, "name", "run")))
    out: list[Path] = []
    for kind, writer in FLEET_FIGURES.items():
        out += writer(result, outdir / f"{base}-{kind}", formats=formats)
    return out
