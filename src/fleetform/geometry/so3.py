"""SO(3) pieces of the hot path: the minimal-tilt rotation and its rates, the exponential map,
re-orthonormalisation and the normalisation of a vector jet.

All functions take and return tuples (see :mod:`fleetform.geometry.vec`); batched array
versions for users and tests live in :mod:`fleetform.geometry.batched`.

Minimal-tilt rotation (thesis (4.44)–(4.49)): for a unit vector r ≠ −e3, R(r) is the rotation that
turns e3 onto r in the plane spanned by e3 and r, so R(r) e3 = r. Its body rate ω = vee(Rᵀ Ṙ) is
(4.51) and its derivative is (4.52) *corrected* (docs/thesis-errata.md, row (4.52)). The same formulas with
r → f_d give R_d (4.26), ω_d ((4.27) corrected, docs/thesis-errata.md) and ω̇_d.
"""

from __future__ import annotations

import math

from .._jit import njit
from .vec import cross, dot, norm, scale, sub


@njit(inline="always")
def minimal_tilt(r):
    """R(r) of (4.49) / (4.26): the rotation with R e3 = r and no rotation about e3's plane normal.

    r: unit 3-vector with r3 > −1 (the singularity r = −e3 is the caller's to reject).
    Returns a row-major 9-tuple.
    """
    c = 1.0 / (1.0 + r[2])
    return (
        1.0 - r[0] * r[0] * c, -r[0] * r[1] * c, r[0],
        -r[0] * r[1] * c, 1.0 - r[1] * r[1] * c, r[1],
        -r[0], -r[1], r[2],
    )  # fmt: skip


@njit(inline="always")
def minimal_tilt_rate(r, rd):
    """ω of (4.51) (and ω_d of (4.27) corrected, docs/thesis-errata.md): vee(R(r)ᵀ d/dt R(r)).

    r, rd: r and ṙ (ṙ ⟂ r). Rad/s, in the rotated frame.
    """
    c = 1.0 / (1.0 + r[2])
    return (
        -rd[1] + r[1] * rd[2] * c,
        rd[0] - r[0] * rd[2] * c,
        (r[1] * rd[0] - rd[1] * r[0]) * c,
    )


@njit(inline="always")
def minimal_tilt_acc(r, rd, rdd):
    """ω̇ of (4.52) *corrected* (docs/thesis-errata.md): the time derivative of :func:`minimal_tilt_rate`.

    Row 1 carries −r₂ṙ₃²/(1+r₃)², row 2 +r₁ṙ₃²/(1+r₃)², row 3 (r₂r̈₁ − r₁r̈₂)/(1+r₃)
    − ṙ₃(r₂ṙ₁ − r₁ṙ₂)/(1+r₃)²; the printed (4.52) has three wrong terms.
    """
    c = 1.0 / (1.0 + r[2])
    c2 = c * c
    return (
        -rdd[1] + (rd[1] * rd[2] + r[1] * rdd[2]) * c - r[1] * rd[2] * rd[2] * c2,
        rdd[0] - (rd[0] * rd[2] + r[0] * rdd[2]) * c + r[0] * rd[2] * rd[2] * c2,
        (r[1] * rdd[0] - r[0] * rdd[1]) * c - rd[2] * (r[1] * rd[0] - r[0] * rd[1]) * c2,
    )


@njit(inline="always")
def minimal_tilt_rate_printed(r, rd):
    """(4.27) AS PRINTED (wrong, docs/thesis-errata.md): f_d3 where ḟ_d3 belongs. Negative controls only."""
    c = 1.0 / (1.0 + r[2])
    return (-rd[1] + r[1] * r[2] * c, rd[0] - r[0] * r[2] * c, (r[1] * rd[0] - rd[1] * r[0]) * c)


@njit(inline="always")
def minimal_tilt_acc_printed(r, rd, rdd):
    """(4.52) AS PRINTED (wrong, docs/thesis-errata.md). Negative controls only."""
    c = 1.0 / (1.0 + r[2])
    c2 = c * c
    return (
        -rdd[1] + (rd[1] * rd[2] + r[1] * rdd[2]) * c - rd[2] * rd[1] * c2,
        rdd[0] - (rd[0] * rd[2] + r[0] * rdd[2]) * c + rd[2] * rd[0] * c2,
        (r[1] * rdd[0] - rdd[1] * rd[0]) * c - rd[2] * (r[1] * rd[0] - rd[1] * rd[0]) * c2,
    )


@njit(inline="always")
def normalize_jet(v, vd, vdd):
    """Normalise a vector jet: n = v/‖v‖ with ṅ, n̈, and the norm jet (‖v‖, d‖v‖, d²‖v‖).

    This is (4.42)–(4.43), (4.54) corrected and (4.55c–e) corrected (docs/thesis-errata.md) in one place:
    with f = ‖v‖, ḟ = v·v̇/f, f̈ = (v̇·v̇ + v·v̈)/f − (v·v̇)²/f³,
    ṅ = v̇/f − ḟ v/f², n̈ = v̈/f − 2ḟ v̇/f² − f̈ v/f² + 2ḟ² v/f³.
    Used for the reference thrust direction r = R_r e3 (v = f_r*) and the desired direction f_d
    (v = F, sweeps 0–2 of docs/thesis-errata.md).
    """
    f = norm(v)
    inv = 1.0 / f
    vv = dot(v, vd)
    fd = vv * inv
    fdd = (dot(vd, vd) + dot(v, vdd)) * inv - vv * vv * inv * inv * inv
    n = scale(inv, v)
    a = inv
    b = -fd * inv * inv
    nd = (a * vd[0] + b * v[0], a * vd[1] + b * v[1], a * vd[2] + b * v[2])
    c1 = -2.0 * fd * inv * inv
    c2 = -fdd * inv * inv + 2.0 * fd * fd * inv * inv * inv
    ndd = (
        inv * vdd[0] + c1 * vd[0] + c2 * v[0],
        inv * vdd[1] + c1 * vd[1] + c2 * v[1],
        inv * vdd[2] + c1 * vd[2] + c2 * v[2],
    )
    return n, nd, ndd, f, fd, fdd


@njit(inline="always")
def exp_so3(w):
    """exp(S(w)) by Rodrigues' formula (2.x / (4.25)), accurate for small angles (series)."""
    th2 = dot(w, w)
    if th2 < 1e-12:
        a = 1.0 - th2 / 6.0
        b = 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / th2
    x, y, z = w
    return (
        1.0 - b * (y * y + z * z), -a * z + b * x * y, a * y + b * x * z,
        a * z + b * x * y, 1.0 - b * (x * x + z * z), -a * x + b * y * z,
        -a * y + b * x * z, a * x + b * y * z, 1.0 - b * (x * x + y * y),
    )  # fmt: skip


@njit(inline="always")
def orthonormalize(R):
    """Re-project a nearly orthonormal matrix onto SO(3) by Gram–Schmidt on its first two columns
    (c0 normalised, c1 made exactly orthogonal to it and normalised, c2 = c0 × c1). Used after each
    integration step to remove the O(dt⁵) drift of RK4 off the manifold; on an exact rotation it
    changes nothing beyond round-off."""
    c0 = (R[0], R[3], R[6])
    c1 = (R[1], R[4], R[7])
    a0 = scale(1.0 / norm(c0), c0)
    a1 = sub(c1, scale(dot(a0, c1), a0))
    a1 = scale(1.0 / norm(a1), a1)
    a2 = cross(a0, a1)
    return (a0[0], a1[0], a2[0], a0[1], a1[1], a2[1], a0[2], a1[2], a2[2])


@njit(inline="always")
def attitude_error_potential(Re, k1, k2, k3):
    """ψ(R_e) = Σ_s k_s (1 − e_sᵀ R_e e_s) of (2.65): the attitude part of V (without κ)."""
    return k1 * (1.0 - Re[0]) + k2 * (1.0 - Re[4]) + k3 * (1.0 - Re[8])


@njit(inline="always")
def attitude_error_torque(Re, k1, k2, k3):
    """Σ_s k_s e_s × R_eᵀ e_s of (2.64b) / (4.32)."""
    # R_eᵀ e_s is row s of R_e
    t1 = cross((1.0, 0.0, 0.0), (Re[0], Re[1], Re[2]))
    t2 = cross((0.0, 1.0, 0.0), (Re[3], Re[4], Re[5]))
    t3 = cross((0.0, 0.0, 1.0), (Re[6], Re[7], Re[8]))
    return (
        k1 * t1[0] + k2 * t2[0] + k3 * t3[0],
        k1 * t1[1] + k2 * t2[1] + k3 * t3[1],
        k1 * t1[2] + k2 * t2[2] + k3 * t3[2],
    )
