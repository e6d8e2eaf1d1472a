"""Attitude-aware thrust (issue 13, docs/robust.md): f = ‖h‖ max(0, α)^k with the alignment

  α = e3ᵀ R_dᵀ R_rᵀ R e3 = (R e3)·h/‖h‖         (R_r R_d e3 = R_r f_d = h/‖h‖)

of the body thrust axis with the desired one, and its exact rate

  ‖h‖˙ = h·ḣ/‖h‖,  α̇ = (ḣ·b + h·ḃ)/‖h‖ − α ‖h‖˙/‖h‖,  b = R e3, ḃ = R (ω × e3),
  ḟ = ‖h‖˙ α^k + k ‖h‖ α^(k−1) α̇   (α > 0; f = ḟ = 0 for α ≤ 0).

Order of computation (no algebraic loop): α needs h and R only, so f is known in sweep 1, before
the actual acceleration a = R_fᵀ(ρ̈_r − g e3 + R e3 f/m) that sweep 1 needs; ḟ needs ḣ (sweep 2,
from û̇, which needs a) and ω (state); the jerk needs ḟ; ω̇_d needs ḧ from the jerk. The desired
direction f_d = F/‖F‖ and so R_d, ω_d, ω̇_d do not depend on f at all; nothing needs τ.
k ≥ 1 keeps f continuous; k ≥ 2 also ḟ (and so ω̇_d) at α = 0.
"""

from __future__ import annotations

from .._jit import njit
from ..geometry.vec import col, cross, dot, matvec, norm


@njit(inline="always")
def aligned_thrust(h, R, k):
    """(f, α) for the thrust vector h (N, I), attitude R (body→I) and exponent k ≥ 1."""
    n = norm(h)
    alpha = dot(col(R, 2), h) / n
    f = n * alpha**k if alpha > 0.0 else 0.0
    return f, alpha


@njit(inline="always")
def aligned_thrust_rate(h, hd, R, om, k):
    """(ḟ, α̇) along the closed loop: ḣ (N/s, I), ω (rad/s, body)."""
    n = norm(h)
    nd = dot(h, hd) / n
    b = col(R, 2)
    bd = matvec(R, cross(om, (0.0, 0.0, 1.0)))
    alpha = dot(b, h) / n
    alphad = (dot(hd, b) + dot(h, bd)) / n - alpha * nd / n
    if not alpha > 0.0:
        return 0.0, alphad
    ak1 = alpha ** (k - 1.0)
    return nd * ak1 * alpha + k * n * ak1 * alphad, alphad
