"""Validated, frozen parameter objects of a quadrotor and of its controller gains.

Every check raises :class:`ParameterError` (a ``ValueError``) whose message names the field, the
agent and the offending value, before any work starts.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from . import layout as L

__all__ = ["ParameterError", "QuadrotorGains", "QuadrotorParams", "pack_parameters"]


def _where(agent: str | None, name: str) -> str:
    return f"agent '{agent}': {name}" if agent else name


def _finite(agent, name, value) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"{_where(agent, name)}: must be finite, got {value!r}")
    return a


def positive_scalar(agent, name, value) -> float:
    v = float(_finite(agent, name, value))
    if not v > 0:
        raise ParameterError(f"{_where(agent, name)}: must be > 0, got {v!r}")
    return v


def spd_matrix(agent, name, value, symmetric_tol=1e-12) -> np.ndarray:
    """A symmetric positive definite 3×3 matrix from a scalar (×I), a 3-vector (diagonal) or 3×3."""
    a = _finite(agent, name, value)
    if a.ndim == 0:
        a = float(a) * np.eye(3)
    elif a.shape == (3,):
        a = np.diag(a)
    if a.shape != (3, 3):
        raise ParameterError(f"{_where(agent, name)}: must be a scalar, 3 values or 3×3, got shape {a.shape}")
    if not np.allclose(a, a.T, rtol=0.0, atol=symmetric_tol * max(1.0, np.abs(a).max())):
        raise ParameterError(f"{_where(agent, name)}: must be symmetric, got {a.tolist()}")
    ev = np.linalg.eigvalsh(a)
    if not ev.min() > 0:
        raise ParameterError(
            f"{_where(agent, name)}: must be positive definite, got eigenvalues {np.round(ev, 12).tolist()}"
        )
    return a


@dataclass(frozen=True)
class QuadrotorParams:
    """Physical parameters of one quadrotor (thesis (4.1)).

    mass: m (kg) > 0; inertia: J (kg m², body frame), symmetric positive definite (a scalar means
    J = scalar·I, three values a diagonal); g: gravity (m/s², +e3 in NED); f_min: thrust (N) at or
    below which a run stops with a diagnosis.
    """

    mass: float = 1.0
    inertia: np.ndarray = field(default_factory=lambda: np.eye(3))
    g: float = 9.81
    f_min: float = 1e-6
    agent: str | None = None

    def __post_init__(self):
        a = self.agent
        object.__setattr__(self, "mass", positive_scalar(a, "mass", self.mass))
        J = spd_matrix(a, "inertia", self.inertia)
        J.setflags(write=False)
        object.__setattr__(self, "inertia", J)
        object.__setattr__(self, "g", positive_scalar(a, "g", self.g))
        fmin = float(_finite(a, "f_min", self.f_min))
        if fmin < 0:
            raise ParameterError(f"{_where(a, 'f_min')}: must be ≥ 0, got {fmin!r}")
        object.__setattr__(self, "f_min", fmin)


@dataclass(frozen=True)
class QuadrotorGains:
    """Gains of the cascaded controller (4.11), (4.32) corrected.

    k_rho: k_ρ > 0 (1/s²); K_nu: K_ν ≻ 0 (1/s, scalar, diagonal or 3×3); kappa: κ > 0, the scalar
    K_R (docs/thesis-errata.md: a matrix K_R breaks V̇ ≤ 0; "K_R = 0.5 I" means κ = 0.5); k_s: three distinct
    positive weights of ψ(R_e) (2.65); K_omega: K_ω ≻ 0 (N m s); p: order of σ_p (2.55), p ≥ 1.
    """

    k_rho: float = 1.0
    K_nu: np.ndarray = field(default_factory=lambda: np.eye(3))
    kappa: float = 0.5
    k_s: tuple[float, float, float] = (1.0, 2.0, 3.0)
    K_omega: np.ndarray = field(default_factory=lambda: 1.2 * np.eye(3))
    p: float = 1.0
    agent: str | None = None

    def __post_init__(self):
        a = self.agent
        object.__setattr__(self, "k_rho", positive_scalar(a, "k_rho", self.k_rho))
        for name in ("K_nu", "K_omega"):
            M = spd_matrix(a, name, getattr(self, name))
            M.setflags(write=False)
            object.__setattr__(self, name, M)
        object.__setattr__(self, "kappa", positive_scalar(a, "kappa", self.kappa))
        ks = _finite(a, "k_s", self.k_s)
        if ks.shape != (3,):
            raise ParameterError(f"{_where(a, 'k_s')}: must be 3 values, got {self.k_s!r}")
        if not np.all(ks > 0):
            raise ParameterError(f"{_where(a, 'k_s')}: must all be > 0, got {ks.tolist()}")
        if len(set(ks.tolist())) != 3:
            raise ParameterError(
                f"{_where(a, 'k_s')}: must be distinct (Theorem 2.2.3, almost-global stability), got {ks.tolist()}"
            )
        object.__setattr__(self, "k_s", tuple(float(x) for x in ks))
        p = float(_finite(a, "p", self.p))
        if not p >= 1.0:
            raise ParameterError(f"{_where(a, 'p')}: saturation order must be ≥ 1 (2.55), got {p!r}")
        object.__setattr__(self, "p", p)

    def thrust_bound(self) -> float:
        """k_ρ + ‖K_ν‖₂: m times this bounds ‖m u‖ since ‖σ‖ < 1 (docs/thesis-errata.md, (4.19))."""
        return self.k_rho + float(np.linalg.norm(self.K_nu, 2))


def pack_parameters(
    params: list[QuadrotorParams], gains: list[QuadrotorGains], e_max: float, printed: list[int] | None = None
) -> np.ndarray:
    """Pack per-agent parameters into the (n, layout.NP) array of the compiled hot path.

    printed: per-agent layout.PRINTED_* bit flags (negative-control tests only; default 0)."""
    n = len(params)
    if len(gains) != n:
        raise ValueError(f"pack_parameters: {n} parameter sets but {len(gains)} gain sets")
    P = np.zeros((n, L.NP))
    if n == 0:
        return P
    # column by column over the fleet (one Python loop per field, not per agent and field: at
    # n = 1000 the per-agent version took 25 ms, a sixth of a 1000-step bench run)
    J = np.array([q.inertia for q in params], dtype=float).reshape(n, 3, 3)
    P[:, L.P_M] = [q.mass for q in params]
    P[:, L.P_G] = [q.g for q in params]
    P[:, L.P_KRHO] = [k.k_rho for k in gains]
    P[:, L.P_KAPPA] = [k.kappa for k in gains]
    P[:, L.P_PSAT] = [k.p for k in gains]
    P[:, L.P_KS : L.P_KS + 3] = [k.k_s for k in gains]
    P[:, L.P_J : L.P_J + 9] = J.reshape(n, 9)
    P[:, L.P_JINV : L.P_JINV + 9] = np.linalg.inv(J).reshape(n, 9)  # LAPACK per matrix, as one by one
    P[:, L.P_KNU : L.P_KNU + 9] = np.array([k.K_nu for k in gains], dtype=float).reshape(n, 9)
    P[:, L.P_KOM : L.P_KOM + 9] = np.array([k.K_omega for k in gains], dtype=float).reshape(n, 9)
    P[:, L.P_FMIN] = [q.f_min for q in params]
    P[:, L.P_EMAX] = e_max
    P[:, L.P_PRINTED] = 0 if printed is None else printed
    return P
