"""What a figure draws of a long run: at most a few thousand points per line, chosen so that the
picture does not change.

A 20 s run recorded at 1 kHz has 20 001 samples per line, and a panel is about 450 pixels wide:
drawing every sample costs most of a run's time (the PDF above all) and shows nothing more.

- :func:`envelope` (time series): the M4 rule. The time axis is cut into ``buckets`` equal runs of
  samples; of each, the first, the last, the smallest and the largest sample are kept, in time
  order. A line through them covers exactly the pixels the full line covers whenever a bucket is
  no wider than a pixel column (Jugel et al., "M4: a visualization-oriented time series data
  aggregation", PVLDB 7(10), 2014). The default of 1000 buckets is finer than any panel of our
  figures at their 100 dpi, and a PDF zoomed to twice its size. Gaps (NaN, as log axes use for
  values ≤ 0) stay gaps: a bucket that holds one keeps its first non-finite sample too.
- :func:`path` (curves in space, 2D or 3D): every k-th sample so that at most ``points`` remain,
  plus every sample that lies farther than ``rel_tol`` × the curve's extent from the chord of
  its kept neighbours, and the non-finite samples with their neighbours.

Both return indices into the samples, so one selection serves the time and every coordinate.
Matplotlib's own path simplification works only on 2D lines while rendering; it does not reduce
what a PDF stores, nor 3D lines, hence this module.
"""

from __future__ import annotations

import numpy as np

__all__ = ["BUCKETS", "PATH_POINTS", "envelope", "envelope_indices", "path", "path_indices"]

#: time buckets per line (:func:`envelope`); each keeps at most 4 samples
BUCKETS = 1000
#: samples kept along a path before the deviation check adds any (:func:`path`)
PATH_POINTS = 2000


def envelope_indices(y: np.ndarray, buckets: int = BUCKETS) -> np.ndarray:
    """Sorted indices into ``y`` (shape (T,)): first, last, min and max sample of each of
    ``buckets`` equal runs of samples (M4), and the first non-finite sample of a run that has one.
    All of ``0 … T−1`` when T ≤ 4·buckets."""
    y = np.asarray(y, dtype=float)
    n = y.shape[0]
    if n <= 4 * buckets:
        return np.arange(n)
    k = -(-n // buckets)  # samples per bucket
    b = -(-n // k)
    padded = np.full(b * k, np.nan)
    padded[:n] = y
    Y = padded.reshape(b, k)
    finite = np.isfinite(Y)
    base = np.arange(b) * k
    imax = np.where(finite, Y, -np.inf).argmax(axis=1)
    imin = np.where(finite, Y, np.inf).argmin(axis=1)
    gap = np.where(finite.all(axis=1), 0, (~finite).argmax(axis=1))  # first non-finite, if any
    idx = np.concatenate([base, np.minimum(base + k - 1, n - 1), base + imin, base + imax, base + gap])
    return np.unique(idx[idx < n])


def envelope(t: np.ndarray, y: np.ndarray, buckets: int = BUCKETS) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) reduced for drawing (:func:`envelope_indices`); t and y of shape (T,)."""
    i = envelope_indices(y, buckets)
    return np.asarray(t)[i], np.asarray(y)[i]


def path_indices(p: np.ndarray, points: int = PATH_POINTS, rel_tol: float = 1e-3) -> np.ndarray:
    """Sorted indices into the curve ``p`` (shape (T, d)): every k-th sample (at most ``points``)
    and the last, plus non-finite samples and their neighbours, plus, repeated until none is left,
    each sample farther than ``rel_tol`` × the largest extent of the curve from the segment
    between its kept neighbours. So every sample lies within that distance of the line drawn."""
    p = np.asarray(p, dtype=float)
    n = p.shape[0]
    if n <= points:
        return np.arange(n)
    k = -(-n // points)
    keep = np.zeros(n, dtype=bool)
    keep[::k] = True
    keep[-1] = True
    bad = ~np.isfinite(p).all(axis=1)
    if bad.any():
        near = bad.copy()
        near[1:] |= bad[:-1]
        near[:-1] |= bad[1:]
        keep |= near
        p = np.where(bad[:, None], 0.0, p)
    extent = float(np.max(np.ptp(p[~bad], axis=0))) if (~bad).any() else 0.0
    index = np.arange(n)
    while True:  # a sample added splits a chord: check the new chords, until none is exceeded
        kept = np.flatnonzero(keep)
        j = np.clip(np.searchsorted(kept, index, side="right") - 1, 0, len(kept) - 2)
        a, b = p[kept[j]], p[kept[j + 1]]
        ab = b - a
        s = np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
        off = p - a - np.clip(s, 0.0, 1.0)[:, None] * ab
        far = (np.einsum("ij,ij->i", off, off) > (rel_tol * extent) ** 2) & ~keep
        if not far.any():
            break
        keep |= far
    return np.flatnonzero(keep)


def path(p: np.ndarray, points: int = PATH_POINTS, rel_tol: float = 1e-3) -> np.ndarray:
    """The rows of ``p`` (shape (T, d)) kept for drawing (:func:`path_indices`)."""
    p = np.asarray(p)
    return p[path_indices(p, points, rel_tol)]
