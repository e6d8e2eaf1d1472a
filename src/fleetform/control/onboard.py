"""The on-board attitude loop of the station's split architecture (docs/station.md): the vehicle
receives f, the desired attitude R_D = R_r R_d (body→inertial) and its rates ω_D, ω̇_D (rad/s,
rad/s², in the desired frame; :class:`fleetform.control.controller.Commands`) and evaluates the
attitude law (4.32) corrected at its own rate from its own R and ω.

It calls :func:`fleetform.control.quadrotor.attitude_torque`, the function the final sweep of
``run`` calls, with the reference frame R_r = I (ω_r = ω̇_r = 0) and R_D, ω_D, ω̇_D in place of
R_d, ω_d, ω̇_d: no second implementation. Mathematically this is the law of ``run`` at the same
state and setpoint (R_eᵀ ω_D = RᵀR_r ω_r + R_eᵀ ω_d); numerically equal to rounding.
"""

from __future__ import annotations

from .._jit import njit
from ..geometry.so3 import exp_so3
from ..geometry.vec import EYE3, ZERO3, add, load3, load9, matmul, scale, store3
from ..vehicles import layout as L
from .quadrotor import attitude_torque

__all__ = ["onboard_attitude"]


@njit
def onboard_attitude(X, P, R_D, omega_D, omega_dot_D, f, s, U):
    """Per agent i: U[i] = (f[i], τ_i) with τ_i of (4.32) at the state X[i] (packed rows (n, ≥ NX))
    and parameters P[i] (n, NP) for the setpoint R_D[i] (n, 9) row-major body→inertial,
    omega_D[i], omega_dot_D[i] (n, 3) in the desired frame, received for the instant t_k, held
    s ≥ 0 seconds later: between setpoints the vehicle carries the desired frame on with its own
    rates (second-order hold, d/ds R_D = R_D S(ω_D + s ω̇_D)):
    R_D(s) = R_D exp(S(s ω_D + s²/2 ω̇_D)), ω_D(s) = ω_D + s ω̇_D, ω̇_D(s) = ω̇_D (exact when ω_D
    and ω̇_D are parallel, O(s³) otherwise; s = 0 is the setpoint itself). Writes U (n, NU_OUT)."""
    for i in range(X.shape[0]):
        w = load3(omega_D[i], 0)
        wd = load3(omega_dot_D[i], 0)
        R_Ds = load9(R_D[i], 0)
        if s > 0.0:
            R_Ds = matmul(R_Ds, exp_so3(add(scale(s, w), scale(0.5 * s * s, wd))))
            w = add(w, scale(s, wd))
        tau, _, _ = attitude_torque(
            load9(X[i], L.ROT), load3(X[i], L.OMEGA), EYE3, ZERO3, ZERO3, R_Ds, w, wd,
            load9(P[i], L.P_J), load9(P[i], L.P_KOM), P[i, L.P_KAPPA],
            P[i, L.P_KS], P[i, L.P_KS + 1], P[i, L.P_KS + 2],
            (int(P[i, L.P_PRINTED]) & L.PRINTED_NO_J) != 0,
        )  # fmt: skip
        U[i, L.U_F] = f[i]
        store3(U[i], L.U_TAU, tau)
