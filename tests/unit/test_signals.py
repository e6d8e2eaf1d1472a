"""Reference signals as jets: derivatives, smoothstep, constructors, validation."""

from __future__ import annotations

import math
import re
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleetform.reference.signals import (
    MAX_ORDER,
    MAX_SEG_K,
    NPAR,
    NPOLY,
    POLY0,
    SEG_DELTA,
    SEG_K,
    SEG_T0,
    SEG_T1,
    SIN_A,
    SIN_PHI,
    SIN_W,
    SMOOTH_INF,
    SMOOTHSTEP_COEFFS,
    Signal,
    circle,
    constant,
    helix,
    line,
    poly_lengths,
    polynomial,
    scalar_constant,
    scalar_line,
    scalar_polynomial,
    scalar_segment,
    scalar_sinusoid,
    segment,
    signal_jet,
    signal_jet_array,
    signal_jet_many,
    sinusoid,
    smoothstep_coefficients,
    smoothstep_derivative,
    thesis_487a,
)

FD_STEP = 1e-5
FD_RTOL = 1e-6
CHECK_ORDER = 5


def random_params(rng: np.random.Generator, m: int) -> np.ndarray:
    """Every term present on every component, magnitudes O(1) over t ∈ [−1, 7]."""
    params = np.zeros((m, NPAR))
    factorials = np.array([math.factorial(i) for i in range(NPOLY)], dtype=float)
    params[:, POLY0 : POLY0 + NPOLY] = rng.uniform(-1, 1, (m, NPOLY)) / (factorials * 4.0 ** np.arange(NPOLY))
    params[:, SIN_A] = rng.uniform(-2, 2, m)
    params[:, SIN_W] = rng.uniform(-3, 3, m)
    params[:, SIN_PHI] = rng.uniform(-np.pi, np.pi, m)
    params[:, SEG_T0] = rng.uniform(0, 3, m)
    params[:, SEG_T1] = params[:, SEG_T0] + rng.uniform(0.5, 3, m)
    params[:, SEG_DELTA] = rng.uniform(-2, 2, m)
    params[:, SEG_K] = rng.integers(1, MAX_SEG_K + 1, m)
    return params


def away_from_segment_ends(params: np.ndarray, t: float, margin: float = 1e-3) -> bool:
    """Derivatives above k jump at t0 and t1, where a finite difference means nothing."""
    ends = params[:, [SEG_T0, SEG_T1]]
    return bool(np.all(np.abs(ends - t) > margin))


def central_difference(jet_fn, params: np.ndarray, t: float, order: int, h: float) -> np.ndarray:
    """Rows 0..order − 1 of the jet differentiated by (f(t + h) − f(t − h)) / 2h."""
    return (jet_fn(params, t + h, order)[:-1] - jet_fn(params, t - h, order)[:-1]) / (2 * h)


def assert_jet_matches_finite_differences(
    jet_fn, params: np.ndarray, t: float, order: int = CHECK_ORDER
) -> None:
    """Row j of the jet against the central difference of row j − 1, for j = 1..order.

    One Richardson step, (4 D(h/2) − D(h)) / 3, removes the O(h²) truncation error, which short
    high-class segments (large f^(j+2)) would otherwise push above the tolerance. The error is
    relative to max(1, |f^(j−1)|, |f^(j)|): the difference quotient of f^(j−1) cannot resolve its
    slope more finely than that when f^(j) happens to pass near zero.
    """
    exact = jet_fn(params, t, order)
    coarse = central_difference(jet_fn, params, t, order, FD_STEP)
    fd = (4 * central_difference(jet_fn, params, t, order, FD_STEP / 2) - coarse) / 3
    scale = np.maximum(1.0, np.maximum(np.abs(exact[:-1]), np.abs(exact[1:])))
    np.testing.assert_array_less(np.abs(fd - exact[1:]), FD_RTOL * scale * (1 + 1e-12))


def compiled_jet(params: np.ndarray, t: float, order: int = CHECK_ORDER) -> np.ndarray:
    return signal_jet_array(params, t, order)


def python_jet(params: np.ndarray, t: float, order: int = CHECK_ORDER) -> np.ndarray:
    """The same jet through the plain Python function behind the numba dispatcher."""
    out = np.empty((order + 1, params.shape[0]))
    getattr(signal_jet, "py_func", signal_jet)(params, t, order, out)
    return out


# --- derivatives -------------------------------------------------------------------------------


def test_jet_matches_finite_differences_random():
    rng = np.random.default_rng(20240611)
    checked = 0
    for _ in range(40):
        params = random_params(rng, 3)
        for t in rng.uniform(-1, 7, 10):
            if away_from_segment_ends(params, t):
                assert_jet_matches_finite_differences(compiled_jet, params, t)
                checked += 1
    assert checked > 300


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    t=st.floats(-1.0, 7.0, allow_nan=False),
)
def test_jet_matches_finite_differences_hypothesis(seed, t):
    params = random_params(np.random.default_rng(seed), 2)
    if away_from_segment_ends(params, t):
        assert_jet_matches_finite_differences(compiled_jet, params, t)


def test_python_path_agrees_with_compiled():
    rng = np.random.default_rng(7)
    params = random_params(rng, 3)
    for t in (-0.5, 1.3, 2.9, 4.4, 8.0):
        np.testing.assert_allclose(python_jet(params, t), compiled_jet(params, t), rtol=1e-13, atol=1e-13)
    t = 2.2
    assert away_from_segment_ends(params, t)
    assert_jet_matches_finite_differences(python_jet, params, t)


def test_highest_order_and_out_larger_than_needed():
    rng = np.random.default_rng(3)
    params = random_params(rng, 3)
    out = np.full((MAX_ORDER + 3, 3), -7.0)
    signal_jet(params, 1.7, MAX_ORDER, out)
    np.testing.assert_array_equal(out[MAX_ORDER + 1 :], -7.0)
    np.testing.assert_array_equal(out[: CHECK_ORDER + 1], compiled_jet(params, 1.7))
    assert away_from_segment_ends(params, 1.7)
    assert_jet_matches_finite_differences(compiled_jet, params, 1.7, MAX_ORDER)


def test_signal_jet_many_matches_single():
    rng = np.random.default_rng(11)
    stack = np.stack([random_params(rng, 3) for _ in range(4)])
    out = np.empty((4, CHECK_ORDER + 1, 3))
    signal_jet_many(stack, 2.5, CHECK_ORDER, out)
    for i in range(4):
        np.testing.assert_array_equal(out[i], compiled_jet(stack[i], 2.5))


def test_poly_lengths_are_the_degrees_plus_one_without_trailing_zeros():
    rng = np.random.default_rng(12)
    params = random_params(rng, 6)
    params[:, POLY0 : POLY0 + NPOLY] = 0.0
    lengths = [0, 1, 4, NPOLY, 3, 7]  # a zero polynomial, a constant, degree 3, full, with zeros inside
    for c, m in enumerate(lengths):
        params[c, POLY0 : POLY0 + m] = rng.normal(size=m)
        if m:
            params[c, POLY0 + m - 1] = 1.5  # non-zero leading coefficient
    params[4, POLY0 + 1] = 0.0  # a zero below the leading coefficient does not shorten it
    params[5, POLY0 : POLY0 + 6] = 0.0
    assert poly_lengths(params).tolist() == lengths


def test_signal_jet_rejects_bad_shapes():
    params = thesis_487a().params
    with pytest.raises(ValueError):
        signal_jet(params, 0.0, 4, np.empty((4, 3)))
    with pytest.raises(ValueError):
        signal_jet(params, 0.0, 2, np.empty((3, 2)))
    with pytest.raises(ValueError):
        signal_jet_array(params, 0.0, MAX_ORDER + 1)
    with pytest.raises(ValueError):
        signal_jet_array(np.zeros((3, NPAR - 1)), 0.0, 2)


# --- smoothstep --------------------------------------------------------------------------------


def _exact_derivative_at(coeffs: list[int], j: int, x: int | Fraction) -> int | Fraction:
    """d^j/dx^j Σ c_p x^p in exact rational arithmetic."""
    return sum(c * math.perm(p, j) * x ** (p - j) for p, c in enumerate(coeffs) if p >= j)


@pytest.mark.parametrize("k", range(1, MAX_SEG_K + 1))
def test_smoothstep_boundary_conditions(k):
    coeffs = [int(c) for c in smoothstep_coefficients(k)]
    assert np.array_equal(coeffs, SMOOTHSTEP_COEFFS[k])
    assert coeffs[2 * k + 1] != 0 and not any(coeffs[2 * k + 2 :])  # degree exactly 2k + 1
    assert _exact_derivative_at(coeffs, 0, 0) == 0
    assert _exact_derivative_at(coeffs, 0, 1) == 1
    for j in range(1, k + 1):
        assert _exact_derivative_at(coeffs, j, 0) == 0
        assert _exact_derivative_at(coeffs, j, 1) == 0
    assert _exact_derivative_at(coeffs, k + 1, 0) != 0
    assert _exact_derivative_at(coeffs, k + 1, 1) != 0


@pytest.mark.parametrize("k", range(1, MAX_SEG_K + 1))
def test_smoothstep_evaluation(k):
    """The compiled evaluator (with its mirrored branch) against exact rationals, and its clamping."""
    coeffs = [int(c) for c in SMOOTHSTEP_COEFFS[k]]
    for j in range(MAX_ORDER + 1):
        for tau in (1e-3, 0.2, 0.5, 0.7, 1 - 1e-3):
            exact = float(_exact_derivative_at(coeffs, j, Fraction(tau)))
            assert smoothstep_derivative(k, tau, j) == pytest.approx(exact, rel=1e-12, abs=1e-13)
        assert smoothstep_derivative(k, -0.1, j) == 0.0
        assert smoothstep_derivative(k, 1.1, j) == (1.0 if j == 0 else 0.0)
    taus = np.linspace(0, 1, 101)
    values = np.array([smoothstep_derivative(k, tau, 0) for tau in taus])
    assert np.all(np.diff(values) > 0)
    np.testing.assert_allclose(values + values[::-1], 1.0, rtol=0, atol=4e-15)


@pytest.mark.parametrize("k", range(1, MAX_SEG_K + 1))
def test_segment_is_exactly_constant_outside(k):
    p0, p1 = np.array([0.1, -2.0, 3.0]), np.array([1.7, 4.0, 3.0])
    sig = segment(p0, p1, 1.0, 3.5, k=k)
    before = [sig.jet(t, MAX_ORDER) for t in (-5.0, 0.0, 0.999999, 1.0)]
    after = [sig.jet(t, MAX_ORDER) for t in (3.5, 3.500001, 10.0, 1e6)]
    for jet in before:
        np.testing.assert_array_equal(jet[0], p0)
        np.testing.assert_array_equal(jet[1:], 0.0)
    for jet in after:
        np.testing.assert_array_equal(jet, after[0])
        np.testing.assert_allclose(jet[0], p1, rtol=1e-15, atol=0)
        np.testing.assert_array_equal(jet[1:], 0.0)
    mid = sig(2.25)
    np.testing.assert_allclose(mid, (p0 + p1) / 2, rtol=0, atol=1e-14)
    assert sig.smoothness == k
    assert sig.params[2, SEG_DELTA] == 0.0  # a component that does not move has no segment


# --- constructors ------------------------------------------------------------------------------


def test_thesis_487a():
    sig = thesis_487a()
    assert sig.ncomp == 3 and sig.smoothness == SMOOTH_INF
    for t in np.linspace(-3, 12, 31):
        c, s = math.cos(t), math.sin(t)
        expected = np.array([[c, s, s], [-s, c, c], [-c, -s, -s], [s, -c, -c], [c, s, s], [-s, c, c]])
        np.testing.assert_allclose(sig.jet(t, 5), expected, rtol=0, atol=1e-14)
        np.testing.assert_allclose(sig(t), [c, s, s], rtol=0, atol=1e-15)


def test_helix_circle_line_polynomial_sinusoid():
    t = 0.77
    hx = helix((1.0, 2.0, 3.0), 0.5, 2.0, phase=0.3, climb=0.2, z_amplitude=0.1, z_phase=-0.4)
    np.testing.assert_allclose(
        hx(t),
        [
            1 + 0.5 * math.cos(2 * t + 0.3),
            2 + 0.5 * math.sin(2 * t + 0.3),
            3 + 0.2 * t + 0.1 * math.sin(2 * t - 0.4),
        ],
        atol=1e-15,
    )
    np.testing.assert_allclose(circle((1.0, 2.0, 3.0), 0.5, 2.0, 0.3)(t)[2], 3.0, atol=0)
    ln = line([1.0, 2.0, 3.0], [0.5, -1.0, 0.0])
    np.testing.assert_allclose(
        ln.jet(t, 2), [[1.385, 1.23, 3.0], [0.5, -1.0, 0.0], [0.0, 0.0, 0.0]], atol=1e-15
    )
    poly = polynomial([[1.0, 0.0], [0.0, 2.0], [3.0, 0.0]])  # [1 + 3t², 2t]
    np.testing.assert_allclose(poly.jet(t, 3), [[1 + 3 * t * t, 2 * t], [6 * t, 2.0], [6.0, 0.0], [0.0, 0.0]])
    sn = sinusoid([1.0, 2.0], 3.0, [0.0, 0.5], offset=[0.1, 0.0])
    np.testing.assert_allclose(sn(t), [0.1 + math.sin(3 * t), 2 * math.sin(3 * t + 0.5)], atol=1e-15)
    assert constant([1.0, 2.0, 3.0, 4.0]).ncomp == 4


def test_scalar_signals():
    yaw = scalar_line(0.2, 1.0)
    assert yaw.ncomp == 1
    np.testing.assert_allclose(yaw.jet(2.0, 2), [[2.2], [1.0], [0.0]])
    np.testing.assert_array_equal(scalar_constant(0.5).jet(1.0, 1), constant([0.5]).jet(1.0, 1))
    np.testing.assert_allclose(scalar_polynomial([1.0, 0.0, 1.0])(3.0), [10.0])
    np.testing.assert_allclose(scalar_sinusoid(2.0, 1.0, 0.0, 1.0)(0.5), [1 + 2 * math.sin(0.5)])
    np.testing.assert_allclose(scalar_segment(0.0, 1.0, 0.0, 1.0, k=3)(0.5), [0.5], atol=1e-15)


def test_params_are_a_read_only_copy():
    raw = np.zeros((1, NPAR))
    sig = Signal(raw, "zero")
    raw[0, POLY0] = 5.0
    assert sig(0.0)[0] == 0.0
    with pytest.raises(ValueError):
        sig.params[0, POLY0] = 1.0


# --- composition and smoothness ------------------------------------------------------------------


def test_add_merges_terms():
    a = helix((1.0, 0.0, 0.0), 1.0, 0.5, climb=0.3)
    b = segment((0.0, 0.0, 0.0), (0.0, 2.0, 0.0), 1.0, 4.0, k=4)
    c = line((0.5, 0.5, 0.5), (0.1, 0.2, 0.3))
    total = a + b + c
    assert total.smoothness == 4
    assert "helix" in total.description and "segment" in total.description
    for t in (-1.0, 0.5, 2.0, 3.9, 6.0):
        np.testing.assert_allclose(total.jet(t, 5), a.jet(t, 5) + b.jet(t, 5) + c.jet(t, 5), atol=1e-13)


def test_add_rejects_two_terms_in_one_slot():
    with pytest.raises(ValueError, match=r"component 0 .*sinusoid.*SIN_A"):
        helix((0.0, 0.0, 0.0), 1.0, 1.0) + sinusoid([1.0, 0.0, 0.0], 2.0, 0.0)
    with pytest.raises(ValueError, match=r"component 1 .*segment.*SEG_DELTA"):
        segment((0.0, 0.0), (0.0, 1.0), 0.0, 1.0) + segment((0.0, 0.0), (0.0, 1.0), 2.0, 3.0)
    with pytest.raises(ValueError, match="components"):
        constant([1.0]) + constant([1.0, 2.0])


def test_check_smooth():
    sig = circle((0.0, 0.0, 2.0), 1.0, 1.0) + segment((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.0, 2.0, k=2)
    assert sig.smoothness == 2
    message = "rho_f: trajectory is only C^2, C^4 is required (segment k=2 on component 2)"
    with pytest.raises(ValueError, match=re.escape(message)):
        sig.check_smooth(4, "rho_f")
    sig.check_smooth(2, "rho_f")
    thesis_487a().check_smooth(MAX_ORDER, "rho_f")


# --- validation ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("build", "pattern"),
    [
        (lambda: constant([1.0, math.nan]), r"constant: p\[1\] must be finite, got nan"),
        (lambda: line([0.0, 0.0], [math.inf, 0.0]), r"line: v\[0\] must be finite, got inf"),
        (lambda: helix((0.0, 0.0, 0.0), math.nan, 1.0), "helix: radius must be finite"),
        (lambda: helix((0.0, 0.0), 1.0, 1.0), "helix: center must be length 3"),
        (lambda: sinusoid(1.0, [1.0, math.inf], 0.0), r"sinusoid: omega\[1\] must be finite"),
        (lambda: polynomial(np.zeros((NPOLY + 1, 3))), "polynomial: coeffs must have shape"),
        (lambda: polynomial([[0.0], [math.nan]]), r"polynomial: coeffs\[1, 0\] must be finite"),
        (lambda: segment([0.0], [1.0], 2.0, 2.0), "segment: t1 must be > t0"),
        (lambda: segment([0.0], [1.0], 2.0, 1.0), "segment: t1 must be > t0"),
        (lambda: segment([0.0], [1.0], math.nan, 1.0), "segment: t0 must be finite"),
        (lambda: segment([0.0], [1.0], 0.0, 1.0, k=0), "segment: k must be an integer"),
        (lambda: segment([0.0], [1.0], 0.0, 1.0, k=MAX_SEG_K + 1), "segment: k must be an integer"),
        (lambda: segment([0.0], [1.0, 2.0], 0.0, 1.0), "segment: p1 must be length 1"),
    ],
)
def test_constructor_validation(build, pattern):
    with pytest.raises(ValueError, match=pattern):
        build()


def _raw(slots: dict[int, float]) -> np.ndarray:
    """Two components, all zero but the given slots of component 1."""
    params = np.zeros((2, NPAR))
    for slot, value in slots.items():
        params[1, slot] = value
    return params


@pytest.mark.parametrize(
    ("params", "pattern"),
    [
        (_raw({SIN_W: math.nan}), r"Signal.params\[1, SIN_W\] must be finite, got nan"),
        (_raw({SIN_PHI: -math.inf}), r"Signal.params\[1, SIN_PHI\] must be finite"),
        (_raw({SEG_DELTA: 1.0, SEG_T0: 1.0, SEG_T1: 1.0, SEG_K: 3}), "SEG_T1 > SEG_T0"),
        (_raw({SEG_DELTA: 1.0, SEG_T1: 1.0, SEG_K: 2.5}), "SEG_K] must be an integer"),
        (_raw({SEG_DELTA: 1.0, SEG_T1: 1.0, SEG_K: 0}), "SEG_K] must be an integer"),
        (np.zeros((3, NPAR + 1)), "shape"),
        (np.zeros((0, NPAR)), "shape"),
        (np.zeros(NPAR), "shape"),
    ],
)
def test_signal_validation(params, pattern):
    with pytest.raises(ValueError, match=pattern):
        Signal(params)


def test_absent_segment_ignores_its_slots():
    params = _raw({SEG_T0: 5.0, SEG_T1: 1.0, SEG_K: 0})  # delta = 0: no segment, nothing to validate
    sig = Signal(params)
    assert sig.smoothness == SMOOTH_INF
    np.testing.assert_array_equal(sig.jet(3.0, 3), 0.0)
