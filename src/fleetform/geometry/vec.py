"""Small-vector algebra on tuples, for the compiled hot path.

A 3-vector is a tuple ``(x, y, z)``; a 3×3 matrix is a 9-tuple in row-major order
``(m00, m01, m02, m10, …, m22)``. numba keeps such tuples in registers, so the controller and
the dynamics compile to straight-line code without allocating, while they read like the thesis.
Every function is pure and also runs as plain Python (``NUMBA_DISABLE_JIT=1``).

``S(a)`` is the skew-symmetric matrix of thesis Theorem 2.1.1 / (2.4): ``S(a) b = a × b``.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit

E1 = (1.0, 0.0, 0.0)
E2 = (0.0, 1.0, 0.0)
E3 = (0.0, 0.0, 1.0)
ZERO3 = (0.0, 0.0, 0.0)
EYE3 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


@njit(inline="always")
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(inline="always")
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(inline="always")
def scale(k, a):
    return (k * a[0], k * a[1], k * a[2])


@njit(inline="always")
def axpy(k, a, b):
    """k a + b."""
    return (k * a[0] + b[0], k * a[1] + b[1], k * a[2] + b[2])


@njit(inline="always")
def neg(a):
    return (-a[0], -a[1], -a[2])


@njit(inline="always")
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(inline="always")
def norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@njit(inline="always")
def cross(a, b):
    """a × b = S(a) b."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(inline="always")
def skew(a):
    """S(a), thesis (2.4), as a row-major 9-tuple."""
    return (0.0, -a[2], a[1], a[2], 0.0, -a[0], -a[1], a[0], 0.0)


@njit(inline="always")
def matvec(M, v):
    """M v."""
    return (
        M[0] * v[0] + M[1] * v[1] + M[2] * v[2],
        M[3] * v[0] + M[4] * v[1] + M[5] * v[2],
        M[6] * v[0] + M[7] * v[1] + M[8] * v[2],
    )


@njit(inline="always")
def matTvec(M, v):
    """Mᵀ v."""
    return (
        M[0] * v[0] + M[3] * v[1] + M[6] * v[2],
        M[1] * v[0] + M[4] * v[1] + M[7] * v[2],
        M[2] * v[0] + M[5] * v[1] + M[8] * v[2],
    )


@njit(inline="always")
def matmul(A, B):
    """A B."""
    return (
        A[0] * B[0] + A[1] * B[3] + A[2] * B[6],
        A[0] * B[1] + A[1] * B[4] + A[2] * B[7],
        A[0] * B[2] + A[1] * B[5] + A[2] * B[8],
        A[3] * B[0] + A[4] * B[3] + A[5] * B[6],
        A[3] * B[1] + A[4] * B[4] + A[5] * B[7],
        A[3] * B[2] + A[4] * B[5] + A[5] * B[8],
        A[6] * B[0] + A[7] * B[3] + A[8] * B[6],
        A[6] * B[1] + A[7] * B[4] + A[8] * B[7],
        A[6] * B[2] + A[7] * B[5] + A[8] * B[8],
    )


@njit(inline="always")
def transpose(A):
    return (A[0], A[3], A[6], A[1], A[4], A[7], A[2], A[5], A[8])


@njit(inline="always")
def matTmat(A, B):
    """Aᵀ B."""
    return matmul(transpose(A), B)


@njit(inline="always")
def matadd(A, B):
    return (
        A[0] + B[0], A[1] + B[1], A[2] + B[2],
        A[3] + B[3], A[4] + B[4], A[5] + B[5],
        A[6] + B[6], A[7] + B[7], A[8] + B[8],
    )  # fmt: skip


@njit(inline="always")
def matscale(k, A):
    return (
        k * A[0], k * A[1], k * A[2],
        k * A[3], k * A[4], k * A[5],
        k * A[6], k * A[7], k * A[8],
    )  # fmt: skip


@njit(inline="always")
def col(M, j):
    """Column j of M (M e_j)."""
    return (M[j], M[3 + j], M[6 + j])


@njit(inline="always")
def load3(a, off):
    """a[off:off+3] of a 1-D array as a 3-tuple."""
    return (a[off], a[off + 1], a[off + 2])


@njit(inline="always")
def load9(a, off):
    """a[off:off+9] of a 1-D array (row-major 3×3) as a 9-tuple."""
    return (
        a[off], a[off + 1], a[off + 2], a[off + 3], a[off + 4],
        a[off + 5], a[off + 6], a[off + 7], a[off + 8],
    )  # fmt: skip


@njit(inline="always")
def store3(a, off, v):
    a[off] = v[0]
    a[off + 1] = v[1]
    a[off + 2] = v[2]


@njit(inline="always")
def store9(a, off, M):
    for k in range(9):
        a[off + k] = M[k]


def as_matrix(M) -> np.ndarray:
    """A 9-tuple (row-major) as a (3, 3) array (for tests and the Python side)."""
    return np.asarray(M, dtype=float).reshape(3, 3)


def as_tuple9(M) -> tuple:
    """A (3, 3) array as a row-major 9-tuple."""
    return tuple(float(x) for x in np.asarray(M, dtype=float).reshape(9))
