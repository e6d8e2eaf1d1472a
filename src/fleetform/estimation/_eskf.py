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


@njit
def propagate(x, P, u, dt, g, q_v, q_th, q_bg, q_ba, with_cov):
    """Advance x (m, 27) and, if with_cov, P (m, 15, 15) by dt (s) with the IMU input u (m, 6) (gyro rad/s,
    accelerometer m/s², body FRD) held over the step; the held-sample columns of x are left as they are.

    q_v, q_th: variances added to δv, δθ per axis (σ² r Δ²); q_bg, q_ba: to the biases (σ_b² Δ)."""
    m = x.shape[0]
    F = np.zeros((NDX, NDX))
    FP = np.zeros((NDX, NDX))
    R = np.zeros((3, 3))
    E = np.zeros((3, 3))
    RSa = np.zeros((3, 3))
    for i in range(m):
        w0 = (u[i, 0] - x[i, X_BG]) * dt
        w1 = (u[i, 1] - x[i, X_BG + 1]) * dt
        w2 = (u[i, 2] - x[i, X_BG + 2]) * dt
        a0 = u[i, 3] - x[i, X_BA]
        a1 = u[i, 4] - x[i, X_BA + 1]
        a2 = u[i, 5] - x[i, X_BA + 2]
        for r in range(3):
            for c in range(3):
                R[r, c] = x[i, X_R + 3 * r + c]
        # specific force to inertial acceleration: a_I = R a + g e3
        for r in range(3):
            ai = R[r, 0] * a0 + R[r, 1] * a1 + R[r, 2] * a2
            if r == 2:
                ai += g
            x[i, X_P + r] += x[i, X_V + r] * dt + 0.5 * ai * dt * dt
            x[i, X_V + r] += ai * dt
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
                x[i, X_R + 3 * r + c] = R[r, 0] * E[0, c] + R[r, 1] * E[1, c] + R[r, 2] * E[2, c]
        if not with_cov:
            continue
        # R S(a): column c of S(a) is a × e_c
        for r in range(3):
            RSa[r, 0] = R[r, 1] * a2 - R[r, 2] * a1
            RSa[r, 1] = -R[r, 0] * a2 + R[r, 2] * a0
            RSa[r, 2] = R[r, 0] * a1 - R[r, 1] * a0
        F[:, :] = 0.0
        for k in range(NDX):
            F[k, k] = 1.0
        h = 0.5 * dt * dt
        for r in range(3):
            F[r, 3 + r] = dt
            F[6 + r, 9 + r] = -dt
            for c in range(3):
                F[r, 6 + c] = -h * RSa[r, c]
                F[r, 12 + c] = -h * R[r, c]
                F[3 + r, 6 + c] = -dt * RSa[r, c]
                F[3 + r, 12 + c] = -dt * R[r, c]
                F[6 + r, 6 + c] = E[c, r]
        Pi = P[i]
        for r in range(NDX):
            for c in range(NDX):
                s = 0.0
                for k in range(NDX):
                    s += F[r, k] * Pi[k, c]
                FP[r, c] = s
        for r in range(NDX):
            for c in range(r, NDX):
                s = 0.0
                for k in range(NDX):
                    s += FP[r, k] * F[c, k]
                Pi[r, c] = s
                Pi[c, r] = s
        for k in range(3):
            Pi[3 + k, 3 + k] += q_v
            Pi[6 + k, 6 + k] += q_th
            Pi[9 + k, 9 + k] += q_bg
            Pi[12 + k, 12 + k] += q_ba
