"""The agents' colours of every figure and report, without importing matplotlib for a fleet of up
to :data:`TAB10_AGENTS` agents: matplotlib's ``tab10`` colours as hex (Tableau's ten; the values
are pinned against matplotlib's own by ``tests/viz/test_figure_files.py``), so that the report,
which ``fleetform run`` writes in its own process, does not import matplotlib (≈ 0.23 s) for them.
Larger fleets take ``viridis`` from matplotlib (:mod:`fleetform.viz.plots`, ``report_data``)."""

from __future__ import annotations

__all__ = ["TAB10", "TAB10_AGENTS"]

#: matplotlib's ``tab10`` colour map, in order, as hex
TAB10 = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
)

#: fleets up to this size use :data:`TAB10` (one colour each); larger ones a sampled viridis
TAB10_AGENTS = 10
