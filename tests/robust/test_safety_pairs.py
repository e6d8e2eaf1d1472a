"""The pairs the safety filter considers (control/safety.py `_pairs`): above KDTREE_MIN agents a
k-d tree proposes them; the kept pairs and their order must equal the dense test over every pair,
also for pairs at the horizon to the last bit (the filter's rows, and so its QP, follow that order)."""

from __future__ import annotations

import numpy as np
import pytest

from fleetform.control import safety


def _dense(rho, horizon):
    i, j = np.triu_indices(rho.shape[0], 1)
    keep = np.linalg.norm(rho[i] - rho[j], axis=1) < horizon
    return i[keep], j[keep]


@pytest.mark.parametrize("n", [safety.KDTREE_MIN + 1, 200, 1000])
def test_kdtree_pairs_equal_the_dense_pairs(n):
    rng = np.random.default_rng(n)
    horizon = 1.5
    rho = rng.uniform(-10.0, 10.0, (n, 3))
    # pairs straddling the horizon: a partner at horizon·(1 ± a few ulp) along a random direction
    for k in range(0, n - 1, 2):
        e = rng.normal(size=3)
        e /= np.linalg.norm(e)
        rho[k + 1] = rho[k] + e * horizon * (1.0 + rng.integers(-3, 4) * np.finfo(float).eps)
    i, j = safety._pairs(rho, horizon)
    di, dj = _dense(rho, horizon)
    assert n > safety.KDTREE_MIN
    straddling = {(k, k + 1) for k in range(0, n - 1, 2)}
    kept = straddling & set(zip(i.tolist(), j.tolist(), strict=True))
    assert 0 < len(kept) < len(straddling)  # the test reaches both sides of the horizon
    np.testing.assert_array_equal(i, di)
    np.testing.assert_array_equal(j, dj)


def test_no_pairs_within_the_horizon():
    rho = np.arange(3 * 100, dtype=float).reshape(100, 3) * 10.0
    i, j = safety._pairs(rho, 1.0)
    assert i.size == 0 and j.size == 0
