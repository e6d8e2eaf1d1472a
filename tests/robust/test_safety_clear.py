"""The safety filter's compiled shortcut (sim/filtered.py: nominal_is_clear): a control period whose
nominal û meets every pair row and thrust bound skips the filter's Python. It must never take the
shortcut where the filter would change û (or stop the run), and a run must give the same bits as
with the filter evaluated at every period."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from fleetform.control.safety import FilterInfeasible, SafetyQP
from fleetform.scenarios.robust import SWAP_SAFETY, robust_swap
from fleetform.sim import filtered
from fleetform.sim.run import run
from fleetform.vehicles import layout as L


def _draw(rng, n):
    """Packed rows X, S after sweep 0 (only what the filter reads: ρ, ν, R, ρ̈_r, û), R_f and ū."""
    X = np.zeros((n, L.NX))
    S = np.zeros((n, L.NS))
    X[:, L.RHO : L.RHO + 3] = rng.uniform(-0.4, 0.4, (n, 3)) * np.array([1.0, 1.0, 2.5])
    X[:, L.NU : L.NU + 3] = rng.normal(0.0, 0.5, (n, 3))
    X[:, L.ROT : L.ROT + 9] = (
        Rotation.random(n, random_state=int(rng.integers(2**31))).as_matrix().reshape(n, 9)
    )
    S[:, L.S_RHO_R + 6 : L.S_RHO_R + 9] = rng.normal(0.0, 1.0, (n, 3))
    S[:, L.S_U : L.S_U + 3] = rng.normal(0.0, 1.0, (n, 3)) * rng.uniform(0.1, 6.0, (n, 1))
    Rf = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
    ubar = rng.uniform(4.0, 12.0, n)
    return X, S, Rf, ubar


def test_clear_only_where_the_filter_leaves_u_unchanged():
    """Random fleets of 2–6 agents packed into regions a little larger than the protected ones:
    wherever the shortcut is taken, the filter's own solve returns û unchanged, with no cut and
    no active row; both outcomes occur, and among the refused draws are ones the filter changes."""
    rng = np.random.default_rng(17)
    cfg = SWAP_SAFETY
    counts = {"clear": 0, "refused": 0, "changed": 0, "stopped": 0}
    for _ in range(600):
        n = int(rng.integers(2, 7))
        X, S, Rf, ubar = _draw(rng, n)
        qp = SafetyQP(cfg, ubar, [f"a{i}" for i in range(n)])
        pairs = filtered.clear_candidates(X, cfg.horizon)  # n ≤ 6: none (every pair is tested)
        clear = filtered.nominal_is_clear(X, S, Rf, qp.Q, cfg.k0, cfg.k1, cfg.horizon, ubar, pairs)
        u = S[:, L.S_U : L.S_U + 3].copy()
        R = X[:, L.ROT : L.ROT + 9].reshape(n, 3, 3)
        rho = [X[:, L.RHO : L.RHO + 3], np.einsum("nab,nb->na", R, X[:, L.NU : L.NU + 3])]
        try:
            x = qp.solve(0.0, u, [Rf], rho, [S[:, L.S_RHO_R + 6 : L.S_RHO_R + 9]])
        except FilterInfeasible:
            assert not clear
            counts["stopped"] += 1
            continue
        if clear:
            assert x is u and qp.lam.size == 0 and qp.cut_agent.size == 0 and not qp.active.any()
            counts["clear"] += 1
        else:
            counts["refused"] += 1
            counts["changed"] += int(not np.array_equal(x, u))
    print(f"\n{counts}")
    assert (
        counts["clear"] >= 50
        and counts["refused"] >= 50
        and counts["changed"] >= 20
        and counts["stopped"] >= 5
    )


def test_a_large_fleets_candidate_pairs_give_the_answer_of_every_pair():
    """Above CLEAR_ALL_PAIRS_MAX agents the check tests the k-d tree's candidate pairs only: the same
    answer as testing every pair, for fleets that are clear and fleets with one pair too close or
    closing in too fast (drawn apart, then one pair moved), and for a fleet with no pair in range."""
    rng = np.random.default_rng(5)
    cfg = SWAP_SAFETY
    n = filtered.CLEAR_ALL_PAIRS_MAX + 88
    answers = []
    for k in range(12):
        X, S, Rf, ubar = _draw(rng, n)
        X[:, L.RHO : L.RHO + 3] = rng.uniform(0.0, 45.0, (n, 3))  # ≈ 1500 pairs within the horizon
        S[:, L.S_U : L.S_U + 3] *= 0.1
        ubar[:] = 12.0
        if k % 3 == 1:  # one pair 0.25 m apart (outside its region), closing in at 3 m/s
            X[1, L.RHO : L.RHO + 3] = X[0, L.RHO : L.RHO + 3] + np.array([0.25, 0.0, 0.0])
            X[0, L.ROT : L.ROT + 9] = X[1, L.ROT : L.ROT + 9] = np.eye(3).ravel()
            X[0, L.NU : L.NU + 3], X[1, L.NU : L.NU + 3] = (1.5, 0.0, 0.0), (-1.5, 0.0, 0.0)
        if k % 3 == 2:  # one pair inside its region
            X[1, L.RHO : L.RHO + 3] = X[0, L.RHO : L.RHO + 3] + np.array([0.05, 0.0, 0.0])
        if k == 11:  # no pair within the horizon at all
            X[:, L.RHO : L.RHO + 3] = 10.0 * np.arange(n)[:, None]
        args = (X, S, Rf, cfg.Q, cfg.k0, cfg.k1, cfg.horizon, ubar)
        pairs = filtered.clear_candidates(X, cfg.horizon)
        assert (pairs.shape[0] > 0) == (k != 11)  # the k-d tree's pairs (none in range: none)
        every = filtered.nominal_is_clear(*args, np.stack(np.triu_indices(n, 1), axis=1))
        assert filtered.nominal_is_clear(*args, pairs) == every
        answers.append(every)
    assert any(answers) and not all(answers) and answers[11]


def test_shortcut_gives_the_bits_of_the_filter_at_every_period(monkeypatch):
    """robust-swap into its crossing: the same records with the shortcut as with the filter's
    Python at every control period, and the shortcut taken on most periods but not all."""
    taken = []

    def counted(*args):
        taken.append(bool(clear(*args)))
        return taken[-1]

    clear = filtered.nominal_is_clear
    sc = robust_swap(duration=5.0)
    monkeypatch.setattr(filtered, "nominal_is_clear", counted)
    fast = run(sc)
    monkeypatch.setattr(filtered, "nominal_is_clear", lambda *args: False)
    full = run(sc)
    assert fast.ok and full.ok
    assert fast.filter_active.any()  # the crossing has begun
    frac = np.mean(taken)
    print(f"\nshortcut on {frac:.1%} of {len(taken)} periods")
    assert 0.5 < frac < 1.0
    for name in ("X", "U", "A", "S", "t"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(full, name), err_msg=name)
