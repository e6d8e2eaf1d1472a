"""Figures of simulation results (matplotlib, Agg: no display needed).

``plot_errors`` and ``plot_paths`` are loaded on first use: importing a submodule without
matplotlib (``fleetform.viz.summary``, the text of ``run``'s lines) does not import matplotlib
(0.4 s), which ``fleetform run`` leaves to its figure process."""

from __future__ import annotations

__all__ = ["plot_errors", "plot_paths"]


def __getattr__(name: str):
    if name in __all__:
        from . import plots

        return getattr(plots, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
