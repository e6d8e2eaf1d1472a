"""A known smooth rigid-body trajectory for the sensor and observer tests (no simulator needed).

Position: a 3D Lissajous curve (about 1 m/s); attitude: R = R_z(ψ) R_y(θ) R_x(φ) (docs/conventions.md)
with small oscillating roll and pitch and a turning yaw; everything analytic, ω from the Euler rates."""

from __future__ import annotations

import numpy as np

from fleetform.geometry.rotations import matrix_from_rpy

A = np.array([2.0, 1.5, 0.5])
W = np.array([0.5, 0.7, 0.9])
PH = np.array([0.0, 0.5, 1.0])
C = np.array([0.0, 0.0, -1.5])


def truth(t):
    """At times t (k,) s: rho, v, acc (k, 3) NED inertial, R (k, 3, 3), omega (k, 3) body, psi (k,)."""
    t = np.asarray(t, dtype=float)[:, None]
    arg = W * t + PH
    rho = C + A * np.sin(arg)
    v = A * W * np.cos(arg)
    acc = -A * W**2 * np.sin(arg)
    tt = t[:, 0]
    phi, dphi = 0.2 * np.sin(1.1 * tt), 0.22 * np.cos(1.1 * tt)
    th, dth = 0.15 * np.sin(0.9 * tt + 0.3), 0.135 * np.cos(0.9 * tt + 0.3)
    psi, dpsi = 0.3 * tt + 0.5 * np.sin(0.4 * tt), 0.3 + 0.2 * np.cos(0.4 * tt)
    R = matrix_from_rpy(np.stack([phi, th, psi], axis=1))
    omega = np.stack(
        [
            dphi - dpsi * np.sin(th),
            dth * np.cos(phi) + dpsi * np.sin(phi) * np.cos(th),
            -dth * np.sin(phi) + dpsi * np.cos(phi) * np.cos(th),
        ],
        axis=1,
    )
    return rho, v, acc, R, omega, np.arctan2(R[:, 1, 0], R[:, 0, 0])
