"""The fixed layout of every run's figures (fleetform.viz.plots.fixed_layout), a fleet's Figures
4.3–4.7 included: rendered, no text leaves the figure, crosses another axes or runs into the
suptitle — for a plain run, a faulted run (a two-line title) and a fleet (a legend, many lines)."""

from __future__ import annotations

import numpy as np
import pytest

from fleetform.scenarios import registry
from fleetform.sim.run import run
from fleetform.viz import fleet, plots


def _figures(result, fleet_figures: bool = True):
    """The run's figures drawn as a save draws them: errors and paths, and for a fleet (unless
    ``fleet_figures`` is false) Figures 4.3–4.7."""
    figs = []

    def keep(fig, stem, dpi=plots.PNG_DPI):
        fig.canvas.draw()  # lay out and render as a save does, without writing
        figs.append(fig)
        return []

    saved = plots.save_figure
    plots.save_figure = keep
    try:
        plots.plot_errors(result, "unused")
        plots.plot_paths(result, "unused")
    finally:
        plots.save_figure = saved
    if fleet_figures and len(result.scenario.agents) > 1:  # a fleet's Figures 4.3–4.7, fixed as well
        for make in (
            fleet.error_magnitudes_figure,
            fleet.fleet_paths_figure,
            fleet.tracking_vs_coupling_figure,
        ):
            fig = make(result)
            fig.canvas.draw()
            figs.append(fig)
    return figs


def _clear(a, b, px: float = 2.0) -> bool:
    """Boxes a and b overlap by at most ``px`` pixels (touching edges, antialiasing)."""
    return min(a.x1, b.x1) - max(a.x0, b.x0) <= px or min(a.y1, b.y1) - max(a.y0, b.y0) <= px


@pytest.fixture(scope="module", params=["single", "faulted", "fleet"])
def result(request):
    name, over = {
        "single": ("thesis-4.3-single", ["integration.duration=3"]),
        # the position error passes 0.58 m at about 1 s: a fault, and a second title line
        "faulted": ("thesis-4.3-single", ["integration.duration=3", "integration.e_max=0.58"]),
        "fleet": ("thesis-4.3-line5-path-consensus", ["integration.duration=3"]),
    }[request.param]
    res = run(registry.override(registry.get(name), over))
    assert (res.fault is not None) == (request.param == "faulted"), res.fault
    return res


def test_no_text_leaves_the_figure_or_crosses_another_axes(result):
    """Each panel's drawn texts (tick labels, axis labels, title, legend: its tight box) lie inside
    the figure and clear of every other panel's; the suptitle clears them all."""
    for fig in _figures(result):
        r = fig.canvas.get_renderer()
        box = fig.bbox
        tight = [a.get_tightbbox(r) for a in fig.axes]
        title = fig._suptitle.get_window_extent(r)
        for i, e in enumerate(tight):
            assert e.x0 >= box.x0 - 1 and e.x1 <= box.x1 + 1, (i, e, box)
            assert e.y0 >= box.y0 - 1 and e.y1 <= box.y1 + 1, (i, e, box)
            assert _clear(e, title), (i, e, title)
            for j in range(i + 1, len(tight)):
                assert _clear(e, tight[j]), (i, j, e, tight[j])
        assert title.y1 <= box.y1 + 1 and title.x0 >= box.x0 - 1 and title.x1 <= box.x1 + 1


def test_the_panels_keep_most_of_the_figure(result):
    """The fixed margins are not a crude over-allowance: the panels cover most of each figure."""
    for fig in _figures(result):
        area = sum(a.get_position().width * a.get_position().height for a in fig.axes)
        assert area > (0.6 if fig.axes[0].name == "3d" else 0.55), area
    for fig in _figures(result, fleet_figures=False):  # plot_errors, plot_paths: their widths
        assert np.isclose(fig.get_size_inches()[0], 10.0 if fig.axes[0].name != "3d" else 8.0)
