"""The safety filter on û (issue 13, control/safety.py): no pair enters another's protected
(downwash) region on robust-swap and on 100 seeded random crossings, the filter is inactive when
all pairs are far, ω_d stays exact between active-set switches, an infeasible QP stops the run
with a diagnosis naming the pair and the time, and bad settings are refused before the run."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from conftest import omega_d_defects
from fleetform.control.safety import (
    FilterInfeasible,
    SafetyFilter,
    SafetyQP,
    pair_clearance,
    rows_apply,
    rows_gram,
    rows_matrix,
    rows_transpose,
)
from fleetform.errors import ParameterError
from fleetform.reference import signals as sig
from fleetform.scenarios.robust import BRISK_GAINS, SWAP_SAFETY, robust_swap
from fleetform.sim.model import Agent, Formation, InitialState, Integration, Scenario
from fleetform.sim.run import check, run
from fleetform.vehicles import layout as L
from fleetform.vehicles.params import QuadrotorGains


def test_swap_keeps_every_pair_outside_the_protected_regions():
    res = run(robust_swap())
    assert res.ok, res.fault
    c = res.clearance
    active = res.filter_active
    off = run(robust_swap(safety=dataclasses.replace(SWAP_SAFETY, enabled=False)))
    assert off.ok, off.fault
    c_off = off.clearance
    print(f"\nrobust-swap: min clearance {c.min():.4g} m with the filter (active {active.mean():.1%} of "
          f"agent-samples), {c_off.min():.4g} m without")  # fmt: skip
    assert c.min() >= 0.0
    assert c_off.min() < 0.0  # without the filter they do enter each other's region
    err = max(v[-1].max() for v in res.error_norms().values())
    assert err < 1e-2  # and they still arrive


def _crossings(n_pairs, seed, duration=12.0):
    """n_pairs independent crossings, 20 m apart: two agents at random points of a circle of radius
    1–2 m cross to the opposite side (turned by a random small angle) at random times."""
    rng = np.random.default_rng(seed)
    agents = []
    side = math.ceil(math.sqrt(n_pairs))
    for p in range(n_pairs):
        centre = np.array([20.0 * (p % side), 20.0 * (p // side), rng.uniform(-0.2, 0.2)])
        t0 = rng.uniform(1.0, 3.0)
        t1 = t0 + rng.uniform(4.0, 7.0)
        r = rng.uniform(1.0, 2.0)
        a = rng.uniform(0, 2 * np.pi)
        for k, (a0, tw) in enumerate(
            ((a, rng.uniform(-0.2, 0.2)), (a + np.pi + rng.uniform(-0.3, 0.3), 0.0))
        ):
            nm = f"p{p}a{k}"
            q0 = centre + r * np.array([math.cos(a0), math.sin(a0), 0.0])
            q1 = centre + r * np.array([math.cos(a0 + np.pi + tw), math.sin(a0 + np.pi + tw), 0.0])
            agents.append(Agent(
                name=nm, gains=QuadrotorGains(**BRISK_GAINS, agent=nm), shape=sig.segment(q0, q1, t0, t1),
                initial=InitialState(rho=(float(q0[0]), float(q0[1]), float(q0[2]) - 1.0)),
            ))  # fmt: skip
    return Scenario(
        agents=tuple(agents),
        formation=Formation(rho_f=sig.constant((0.0, 0.0, -1.0)), psi=sig.scalar_constant(0.0), min_separation=0.0),
        integration=Integration(duration=duration, dt=2e-3, record_every=5),
        safety=SWAP_SAFETY,
    )  # fmt: skip


def test_hundred_random_crossings_keep_the_clearance():
    sc = _crossings(100, seed=2026)
    res = run(sc)
    assert res.ok, res.fault
    c = res.clearance
    # without the filter the references (and so the agents) do meet
    rho_r = res.rho_r
    c_ref = pair_clearance(rho_r, SWAP_SAFETY.radius, SWAP_SAFETY.height)[0]
    print(f"\n100 crossings: min clearance {c.min():.4g} m with the filter; references {c_ref.min():.4g} m")
    assert c_ref.min() < 0.0
    assert c.min() >= 0.0


def test_filter_inactive_when_all_pairs_are_far():
    """Far apart, û is unchanged to round-off: the same arrays as without the filter."""
    sc = robust_swap(duration=3.0)
    far = tuple(
        dataclasses.replace(a, shape=sig.constant((10.0 * i, 0.0, 0.0)), initial=InitialState(rho=(10.0 * i, 0.0, -1.0)))
        for i, a in enumerate(sc.agents)
    )  # fmt: skip
    on = run(dataclasses.replace(sc, agents=far))
    off = run(dataclasses.replace(sc, agents=far, safety=dataclasses.replace(SWAP_SAFETY, enabled=False)))
    assert on.ok and off.ok
    assert not on.filter_active.any()
    np.testing.assert_allclose(on.u, off.u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(on.X, off.X, rtol=0, atol=1e-12)


def test_omega_d_exact_between_active_set_switches():
    """Along the filtered swap, ω_d and ω̇_d match finite differences except next to the samples
    where some agent's active set switches (there λ̇ jumps: docs/robust.md). A switch can keep every
    agent active (four active pairs becoming two), so it is read from filter_set, not filter_active."""
    dt = 1e-3
    sc = robust_swap(duration=9.0)
    sc = dataclasses.replace(sc, integration=dataclasses.replace(sc.integration, record_every=1))
    res = run(sc)
    assert res.ok, res.fault
    active, sets = res.filter_active, res.filter_set
    k0, k1 = 4000, 8000  # the crossing
    assert active[k0:k1].any()
    np.testing.assert_array_equal(active, sets != 0)
    switch = np.nonzero(np.any(np.diff(sets, axis=0) != 0, axis=1))[0]
    # the crossing has a switch that leaves all four agents active (the activity does not show it)
    assert np.any(np.all(active[switch[(switch > k0) & (switch < k1)]], axis=1))
    defects = []
    lo = k0
    for s in [*switch[(switch > k0) & (switch < k1)], k1]:
        hi = s - 3
        if hi - lo > 20:
            part = dataclasses.replace(res, t=res.t[lo:hi], X=res.X[lo:hi], U=res.U[lo:hi], A=res.A[lo:hi],
                                       S=res.S[lo:hi])  # fmt: skip
            defects.append(omega_d_defects(part, dt))
        lo = s + 4
    d = np.array(defects)
    scale = 1.0 + np.abs(res.omega_d).max()
    print(f"\nfiltered swap: {len(defects)} windows, largest ω_d defect {d[:, 0].max() / scale:.3g}, "
          f"ω̇_d {d[:, 1].max() / scale:.3g} (relative)")  # fmt: skip
    assert d[:, 0].max() / scale < 1e-6
    assert d[:, 1].max() / scale < 1e-5


def test_infeasible_qp_stops_with_the_pair_and_time():
    """Two agents rushing at each other with almost no thrust margin for the filter: the run stops
    with FAULT_QP_INFEASIBLE, names the pair and keeps the partial result. (Every QP of this run is
    feasible: the pair closes in too fast for the barrier condition, whose row stays slack until the
    pair is inside; the filter stops there, docs/robust.md.)"""
    sc = robust_swap(duration=6.0)
    a, b = sc.agents[0], sc.agents[2]
    a = dataclasses.replace(a, shape=sig.constant((-2.0, 0.0, 0.0)),
                            initial=InitialState(rho=(-2.0, 0.0, -1.0), nu=(4.0, 0.0, 0.0)))  # fmt: skip
    b = dataclasses.replace(b, shape=sig.constant((2.0, 0.0, 0.0)),
                            initial=InitialState(rho=(2.0, 0.0, -1.0), nu=(-4.0, 0.0, 0.0)))  # fmt: skip
    tight = dataclasses.replace(SWAP_SAFETY, thrust_fraction=0.05)
    res = run(dataclasses.replace(sc, agents=(a, b), safety=tight))
    assert not res.ok
    assert res.fault["code"] == L.FAULT_QP_INFEASIBLE
    assert (
        "uav1" in res.fault["diagnosis"]
        and "uav3" in res.fault["diagnosis"]
        and "t = " in res.fault["diagnosis"]
    )
    assert res.t.size > 1
    # it stopped where the pair entered the region, before flying through it
    assert res.clearance[:-1].min() >= 0.0 > res.clearance[-1]


def _head_on(closing_speed, gap):
    """robust-swap's uav1 and uav3 alone, ``gap`` m apart in x at t = 0, closing at ``closing_speed``
    m/s, each bound for the other's start."""
    sc = robust_swap(duration=4.0)
    a, b = sc.agents[0], sc.agents[2]
    h, v = 0.5 * gap, 0.5 * closing_speed
    a = dataclasses.replace(
        a, shape=sig.constant((h, 0.0, 0.0)), initial=InitialState(rho=(-h, 0.0, -1.0), nu=(v, 0.0, 0.0))
    )
    b = dataclasses.replace(
        b, shape=sig.constant((-h, 0.0, 0.0)), initial=InitialState(rho=(h, 0.0, -1.0), nu=(-v, 0.0, 0.0))
    )
    return dataclasses.replace(sc, agents=(a, b))  # fmt: skip


def test_the_filter_keeps_pairs_apart_up_to_its_closing_speed_and_says_so_beyond():
    """safety.closing_speed_max, p (D − c²/D)/2 at D = horizon (p the slower pole of s² + k1 s + k0),
    is what the barrier condition can brake from the horizon: a pair entering it at 0.9 of that
    speed is kept outside its region, while one at three times it (4 m apart, as an audit found:
    the row stays slack, the agents meet) stops the run naming the figure and what to raise. A
    horizon inside the region is refused."""
    vmax = SWAP_SAFETY.closing_speed_max
    assert vmax == pytest.approx(0.5 * 1.0 * (5.0 - 0.75**2 / 5.0))  # k0 = 1, k1 = 2: p = 1
    D = 0.999 * SWAP_SAFETY.horizon
    res = run(_head_on(0.9 * 0.5 * (D - 0.75**2 / D), D))
    assert res.ok, res.fault
    assert res.clearance.min() > 0.0 and res.filter_active.any()
    res = run(_head_on(3.0 * vmax, 4.0))
    assert not res.ok and res.fault["code"] == L.FAULT_QP_INFEASIBLE
    assert (
        f"≈ {vmax:.3g} m/s" in res.fault["diagnosis"] and "raise safety.k0 and k1" in res.fault["diagnosis"]
    )
    assert not 0.0 < SafetyFilter(k0=4.0, k1=1.0).closing_speed_max < np.inf  # complex poles: no bound


def test_thrust_cuts_check_their_last_round():
    """Random two-agent states with an active pair row and a tight thrust bound (ū 0.3–1 m/s²): the
    cutting planes converge within CUT_ROUNDS, and the point returned meets every row and bound.
    (With 5 rounds and the last round's point never checked, 86 of these 300 stopped with "the
    thrust bound cannot be kept", 34 of them on a point that already met it: an audit finding.)"""
    cfg = SafetyFilter(radius=0.3, height=0.75)
    Rf = (np.eye(3), np.zeros((3, 3)), np.zeros((3, 3)))
    rr = tuple(np.zeros((2, 3)) for _ in range(3))
    rng = np.random.default_rng(0)
    cut = 0
    for _ in range(300):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        pos = np.array([d * rng.uniform(0.8, 1.2), np.zeros(3)])
        vel = np.array([-d * rng.uniform(0.2, 0.6), np.zeros(3)]) + rng.normal(scale=0.2, size=(2, 3))
        u = rng.normal(scale=0.5, size=(2, 3))
        ubar = rng.uniform(0.3, 1.0, size=2)
        qp = SafetyQP(cfg, ubar, ["a", "b"])
        x = qp.solve(0.0, u, Rf, (pos, vel), rr)
        assert np.all(np.linalg.norm(x, axis=1) <= ubar * (1.0 + 1e-6))
        a, beta = qp._pair_rows(Rf, (pos, vel), rr, 0)
        assert np.all(rows_apply(qp.pi, qp.pj, a[0], x) <= beta[0] + 1e-6 * (1.0 + np.abs(beta[0])))
        cut += qp.cut_agent.size > 0
    assert cut > 100  # the bound was at stake in many of them


def test_qp_without_solution_names_the_pair():
    """A pair just outside its region closing in at 0.5 m/s needs a relative deceleration of
    −β/‖a‖ = 0.24 m/s² along the line of centres; each agent may use ū = 0.1 m/s²: no û' meets both the
    pair row and the thrust bounds, and the filter says so with the pair and the time."""
    cfg = SWAP_SAFETY  # r = 0.3 m, c = 0.75 m, k0 = 1/s², k1 = 2/s
    qp = SafetyQP(cfg, np.array([0.1, 0.1]), ["a", "b"])
    Rf = (np.eye(3), np.zeros((3, 3)), np.zeros((3, 3)))
    rho = (np.array([[0.35, 0.0, 0.0], [0.0, 0.0, 0.0]]), np.array([[-0.25, 0.0, 0.0], [0.25, 0.0, 0.0]]))
    rr = tuple(np.zeros((2, 3)) for _ in range(3))
    with pytest.raises(FilterInfeasible, match=r"t = 1\.5 s.*\('a', 'b'\)") as exc:
        qp.solve(1.5, np.zeros((2, 3)), Rf, rho, rr)
    assert exc.value.pair == ("a", "b") and exc.value.time == 1.5
    # with ū = 0.15 m/s² (0.3 > 0.24 together) the same pair is kept apart: its row holds
    x = SafetyQP(cfg, np.array([0.15, 0.15]), ["a", "b"]).solve(1.5, np.zeros((2, 3)), Rf, rho, rr)
    assert x[0, 0] - x[1, 0] <= -0.239 and np.all(np.linalg.norm(x, axis=1) <= 0.15 * (1 + 1e-6))


def _dense(I, J, V, n):
    """The rows as the dense (m, 3n) matrix: +V at agent I, −V at agent J (J < 0: none)."""
    G = np.zeros((I.size, n, 3))
    G[np.arange(I.size), I] += V
    two = J >= 0
    G[np.arange(I.size)[two], J[two]] -= V[two]
    return G.reshape(I.size, 3 * n)


def test_rows_by_structure_are_the_dense_products():
    """The filter keeps its rows by structure (agents I, J and vectors V) instead of the dense G:
    G x, Gᵀλ and G Hᵀ equal the dense products to rounding, on random pair and cut rows sharing
    agents (a chain, a star, a cut on a paired agent, a zero entry), and the QP's CSC matrix is the
    dense one's, entry for entry (so OSQP sees the same problem)."""
    rng = np.random.default_rng(11)
    n = 9
    I = np.array([0, 1, 2, 0, 5, 1, 8, 3])
    J = np.array([1, 2, 3, 4, 6, -1, -1, -1])  # the last three rows are thrust cuts
    V, H = rng.normal(size=(2, I.size, 3))
    V[2, 1] = 0.0
    G, GH = _dense(I, J, V, n), _dense(I, J, H, n)
    x = rng.normal(size=(n, 3))
    lam = rng.normal(size=I.size)
    assert np.abs(rows_apply(I, J, V, x) - G @ x.ravel()).max() < 1e-14
    assert np.abs(rows_transpose(I, J, V, lam, n).ravel() - G.T @ lam).max() < 1e-14
    assert np.abs(rows_gram(I, J, V, H) - G @ GH.T).max() < 1e-14
    assert np.abs(rows_gram(I, J, V, H)).min() == 0.0  # rows on disjoint agents: exactly zero
    import scipy.sparse as sp

    A, B = rows_matrix(I, J, V, n), sp.csc_matrix(G)
    assert A.shape == B.shape
    for part in ("indptr", "indices", "data"):
        assert np.array_equal(getattr(A, part), getattr(B, part)), part


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(radius=0.0), r"safety.radius: must be finite and > 0, got 0.0"),
        (dict(height=-1.0), r"safety.height: must be finite and > 0, got -1.0"),
        (dict(height=0.2, radius=0.3), r"safety.height: .* must be ≥ safety.radius = 0.3, got 0.2"),
        (dict(radius=2.5, height=3.0), r"safety.radius: 2.5 m .* larger than the formation allows: the shape points of agents 'uav\d' and 'uav\d'"),
        (dict(horizon=0.5), r"safety.horizon: .* must exceed the protected region's half-height safety.height = 0.75 m, got 0.5"),
    ],
)  # fmt: skip
def test_bad_safety_settings_are_refused(change, match):
    sc = robust_swap()
    with pytest.raises(ParameterError, match=match):
        check(dataclasses.replace(sc, safety=dataclasses.replace(SWAP_SAFETY, **change)))


def test_a_run_with_the_filter_keeps_the_records_of_any_run():
    """On rotors with a mixer (``hardware``) a filtered run records the rotor thrusts like any run
    (they add up to the collective thrust), and with ``safety.enabled = false`` the run takes the
    loop without the filter, with its progress reports; both record the clearance."""
    from fleetform.vehicles.hardware import HardwareConfig

    hw = HardwareConfig(thrust_max=100.0, thrust_min=0.0, saturation="none")
    sc = robust_swap(duration=0.3)
    sc = dataclasses.replace(sc, agents=tuple(dataclasses.replace(a, hardware=hw) for a in sc.agents))
    for enabled in (True, False):
        seen = []
        res = run(dataclasses.replace(sc, safety=dataclasses.replace(SWAP_SAFETY, enabled=enabled)),
                  progress=lambda done, total, seen=seen: seen.append((done, total)))  # fmt: skip
        assert res.ok, res.fault
        T = res.extra["rotor_thrust"][1]
        assert T.shape == (res.t.size, 4, 4)
        np.testing.assert_allclose(T.sum(axis=2), res.f, rtol=1e-12)
        assert res.clearance.shape == res.t.shape and res.clearance.min() > 0.0
        if not enabled:
            assert seen and seen[-1] == (300, 300)
