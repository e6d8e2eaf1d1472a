"""Figure decimation (fleetform.viz.decimate): the picture is the same with far fewer points."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from fleetform.viz.decimate import envelope, envelope_indices, path_indices


def _raster(t, y, width_px: int) -> np.ndarray:
    fig = Figure(figsize=(width_px / 100, 3), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.plot(t, y, color="k", lw=1.0, antialiased=False)
    ax.set_xlim(0.0, 20.0)
    ax.set_ylim(-4.0, 4.0)
    ax.axis("off")
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., 0] < 128


def _signal(seed: int = 3):
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 20.0, 20001)
    y = np.sin(t) * np.exp(-t / 10) + 0.3 * rng.standard_normal(t.size)
    y[rng.integers(0, t.size, 15)] = rng.choice([-3.5, 3.5], 15)  # one-sample spikes
    y[7000:7400] = np.nan  # a gap (as a log axis shows values ≤ 0)
    return t, y


def test_envelope_draws_the_same_pixels_with_a_fifth_of_the_points():
    t, y = _signal()
    td, yd = envelope(t, y)
    assert td.size <= 4 * 1000 + 1000 and td.size < t.size / 4
    assert np.all(np.diff(td) > 0)  # in time order, no repeats
    for width in (450, 1000):  # a panel, and a whole figure's width: buckets no wider than a column
        full, reduced = _raster(t, y, width), _raster(td, yd, width)
        naive = _raster(t[:: t.size // td.size], y[:: t.size // td.size], width)  # every k-th sample
        assert full.sum() > 1000
        assert (full != reduced).mean() < 5e-3, (width, (full != reduced).sum())  # line joins only
        assert (full != naive).mean() > 3e-2  # what the envelope avoids: lost spikes


def test_envelope_keeps_extremes_endpoints_and_gaps():
    t, y = _signal(5)
    i = envelope_indices(y)
    assert i[0] == 0 and i[-1] == y.size - 1
    assert np.nanmax(y[i]) == np.nanmax(y) and np.nanmin(y[i]) == np.nanmin(y)
    assert np.isnan(y[i]).any() and np.isfinite(y[i][: np.argmax(np.isnan(y[i]))]).all()
    short = np.arange(4000.0)
    assert np.array_equal(envelope_indices(short), np.arange(4000))  # nothing to gain: everything


def _distance_to_polyline(p, q):
    """Distance of each row of p to the polyline through the rows of q (brute force)."""
    a, b = q[:-1], q[1:]
    ab = b - a
    s = np.einsum("pij,ij->pi", p[:, None, :] - a[None], ab) / np.einsum("ij,ij->i", ab, ab)
    off = p[:, None, :] - a[None] - np.clip(s, 0, 1)[..., None] * ab[None]
    return np.sqrt((off**2).sum(-1)).min(axis=1)


def test_path_stays_within_its_tolerance_of_every_sample_and_keeps_a_spike():
    t = np.linspace(0.0, 20.0, 20001)
    p = np.column_stack([np.cos(t), np.sin(t), 0.1 * t])  # a helix, extent 2 m
    p[12345] += [0.0, 0.0, 0.5]  # a one-sample jump the stride alone would skip
    p[3000] = np.nan
    i = path_indices(p, points=500, rel_tol=1e-3)
    assert i.size < 1500 and 12345 in i and {2999, 3000, 3001} <= set(i)
    q = p[i]
    ok = np.isfinite(p).all(axis=1)
    for part in (slice(0, 3000), slice(3001, None)):  # the two pieces around the gap
        kept = q[(i >= (part.start or 0)) & (i < (part.stop or p.shape[0])) & np.isfinite(q).all(axis=1)]
        pts = p[part][ok[part]]
        d = _distance_to_polyline(pts[::7], kept)
        assert d.max() <= 2e-3 * 1.0001, d.max()
