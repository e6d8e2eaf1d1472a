"""The cascaded quadrotor tracking controller of thesis Section 4.1 / 4.2, corrected per docs/thesis-errata.md
("The corrected quadrotor controller, in order").

The controller is split into the sweeps of docs/thesis-errata.md so that a coupling law can sit between
them: each sweep is a per-agent function reading and writing one row of the scratch array S
(layout in :mod:`fleetform.vehicles.layout`), and a coupling law maps every agent's errors to
the virtual inputs û, û̇, û̈ between the sweeps.

  sweep 0  reference (flatness) and errors ρ_e = R_fᵀ(ρ_r − ρ), ν_e = R_fᵀ(ρ̇_r − Rν)   (4.7)
  law      û                                                                         (4.11)
  sweep 1  h = m(g e3 − ρ̈_r + R_f û), f = ‖h‖ ((4.19) corrected), actual acceleration error
           a = R_fᵀ(ρ̈_r − ρ̈), ρ̇_e, ν̇_e                                             (4.8)
  law      û̇
  sweep 2  ḣ, ḟ, jerk ρ⃛ = −R(ω × e3 f + e3 ḟ)/m, ρ̈_e, ν̈_e
  law      û̈
  final    F = R_rᵀh with Ḟ, F̈; f_d = F/‖F‖ ((4.20) corrected), R_d (4.26), ω_d ((4.27)
           corrected), ω̇_d, R_e = R_dᵀR_rᵀR (4.29a), ω_e (4.29b), τ ((4.32) with J, scalar κ)

Nothing depends on τ, so there is no algebraic loop and ω_d, ω̇_d are exact (no finite
differences, no filters). Frames: F formation, R reference, D desired, B body.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from ..geometry.saturation import sigma, sigma_jet
from ..geometry.so3 import (
    attitude_error_potential,
    attitude_error_torque,
    minimal_tilt,
    minimal_tilt_acc,
    minimal_tilt_rate,
    minimal_tilt_rate_printed,
    normalize_jet,
)
from ..geometry.vec import (
    add,
    axpy,
    col,
    cross,
    dot,
    load3,
    load9,
    matTmat,
    matTvec,
    matvec,
    neg,
    norm,
    scale,
    store3,
    store9,
    sub,
)
from ..reference.flatness import quadrotor_reference, quadrotor_reference_yaw
from ..reference.formation import agent_reference_position
from ..reference.signals import signal_jet
from ..vehicles import layout as L
from .integral import integral_on, integral_sweep, with_estimate
from .thrust import aligned_thrust, aligned_thrust_rate

#: 1 + f_d3 below this stops the run (R_d of (4.26) is singular at f_d = −e3)
FD3_EPS = 1e-6


@njit(inline="always")
def _printed(P, i, bit):
    """True if agent i reproduces the printed (wrong) form ``bit`` (negative-control tests)."""
    return (int(P[i, L.P_PRINTED]) & bit) != 0


@njit(inline="always")
def _u_sign(P, i):
    """+1, or −1 for the printed thrust sign of (4.17)–(4.20), which realises −u."""
    return -1.0 if _printed(P, i, L.PRINTED_THRUST_SIGN) else 1.0


@njit(inline="always")
def position_errors(Rf, rho_r, rho_rd, rho, R, nu):
    """(4.7) in F: ρ_e = R_fᵀ(ρ_r − ρ), ν_e = R_fᵀ(ρ̇_r − Rν)."""
    return matTvec(Rf, sub(rho_r, rho)), matTvec(Rf, sub(rho_rd, matvec(R, nu)))


@njit(inline="always")
def error_rates(wf, rho_e, nu_e, a):
    """(4.8) in F: ρ̇_e = ν_e − ω_f × ρ_e, ν̇_e = a − ω_f × ν_e."""
    return sub(nu_e, cross(wf, rho_e)), sub(a, cross(wf, nu_e))


@njit(inline="always")
def error_accelerations(wf, wfd, rho_e, nu_e, rho_ed, nu_ed, ad):
    """d/dt of (4.8): ρ̈_e = ν̇_e − ω̇_f × ρ_e − ω_f × ρ̇_e, ν̈_e = ȧ − ω̇_f × ν_e − ω_f × ν̇_e."""
    return (
        sub(nu_ed, add(cross(wfd, rho_e), cross(wf, rho_ed))),
        sub(ad, add(cross(wfd, nu_e), cross(wf, nu_ed))),
    )


@njit(inline="always")
def thrust_vector_over_m(g, rho_rdd, Rf, u):
    """h/m = g e3 − ρ̈_r + R_f û (before an estimated disturbance is added)."""
    return add(sub((0.0, 0.0, g), rho_rdd), matvec(Rf, u))


@njit(inline="always")
def thrust_vector_rate_over_m(rho_rddd, Rfd, Rf, u, ud):
    """ḣ/m = −ρ⃛_r + Ṙ_f û + R_f û̇."""
    return add(neg(rho_rddd), add(matvec(Rfd, u), matvec(Rf, ud)))


@njit(inline="always")
def thrust_vector_acc_over_m(rho_r4, Rfdd, Rfd, Rf, u, ud, udd):
    """ḧ/m = −ρ_r⁽⁴⁾ + R̈_f û + 2 Ṙ_f û̇ + R_f û̈."""
    return add(add(neg(rho_r4), matvec(Rfdd, u)), add(scale(2.0, matvec(Rfd, ud)), matvec(Rf, udd)))


@njit(inline="always")
def actual_acceleration(g, f, m, R):
    """ρ̈ = g e3 − R e3 f / m (I)."""
    return sub((0.0, 0.0, g), scale(f / m, col(R, 2)))


@njit(inline="always")
def actual_jerk(m, R, om, f, fd):
    """ρ⃛ = −(R S(ω) e3 f + R e3 ḟ)/m (I)."""
    return scale(-1.0 / m, matvec(R, add(scale(f, cross(om, (0.0, 0.0, 1.0))), (0.0, 0.0, fd))))


@njit(inline="always")
def desired_direction(R_r, om_r, omd_r, h, hd, hdd):
    """F = R_rᵀh in the reference frame with Ḟ, F̈ (Ṙ_r = R_r S(ω_r)), normalised: (f_d, ḟ_d, f̈_d,
    ‖F‖, d‖F‖, d²‖F‖) (:func:`fleetform.geometry.so3.normalize_jet`)."""
    F0 = matTvec(R_r, h)
    F1 = matTvec(R_r, hd)
    F2 = matTvec(R_r, hdd)
    Fd = sub(F1, cross(om_r, F0))
    Fdd = add(sub(F2, add(scale(2.0, cross(om_r, F1)), cross(omd_r, F0))), cross(om_r, cross(om_r, F0)))
    return normalize_jet(F0, Fd, Fdd)


@njit(inline="always")
def agent_fault(f, fmin, fd3, rho_e, emax, tau):
    """The final sweep's fault code: a non-finite f, thrust f ≤ f_min, f_d3 near −1, ‖ρ_e‖ ≥ e_max,
    or a non-finite τ (in that order of precedence: a non-finite state makes f NaN, which is not a
    thrust fault; f_d3 → −1 makes τ non-finite, which is that singularity's)."""
    code = L.FAULT_NONE
    if not math.isfinite(f):
        code = L.FAULT_NAN
    elif not (f > fmin):
        code = L.FAULT_THRUST
    elif 1.0 + fd3 < FD3_EPS:
        code = L.FAULT_FD3
    elif not (norm(rho_e) < emax):
        code = L.FAULT_DIVERGED
    elif not math.isfinite(tau[0] + tau[1] + tau[2]):
        code = L.FAULT_NAN
    return code


@njit(inline="always")
def sweep0(i, t, X, P, shapes, rho_f_jet, Rf_jet, p_jet, S):
    """Reference of agent i by flatness and its position errors (4.7) in F. Returns a fault code."""
    signal_jet(shapes[i], t, 4, p_jet)
    for k in range(5):
        store3(S[i], L.S_RHO_R + 3 * k, agent_reference_position(rho_f_jet, Rf_jet, p_jet, k))
    return reference_errors(i, X, P, load9(Rf_jet[0], 0), S, False, 0.0, 0.0, 0.0)


@njit(inline="always")
def reference_errors(i, X, P, Rf, S, yaw, psi, psid, psidd):
    """From the position jet ρ_r … ρ_r⁽⁴⁾ already in S[i]: the reference quadrotor by flatness
    (minimal tilt (4.49), or with ``yaw`` the heading ψ_r, ψ̇_r, ψ̈_r, reference/flatness.py) and
    the errors (4.7) in F (R_f = Rf). Returns a fault code."""
    row = S[i]
    m = P[i, L.P_M]
    g = P[i, L.P_G]
    J = load9(P[i], L.P_J)
    rho_r = load3(row, L.S_RHO_R)
    rho_rd = load3(row, L.S_RHO_R + 3)
    if yaw:
        R_r, om_r, omd_r, nu_r, tau_r, f_r, fd_r, fdd_r, r = quadrotor_reference_yaw(
            rho_rd, load3(row, L.S_RHO_R + 6), load3(row, L.S_RHO_R + 9), load3(row, L.S_RHO_R + 12),
            psi, psid, psidd, m, g, J,
        )  # fmt: skip
        # singular where r is parallel to the heading normal (−sin ψ, cos ψ, 0)
        bad = 1.0 - abs(-math.sin(psi) * r[0] + math.cos(psi) * r[1]) < FD3_EPS
    else:
        R_r, om_r, omd_r, nu_r, tau_r, f_r, fd_r, fdd_r, r = quadrotor_reference(
            rho_rd,
            load3(row, L.S_RHO_R + 6),
            load3(row, L.S_RHO_R + 9),
            load3(row, L.S_RHO_R + 12),
            m,
            g,
            J,
            _printed(P, i, L.PRINTED_OMEGA_R_DOT),
        )
        bad = 1.0 + r[2] < FD3_EPS
    store9(row, L.S_R_R, R_r)
    store3(row, L.S_OM_R, om_r)
    store3(row, L.S_OMD_R, omd_r)
    store3(row, L.S_NU_R, nu_r)
    store3(row, L.S_TAU_R, tau_r)
    row[L.S_F_R] = f_r
    row[L.S_F_R + 1] = fd_r
    row[L.S_F_R + 2] = fdd_r
    rho = load3(X[i], L.RHO)
    R = load9(X[i], L.ROT)
    nu = load3(X[i], L.NU)
    rho_e, nu_e = position_errors(Rf, rho_r, rho_rd, rho, R, nu)  # (4.7)
    store3(row, L.S_RHO_E, rho_e)
    store3(row, L.S_NU_E, nu_e)
    if integral_on(P, i):
        integral_sweep(i, X, P, Rf, S)  # ξ and the estimate D̂ with its exact rates
    if not (f_r > 0.0) or bad:
        return L.FAULT_REFERENCE
    return L.FAULT_NONE


@njit(inline="always")
def sweep1(i, X, P, Rf_jet, wf_jet, S):
    """Thrust magnitude f = ‖h‖ from û and the first derivatives of the errors along the actual
    closed loop (docs/thesis-errata.md, sweep 1: the actual acceleration, never the designed u)."""
    row = S[i]
    m = P[i, L.P_M]
    g = P[i, L.P_G]
    Rf = load9(Rf_jet[0], 0)
    wf = load3(wf_jet[0], 0)
    rho_rdd = load3(row, L.S_RHO_R + 6)
    u = scale(_u_sign(P, i), load3(row, L.S_U))
    # h = m (g e3 − ρ̈_r + R_f û [+ D̂]) = R e3 f  (the realised thrust vector, (4.18) corrected)
    h = scale(m, with_estimate(P, i, row, 0, thrust_vector_over_m(g, rho_rdd, Rf, u)))
    f = norm(h)
    R = load9(X[i], L.ROT)
    if P[i, L.P_ALIGN] > 0.0:  # attitude-aware thrust f = ‖h‖ max(0, α)^k (control/thrust.py)
        row[L.S_HNORM] = f
        f, alpha = aligned_thrust(h, R, P[i, L.P_ALIGN])
        row[L.S_ALIGN] = alpha
    store3(row, L.S_H, h)
    row[L.S_F] = f
    # actual acceleration ρ̈ = g e3 − R e3 f / m [+ D̂]; a = R_fᵀ (ρ̈_r − ρ̈)
    rho_dd = with_estimate(P, i, row, 0, actual_acceleration(g, f, m, R))
    a = matTvec(Rf, sub(rho_rdd, rho_dd))
    store3(row, L.S_A, a)
    rho_e = load3(row, L.S_RHO_E)
    nu_e = load3(row, L.S_NU_E)
    rho_ed, nu_ed = error_rates(wf, rho_e, nu_e, a)  # (4.8)
    store3(row, L.S_RHO_E + 3, rho_ed)
    store3(row, L.S_NU_E + 3, nu_ed)


@njit(inline="always")
def sweep2(i, X, P, Rf_jet, wf_jet, S):
    """ḣ, ḟ, the actual jerk and the second derivatives of the errors (docs/thesis-errata.md, sweep 2)."""
    row = S[i]
    m = P[i, L.P_M]
    Rf = load9(Rf_jet[0], 0)
    Rfd = load9(Rf_jet[1], 0)
    wf = load3(wf_jet[0], 0)
    wfd = load3(wf_jet[1], 0)
    sg = _u_sign(P, i)
    u = scale(sg, load3(row, L.S_U))
    ud = scale(sg, load3(row, L.S_U + 3))
    rho_rddd = load3(row, L.S_RHO_R + 9)
    # ḣ = m (−ρ⃛_r + Ṙ_f û + R_f û̇)
    hd = scale(m, with_estimate(P, i, row, 1, thrust_vector_rate_over_m(rho_rddd, Rfd, Rf, u, ud)))
    h = load3(row, L.S_H)
    f = row[L.S_F]
    R = load9(X[i], L.ROT)
    om = load3(X[i], L.OMEGA)
    if P[i, L.P_ALIGN] > 0.0:
        fd, alphad = aligned_thrust_rate(h, hd, R, om, P[i, L.P_ALIGN])
        row[L.S_ALIGN + 1] = alphad
    else:
        fd = dot(h, hd) / f
    store3(row, L.S_H + 3, hd)
    row[L.S_F + 1] = fd
    # ρ⃛ = −(R S(ω) e3 f + R e3 ḟ)/m [+ D̂̇]
    jerk = with_estimate(P, i, row, 1, actual_jerk(m, R, om, f, fd))
    a = load3(row, L.S_A)
    ad = sub(matTvec(Rf, sub(rho_rddd, jerk)), cross(wf, a))
    rho_e = load3(row, L.S_RHO_E)
    nu_e = load3(row, L.S_NU_E)
    rho_ed = load3(row, L.S_RHO_E + 3)
    nu_ed = load3(row, L.S_NU_E + 3)
    rho_edd, nu_edd = error_accelerations(wf, wfd, rho_e, nu_e, rho_ed, nu_ed, ad)
    store3(row, L.S_RHO_E + 6, rho_edd)
    store3(row, L.S_NU_E + 6, nu_edd)


@njit(inline="always")
def attitude_torque(R, om, R_r, om_r, omd_r, R_d, om_d, omd_d, J, K_om, kappa, k1, k2, k3, no_j):
    """The attitude law (4.29)–(4.32) corrected (docs/thesis-errata.md): τ (N m, B) from the
    attitude R (body→inertial) and rate ω (rad/s, B), the reference frame R_r with its rate ω_r and
    ω̇_r (in R), the desired rotation R_d relative to it with ω_d, ω̇_d (in D), the inertia J,
    the gains K_ω, κ, k_1..k_3; ``no_j``: the printed form without J (negative control).

    Returns (τ, R_e (4.29a), ω_e (4.29b)). The final sweep calls it with the reference frame of the
    flatness; an on-board attitude loop (station split mode) calls it with R_r = I, ω_r = ω̇_r = 0
    and the desired frame R_r R_d with its rates in that frame (control/controller.py), which is
    the same law: R_eᵀ(R_dᵀω_r + ω_d) = RᵀR_rω_r + R_eᵀω_d."""
    Rt = matTmat(R_r, R)  # R_rᵀ R
    R_e = matTmat(R_d, Rt)  # (4.29a)
    om_rB = matTvec(Rt, om_r)  # Rᵀ R_r ω_r
    om_dB = matTvec(R_e, om_d)  # R_eᵀ ω_d
    om_e = sub(sub(om, om_rB), om_dB)  # (4.29b)
    # bracket of (4.30b) corrected: S(ω)RᵀR_rω_r − RᵀR_rω̇_r + S(ω_e)R_eᵀω_d − R_eᵀω̇_d
    br = add(sub(cross(om, om_rB), matTvec(Rt, omd_r)), sub(cross(om_e, om_dB), matTvec(R_e, omd_d)))
    Jom = matvec(J, om)
    # τ = −K_ω ω_e + κ Σ k_s e_s × R_eᵀ e_s − S(Jω)ω − J[…]   ((4.32) corrected, docs/thesis-errata.md)
    tau = sub(
        sub(axpy(kappa, attitude_error_torque(R_e, k1, k2, k3), neg(matvec(K_om, om_e))), cross(Jom, om)),
        br if no_j else matvec(J, br),
    )
    return tau, R_e, om_e


@njit(inline="always")
def final_sweep(i, X, P, Rf_jet, S, U, A):
    """Desired attitude and its exact rates, attitude error and the torque (4.32) corrected.

    Writes U[i] = (f, τ) and the diagnostics A[i]; returns a fault code."""
    row = S[i]
    m = P[i, L.P_M]
    Rf = load9(Rf_jet[0], 0)
    Rfd = load9(Rf_jet[1], 0)
    Rfdd = load9(Rf_jet[2], 0)
    sg = _u_sign(P, i)
    u = scale(sg, load3(row, L.S_U))
    ud = scale(sg, load3(row, L.S_U + 3))
    udd = scale(sg, load3(row, L.S_U + 6))
    rho_r4 = load3(row, L.S_RHO_R + 12)
    # ḧ = m (−ρ_r⁽⁴⁾ + R̈_f û + 2 Ṙ_f û̇ + R_f û̈ [+ D̂̈])
    hdd = scale(m, with_estimate(P, i, row, 2, thrust_vector_acc_over_m(rho_r4, Rfdd, Rfd, Rf, u, ud, udd)))
    h = load3(row, L.S_H)
    hd = load3(row, L.S_H + 3)
    R_r = load9(row, L.S_R_R)
    om_r = load3(row, L.S_OM_R)
    omd_r = load3(row, L.S_OMD_R)
    # F = R_rᵀ h in the reference frame and its derivatives, normalised: f_d, ḟ_d, f̈_d
    fd_, fdd_, fddd_, f, _, _ = desired_direction(R_r, om_r, omd_r, h, hd, hdd)
    R_d = minimal_tilt(fd_)  # (4.26)
    if _printed(P, i, L.PRINTED_OMEGA_D):
        om_d = minimal_tilt_rate_printed(fd_, fdd_)
    else:
        om_d = minimal_tilt_rate(fd_, fdd_)  # (4.27) corrected
    omd_d = minimal_tilt_acc(fd_, fdd_, fddd_)  # d/dt of (4.27) corrected
    R = load9(X[i], L.ROT)
    om = load3(X[i], L.OMEGA)
    J = load9(P[i], L.P_J)
    K_om = load9(P[i], L.P_KOM)
    kappa = P[i, L.P_KAPPA]
    k1 = P[i, L.P_KS]
    k2 = P[i, L.P_KS + 1]
    k3 = P[i, L.P_KS + 2]
    tau, R_e, om_e = attitude_torque(
        R, om, R_r, om_r, omd_r, R_d, om_d, omd_d, J, K_om, kappa, k1, k2, k3, _printed(P, i, L.PRINTED_NO_J)
    )
    if P[i, L.P_ALIGN] > 0.0:  # the attitude-aware thrust of sweep 1; ‖h‖ = ‖F‖ is checked below
        U[i, L.U_F] = row[L.S_F]
    else:
        U[i, L.U_F] = f
    store3(U[i], L.U_TAU, tau)
    a = A[i]
    if integral_on(P, i):
        store3(a, L.A_XI_DOT, load3(row, L.S_XI + 3))
        store3(a, L.A_DHAT, load3(row, L.S_DHAT))
    store3(a, L.A_FD, fd_)
    store3(a, L.A_OMD, om_d)
    store3(a, L.A_OMDD, omd_d)
    store9(a, L.A_RE, R_e)
    store3(a, L.A_OME, om_e)
    a[L.A_VATT] = 0.5 * dot(om_e, matvec(J, om_e)) + kappa * attitude_error_potential(R_e, k1, k2, k3)
    a[L.A_DISS] = dot(om_e, matvec(K_om, om_e))
    code = agent_fault(f, P[i, L.P_FMIN], fd_[2], load3(row, L.S_RHO_E), P[i, L.P_EMAX], tau)
    a[L.A_STATUS] = code
    return code


@njit(inline="always")
def saturated_pd(k_rho, K_nu, p, x, xd, xdd, y, yd, ydd, order):
    """The order-th time derivative (0, 1, 2) of −k_ρ σ_p(x) − K_ν σ_p(y), (4.11)."""
    if order == 0:
        sx = sigma(x, p)
        sy = sigma(y, p)
    elif order == 1:
        _, sx, _ = sigma_jet(x, xd, xdd, p)
        _, sy, _ = sigma_jet(y, yd, ydd, p)
    else:
        _, _, sx = sigma_jet(x, xd, xdd, p)
        _, _, sy = sigma_jet(y, yd, ydd, p)
    return pd_combine(k_rho, K_nu, sx, sy)


@njit  # called, not inlined: the general loop's laws share one compiled copy (compile time)
def saturated_pd_at(k_rho, K_nu, p, x, xd, xdd, y, yd, ydd, order):
    """:func:`saturated_pd` with the order a run-time value (:func:`runtime_order`): one compiled
    copy for every law and order of the general loop instead of one per caller and order (numba
    specializes a literal order). The same values: order 1 and 2 both take theirs from one
    σ-jet, as :func:`saturated_pd` does for each."""
    if order == 0:
        return pd_combine(k_rho, K_nu, sigma(x, p), sigma(y, p))
    _, x1, x2 = sigma_jet(x, xd, xdd, p)
    _, y1, y2 = sigma_jet(y, yd, ydd, p)
    if order == 1:
        return pd_combine(k_rho, K_nu, x1, y1)
    return pd_combine(k_rho, K_nu, x2, y2)


@njit(inline="always")
def runtime_order(order):
    """A derivative order as a run-time int64: a literal argument compiles its callee once per
    value (numba types constants as literals)."""
    return np.int64(order)


@njit(inline="always")
def pd_combine(k_rho, K_nu, sx, sy):
    """−k_ρ sx − K_ν sy: (4.11) (or one of its derivatives) from σ(ρ_e) and σ(ν_e) (or theirs)."""
    return neg(add(scale(k_rho, sx), matvec(K_nu, sy)))


@njit(inline="always")
def law_uncoupled(i, P, S, order):
    """Single-agent law (4.11): û^(order) = d^order/dt^order [−k_ρ σ(ρ_e) − K_ν σ(ν_e)]."""
    row = S[i]
    u = saturated_pd_at(
        P[i, L.P_KRHO],
        load9(P[i], L.P_KNU),
        P[i, L.P_PSAT],
        load3(row, L.S_RHO_E),
        load3(row, L.S_RHO_E + 3),
        load3(row, L.S_RHO_E + 6),
        load3(row, L.S_NU_E),
        load3(row, L.S_NU_E + 3),
        load3(row, L.S_NU_E + 6),
        runtime_order(order),
    )
    store3(row, L.S_U + 3 * order, u)
