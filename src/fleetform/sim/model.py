"""Typed, validated description of a quadrotor simulation: agents, formation, disturbances and
integration settings. The scenario files of the command line are parsed into these objects.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..control.robust import RobustOptions
from ..control.safety import SafetyFilter
from ..coupling.graph import Coupling
from ..geometry.rotations import matrix_from_rpy
from ..reference import signals as sig
from ..vehicles.params import ParameterError, QuadrotorGains, QuadrotorParams, _finite, _where
from .limits import STEP_COUNT_MAX

_EYE3 = np.eye(3)


@dataclass(frozen=True)
class InitialState:
    """Initial state of one quadrotor: ρ (m, I), ν (m/s, body), attitude as roll/pitch/yaw (rad,
    R = R_z(ψ)R_y(θ)R_x(φ), (2.2) corrected) or a rotation matrix R (body→inertial), ω (rad/s, body).
    """

    rho: tuple = (0.0, 0.0, 0.0)
    nu: tuple = (0.0, 0.0, 0.0)
    rpy: tuple = (0.0, 0.0, 0.0)
    R: np.ndarray | None = None
    omega: tuple = (0.0, 0.0, 0.0)

    def rotation(self) -> np.ndarray:
        return (
            np.asarray(self.R, dtype=float) if self.R is not None else matrix_from_rpy(np.asarray(self.rpy))
        )

    def validate(self, agent: str) -> None:
        for name in ("rho", "nu", "rpy", "omega"):
            v = _finite(agent, f"initial.{name}", getattr(self, name))
            if v.shape != (3,):
                raise ParameterError(
                    f"{_where(agent, 'initial.' + name)}: must be 3 values, got {getattr(self, name)!r}"
                )
        if self.R is not None:
            R = _finite(agent, "initial.R", self.R)
            # |RᵀR − I| ≤ 1e-9 + 1e-5 |I| entrywise: np.allclose(RᵀR, I, atol=1e-9) for a finite R, written out
            # (a sweep validates 10⁵ initial attitudes before any work)
            if (
                R.shape != (3, 3)
                or not (np.abs(R.T @ R - _EYE3) <= 1e-9 + 1e-5 * _EYE3).all()
                or np.linalg.det(R) < 0
            ):
                raise ParameterError(f"{_where(agent, 'initial.R')}: not a rotation matrix, got {R.tolist()}")


def initial_rotations(initials) -> np.ndarray:
    """R (n, 3, 3) of a sequence of InitialState: R where given, else R(φ, θ, ψ) (2.2) of every
    other one in one vectorized call (the same numbers as :meth:`InitialState.rotation`, tested)."""
    out = np.empty((len(initials), 3, 3))
    by_rpy = [k for k, s in enumerate(initials) if s.R is None]
    for k, s in enumerate(initials):
        if s.R is not None:
            out[k] = np.asarray(s.R, dtype=float)
    if by_rpy:
        out[by_rpy] = matrix_from_rpy(np.array([initials[k].rpy for k in by_rpy], dtype=float))
    return out


@dataclass(frozen=True)
class Disturbance:
    """External force F (N, inertial I) and torque τ (N m, body) on one agent, active on
    t_on ≤ t < t_off (t_off = inf: constant)."""

    force: tuple = (0.0, 0.0, 0.0)
    torque: tuple = (0.0, 0.0, 0.0)
    t_on: float = 0.0
    t_off: float = float("inf")


@dataclass(frozen=True)
class Agent:
    """One quadrotor: a name, physical parameters, gains, its shape vector p_i(t) (m, in F) and its
    initial state."""

    name: str
    params: QuadrotorParams = field(default_factory=QuadrotorParams)
    gains: QuadrotorGains = field(default_factory=QuadrotorGains)
    shape: sig.Signal = field(default_factory=lambda: sig.constant((0.0, 0.0, 0.0)))
    initial: InitialState = field(default_factory=InitialState)
    disturbance: Disturbance | None = None
    #: integral action, attitude-aware thrust, plant mass error (issue 13); None: all off
    robust: RobustOptions | None = None
    #: layout.PRINTED_* bit flags: reproduce printed (wrong) thesis forms. Negative-control tests only.
    printed_forms: int = 0
    #: rotors, mixer and on-board saturation (vehicles/hardware.HardwareConfig); None: ideal f, τ (4.1)
    hardware: object | None = None

    @property
    def plant_mass(self) -> float:
        """The simulated vehicle's mass (kg): ``robust.plant_mass`` where set, else ``params.mass``
        (which the controller uses): what the rotors must lift."""
        m = None if self.robust is None else self.robust.plant_mass
        return self.params.mass if m is None else m


@dataclass(frozen=True)
class Formation:
    """The virtual structure (4.40)–(4.41): ρ_f(t) (m, I), R_f(t) = exp(ψ(t) S(axis)).

    min_separation (m): two agents' references ρ_{i,r}, ρ_{j,r} closer than this at any checked
    time are rejected before the run (a shape that makes the fleet collide on its reference)."""

    rho_f: sig.Signal = field(default_factory=lambda: sig.constant((0.0, 0.0, 0.0)))
    psi: sig.Signal = field(default_factory=lambda: sig.constant((0.0,)))
    axis: tuple = (0.0, 0.0, 1.0)
    min_separation: float = 0.1


@dataclass(frozen=True)
class Integration:
    """Fixed-step RK4. dt (s) > 0; duration (s) > 0; control: ``"zoh"`` (the controller runs every
    ``hold`` steps and is held) or ``"continuous"`` (evaluated at every RK4 stage); record_every:
    store every k-th step; e_max: position error (m) declared divergence."""

    dt: float = 1e-3
    duration: float = 20.0
    control: str = "zoh"
    hold: int = 1
    record_every: int = 10
    e_max: float = 1e3
    check_samples: int = 2001
    allow_thrust_margin: bool = False

    def validate(self) -> None:
        for name in ("dt", "duration", "e_max"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and np.isfinite(v) and v > 0):
                raise ParameterError(f"integration.{name}: must be finite and > 0, got {v!r}")
        if self.control not in ("zoh", "continuous"):
            raise ParameterError(f"integration.control: must be 'zoh' or 'continuous', got {self.control!r}")
        for name in ("hold", "record_every", "check_samples"):
            v = getattr(self, name)
            if not (isinstance(v, int) and 1 <= v <= STEP_COUNT_MAX):  # the compiled loop's int64
                raise ParameterError(f"integration.{name}: must be an integer in 1 … 2**63 − 1, got {v!r}")
        if self.duration < self.dt:
            raise ParameterError(f"integration.duration: must be ≥ dt = {self.dt}, got {self.duration!r}")


class FleetScenario:
    """What every scenario kind (quadrotor, unicycle) offers: the law and the agents' names."""

    @property
    def law(self) -> str:
        """The coupling law's name (``coupling.law``)."""
        return self.coupling.law

    @property
    def names(self) -> list[str]:
        return [a.name for a in self.agents]


@dataclass(frozen=True)
class Scenario(FleetScenario):
    """A complete simulation: agents, formation, coupling (law and graph; law ``none`` for
    independent agents), integration settings and a seed (for scenarios that draw random initial
    states)."""

    agents: tuple[Agent, ...]
    formation: Formation = field(default_factory=Formation)
    integration: Integration = field(default_factory=Integration)
    coupling: Coupling = field(default_factory=Coupling)
    name: str = "custom"
    description: str = ""
    seed: int = 0
    #: a measured run (sim/measured.SensingConfig): the controller acts on estimates; None: perfect state
    sensing: object | None = None
    #: the safety filter on û (issue 13, control/safety.py); None: off
    safety: SafetyFilter | None = None
    #: ground-station settings, a fleetform.station.network.NetworkConfig (``[network]``), or None
    network: object = None
