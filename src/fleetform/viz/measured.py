"""Figures of a measured run (a scenario with ``[sensing]``, :mod:`fleetform.sim.measured`): what the
controller saw against the truth.

- :func:`plot_estimation`: the estimation error ‖ρ̂ − ρ‖ per agent over time (log y), with the capture
  times of the camera fixes given to each agent as a rug under its curve, and ‖ρ_e‖ (the tracking error of
  the true state) for scale;
- :func:`plot_measured_positions`: per NED axis, the true position ρ (solid), the estimate ρ̂ (dashed)
  and the measured positions (dots at their capture times; rings: a fix whose ID was wrong) per agent.

Both read the result's ``extra`` variables (``est_err``, ``rho_hat``, ``meas_*``); a result without them
(an ideal run) gets neither (:func:`measured_figures` returns no paths).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .decimate import envelope
from .plots import (
    DEFAULT_FORMATS,
    agent_colors,
    agent_names,
    figure_title,
    log_y,
    positive_for_log,
    save_figure,
)

__all__ = ["is_measured", "measured_figures", "plot_estimation", "plot_measured_positions"]


def _extra(result, name):
    v = getattr(result, "extra", {}).get(name)
    return None if v is None else np.asarray(v[1])


def _figure(result, size):
    """(agent names, their colours, an Agg figure of ``size`` inches)."""
    names = agent_names(result)
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return names, agent_colors(len(names)), fig


def is_measured(result) -> bool:
    """True for the result of a measured run (it carries ``est_err`` and ``rho_hat``)."""
    return _extra(result, "est_err") is not None and _extra(result, "rho_hat") is not None


def plot_estimation(result, path_stem, *, formats: Sequence[str] = DEFAULT_FORMATS) -> list[Path]:
    """‖ρ̂ − ρ‖ (m) per agent over time, the fixes' capture times as a rug, ‖ρ_e‖ dotted; PNG (PDF if asked)."""
    t = np.asarray(result.t, dtype=float)
    err = positive_for_log(_extra(result, "est_err"))
    track = positive_for_log(np.linalg.norm(np.asarray(result.rho_e, dtype=float), axis=-1))
    t_cap, ids = _extra(result, "meas_t_capture"), _extra(result, "meas_id")
    names, colors, fig = _figure(result, (10, 5.5))
    n = len(names)
    ax = fig.add_subplot()
    for i in range(n):
        ax.plot(*envelope(t, err[:, i]), color=colors[i], lw=1.2, label=rf"{names[i]} $\|\hat\rho - \rho\|$")
        ax.plot(*envelope(t, track[:, i]), color=colors[i], lw=0.8, ls=":", label=rf"{names[i]} $\|\rho_e\|$")
    if np.isfinite(err).any() or np.isfinite(track).any():
        log_y(ax)
    # rug: the capture time of every fix applied to agent i, in a band of its own at the bottom of the axes
    for i in range(n):
        mine = t_cap[ids == i] if t_cap is not None and ids is not None else np.empty(0)
        y0 = 0.02 + 0.035 * i
        ax.plot(mine, np.full(mine.shape, y0), "|", color=colors[i], ms=6, transform=ax.get_xaxis_transform(),
                clip_on=False, label=f"{names[i]} fixes ({mine.size})" if i < 10 else None)  # fmt: skip
    if result.fault is not None:
        ax.axvline(result.fault["time"], color="red", ls="--", lw=1.0)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("m")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper right", fontsize=8, ncol=2 if n > 1 else 1)
    fig.suptitle(
        figure_title(result, "estimation error (solid), tracking error (dotted), camera fixes (rug)")
    )
    return save_figure(fig, path_stem, formats)


def plot_measured_positions(result, path_stem, *, formats: Sequence[str] = DEFAULT_FORMATS) -> list[Path]:
    """Per axis x, y, z (NED, m): true ρ, estimate ρ̂ and the camera's positions per agent; PNG (PDF if asked)."""
    t = np.asarray(result.t, dtype=float)
    rho = np.asarray(result.rho, dtype=float)
    rho_hat = _extra(result, "rho_hat")
    t_cap, pos = _extra(result, "meas_t_capture"), _extra(result, "meas_position")
    ids, truth = _extra(result, "meas_id"), _extra(result, "meas_truth")
    names, colors, fig = _figure(result, (10, 8))
    n = len(names)
    axes = fig.subplots(3, 1, sharex=True)
    for k, ax in enumerate(axes):
        for i in range(n):
            lab = i < 10 and k == 0
            ax.plot(
                *envelope(t, rho[:, i, k]),
                color=colors[i],
                lw=1.4,
                alpha=0.7,
                label=rf"{names[i]} $\rho$" if lab else None,
            )
            ax.plot(*envelope(t, rho_hat[:, i, k]), color=colors[i], lw=1.0, ls="--",
                    label=rf"{names[i]} $\hat\rho$" if lab else None)  # fmt: skip
            if t_cap is None or pos is None or ids is None:
                continue
            mine = ids == i
            right = mine & (truth == i) if truth is not None else mine
            ax.plot(t_cap[right], pos[right, k], ".", color=colors[i], ms=3,
                    label=f"{names[i]} measured" if lab else None)  # fmt: skip
            wrong = mine & ~right
            if wrong.any():
                ax.plot(t_cap[wrong], pos[wrong, k], "o", mfc="none", color=colors[i], ms=5,
                        label=f"{names[i]} wrong ID" if lab else None)  # fmt: skip
        if result.fault is not None:
            ax.axvline(result.fault["time"], color="red", ls="--", lw=1.0)
        ax.set_ylabel(rf"$\rho_{'xyz'[k]}$ (m)")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    axes[0].legend(loc="upper right", fontsize=7, ncol=min(3, max(1, n)))
    fig.suptitle(figure_title(result, "true (solid), estimated (dashed) and measured (dots) positions, NED"))
    return save_figure(fig, path_stem, formats)


def measured_figures(result, outdir, *, formats: Sequence[str] = DEFAULT_FORMATS) -> list[Path]:
    """The figures above as ``outdir/estimation.*`` and ``outdir/measured-positions.*`` for a measured
    run; [] for any other result."""
    if not is_measured(result):
        return []
    out = Path(outdir)
    return plot_estimation(result, out / "estimation", formats=formats) + plot_measured_positions(
        result, out / "measured-positions", formats=formats
    )
