"""Per-agent robustness options of the quadrotor controller (issue 13, docs/robust.md): integral
action (:mod:`fleetform.control.integral`), attitude-aware thrust (:mod:`fleetform.control.thrust`)
and, for studies, a plant whose mass differs from the controller's model.

Every option is off by default, and an agent with every option off runs the thesis controller
bit for bit (the state keeps NX = 19 columns unless some agent integrates).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..vehicles import layout as L
from ..vehicles.params import ParameterError, _finite, _where


@dataclass(frozen=True)
class RobustOptions:
    """Robustness options of one agent.

    k_i: integral gain (m/s²) ≥ 0; the estimated disturbance acceleration is D̂ = −k_i σ_p(ξ), so
      ‖D̂‖ < k_i. A constant unmodelled acceleration D is cancelled with zero steady offset when
      ‖D‖ < k_i ‖σ_p(ξ_max)‖ = k_i ξ_max/(1 + ξ_max^(2p))^(1/(2p)) (what D̂ reaches inside the free
      region; beyond it the anti-windup term balances a nonzero error). 0: off.
    gamma: integration rate γ (1/s) > 0. Near ξ = 0 the position loop is
      s³ + K_ν s² + k_ρ s + γ k_i: for scalar gains it needs K_ν k_ρ > γ k_i (Routh).
    xi_max: ξ_max (m) > 0: radius inside which the integrator is a pure integral ξ̇ = γ(ρ_r − ρ).
    xi_band: anti-windup band w (m) > 0: ‖ξ‖ ≤ ξ_max + w holds for all t once it holds.
    thrust_alignment: exponent k of the attitude-aware thrust f = ‖h‖ max(0, α)^k (α: alignment of
      the body thrust axis with the desired one); 0: off (the thesis f = ‖h‖); else k ≥ 1.
    plant_mass: mass (kg) of the simulated vehicle when it differs from ``params.mass``, which is
      then only the controller's belief; None: the same.
    plant_feels_estimate: tests only (not in scenario files): the simulated plant also feels the
      estimated force m D̂, so that it is the controller's certainty-equivalence model, for which the
      analytic ω_d, ω̇_d must match finite differences exactly.
    """

    k_i: float = 0.0
    gamma: float = 0.2
    xi_max: float = 5.0
    xi_band: float = 1.0
    thrust_alignment: float = 0.0
    plant_mass: float | None = None
    plant_feels_estimate: bool = False
    agent: str | None = None

    def __post_init__(self):
        a = self.agent
        for name in ("k_i", "gamma", "xi_max", "xi_band", "thrust_alignment"):
            object.__setattr__(self, name, float(_finite(a, f"robust.{name}", getattr(self, name))))
        if not self.k_i >= 0.0:
            raise ParameterError(f"{_where(a, 'robust.k_i')}: must be ≥ 0 (0: off), got {self.k_i!r}")
        if not self.gamma > 0.0:
            raise ParameterError(
                f"{_where(a, 'robust.gamma')}: integration rate must be > 0, got {self.gamma!r}"
            )
        for name in ("xi_max", "xi_band"):
            if not getattr(self, name) > 0.0:
                raise ParameterError(
                    f"{_where(a, 'robust.' + name)}: integrator bound must be > 0, got {getattr(self, name)!r}"
                )
        k = self.thrust_alignment
        if not (k == 0.0 or k >= 1.0):
            raise ParameterError(
                f"{_where(a, 'robust.thrust_alignment')}: must be 0 (off) or ≥ 1 (f continuous), got {k!r}"
            )
        if self.plant_mass is not None:
            m = float(_finite(a, "robust.plant_mass", self.plant_mass))
            if not m > 0.0:
                raise ParameterError(f"{_where(a, 'robust.plant_mass')}: must be > 0, got {m!r}")
            object.__setattr__(self, "plant_mass", m)

    @property
    def integrates(self) -> bool:
        return self.k_i > 0.0


def state_width(options) -> int:
    """Columns of the packed state: NX, or NX_ROBUST if some agent integrates."""
    return L.NX_ROBUST if any(o is not None and o.integrates for o in options) else L.NX


def pack_robust(P: np.ndarray, options) -> None:
    """Write each agent's options (None: all off) into its P columns 47..62 (in place)."""
    for i, o in enumerate(options):
        if o is None:
            continue
        P[i, L.P_KI] = o.k_i
        P[i, L.P_XIRATE] = o.gamma
        P[i, L.P_XIMAX] = o.xi_max
        P[i, L.P_XIBAND] = o.xi_band
        P[i, L.P_ALIGN] = o.thrust_alignment
        P[i, L.P_M_PLANT] = 0.0 if o.plant_mass is None else o.plant_mass
        P[i, L.P_PLANT_EST] = 1.0 if o.plant_feels_estimate else 0.0


def estimate_bounds(options, masses) -> np.ndarray:
    """Per agent m k_i (N): the most thrust the integral action can add (‖D̂‖ < k_i)."""
    return np.array([m * (o.k_i if o is not None else 0.0) for o, m in zip(options, masses, strict=True)])
