"""Differential flatness of the quadrotor (thesis (4.42)–(4.55), corrected per docs/thesis-errata.md).

From the reference position jet ρ_r, ρ̇_r, ρ̈_r, ρ⃛_r, ρ_r⁽⁴⁾ (m, NED, in I) the reference quadrotor
(ρ_r, R_r, ν_r, ω_r, f_r, τ_r) satisfying (4.2) follows:
  f_r* = m(g e3 − ρ̈_r) (4.53), ḟ_r* = −m ρ⃛_r, f̈_r* = −m ρ_r⁽⁴⁾ (4.55a,b);
  f_r = ‖f_r*‖ (4.42), r = R_r e3 = f_r*/f_r (4.43) with ṙ, r̈ ((4.54), (4.55) corrected);
  R_r by the minimal-tilt choice (4.49), ω_r (4.51), ω̇_r ((4.52) corrected);
  ν_r = R_rᵀ ρ̇_r, τ_r = J ω̇_r − S(J ω_r) ω_r (4.50).
The reference is feasible while f_r > 0 and r3 > −1 (the minimal-tilt singularity).
"""

from __future__ import annotations

import math

from .._jit import njit
from ..geometry.so3 import (
    minimal_tilt,
    minimal_tilt_acc,
    minimal_tilt_acc_printed,
    minimal_tilt_rate,
    normalize_jet,
)
from ..geometry.vec import add, cross, dot, matTvec, matvec, scale, sub


@njit(inline="always")
def quadrotor_reference(rho_d, rho_dd, rho_ddd, rho_dddd, m, g, J, printed_omd=False):
    """The reference quadrotor of (4.42)–(4.55) from a position jet.

    rho_d … rho_dddd: ρ̇_r … ρ_r⁽⁴⁾ (3-tuples, I); m (kg); g (m/s²); J (9-tuple, kg m², body).
    Returns (R_r, ω_r, ω̇_r, ν_r, τ_r, f_r, ḟ_r, f̈_r, r) with R_r a row-major 9-tuple, rates in
    the reference frame, forces in N, τ_r in N m. The caller checks f_r > 0 and r3 > −1.
    printed_omd=True uses the printed (wrong) (4.52), for negative-control tests only.
    """
    h = (-m * rho_dd[0], -m * rho_dd[1], m * (g - rho_dd[2]))
    hd = (-m * rho_ddd[0], -m * rho_ddd[1], -m * rho_ddd[2])
    hdd = (-m * rho_dddd[0], -m * rho_dddd[1], -m * rho_dddd[2])
    r, rd, rdd, f_r, fd_r, fdd_r = normalize_jet(h, hd, hdd)
    R_r = minimal_tilt(r)
    om_r = minimal_tilt_rate(r, rd)
    omd_r = minimal_tilt_acc_printed(r, rd, rdd) if printed_omd else minimal_tilt_acc(r, rd, rdd)
    nu_r = matTvec(R_r, rho_d)
    tau_r = sub(matvec(J, omd_r), cross(matvec(J, om_r), om_r))
    return R_r, om_r, omd_r, nu_r, tau_r, f_r, fd_r, fdd_r, r


@njit(inline="always")
def heading_attitude(r, rd, rdd, psi, psid, psidd):
    """R_r with thrust axis R_r e3 = r and ZYX yaw ψ, with its exact body rate and acceleration.

    With the heading's normal y_c = (−sin ψ, cos ψ, 0): b1 = (y_c × r)/‖y_c × r‖, b2 = r × b1,
    R_r = [b1 b2 r]. Then b1 ⟂ y_c, so the horizontal projection of R_r e1 points along
    (cos ψ, sin ψ, 0): ψ is the yaw of R = R_z(ψ)R_y(θ)R_x(φ) ((2.2) corrected). Singular where
    r ∥ y_c (the body x axis vertical), the caller's to avoid.

    r, ṙ, r̈ (3-tuples, I); ψ, ψ̇, ψ̈ (rad, rad/s, rad/s²). Returns (R_r row-major 9-tuple, ω_r,
    ω̇_r) with ω_r = vee(R_rᵀṘ_r) and ω̇_r = vee(skew part of R_rᵀR̈_r) (R̈ = R(S(ω)² + S(ω̇)) and
    S(ω)² is symmetric), rad/s and rad/s² in the reference frame."""
    s = math.sin(psi)
    c = math.cos(psi)
    y = (-s, c, 0.0)
    yd = (-c * psid, -s * psid, 0.0)
    ydd = (s * psid * psid - c * psidd, -c * psid * psid - s * psidd, 0.0)
    # v = y × r and its derivatives (Leibniz)
    v = cross(y, r)
    vd = add(cross(yd, r), cross(y, rd))
    vdd = add(add(cross(ydd, r), scale(2.0, cross(yd, rd))), cross(y, rdd))
    b1, b1d, b1dd, _, _, _ = normalize_jet(v, vd, vdd)
    b2 = cross(r, b1)
    b2d = add(cross(rd, b1), cross(r, b1d))
    b2dd = add(add(cross(rdd, b1), scale(2.0, cross(rd, b1d))), cross(r, b1dd))
    R = (b1[0], b2[0], r[0], b1[1], b2[1], r[1], b1[2], b2[2], r[2])
    # (RᵀṘ)_ij = b_i·ḃ_j: ω = ((RᵀṘ)_32, (RᵀṘ)_13, (RᵀṘ)_21)
    om = (dot(r, b2d), dot(b1, rd), dot(b2, b1d))
    omd = (
        0.5 * (dot(r, b2dd) - dot(b2, rdd)),
        0.5 * (dot(b1, rdd) - dot(r, b1dd)),
        0.5 * (dot(b2, b1dd) - dot(b1, b2dd)),
    )
    return R, om, omd


@njit(inline="always")
def quadrotor_reference_yaw(rho_d, rho_dd, rho_ddd, rho_dddd, psi, psid, psidd, m, g, J):
    """:func:`quadrotor_reference` with a yaw reference ψ_r(t) instead of the minimal-tilt choice
    (4.49): R_r from the thrust direction r (4.43) and the heading (:func:`heading_attitude`).
    Same returns; the caller checks f_r > 0 and that r stays away from the heading normal."""
    h = (-m * rho_dd[0], -m * rho_dd[1], m * (g - rho_dd[2]))
    hd = (-m * rho_ddd[0], -m * rho_ddd[1], -m * rho_ddd[2])
    hdd = (-m * rho_dddd[0], -m * rho_dddd[1], -m * rho_dddd[2])
    r, rd, rdd, f_r, fd_r, fdd_r = normalize_jet(h, hd, hdd)
    R_r, om_r, omd_r = heading_attitude(r, rd, rdd, psi, psid, psidd)
    nu_r = matTvec(R_r, rho_d)
    tau_r = sub(matvec(J, omd_r), cross(matvec(J, om_r), om_r))
    return R_r, om_r, omd_r, nu_r, tau_r, f_r, fd_r, fdd_r, r
