"""Rotors of a quadrotor: the mixer between (f, τ) and the four rotor thrusts, and the on-board
saturation (thesis A.2, A.3 and its recommendation 5.2).

Geometry (body FRD): rotor j at (x_j, y_j, 0) m pushes T_j ≥ 0 N along −e3 and, spinning with
direction s_j (+1: its angular velocity along +e3 of FRD, i.e. clockwise seen from above), puts the
drag torque −s_j c_τ T_j on the body about e3 (c_τ = k_drag / k_thrust, m). Hence

    (f, τ_x, τ_y, τ_z) = M T,   M = [[1, 1, 1, 1], [−y_j], [x_j], [−s_j c_τ]]  (rows)

(r × F with r = (x, y, 0), F = (0, 0, −T): τ = (−y T, x T, 0)). Layouts: ``x`` (rotors at ±45°
from the forward axis) and ``+`` (on the axes), rotor 1 front(-right), numbered clockwise seen
from above, spins alternating.

Saturation of the commanded rotor thrusts T_c = M⁻¹ (f, τ) into [T_min, T_max]:

- ``clip``: each rotor to its limit (what the AR.Drone firmware did, A.3): when several rotors
  clip to the same value the torque is lost;
- ``keep-torque``: T = a f' + B τ with a = M⁻¹ e1: the collective thrust f' closest to f for
  which every rotor fits, so τ is delivered exactly whenever such an f' exists; otherwise the yaw
  torque is scaled down first (the largest λ_z ∈ [0, 1] with a feasible f'), then roll and pitch
  (λ_xy), and what still does not fit is clipped.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from ..errors import ParameterError
from . import layout as L

SAT_NONE = 0
SAT_CLIP = 1
SAT_KEEP_TORQUE = 2
SATURATIONS = {"none": SAT_NONE, "clip": SAT_CLIP, "keep-torque": SAT_KEEP_TORQUE}
#: bisection steps of keep-torque's torque scaling (2⁻³⁰ of the torque)
_BISECT = 30


def rotor_geometry(layout: str, arm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rotor positions x, y (m, FRD) and spin directions s (±1) of the ``x`` or ``+`` layout."""
    if layout == "x":
        ang = np.deg2rad([45.0, 135.0, 225.0, 315.0])  # front-right, back-right, back-left, front-left
    elif layout == "+":
        ang = np.deg2rad([0.0, 90.0, 180.0, 270.0])  # front, right, back, left
    else:
        raise ParameterError(f"hardware.layout: must be 'x' or '+', got {layout!r}")
    # angles measured from forward (x) towards right (y): clockwise seen from above in FRD
    s = np.array([1.0, -1.0, 1.0, -1.0])
    return arm * np.cos(ang), arm * np.sin(ang), s


def mixer_matrix(x, y, s, c_tau: float) -> np.ndarray:
    """M (4×4) with (f, τ) = M T (module docstring)."""
    return np.vstack([np.ones(4), -np.asarray(y, float), np.asarray(x, float), -c_tau * np.asarray(s, float)])


def allocate(M: np.ndarray, f, tau) -> np.ndarray:
    """Rotor thrusts T (..., 4) = M⁻¹ (f, τ) without saturation (numpy, batched)."""
    w = np.concatenate([np.atleast_1d(np.asarray(f, float))[..., None], np.atleast_2d(tau)], axis=-1)
    return np.linalg.solve(M, w[..., None])[..., 0] if w.ndim > 1 else np.linalg.solve(M, w)


def recombine(M: np.ndarray, T) -> tuple[np.ndarray, np.ndarray]:
    """(f, τ) of rotor thrusts T (..., 4)."""
    w = np.asarray(T, float) @ M.T
    return w[..., 0], w[..., 1:]


@njit(inline="always")
def _alloc(P_i, f, t0, t1, t2):
    """Unsaturated T_c = M⁻¹ (f, τ) from the packed M⁻¹ (4-tuple)."""
    o = L.P_HW_ALLOC
    return (
        P_i[o] * f + P_i[o + 1] * t0 + P_i[o + 2] * t1 + P_i[o + 3] * t2,
        P_i[o + 4] * f + P_i[o + 5] * t0 + P_i[o + 6] * t1 + P_i[o + 7] * t2,
        P_i[o + 8] * f + P_i[o + 9] * t0 + P_i[o + 10] * t1 + P_i[o + 11] * t2,
        P_i[o + 12] * f + P_i[o + 13] * t0 + P_i[o + 14] * t1 + P_i[o + 15] * t2,
    )


@njit(inline="always")
def _collective_interval(P_i, t0, t1, t2, lo_T, hi_T):
    """[lo, hi] of the collective thrusts f' for which every rotor of M⁻¹(f', τ) fits."""
    lo = -np.inf
    hi = np.inf
    for j in range(4):
        a = P_i[L.P_HW_ALLOC + 4 * j]
        b = (
            P_i[L.P_HW_ALLOC + 4 * j + 1] * t0
            + P_i[L.P_HW_ALLOC + 4 * j + 2] * t1
            + P_i[L.P_HW_ALLOC + 4 * j + 3] * t2
        )
        # a > 0 for every physical layout (each rotor carries a share of the collective thrust)
        lo = max(lo, (lo_T - b) / a)
        hi = min(hi, (hi_T - b) / a)
    return lo, hi


@njit
def saturated_rotor_thrusts(P_i, f, tau):
    """The rotor thrusts (4-tuple, N) the on-board saturation of agent row P_i makes of (f, τ)."""
    lo_T = P_i[L.P_HW_TMIN]
    hi_T = P_i[L.P_HW_TMAX]
    mode = int(P_i[L.P_HW_SAT])
    t0, t1, t2 = tau[0], tau[1], tau[2]
    if mode == SAT_KEEP_TORQUE:
        lo, hi = _collective_interval(P_i, t0, t1, t2, lo_T, hi_T)
        if not lo <= hi:
            # give up yaw first: the largest λ_z with a feasible collective thrust
            lo0, hi0 = _collective_interval(P_i, t0, t1, 0.0, lo_T, hi_T)
            if lo0 <= hi0:
                a, b = 0.0, 1.0
                for _ in range(_BISECT):
                    c = 0.5 * (a + b)
                    lc, hc = _collective_interval(P_i, t0, t1, c * t2, lo_T, hi_T)
                    if lc <= hc:
                        a = c
                    else:
                        b = c
                t2 = a * t2
            else:  # then roll and pitch (with no yaw torque)
                a, b = 0.0, 1.0
                for _ in range(_BISECT):
                    c = 0.5 * (a + b)
                    lc, hc = _collective_interval(P_i, c * t0, c * t1, 0.0, lo_T, hi_T)
                    if lc <= hc:
                        a = c
                    else:
                        b = c
                t0, t1, t2 = a * t0, a * t1, 0.0
            lo, hi = _collective_interval(P_i, t0, t1, t2, lo_T, hi_T)
        f = min(max(f, lo), hi) if lo <= hi else f
    T = _alloc(P_i, f, t0, t1, t2)
    if mode == SAT_NONE:
        return T
    # clip (and the round-off / infeasible rest of keep-torque)
    return (
        min(max(T[0], lo_T), hi_T),
        min(max(T[1], lo_T), hi_T),
        min(max(T[2], lo_T), hi_T),
        min(max(T[3], lo_T), hi_T),
    )


@njit(inline="always")
def rotor_wrench(P_i, T0, T1, T2, T3):
    """(f, (τ_x, τ_y, τ_z)) = M T of rotor thrusts T (N)."""
    o = L.P_HW_MIX
    w = (
        P_i[o] * T0 + P_i[o + 1] * T1 + P_i[o + 2] * T2 + P_i[o + 3] * T3,
        P_i[o + 4] * T0 + P_i[o + 5] * T1 + P_i[o + 6] * T2 + P_i[o + 7] * T3,
        P_i[o + 8] * T0 + P_i[o + 9] * T1 + P_i[o + 10] * T2 + P_i[o + 11] * T3,
        P_i[o + 12] * T0 + P_i[o + 13] * T1 + P_i[o + 14] * T2 + P_i[o + 15] * T3,
    )
    return w[0], (w[1], w[2], w[3])


@njit(inline="always")
def rotor_dynamics(x, P_i, f_c, tau_c, dx):
    """The wrench the rotors deliver and the rotor-state derivatives (first-order lag).

    Commanded rotor thrusts T_c = saturation(M⁻¹ (f_c, τ_c)); with τ_m > 0 the rotor thrusts
    x[X_ROTOR:+4] follow Ṫ = (T_c − T)/τ_m and deliver M T; with τ_m = 0 they deliver M T_c at
    once (the states stay). Returns (f, τ)."""
    Tc = saturated_rotor_thrusts(P_i, f_c, tau_c)
    tau_m = P_i[L.P_HW_TAU]
    if tau_m > 0.0:
        for j in range(4):
            dx[L.X_ROTOR + j] = (Tc[j] - x[L.X_ROTOR + j]) / tau_m
        return rotor_wrench(P_i, x[L.X_ROTOR], x[L.X_ROTOR + 1], x[L.X_ROTOR + 2], x[L.X_ROTOR + 3])
    for j in range(4):
        dx[L.X_ROTOR + j] = 0.0
    return rotor_wrench(P_i, Tc[0], Tc[1], Tc[2], Tc[3])


@njit
def rotor_thrust_record(X, P, U, out):
    """Rotor thrusts (N) of recorded samples: X (k, n, nx), U (k, n, 4) → out (k, n, 4): the
    rotor states with a motor lag, else the saturated commands."""
    for k in range(X.shape[0]):
        for i in range(X.shape[1]):
            if P[i, L.P_HW] == 0.0:
                for j in range(4):
                    out[k, i, j] = np.nan
            elif P[i, L.P_HW_TAU] > 0.0:
                for j in range(4):
                    out[k, i, j] = X[k, i, L.X_ROTOR + j]
            else:
                Tc = saturated_rotor_thrusts(P[i], U[k, i, 0], (U[k, i, 1], U[k, i, 2], U[k, i, 3]))
                for j in range(4):
                    out[k, i, j] = Tc[j]
