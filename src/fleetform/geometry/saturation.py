"""The radial saturation σ_p of thesis (2.55), with its first and second time derivatives along a
curve and its potential V_σ.

σ_p(x) = x / (1 + (xᵀx)^p)^(1/(2p)) = φ(s) x with s = xᵀx, φ(s) = (1 + s^p)^(−1/(2p)), p ≥ 1
(docs/thesis-errata.md (2.55): p need not be an integer, but σ must be radial — a componentwise saturation
breaks the cancellation ρᵀS(ω_f)σ(ρ) = 0 of (4.14)). ‖σ_p(x)‖ < 1 for all x.

Along a curve x(t): ṡ = 2xᵀẋ, s̈ = 2(ẋᵀẋ + xᵀẍ),
σ̇ = φ ẋ + φ' ṡ x,  σ̈ = φ ẍ + 2 φ' ṡ ẋ + (φ'' ṡ² + φ' s̈) x.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from .vec import dot


@njit(inline="always")
def _phi_derivs(s, p):
    """φ(s), φ'(s), φ''(s) for φ(s) = (1 + s^p)^(−1/(2p)); s ≥ 0.

    p = 1 (the thesis's gains): φ = r, φ' = −r³/2, φ'' = 3r⁵/4 with r = 1/√(1 + s), one square
    root and one division instead of three ``pow`` calls (within 8 ulp of them, tested;
    docs/design.md bounds the change of whole runs)."""
    if p == 1.0:
        r = 1.0 / np.sqrt(1.0 + s)
        r3 = r * r * r
        return r, -0.5 * r3, 0.75 * r3 * r * r
    sp = s**p
    base = 1.0 + sp
    phi = base ** (-0.5 / p)
    g = base ** (-0.5 / p - 1.0)  # (1 + s^p)^(−(2p+1)/(2p))
    sp1 = s ** (p - 1.0)  # s^(p−1)
    dphi = -0.5 * sp1 * g
    # φ'' = −½[(p−1) s^(p−2) g + s^(p−1) g'],  g' = −(2p+1)/2 · s^(p−1) (1+s^p)^(−(2p+1)/(2p) − 1)
    if s == 0.0:
        # s = 0 with p > 1: the first term's contribution to σ̈ is multiplied by x ṡ² = O(|x|³)
        # and vanishes, so 0 is the limit that σ̈ needs
        t1 = 0.0
    else:
        t1 = (p - 1.0) * s ** (p - 2.0) * g
    gd = -(2.0 * p + 1.0) * 0.5 * sp1 * base ** (-0.5 / p - 2.0)
    ddphi = -0.5 * (t1 + sp1 * gd)
    return phi, dphi, ddphi


@njit(inline="always")
def sigma(x, p):
    """σ_p(x) of (2.55) for a 3-tuple x (p = 1: one square root, as in :func:`_phi_derivs`)."""
    s = dot(x, x)
    phi = 1.0 / np.sqrt(1.0 + s) if p == 1.0 else (1.0 + s**p) ** (-0.5 / p)
    return (phi * x[0], phi * x[1], phi * x[2])


@njit(inline="always")
def sigma_jet(x, xd, xdd, p):
    """σ_p(x(t)) and its first two time derivatives, given x, ẋ, ẍ (3-tuples)."""
    s = dot(x, x)
    sd = 2.0 * dot(x, xd)
    sdd = 2.0 * (dot(xd, xd) + dot(x, xdd))
    phi, dphi, ddphi = _phi_derivs(s, p)
    a = dphi * sd
    sig = (phi * x[0], phi * x[1], phi * x[2])
    sigd = (phi * xd[0] + a * x[0], phi * xd[1] + a * x[1], phi * xd[2] + a * x[2])
    b = ddphi * sd * sd + dphi * sdd
    sigdd = (
        phi * xdd[0] + 2.0 * a * xd[0] + b * x[0],
        phi * xdd[1] + 2.0 * a * xd[1] + b * x[1],
        phi * xdd[2] + 2.0 * a * xd[2] + b * x[2],
    )
    return sig, sigd, sigdd


def sigma_potential(x: np.ndarray, p: float) -> np.ndarray:
    """V_σ(x) with ∇V_σ = σ_p (Definition 2.2.1): V_σ = ½ ∫₀^{xᵀx} φ(s) ds.

    Closed form: ½ S ₂F₁(1/(2p), 1/p; 1 + 1/p; −S^p) with S = xᵀx. x: (..., 3) → (...).
    """
    from scipy import special  # imported on use (slow to import; not needed by the hot path)

    S = np.sum(np.asarray(x, dtype=float) ** 2, axis=-1)
    return 0.5 * S * special.hyp2f1(0.5 / p, 1.0 / p, 1.0 + 1.0 / p, -(S**p))


def sigma_array(x: np.ndarray, p: float) -> np.ndarray:
    """σ_p on an array (..., 3) (NumPy, for analysis and tests)."""
    x = np.asarray(x, dtype=float)
    S = np.sum(x**2, axis=-1, keepdims=True)
    return x * (1.0 + S**p) ** (-0.5 / p)
