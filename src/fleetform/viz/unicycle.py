"""Figures of a :class:`~fleetform.unicycle.result.UnicycleResult`, like thesis Figure 3.2, written
as PNG and PDF atomically (the helpers of :mod:`fleetform.viz.plots`: Agg canvas, no pyplot,
temporary file then os.replace).

- ``errors``: (a) of Figure 3.2 — ‖ρ_e‖ (m), ‖ν_e‖ (m/s), |φ_e| (rad), |ω_e| (rad/s) and the
  formation-shape error (m) per robot over time, log y;
- ``paths``: (b) of Figure 3.2 — the plane (x to the right, y up, the thesis's axes): formation
  centre ρ_f, references ρ_ir, robots ρ_i (start ○, end ×);
- ``wheels``: the wheel forces F_L, F_R (3.11) against ±wheel_force_max, demanded (thin) and
  realised (thick), so a saturation is visible.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .decimate import envelope, path
from .plots import DEFAULT_FORMATS, agent_colors, figure_title, log_y, positive_for_log, save_figure

__all__ = ["plot_unicycle"]


def _fault_line(ax, result) -> None:
    if result.fault is not None:
        ax.axvline(result.fault["time"], color="red", ls="--", lw=1.0)


def _errors(result, stem, formats: Sequence[str]) -> list[Path]:
    norms = result.error_norms()
    panels = (
        ("rho_e", r"$\|\rho_e\|$ (m)", "position error (3.23a)"),
        ("nu_e", r"$\|\nu_e\|$ (m/s)", "velocity error (3.23b)"),
        ("phi_e", r"$|\phi_e|$ (rad)", "heading error (3.44a)"),
        ("omega_e", r"$|\omega_e|$ (rad/s)", "heading rate error (3.44b)"),
        ("shape_err", "shape error (m)", "formation-shape error"),
    )
    t = np.asarray(result.t, dtype=float)
    names = result.names
    colors = agent_colors(len(names))
    fig = Figure(figsize=(11, 7), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 3, sharex=True).ravel()
    for ax, (key, ylabel, what) in zip(axes, panels, strict=False):
        y = positive_for_log(norms[key])
        for i, nm in enumerate(names):
            ax.plot(*envelope(t, y[:, i]), color=colors[i], lw=1.3, label=nm)
        if np.isfinite(y).any():
            log_y(ax)
        ax.set_ylabel(ylabel)
        ax.set_title(what, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        _fault_line(ax, result)
    ax = axes[5]
    for i, nm in enumerate(names):
        ax.plot(*envelope(t, result.V_heading[:, i]), color=colors[i], lw=1.3, label=nm)
    ax.set_ylabel("V (J)")
    ax.set_title("heading Lyapunov function (2.58)", fontsize=10)
    ax.grid(True, alpha=0.3)
    _fault_line(ax, result)
    for ax in axes[3:]:
        ax.set_xlabel("t (s)")
    axes[0].legend(loc="upper right", fontsize=8)
    fig.suptitle(figure_title(result, "error magnitudes (cf. thesis Fig. 3.2a)"))
    return save_figure(fig, stem, formats)


def _paths(result, stem, formats: Sequence[str]) -> list[Path]:
    rho = np.asarray(result.rho, dtype=float)
    rho_r = np.asarray(result.rho_r, dtype=float)
    rho_f = np.asarray(result.rho_f, dtype=float)
    names = result.names
    colors = agent_colors(len(names))
    fig = Figure(figsize=(8, 7), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot(*path(rho_f[:, :2]).T, color="0.5", ls=":", lw=1.2, label=r"formation $\rho_f$")
    for i, nm in enumerate(names):
        c = colors[i]
        dark = tuple(0.55 * x for x in c[:3])
        ax.plot(*path(rho[:, i, :2]).T, color=c, lw=2.0, alpha=0.6, label=rf"{nm} $\rho$")
        ax.plot(*path(rho_r[:, i, :2]).T, color=dark, ls="--", lw=1.0, label=rf"{nm} $\rho_r$")
        if len(rho):
            ax.scatter(rho[0, i, 0], rho[0, i, 1], color=c, marker="o", s=24)
            ax.scatter(rho[-1, i, 0], rho[-1, i, 1], color=c, marker="x", s=30)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.suptitle(figure_title(result, "paths in the plane (cf. thesis Fig. 3.2b)"))
    return save_figure(fig, stem, formats)


def _wheels(result, stem, formats: Sequence[str]) -> list[Path]:
    t = np.asarray(result.t, dtype=float)
    names = result.names
    colors = agent_colors(len(names))
    fig = Figure(figsize=(10, 4.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, sharey=True)
    for ax, side in zip(axes, ("L", "R"), strict=True):
        for i, nm in enumerate(names):
            ax.plot(*envelope(t, getattr(result, f"F_{side}_cmd")[:, i]), color=colors[i], lw=0.7, alpha=0.7)
            ax.plot(*envelope(t, getattr(result, f"F_{side}")[:, i]), color=colors[i], lw=1.5, label=nm)
            lim = result.scenario.agents[i].params.wheel_force_max
            ax.axhline(lim, color=colors[i], ls=":", lw=1.0)
            ax.axhline(-lim, color=colors[i], ls=":", lw=1.0)
        ax.set_xlabel("t (s)")
        ax.set_title(f"wheel force $F_{side}$ (3.11): realised (thick), demanded (thin), limits (dotted)",
                     fontsize=9)  # fmt: skip
        ax.grid(True, alpha=0.3)
        _fault_line(ax, result)
    axes[0].set_ylabel("N")
    axes[0].legend(loc="upper right", fontsize=8)
    sat = result.analysis.get("wheel_saturated")
    fig.suptitle(figure_title(result, "wheel forces" + (" — SATURATED" if sat else "")))
    return save_figure(fig, stem, formats)


def plot_unicycle(result, outdir, *, formats: Sequence[str] = DEFAULT_FORMATS) -> list[Path]:
    """Write ``errors``, ``paths`` and ``wheels`` (each as PNG, and PDF if ``formats`` asks) into ``outdir`` (created if
    needed); returns the six paths."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    return (
        _errors(result, outdir / "errors", formats)
        + _paths(result, outdir / "paths", formats)
        + _wheels(result, outdir / "wheels", formats)
    )
