"""The planar virtual structure (3.19)–(3.22), (3.58) and the flatness of the reference unicycle
(3.12)–(3.15) with the corrections of docs/thesis-errata.md.

Planar vectors are handled as complex numbers z = x + i y (an exact representation of R²; the
dataset and every public result use real (…, 2) arrays): a rotation R(φ) ∈ SO(2) (3.1) acts as
multiplication by e^{iφ}, Rᵀ by e^{−iφ}, and S̄(ω) z = i ω z (2.15). Jets are arrays (K+1, …):
row k holds the k-th time derivative.

Virtual structure (3.20): ρ_{i,r} = ρ_f + R_f p_i with R_f = e^{iφ_f}; its derivatives (3.22),
(3.58) by the Leibniz rule ρ_{i,r}^(k) = ρ_f^(k) + Σ_j C(k, j) R_f^(j) p_i^(k−j), and
R_f^(k+1) = Σ_j C(k, j) R_f^(j) (i φ_f^(k−j+1)) from Ṙ_f = R_f S̄(ω_f), ω_f = φ̇_f.

Flatness (valid while v_r > 0): with w = ẋ_r + i ẏ_r = v_r e^{iφ_r}, d/dt log w = ẇ/w = v̇_r/v_r + i ω_r,
so with ζ = ẇ/w, ζ̇ = ẅ/w − ζ², ζ̈ = w⃛/w − 3ẅẇ/w² + 2ζ³:

- φ_r = atan2(ẏ_r, ẋ_r) (3.13b), v_r = ‖ρ̇_r‖ (3.14a);
- ω_r = Im ζ = (ẋÿ − ẏẍ)/v² ((3.13c), (3.14b) corrected: docs/thesis-errata.md, numerator sign);
- ω̇_r = Im ζ̇ = (ẋy⃛ − ẏx⃛)/v² − 2(ẋÿ − ẏẍ)(ẋẍ + ẏÿ)/v⁴ ((3.15b) corrected: docs/thesis-errata.md);
- ω̈_r = Im ζ̈ (needs ρ_r⁽⁴⁾, (3.58));
- v̇_r = v Re ζ (3.15a), v̈_r = v̇ Re ζ + v Re ζ̇, v⃛_r = v̈ Re ζ + 2v̇ Re ζ̇ + v Re ζ̈;
- f_r = m v̇_r (3.12b), ḟ_r = m v̈_r, f̈_r = m v⃛_r ((3.52c), (3.57c) corrected: scalars; the print's
  m ρ⃛_r is a vector), τ_r = J ω̇_r (3.12d).

docs/thesis-errata.md (3.12): f_r is not bounded away from 0 — it is exactly 0 on a constant-speed circle such
as (3.86) — so no f_r > 0 condition is imposed; the condition that flatness needs is v_r > 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..reference.signals import signal_jet_array

__all__ = [
    "NPOS",
    "PlanarReference",
    "as_complex",
    "as_real",
    "formation_jets",
    "planar_flatness",
    "reference_jets",
    "rotation_jet",
]

#: derivative rows of positions: value … 4th derivative (3.58)
NPOS = 5
_BINOM = np.array(
    [[1, 0, 0, 0, 0], [1, 1, 0, 0, 0], [1, 2, 1, 0, 0], [1, 3, 3, 1, 0], [1, 4, 6, 4, 1]], dtype=float
)


def as_complex(xy: np.ndarray) -> np.ndarray:
    """(…, 2) real → (…) complex x + i y."""
    xy = np.asarray(xy, dtype=float)
    return xy[..., 0] + 1j * xy[..., 1]


def as_real(z: np.ndarray) -> np.ndarray:
    """(…) complex → (…, 2) real (x, y)."""
    z = np.asarray(z)
    return np.stack([z.real, z.imag], axis=-1)


def rotation_jet(phi_jet: np.ndarray) -> np.ndarray:
    """R(φ(t)) and its derivatives as complex numbers e^{iφ} …, from the jet of φ (K+1, …).

    R^(k+1) = Σ_j C(k, j) R^(j) (i φ^(k−j+1)) (Ṙ = R S̄(φ̇), Theorem 2.1.1 on SO(2)). Returns (K+1, …)."""
    phi_jet = np.asarray(phi_jet, dtype=float)
    K = phi_jet.shape[0] - 1
    E = np.empty(phi_jet.shape, dtype=complex)
    E[0] = np.exp(1j * phi_jet[0])
    for k in range(K):
        acc = np.zeros(phi_jet.shape[1:], dtype=complex)
        for j in range(k + 1):
            acc = acc + _BINOM[k, j] * E[j] * (1j * phi_jet[k - j + 1])
        E[k + 1] = acc
    return E


def formation_jets(formation, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ρ_f … ρ_f⁽⁴⁾ (NPOS,) complex (m, I), φ_f … φ_f⁽⁴⁾ (NPOS,) (rad) and R_f … R_f⁽⁴⁾ (NPOS,)
    complex, at time t (s). ω_f = φ_f[1] (rad/s)."""
    rf = signal_jet_array(formation.rho_f.params, t, NPOS - 1)
    psi = signal_jet_array(formation.psi.params, t, NPOS - 1)[:, 0]
    return rf[:, 0] + 1j * rf[:, 1], psi, rotation_jet(psi)


def reference_jets(rho_f: np.ndarray, R_f: np.ndarray, p: np.ndarray) -> np.ndarray:
    """ρ_{i,r}^(k) = ρ_f^(k) + Σ_j C(k, j) R_f^(j) p_i^(k−j), (3.20), (3.22a–c), (3.58).

    rho_f, R_f: (NPOS, …) complex jets; p: (NPOS, …, n) complex jets of the shape vectors (m, in F)
    (``…``: optional leading axes such as time). Returns (NPOS, …, n) complex (m, I)."""
    rho_f = np.asarray(rho_f)[..., None]
    R_f = np.asarray(R_f)[..., None]
    out = np.empty(np.broadcast_shapes(p.shape, rho_f.shape), dtype=complex)
    for k in range(NPOS):
        acc = rho_f[k] + 0.0 * p[0]
        for j in range(k + 1):
            acc = acc + _BINOM[k, j] * R_f[j] * p[k - j]
        out[k] = acc
    return out


@dataclass(frozen=True)
class PlanarReference:
    """The reference unicycle of every agent at one time (arrays (n,), SI units).

    rho (NPOS, n) complex: ρ_r … ρ_r⁽⁴⁾ (m, I); phi: φ_r (rad, in (−π, π]); v: v_r … v⃛_r (4, n)
    (m/s, m/s², …); omega: ω_r, ω̇_r, ω̈_r (3, n) (rad/s, …); f: f_r, ḟ_r, f̈_r (3, n) (N, N/s, …);
    tau: τ_r = J ω̇_r (n,) (N m); H: e^{iφ_r} (n,) complex, R_r (3.13b)."""

    rho: np.ndarray
    phi: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    f: np.ndarray
    tau: np.ndarray
    H: np.ndarray


def planar_flatness(rho_jet: np.ndarray, m: np.ndarray, J: np.ndarray) -> PlanarReference:
    """Flatness of (3.12) from ρ_r … ρ_r⁽⁴⁾ ((NPOS, n) complex): see the module docstring.

    m (kg), J (kg m²): (n,). Valid while v_r > 0; at v_r = 0 the results are not finite (the
    caller checks v_r > formation.v_min before the run)."""
    rho_jet = np.asarray(rho_jet)
    w, wd, wdd, wddd = rho_jet[1], rho_jet[2], rho_jet[3], rho_jet[4]
    with np.errstate(divide="ignore", invalid="ignore"):
        z = wd / w
        zd = wdd / w - z * z
        zdd = wddd / w - 3.0 * wdd * wd / (w * w) + 2.0 * z**3
        v = np.abs(w)
        vd = v * z.real
        vdd = vd * z.real + v * zd.real
        vddd = vdd * z.real + 2.0 * vd * zd.real + v * zdd.real
    vj = np.stack([v, vd, vdd, vddd])
    om = np.stack([z.imag, zd.imag, zdd.imag])
    H = np.where(v > 0, w / np.where(v > 0, v, 1.0), 1.0 + 0j)
    return PlanarReference(rho=rho_jet, phi=np.angle(w), v=vj, omega=om, f=m * vj[1:], tau=J * om[1], H=H)
