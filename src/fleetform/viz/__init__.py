"""Figures of simulation results (matplotlib, Agg: no display needed)."""

from .plots import plot_errors, plot_paths

__all__ = ["plot_errors", "plot_paths"]
