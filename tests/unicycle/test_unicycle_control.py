"""The controller: derivatives of the virtual input and of the desired heading rate against finite
differences along the actual closed loop, the realisation identities of R1/R2, the mass matrix of
(3.75)/(3.80) corrected, the Lyapunov functions of the coupled position loops, and the printed
design (3.33)–(3.53) failing on the thesis circle (docs/thesis-errata.md)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fleetform.coupling.graph import Coupling, Edge
from fleetform.geometry.saturation import sigma_potential
from fleetform.reference import signals as sig
from fleetform.scenarios.unicycle import thesis_34
from fleetform.unicycle.control import (
    X_OMEGA,
    X_PHI,
    X_THD,
    X_V,
    evaluate,
    plan,
    printed_force_and_heading,
    printed_omega_d,
    reference,
    virtual_input,
)
from fleetform.unicycle.model import UnicycleController, UnicycleGains, UnicycleParams
from fleetform.unicycle.result import pad3
from fleetform.unicycle.run import initial_state

H = 1e-6


def _three(law: str, p, rng, masses=(1.0, 1.0, 1.0), K_nu=None):
    """Three robots of the thesis study (agents r1, r2 plus r3) under ``law`` on a path graph with
    unequal gains, so that K̃ is indefinite, with σ order p (None: linear)."""
    sc = thesis_34(coupled=True, law="consensus")
    a3 = dataclasses.replace(sc.agents[1], name="r3")
    agents = []
    for k, a in enumerate((*sc.agents, a3)):
        K = K_nu if K_nu is not None else np.array([[2.0 + k, 0.4], [0.4, 1.5]])
        agents.append(dataclasses.replace(
            a, params=dataclasses.replace(a.params, mass=masses[k], agent=a.name),
            gains=UnicycleGains(k_rho=1.0 + k, K_nu=K, c_R=1.0, c_omega=1.0, p=p, agent=a.name)))  # fmt: skip
    edges = (Edge("r1", "r2", 0.7, 0.4), Edge("r2", "r3", 1.3, 0.9))
    return dataclasses.replace(sc, agents=tuple(agents), coupling=Coupling(law=law, edges=edges))


@pytest.mark.parametrize("law", ["none", "thesis", "consensus"])
@pytest.mark.parametrize("p", [None, 1.0, 2.5])
def test_virtual_input_derivative(law, p):
    """û̇ of the law along (ρ̇_e, ν̇_e) equals the finite difference of û along that direction."""
    rng = np.random.default_rng(3)
    P = plan(_three(law, p, rng))
    for _ in range(5):
        e, w, ed, wd = (rng.normal(0, 2, 3) + 1j * rng.normal(0, 2, 3) for _ in range(4))
        u, ud, _ = virtual_input(P, e, w, ed, wd)
        up = virtual_input(P, e + H * ed, w + H * wd)[0]
        um = virtual_input(P, e - H * ed, w - H * wd)[0]
        assert np.max(np.abs(ud - (up - um) / (2 * H))) < 1e-6 * max(1.0, np.abs(ud).max())


def test_thesis_law_linear_is_the_uncoupled_law():
    """docs/thesis-errata.md Findings: with σ linear, equal gains and k̃_ρ = k̃_ν (as in (3.89)),
    K̃⁻¹(−kK̃ρ_e − KK̃ν_e) = −kρ_e − Kν_e: the generalized-coordinate coupling (3.68)/(3.72) does
    nothing; it acts only through the saturation."""
    rng = np.random.default_rng(4)
    e, w = rng.normal(0, 3, 3) + 1j * rng.normal(0, 3, 3), rng.normal(0, 3, 3) + 1j * rng.normal(0, 3, 3)
    edges = (Edge("r1", "r2", 0.7), Edge("r2", "r3", 5.0))
    for p, same in ((None, True), (1.0, False)):
        sc = _three("thesis", p, rng, K_nu=2.0 * np.eye(2))
        sc = dataclasses.replace(sc, agents=tuple(
            dataclasses.replace(a, gains=dataclasses.replace(a.gains, k_rho=1.5)) for a in sc.agents),
            coupling=Coupling(law="thesis", edges=edges))  # fmt: skip
        diff = np.max(np.abs(virtual_input(plan(sc), e, w)[0]
                             - virtual_input(plan(dataclasses.replace(sc, coupling=Coupling())), e, w)[0]))  # fmt: skip
        assert (diff < 1e-12) if same else (diff > 0.1), (p, diff)


def _perturbed_states(sc, rng, count=4):
    """States near the thesis initial state with random perturbations (v kept away from 0)."""
    X0 = initial_state(sc)
    for _ in range(count):
        X = X0.copy()
        X[:, 0:2] += rng.normal(0, 0.5, (X.shape[0], 2))
        X[:, X_PHI] += rng.normal(0, 0.5, X.shape[0])
        X[:, X_V] = np.abs(X[:, X_V]) + rng.uniform(0.3, 1.0, X.shape[0])
        X[:, X_OMEGA] += rng.normal(0, 1.0, X.shape[0])
        X[:, X_THD] += rng.normal(0, 0.5, X.shape[0])
        yield float(rng.uniform(0, 5)), X


@pytest.mark.parametrize("law", ["none", "thesis", "consensus"])
def test_desired_heading_rate_is_exact_along_the_closed_loop(law):
    """ω_d, ω̇_d and û, û̇ of the backstepping realisation are exact time derivatives along the
    actual closed loop (the state moving with its own vector field), no finite differences or
    filters inside (docs/thesis-errata.md (3.51)–(3.59): nothing needs τ, so no loop)."""
    rng = np.random.default_rng(5)
    sc = _three(law, 1.0, rng, masses=(1.0, 1.7, 0.6))
    sc = dataclasses.replace(sc, agents=tuple(
        dataclasses.replace(a, params=UnicycleParams(mass=a.params.mass, inertia=0.3 + i, wheel_force_max=1e9))
        for i, a in enumerate(sc.agents)))  # fmt: skip
    P = plan(sc)
    for t, X in _perturbed_states(sc, rng):
        ev = evaluate(P, t, X)
        assert ev.fault == 0 and not ev.saturated.any()
        h = 1e-6
        ep = evaluate(P, t + h, X + h * ev.dX)
        em = evaluate(P, t - h, X - h * ev.dX)
        fd_w = (ep.omega_d - em.omega_d) / (2 * h)
        fd_u = (ep.u - em.u) / (2 * h)
        assert np.max(np.abs(ev.omega_d_dot - fd_w)) < 1e-5 * max(1.0, np.abs(ev.omega_d_dot).max())
        assert np.max(np.abs(ev.u_dot - fd_u)) < 1e-5 * max(1.0, np.abs(ev.u_dot).max())
        # and the heading error obeys (2.57) exactly: J ω̇_e = −c_ω ω_e − c_R sin φ_e
        om_e_dot = (ep.omega_e - em.omega_e) / (2 * h)
        rhs = (-P.c_omega * ev.omega_e - P.c_R * np.sin(ev.phi_e)) / P.J
        assert np.max(np.abs(om_e_dot - rhs)) < 1e-5 * max(1.0, np.abs(rhs).max())


def _actual_nu_e_dot(P, t, X, ev):
    """ν̇_e = −S̄(ω_f)ν_e + R_fᵀ(ρ̈_r − ρ̈) with ρ̈ = d/dt(v e^{iφ}) from the vector field (3.9)."""
    _, psi, R_f, ref = reference(P, t)
    H = np.exp(1j * X[:, X_PHI])
    rho_dd = H * (ev.dX[:, X_V] + 1j * X[:, X_V] * X[:, X_OMEGA])
    return -1j * psi[1] * ev.nu_e + np.conj(R_f[0]) * (ref.rho[2] - rho_dd), np.conj(R_f[0]) * H


def test_backstepping_realises_the_virtual_input_up_to_the_cascade_term():
    """(3.24b) with the R1 realisation: ν̇_e = −S̄(ω_f)ν_e + û − v ω_e R_fᵀR e2 exactly, so with
    ω_e = 0 the virtual input is realised (and f alone never needs a square root)."""
    rng = np.random.default_rng(6)
    sc = thesis_34()
    P = plan(sc)
    for t, X in _perturbed_states(sc, rng):
        ev = evaluate(P, t, X)
        nde, RfR = _actual_nu_e_dot(P, t, X, ev)
        _, psi, _, _ = reference(P, t)
        cascade = -X[:, X_V] * ev.omega_e * RfR * 1j
        assert np.max(np.abs(nde - (-1j * psi[1] * ev.nu_e + ev.u + cascade))) < 1e-10
        X2 = X.copy()  # the same state with ω_e = 0
        X2[:, X_OMEGA] = ev.omega_r + ev.omega_d
        ev2 = evaluate(P, t, X2)
        assert np.max(np.abs(ev2.omega_e)) < 1e-12
        nde2, _ = _actual_nu_e_dot(P, t, X2, ev2)
        assert np.max(np.abs(nde2 - (-1j * psi[1] * ev2.nu_e + ev2.u))) < 1e-10


def test_offaxle_realises_the_virtual_input_exactly():
    """R2: the point p = ρ + d R e1 has p̈ = p̈_r − R_f û for every state: its errors obey
    ν̇_p,e = −S̄(ω_f)ν_p,e + û (checked by a finite difference of the recorded point errors)."""
    rng = np.random.default_rng(8)
    sc = dataclasses.replace(thesis_34(), controller=UnicycleController("offaxle", 0.3))
    P = plan(sc)
    for t, X in _perturbed_states(sc, rng):
        ev = evaluate(P, t, X)
        h = 1e-6
        ep, em = evaluate(P, t + h, X + h * ev.dX), evaluate(P, t - h, X - h * ev.dX)
        _, psi, _, _ = reference(P, t)
        fd = (ep.nu_e_point - em.nu_e_point) / (2 * h)
        assert np.max(np.abs(fd - (-1j * psi[1] * ev.nu_e_point + ev.u))) < 1e-6
        fdp = (ep.rho_e_point - em.rho_e_point) / (2 * h)
        assert np.max(np.abs(fdp - (-1j * psi[1] * ev.rho_e_point + ev.nu_e_point))) < 1e-6  # (3.24a)


def test_mass_matrix_of_the_thesis_law():
    """docs/thesis-errata.md (3.75)/(3.80): with unequal masses the stacked forces are (M K̃⁻¹)Ũ, so that the
    generalized velocity errors obey ν̃̇ = −S̄(ω_f)ν̃ + Ũ (3.71b) when the headings are realised
    (ω_e = 0); the printed K̃⁻¹MŨ gives a different input."""
    rng = np.random.default_rng(9)
    sc = _three("thesis", 1.0, rng, masses=(0.5, 1.0, 2.5))
    P = plan(sc)
    t, X = next(_perturbed_states(sc, rng, 1))
    ev = evaluate(P, t, X)
    X[:, X_OMEGA] = ev.omega_r + ev.omega_d
    ev = evaluate(P, t, X)
    nde, _ = _actual_nu_e_dot(P, t, X, ev)
    _, psi, _, _ = reference(P, t)
    nu_t, nu_t_dot = P.Kt_nu @ ev.nu_e, P.Kt_nu @ nde
    assert np.max(np.abs(nu_t_dot - (-1j * psi[1] * nu_t + ev.U_t))) < 1e-10
    M = np.diag(P.m)
    printed = np.linalg.solve(M, np.linalg.solve(P.Kt_nu, M @ ev.U_t))  # accelerations of K̃⁻¹MŨ
    assert np.max(np.abs(P.Kt_nu @ printed - ev.U_t)) > 0.1


def _position_loop_energy(law: str, steps=4000, dt=2e-3):
    """Integrate the ideal coupled position loop ρ̇_e = −S̄(ω_f)ρ_e + ν_e, ν̇_e = −S̄(ω_f)ν_e + û
    (what (3.24) becomes once û is realised) and return the Lyapunov function along it."""
    rng = np.random.default_rng(10)
    sc = _three(law, 1.0, rng)
    if law == "thesis":  # (4.63a)-analogue: V needs K̃_ρ = K̃_ν and isotropic K_ν; all p equal
        sc = dataclasses.replace(
            sc, coupling=Coupling(law="thesis", edges=(Edge("r1", "r2", 0.2), Edge("r2", "r3", 0.3)))
        )
    sc = dataclasses.replace(sc, agents=tuple(
        dataclasses.replace(a, gains=dataclasses.replace(a.gains, K_nu=(1.0 + i) * np.eye(2))) for i, a in enumerate(sc.agents)))  # fmt: skip
    P = plan(sc)
    wf = 1.0
    e = rng.normal(0, 3, 3) + 1j * rng.normal(0, 3, 3)
    w = rng.normal(0, 2, 3) + 1j * rng.normal(0, 2, 3)

    def V(e, w):
        if law == "consensus":
            own = np.sum(P.k_rho * sigma_potential(pad3(e), 1.0)) + 0.5 * np.sum(np.abs(w) ** 2)
            return own + sum(kr * sigma_potential(pad3(e[i] - e[j]), 1.0) for i, j, kr, _, _ in P.edges)
        et, wt = P.Kt_rho @ e, P.Kt_nu @ w
        return np.sum(P.k_rho * sigma_potential(pad3(et), 1.0)) + 0.5 * np.sum(np.abs(wt) ** 2)

    def f(e, w):
        return -1j * wf * e + w, -1j * wf * w + virtual_input(P, e, w)[0]

    out = [V(e, w)]
    for _ in range(steps):
        a1, b1 = f(e, w)
        a2, b2 = f(e + dt / 2 * a1, w + dt / 2 * b1)
        a3, b3 = f(e + dt / 2 * a2, w + dt / 2 * b2)
        a4, b4 = f(e + dt * a3, w + dt * b3)
        e, w = e + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4), w + dt / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
        out.append(V(e, w))
    return np.array(out)


@pytest.mark.parametrize("law", ["consensus", "thesis"])
def test_coupled_position_loop_lyapunov(law):
    """consensus: V = Σ k V_σ(ρ_i) + Σ_edges k̃ V_σ(ρ_i − ρ_j) + ½Σ‖ν_i‖² (docs/thesis-errata.md Findings);
    thesis: V = Σ k V_σ(ρ̃_i) + ½Σ‖ν̃_i‖² (Proposition 3.2.1 in generalized coordinates) — both never
    increase (radial σ: ρᵀS̄(ω_f)σ(ρ) = 0) and decay to a small fraction."""
    V = _position_loop_energy(law)
    assert np.max(np.diff(V)) < 1e-9 * V[0]
    assert V[-1] < 0.05 * V[0]


def test_printed_design_fails_on_the_thesis_circle():
    """docs/thesis-errata.md (3.36): on the reference of the thesis circle the margin ‖F‖² − (mvω)² of the
    printed (3.35) equals f_r² = 0; a 2 % error in ω makes f complex; along the circle with small
    random errors the printed f does not exist about half of the time."""
    sc = thesis_34()
    P = plan(sc)
    rng = np.random.default_rng(11)
    infeasible = 0
    total = 0
    for t in np.linspace(0.0, 2 * math.pi, 40):
        r = reference(P, float(t))[3]
        for i in range(P.n):
            m, v_r, w_r = P.m[i], r.v[0][i], r.omega[0][i]
            F = complex(r.f[0][i], m * w_r * v_r)  # (3.33) at zero error (u = 0)
            margin, f, Rd = printed_force_and_heading(F, m, v_r, w_r)
            assert abs(margin) < 1e-12 and abs(r.f[0][i]) < 1e-12  # = f_r² = 0
            assert printed_force_and_heading(F, m, v_r, 1.02 * w_r)[0] < -0.01  # 2 % in ω
            assert math.isnan(printed_force_and_heading(F, m, v_r, 1.02 * w_r)[1])
            u = complex(*rng.normal(0, 1e-3, 2))  # a 1 mm/s² virtual input
            Fu = F - m * u * np.exp(-1j * r.phi[i])
            om = w_r * (1 + rng.normal(0, 1e-3))
            infeasible += printed_force_and_heading(Fu, m, v_r, om)[0] < 0
            total += 1
    assert 0.25 < infeasible / total < 0.75


def test_printed_force_jumps_and_has_an_algebraic_loop():
    """docs/thesis-errata.md (3.37): f = sgn(F_x)√… jumps where F_x changes sign; (3.51)–(3.53): the printed
    ω_d depends on ω̇ = τ/J, the torque it is used to compute (an algebraic loop)."""
    m, v, om = 1.0, 1.0, 1.0
    fp = printed_force_and_heading(complex(1e-9, 2.0), m, v, om)[1]
    fm = printed_force_and_heading(complex(-1e-9, 2.0), m, v, om)[1]
    assert fp - fm > 3.0  # a jump of 2√(‖F‖² − (mvω)²) = 2√3 across F_x = 0
    F, Fd = complex(1.5, 1.2), complex(0.3, -0.4)
    w1 = printed_omega_d(F, Fd, m, v, 0.2, om, omega_dot=0.0)
    w2 = printed_omega_d(F, Fd, m, v, 0.2, om, omega_dot=1.0)
    assert abs(w1 - w2) > 0.1


def test_shape_printed_angle_collapses():
    """docs/thesis-errata.md (3.87): the printed angle i(4 − n)π/(2n) puts all four agents of n = 4 on one
    point; 2πi/n spaces them equally."""
    from fleetform.scenarios.unicycle import thesis_34_shape

    n = 4
    printed = {round(i * (4 - n) * math.pi / (2 * n), 12) for i in range(1, n + 1)}
    assert printed == {0.0}
    pts = np.array([thesis_34_shape(i, n)(0.0) for i in range(1, n + 1)])
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    assert np.allclose(np.linalg.norm(pts, axis=1), 0.2)
    assert np.allclose(sorted(d[0])[1:], [0.2 * math.sqrt(2), 0.2 * math.sqrt(2), 0.4])


def test_stationary_reference_tracking_is_exact():
    """On the reference (zero errors) the backstepping controller returns the reference inputs
    f = f_r, τ = τ_r and ω_d = 0: the reference robot is an equilibrium of the closed loop."""
    sc = thesis_34()
    P = plan(sc)
    _, _, _, r = reference(P, 0.7)
    X = np.zeros((2, 7))
    X[:, 0], X[:, 1] = r.rho[0].real, r.rho[0].imag
    X[:, X_PHI], X[:, X_V], X[:, X_OMEGA] = r.phi, r.v[0], r.omega[0]
    ev = evaluate(P, 0.7, X)
    assert np.max(np.abs(ev.rho_e)) < 1e-14 and np.max(np.abs(ev.u)) < 1e-12
    assert np.allclose(ev.f, r.f[0], atol=1e-12) and np.allclose(ev.tau, r.tau, atol=1e-10)
    assert np.max(np.abs(ev.omega_d)) < 1e-12 and np.max(np.abs(ev.V_heading)) < 1e-20


def test_signal_reuse_planar_shapes():
    """Shapes and formation come from fleetform.reference.signals (2- and 1-component signals)."""
    s = sig.constant((0.1, -0.2))
    assert s.ncomp == 2 and np.allclose(s.jet(1.0, 4)[1:], 0.0)
