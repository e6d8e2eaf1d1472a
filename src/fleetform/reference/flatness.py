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

from .._jit import njit
from ..geometry.so3 import (
    minimal_tilt,
    minimal_tilt_acc,
    minimal_tilt_acc_printed,
    minimal_tilt_rate,
    normalize_jet,
)
from ..geometry.vec import cross, matTvec, matvec, sub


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
