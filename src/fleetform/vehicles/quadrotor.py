"""Quadrotor rigid-body dynamics on SE(3), thesis (4.1), NED, thrust along −e3 of the body.

  ρ̇ = R ν                                   (4.1a)
  ν̇ = −S(ω) ν + g Rᵀ e3 − (f/m) e3 + Rᵀ F_ext/m   (4.1b) plus an external force in I
  Ṙ = R S(ω)                                (4.1c)
  J ω̇ = S(J ω) ω + τ + τ_ext                 (4.1d) plus an external torque in B

with a full symmetric positive definite inertia J (kg m², body frame). The mass m is the plant's:
``P_M_PLANT`` when set (a controller whose model mass ``P_M`` is wrong), else ``P_M``.
"""

from __future__ import annotations

from .._jit import njit
from ..geometry.vec import add, cross, load3, load9, matmul, matTvec, matvec, skew, sub
from . import layout as L


@njit(inline="always")
def quadrotor_rates(R, nu, om, m, g, J, Jinv, f, tau, F_ext, tau_ext):
    """(4.1) as values: (ρ̇ (I), ν̇ (B), Ṙ (row-major 9-tuple), ω̇ (B)) of one agent with attitude R,
    velocity ν (m/s, B), rate ω (rad/s, B), plant mass m (kg), gravity g, inertia J and J⁻¹
    (9-tuples, kg m², B) under thrust f (N), torque τ (N m, B), external force F_ext (N, I) and
    torque τ_ext (N m, B)."""
    rho_d = matvec(R, nu)
    g_b = matTvec(R, (F_ext[0] / m, F_ext[1] / m, F_ext[2] / m + g))
    nu_d = sub(add(g_b, cross(nu, om)), (0.0, 0.0, f / m))
    R_d = matmul(R, skew(om))
    om_d = matvec(Jinv, add(add(cross(matvec(J, om), om), tau), tau_ext))
    return rho_d, nu_d, R_d, om_d


@njit(inline="always")
def plant_mass(P_i):
    """The plant's mass (kg): ``P_M_PLANT`` when set (a controller whose model mass is wrong), else ``P_M``."""
    m = P_i[L.P_M]
    if P_i[L.P_M_PLANT] > 0.0:
        m = P_i[L.P_M_PLANT]
    return m


@njit(inline="always")
def quadrotor_derivative(x, P_i, f, tau, F_ext, tau_ext, diss, dx):
    """Write dx = ẋ for one agent's state row x (layout.NX) under thrust f (N) and torque τ (N m,
    B), an external force F_ext (N, I) and torque τ_ext (N m, B); ``diss`` is the attitude
    dissipation rate ω_eᵀK_ωω_e accumulated into the state's W entry."""
    rho_d, nu_d, R_d, om_d = quadrotor_rates(
        load9(x, L.ROT), load3(x, L.NU), load3(x, L.OMEGA), plant_mass(P_i), P_i[L.P_G],
        load9(P_i, L.P_J), load9(P_i, L.P_JINV), f, tau, F_ext, tau_ext,
    )  # fmt: skip
    for k in range(3):
        dx[L.RHO + k] = rho_d[k]
        dx[L.NU + k] = nu_d[k]
        dx[L.OMEGA + k] = om_d[k]
    for k in range(9):
        dx[L.ROT + k] = R_d[k]
    dx[L.WDISS] = diss
