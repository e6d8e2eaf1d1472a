"""Reference signals as jets: a value and its time derivatives, for the compiled hot path.

The controller of thesis Section 4.2.1 needs the formation path ρ_f(t) of (4.40a), e.g. the
helix (4.87a) ρ_f = [cos t, sin t, sin t]ᵀ, together with its time derivatives (up to the snap
and beyond), evaluated millions of times per second inside numba code. A signal is therefore not
a Python object there but a fixed-layout ``float64`` array that one compiled function reads.

Layout
------
A signal with ``m`` components is an array ``params`` of shape ``(m, NPAR)``, ``NPAR = 17``.
Component ``c`` is the *sum* of three terms::

    slots  0..9   POLY0 + i     c_i                polynomial  Σ_i c_i t^i   (degree ≤ 9)
    slots 10..12  SIN_A, SIN_W, SIN_PHI = a, w, φ  sinusoid    a sin(w t + φ)
    slots 13..16  SEG_T0, SEG_T1, SEG_DELTA, SEG_K = t0, t1, δ, k
                                                    segment     δ s_k((t − t0) / (t1 − t0))

where ``s_k`` is the rest-to-rest smoothstep of class C^k: the unique polynomial of degree
2k + 1 on [0, 1] with s(0) = 0, s(1) = 1 and derivatives 1..k zero at both ends, extended by
0 before t0 and 1 after t1 (``k`` an integer 1..6, stored as a float). If δ = 0 the segment term
is absent and t0, t1, k are ignored. Polynomials and sinusoids are C^∞, so the smoothness of a
signal is set by its segments alone.

Units: t in seconds; components in metres (positions) or radians (angles such as the yaw ψ(t));
w in rad/s, φ in radians. A scalar signal is simply ``m = 1``: ``constant([psi0])``,
``line([psi0], [rate])`` etc. work as they are, and the ``scalar_*`` constructors are shorthands.

Jets
----
A jet of order ``n`` is an array of shape ``(n + 1, m)``: row ``j`` holds d^j/dt^j of every
component. :func:`signal_jet` fills a caller-owned array without allocating (orders up to
``MAX_ORDER = 8``); :func:`signal_jet_many` does the same for a stack of signals, and
:func:`signal_jet_array` is the allocating convenience for Python code. :class:`Signal` is a
validated, immutable wrapper with constructors (:func:`constant`, :func:`line`,
:func:`polynomial`, :func:`sinusoid`, :func:`helix`, :func:`circle`, :func:`segment`,
:func:`thesis_487a`); its ``params`` is what the hot path receives.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .._jit import njit
from ..errors import ParameterError

__all__ = [
    "MAX_ORDER",
    "MAX_SEG_K",
    "NPAR",
    "NPOLY",
    "POLY0",
    "SEG_DELTA",
    "SEG_K",
    "SEG_T0",
    "SEG_T1",
    "SIN_A",
    "SIN_PHI",
    "SIN_W",
    "SLOT_NAMES",
    "SMOOTHSTEP_COEFFS",
    "SMOOTH_INF",
    "Signal",
    "circle",
    "constant",
    "helix",
    "line",
    "poly_lengths",
    "polynomial",
    "scalar_constant",
    "scalar_line",
    "scalar_polynomial",
    "scalar_segment",
    "scalar_sinusoid",
    "segment",
    "signal_jet",
    "signal_jet_array",
    "signal_jet_many",
    "sinusoid",
    "smoothstep_coefficients",
    "smoothstep_derivative",
    "thesis_487a",
]

# --- parameter layout -------------------------------------------------------------------------

NPOLY = 10  #: number of polynomial coefficients (degree ≤ 9)
POLY0 = 0  #: slot of c_0; c_i is at POLY0 + i
SIN_A = 10  #: sinusoid amplitude a
SIN_W = 11  #: sinusoid angular frequency w [rad/s]
SIN_PHI = 12  #: sinusoid phase φ [rad]
SEG_T0 = 13  #: segment start time t0 [s]
SEG_T1 = 14  #: segment end time t1 [s]
SEG_DELTA = 15  #: segment increment δ (0: no segment)
SEG_K = 16  #: segment smoothness class k (integer 1..MAX_SEG_K)
NPAR = 17  #: slots per component

MAX_ORDER = 8  #: highest derivative order that signal_jet computes
MAX_SEG_K = 6  #: highest smoothstep class
SMOOTH_INF = 99  #: smoothness reported for a signal without segments (C^∞)

SLOT_NAMES: tuple[str, ...] = (
    *(f"POLY{i}" for i in range(NPOLY)),
    "SIN_A",
    "SIN_W",
    "SIN_PHI",
    "SEG_T0",
    "SEG_T1",
    "SEG_DELTA",
    "SEG_K",
)
assert len(SLOT_NAMES) == NPAR

_SIN_SLOTS = (SIN_A, SIN_W, SIN_PHI)
_SEG_SLOTS = (SEG_T0, SEG_T1, SEG_DELTA, SEG_K)


def smoothstep_coefficients(k: int) -> np.ndarray:
    """Monomial coefficients (ascending, length ``2 MAX_SEG_K + 2``) of the smoothstep s_k.

    Closed form ``s_k(τ) = τ^{k+1} Σ_{j=0}^{k} C(k+j, j) C(2k+1, k−j) (−τ)^j``; the coefficients
    are integers, so they are exact in float64.
    """
    if not 1 <= k <= MAX_SEG_K:
        raise ParameterError(f"smoothstep class k must be in 1..{MAX_SEG_K}, got {k}")
    coeffs = np.zeros(2 * MAX_SEG_K + 2)
    for j in range(k + 1):
        coeffs[k + 1 + j] = (-1) ** j * math.comb(k + j, j) * math.comb(2 * k + 1, k - j)
    return coeffs


#: Row k holds the coefficients of s_k (row 0 unused); read by compiled code as a constant.
SMOOTHSTEP_COEFFS = np.zeros((MAX_SEG_K + 1, 2 * MAX_SEG_K + 2))
for _k in range(1, MAX_SEG_K + 1):
    SMOOTHSTEP_COEFFS[_k] = smoothstep_coefficients(_k)
SMOOTHSTEP_COEFFS.flags.writeable = False
del _k


# --- compiled evaluation ----------------------------------------------------------------------


@njit(inline="always")
def _poly_derivative(coef: np.ndarray, row: int, start: int, n: int, j: int, x: float) -> float:
    """d^j/dx^j of Σ_{p<n} coef[row, start + p] x^p, by Horner with falling factorials p!/(p−j)!."""
    acc = 0.0
    for p in range(n - 1, j - 1, -1):
        falling = 1.0
        for i in range(j):
            falling *= p - i
        acc = acc * x + falling * coef[row, start + p]
    return acc


@njit
def smoothstep_derivative(k: int, tau: float, j: int) -> float:
    """d^j/dτ^j of the C^k smoothstep s_k at τ (0 before τ = 0, 1 after τ = 1).

    For τ > 1/2 the symmetry s(τ) = 1 − s(1 − τ) is used, so the polynomial is always evaluated
    at an argument ≤ 1/2 where its alternating coefficients cancel little.
    """
    if tau <= 0.0:
        return 0.0
    if tau >= 1.0:
        return 1.0 if j == 0 else 0.0
    n = 2 * k + 2
    if tau <= 0.5:
        return _poly_derivative(SMOOTHSTEP_COEFFS, k, 0, n, j, tau)
    mirrored = _poly_derivative(SMOOTHSTEP_COEFFS, k, 0, n, j, 1.0 - tau)
    if j == 0:
        return 1.0 - mirrored
    return mirrored if j % 2 == 1 else -mirrored


@njit
def signal_jet(params: np.ndarray, t: float, order: int, out: np.ndarray) -> None:
    """Write ``out[j, c] = d^j/dt^j`` of component ``c`` at time ``t`` for ``j = 0..order``.

    ``params``: (m, NPAR) float64; ``order`` ≤ MAX_ORDER; ``out``: (≥ order + 1, m) float64.
    Allocates nothing. The sinusoid uses a w^j sin(w t + φ + jπ/2), with the phase shift taken
    exactly by cycling through sin, cos, −sin, −cos.
    """
    signal_jet_inline(params, t, order, out, None)


@njit(inline="always")
def _poly_length(params, c):
    """Component c's number of polynomial coefficients without its trailing zeros."""
    npoly = NPOLY
    while npoly > 0 and params[c, POLY0 + npoly - 1] == 0.0:
        npoly -= 1
    return npoly


@njit
def poly_lengths(params: np.ndarray) -> np.ndarray:
    """Each component's :func:`_poly_length`, (m,) int64: for :func:`signal_jet_inline` at many
    times of one signal, found once instead of at each call."""
    out = np.empty(params.shape[0], dtype=np.int64)
    for c in range(params.shape[0]):
        out[c] = _poly_length(params, c)
    return out


@njit(inline="always")
def signal_jet_inline(params: np.ndarray, t: float, order: int, out: np.ndarray, npolys) -> None:
    """:func:`signal_jet` inlined into its caller: with a constant ``order`` LLVM unrolls the loop
    over the derivatives and picks each one's sin/cos term at compile time (the formation frame,
    evaluated once per step). The same operations in the same order.

    A component with a segment is evaluated by :func:`_segment_jet`, a call: with the segment's
    terms in this loop behind a branch, a component without one (the common case) cost more per
    call (docs/design.md, session 15). ``npolys``: :func:`poly_lengths` of ``params``, or None
    (found here: ≈ 4 ns a component)."""
    m = params.shape[0]
    if params.shape[1] != NPAR:
        raise ParameterError("signal_jet: params must have shape (m, NPAR=17)")
    if order < 0 or order > MAX_ORDER:
        raise ParameterError("signal_jet: order must be in 0..MAX_ORDER=8")
    if out.shape[0] < order + 1 or out.shape[1] != m:
        raise ParameterError("signal_jet: out must have shape (>= order + 1, m)")
    last_arg = math.nan  # the argument of the last sin/cos computed (components often share it)
    sin_arg = 0.0
    cos_arg = 0.0
    for c in range(m):
        amp = params[c, SIN_A]
        omega = params[c, SIN_W]
        if amp != 0.0:  # skip the trigonometry of absent sinusoids (hot path)
            arg = omega * t + params[c, SIN_PHI]
            if arg != last_arg:  # the same argument gives the same values: computed once
                sin_arg = math.sin(arg)
                cos_arg = math.cos(arg)
                last_arg = arg
        # effective number of coefficients: skip trailing zeros (hot path)
        npoly = _poly_length(params, c) if npolys is None else npolys[c]

        if params[c, SEG_DELTA] == 0.0:  # no segment: the loop without its terms (see above)
            omega_j = 1.0  # w^j
            for j in range(order + 1):
                out[j, c] = _poly_sine(params, c, npoly, j, t, amp, omega_j, sin_arg, cos_arg)
                if amp != 0.0:
                    omega_j *= omega
        else:
            _segment_jet(params, c, npoly, t, order, sin_arg, cos_arg, out)


@njit
def _segment_jet(params, c, npoly, t, order, sin_arg, cos_arg, out):
    """Rows 0 … order of component c of :func:`signal_jet_inline` for a component with a segment:
    polynomial, sinusoid and the segment's δ (t1 − t0)^−j s_k^(j)(τ), τ = (t − t0)/(t1 − t0)."""
    amp = params[c, SIN_A]
    omega = params[c, SIN_W]
    delta = params[c, SEG_DELTA]
    duration = params[c, SEG_T1] - params[c, SEG_T0]
    if not duration > 0.0:
        raise ParameterError("signal_jet: segment needs t1 > t0")
    k_float = params[c, SEG_K]
    k = int(k_float)
    if k != k_float or k < 1 or k > MAX_SEG_K:
        raise ParameterError("signal_jet: segment class k must be an integer in 1..6")
    tau = (t - params[c, SEG_T0]) / duration
    omega_j = 1.0  # w^j
    inv_duration_j = 1.0  # (t1 − t0)^−j
    for j in range(order + 1):
        value = _poly_sine(params, c, npoly, j, t, amp, omega_j, sin_arg, cos_arg)
        if amp != 0.0:
            omega_j *= omega
        value += delta * inv_duration_j * smoothstep_derivative(k, tau, j)
        inv_duration_j /= duration
        out[j, c] = value


@njit(inline="always")
def _poly_sine(params, c, npoly, j, t, amp, omega_j, sin_arg, cos_arg):
    """The j-th derivative of component c's polynomial and sinusoid (amp ≠ 0) at t, omega_j = w^j:
    the sinusoid's term w^j sin(w t + φ + jπ/2) by cycling through sin, cos, −sin, −cos."""
    value = _poly_derivative(params, c, POLY0, npoly, j, t)
    if amp != 0.0:  # an absent term adds nothing (hot path)
        quarter = j % 4
        if quarter == 0:
            value += amp * omega_j * sin_arg
        elif quarter == 1:
            value += amp * omega_j * cos_arg
        elif quarter == 2:
            value -= amp * omega_j * sin_arg
        else:
            value -= amp * omega_j * cos_arg
    return value


@njit
def signal_jet_many(params_stack: np.ndarray, t: float, order: int, out: np.ndarray) -> None:
    """Batched :func:`signal_jet`: ``params_stack`` (n, m, NPAR) into ``out`` (n, ≥ order + 1, m)."""
    if out.shape[0] != params_stack.shape[0]:
        raise ParameterError("signal_jet_many: out and params_stack must hold the same number of signals")
    for i in range(params_stack.shape[0]):
        signal_jet(params_stack[i], t, order, out[i])


def signal_jet_array(params: ArrayLike, t: float, order: int) -> np.ndarray:
    """Allocating convenience around :func:`signal_jet`: returns the jet, shape (order + 1, m)."""
    params = np.ascontiguousarray(params, dtype=np.float64)
    if params.ndim != 2 or params.shape[1] != NPAR:
        raise ParameterError(f"params must have shape (m, {NPAR}), got {params.shape}")
    if not 0 <= order <= MAX_ORDER:
        raise ParameterError(f"order must be in 0..{MAX_ORDER}, got {order}")
    out = np.empty((order + 1, params.shape[0]))
    signal_jet(params, float(t), int(order), out)
    return out


# --- validated wrapper ------------------------------------------------------------------------


def _validate_params(params: np.ndarray) -> None:
    """Shapes, finite values, and well-formed segments; errors name the component and slot."""
    if params.ndim != 2 or params.shape[0] < 1 or params.shape[1] != NPAR:
        raise ParameterError(f"Signal.params must have shape (m >= 1, {NPAR}), got {params.shape}")
    bad = np.argwhere(~np.isfinite(params))
    if bad.size:
        c, slot = (int(i) for i in bad[0])
        raise ParameterError(f"Signal.params[{c}, {SLOT_NAMES[slot]}] must be finite, got {params[c, slot]}")
    for c in range(params.shape[0]):
        if params[c, SEG_DELTA] == 0.0:
            continue
        t0, t1, k = params[c, SEG_T0], params[c, SEG_T1], params[c, SEG_K]
        if not t1 > t0:
            raise ParameterError(f"Signal.params[{c}]: segment needs SEG_T1 > SEG_T0, got t0={t0}, t1={t1}")
        if k != int(k) or not 1 <= k <= MAX_SEG_K:
            raise ParameterError(f"Signal.params[{c}, SEG_K] must be an integer in 1..{MAX_SEG_K}, got {k}")


def _roughest_segment(params: np.ndarray) -> tuple[int, int] | None:
    """(k, component) of the present segment with the smallest class, or None without segments."""
    present = [(int(params[c, SEG_K]), c) for c in range(params.shape[0]) if params[c, SEG_DELTA] != 0.0]
    return min(present) if present else None


@dataclass(frozen=True, eq=False)
class Signal:
    """An m-component reference signal in the layout of this module (immutable, validated).

    ``params`` is stored as a read-only float64 copy; ``smoothness`` is the class C^s of the whole
    signal (the smallest segment class k over components, :data:`SMOOTH_INF` without segments).
    """

    params: np.ndarray = field(repr=False)
    description: str = ""
    smoothness: int = field(init=False)

    def __post_init__(self) -> None:
        params = np.array(self.params, dtype=np.float64, copy=True)
        _validate_params(params)
        params.flags.writeable = False
        object.__setattr__(self, "params", params)
        roughest = _roughest_segment(params)
        object.__setattr__(self, "smoothness", SMOOTH_INF if roughest is None else roughest[0])

    @property
    def ncomp(self) -> int:
        """Number of components m."""
        return self.params.shape[0]

    def jet(self, t: float, order: int = 4) -> np.ndarray:
        """Value and derivatives 1..order at time t, shape (order + 1, m)."""
        return signal_jet_array(self.params, t, order)

    def __call__(self, t: float) -> np.ndarray:
        """Value at time t, shape (m,)."""
        return self.jet(t, 0)[0]

    def __add__(self, other: Signal) -> Signal:
        """Sum of two signals with the same m.

        Polynomial coefficients add; each sinusoid and segment slot may be used by at most one
        operand per component (a sum of two sinusoids or two segments has no room in the layout).
        """
        if not isinstance(other, Signal):
            return NotImplemented
        if other.ncomp != self.ncomp:
            raise ParameterError(f"cannot add signals with {self.ncomp} and {other.ncomp} components")
        merged = self.params.copy()
        merged[:, POLY0 : POLY0 + NPOLY] += other.params[:, POLY0 : POLY0 + NPOLY]
        for slot_name, used_if_nonzero, slots in (
            ("sinusoid", SIN_A, _SIN_SLOTS),
            ("segment", SEG_DELTA, _SEG_SLOTS),
        ):
            for c in range(self.ncomp):
                if other.params[c, used_if_nonzero] == 0.0:
                    continue
                if self.params[c, used_if_nonzero] != 0.0:
                    raise ParameterError(
                        f"cannot add {self.description!r} and {other.description!r}: component {c} "
                        f"has a {slot_name} term in both (slot {SLOT_NAMES[used_if_nonzero]})"
                    )
                merged[c, list(slots)] = other.params[c, list(slots)]
        return Signal(merged, f"{self.description} + {other.description}")

    def check_smooth(self, required: int, name: str) -> None:
        """Raise ValueError if the signal is not at least C^required; ``name`` labels the field."""
        roughest = _roughest_segment(self.params)
        if roughest is not None and roughest[0] < required:
            k, c = roughest
            raise ParameterError(
                f"{name}: trajectory is only C^{k}, C^{required} is required (segment k={k} on component {c})"
            )


# --- constructors -----------------------------------------------------------------------------


def _finite_scalar(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f"{name} must be finite, got {value}")
    return value


def _finite_vector(name: str, value: ArrayLike, m: int | None = None) -> np.ndarray:
    """1-D float64 array of length m (any length ≥ 1 if m is None) with finite entries."""
    arr = np.atleast_1d(np.asarray(value, dtype=np.float64))
    if arr.ndim != 1 or arr.size < 1 or (m is not None and arr.size != m):
        expected = f"length {m}" if m is not None else "a non-empty 1-D sequence"
        raise ParameterError(f"{name} must be {expected}, got shape {np.shape(value)}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ParameterError(f"{name}[{bad[0]}] must be finite, got {arr[bad[0]]}")
    return arr


def _empty(m: int) -> np.ndarray:
    return np.zeros((m, NPAR))


def constant(p: ArrayLike) -> Signal:
    """The constant signal p (any number of components; ``constant([psi])`` for a scalar)."""
    p = _finite_vector("constant: p", p)
    params = _empty(p.size)
    params[:, POLY0] = p
    return Signal(params, f"constant {p.tolist()}")


def line(p0: ArrayLike, v: ArrayLike) -> Signal:
    """p0 + v t."""
    p0 = _finite_vector("line: p0", p0)
    v = _finite_vector("line: v", v, p0.size)
    params = _empty(p0.size)
    params[:, POLY0] = p0
    params[:, POLY0 + 1] = v
    return Signal(params, f"line {p0.tolist()} + {v.tolist()} t")


def polynomial(coeffs: ArrayLike) -> Signal:
    """Σ_i coeffs[i] t^i with ``coeffs`` of shape (deg + 1, m), deg ≤ 9."""
    coeffs = np.asarray(coeffs, dtype=np.float64)
    if coeffs.ndim != 2 or not 1 <= coeffs.shape[0] <= NPOLY or coeffs.shape[1] < 1:
        raise ParameterError(
            f"polynomial: coeffs must have shape (deg + 1 <= {NPOLY}, m), got {coeffs.shape}"
        )
    bad = np.argwhere(~np.isfinite(coeffs))
    if bad.size:
        i, c = (int(x) for x in bad[0])
        raise ParameterError(f"polynomial: coeffs[{i}, {c}] must be finite, got {coeffs[i, c]}")
    params = _empty(coeffs.shape[1])
    params[:, POLY0 : POLY0 + coeffs.shape[0]] = coeffs.T
    return Signal(params, f"polynomial of degree {coeffs.shape[0] - 1}")


def sinusoid(amplitude: ArrayLike, omega: ArrayLike, phase: ArrayLike, offset: ArrayLike = 0.0) -> Signal:
    """offset + amplitude sin(omega t + phase), per component (scalars broadcast)."""
    m = np.broadcast_shapes(*(np.shape(np.atleast_1d(x)) for x in (amplitude, omega, phase, offset)))
    if len(m) != 1:
        raise ParameterError(f"sinusoid: arguments must be scalars or 1-D sequences, got broadcast shape {m}")
    fields = {
        name: _finite_vector(f"sinusoid: {name}", np.broadcast_to(np.atleast_1d(value), m))
        for name, value in (("amplitude", amplitude), ("omega", omega), ("phase", phase), ("offset", offset))
    }
    params = _empty(m[0])
    params[:, POLY0] = fields["offset"]
    params[:, SIN_A] = fields["amplitude"]
    params[:, SIN_W] = fields["omega"]
    params[:, SIN_PHI] = fields["phase"]
    return Signal(params, "sinusoid")


def helix(
    center: ArrayLike,
    radius: float,
    omega: float,
    phase: float = 0.0,
    climb: float = 0.0,
    z_amplitude: float = 0.0,
    z_phase: float = 0.0,
) -> Signal:
    """x = cx + r cos(ωt + phase), y = cy + r sin(ωt + phase), z = cz + climb t + z_amplitude sin(ωt + z_phase)."""
    center = _finite_vector("helix: center", center, 3)
    radius = _finite_scalar("helix: radius", radius)
    omega = _finite_scalar("helix: omega", omega)
    phase = _finite_scalar("helix: phase", phase)
    climb = _finite_scalar("helix: climb", climb)
    z_amplitude = _finite_scalar("helix: z_amplitude", z_amplitude)
    z_phase = _finite_scalar("helix: z_phase", z_phase)
    params = _empty(3)
    params[:, POLY0] = center
    params[2, POLY0 + 1] = climb
    params[:, SIN_A] = (radius, radius, z_amplitude)
    params[:, SIN_W] = omega
    params[:, SIN_PHI] = (phase + 0.5 * math.pi, phase, z_phase)  # cos x = sin(x + π/2)
    return Signal(params, f"helix r={radius} ω={omega} climb={climb} z_amplitude={z_amplitude}")


def circle(center: ArrayLike, radius: float, omega: float, phase: float = 0.0) -> Signal:
    """Horizontal circle: :func:`helix` without climb or vertical oscillation."""
    return helix(center, radius, omega, phase)


def thesis_487a() -> Signal:
    """Formation path (4.87a) of the thesis: ρ_f(t) = [cos t, sin t, sin t]ᵀ."""
    return helix((0.0, 0.0, 0.0), 1.0, 1.0, z_amplitude=1.0)


def segment(p0: ArrayLike, p1: ArrayLike, t0: float, t1: float, k: int = 5) -> Signal:
    """Rest-to-rest move from p0 to p1 over [t0, t1] of class C^k; p0 before t0, p1 after t1."""
    p0 = _finite_vector("segment: p0", p0)
    p1 = _finite_vector("segment: p1", p1, p0.size)
    t0 = _finite_scalar("segment: t0", t0)
    t1 = _finite_scalar("segment: t1", t1)
    if not t1 > t0:
        raise ParameterError(f"segment: t1 must be > t0, got t0={t0}, t1={t1}")
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 1 <= k <= MAX_SEG_K:
        raise ParameterError(f"segment: k must be an integer in 1..{MAX_SEG_K}, got {k!r}")
    delta = p1 - p0
    params = _empty(p0.size)
    params[:, POLY0] = p0
    moving = delta != 0.0
    params[moving, SEG_T0] = t0
    params[moving, SEG_T1] = t1
    params[moving, SEG_DELTA] = delta[moving]
    params[moving, SEG_K] = k
    return Signal(params, f"segment C^{k} {p0.tolist()} -> {p1.tolist()} over [{t0}, {t1}] s")


# --- scalar shorthands (m = 1), e.g. for a yaw angle ψ(t) in radians ---------------------------


def scalar_constant(x: float) -> Signal:
    """``constant([x])``."""
    return constant([x])


def scalar_line(x0: float, rate: float) -> Signal:
    """``line([x0], [rate])``."""
    return line([x0], [rate])


def scalar_polynomial(coeffs: Sequence[float]) -> Signal:
    """``polynomial`` of one component from ascending coefficients."""
    return polynomial(np.reshape(np.asarray(coeffs, dtype=np.float64), (-1, 1)))


def scalar_sinusoid(amplitude: float, omega: float, phase: float, offset: float = 0.0) -> Signal:
    """``sinusoid([amplitude], [omega], [phase], [offset])``."""
    return sinusoid([amplitude], [omega], [phase], [offset])


def scalar_segment(x0: float, x1: float, t0: float, t1: float, k: int = 5) -> Signal:
    """``segment([x0], [x1], t0, t1, k)``."""
    return segment([x0], [x1], t0, t1, k)
