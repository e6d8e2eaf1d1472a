"""The agent-SIMD path of the uncoupled closed loop: steps outer, agents inner, one straight-line
body per agent, so that LLVM's loop vectorizer runs several agents per instruction (4 float64
lanes of a 256-bit vector, LLVM's preferred width on x86 also with AVX-512; docs/design.md).

The general loop (:func:`fleetform.sim.integrate.simulate`) evaluates the controller sweep by
sweep over the whole fleet through the scratch rows S (a coupling law sits between the sweeps)
and branches per agent on every optional feature. For the common case none of that is needed:
law ``none``, the controller at every step (zero-order hold, ``hold = 1``), the base state (no
rotor or integrator blocks), every agent with the same parameters and none of the optional
features (no integral action, attitude-aware thrust, plant-mass error, printed forms or
hardware), the saturation order p = 1, no disturbance, and constant shape vectors p_i. Then one
agent's step is a pure function of its state, its p_i and values shared by all agents (the
formation frame jets at t, the parameters), with no branch left but the fault test, which is
reduced to one flag per step.

:func:`advance` integrates such a fleet for a range of unrecorded steps with exactly the
operations of the general loop in the same order (the same inlined helpers of
``control/quadrotor.py``, ``reference``, ``geometry`` and ``vehicles/quadrotor.py``), so X is
bit-identical (tested). It does not diagnose: at a step where any agent would fault it stops,
with X the state at that step, and the general loop takes that step (which then records the
fault or the non-finite state exactly as before). The general loop also takes every recorded
step, as it does for the coupled path (:mod:`fleetform.sim.simd_coupled`): a second, recording
copy of this body cost 48 s of every cold compile and saved little (docs/design.md).

Why by hand: LLVM vectorizes a loop only when its body is straight-line code over loads and
stores it can analyse; numba gives it that for this body when the indices are unsigned (no
negative-index wrap-around) and the per-agent state is a flat array with a constant stride.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from ..control.quadrotor import (
    FD3_EPS,
    actual_acceleration,
    actual_jerk,
    attitude_torque,
    desired_direction,
    error_accelerations,
    error_rates,
    position_errors,
    saturated_pd,
    thrust_vector_acc_over_m,
    thrust_vector_over_m,
    thrust_vector_rate_over_m,
)
from ..geometry.so3 import (
    minimal_tilt,
    minimal_tilt_acc,
    minimal_tilt_rate,
    orthonormalize,
)
from ..geometry.vec import cross, dot, load3, load9, matTvec, matvec, norm, scale, sub
from ..reference.flatness import quadrotor_reference
from ..reference.formation import formation_frame_jets_inline
from ..reference.signals import NPOLY, POLY0, SEG_DELTA, SIN_A, poly_lengths, signal_jet
from ..vehicles import layout as L
from ..vehicles.quadrotor import quadrotor_rates

__all__ = ["advance", "eligible", "shape_vectors", "uniform_fleet"]

_U = tuple(np.uint64(j) for j in range(L.NX))
(U0, U1, U2, U3, U4, U5, U6, U7, U8, U9, U10, U11, U12, U13, U14, U15, U16, U17, U18) = _U
UNX = np.uint64(L.NX)
#: parameter columns that must be off (0) for the SIMD path
_OFF = (L.P_PRINTED, L.P_KI, L.P_M_PLANT, L.P_ALIGN)


@njit
def eligible(law_code, X, P, shapes, dist, hold, continuous):
    """True if :func:`advance` can integrate this run (see the module's docstring)."""
    return law_code == 0 and uniform_fleet(X, P, shapes, dist, hold, continuous)


@njit
def uniform_fleet(X, P, shapes, dist, hold, continuous):
    """Everything the SIMD paths need but the law: the controller at every step (``hold = 1``,
    not continuous), the base state, every agent the same parameters with no option on and p = 1,
    no disturbance, constant shape vectors."""
    if continuous or hold != 1 or X.shape[1] != L.NX or X.shape[0] == 0:
        return False
    p0 = P[0]
    if p0[L.P_PSAT] != 1.0:
        return False
    for c in _OFF:
        if p0[c] != 0.0:
            return False
    if P.shape[1] > L.NP and p0[L.P_HW] != 0.0:
        return False
    for i in range(P.shape[0]):
        for c in range(min(P.shape[1], L.NP)):  # every agent the same controller and plant
            if P[i, c] != p0[c]:
                return False
        for c in range(6):
            if dist[i, c] != 0.0:
                return False
        for c in range(shapes.shape[1]):
            if shapes[i, c, SIN_A] != 0.0 or shapes[i, c, SEG_DELTA] != 0.0:
                return False
            for k in range(1, NPOLY):
                if shapes[i, c, POLY0 + k] != 0.0:
                    return False
    return True


@njit(inline="always")
def _params(p0):
    """The shared parameters as a tuple (loop invariant: broadcast into vector registers)."""
    return (
        p0[L.P_M], p0[L.P_G], p0[L.P_KRHO], p0[L.P_KAPPA],
        (p0[L.P_KS], p0[L.P_KS + 1], p0[L.P_KS + 2]),
        load9(p0, L.P_J), load9(p0, L.P_JINV), load9(p0, L.P_KNU), load9(p0, L.P_KOM),
        p0[L.P_FMIN], p0[L.P_EMAX],
    )  # fmt: skip


@njit(inline="always")
def _frame(rho_f_jet, Rf_jet, wf_jet):
    """The formation frame jets at one time (evaluated into the workspace by
    :func:`fleetform.reference.formation.formation_frame_jets`) as tuples: ρ_f … ρ_f⁽⁴⁾,
    R_f … R_f⁽⁴⁾, ω_f, ω̇_f."""
    rf = (load3(rho_f_jet[0], 0), load3(rho_f_jet[1], 0), load3(rho_f_jet[2], 0),
          load3(rho_f_jet[3], 0), load3(rho_f_jet[4], 0))  # fmt: skip
    Rf = (
        load9(Rf_jet[0], 0),
        load9(Rf_jet[1], 0),
        load9(Rf_jet[2], 0),
        load9(Rf_jet[3], 0),
        load9(Rf_jet[4], 0),
    )
    return rf, Rf, load3(wf_jet[0], 0), load3(wf_jet[1], 0)


@njit(inline="always")
def _reference_position(rf_k, Rf_k, p):
    """ρ_r⁽ᵏ⁾ = ρ_f⁽ᵏ⁾ + R_f⁽ᵏ⁾ p for a constant shape p: the one non-zero term of the Leibniz sum
    of :func:`fleetform.reference.formation.agent_reference_position` (the others add ±0)."""
    w = matvec(Rf_k, p)
    return (rf_k[0] + w[0], rf_k[1] + w[1], rf_k[2] + w[2])


@njit(inline="always")
def _sweep0(rho, nu, R, p, fr, Pt):
    """Sweep 0 of one agent (``control/quadrotor.py: sweep0`` with every option off): the position
    jet ρ_r … ρ_r⁽⁴⁾ (5 tuples), the reference quadrotor (R_r, ω_r, ω̇_r, ν_r, τ_r, f_r, ḟ_r, f̈_r),
    its fault flag and the errors ρ_e, ν_e (4.7)."""
    m, g, k_rho, kappa, ks, J, Jinv, K_nu, K_om, fmin, emax = Pt
    rf, Rfj, wf, wfd = fr
    jets = (
        _reference_position(rf[0], Rfj[0], p),
        _reference_position(rf[1], Rfj[1], p),
        _reference_position(rf[2], Rfj[2], p),
        _reference_position(rf[3], Rfj[3], p),
        _reference_position(rf[4], Rfj[4], p),
    )
    R_r, om_r, omd_r, nu_r, tau_r, f_r, fd_r, fdd_r, r = quadrotor_reference(
        jets[1], jets[2], jets[3], jets[4], m, g, J, False
    )
    bad = (not (f_r > 0.0)) | (1.0 + r[2] < FD3_EPS)
    rho_e, nu_e = position_errors(Rfj[0], jets[0], jets[1], rho, R, nu)  # (4.7)
    return jets, (R_r, om_r, omd_r, nu_r, tau_r, f_r, fd_r, fdd_r), bad, rho_e, nu_e


@njit(inline="always")
def _sweep1(u, rho_rdd, R, rho_e, nu_e, fr, Pt):
    """Sweep 1 (``sweep1``): h = m(g e3 − ρ̈_r + R_f û), f = ‖h‖, the actual acceleration error
    a = R_fᵀ(ρ̈_r − ρ̈) and the error rates ρ̇_e, ν̇_e (4.8)."""
    m, g = Pt[0], Pt[1]
    Rf = fr[1][0]
    h = scale(m, thrust_vector_over_m(g, rho_rdd, Rf, u))
    f = norm(h)
    a = matTvec(Rf, sub(rho_rdd, actual_acceleration(g, f, m, R)))
    rho_ed, nu_ed = error_rates(fr[2], rho_e, nu_e, a)
    return h, f, a, rho_ed, nu_ed


@njit(inline="always")
def _sweep2(u, ud, rho_rddd, R, om, h, f, a, rho_e, nu_e, rho_ed, nu_ed, fr, Pt):
    """Sweep 2 (``sweep2``): ḣ, ḟ = hᵀḣ/f, the actual jerk and the errors' second derivatives."""
    m = Pt[0]
    Rf = fr[1][0]
    Rfd = fr[1][1]
    wf = fr[2]
    hd = scale(m, thrust_vector_rate_over_m(rho_rddd, Rfd, Rf, u, ud))
    fd = dot(h, hd) / f
    ad = sub(matTvec(Rf, sub(rho_rddd, actual_jerk(m, R, om, f, fd))), cross(wf, a))
    rho_edd, nu_edd = error_accelerations(wf, fr[3], rho_e, nu_e, rho_ed, nu_ed, ad)
    return hd, fd, rho_edd, nu_edd


@njit(inline="always")
def _final(u, ud, udd, rho_r4, R, om, R_r, om_r, omd_r, h, hd, rho_e, fr, Pt):
    """The final sweep (``final_sweep``): ḧ, the desired attitude with its exact ω_d, ω̇_d, the
    torque (4.32) corrected. Returns (f, τ, ω_eᵀK_ωω_e, fault flag)."""
    m, g, k_rho, kappa, ks, J, Jinv, K_nu, K_om, fmin, emax = Pt
    Rfj = fr[1]
    hdd = scale(m, thrust_vector_acc_over_m(rho_r4, Rfj[2], Rfj[1], Rfj[0], u, ud, udd))
    fd_, fdd_, fddd_, fF, _, _ = desired_direction(R_r, om_r, omd_r, h, hd, hdd)
    R_d = minimal_tilt(fd_)  # (4.26)
    om_d = minimal_tilt_rate(fd_, fdd_)  # (4.27) corrected
    omd_d = minimal_tilt_acc(fd_, fdd_, fddd_)
    tau, R_e, om_e = attitude_torque(
        R, om, R_r, om_r, omd_r, R_d, om_d, omd_d, J, K_om, kappa, ks[0], ks[1], ks[2], False
    )
    diss = dot(om_e, matvec(K_om, om_e))
    bad = (not (fF > fmin)) | (1.0 + fd_[2] < FD3_EPS) | (not (norm(rho_e) < emax))
    bad = bad | (not np.isfinite(fF)) | (not np.isfinite(tau[0] + tau[1] + tau[2]))
    return fF, tau, diss, bad


@njit(inline="always")
def _shared_pd(x, xd, xdd, y, yd, ydd, Pt, order):
    """The order-th derivative of −k_ρ σ(x) − K_ν σ(y) with p = 1 and the shared gains
    (:func:`fleetform.control.quadrotor.saturated_pd`): the law (4.11) on the errors, (4.66) on
    the generalized coordinates, and the consensus law's own terms."""
    return saturated_pd(Pt[2], Pt[7], 1.0, x, xd, xdd, y, yd, ydd, order)


@njit(inline="always")
def _controller(rho, nu, R, om, p, fr, Pt):
    """The corrected controller of one agent (sweep 0, law (4.11), sweeps 1, 2 and the final
    sweep of ``control/quadrotor.py`` with every option off): (f, τ, ω_eᵀK_ωω_e, fault flag)."""
    jets, ref, bad0, rho_e, nu_e = _sweep0(rho, nu, R, p, fr, Pt)
    R_r, om_r, omd_r = ref[0], ref[1], ref[2]
    u = _shared_pd(rho_e, rho_e, rho_e, nu_e, nu_e, nu_e, Pt, 0)  # (4.11)
    h, f, a, rho_ed, nu_ed = _sweep1(u, jets[2], R, rho_e, nu_e, fr, Pt)
    ud = _shared_pd(rho_e, rho_ed, rho_ed, nu_e, nu_ed, nu_ed, Pt, 1)
    hd, fd, rho_edd, nu_edd = _sweep2(u, ud, jets[3], R, om, h, f, a, rho_e, nu_e, rho_ed, nu_ed, fr, Pt)
    udd = _shared_pd(rho_e, rho_ed, rho_edd, nu_e, nu_ed, nu_edd, Pt, 2)
    fF, tau, diss, bad = _final(u, ud, udd, jets[4], R, om, R_r, om_r, omd_r, h, hd, rho_e, fr, Pt)
    return fF, tau, diss, bad0 | bad


@njit(inline="always")
def _rates(x, f, tau, diss, Pt):
    """ẋ of one agent's 19-tuple state x under (f, τ) held: (4.1) with no external force or
    torque (the zeros the general loop's disturbance gives), and Ẇ = ω_eᵀK_ωω_e."""
    m, g, _, _, _, J, Jinv, _, _, _, _ = Pt
    z = (0.0, 0.0, 0.0)
    rho_d, nu_d, R_d, om_d = quadrotor_rates(x[6:15], x[3:6], x[15:18], m, g, J, Jinv, f, tau, z, z)
    return rho_d + nu_d + R_d + om_d + (diss,)


@njit(inline="always")
def _axpy19(x, h, k):
    """x + h k for 19-tuples (h a scalar), component by component."""
    return (
        x[0] + h * k[0], x[1] + h * k[1], x[2] + h * k[2], x[3] + h * k[3], x[4] + h * k[4],
        x[5] + h * k[5], x[6] + h * k[6], x[7] + h * k[7], x[8] + h * k[8], x[9] + h * k[9],
        x[10] + h * k[10], x[11] + h * k[11], x[12] + h * k[12], x[13] + h * k[13], x[14] + h * k[14],
        x[15] + h * k[15], x[16] + h * k[16], x[17] + h * k[17], x[18] + h * k[18],
    )  # fmt: skip


@njit(inline="always")
def _rk4_combine(x, h, k1, k2, k3, k4):
    """x + h (k1 + 2 k2 + 2 k3 + k4), the general loop's update with h = dt/6."""
    return _axpy19(x, h, (
        k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0], k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1],
        k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2], k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3],
        k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4], k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5],
        k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6], k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7],
        k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8], k1[9] + 2.0 * k2[9] + 2.0 * k3[9] + k4[9],
        k1[10] + 2.0 * k2[10] + 2.0 * k3[10] + k4[10], k1[11] + 2.0 * k2[11] + 2.0 * k3[11] + k4[11],
        k1[12] + 2.0 * k2[12] + 2.0 * k3[12] + k4[12], k1[13] + 2.0 * k2[13] + 2.0 * k3[13] + k4[13],
        k1[14] + 2.0 * k2[14] + 2.0 * k3[14] + k4[14], k1[15] + 2.0 * k2[15] + 2.0 * k3[15] + k4[15],
        k1[16] + 2.0 * k2[16] + 2.0 * k3[16] + k4[16], k1[17] + 2.0 * k2[17] + 2.0 * k3[17] + k4[17],
        k1[18] + 2.0 * k2[18] + 2.0 * k3[18] + k4[18],
    ))  # fmt: skip


@njit(inline="always")
def _rk4_finish(x, dt, k1, k2, k3, k4):
    """The general loop's end of an RK4 step of one agent: x + (dt/6)(k1 + 2 k2 + 2 k3 + k4), the
    attitude re-projected (:func:`fleetform.geometry.so3.orthonormalize`), and the finiteness sum:
    (x at t + dt, the sum). Used with held inputs (:func:`_integrate`) and in the continuous mode
    (:mod:`fleetform.sim.simd_continuous`)."""
    y = _rk4_combine(x, dt / 6.0, k1, k2, k3, k4)
    y = y[0:6] + orthonormalize(y[6:15]) + y[15:19]
    s = (
        0.0
        + y[0]
        + y[1]
        + y[2]
        + y[3]
        + y[4]
        + y[5]
        + y[6]
        + y[7]
        + y[8]
        + y[9]
        + y[10]
        + y[11]
        + y[12]
        + y[13]
        + y[14]
        + y[15]
        + y[16]
        + y[17]
        + y[18]
    )  # the general loop's sum, in its order
    return y, s


@njit(inline="always")
def _integrate(x, f, tau, diss, Pt, dt):
    """RK4 of one agent's 19-tuple state x over dt with (f, τ) held and the attitude re-projected
    (:func:`fleetform.geometry.so3.orthonormalize`): (x at t + dt, the general loop's finiteness sum)."""
    k1 = _rates(x, f, tau, diss, Pt)
    k2 = _rates(_axpy19(x, 0.5 * dt, k1), f, tau, diss, Pt)
    k3 = _rates(_axpy19(x, 0.5 * dt, k2), f, tau, diss, Pt)
    k4 = _rates(_axpy19(x, dt, k3), f, tau, diss, Pt)
    return _rk4_finish(x, dt, k1, k2, k3, k4)


@njit(inline="always")
def _agent_step(x, p, fr, Pt, dt):
    """One closed-loop step of one agent: the controller at t, then :func:`_integrate`. Returns
    (x at t + dt, flag): the flag is set where the general loop would stop (a controller fault at
    t, or a non-finite state at t + dt)."""
    f, tau, diss, bad = _controller(x[0:3], x[3:6], x[6:15], x[15:18], p, fr, Pt)
    y, s = _integrate(x, f, tau, diss, Pt, dt)
    return y, bad | (not np.isfinite(s))


@njit(inline="always")
def _load(Xf, o):
    return (
        Xf[o], Xf[o + U1], Xf[o + U2], Xf[o + U3], Xf[o + U4], Xf[o + U5], Xf[o + U6], Xf[o + U7],
        Xf[o + U8], Xf[o + U9], Xf[o + U10], Xf[o + U11], Xf[o + U12], Xf[o + U13], Xf[o + U14],
        Xf[o + U15], Xf[o + U16], Xf[o + U17], Xf[o + U18],
    )  # fmt: skip


@njit(inline="always")
def _store(Xf, o, y):
    Xf[o] = y[0]
    Xf[o + U1] = y[1]
    Xf[o + U2] = y[2]
    Xf[o + U3] = y[3]
    Xf[o + U4] = y[4]
    Xf[o + U5] = y[5]
    Xf[o + U6] = y[6]
    Xf[o + U7] = y[7]
    Xf[o + U8] = y[8]
    Xf[o + U9] = y[9]
    Xf[o + U10] = y[10]
    Xf[o + U11] = y[11]
    Xf[o + U12] = y[12]
    Xf[o + U13] = y[13]
    Xf[o + U14] = y[14]
    Xf[o + U15] = y[15]
    Xf[o + U16] = y[16]
    Xf[o + U17] = y[17]
    Xf[o + U18] = y[18]


@njit(inline="always")
def _step_at(src, dst, pf, fr, Pt, dt, i):
    """Agent i's step (:func:`_agent_step`) from the flat state ``src`` (n·NX) into ``dst``, its
    shape vector from ``pf`` (3n); i unsigned. Returns the agent's flag."""
    o = UNX * i
    q = U3 * i
    y, b = _agent_step(_load(src, o), (pf[q], pf[q + U1], pf[q + U2]), fr, Pt, dt)
    _store(dst, o, y)
    return b


@njit  # not inlined: inside advance's step loop LLVM no longer vectorizes the agent loop
def fleet_step(src, dst, pf, fr, Pt, dt, n):
    """One step of n agents from the flat state ``src`` into ``dst`` (:func:`_step_at`). Returns
    True if any agent's flag is set. The loop over agents is the one LLVM vectorizes."""
    bad = False
    for i in range(np.uint64(0), np.uint64(n)):
        bad = bad | _step_at(src, dst, pf, fr, Pt, dt, i)
    return bad


@njit  # the body once more, without the agent loop: at n = 1 ≈ 60 ns (8 %) a step faster than fleet_step
def agent_step(src, dst, pf, fr, Pt, dt):
    """:func:`fleet_step` of one agent (n = 1): the same operations, without the loop that LLVM
    vectorizes, whose scalar remainder is what runs at n = 1 (docs/design.md, session 15)."""
    return _step_at(src, dst, pf, fr, Pt, dt, U0)


@njit(inline="always")
def _put3(Xf, o, v):
    Xf[o] = v[0]
    Xf[o + U1] = v[1]
    Xf[o + U2] = v[2]


@njit(inline="always")
def _put9(Xf, o, v):
    _put3(Xf, o, v[0:3])
    _put3(Xf, o + U3, v[3:6])
    _put3(Xf, o + U6, v[6:9])


UNS = np.uint64(L.NS)


@njit(inline="always")
def _at(o, col):
    return o + np.uint64(col)


@njit
def shape_vectors(shapes, t, ws):
    """The constant shape vectors p_i of an :func:`eligible` run, flat (3n)."""
    p_jet = ws[5]
    pf = np.empty(3 * shapes.shape[0])
    for i in range(shapes.shape[0]):
        signal_jet(shapes[i], t, 0, p_jet)
        for c in range(3):
            pf[3 * i + c] = p_jet[0, c]
    return pf


@njit(nogil=True)
def advance(X, Xn, P, form, pf, t0, dt, first, stop, ws):
    """Steps ``first`` … ``stop`` − 1 of an :func:`eligible` run from t0 with the state X at step
    ``first`` (modified in place), stopping early at a step where the general loop would stop
    (a fault at that step or a non-finite state after it). Returns the step that X is at.
    Xn: scratch of X's shape (the other half of the double buffer); ``pf``: :func:`shape_vectors`;
    ``ws``: the general loop's workspace (:func:`fleetform.sim.frame.make_workspace`)."""
    n = X.shape[0]
    Pt = _params(P[0])
    a = X.reshape(n * L.NX)
    b = Xn.reshape(n * L.NX)
    # frame_at's arguments unpacked once, not per step: taking the arrays out of the tuples costs
    # a reference count each, which at n = 1 was a sixth of a step
    rho_f_par, psi_par, axis = form
    rho_f_jet, psi_jet, Rf_jet, wf_jet, _, _, _ = ws
    # the frame inlined, its signals' polynomial lengths found once, S(ω_f) not written (this
    # path does not read it; at n = 1 these are ≈ 30 ns of a step)
    np_rho, np_psi = poly_lengths(rho_f_par), poly_lengths(psi_par)
    step = first
    while step < stop:
        formation_frame_jets_inline(
            rho_f_par,
            psi_par,
            axis,
            t0 + step * dt,
            rho_f_jet,
            psi_jet,
            Rf_jet,
            wf_jet,
            None,
            np_rho,
            np_psi,
        )
        src, dst = (a, b) if (step - first) % 2 == 0 else (b, a)
        fr = _frame(rho_f_jet, Rf_jet, wf_jet)
        if agent_step(src, dst, pf, fr, Pt, dt) if n == 1 else fleet_step(src, dst, pf, fr, Pt, dt, n):
            break
        step += 1
    if (step - first) % 2 == 1:  # the state is in b
        a[:] = b
    return step
