"""Tuple hot-path geometry and reference math against independent formulas and finite differences.

Covers fleetform.geometry.so3 (minimal tilt (4.49) and its rates (4.51), (4.52) corrected, the
vector-jet normalisation (4.54)/(4.55) corrected, exp_so3, orthonormalize, the attitude potential
and torque), fleetform.geometry.saturation (σ_p of (2.55) and its jets), the Leibniz recursions and
formation frame of fleetform.reference.formation ((4.41), (4.56)) and the flat quadrotor reference
of fleetform.reference.flatness ((4.42)–(4.55), NED: gravity +g e3).

Derivatives are checked against central differences with one Richardson step (error O(h⁴)), so
the tolerances are ~1e-8 relative. Negative controls evaluate the formulas as printed in the thesis
(4.27), (4.52), (4.55d) and check that they do NOT match (docs/thesis-errata.md, Chapter 4).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import polar
from scipy.spatial.transform import Rotation

from fleetform.geometry.saturation import sigma, sigma_array, sigma_jet, sigma_potential
from fleetform.geometry.so3 import (
    attitude_error_potential,
    attitude_error_torque,
    exp_so3,
    minimal_tilt,
    minimal_tilt_acc,
    minimal_tilt_rate,
    normalize_jet,
    orthonormalize,
)
from fleetform.reference import signals
from fleetform.reference.flatness import quadrotor_reference
from fleetform.reference.formation import (
    NPOS,
    agent_reference_position,
    formation_frame_jets,
    leibniz_matmat,
    leibniz_matvec,
    leibniz_skew,
)

SEED = 4_20_2024
E3 = np.array([0.0, 0.0, 1.0])
TOL = 1e-8  # relative tolerance of the Richardson-extrapolated differences


# --- shared helpers ---------------------------------------------------------------------------


def fd(fun, t: float, h: float = 1e-3) -> np.ndarray:
    """d/dt fun at t: central difference with one Richardson step, error O(h⁴) + O(ε/h)."""

    def central(s: float) -> np.ndarray:
        return (np.asarray(fun(t + s), dtype=float) - np.asarray(fun(t - s), dtype=float)) / (2.0 * s)

    return (4.0 * central(0.5 * h) - central(h)) / 3.0


def assert_close(actual, expected, tol: float = TOL) -> None:
    """max |actual − expected| ≤ tol · max(1, max |expected|)."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape
    assert np.all(np.isfinite(actual))
    scale = max(1.0, float(np.max(np.abs(expected))))
    err = float(np.max(np.abs(actual - expected)))
    assert err <= tol * scale, f"max error {err:.3e} > {tol * scale:.3e}"


def tup(x) -> tuple:
    """A 1-D array-like as a tuple of Python floats (what the compiled tuple functions take)."""
    return tuple(float(v) for v in np.ravel(x))


def mat(M) -> np.ndarray:
    """A row-major 9-tuple as a (3, 3) array."""
    return np.asarray(M, dtype=float).reshape(3, 3)


def skew(a) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def vee(M) -> np.ndarray:
    """vee of the skew part of M."""
    return 0.5 * np.array([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])


def assert_rotation(R, tol: float = 1e-13) -> None:
    R = np.asarray(R, dtype=float).reshape(3, 3)
    assert np.max(np.abs(R.T @ R - np.eye(3))) <= tol
    assert abs(np.linalg.det(R) - 1.0) <= tol


def trig_curve(rng: np.random.Generator, offset, amplitude: float = 1.0, nterms: int = 2):
    """A random smooth curve v(t) = offset + Σ a sin(w t + φ) (per component) as a jet function:
    jet(t) has shape (5, 3), row j = d^j v/dt^j."""
    offset = np.asarray(offset, dtype=float)
    a = amplitude * rng.uniform(-1.0, 1.0, (nterms, 3))
    w = rng.uniform(0.5, 2.0, (nterms, 3))
    ph = rng.uniform(0.0, 2.0 * np.pi, (nterms, 3))

    def jet(t: float) -> np.ndarray:
        out = np.array([np.sum(a * w**j * np.sin(w * t + ph + 0.5 * j * np.pi), axis=0) for j in range(5)])
        out[0] += offset
        return out

    return jet


def unit_jet(v, vd, vdd):
    """n = v/‖v‖, ṅ, n̈ written independently of normalize_jet: f ṅ = v̇ − (n·v̇) n and
    f n̈ = v̈ − (ṅ·v̇ + n·v̈) n − 2 (n·v̇) ṅ."""
    f = np.linalg.norm(v)
    n = v / f
    nd = (vd - (n @ vd) * n) / f
    ndd = (vdd - (nd @ vd + n @ vdd) * n - 2.0 * (n @ vd) * nd) / f
    return n, nd, ndd


def random_unit_curve(rng: np.random.Generator):
    """A smooth unit-vector curve r(t) with r3 > −0.5 and ‖v‖ > 0.3 on t ∈ [−1.2, 1.2]."""
    grid = np.linspace(-1.2, 1.2, 241)
    while True:
        jet = trig_curve(rng, (rng.normal(), rng.normal(), rng.uniform(0.0, 1.0)), amplitude=0.6)
        vs = np.array([jet(t)[0] for t in grid])
        norms = np.linalg.norm(vs, axis=1)
        if norms.min() > 0.3 and (vs[:, 2] / norms).min() > -0.5:
            return lambda t: unit_jet(*jet(t)[:3])


# --- 1. minimal tilt (4.48)/(4.49) --------------------------------------------------------------


def rodrigues_448(r) -> np.ndarray:
    """(4.48): R = I + sin α S(n) + (1 − cos α) S(n)², n = e3 × r/‖e3 × r‖, cos α = r3."""
    k = np.cross(E3, r)
    sin_a = np.linalg.norm(k)  # = √(1 − r3²) of (4.47), without its cancellation near r3 = 1
    if sin_a == 0.0:
        return np.eye(3)
    Sn = skew(k / sin_a)
    return np.eye(3) + sin_a * Sn + (1.0 - r[2]) * Sn @ Sn


def check_minimal_tilt(r) -> None:
    R = mat(minimal_tilt(tup(r)))
    assert_rotation(R)
    np.testing.assert_allclose(R @ E3, r, rtol=0, atol=1e-15)
    # minimal tilt: the rotation axis is ⟂ e3 and the angle is the angle between e3 and r
    rotvec = Rotation.from_matrix(R).as_rotvec()
    assert abs(rotvec[2]) <= 1e-12
    assert abs(np.linalg.norm(rotvec) - math.atan2(math.hypot(r[0], r[1]), r[2])) <= 1e-12
    np.testing.assert_allclose(R, rodrigues_448(r), rtol=0, atol=1e-12)


def test_minimal_tilt_is_the_minimal_rotation_onto_r():
    rng = np.random.default_rng(SEED)
    rs = rng.normal(size=(200, 3))
    rs /= np.linalg.norm(rs, axis=1, keepdims=True)
    rs = rs[rs[:, 2] > -0.95]
    for r in rs:
        check_minimal_tilt(r)
    assert minimal_tilt((0.0, 0.0, 1.0)) == (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


@settings(max_examples=100, deadline=None)
@given(
    theta=st.floats(0.0, 0.95 * math.pi, allow_nan=False),
    phi=st.floats(-math.pi, math.pi, allow_nan=False),
)
def test_minimal_tilt_property(theta, phi):
    r = np.array([math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)])
    check_minimal_tilt(r)


# --- 2. minimal-tilt rate (4.51) and acceleration (4.52 corrected) ------------------------------


def omega_427_printed(f, fd_):
    """(4.27) as printed: f3 where ḟ3 belongs (docs/thesis-errata.md row (4.27))."""
    c = 1.0 / (1.0 + f[2])
    return np.array(
        [-fd_[1] + f[1] * f[2] * c, fd_[0] - f[0] * f[2] * c, (f[1] * fd_[0] - fd_[1] * f[0]) * c]
    )


def omegadot_452_printed(r, rd, rdd):
    """(4.52) as printed in the thesis (three wrong terms, docs/thesis-errata.md row (4.52))."""
    c = 1.0 / (1.0 + r[2])
    return np.array(
        [
            -rdd[1] + (rd[1] * rd[2] + r[1] * rdd[2]) * c - rd[2] * rd[1] * c**2,
            rdd[0] - (rd[0] * rd[2] + r[0] * rdd[2]) * c + rd[2] * rd[0] * c**2,
            (r[1] * rdd[0] - rdd[1] * rd[0]) * c - rd[2] * (r[1] * rd[0] - rd[1] * rd[0]) * c**2,
        ]
    )


def check_tilt_rates(curve, t: float) -> tuple[float, float]:
    """Check ω and ω̇ at t along the unit curve; return the errors of the printed (4.27), (4.52)."""
    r, rd, rdd = curve(t)
    # the test curve itself: unit, ṙ and r̈ consistent with r
    assert abs(np.linalg.norm(r) - 1.0) <= 1e-15 and abs(r @ rd) <= 1e-14
    assert_close(rd, fd(lambda s: curve(s)[0], t))
    assert_close(rdd, fd(lambda s: curve(s)[1], t))

    R = mat(minimal_tilt(tup(r)))
    Rdot = fd(lambda s: mat(minimal_tilt(tup(curve(s)[0]))), t)
    W = R.T @ Rdot
    assert_close(W, -W.T)  # RᵀṘ is skew
    om = np.asarray(minimal_tilt_rate(tup(r), tup(rd)))
    assert_close(om, vee(W))
    assert_close(R @ skew(om), Rdot)

    omd = np.asarray(minimal_tilt_acc(tup(r), tup(rd), tup(rdd)))
    omd_fd = fd(lambda s: minimal_tilt_rate(*(tup(x) for x in curve(s)[:2])), t)
    assert_close(omd, omd_fd)
    return (
        float(np.max(np.abs(omega_427_printed(r, rd) - vee(W)))),
        float(np.max(np.abs(omegadot_452_printed(r, rd, rdd) - omd_fd))),
    )


def test_minimal_tilt_rate_and_acc_match_finite_differences():
    rng = np.random.default_rng(SEED + 2)
    printed_errors = []
    for _ in range(4):
        curve = random_unit_curve(rng)
        printed_errors += [check_tilt_rates(curve, t) for t in rng.uniform(-1.0, 1.0, 3)]
    # negative controls: the printed (4.27) and (4.52) are wrong by O(1), far above the FD error
    printed_rate_err, printed_acc_err = np.max(printed_errors, axis=0)
    assert printed_rate_err > 1e-2
    assert printed_acc_err > 1e-2


# --- 3. normalize_jet ((4.42)–(4.43), (4.54), (4.55c–e) corrected) ------------------------------


def check_normalize_jet(jet, t: float) -> float:
    """Check normalize_jet at t along the curve jet; return printed (4.55d) ḟ over the FD ḟ."""
    v, vd, vdd = jet(t)[:3]

    def nj(s):
        return normalize_jet(*(tup(x) for x in jet(s)[:3]))

    n, nd, ndd, f, fdot, fddot = nj(t)
    assert_close(n, v / np.linalg.norm(v), 1e-15)
    assert_close(f, np.linalg.norm(v), 1e-15)
    assert_close(nd, fd(lambda s: nj(s)[0], t))
    assert_close(ndd, fd(lambda s: nj(s)[1], t))
    fdot_fd = fd(lambda s: np.linalg.norm(jet(s)[0]), t)
    assert_close(fdot, fdot_fd)
    assert_close(fddot, fd(lambda s: nj(s)[4], t))
    # and the same as the independent projection form
    for got, want in zip((n, nd, ndd), unit_jet(v, vd, vdd), strict=True):
        assert_close(got, want, 1e-12)
    # negative control: printed (4.55d) ḟ = 2 f*ᵀḟ*/‖f*‖
    return float((2.0 * (v @ vd) / np.linalg.norm(v)) / fdot_fd) if abs(fdot_fd) > 1e-3 else 2.0


def test_normalize_jet_matches_finite_differences():
    rng = np.random.default_rng(SEED + 3)
    printed_fd_ratio = []
    for _ in range(6):
        jet = trig_curve(rng, rng.normal(size=3) * 2.0)
        times = [t for t in rng.uniform(-2.0, 2.0, 3) if np.linalg.norm(jet(t)[0]) > 0.3]
        printed_fd_ratio += [check_normalize_jet(jet, t) for t in times]
    assert len(printed_fd_ratio) >= 10
    np.testing.assert_allclose(printed_fd_ratio, 2.0, rtol=1e-7)


# --- 4. saturation σ_p (2.55) --------------------------------------------------------------------

P_VALUES = (1.0, 1.5, 2.0, 3.0)


@pytest.mark.parametrize("p", P_VALUES)
def test_sigma_jet_matches_finite_differences(p):
    rng = np.random.default_rng(SEED + int(10 * p))
    for _ in range(4):
        jet = trig_curve(rng, rng.normal(size=3), amplitude=1.5)
        for t in rng.uniform(-2.0, 2.0, 3):
            check_sigma_jet(lambda s, jet=jet: jet(s)[:3], t, p)


def check_sigma_jet(x_jet, t: float, p: float, h: float = 1e-3, tol: float = TOL) -> None:
    """sigma_jet at t along x_jet(s) = (x, ẋ, ẍ): σ = sigma, σ̇ and σ̈ by finite differences."""

    def sj(s):
        return sigma_jet(*(tup(y) for y in x_jet(s)), p)

    sig, sigd, sigdd = (np.asarray(y) for y in sj(t))
    assert np.all(np.isfinite(sig)) and np.all(np.isfinite(sigd)) and np.all(np.isfinite(sigdd))
    assert_close(sig, sigma(tup(x_jet(t)[0]), p), 1e-15)
    assert_close(sigd, fd(lambda s: sigma(tup(x_jet(s)[0]), p), t, h), tol)
    assert_close(sigdd, fd(lambda s: sj(s)[1], t, h), tol)


@pytest.mark.parametrize("p", P_VALUES)
def test_sigma_jet_through_and_near_zero(p):
    """x(t) = a t + b t² passes through 0 at t = 0; x(t) + c 1e-6 passes within ~1e-6 of it.
    For p = 1.5, φ'' ∝ s^(−1/2) is singular at 0 but σ̈ is not (docs/thesis-errata.md (2.55): non-integer p)."""
    rng = np.random.default_rng(SEED + 100 + int(10 * p))
    a, b, c = rng.normal(size=(3, 3))
    for shift in (0.0, 1e-6):

        def x_jet(s, shift=shift):
            return np.array([a * s + b * s**2 + shift * c, a + 2.0 * b * s, 2.0 * b])

        for t in (0.0, 1e-9, -3e-7, 1e-4, 0.2):
            # σ is C² at 0 but (for p = 1.5) not C⁴, so use a small step instead of relying on h⁴
            check_sigma_jet(x_jet, t, p, h=1e-5, tol=1e-7)
    # exactly at 0: σ = 0, σ̇ = ẋ, σ̈ = ẍ
    sig, sigd, sigdd = sigma_jet((0.0, 0.0, 0.0), tup(a), tup(b), p)
    assert sig == (0.0, 0.0, 0.0)
    assert_close(sigd, a, 1e-15)
    assert_close(sigdd, b, 1e-15)


def test_phi_at_p1_square_root_form_matches_the_powers_and_the_general_branch():
    """p = 1 takes φ = r, φ' = −r³/2, φ'' = 3r⁵/4 with r = 1/√(1+s) (one square root instead of
    three pow calls): within 8 ulp (r⁵: five roundings) of the powers (1+s)^(−1/2), −½(1+s)^(−3/2), ¾(1+s)^(−5/2) over
    s from 0 to 10⁸, and continuous with the general branch at p = 1 + 10⁻¹⁰ (p ≥ 1)."""
    from fleetform.geometry.saturation import _phi_derivs

    s_values = np.concatenate([[0.0, 1e-300, 1e-12], np.geomspace(1e-9, 1e8, 400)])
    for s in s_values:
        b = 1.0 + s
        want = (b**-0.5, -0.5 * b**-1.5, 0.75 * b**-2.5)
        got = _phi_derivs(s, 1.0)
        for g, w in zip(got, want, strict=True):
            assert abs(g - w) <= 8 * np.spacing(abs(w)), (s, g, w)
        # for p > 1, φ'(0) = 0 and φ'' carries (p − 1) s^(p−2), large where s ≲ p − 1: continuity
        # in p holds away from s = 0 only
        if s >= 1e-2:
            near = _phi_derivs(s, 1.0 + 1e-10)
            np.testing.assert_allclose(near, got, rtol=1e-7, atol=0.0)


@settings(max_examples=100, deadline=None)
@given(
    x=st.lists(st.floats(-20.0, 20.0, allow_nan=False), min_size=3, max_size=3),
    w=st.lists(st.floats(-5.0, 5.0, allow_nan=False), min_size=3, max_size=3),
    p=st.sampled_from(P_VALUES),
)
def test_sigma_properties(x, w, p):
    xa = np.array(x)
    sig = np.asarray(sigma(tup(xa), p))
    assert np.linalg.norm(sig) < 1.0
    # radial: σ = φ x with φ ∈ (0, 1]
    assert np.linalg.norm(np.cross(sig, xa)) <= 1e-15 * (1.0 + np.linalg.norm(xa))
    assert sig @ xa >= 0.0 and np.linalg.norm(sig) <= np.linalg.norm(xa)
    # the cancellation ρᵀ S(ω) σ(ρ) = 0 of (4.14)
    assert abs(xa @ skew(w) @ sig) <= 1e-13 * (1.0 + np.linalg.norm(xa) ** 2 * np.linalg.norm(w))
    np.testing.assert_allclose(sigma_array(xa, p), sig, rtol=1e-15, atol=0)


@pytest.mark.parametrize("p", P_VALUES)
def test_sigma_potential_gradient_and_sigma_array(p):
    rng = np.random.default_rng(SEED + 200 + int(10 * p))
    xs = rng.normal(size=(8, 3)) * rng.choice([0.3, 1.0, 4.0], size=(8, 1))
    assert sigma_potential(np.zeros(3), p) == 0.0
    for x in xs:
        grad = np.array(
            [fd(lambda s, i=i, x=x: sigma_potential(x + s * np.eye(3)[i], p), 0.0) for i in range(3)]
        )
        assert_close(grad, sigma(tup(x), p))
    assert np.all(sigma_potential(xs, p) > 0.0)
    np.testing.assert_allclose(sigma_array(xs, p), [sigma(tup(x), p) for x in xs], rtol=1e-15, atol=0)
    np.testing.assert_allclose(sigma_array(xs.reshape(2, 4, 3), p).reshape(8, 3), sigma_array(xs, p))


# --- 5. Leibniz recursions (4.56) ---------------------------------------------------------------


def poly_derivative(coeffs: np.ndarray, t: float, k: int) -> np.ndarray:
    """d^k/dt^k Σ_i coeffs[i] t^i for coeffs (deg + 1, ...)."""
    out = np.zeros(coeffs.shape[1:])
    for i in range(k, coeffs.shape[0]):
        out = out + math.perm(i, k) * coeffs[i] * t ** (i - k)
    return out


def test_leibniz_products_match_polynomial_derivatives():
    rng = np.random.default_rng(SEED + 5)
    for _ in range(5):
        A = rng.normal(size=(5, 3, 3))  # A(t) = Σ A_i t^i
        B = rng.normal(size=(4, 3, 3))
        v = rng.normal(size=(6, 3))
        AB = np.zeros((8, 3, 3))  # product polynomials, coefficient by coefficient
        Av = np.zeros((10, 3))
        for i in range(A.shape[0]):
            for j in range(B.shape[0]):
                AB[i + j] += A[i] @ B[j]
            for j in range(v.shape[0]):
                Av[i + j] += A[i] @ v[j]
        t = rng.uniform(-1.5, 1.5)
        Ajet = np.array([poly_derivative(A, t, k).reshape(9) for k in range(5)])
        Bjet = np.array([poly_derivative(B, t, k).reshape(9) for k in range(5)])
        vjet = np.array([poly_derivative(v, t, k) for k in range(5)])
        out = np.empty(9)
        for k in range(5):
            leibniz_matmat(Ajet, Bjet, k, out)
            assert_close(out, poly_derivative(AB, t, k).reshape(9), 1e-13)
            assert_close(leibniz_matvec(Ajet, vjet, k), poly_derivative(Av, t, k), 1e-13)


def test_leibniz_skew_is_leibniz_matmat_of_skew_matrices_bit_for_bit():
    """leibniz_skew leaves out the products with S(w)'s +0 diagonal: the same bits as the full
    product, signed zeros included, also where terms are exactly zero or cancel exactly."""
    rng = np.random.default_rng(SEED + 9)
    diffs = 0
    for trial in range(200):
        A = rng.normal(size=(5, 9))
        w = rng.normal(size=(4, 3))
        if trial % 4 == 1:  # ψ affine in t: ω_f's higher rows zero (skipped terms)
            w[1:] = 0.0
        if trial % 4 == 2:  # zeros and negative zeros in A and w: products ±0, sums that cancel
            A[rng.random(A.shape) < 0.4] = 0.0
            A[rng.random(A.shape) < 0.2] = -0.0
            w[rng.random(w.shape) < 0.4] = -0.0
        if trial % 4 == 3:  # a rotation about e3 (the thesis's frame)
            w[:, :2] = 0.0
        W = np.array([skew(w[k]).reshape(9) for k in range(4)])
        full = np.empty(9)
        fast = np.empty(9)
        for k in range(4):
            leibniz_matmat(A, W, k, full)
            leibniz_skew(A, w, k, fast)
            diffs += int(np.count_nonzero(full.view(np.int64) != fast.view(np.int64)))
    assert diffs == 0


# --- 6. formation frame and agent reference positions (4.41), (4.56) ----------------------------


def frame_jets(rho_f: signals.Signal, psi: signals.Signal, axis, t: float) -> dict[str, np.ndarray]:
    jets = {
        "rho": np.empty((NPOS, 3)),
        "psi": np.empty((NPOS, 1)),
        "R": np.empty((NPOS, 9)),
        "w": np.empty((NPOS - 1, 3)),
        "W": np.empty((NPOS - 1, 9)),
    }
    formation_frame_jets(
        rho_f.params,
        psi.params,
        np.asarray(axis, dtype=float),
        float(t),
        *(jets[k] for k in "rho psi R w W".split()),
    )
    return jets


FRAME_CASES = {
    "thesis_487b": (signals.scalar_line(0.0, 1.0), E3),
    "random_axis_poly": (
        signals.scalar_polynomial([0.3, -0.7, 0.4, 0.25, -0.1, 0.05]),
        np.array([0.48, -0.6, 0.64]),  # unit
    ),
}


@pytest.mark.parametrize("case", sorted(FRAME_CASES))
def test_formation_frame_jets_match_finite_differences(case):
    psi, axis = FRAME_CASES[case]
    assert abs(np.linalg.norm(axis) - 1.0) <= 1e-15
    rho_f = signals.thesis_487a()
    rng = np.random.default_rng(SEED + 6)
    shape = signals.sinusoid(
        rng.uniform(0.5, 1.5, 3), rng.uniform(0.5, 2.0, 3), rng.uniform(0, 6, 3), rng.normal(size=3)
    )
    for t in rng.uniform(-2.0, 3.0, 4):
        jets = frame_jets(rho_f, psi, axis, t)
        R = jets["R"][0].reshape(3, 3)
        assert_rotation(R)
        psi_t = psi(t)[0]
        np.testing.assert_allclose(R, Rotation.from_rotvec(psi_t * axis).as_matrix(), rtol=0, atol=1e-14)
        if case == "thesis_487b":
            c, s = math.cos(t), math.sin(t)
            np.testing.assert_allclose(R, [[c, -s, 0], [s, c, 0], [0, 0, 1]], rtol=0, atol=1e-15)
        np.testing.assert_allclose(jets["rho"], rho_f.jet(t, 4), rtol=0, atol=1e-15)
        for k in range(NPOS - 1):
            assert_close(jets["R"][k + 1], fd(lambda s, k=k: frame_jets(rho_f, psi, axis, s)["R"][k], t))
            assert_close(jets["W"][k], skew(jets["w"][k]).reshape(9), 1e-15)
        for k in range(NPOS - 2):
            assert_close(jets["w"][k + 1], fd(lambda s, k=k: frame_jets(rho_f, psi, axis, s)["w"][k], t))
        Rdot = jets["R"][1].reshape(3, 3)
        assert_close(Rdot, R @ skew(jets["w"][0]), 1e-14)
        assert_close(jets["w"][0], vee(R.T @ Rdot), 1e-14)
        assert_close(jets["w"], np.outer(psi.jet(t, 4)[1:, 0], axis), 1e-14)

        # agent reference ρ_f + R_f p(t) and its derivatives (4.56a–d)
        def agent(s, k):
            fj = frame_jets(rho_f, psi, axis, s)
            return agent_reference_position(fj["rho"], fj["R"], shape.jet(s, 4), k)

        p = shape(t)
        assert_close(agent(t, 0), rho_f(t) + R @ p, 1e-15)
        for k in range(NPOS - 1):
            assert_close(agent(t, k + 1), fd(lambda s, k=k: agent(s, k), t))


# --- 7. flat quadrotor reference (4.42)–(4.55) ---------------------------------------------------


def test_quadrotor_reference_matches_flatness_identities():
    rng = np.random.default_rng(SEED + 7)
    g = 9.81
    for _ in range(3):
        m = rng.uniform(0.5, 2.0)
        L = rng.normal(size=(3, 3)) * 0.05
        J = L @ L.T + np.diag(rng.uniform(0.01, 0.05, 3))
        Jt = tup(J)
        t0, t1 = 1.0, 4.0
        rho = signals.helix(
            rng.normal(size=3),
            rng.uniform(0.5, 1.5),
            rng.uniform(0.5, 1.5),
            phase=rng.uniform(0, 6),
            climb=rng.uniform(-0.5, 0.5),
            z_amplitude=rng.uniform(-1.0, 1.0),
            z_phase=rng.uniform(0, 6),
        ) + signals.segment(np.zeros(3), rng.uniform(-2.0, 2.0, 3), t0, t1, k=6)

        def ref(s, rho=rho, m=m, Jt=Jt):
            jet = rho.jet(s, 4)
            return quadrotor_reference(*(tup(row) for row in jet[1:]), m, g, Jt)

        times = [t for t in rng.uniform(0.0, 5.0, 8) if min(abs(t - t0), abs(t - t1)) > 0.05][:4]
        for t in times:
            R, om, omd, nu, tau, f, fdot, fddot, r = (np.asarray(x, dtype=float) for x in ref(t))
            jet = rho.jet(t, 4)
            h = g * E3 - jet[2]
            assert f > 0.0
            assert_close(f, m * np.linalg.norm(h), 1e-15)
            R = R.reshape(3, 3)
            assert_rotation(R)
            assert_close(R @ E3, h / np.linalg.norm(h), 1e-15)
            assert_close(r, R @ E3, 1e-15)
            assert r[2] > -1.0
            Rdot = fd(lambda s: mat(ref(s)[0]), t)
            assert_close(om, vee(R.T @ Rdot))
            assert_close(R @ skew(om), Rdot)
            assert_close(omd, fd(lambda s: ref(s)[1], t))
            assert_close(fdot, fd(lambda s: ref(s)[5], t))
            assert_close(fddot, fd(lambda s: ref(s)[6], t))
            assert_close(nu, R.T @ jet[1], 1e-15)
            assert_close(tau, J @ omd - np.cross(J @ om, om), 1e-14)
            # (4.2): the reference satisfies m ρ̈ = m g e3 − f R e3 (NED)
            assert_close(m * jet[2], m * g * E3 - f * R @ E3, 1e-14)


# --- 8. exp_so3, orthonormalize, attitude potential and torque ----------------------------------


def test_exp_so3_matches_scipy():
    rng = np.random.default_rng(SEED + 8)
    axes = rng.normal(size=(20, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate(
        [[0.0, 1e-12, 1e-9, 1e-7, 1e-6, 1e-3, math.pi - 1e-9, math.pi], rng.uniform(0, 3.1, 12)]
    )
    for axis, angle in zip(axes, angles, strict=True):
        w = angle * axis
        R = mat(exp_so3(tup(w)))
        assert_rotation(R, 1e-14)
        np.testing.assert_allclose(R, Rotation.from_rotvec(w).as_matrix(), rtol=0, atol=2e-15)
    assert exp_so3((0.0, 0.0, 0.0)) == (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    # the series branch joins the closed form: d/dε exp(S(ε a)) at 0 is S(a)
    a = axes[0]
    assert_close(fd(lambda s: mat(exp_so3(tup(s * a))), 0.0), skew(a))


def test_orthonormalize():
    rng = np.random.default_rng(SEED + 9)
    for R in Rotation.random(20, random_state=np.random.default_rng(SEED + 10)).as_matrix():
        Q = mat(orthonormalize(tup(R)))
        assert_rotation(Q, 1e-15 * 4)
        assert np.max(np.abs(Q - R)) <= 1e-15
        delta = rng.uniform(-1.0, 1.0, (3, 3))
        delta *= 1e-8 / np.linalg.norm(delta)  # ‖Δ‖_F = 1e-8
        Q = mat(orthonormalize(tup(R + delta)))
        assert_rotation(Q)
        # Gram–Schmidt is not the nearest-point (polar) projection, but agrees with it to first
        # order up to ‖Δ‖, and moves R by O(‖Δ‖) (measured worst factor ≈ 1.3 over 2000 draws)
        assert np.linalg.norm(Q - polar(R + delta)[0]) <= 1e-8
        assert np.linalg.norm(Q - R) <= 2e-8
        assert np.linalg.norm(Q - (R + delta)) <= 2e-8
        # one call is a first-order correction: an input error ε leaves ~0.8 ε² of orthogonality
        # error (the split e = ½ c0·c1 assumes unit columns); a second call removes it
        for eps in (1e-6, 1e-3):
            Q = mat(orthonormalize(tup(R + delta * (eps / 1e-8))))
            assert np.max(np.abs(Q.T @ Q - np.eye(3))) <= 2.0 * eps**2 + 1e-15
            assert_rotation(orthonormalize(tup(Q)), 1e-14)


def test_attitude_error_potential_and_torque():
    """ψ(R_e) of (2.65) is ≥ 0, zero at I, and along R_e exp(S(ε η)) its derivative is −ηᵀ τ with
    τ = Σ_s k_s e_s × R_eᵀ e_s ((2.64b)): the torque is minus the (right) gradient of ψ."""
    rng = np.random.default_rng(SEED + 11)
    k = (0.7, 1.1, 1.6)
    assert attitude_error_potential(tup(np.eye(3)), *k) == 0.0
    assert attitude_error_torque(tup(np.eye(3)), *k) == (0.0, 0.0, 0.0)
    for Re in Rotation.random(10, random_state=np.random.default_rng(SEED + 12)).as_matrix():
        assert attitude_error_potential(tup(Re), *k) >= 0.0
        eta = rng.normal(size=3)
        tau = np.asarray(attitude_error_torque(tup(Re), *k))
        dpsi = fd(
            lambda s, Re=Re, eta=eta: attitude_error_potential(tup(Re @ mat(exp_so3(tup(s * eta)))), *k), 0.0
        )
        assert_close(dpsi, -eta @ tau)
        expected = sum(ks * np.cross(np.eye(3)[s], Re.T @ np.eye(3)[s]) for s, ks in enumerate(k))
        assert_close(tau, expected, 1e-15)
