"""A mass estimate from the integrator (issue 13, docs/robust.md "Mass errors").

The controller's certainty-equivalence model is ρ̈ = g e3 − b f/m_c + D̂ (b = R e3, NED, m_c the
mass it believes); the plant is ρ̈ = g e3 − b f/m_p + F/m_p with an unmodelled force F. At an
equilibrium of the integrator (ξ̇ = 0, ρ = ρ_r) the two agree, so D̂ = b f (1/m_c − 1/m_p) + F/m_p.
Attributing the component of D̂ along the thrust axis to the mass gives

    1/m̂ = 1/m_c − (D̂·b)/f,

exact when F·b = 0. A force with a component along the thrust axis cannot be told from a mass
error at one equilibrium (a vertical push and a heavier vehicle need the same thrust); a horizontal
push F tilts b by θ with tan θ = ‖F‖/(m g) in hover, so F·b = ‖F‖ sin θ and
m̂ = m_p (1 + (‖F‖/(m_p g))²): a bias of the square of the push ratio.
"""

from __future__ import annotations

import numpy as np


def mass_from_estimate(m_c, D_hat, b, f):
    """m̂ (n,) kg from the believed mass m_c (n,) kg, the estimate D̂ (n, 3) m/s² (I), the body
    thrust axis b = R e3 (n, 3) and the thrust f (n,) N, all at an equilibrium of the integrator."""
    m_c = np.asarray(m_c, dtype=float)
    return 1.0 / (1.0 / m_c - np.einsum("ij,ij->i", np.asarray(D_hat, float), np.asarray(b, float)) / f)
