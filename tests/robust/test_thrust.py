"""Attitude-aware thrust f = ‖h‖ max(0, α)^k (issue 13, docs/robust.md): upside-down starts fall
freely while turned away, brake within the position loop's bound, lose less altitude than with the
thesis thrust f = ‖h‖ (within the derived bound) and all converge; ω_d, ω̇_d stay exact and the
attitude Lyapunov function non-increasing."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from conftest import assert_attitude_energy_balance, defects_away_from, random_agents, scenario
from fleetform.analysis.recovery import recovery_of
from fleetform.control.robust import RobustOptions
from fleetform.scenarios.robust import INVERTED_GAINS, robust_inverted
from fleetform.sim.run import aligned_initial_state, controller_snapshot, run
from fleetform.vehicles import layout as L
from fleetform.vehicles.params import QuadrotorGains

#: the first 30 of the 200 starts of robust-inverted (agent 7, the worst of the 200 with both
#: thrusts, rotated 179.96° from its desired attitude, is among them), 120 s
INVERTED_SUBSET = 30
INVERTED_DURATION = 120.0
#: ū = k_ρ + ‖K_ν‖₂: the bound of ‖û‖ of the saturated position loop (4.11) with the scenario's gains
U_BAR = QuadrotorGains(**INVERTED_GAINS).thrust_bound()


def _inverted(alignment):
    sc = robust_inverted(alignment=alignment, duration=INVERTED_DURATION)
    integ = dataclasses.replace(sc.integration, record_every=50)
    res = run(dataclasses.replace(sc, agents=sc.agents[:INVERTED_SUBSET], integration=integ))
    assert res.ok, res.fault
    return res


@pytest.fixture(scope="module")
def inverted_runs():
    """(aware k = 2, thesis f = ‖h‖) results and their recovery figures on the subset."""
    aware, thesis = _inverted(2.0), _inverted(0.0)
    return aware, thesis, recovery_of(aware), recovery_of(thesis)


def _vz(res):
    return np.einsum("tnj,tnj->tn", res.R[:, :, 2, :], res.nu)


def test_inverted_aware_thrust_falls_freely_while_turned_away_and_converges(inverted_runs):
    """While α ≤ 0 the aware thrust is exactly 0, so the agent (started at rest) falls freely,
    vz = g t; every start converges (‖ρ_e‖ ≤ 1 cm at 120 s)."""
    aware, _, rec, _ = inverted_runs
    alpha = aware.A[:, :, L.A_RE + 8]
    assert np.all(aware.f[alpha <= 0.0] == 0.0)
    vz, g = _vz(aware), aware.P[0, L.P_G]
    i_turn = np.argmax(alpha > 0.0, axis=0)
    assert i_turn.min() > 5  # the turns last several samples
    for i, k in enumerate(i_turn):
        np.testing.assert_allclose(vz[:k, i], g * aware.t[:k], rtol=1e-9, atol=1e-9)
    assert rec.converged.all(), np.nonzero(~rec.converged)[0]


@pytest.mark.parametrize("which", [0, 1], ids=["aware", "thesis"])
def test_braking_never_exceeds_the_position_loop_bound(inverted_runs, which):
    """Upward acceleration = (e3ᵀRe3) f/m − g ≤ ‖h‖/m − g ≤ ‖û‖ < ū = k_ρ + ‖K_ν‖₂ (ρ̈_r = 0 here):
    the saturated position loop limits the braking, whatever the thrust shaping."""
    res = inverted_runs[which]
    up = -np.diff(_vz(res), axis=0) / np.diff(res.t)[:, None]  # mean upward acceleration per sample
    assert up.max() < U_BAR, up.max()
    assert up.max() > 0.9 * U_BAR  # and it brakes close to the bound


def test_thesis_loss_within_the_derived_bound(inverted_runs):
    """docs/robust.md: with 0 ≤ f ≤ ‖h‖ ≤ m(g + ū) the thesis thrust falls at most r = 2 + ū/g times
    faster during the turn than the free-falling aware agent and both brake at most at ū, so
    L_thesis ≤ (r T_thesis/T_aware)² L_aware per start, T the turn's length (α ≤ 0). The turns are
    not equal: the thesis thrust's horizontal push tilts h, hence R_d, and lengthens its turn (up to
    ×1.9 over the 200 starts with ū = 8 m/s²), so the plain r² = 7.93 does not bound every start
    (the 200 reach 9.75); with equal turns (ū = 2 m/s²) r² = 4.86 < 5."""
    _, _, ra, rt = inverted_runs
    r = 2.0 + U_BAR / 9.81
    bound = (r * rt.t_turn / ra.t_turn) ** 2
    assert np.all(rt.loss <= bound * ra.loss), (rt.loss / ra.loss / bound).max()
    assert np.all(rt.loss > ra.loss)
    assert np.all(rt.t_turn >= ra.t_turn - 0.1)  # the thesis thrust never turns sooner (0.1 s: samples)


def test_inverted_starts_lose_five_times_less_altitude(inverted_runs):
    """Issue 13: the worst altitude loss with k = 2 is at most a fifth of the thesis thrust's, and
    every start converges with either thrust (the aware one: the test above). Reachable only
    because the scenario's ū = 8 m/s² puts the bound (2 + ū/g)² at 7.93 (docs/robust.md)."""
    _, _, ra, rt = inverted_runs
    print(f"\ninverted ({INVERTED_SUBSET} starts): worst altitude loss {ra.loss.max():.4g} m (aware) vs "
          f"{rt.loss.max():.4g} m (thesis)")  # fmt: skip
    assert rt.loss.max() >= 5.0 * ra.loss.max()
    assert rt.converged.all(), np.nonzero(~rt.converged)[0]


def _aligned(agents, k=2.0):
    return [dataclasses.replace(a, robust=RobustOptions(thrust_alignment=k, agent=a.name)) for a in agents]


def test_omega_d_exact_with_attitude_aware_thrust():
    """ω_d, ω̇_d against finite differences. With k = 2, f is C¹ where α crosses 0, so ω̈_d jumps
    there and the 4th-order stencil is O(dt²): the samples next to a crossing are left out."""
    rng = np.random.default_rng(8)
    agents = _aligned(random_agents(rng, 3, inertia=(0.5, 1.5)))
    dt = 1e-3
    res = run(scenario(agents, duration=1.0, dt=dt, control="continuous", record_every=1))
    assert res.ok, res.fault
    alpha = res.A[:, :, L.A_RE + 8]  # α = e3ᵀ R_e e3
    cross = sorted(set(np.nonzero(np.any(np.diff(alpha > 0.0, axis=0), axis=1))[0].tolist()))
    assert 0 < len(cross) < 10  # some start turned away: the α ≤ 0 branch is exercised
    d_om, d_omd = defects_away_from(res, dt, cross)
    omdd = res.A[:, :, L.A_OMDD : L.A_OMDD + 3]
    assert d_om / (1.0 + np.abs(res.omega_d).max()) < 1e-7
    assert d_omd / (1.0 + np.abs(omdd).max()) < 1e-7


def test_attitude_lyapunov_non_increasing_with_attitude_aware_thrust():
    rng = np.random.default_rng(7)
    agents = _aligned(random_agents(rng, 4, inertia=(0.5, 1.5)))
    res = run(scenario(agents, duration=3.0, control="continuous", record_every=1))
    assert_attitude_energy_balance(res)


def test_thrust_equals_thesis_when_aligned_and_zero_when_turned_away():
    """At R = R_r R_d (α = 1) the thrust is the thesis's ‖h‖; tilted past 90° it is 0."""
    rng = np.random.default_rng(2)
    agents = random_agents(rng, 3)
    sc = scenario(_aligned(agents))
    X = aligned_initial_state(sc, rng.normal(0, 1.0, (3, 3)), rng.normal(0, 1.0, (3, 3)))
    U, A, S, code = controller_snapshot(sc, X)
    U0, _, _, _ = controller_snapshot(scenario(agents), X)
    assert code == 0
    np.testing.assert_allclose(S[:, L.S_ALIGN], 1.0, atol=1e-12)
    np.testing.assert_allclose(U[:, L.U_F], U0[:, L.U_F], rtol=1e-12)
    Xf = X.copy()
    for i in range(3):  # turn the body upside down about its x axis
        R = X[i, L.ROT : L.ROT + 9].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
        Xf[i, L.ROT : L.ROT + 9] = R.ravel()
    U, _, S, _ = controller_snapshot(sc, Xf)
    assert np.all(S[:, L.S_ALIGN] < -0.99)
    assert np.all(U[:, L.U_F] == 0.0)
    assert np.all(S[:, L.S_HNORM] > 1.0)
