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
def quadrotor_derivative(x, P_i, f, tau, F_ext, tau_ext, diss, dx):
    """Write dx = ẋ for one agent's state row x (layout.NX) under thrust f (N) and torque τ (N m,
    B), an external force F_ext (N, I) and torque τ_ext (N m, B); ``diss`` is the attitude
    dissipation rate ω_eᵀK_ωω_e accumulated into the state's W entry."""
    m = P_i[L.P_M]
    if P_i[L.P_M_PLANT] > 0.0:  # a plant whose mass differs from the controller's model
        m = P_i[L.P_M_PLANT]
    g = P_i[L.P_G]
    R = load9(x, L.ROT)
    nu = load3(x, L.NU)
    om = load3(x, L.OMEGA)
    rho_d = matvec(R, nu)
    g_b = matTvec(R, (F_ext[0] / m, F_ext[1] / m, F_ext[2] / m + g))
    nu_d = sub(add(g_b, cross(nu, om)), (0.0, 0.0, f / m))
    R_d = matmul(R, skew(om))
    J = load9(P_i, L.P_J)
    Jinv = load9(P_i, L.P_JINV)
    om_d = matvec(Jinv, add(add(cross(matvec(J, om), om), tau), tau_ext))
    for k in range(3):
        dx[L.RHO + k] = rho_d[k]
        dx[L.NU + k] = nu_d[k]
        dx[L.OMEGA + k] = om_d[k]
    for k in range(9):
        dx[L.ROT + k] = R_d[k]
    dx[L.WDISS] = diss
