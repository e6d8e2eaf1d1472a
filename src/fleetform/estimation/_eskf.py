"""Compiled propagation step of the observer's error-state Kalman filter (equations in
:mod:`fleetform.estimation.observer`), in place on a packed state, one loop over agents.

Packed nominal state per agent, x (27,): ρ̂ [0:3] m NED, v̂ [3:6] m/s inertial, R̂ [6:15] row-major
(body → inertial), b̂_g [15:18] rad/s, b̂_a [18:21] m/s², held gyro [21:24] rad/s and accelerometer
[24:27] m/s² sample (body FRD). Error-state covariance P (15, 15) of (δρ, δv, δθ, δb_g, δb_a).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit

X_P, X_V, X_R, X_BG, X_BA, X_UG, X_UA, NXO = 0, 3, 6, 15, 18, 21, 24, 27
NDX = 15


@njit(inline="always")
def _step_agent(xi, Pi, u, dt, g, q_v, q_th, q_bg, q_ba, with_cov, R, E, RSa, cols, vals, nnz, FP):
    """One agent: xi (27,), Pi (15, 15) in place by dt with input u (6,); the rest are work arrays."""
    w0 = (u[0] - xi[X_BG]) * dt
    w1 = (u[1] - xi[X_BG + 1]) * dt
    w2 = (u[2] - xi[X_BG + 2]) * dt
    a0 = u[3] - xi[X_BA]
    a1 = u[4] - xi[X_BA + 1]
    a2 = u[5] - xi[X_BA + 2]
    for r in range(3):
        for c in range(3):
            R[r, c] = xi[X_R + 3 * r + c]
    # specific force to inertial acceleration: a_I = R a + g e3
    for r in range(3):
        ai = R[r, 0] * a0 + R[r, 1] * a1 + R[r, 2] * a2
        if r == 2:
            ai += g
        xi[X_P + r] += xi[X_V + r] * dt + 0.5 * ai * dt * dt
        xi[X_V + r] += ai * dt
    # E = exp(S(ω Δ)) (Rodrigues)
    th2 = w0 * w0 + w1 * w1 + w2 * w2
    th = math.sqrt(th2)
    if th < 1e-6:
        A = 1.0 - th2 / 6.0
        B = 0.5 - th2 / 24.0
    else:
        A = math.sin(th) / th
        B = (1.0 - math.cos(th)) / th2
    E[0, 0] = 1.0 - B * (w1 * w1 + w2 * w2)
    E[1, 1] = 1.0 - B * (w0 * w0 + w2 * w2)
    E[2, 2] = 1.0 - B * (w0 * w0 + w1 * w1)
    E[0, 1] = -A * w2 + B * w0 * w1
    E[1, 0] = A * w2 + B * w0 * w1
    E[0, 2] = A * w1 + B * w0 * w2
    E[2, 0] = -A * w1 + B * w0 * w2
    E[1, 2] = -A * w0 + B * w1 * w2
    E[2, 1] = A * w0 + B * w1 * w2
    for r in range(3):
        for c in range(3):
            xi[X_R + 3 * r + c] = R[r, 0] * E[0, c] + R[r, 1] * E[1, c] + R[r, 2] * E[2, c]
    if not with_cov:
        return
    # R S(a): column c of S(a) is a × e_c
    for r in range(3):
        RSa[r, 0] = R[r, 1] * a2 - R[r, 2] * a1
        RSa[r, 1] = -R[r, 0] * a2 + R[r, 2] * a0
        RSa[r, 2] = R[r, 0] * a1 - R[r, 1] * a0
    # F by rows, nonzeros only: rows ρ (8 entries), v (7), θ (4), biases (1)
    h = 0.5 * dt * dt
    for r in range(3):
        k = 0
        cols[r, k], vals[r, k] = r, 1.0
        cols[r, k + 1], vals[r, k + 1] = 3 + r, dt
        cols[3 + r, 0], vals[3 + r, 0] = 3 + r, 1.0
        for c in range(3):
            cols[r, 2 + c], vals[r, 2 + c] = 6 + c, -h * RSa[r, c]
            cols[r, 5 + c], vals[r, 5 + c] = 12 + c, -h * R[r, c]
            cols[3 + r, 1 + c], vals[3 + r, 1 + c] = 6 + c, -dt * RSa[r, c]
            cols[3 + r, 4 + c], vals[3 + r, 4 + c] = 12 + c, -dt * R[r, c]
            cols[6 + r, c], vals[6 + r, c] = 6 + c, E[c, r]
        cols[6 + r, 3], vals[6 + r, 3] = 9 + r, -dt
        nnz[r], nnz[3 + r], nnz[6 + r] = 8, 7, 4
    for r in range(9, NDX):
        cols[r, 0], vals[r, 0], nnz[r] = r, 1.0, 1
    # P ← F P Fᵀ + Q
    for r in range(NDX):
        for c in range(NDX):
            acc = 0.0
            for k in range(nnz[r]):
                acc += vals[r, k] * Pi[cols[r, k], c]
            FP[r, c] = acc
    for r in range(NDX):
        for c in range(r, NDX):
            acc = 0.0
            for k in range(nnz[c]):
                acc += FP[r, cols[c, k]] * vals[c, k]
            Pi[r, c] = acc
            Pi[c, r] = acc
    for k in range(3):
        Pi[3 + k, 3 + k] += q_v
        Pi[6 + k, 6 + k] += q_th
        Pi[9 + k, 9 + k] += q_bg
        Pi[12 + k, 12 + k] += q_ba


@njit
def propagate(x, P, u, dt, g, q_v, q_th, q_bg, q_ba, with_cov):
    """Advance x (m, 27) and, if with_cov, P (m, 15, 15) by dt (s) with the IMU input u (m, 6) (gyro rad/s,
    accelerometer m/s², body FRD) held over the step; the held-sample columns of x are left as they are.

    q_v, q_th: variances added to δv, δθ per axis (σ² r Δ²); q_bg, q_ba: to the biases (σ_b² Δ)."""
    R, E, RSa = np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3))
    cols, vals, nnz = np.zeros((NDX, 8), np.int64), np.zeros((NDX, 8)), np.zeros(NDX, np.int64)
    FP = np.zeros((NDX, NDX))
    for i in range(x.shape[0]):
        _step_agent(x[i], P[i], u[i], dt, g, q_v, q_th, q_bg, q_ba, with_cov, R, E, RSa, cols, vals, nnz, FP)


@njit
def repropagate(xb, Pb, slots, times, t0, idx, x, P, u0, g, var_v, var_th, var_bg, var_ba):
    """Re-propagate the agents idx (m,) from their state x (m, 27), P (m, 15, 15) at t0 with input u0
    (m, 6) through the buffer entries ``slots`` (K,) at ``times`` (K,), trapezoidal steps between the
    held samples of consecutive entries; each entry's state and covariance of those agents is overwritten,
    and x, P end at the last entry. var_*: the noise rates (σ² r for v, θ: ×Δ²; σ_b² for biases: ×Δ)."""
    R, E, RSa = np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3))
    cols, vals, nnz = np.zeros((NDX, 8), np.int64), np.zeros((NDX, 8)), np.zeros(NDX, np.int64)
    FP = np.zeros((NDX, NDX))
    u = np.zeros(6)
    t_prev = t0
    for k in range(slots.shape[0]):
        s = slots[k]
        dt = times[k] - t_prev
        for j in range(idx.shape[0]):
            i = idx[j]
            for c in range(6):
                u[c] = 0.5 * (u0[j, c] + xb[s, i, X_UG + c])
            _step_agent(x[j], P[j], u, dt, g, var_v * dt * dt, var_th * dt * dt, var_bg * dt, var_ba * dt, True,
                        R, E, RSa, cols, vals, nnz, FP)  # fmt: skip
            for c in range(6):
                u0[j, c] = xb[s, i, X_UG + c]
                x[j, X_UG + c] = u0[j, c]
            for c in range(NXO):
                xb[s, i, c] = x[j, c]
            for r in range(NDX):
                for c in range(NDX):
                    Pb[s, i, r, c] = P[j, r, c]
        t_prev = times[k]
