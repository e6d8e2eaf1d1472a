"""Thesis claims for single agents (Section 4.1, docs/thesis-errata.md): convergence, Lyapunov functions,
almost-global attitude convergence, invariances, exact ω_d/ω̇_d, flatness round trip, and negative
controls showing that each printed form marked C in docs/thesis-errata.md breaks one of these checks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import omega_d_defects, random_agents, scenario
from fleetform.geometry.rotations import rot_z
from fleetform.geometry.saturation import sigma_potential
from fleetform.reference import signals as sig
from fleetform.scenarios.thesis import thesis_single
from fleetform.sim.model import Agent, Formation, InitialState
from fleetform.sim.run import aligned_initial_state, flatness_round_trip, run
from fleetform.vehicles import layout as L
from fleetform.vehicles.params import QuadrotorGains

# ---------------------------------------------------------------- measurements used by several tests


def final_errors(res, t_from):
    k = res.t >= t_from - 1e-12
    return {name: float(v[k].max()) for name, v in res.error_norms().items()}


def lyapunov_defects(res):
    """(largest increase of V between records, largest |V(t) − V(0) + ∫ω_eᵀK_ωω_e dt|)."""
    V = res.V_att
    W = res.dissipated
    increase = float(np.max(np.diff(V, axis=0)))
    balance = float(np.max(np.abs(V - V[0] + (W - W[0]))))
    return increase, balance


def lyapunov_run(printed=0, seed=7, n=6, duration=4.0):
    rng = np.random.default_rng(seed)
    # J at the thesis's scale (J = I there), full and anisotropic: the identity is then limited by
    # round-off, not by RK4 truncation of a stiff attitude loop
    agents = random_agents(rng, n, inertia=(0.5, 1.5))
    agents = tuple(dataclasses.replace(a, printed_forms=printed) for a in agents)
    return run(scenario(agents, duration=duration, control="continuous", record_every=1))


def flatness_error(printed=0):
    agent = Agent("q", shape=sig.constant((0.0, 0.3, 0.0)), printed_forms=printed)
    return float(flatness_round_trip(scenario([agent]), duration=5.0, dt=1e-3).max())


# ---------------------------------------------------------------- the claims


def test_thesis_single_agent_converges_by_20s():
    """(4.83)–(4.84) on (4.87): every error below 1e-3 by t = 20 s."""
    res = run(thesis_single())
    assert res.ok
    errs = final_errors(res, 20.0)
    assert max(errs.values()) < 1e-3, errs


def test_flatness_round_trip():
    """(4.2) integrated open loop with f_r, τ_r reproduces ρ_r within 1e-6 m over 5 s (dt = 1 ms)."""
    assert flatness_error() <= 1e-6


def test_attitude_lyapunov_exact_with_full_inertia_and_anisotropic_gains():
    """V never increases and V(t) − V(0) + ∫ω_eᵀK_ωω_e dt stays at round-off (J ≠ I, K_ν, K_ω anisotropic)."""
    res = lyapunov_run()
    assert res.ok
    increase, balance = lyapunov_defects(res)
    assert increase <= 1e-12, increase
    assert balance <= 1e-9, balance
    assert np.all(res.V_att[0] > 1e-2)  # the check is not vacuous


def test_position_lyapunov_decreases_with_zero_attitude_error():
    """With R_e = I and ω_e = 0 at t = 0, the attitude error stays zero and V₁ (4.13) decreases."""
    rng = np.random.default_rng(3)
    agents = random_agents(rng, 4, pos_err=2.0)
    sc = scenario(agents, duration=6.0, control="continuous", record_every=5)
    X0 = aligned_initial_state(sc, rng.normal(0, 2.0, (4, 3)), rng.normal(0, 1.5, (4, 3)))
    agents = tuple(
        dataclasses.replace(
            a,
            initial=InitialState(
                rho=tuple(x[0:3]), nu=tuple(x[3:6]), R=x[6:15].reshape(3, 3), omega=tuple(x[15:18])
            ),
        )  # fmt: skip
        for a, x in zip(agents, X0, strict=True)
    )
    res = run(dataclasses.replace(sc, agents=agents))
    assert res.ok
    assert float(np.max(res.V_att)) < 1e-12
    k_rho = np.array([a.gains.k_rho for a in agents])
    p = np.array([a.gains.p for a in agents])
    V1 = k_rho * sigma_potential(res.rho_e, p) + 0.5 * np.sum(res.nu_e**2, axis=-1)
    assert float(np.max(np.diff(V1, axis=0))) <= 1e-10
    assert np.all(V1[-1] < 0.5 * V1[0])


def test_almost_global_convergence_from_200_attitudes():
    """200 seeded attitudes uniform on SO(3) (upside-down included), metres of position and velocity
    error: every run converges. (One fleet of independent agents with one mass: it takes the
    agent-SIMD path, sim/simd.py, a fifth of the general loop's time.)"""
    rng = np.random.default_rng(2019)
    n = 200
    # an attitude loop that leaves the unstable equilibria (rotations by π) briskly: the escape rate
    # grows with κ·(k_s differences)/K_ω; with nearly equal k_s an upside-down start lingers for
    # seconds while full thrust pushes it down (the thesis's f = ‖h‖ ignores the attitude error)
    gains = QuadrotorGains(k_rho=1.0, K_nu=np.eye(3), kappa=5.0, k_s=(1.0, 2.0, 3.0), K_omega=3.0 * np.eye(3))
    agents = random_agents(rng, n, anisotropic=False, pos_err=2.0, vel_err=1.0, gains=gains, mass=1.0)
    up_down = sum(a.initial.R[2, 2] < 0 for a in agents)
    # the slowest fall ~150 m while recovering from upside down; the saturated position loop
    # (‖u‖ < k_ρ + ‖K_ν‖) then needs ~100 s to come back
    res = run(scenario(agents, duration=150.0, record_every=250))
    assert res.ok, res.fault
    err = np.maximum.reduce([v for v in res.error_norms().values()])
    assert np.all(err[-1] < 1e-3), err[-1].max()
    not_conv = err > 1e-2
    last_bad = np.array([res.t[np.nonzero(not_conv[:, i])[0].max()] if not_conv[:, i].any() else 0.0
                         for i in range(n)])  # fmt: skip
    slowest = int(np.argmax(last_bad))
    print(f"\nalmost-global: {n} runs ({up_down} started upside down) all converged; "
          f"slowest agent {slowest} below 1e-2 after t = {last_bad[slowest]:.2f} s")  # fmt: skip
    assert up_down > 40


def test_invariance_rotating_inertial_frame_about_e3():
    """Rotating the whole problem about e3 (trajectory, formation frame, initial state, body axes,
    J and K_ω conjugated) leaves every error norm unchanged.

    The angle is π: the minimal-tilt yaw of R_r and R_d is tied to the inertial frame, and with
    distinct k_s the attitude potential Σk_s(1 − e_sᵀR_e e_s) tells body x from y, so only the
    rotations about e3 that map each e_s to ±e_s (angle π) are exact symmetries of the closed loop
    (see docs/conventions.md)."""
    rng = np.random.default_rng(11)
    agents = random_agents(rng, 3)
    a = np.pi
    Q = rot_z(a)
    base = thesis_single().formation
    # ρ_f' = Q ρ_f: a helix rotated by a is the same helix with phase + a; here build it generally
    rho_f = sig.polynomial(np.zeros((1, 3))) + sig.helix((0, 0, 0), 1.0, 1.0, phase=a, z_amplitude=1.0)
    form_rot = Formation(rho_f=rho_f, psi=sig.scalar_line(a, 1.0), axis=(0, 0, 1))
    rot_agents = []
    for ag in agents:
        ini = ag.initial
        R = Q @ ini.R @ Q.T
        g = dataclasses.replace(ag.gains, K_omega=Q @ ag.gains.K_omega @ Q.T)
        prm = dataclasses.replace(ag.params, inertia=Q @ ag.params.inertia @ Q.T)
        rot_agents.append(dataclasses.replace(
            ag, params=prm, gains=g,
            initial=InitialState(rho=tuple(Q @ ini.rho), nu=tuple(Q @ ini.nu), R=R, omega=tuple(Q @ ini.omega)),
        ))  # fmt: skip
    r0 = run(scenario(agents, duration=3.0, formation=base))
    r1 = run(scenario(rot_agents, duration=3.0, formation=form_rot))
    for k, v in r0.error_norms().items():
        np.testing.assert_allclose(r1.error_norms()[k], v, rtol=1e-9, atol=1e-11, err_msg=k)


def test_invariance_changing_formation_frame():
    """The same references expressed with another formation frame (R_f = R_z(t) vs R_f = I, shapes
    adjusted so ρ_r is identical) give identical error norms (radial σ, isotropic gains)."""
    rng = np.random.default_rng(5)
    agents = random_agents(rng, 3, anisotropic=False)
    r = 0.3
    shape_rot = sig.constant((0.0, r, 0.0))  # in F = R_z(t): ρ_r = ρ_f + R_z(t) (0, r, 0)
    shape_fix = sig.sinusoid((-r, r, 0.0), (1.0, 1.0, 0.0), (0.0, np.pi / 2, 0.0))  # R_z(t)(0,r,0) in I
    f_rot = thesis_single().formation
    f_fix = Formation(rho_f=sig.thesis_487a(), psi=sig.scalar_constant(0.0))
    r0 = run(
        scenario([dataclasses.replace(a, shape=shape_rot) for a in agents], duration=3.0, formation=f_rot)
    )
    r1 = run(
        scenario([dataclasses.replace(a, shape=shape_fix) for a in agents], duration=3.0, formation=f_fix)
    )
    np.testing.assert_allclose(r0.rho_r, r1.rho_r, atol=1e-12)
    for k, v in r0.error_norms().items():
        np.testing.assert_allclose(r1.error_norms()[k], v, rtol=1e-8, atol=1e-10, err_msg=k)


def test_omega_d_and_its_derivative_are_exact_along_the_closed_loop():
    """ω_d and ω̇_d recorded along a closed-loop run match finite differences (4th-order central) of
    the recorded f_d and ω_d: the actual closed loop, not the designed one."""
    rng = np.random.default_rng(1)
    agents = random_agents(rng, 3, inertia=(0.5, 1.5))
    dt = 1e-3
    res = run(scenario(agents, duration=1.0, dt=dt, control="continuous", record_every=1))
    d_om, d_omd = omega_d_defects(res, dt)
    omdd = res.A[:, :, L.A_OMDD : L.A_OMDD + 3]
    assert d_om / (1.0 + np.abs(res.omega_d).max()) < 1e-7
    assert d_omd / (1.0 + np.abs(omdd).max()) < 1e-7


# ---------------------------------------------------------------- negative controls (docs/thesis-errata.md, C)


def test_negative_control_printed_thrust_sign_diverges():
    """(4.17)–(4.20) as printed realises −u: the single-agent run no longer converges."""
    sc = thesis_single(duration=20.0)
    sc = dataclasses.replace(sc, agents=tuple(dataclasses.replace(a, printed_forms=L.PRINTED_THRUST_SIGN)
                                              for a in sc.agents))  # fmt: skip
    res = run(sc)
    if res.ok:
        assert max(final_errors(res, 20.0).values()) > 1e-3
    else:
        assert res.fault["code"] in (L.FAULT_DIVERGED, L.FAULT_FD3, L.FAULT_THRUST)


@pytest.mark.parametrize("bit", [L.PRINTED_OMEGA_D, L.PRINTED_NO_J, L.PRINTED_OMEGA_R_DOT])
def test_negative_control_printed_forms_break_the_lyapunov_identity(bit):
    """Printed (4.27) ω_d, (4.32) without J, and printed (4.52) ω̇_r each break V's energy balance."""
    res = lyapunov_run(printed=bit)
    increase, balance = lyapunov_defects(res) if res.ok else (np.inf, np.inf)
    assert balance > 1e-6 or increase > 1e-9


def test_negative_control_printed_omega_r_dot_breaks_flatness_round_trip():
    assert flatness_error(L.PRINTED_OMEGA_R_DOT) > 1e-3


def test_uniform_attitudes_really_are_uniform():
    """Sanity of the sampling used above: scipy's uniform rotations include upside-down attitudes."""
    R = Rotation.random(2000, random_state=0).as_matrix()
    assert abs(np.mean(R[:, 2, 2] < 0) - 0.5) < 0.05
