"""Unit and property tests for fleetform.geometry.rotations.

Reference implementation: scipy.spatial.transform.Rotation (scalar-last quaternions; its conventions
are checked below against independent formulas rather than assumed).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import polar
from scipy.spatial.transform import Rotation

from fleetform.geometry.rotations import (
    angle_so3,
    check_rotation,
    check_unit_quaternion,
    exp_so3,
    hat,
    log_so3,
    matrix_from_quaternion,
    matrix_from_rpy,
    project_so3,
    quaternion_conjugate,
    quaternion_from_matrix,
    quaternion_multiply,
    quaternion_rate,
    quaternion_rotate,
    rot_x,
    rot_y,
    rot_z,
    rpy_from_matrix,
    vee,
)

SEED = 20240611
TOL = 1e-12


@pytest.fixture
def rng():
    return np.random.default_rng(SEED)


def random_quaternions(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def random_rotations(rng, n):
    return matrix_from_quaternion(random_quaternions(rng, n))


def to_scipy_quat(q):
    """(w, x, y, z) -> scipy's (x, y, z, w)."""
    return np.asarray(q)[..., [1, 2, 3, 0]]


def from_scipy_quat(q):
    """scipy's (x, y, z, w) -> (w, x, y, z)."""
    return np.asarray(q)[..., [3, 0, 1, 2]]


def same_quaternion(p, q, atol=TOL):
    """p == ±q (double cover)."""
    p, q = np.asarray(p), np.asarray(q)
    s = np.sign(np.sum(p * q, axis=-1, keepdims=True))
    return np.allclose(p, s * q, atol=atol)


def is_rotation(R, atol=1e-12):
    R = np.asarray(R)
    err = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max()
    return err < atol and np.allclose(np.linalg.det(R), 1.0, atol=atol)


# ------------------------------------------------------------------------------------------------
# hat / vee (2.3)-(2.6)
# ------------------------------------------------------------------------------------------------
def test_hat_is_cross_product_and_vee_inverts_it(rng):
    a = rng.normal(size=(7, 3))
    b = rng.normal(size=(7, 3))
    S = hat(a)
    assert S.shape == (7, 3, 3)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", S, b), np.cross(a, b), atol=TOL)
    np.testing.assert_allclose(np.swapaxes(S, -1, -2), -S, atol=0)  # (2.13)
    np.testing.assert_allclose(vee(S), a, atol=0)
    # vee keeps only the skew part
    M = rng.normal(size=(3, 3))
    np.testing.assert_allclose(vee(M), vee(0.5 * (M - M.T)), atol=TOL)


def test_hat_matches_thesis_generators():
    Gx = np.array([[0, 0, 0], [0, 0, -1], [0, 1, 0]], float)
    Gy = np.array([[0, 0, 1], [0, 0, 0], [-1, 0, 0]], float)
    Gz = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 0]], float)
    np.testing.assert_array_equal(hat(np.eye(3)), np.stack([Gx, Gy, Gz]))  # (2.3)-(2.4)


def test_hat_rotation_identity(rng):
    """S(Ra) = R S(a) Rᵀ, thesis (2.12)."""
    R = random_rotations(rng, 5)
    a = rng.normal(size=(5, 3))
    lhs = hat(np.einsum("nij,nj->ni", R, a))
    rhs = R @ hat(a) @ np.swapaxes(R, -1, -2)
    np.testing.assert_allclose(lhs, rhs, atol=TOL)


# ------------------------------------------------------------------------------------------------
# elementary rotations and (2.2b)
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("fn", "axis"), [(rot_x, "x"), (rot_y, "y"), (rot_z, "z")])
def test_elementary_rotations_match_scipy(rng, fn, axis):
    a = rng.uniform(-np.pi, np.pi, size=9)
    R = fn(a)
    assert R.shape == (9, 3, 3)
    np.testing.assert_allclose(R, Rotation.from_euler(axis, a[:, None]).as_matrix(), atol=TOL)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=TOL)
    assert fn(0.3).shape == (3, 3)
    # active rotation about its own axis: the axis is fixed, and R(a) = exp(a S(e_axis))
    e = np.eye(3)["xyz".index(axis)]
    np.testing.assert_allclose(R @ e, np.broadcast_to(e, (9, 3)), atol=TOL)
    np.testing.assert_allclose(R, exp_so3(a[:, None] * e), atol=TOL)


def test_corrected_Ry_has_det_plus_one():
    theta = np.linspace(-np.pi, np.pi, 13)
    c, s = np.cos(theta), np.sin(theta)
    expected = np.zeros((13, 3, 3))
    expected[:, 0, 0], expected[:, 0, 2] = c, s
    expected[:, 1, 1] = 1.0
    expected[:, 2, 0], expected[:, 2, 2] = -s, c
    np.testing.assert_allclose(rot_y(theta), expected, atol=0)  # docs/thesis-errata.md (2.2b)
    np.testing.assert_allclose(np.linalg.det(rot_y(theta)), 1.0, atol=TOL)
    check_rotation(rot_y(theta))


def test_printed_2_2b_matrices_are_wrong():
    """Negative control: the R_y and R_x exactly as printed in thesis (2.2b)."""
    theta, phi = 0.4, 0.7
    c, s = np.cos(theta), np.sin(theta)
    Ry_printed = np.array([[c, 0.0, -s], [s, 0.0, c], [0.0, 1.0, 0.0]])
    assert np.linalg.det(Ry_printed) == pytest.approx(-1.0, abs=TOL)
    with pytest.raises(ValueError, match=r"Ry_printed: not a rotation matrix, det=-1\.0"):
        check_rotation(Ry_printed, name="Ry_printed")

    cf, sf = np.cos(phi), np.sin(phi)
    Rx_printed = np.array([[0.0, cf, -sf], [0.0, sf, cf], [1.0, 0.0, 0.0]])
    # orthogonal with det +1, but columns permuted: it does not fix e1 and is not I at phi = 0
    assert np.linalg.det(Rx_printed) == pytest.approx(1.0, abs=TOL)
    assert not np.allclose(Rx_printed @ np.array([1.0, 0.0, 0.0]), [1.0, 0.0, 0.0])
    assert not np.allclose(Rx_printed, rot_x(phi))


# ------------------------------------------------------------------------------------------------
# roll-pitch-yaw (2.2a)
# ------------------------------------------------------------------------------------------------
def test_matrix_from_rpy_is_Rz_Ry_Rx_and_matches_scipy_ZYX(rng):
    rpy = rng.uniform(-np.pi, np.pi, size=(20, 3))
    rpy[:, 1] /= 2.0
    R = matrix_from_rpy(rpy)
    composed = rot_z(rpy[:, 2]) @ rot_y(rpy[:, 1]) @ rot_x(rpy[:, 0])
    np.testing.assert_allclose(R, composed, atol=TOL)
    # scipy: intrinsic "ZYX" with angles [yaw, pitch, roll] is R_z R_y R_x ...
    np.testing.assert_allclose(R, Rotation.from_euler("ZYX", rpy[:, ::-1]).as_matrix(), atol=TOL)
    # ... and so is extrinsic "xyz" with [roll, pitch, yaw]; the extrinsic "zyx" is the reverse order
    np.testing.assert_allclose(R, Rotation.from_euler("xyz", rpy).as_matrix(), atol=TOL)
    assert not np.allclose(R, Rotation.from_euler("zyx", rpy[:, ::-1]).as_matrix(), atol=1e-3)
    assert is_rotation(R)


def test_rpy_from_matrix_matches_scipy_and_round_trips(rng):
    R = random_rotations(rng, 50)
    rpy = rpy_from_matrix(R)
    assert rpy.shape == (50, 3)
    assert np.all(np.abs(rpy[:, 1]) <= np.pi / 2)
    np.testing.assert_allclose(rpy, Rotation.from_matrix(R).as_euler("ZYX")[:, ::-1], atol=1e-10)
    np.testing.assert_allclose(matrix_from_rpy(rpy), R, atol=TOL)  # matrix -> rpy -> matrix
    np.testing.assert_allclose(rpy_from_matrix(matrix_from_rpy(rpy)), rpy, atol=1e-10)


@pytest.mark.parametrize("delta", [1e-3, 1e-7, 1e-10, 1e-13, 0.0])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_rpy_round_trip_near_gimbal_lock(rng, delta, sign):
    rpy = rng.uniform(-np.pi, np.pi, size=(10, 3))
    rpy[:, 1] = sign * (np.pi / 2 - delta)
    R = matrix_from_rpy(rpy)
    back = rpy_from_matrix(R)
    np.testing.assert_allclose(matrix_from_rpy(back), R, atol=1e-12)
    np.testing.assert_allclose(back[:, 1], rpy[:, 1], atol=1e-6)


def test_gimbal_lock_choice_is_zero_roll():
    """At θ = ±π/2 only ψ∓φ is defined; the documented choice is φ = 0 (as scipy)."""
    for theta, combined in [(np.pi / 2, 0.2 - 0.5), (-np.pi / 2, 0.2 + 0.5)]:
        R = matrix_from_rpy([0.5, theta, 0.2])
        phi, th, psi = rpy_from_matrix(R)
        assert phi == 0.0
        assert th == pytest.approx(theta, abs=1e-12)
        assert psi == pytest.approx(combined, abs=1e-12)
        np.testing.assert_allclose(matrix_from_rpy([phi, th, psi]), R, atol=TOL)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ref = Rotation.from_matrix(R).as_euler("ZYX")[::-1]
        np.testing.assert_allclose([phi, th, psi], ref, atol=1e-9)
    # identical inputs give identical outputs (deterministic), also for exactly built matrices
    R = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    np.testing.assert_array_equal(rpy_from_matrix(R), [0.0, np.pi / 2, 0.0])


# ------------------------------------------------------------------------------------------------
# quaternions (2.37)-(2.52)
# ------------------------------------------------------------------------------------------------
def test_matrix_from_quaternion_matches_scipy(rng):
    q = random_quaternions(rng, 40)
    R = matrix_from_quaternion(q)
    assert R.shape == (40, 3, 3)
    np.testing.assert_allclose(R, Rotation.from_quat(to_scipy_quat(q)).as_matrix(), atol=TOL)
    assert is_rotation(R)
    np.testing.assert_allclose(matrix_from_quaternion(-q), R, atol=TOL)  # double cover


def test_matrix_from_quaternion_non_unit_uses_inverse_norm_squared(rng):
    q = random_quaternions(rng, 10)
    scale = rng.uniform(0.1, 10.0, size=(10, 1))
    R = matrix_from_quaternion(scale * q)
    np.testing.assert_allclose(R, matrix_from_quaternion(q), atol=TOL)
    assert is_rotation(R)
    # negative control: the printed prefactor 1/‖q‖ of (2.52) does not give a rotation
    p = 2.0 * q[0]
    n = np.linalg.norm(p)
    printed = (n**2 * matrix_from_quaternion(p)) / n  # (‖q‖² R) / ‖q‖ as printed
    assert not is_rotation(printed, atol=1e-3)
    with pytest.raises(ValueError, match="q"):
        matrix_from_quaternion([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="q"):
        matrix_from_quaternion([np.nan, 0.0, 0.0, 1.0])


def test_matrix_from_quaternion_matches_thesis_2_50(rng):
    """(2.50): R = (w² − q̃ᵀq̃) I + 2 q̃ q̃ᵀ + 2 w S(q̃) for unit q."""
    for q in random_quaternions(rng, 5):
        w, u = q[0], q[1:]
        R = (w * w - u @ u) * np.eye(3) + 2.0 * np.outer(u, u) + 2.0 * w * hat(u)
        np.testing.assert_allclose(matrix_from_quaternion(q), R, atol=TOL)


def test_quaternion_from_matrix_matches_scipy_and_round_trips(rng):
    R = random_rotations(rng, 60)
    q = quaternion_from_matrix(R)
    assert q.shape == (60, 4)
    assert np.all(q[:, 0] >= 0.0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=TOL)
    assert same_quaternion(q, from_scipy_quat(Rotation.from_matrix(R).as_quat()), atol=1e-12)
    np.testing.assert_allclose(matrix_from_quaternion(q), R, atol=TOL)  # matrix -> quat -> matrix
    q0 = random_quaternions(rng, 60)
    assert same_quaternion(quaternion_from_matrix(matrix_from_quaternion(q0)), q0)


@pytest.mark.parametrize("angle", [np.pi, np.pi - 1e-9, np.pi - 1e-5, 1e-9, 0.0])
def test_quaternion_from_matrix_all_branches(rng, angle):
    axes = np.vstack([np.eye(3), rng.normal(size=(5, 3))])
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    R = exp_so3(angle * axes)
    q = quaternion_from_matrix(R)
    expected = np.concatenate([np.full((8, 1), np.cos(angle / 2)), np.sin(angle / 2) * axes], axis=-1)
    assert same_quaternion(q, expected, atol=1e-12)
    np.testing.assert_allclose(matrix_from_quaternion(q), R, atol=TOL)
    assert np.all(q[:, 0] >= 0.0)


def test_quaternion_from_matrix_canonical_sign_at_pi():
    for k in range(3):
        d = -np.ones(3)
        d[k] = 1.0
        q = quaternion_from_matrix(np.diag(d))
        expected = np.zeros(4)
        expected[k + 1] = 1.0
        np.testing.assert_array_equal(q, expected)


def test_quaternion_multiply_is_hamilton(rng):
    one, i, j, k = np.eye(4)
    np.testing.assert_array_equal(quaternion_multiply(i, j), k)  # (2.36)
    np.testing.assert_array_equal(quaternion_multiply(j, i), -k)
    np.testing.assert_array_equal(quaternion_multiply(j, k), i)
    np.testing.assert_array_equal(quaternion_multiply(k, i), j)
    np.testing.assert_array_equal(quaternion_multiply(quaternion_multiply(i, j), k), -one)  # ijk = -1
    p = random_quaternions(rng, 30)
    q = random_quaternions(rng, 30)
    pq = quaternion_multiply(p, q)
    # composition: R(p ⊗ q) = R(p) R(q), and agrees with scipy's composition
    np.testing.assert_allclose(
        matrix_from_quaternion(pq), matrix_from_quaternion(p) @ matrix_from_quaternion(q), atol=TOL
    )
    ref = Rotation.from_quat(to_scipy_quat(p)) * Rotation.from_quat(to_scipy_quat(q))
    assert same_quaternion(pq, from_scipy_quat(ref.as_quat()))
    # (2.40) form
    expected = np.concatenate(
        [
            p[:, :1] * q[:, :1] - np.sum(p[:, 1:] * q[:, 1:], axis=-1, keepdims=True),
            p[:, :1] * q[:, 1:] + q[:, :1] * p[:, 1:] + np.cross(p[:, 1:], q[:, 1:]),
        ],
        axis=-1,
    )
    np.testing.assert_allclose(pq, expected, atol=TOL)
    # broadcasting a single quaternion against a stack
    assert quaternion_multiply(p[0], q).shape == (30, 4)


def test_quaternion_conjugate(rng):
    q = rng.normal(size=(8, 4))
    qc = quaternion_conjugate(q)
    np.testing.assert_array_equal(qc[:, 0], q[:, 0])
    np.testing.assert_array_equal(qc[:, 1:], -q[:, 1:])
    prod = quaternion_multiply(q, qc)
    np.testing.assert_allclose(prod[:, 0], np.sum(q * q, axis=-1), atol=TOL)  # (2.38)
    np.testing.assert_allclose(prod[:, 1:], 0.0, atol=TOL)
    np.testing.assert_allclose(
        matrix_from_quaternion(qc), np.swapaxes(matrix_from_quaternion(q), -1, -2), atol=TOL
    )


def test_quaternion_rotate_equals_R_v(rng):
    q = random_quaternions(rng, 25)
    v = rng.normal(size=(25, 3))
    R = matrix_from_quaternion(q)
    vI = quaternion_rotate(q, v)
    np.testing.assert_allclose(vI, np.einsum("nij,nj->ni", R, v), atol=TOL)
    np.testing.assert_allclose(vI, Rotation.from_quat(to_scipy_quat(q)).apply(v), atol=TOL)
    # it is the sandwich q ⊗ [0; v] ⊗ q̄ (body -> inertial), not q̄ ⊗ [0; v] ⊗ q as printed in (2.48a)
    v0 = np.concatenate([np.zeros((25, 1)), v], axis=-1)
    sandwich = quaternion_multiply(quaternion_multiply(q, v0), quaternion_conjugate(q))
    np.testing.assert_allclose(sandwich[:, 0], 0.0, atol=TOL)
    np.testing.assert_allclose(sandwich[:, 1:], vI, atol=TOL)
    printed = quaternion_multiply(quaternion_multiply(quaternion_conjugate(q), v0), q)
    np.testing.assert_allclose(printed[:, 1:], np.einsum("nji,nj->ni", R, v), atol=TOL)  # = Rᵀ v
    # broadcasting: one vector, many attitudes
    assert quaternion_rotate(q, v[0]).shape == (25, 3)


def test_quaternion_rate_matches_finite_difference(rng):
    """q(t ± h) from R(t ± h) = R(t) exp(±h S(ω)); central difference vs ½ q ⊗ [0; ω]."""
    q = random_quaternions(rng, 10)
    omega = rng.normal(scale=2.0, size=(10, 3))
    h = 1e-5
    R = matrix_from_quaternion(q)

    def q_at(dt):
        qq = quaternion_from_matrix(R @ exp_so3(dt * omega))
        return qq * np.sign(np.sum(qq * q, axis=-1, keepdims=True))  # stay on the branch of q

    fd = (q_at(h) - q_at(-h)) / (2.0 * h)
    qdot = quaternion_rate(q, omega)
    assert qdot.shape == (10, 4)
    np.testing.assert_allclose(qdot, fd, atol=1e-8)
    # consistency with Ṙ = R S(ω) (2.5): d/dt R(q) along q̇
    eps = 1e-6
    dR = (matrix_from_quaternion(q + eps * qdot) - matrix_from_quaternion(q - eps * qdot)) / (2 * eps)
    np.testing.assert_allclose(dR, R @ hat(omega), atol=1e-8)
    # the unit norm is preserved: q · q̇ = 0
    np.testing.assert_allclose(np.sum(q * qdot, axis=-1), 0.0, atol=TOL)


# ------------------------------------------------------------------------------------------------
# exp / log / angle / projection
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("scale", [0.0, 1e-14, 1e-8, 1e-4, 1.0, np.pi - 1e-9, np.pi, 5.0])
def test_exp_so3_matches_scipy(rng, scale):
    axes = rng.normal(size=(12, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    w = scale * axes
    R = exp_so3(w)
    assert R.shape == (12, 3, 3)
    np.testing.assert_allclose(R, Rotation.from_rotvec(w).as_matrix(), atol=TOL)
    assert is_rotation(R)


def test_exp_so3_small_angle_first_order():
    w = np.array([1e-10, -2e-10, 3e-10])
    R = exp_so3(w)
    S = hat(w)
    off = ~np.eye(3, dtype=bool)
    # off-diagonal: S + ½S² to relative round-off (no cancellation); the O(θ²) diagonal is below eps
    np.testing.assert_allclose(R[off], (S + 0.5 * S @ S)[off], atol=1e-30, rtol=1e-14)
    np.testing.assert_allclose(np.diag(R), 1.0, atol=1e-18)


def test_log_so3_matches_scipy_and_exp_log(rng):
    R = random_rotations(rng, 60)
    w = log_so3(R)
    assert w.shape == (60, 3)
    assert np.all(np.linalg.norm(w, axis=-1) <= np.pi + 1e-15)
    np.testing.assert_allclose(w, Rotation.from_matrix(R).as_rotvec(), atol=1e-12)
    np.testing.assert_allclose(exp_so3(w), R, atol=TOL)  # exp ∘ log = id


@pytest.mark.parametrize("angle", [1e-15, 1e-12, 1e-8, 1e-6])
def test_log_so3_near_zero_is_relatively_accurate(rng, angle):
    axes = rng.normal(size=(10, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    w = angle * axes
    np.testing.assert_allclose(log_so3(exp_so3(w)), w, rtol=1e-9, atol=0)
    np.testing.assert_array_equal(log_so3(np.eye(3)), np.zeros(3))


@pytest.mark.parametrize("delta", [1e-4, 1e-7, 1e-10, 1e-13])
def test_log_so3_near_pi(rng, delta):
    axes = rng.normal(size=(10, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    w = (np.pi - delta) * axes
    R = exp_so3(w)
    w_back = log_so3(R)
    np.testing.assert_allclose(w_back, w, atol=1e-9)
    np.testing.assert_allclose(exp_so3(w_back), R, atol=TOL)
    np.testing.assert_allclose(np.linalg.norm(w_back, axis=-1), np.pi - delta, atol=1e-12)


def test_log_so3_at_pi(rng):
    axes = np.vstack([np.eye(3), rng.normal(size=(6, 3))])
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    R = exp_so3(np.pi * axes)
    w = log_so3(R)
    np.testing.assert_allclose(np.linalg.norm(w, axis=-1), np.pi, atol=1e-12)
    np.testing.assert_allclose(np.abs(np.sum(w * axes, axis=-1)), np.pi, atol=1e-12)  # ±axis
    np.testing.assert_allclose(exp_so3(w), R, atol=TOL)
    # exact half turns about the coordinate axes
    np.testing.assert_allclose(log_so3(np.diag([1.0, -1.0, -1.0])), [np.pi, 0.0, 0.0], atol=0)


def test_angle_so3(rng):
    R = random_rotations(rng, 40)
    theta = angle_so3(R)
    assert theta.shape == (40,)
    np.testing.assert_allclose(theta, Rotation.from_matrix(R).magnitude(), atol=1e-12)
    np.testing.assert_allclose(theta, np.linalg.norm(log_so3(R), axis=-1), atol=1e-12)
    assert angle_so3(np.eye(3)) == 0.0
    assert angle_so3(np.diag([-1.0, -1.0, 1.0])) == pytest.approx(np.pi, abs=0)


@pytest.mark.parametrize("angle", [1e-10, 1e-6, np.pi - 1e-6, np.pi - 1e-10])
def test_angle_so3_accurate_at_both_ends(angle):
    n = np.array([2.0, -1.0, 0.5])
    R = exp_so3(angle * n / np.linalg.norm(n))
    assert abs(angle_so3(R) - angle) < 1e-14 * max(1.0, angle) + 1e-15 * angle
    # the arccos of the trace loses about half of the digits there
    naive = np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))
    assert abs(naive - angle) > abs(angle_so3(R) - angle)


def test_project_so3(rng):
    R = random_rotations(rng, 20)
    np.testing.assert_allclose(project_so3(R), R, atol=TOL)  # a rotation is its own projection
    noisy = R + 1e-3 * rng.normal(size=R.shape)
    P = project_so3(noisy)
    assert is_rotation(P)
    np.testing.assert_allclose(P, R, atol=1e-2)
    for M in noisy:  # for det M > 0 it is the orthogonal polar factor
        np.testing.assert_allclose(project_so3(M), polar(M)[0], atol=1e-12)
    # det M < 0: still a proper rotation
    M = rng.normal(size=(30, 3, 3))
    M[:, :, 0] *= np.sign(np.linalg.det(M))[:, None] * -1.0
    assert np.all(np.linalg.det(M) < 0)
    P = project_so3(M)
    assert is_rotation(P)
    # it is nearest: no random rotation is closer in the Frobenius norm
    d_best = np.linalg.norm(P - M, axis=(-2, -1))
    for Q in random_rotations(rng, 200):
        assert np.all(np.linalg.norm(Q - M, axis=(-2, -1)) >= d_best - 1e-12)


# ------------------------------------------------------------------------------------------------
# batching and input errors
# ------------------------------------------------------------------------------------------------
def test_batching_over_several_leading_axes(rng):
    q = random_quaternions(rng, 6).reshape(2, 3, 4)
    v = rng.normal(size=(2, 3, 3))
    R = matrix_from_quaternion(q)
    assert R.shape == (2, 3, 3, 3)
    assert quaternion_from_matrix(R).shape == (2, 3, 4)
    assert rpy_from_matrix(R).shape == (2, 3, 3)
    assert matrix_from_rpy(rpy_from_matrix(R)).shape == (2, 3, 3, 3)
    assert log_so3(R).shape == (2, 3, 3)
    assert exp_so3(log_so3(R)).shape == (2, 3, 3, 3)
    assert angle_so3(R).shape == (2, 3)
    assert project_so3(R).shape == (2, 3, 3, 3)
    assert hat(v).shape == (2, 3, 3, 3)
    assert vee(hat(v)).shape == (2, 3, 3)
    assert quaternion_rotate(q, v).shape == (2, 3, 3)
    assert quaternion_rate(q, v).shape == (2, 3, 4)
    assert rot_x(np.zeros((2, 3))).shape == (2, 3, 3, 3)
    # single objects keep no leading axis
    assert matrix_from_rpy([0.1, 0.2, 0.3]).shape == (3, 3)
    assert quaternion_from_matrix(np.eye(3)).shape == (4,)
    assert angle_so3(np.eye(3)).shape == ()
    # stacked results equal the per-item results
    for a in range(2):
        for b in range(3):
            np.testing.assert_allclose(matrix_from_quaternion(q[a, b]), R[a, b], atol=0)


@pytest.mark.parametrize(
    ("fn", "arg"),
    [
        (hat, np.zeros(4)),
        (vee, np.zeros((2, 3))),
        (matrix_from_rpy, np.zeros(2)),
        (rpy_from_matrix, np.zeros((3, 4))),
        (matrix_from_quaternion, np.zeros(3)),
        (quaternion_from_matrix, np.zeros(9)),
        (exp_so3, np.zeros((5, 4))),
        (log_so3, np.zeros((3,))),
        (angle_so3, np.zeros((2, 2))),
        (project_so3, np.zeros((4, 4))),
        (quaternion_conjugate, np.zeros(3)),
    ],
)
def test_wrong_shapes_raise(fn, arg):
    with pytest.raises(ValueError, match="expected shape"):
        fn(arg)


# ------------------------------------------------------------------------------------------------
# validators
# ------------------------------------------------------------------------------------------------
def test_check_rotation_accepts_rotations(rng):
    R = random_rotations(rng, 5)
    out = check_rotation(R)
    assert out.dtype == float and out.shape == (5, 3, 3)
    check_rotation(np.eye(3).tolist())
    check_rotation(R[0] + 1e-11, atol=1e-9)


@pytest.mark.parametrize(
    ("bad", "pattern"),
    [
        (np.diag([1.0, 1.0, -1.0]), r"R_d: not a rotation matrix, det=-1\.0, ‖RᵀR−I‖=0"),
        (2.0 * np.eye(3), r"R_d: not a rotation matrix, det=8\.0"),
        (np.eye(3) + 1e-6, r"R_d: not a rotation matrix"),
        (np.zeros((3, 3)), r"R_d: not a rotation matrix, det=0\.0"),
        (np.full((3, 3), np.nan), r"R_d: not finite"),
        (np.diag([1.0, np.inf, 1.0]), r"R_d: not finite"),
        (np.eye(4), r"R_d: expected shape \(\.\.\., 3, 3\), got \(4, 4\)"),
        ([[1, 0], [0, 1]], r"R_d: expected shape"),
        ("abc", r"R_d: not a real array"),
    ],
)
def test_check_rotation_rejects(bad, pattern):
    with pytest.raises(ValueError, match=pattern):
        check_rotation(bad, name="R_d")


def test_check_rotation_names_the_index_in_a_stack(rng):
    R = random_rotations(rng, 4).reshape(2, 2, 3, 3)
    R[1, 0] = np.diag([-1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match=r"R\[1, 0\]: not a rotation matrix, det=-1\.0"):
        check_rotation(R)
    R[1, 0] = np.nan
    with pytest.raises(ValueError, match=r"R\[1, 0\]: not finite"):
        check_rotation(R)


def test_check_unit_quaternion(rng):
    q = random_quaternions(rng, 5)
    assert check_unit_quaternion(q).shape == (5, 4)
    check_unit_quaternion([1, 0, 0, 0])
    with pytest.raises(ValueError, match=r"q_ref: not a unit quaternion, ‖q‖=2\.0"):
        check_unit_quaternion([2.0, 0.0, 0.0, 0.0], name="q_ref")
    with pytest.raises(ValueError, match=r"q_ref: not a unit quaternion, ‖q‖=0\.0"):
        check_unit_quaternion(np.zeros(4), name="q_ref")
    with pytest.raises(ValueError, match=r"q_ref: not finite"):
        check_unit_quaternion([np.nan, 0.0, 0.0, 1.0], name="q_ref")
    with pytest.raises(ValueError, match=r"q_ref: not finite"):
        check_unit_quaternion([np.inf, 0.0, 0.0, 0.0], name="q_ref")
    with pytest.raises(ValueError, match=r"q_ref: expected shape \(\.\.\., 4\), got \(3,\)"):
        check_unit_quaternion(np.zeros(3), name="q_ref")
    q[3] *= 1.5
    with pytest.raises(ValueError, match=r"q\[3\]: not a unit quaternion"):
        check_unit_quaternion(q)


# ------------------------------------------------------------------------------------------------
# hypothesis properties
# ------------------------------------------------------------------------------------------------
finite = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=300, deadline=None)
@given(st.tuples(finite, finite, finite, finite).filter(lambda t: np.linalg.norm(t) > 1e-3))
def test_property_quaternion_matrix_round_trip(t):
    q = np.asarray(t) / np.linalg.norm(t)
    R = matrix_from_quaternion(q)
    assert is_rotation(R, atol=1e-12)
    q_back = quaternion_from_matrix(R)
    assert q_back[0] >= 0.0
    assert same_quaternion(q_back, q, atol=1e-12)
    check_rotation(R)
    check_unit_quaternion(q_back)


@settings(max_examples=300, deadline=None)
@given(
    st.tuples(finite, finite, finite).filter(lambda t: np.linalg.norm(t) > 1e-6),
    st.floats(min_value=0.0, max_value=np.pi - 1e-6),
)
def test_property_log_exp_round_trip(axis, angle):
    n = np.asarray(axis) / np.linalg.norm(axis)
    w = angle * n
    R = exp_so3(w)
    assert is_rotation(R, atol=1e-12)
    np.testing.assert_allclose(log_so3(R), w, atol=1e-9)
    assert angle_so3(R) == pytest.approx(angle, abs=1e-12)


@settings(max_examples=300, deadline=None)
@given(
    st.floats(min_value=-np.pi, max_value=np.pi),
    st.floats(min_value=-np.pi / 2 + 1e-3, max_value=np.pi / 2 - 1e-3),
    st.floats(min_value=-np.pi, max_value=np.pi),
)
def test_property_rpy_round_trip(roll, pitch, yaw):
    rpy = np.array([roll, pitch, yaw])
    R = matrix_from_rpy(rpy)
    back = rpy_from_matrix(R)
    np.testing.assert_allclose(matrix_from_rpy(back), R, atol=1e-12)
    # angles agree modulo 2π (±π are the same angle)
    np.testing.assert_allclose(np.angle(np.exp(1j * (back - rpy))), 0.0, atol=1e-9)
