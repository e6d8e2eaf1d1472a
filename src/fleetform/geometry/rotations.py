"""Rotation representations on SO(3): matrices, roll-pitch-yaw angles, quaternions, rotation vectors.

Pure numpy, batched over leading axes: every function accepts a single object (a ``(3,)`` vector, a
``(3, 3)`` matrix, a ``(4,)`` quaternion) or a stack of them (``(..., 3)``, ``(..., 3, 3)``,
``(..., 4)``) and returns the same leading shape. Conversions are named ``<target>_from_<source>``.

Conventions (see ``docs/conventions.md``):

* a rotation matrix ``R`` is *active* and maps body coordinates to inertial coordinates,
  ``v_I = R v_B`` (thesis Section 2.1.1, NED inertial frame);
* roll-pitch-yaw ``rpy = (φ, θ, ψ)`` with ``R = R_z(ψ) R_y(θ) R_x(φ)``, thesis (2.2a) with the
  elementary rotations of (2.2b) as corrected in docs/thesis-errata.md (Chapter 2, row (2.2b)); angles in rad;
* quaternions are Hamilton quaternions with the scalar first, ``q = (w, x, y, z)`` (thesis (2.33c),
  product (2.39)); ``v_I = q ⊗ [0; v_B] ⊗ q̄`` and ``q̇ = ½ q ⊗ [0; ω_B]`` (docs/thesis-errata.md, rows
  (2.48)-(2.49) and (2.52));
* a rotation vector ``w = θ n`` (unit axis ``n``, angle ``θ`` in rad) maps to ``R = exp(S(w))``.

The module has no imports from the rest of fleetform.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "angle_so3",
    "check_rotation",
    "check_unit_quaternion",
    "exp_so3",
    "hat",
    "log_so3",
    "matrix_from_quaternion",
    "matrix_from_rpy",
    "project_so3",
    "quaternion_conjugate",
    "quaternion_from_matrix",
    "quaternion_multiply",
    "quaternion_rate",
    "quaternion_rotate",
    "rot_x",
    "rot_y",
    "rot_z",
    "rpy_from_matrix",
    "vee",
]

#: Below this value of cos θ = hypot(R[2,1], R[2,2]) ``rpy_from_matrix`` treats R as gimbal locked.
GIMBAL_LOCK_TOL = 1e-12


# --------------------------------------------------------------------------------------------------
# input helpers
# --------------------------------------------------------------------------------------------------
def _vec(x, n: int, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim < 1 or a.shape[-1] != n:
        raise ValueError(f"{name}: expected shape (..., {n}), got {a.shape}")
    return a


def _mat(x, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim < 2 or a.shape[-2:] != (3, 3):
        raise ValueError(f"{name}: expected shape (..., 3, 3), got {a.shape}")
    return a


def _stack_matrix(r00, r01, r02, r10, r11, r12, r20, r21, r22) -> np.ndarray:
    """Assemble (..., 3, 3) from nine broadcastable (...) entries given row by row."""
    entries = np.broadcast_arrays(r00, r01, r02, r10, r11, r12, r20, r21, r22)
    return np.stack(entries, axis=-1).reshape(entries[0].shape + (3, 3))


# --------------------------------------------------------------------------------------------------
# so(3)
# --------------------------------------------------------------------------------------------------
def hat(v) -> np.ndarray:
    """Skew-symmetric matrix ``S(v)`` with ``S(v) b = v × b``, thesis (2.4) and (2.6).

    Parameters
    ----------
    v : array_like, shape (..., 3)
        Vector (any unit; typically an angular velocity in rad/s or a rotation vector in rad).

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``[[0, -v3, v2], [v3, 0, -v1], [-v2, v1, 0]]`` (2.4b), expressed in the frame of ``v``.
    """
    v = _vec(v, 3, "v")
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    o = np.zeros_like(x)
    return _stack_matrix(o, -z, y, z, o, -x, -y, x, o)


def vee(M) -> np.ndarray:
    """Inverse of :func:`hat`: the vector of the skew-symmetric part of ``M``.

    Returns ``½ [M21 − M12, M02 − M20, M10 − M01]``, so ``vee(hat(v)) == v`` and, for any
    matrix, ``vee(M) == vee((M − Mᵀ)/2)`` (thesis (2.4) read backwards).

    Parameters
    ----------
    M : array_like, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 3)
    """
    M = _mat(M, "M")
    return 0.5 * np.stack(
        [M[..., 2, 1] - M[..., 1, 2], M[..., 0, 2] - M[..., 2, 0], M[..., 1, 0] - M[..., 0, 1]], axis=-1
    )


# --------------------------------------------------------------------------------------------------
# elementary rotations and roll-pitch-yaw
# --------------------------------------------------------------------------------------------------
def rot_x(a) -> np.ndarray:
    """Active rotation by angle ``a`` (rad) about the x axis, ``R_x`` of corrected (2.2b).

    ``R_x(a) = [[1, 0, 0], [0, cos a, -sin a], [0, sin a, cos a]]``, det +1 (docs/thesis-errata.md, (2.2b):
    the printed R_x has its columns permuted).

    Parameters
    ----------
    a : array_like, shape (...)
        Angle in rad.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, i = np.zeros_like(a), np.ones_like(a)
    return _stack_matrix(i, o, o, o, c, -s, o, s, c)


def rot_y(a) -> np.ndarray:
    """Active rotation by angle ``a`` (rad) about the y axis, ``R_y`` of corrected (2.2b).

    ``R_y(a) = [[cos a, 0, sin a], [0, 1, 0], [-sin a, 0, cos a]]``, det +1 (docs/thesis-errata.md, (2.2b):
    the printed R_y has det −1).

    Parameters
    ----------
    a : array_like, shape (...)
        Angle in rad.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, i = np.zeros_like(a), np.ones_like(a)
    return _stack_matrix(c, o, s, o, i, o, -s, o, c)


def rot_z(a) -> np.ndarray:
    """Active rotation by angle ``a`` (rad) about the z axis, ``R_z`` of (2.2b).

    ``R_z(a) = [[cos a, -sin a, 0], [sin a, cos a, 0], [0, 0, 1]]`` (printed correctly in the thesis).

    Parameters
    ----------
    a : array_like, shape (...)
        Angle in rad.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, i = np.zeros_like(a), np.ones_like(a)
    return _stack_matrix(c, -s, o, s, c, o, o, o, i)


def matrix_from_rpy(rpy) -> np.ndarray:
    """Rotation matrix ``R = R_z(ψ) R_y(θ) R_x(φ)`` from roll-pitch-yaw, thesis (2.2a)-(2.2b) corrected.

    ``R`` maps body coordinates to inertial (NED) coordinates. Equals
    ``rot_z(ψ) @ rot_y(θ) @ rot_x(φ)`` and scipy's ``Rotation.from_euler("ZYX", [ψ, θ, φ])``.

    Parameters
    ----------
    rpy : array_like, shape (..., 3)
        ``(φ, θ, ψ)`` = (roll, pitch, yaw) in rad.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    rpy = _vec(rpy, 3, "rpy")
    cf, sf = np.cos(rpy[..., 0]), np.sin(rpy[..., 0])
    ct, st = np.cos(rpy[..., 1]), np.sin(rpy[..., 1])
    cp, sp = np.cos(rpy[..., 2]), np.sin(rpy[..., 2])
    return _stack_matrix(
        cp * ct,
        cp * st * sf - sp * cf,
        cp * st * cf + sp * sf,
        sp * ct,
        sp * st * sf + cp * cf,
        sp * st * cf - cp * sf,
        -st,
        ct * sf,
        ct * cf,
    )


def rpy_from_matrix(R) -> np.ndarray:
    """Roll-pitch-yaw ``(φ, θ, ψ)`` of ``R = R_z(ψ) R_y(θ) R_x(φ)``, inverse of :func:`matrix_from_rpy`.

    Ranges: ``φ, ψ ∈ [−π, π]``, ``θ ∈ [−π/2, π/2]`` (rad). Computed as
    ``θ = atan2(−R20, hypot(R21, R22))``, ``φ = atan2(R21, R22)`` and ``ψ`` from ``R R_x(φ)ᵀ =
    R_z(ψ) R_y(θ)``, i.e. ``ψ = atan2(sφ R02 − cφ R01, cφ R11 − sφ R12)``, so ``ψ`` is always
    consistent with the computed ``φ`` and the round trip is accurate even close to gimbal lock.

    Gimbal lock (``cos θ = hypot(R21, R22) < GIMBAL_LOCK_TOL = 1e-12``, i.e. ``θ = ±π/2``): only
    ``ψ − φ`` (θ = +π/2) or ``ψ + φ`` (θ = −π/2) is defined. The choice made here is ``φ = 0``: the
    whole rotation about the vertical goes into the yaw, ``ψ = atan2(−R01, R11)`` (the same choice
    as scipy for ``"ZYX"``, without a warning).

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrix, body → inertial (not checked; see :func:`check_rotation`).

    Returns
    -------
    ndarray, shape (..., 3)
        ``(φ, θ, ψ)`` in rad.
    """
    R = _mat(R, "R")
    ct = np.hypot(R[..., 2, 1], R[..., 2, 2])
    theta = np.arctan2(-R[..., 2, 0], ct)
    locked = ct < GIMBAL_LOCK_TOL
    phi = np.where(locked, 0.0, np.arctan2(R[..., 2, 1], R[..., 2, 2]))
    cf, sf = np.cos(phi), np.sin(phi)
    psi = np.arctan2(sf * R[..., 0, 2] - cf * R[..., 0, 1], cf * R[..., 1, 1] - sf * R[..., 1, 2])
    return np.stack([phi, theta, psi], axis=-1)


# --------------------------------------------------------------------------------------------------
# quaternions (Hamilton, scalar first)
# --------------------------------------------------------------------------------------------------
def quaternion_multiply(p, q) -> np.ndarray:
    """Hamilton product ``p ⊗ q``, thesis (2.39)-(2.40).

    ``p ⊗ q = (p_w q_w − p̃·q̃, p_w q̃ + q_w p̃ + p̃ × q̃)``.

    Parameters
    ----------
    p, q : array_like, shape (..., 4)
        Quaternions ``(w, x, y, z)``; leading axes broadcast.

    Returns
    -------
    ndarray, shape (..., 4)
    """
    p = _vec(p, 4, "p")
    q = _vec(q, 4, "q")
    pw, px, py, pz = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def quaternion_conjugate(q) -> np.ndarray:
    """Conjugate ``q̄ = (w, −x, −y, −z)``, thesis (2.37).

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    ndarray, shape (..., 4)
    """
    q = _vec(q, 4, "q")
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quaternion_rotate(q, v) -> np.ndarray:
    """Vector part of ``q ⊗ [0; v] ⊗ q̄``: body → inertial, docs/thesis-errata.md row (2.48)-(2.49).

    For a unit quaternion this equals ``matrix_from_quaternion(q) @ v``, i.e. ``v_I = R v_B``.
    It is the literal sandwich product: for a non-unit ``q`` the result is scaled by ``‖q‖²``.
    Evaluated as ``(w² − q̃·q̃) v + 2 (q̃·v) q̃ + 2 w q̃ × v`` (thesis (2.50) applied to ``v``).

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternion ``(w, x, y, z)`` of the body attitude.
    v : array_like, shape (..., 3)
        Vector in body coordinates; leading axes broadcast with ``q``.

    Returns
    -------
    ndarray, shape (..., 3)
        The vector in inertial coordinates.
    """
    q = _vec(q, 4, "q")
    v = _vec(v, 3, "v")
    w = q[..., :1]
    u = q[..., 1:]
    uu = np.sum(u * u, axis=-1, keepdims=True)
    uv = np.sum(u * v, axis=-1, keepdims=True)
    return (w * w - uu) * v + 2.0 * uv * u + 2.0 * w * np.cross(u, v)


def quaternion_rate(q, omega_body) -> np.ndarray:
    """Quaternion kinematics ``q̇ = ½ q ⊗ [0; ω_B]``, docs/thesis-errata.md row (2.48)-(2.49).

    The quaternion counterpart of ``Ṙ = R S(ω)`` (thesis (2.5), (4.1c)) with ``ω`` in body axes.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Attitude quaternion ``(w, x, y, z)``, body → inertial.
    omega_body : array_like, shape (..., 3)
        Angular velocity in body coordinates, rad/s; leading axes broadcast with ``q``.

    Returns
    -------
    ndarray, shape (..., 4)
        ``q̇`` in 1/s.
    """
    omega_body = _vec(omega_body, 3, "omega_body")
    zero = np.zeros(omega_body.shape[:-1] + (1,))
    return 0.5 * quaternion_multiply(q, np.concatenate([zero, omega_body], axis=-1))


def matrix_from_quaternion(q) -> np.ndarray:
    """Rotation matrix ``R_q(q)`` (body → inertial), thesis (2.50)-(2.52) with the 1/‖q‖² prefactor.

    ``R_q = (1/‖q‖²) [[w²+x²−y²−z², 2(xy−wz), 2(xz+wy)], [2(xy+wz), w²−x²+y²−z², 2(yz−wx)],
    [2(xz−wy), 2(yz+wx), w²−x²−y²+z²]]`` (docs/thesis-errata.md row (2.52): the print has 1/‖q‖). Any non-zero
    ``q`` gives a rotation; ``q`` and ``−q`` give the same one.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternion ``(w, x, y, z)``, not necessarily of unit norm.

    Returns
    -------
    ndarray, shape (..., 3, 3)

    Raises
    ------
    ValueError
        If some ``q`` is zero or not finite.
    """
    q = _vec(q, 4, "q")
    n2 = np.sum(q * q, axis=-1)
    if not np.all(np.isfinite(n2) & (n2 > 0.0)):
        raise ValueError("q: matrix_from_quaternion needs non-zero finite quaternions")
    s = 2.0 / n2
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return _stack_matrix(
        1.0 - s * (y * y + z * z),
        s * (x * y - z * w),
        s * (x * z + y * w),
        s * (x * y + z * w),
        1.0 - s * (x * x + z * z),
        s * (y * z - x * w),
        s * (x * z - y * w),
        s * (y * z + x * w),
        1.0 - s * (x * x + y * y),
    )


def quaternion_from_matrix(R) -> np.ndarray:
    """Unit quaternion of a rotation matrix by Shepperd's method (inverse of (2.52)).

    Of the four equivalent formulas (dividing by 4w, 4x, 4y or 4z) the one with the largest divisor
    is used, picked from ``[1 + tr R, 1 + 2R00 − tr R, 1 + 2R11 − tr R, 1 + 2R22 − tr R] = 4 q_k²``,
    so no branch divides by a small number; near angle π it uses the symmetric part of ``R``. The
    result is normalised and has ``w ≥ 0``; when ``w == 0`` (angle exactly π) the first non-zero
    of ``(x, y, z)`` is made positive.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrix, body → inertial (not checked; see :func:`check_rotation`).

    Returns
    -------
    ndarray, shape (..., 4)
        ``(w, x, y, z)`` with ``‖q‖ = 1``, ``matrix_from_quaternion(q) == R``.
    """
    R = _mat(R, "R")
    r00, r01, r02 = R[..., 0, 0], R[..., 0, 1], R[..., 0, 2]
    r10, r11, r12 = R[..., 1, 0], R[..., 1, 1], R[..., 1, 2]
    r20, r21, r22 = R[..., 2, 0], R[..., 2, 1], R[..., 2, 2]
    tr = r00 + r11 + r22
    # rows k: 4 q_k * (w, x, y, z)
    K = np.stack(
        [
            np.stack([1.0 + tr, r21 - r12, r02 - r20, r10 - r01], axis=-1),
            np.stack([r21 - r12, 1.0 + 2.0 * r00 - tr, r01 + r10, r02 + r20], axis=-1),
            np.stack([r02 - r20, r01 + r10, 1.0 + 2.0 * r11 - tr, r12 + r21], axis=-1),
            np.stack([r10 - r01, r02 + r20, r12 + r21, 1.0 + 2.0 * r22 - tr], axis=-1),
        ],
        axis=-2,
    )
    diag = np.diagonal(K, axis1=-2, axis2=-1)
    k = np.argmax(diag, axis=-1)
    row = np.take_along_axis(K, k[..., None, None], axis=-2)[..., 0, :]
    q = row / np.linalg.norm(row, axis=-1, keepdims=True)
    # canonical sign: w > 0, or at w == 0 the first non-zero vector component > 0
    first = np.take_along_axis(q, np.argmax(q != 0.0, axis=-1)[..., None], axis=-1)
    sign = np.where(q[..., :1] != 0.0, np.sign(q[..., :1]), np.sign(first))
    return q * sign


# --------------------------------------------------------------------------------------------------
# exponential and logarithm
# --------------------------------------------------------------------------------------------------
def exp_so3(w) -> np.ndarray:
    """Rotation matrix ``exp(S(w))`` of a rotation vector, Rodrigues' formula (cf. thesis (4.25)).

    ``R = I + A S(w) + B S(w)²`` with ``θ = ‖w‖``, ``A = sin θ / θ`` and ``B = (1 − cos θ)/θ² =
    ½ (sin(θ/2)/(θ/2))²``; both are evaluated with ``np.sinc``, which is exact at θ = 0 and has no
    cancellation for tiny θ. Accurate for all angles, including θ near π and beyond.

    Parameters
    ----------
    w : array_like, shape (..., 3)
        Rotation vector ``θ n`` (unit axis ``n``, angle ``θ`` in rad).

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    w = _vec(w, 3, "w")
    theta = np.linalg.norm(w, axis=-1)
    A = np.sinc(theta / np.pi)
    B = 0.5 * np.sinc(theta / (2.0 * np.pi)) ** 2
    S = hat(w)
    return np.eye(3) + A[..., None, None] * S + B[..., None, None] * (S @ S)


def log_so3(R) -> np.ndarray:
    """Rotation vector ``w`` with ``exp(S(w)) = R`` and ``‖w‖ ∈ [0, π]`` (principal logarithm).

    Computed through the Shepperd quaternion ``q = (c, s n)`` with ``c ≥ 0`` (see
    :func:`quaternion_from_matrix`): ``w = 2 atan2(‖q̃‖, c) q̃ / ‖q̃‖`` (``2 q̃ / c`` when ``q̃ = 0``).
    Near angle 0 the vector comes from the antisymmetric part of ``R``, near π from its symmetric
    part, so both ends are accurate to round-off. At exactly π, ``±w`` are both logarithms; the sign
    follows the quaternion canonical sign.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrix (not checked; see :func:`check_rotation`).

    Returns
    -------
    ndarray, shape (..., 3)
        Rotation vector in rad.
    """
    q = quaternion_from_matrix(R)
    c = q[..., 0]
    u = q[..., 1:]
    n = np.linalg.norm(u, axis=-1)
    safe_n = np.where(n > 0.0, n, 1.0)
    factor = np.where(n > 0.0, 2.0 * np.arctan2(n, c) / safe_n, 2.0 / np.where(n > 0.0, 1.0, c))
    return factor[..., None] * u


def angle_so3(R) -> np.ndarray:
    """Rotation angle ``θ ∈ [0, π]`` of ``R`` (the geodesic distance of ``R`` to ``I``).

    ``θ = atan2(‖vee(R − Rᵀ)‖ / 2, (tr R − 1)/2)``: sine and cosine together, so the angle is
    accurate near 0 and near π, unlike ``arccos((tr R − 1)/2)`` (the trace-based angle of thesis
    Section 2.1.1, Definition 2.1.1 (2.19) and the text after (2.32)).

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (...)
        Angle in rad.
    """
    R = _mat(R, "R")
    s = 0.5 * np.linalg.norm(vee(R - np.swapaxes(R, -1, -2)), axis=-1)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    return np.arctan2(s, c)


def project_so3(M) -> np.ndarray:
    """Nearest rotation matrix to ``M`` in the Frobenius norm (orthogonal Procrustes).

    With the SVD ``M = U Σ Vᵀ``: ``R = U diag(1, 1, det(U Vᵀ)) Vᵀ``; the det correction makes the
    result proper (det +1) also when ``det M < 0``. Use it to re-orthonormalise an integrated
    attitude.

    Parameters
    ----------
    M : array_like, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    M = _mat(M, "M")
    U, _, Vt = np.linalg.svd(M)
    d = np.sign(np.linalg.det(U @ Vt))
    d = np.where(d == 0.0, 1.0, d)
    U = U.copy()
    U[..., :, 2] *= d[..., None]
    return U @ Vt


# --------------------------------------------------------------------------------------------------
# validators
# --------------------------------------------------------------------------------------------------
def _as_float(x, name: str) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: not a real array ({exc})") from None
    return a


def _where(idx: tuple[int, ...]) -> str:
    return "" if not idx else "[" + ", ".join(str(i) for i in idx) + "]"


def check_rotation(R, name: str = "R", atol: float = 1e-9) -> np.ndarray:
    """Validate rotation matrices: shape (..., 3, 3), finite, ``‖RᵀR − I‖ ≤ atol``, ``|det R − 1| ≤ atol``.

    ``‖·‖`` is the Frobenius norm. The worst offending entry of a stack is reported, e.g.
    ``R[2]: not a rotation matrix, det=-1.0, ‖RᵀR−I‖=0``.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
    name : str
        Field name used in the error message.
    atol : float
        Absolute tolerance (dimensionless).

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``R`` as a float array.

    Raises
    ------
    ValueError
        Naming ``name``, the index in the stack and the offending value.
    """
    a = _as_float(R, name)
    if a.ndim < 2 or a.shape[-2:] != (3, 3):
        raise ValueError(f"{name}: expected shape (..., 3, 3), got {a.shape}")
    finite = np.all(np.isfinite(a), axis=(-2, -1))
    if not np.all(finite):
        idx = tuple(int(i) for i in np.argwhere(~finite)[0])
        bad = a[idx] if idx else a
        raise ValueError(f"{name}{_where(idx)}: not finite (NaN or Inf): {bad.tolist()}")
    err = np.linalg.norm(np.swapaxes(a, -1, -2) @ a - np.eye(3), axis=(-2, -1))
    det = np.linalg.det(a)
    score = np.maximum(err, np.abs(det - 1.0))
    if np.any(score > atol):
        idx = tuple(int(i) for i in np.unravel_index(np.argmax(score), score.shape))
        raise ValueError(
            f"{name}{_where(idx)}: not a rotation matrix, det={round(float(det[idx]), 12)!r}, "
            f"‖RᵀR−I‖={float(err[idx]):.3g} (atol={atol:g})"
        )
    return a


def check_unit_quaternion(q, name: str = "q", atol: float = 1e-9) -> np.ndarray:
    """Validate unit quaternions: shape (..., 4), finite, ``|‖q‖ − 1| ≤ atol``.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternion ``(w, x, y, z)``.
    name : str
        Field name used in the error message.
    atol : float
        Absolute tolerance on the norm (dimensionless).

    Returns
    -------
    ndarray, shape (..., 4)
        ``q`` as a float array.

    Raises
    ------
    ValueError
        Naming ``name``, the index in the stack and the offending value.
    """
    a = _as_float(q, name)
    if a.ndim < 1 or a.shape[-1] != 4:
        raise ValueError(f"{name}: expected shape (..., 4), got {a.shape}")
    finite = np.all(np.isfinite(a), axis=-1)
    if not np.all(finite):
        idx = tuple(int(i) for i in np.argwhere(~finite)[0])
        raise ValueError(f"{name}{_where(idx)}: not finite (NaN or Inf): {a[idx].tolist()}")
    norm = np.linalg.norm(a, axis=-1)
    dev = np.abs(norm - 1.0)
    if np.any(dev > atol):
        idx = tuple(int(i) for i in np.unravel_index(np.argmax(dev), dev.shape))
        raise ValueError(
            f"{name}{_where(idx)}: not a unit quaternion, ‖q‖={round(float(norm[idx]), 12)!r}, "
            f"q={a[idx].tolist()} (atol={atol:g})"
        )
    return a
