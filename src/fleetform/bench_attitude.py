"""Attitude kept as a rotation matrix (9 numbers, RK4 then Gram–Schmidt re-projection, today's
state layout) or as a unit quaternion (4 numbers, Hamilton (w, x, y, z), RK4 then normalisation),
thesis 5.2 and A.2: speed of one attitude step, memory per agent, and drift over many steps.

Both integrate the same kinematics Ṙ = R S(ω), q̇ = ½ q ⊗ (0, ω) with a constant body rate ω, whose
exact solution R(t) = R₀ exp(t S(ω)) gives the attitude error of each. Nothing here asserts on
speed; :func:`compare` returns the figures (``fleetform bench --attitude``)."""

from __future__ import annotations

import math
import time

import numpy as np

from ._jit import njit
from .geometry.so3 import exp_so3, orthonormalize
from .geometry.vec import cross, dot, matmul, skew

__all__ = ["compare"]


@njit
def _mat_rate(R, w):
    return matmul(R, skew(w))


@njit
def _axpy9(a, x, y):
    return (a * x[0] + y[0], a * x[1] + y[1], a * x[2] + y[2], a * x[3] + y[3], a * x[4] + y[4],
            a * x[5] + y[5], a * x[6] + y[6], a * x[7] + y[7], a * x[8] + y[8])  # fmt: skip


@njit
def matrix_steps(R, w, dt, nsteps, project):
    """nsteps RK4 steps of Ṙ = R S(ω) from the 9-tuple R, re-projected after each if ``project``."""
    for _ in range(nsteps):
        k1 = _mat_rate(R, w)
        k2 = _mat_rate(_axpy9(0.5 * dt, k1, R), w)
        k3 = _mat_rate(_axpy9(0.5 * dt, k2, R), w)
        k4 = _mat_rate(_axpy9(dt, k3, R), w)
        R = _axpy9(dt / 6.0, _axpy9(2.0, k2, _axpy9(2.0, k3, _axpy9(1.0, k4, k1))), R)
        if project:
            R = orthonormalize(R)
    return R


@njit
def _quat_rate(q, w):
    """½ q ⊗ (0, ω) (Hamilton)."""
    v = (q[1], q[2], q[3])
    c = cross(v, w)
    return (
        -0.5 * dot(v, w),
        0.5 * (q[0] * w[0] + c[0]),
        0.5 * (q[0] * w[1] + c[1]),
        0.5 * (q[0] * w[2] + c[2]),
    )


@njit
def _axpy4(a, x, y):
    return (a * x[0] + y[0], a * x[1] + y[1], a * x[2] + y[2], a * x[3] + y[3])


@njit
def quaternion_steps(q, w, dt, nsteps, project):
    """nsteps RK4 steps of q̇ = ½ q ⊗ (0, ω), normalised after each if ``project``."""
    for _ in range(nsteps):
        k1 = _quat_rate(q, w)
        k2 = _quat_rate(_axpy4(0.5 * dt, k1, q), w)
        k3 = _quat_rate(_axpy4(0.5 * dt, k2, q), w)
        k4 = _quat_rate(_axpy4(dt, k3, q), w)
        q = _axpy4(dt / 6.0, _axpy4(2.0, k2, _axpy4(2.0, k3, _axpy4(1.0, k4, k1))), q)
        if project:
            s = 1.0 / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
            q = (s * q[0], s * q[1], s * q[2], s * q[3])
    return q


def _quat_to_matrix(q) -> np.ndarray:
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


def _angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    """Geodesic distance (rad) between two (nearly) rotation matrices, accurate near 0
    (atan2 of the skew and symmetric parts of Raᵀ Rb, not acos of the trace)."""
    E = Ra.T @ Rb
    s = 0.5 * math.sqrt((E[2, 1] - E[1, 2]) ** 2 + (E[0, 2] - E[2, 0]) ** 2 + (E[1, 0] - E[0, 1]) ** 2)
    return float(math.atan2(s, (np.trace(E) - 1.0) / 2.0))


def compare(steps: int = 1_000_000, dt: float = 1e-3, omega=(0.3, -0.2, 0.5)) -> dict:
    """Matrix vs quaternion attitude over ``steps`` RK4 steps of ``dt`` at the constant body rate
    ``omega`` (rad/s), from the identity: seconds per step, floats per agent, the final attitude
    error against exp(t S(ω)) (rad), and the departure from the manifold with and without
    re-projection (‖RᵀR − I‖_F, |‖q‖ − 1|)."""
    w = tuple(float(x) for x in omega)
    R0 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    q0 = (1.0, 0.0, 0.0, 0.0)
    matrix_steps(R0, w, dt, 10, True)  # compile / load
    quaternion_steps(q0, w, dt, 10, True)
    matrix_steps(R0, w, dt, 10, False)
    quaternion_steps(q0, w, dt, 10, False)
    T = steps * dt
    exact = np.array(exp_so3((w[0] * T, w[1] * T, w[2] * T))).reshape(3, 3)
    out = {"steps": steps, "dt": dt, "omega": list(w)}
    for name, fn, x0, floats in (("matrix", matrix_steps, R0, 9), ("quaternion", quaternion_steps, q0, 4)):
        rec = {"floats_per_agent": floats, "bytes_per_agent": 8 * floats}
        for project in (True, False):
            t0 = time.perf_counter()
            x = fn(x0, w, dt, steps, project)
            sec = time.perf_counter() - t0
            R = np.array(x).reshape(3, 3) if name == "matrix" else _quat_to_matrix(x)
            key = "projected" if project else "free"
            rec[f"{key}_ns_per_step"] = sec / steps * 1e9
            rec[f"{key}_attitude_error_rad"] = _angle(R, exact)
            if name == "matrix":
                rec[f"{key}_manifold_defect"] = float(np.linalg.norm(R.T @ R - np.eye(3)))
            else:
                rec[f"{key}_manifold_defect"] = float(abs(math.sqrt(sum(c * c for c in x)) - 1.0))
        out[name] = rec
    return out
