"""Frame conventions of other tools: ENU/FLU (ROS REP 103, most simulators) ↔ NED/FRD (the thesis,
PX4, MAVLink), and scalar-last quaternions (x, y, z, w) (ROS, SciPy) ↔ Hamilton (w, x, y, z).

- Inertial: ENU (x east, y north, z up) and NED (x north, y east, z down) are related by
  T = [[0, 1, 0], [1, 0, 0], [0, 0, −1]] (T = Tᵀ = T⁻¹, a rotation by π about (1, 1, 0)/√2):
  v_NED = T v_ENU.
- Body: FLU (forward, left, up) and FRD (forward, right, down) by F = diag(1, −1, −1) (π about x):
  v_FRD = F v_FLU.
- Attitude body→inertial: R_NED←FRD = T R_ENU←FLU F; body rates ω_FRD = F ω_FLU; inertial
  positions, velocities and accelerations with T.

Vectors and matrices are converted by signed permutations (exact: a round trip returns the
input bit for bit). The quaternion form of T has entries ±1/√2, so ENU/FLU ↔ NED/FRD quaternions
are exact only to round-off (a few ulp); the scalar-last ↔ scalar-first reordering is exact.
Batched over leading axes; pure numpy, no imports from the rest of fleetform.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "frd_from_flu",
    "flu_from_frd",
    "enu_from_ned",
    "ned_from_enu",
    "quaternion_ned_frd_from_enu_flu",
    "quaternion_enu_flu_from_ned_frd",
    "rotation_ned_frd_from_enu_flu",
    "rotation_enu_flu_from_ned_frd",
    "wxyz_from_xyzw",
    "xyzw_from_wxyz",
]

_S = np.sqrt(0.5)


def ned_from_enu(v) -> np.ndarray:
    """Inertial vectors (..., 3) from ENU to NED: (x, y, z) → (y, x, −z). Its own inverse."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


enu_from_ned = ned_from_enu


def frd_from_flu(v) -> np.ndarray:
    """Body vectors (..., 3) (also angular rates, torques) from FLU to FRD: (x, y, z) → (x, −y, −z).
    Its own inverse."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 0], -v[..., 1], -v[..., 2]], axis=-1)


flu_from_frd = frd_from_flu


def rotation_ned_frd_from_enu_flu(R) -> np.ndarray:
    """Attitude matrices (..., 3, 3) body→inertial: R_NED←FRD = T R_ENU←FLU F. Its own inverse."""
    R = np.asarray(R, dtype=float)
    rows = np.stack([R[..., 1, :], R[..., 0, :], -R[..., 2, :]], axis=-2)  # T R
    return np.stack([rows[..., :, 0], -rows[..., :, 1], -rows[..., :, 2]], axis=-1)  # (T R) F


rotation_enu_flu_from_ned_frd = rotation_ned_frd_from_enu_flu


def wxyz_from_xyzw(q) -> np.ndarray:
    """Quaternions (..., 4) from scalar-last (x, y, z, w) to Hamilton scalar-first (w, x, y, z)."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[..., 3:4], q[..., 0:3]], axis=-1)


def xyzw_from_wxyz(q) -> np.ndarray:
    """Quaternions (..., 4) from Hamilton scalar-first (w, x, y, z) to scalar-last (x, y, z, w)."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1)


def quaternion_ned_frd_from_enu_flu(q_wxyz) -> np.ndarray:
    """Hamilton quaternions (..., 4) (w, x, y, z) of body→inertial from ENU/FLU to NED/FRD:
    q' = q_T ⊗ q ⊗ q_F with q_T = (0, 1/√2, 1/√2, 0) and q_F = (0, 1, 0, 0). Its own inverse up to
    the sign of q (the same rotation) and round-off."""
    q = np.asarray(q_wxyz, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    # p = q ⊗ (0, 1, 0, 0) = (−x, w, z, −y)
    a, b, c, d = -x, w, z, -y
    # q_T ⊗ p with q_T = s(0, 1, 1, 0)
    return np.stack([-(b + c), a + d, a - d, c - b], axis=-1) * _S


def quaternion_enu_flu_from_ned_frd(q_wxyz) -> np.ndarray:
    """The inverse of :func:`quaternion_ned_frd_from_enu_flu` (q = q_T ⊗ q' ⊗ q_F as well, since
    q_T⁻¹ = −q_T and q_F⁻¹ = −q_F)."""
    return quaternion_ned_frd_from_enu_flu(q_wxyz)
