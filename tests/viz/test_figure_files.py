"""What a figure file holds: the palette PNG is the figure (to a few levels of 255), formats are
checked, and the formation centre a figure draws comes with the result (no numba in the figure
process)."""

from __future__ import annotations

import io
import pickle

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

import fleetform as ff
from fleetform.viz import plots


def _many_lines() -> Figure:
    """A figure like a 200-agent error plot: 200 antialiased viridis lines on a log axis."""
    fig = Figure(figsize=(10, 7))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    t = np.linspace(0.0, 120.0, 400)
    for i, c in enumerate(plots.agent_colors(200)):
        ax.plot(t, np.exp(-(0.2 + 0.01 * i) * t) * (1 + 0.3 * np.sin(t + i)) + 1e-12, color=c, lw=0.7)
    ax.set_yscale("log")
    ax.set_title(r"$\|\rho_e\|$ (m)")
    return fig


def _rgb(data) -> np.ndarray:
    with Image.open(data) as im:
        return np.asarray(im.convert("RGB"), dtype=np.int16)


def test_a_palette_png_is_the_figure(tmp_path):
    fig = _many_lines()
    full = io.BytesIO()
    fig.savefig(full, format="png", dpi=plots.PNG_DPI)  # the RGBA rendering
    full.seek(0)
    plots.write_png(fig, tmp_path / "f.png", plots.PNG_DPI)
    with Image.open(tmp_path / "f.png") as im:
        assert im.format == "PNG" and im.mode == "P" and im.size == (1000, 700)
        assert len(im.getcolors(maxcolors=1 << 16)) <= plots.PNG_COLOURS
    ref, got = _rgb(full), _rgb(tmp_path / "f.png")
    d = np.abs(got - ref).max(axis=-1)
    assert d.mean() < 3.0 and np.percentile(d, 99.9) < 32  # of 255 levels
    assert (got[0, 0] == 255).all() and (got[-1, -1] == 255).all()  # the white page stays white
    assert (tmp_path / "f.png").stat().st_size < 0.6 * len(full.getvalue())


def test_formats_are_checked_and_written_in_order(tmp_path):
    fig = _many_lines()
    with pytest.raises(ValueError, match="figure format 'svg'"):
        plots.save_figure(fig, tmp_path / "x", ("png", "svg"))
    assert list(tmp_path.iterdir()) == []  # checked before anything is written
    assert [p.name for p in plots.save_figure(fig, tmp_path / "a.b", ("pdf", "png"))] == [
        "a.b.pdf",
        "a.b.png",
    ]
    assert [p.name for p in plots.save_figure(fig, tmp_path / "c")] == ["c.png"]  # the default: PNG


def test_the_formation_centre_travels_with_the_result():
    """ρ_f at the recorded times is the scenario's formation signal; computed once where the run
    was, it is pickled with the result (the figure process then calls no compiled signal)."""
    res = ff.run("thesis-4.3-pair-k1", ["integration.duration=0.5"])
    want = np.array([res.scenario.formation.rho_f(float(t)) for t in res.t]).reshape(-1, 3)
    np.testing.assert_array_equal(res.rho_f, want)
    back = pickle.loads(pickle.dumps(res))
    assert "rho_f" in vars(back)  # no recomputation after the hand-over
    np.testing.assert_array_equal(plots.formation_centre(back, np.asarray(back.t)), want)
    half = np.asarray(res.t)[::2]  # other times: evaluated there
    np.testing.assert_array_equal(plots.formation_centre(back, half), want[::2])


def test_the_agents_tab10_colours_are_matplotlibs():
    """fleetform.viz.palette keeps matplotlib's tab10 as hex (so the report needs no matplotlib for
    up to 10 agents): the hex values are matplotlib's, the figures' RGBA colours are its colour map
    exactly, and the report's colours are the figures' for every fleet size, viridis included."""
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    from fleetform.viz.palette import TAB10, TAB10_AGENTS
    from fleetform.viz.report_data import _colors

    cmap = colormaps["tab10"]
    assert list(TAB10) == [to_hex(cmap(i)) for i in range(cmap.N)]
    assert plots.agent_colors(TAB10_AGENTS) == [cmap(i) for i in range(TAB10_AGENTS)]
    for n in (1, 2, 5, TAB10_AGENTS, TAB10_AGENTS + 1, 200):
        assert _colors(n) == [to_hex(c) for c in plots.agent_colors(n)], n
