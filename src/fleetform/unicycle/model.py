"""Typed, validated description of a unicycle simulation (thesis Chapter 3): robots, the planar
virtual structure, the coupling graph and the integration settings.

Every dataclass is frozen and validates itself in ``__post_init__`` where the check needs only its
own fields; :func:`fleetform.unicycle.run.check` adds the checks that need the whole scenario (the
reference over the horizon, the graph, the initial state against the controller). Each check raises
:class:`~fleetform.errors.ParameterError` with the field, the agent and the value.

Planar conventions (docs/unicycle.md): vectors are (x, y) in metres; the plane is the x–y plane of
the NED frame I of the quadrotors, so a heading φ is the yaw about +z (from x towards y), and
R(φ) = [[cos φ, −sin φ], [sin φ, cos φ]] (3.1) maps the body frame B_i to I.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..coupling.graph import Coupling
from ..errors import ParameterError
from ..reference import signals as sig
from ..sim.model import FleetScenario
from ..vehicles.params import _finite, _where, positive_scalar

__all__ = [
    "REALISATIONS",
    "InitialErrors",
    "InitialState",
    "PlanarFormation",
    "UnicycleAgent",
    "UnicycleController",
    "UnicycleGains",
    "UnicycleIntegration",
    "UnicycleParams",
    "UnicycleScenario",
]

#: how the virtual input is realised by (f, τ) (docs/unicycle.md, docs/thesis-errata.md R1/R2):
#: ``backstepping`` (R1: f along the body axis, ω as the virtual input of the lateral part, the
#: SO(2) heading law (3.59) of Theorem 2.2.2 on the desired heading R_d with Ṙ_d = R_d S̄(ω_d));
#: ``offaxle`` (R2: the point p = ρ + d R e1, whose acceleration has the invertible input matrix
#: diag(1/m, d/J); the heading is internal dynamics)
REALISATIONS = ("backstepping", "offaxle")


def _vec2(agent, name, value) -> tuple[float, float]:
    a = _finite(agent, name, value)
    if a.shape != (2,):
        raise ParameterError(f"{_where(agent, name)}: must be 2 values (x, y), got {value!r}")
    return float(a[0]), float(a[1])


def _scalar(agent, name, value) -> float:
    a = _finite(agent, name, value)
    if a.shape != ():
        raise ParameterError(f"{_where(agent, name)}: must be one number, got {value!r}")
    return float(a)


def spd2(agent, name, value) -> np.ndarray:
    """A symmetric positive definite 2×2 matrix from a scalar (×I), 2 values (diagonal) or 2×2."""
    a = _finite(agent, name, value)
    if a.ndim == 0:
        a = float(a) * np.eye(2)
    elif a.shape == (2,):
        a = np.diag(a)
    if a.shape != (2, 2):
        raise ParameterError(f"{_where(agent, name)}: must be a scalar, 2 values or 2×2, got shape {a.shape}")
    if not np.allclose(a, a.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(a).max())):
        raise ParameterError(f"{_where(agent, name)}: must be symmetric, got {a.tolist()}")
    ev = np.linalg.eigvalsh(a)
    if not ev.min() > 0:
        raise ParameterError(
            f"{_where(agent, name)}: must be positive definite, got eigenvalues {ev.tolist()}"
        )
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class UnicycleParams:
    """Physical parameters of one differential-drive unicycle (3.9)–(3.11).

    mass: m (kg) > 0; inertia: J (kg m²) > 0 about the vertical axis through the centre of mass;
    wheel_base: b (m) > 0, the lever arm of each wheel about the centre, τ = (F_R − F_L) b (3.10b),
    so the track width is 2b; wheel_radius: r_w (m) > 0, converts wheel forces to wheel torques
    (N m) and the body speeds to wheel speeds (rad/s) in the recorded data; wheel_force_max:
    F_max (N) > 0, each wheel force is limited to |F_L|, |F_R| ≤ F_max (the realised forces are
    clipped there and the run reports it).
    """

    mass: float = 1.0
    inertia: float = 1.0
    wheel_base: float = 0.5
    wheel_radius: float = 0.1
    wheel_force_max: float = 100.0
    agent: str | None = None

    def __post_init__(self):
        a = self.agent
        for name in ("mass", "inertia", "wheel_base", "wheel_radius", "wheel_force_max"):
            v = getattr(self, name)
            if isinstance(v, bool) or np.ndim(v) != 0:
                raise ParameterError(f"{_where(a, 'params.' + name)}: must be one number, got {v!r}")
            object.__setattr__(self, name, positive_scalar(a, "params." + name, v))


@dataclass(frozen=True)
class UnicycleGains:
    """Gains of the position loop (3.25)/(3.72) and of the heading law (3.59).

    k_rho: k_ρ > 0 (1/s², a scalar: Proposition 3.2.1 needs it, "K_ρ = 5 I" in (3.89) means 5);
    K_nu: K_ν ≻ 0 (1/s; scalar, 2 values or 2×2); c_R: c_{i,R} > 0 (N m) and c_omega: c_{i,ω} > 0
    (N m s) of Theorem 2.2.2; p: order of the radial saturation σ_p (2.55), p ≥ 1, or None for the
    linear virtual input (3.25) as printed (then the thesis coupling law reduces exactly to the
    uncoupled one, docs/thesis-errata.md Findings).
    """

    k_rho: float = 1.0
    K_nu: np.ndarray = field(default_factory=lambda: np.eye(2))
    c_R: float = 1.0
    c_omega: float = 1.0
    p: float | None = 1.0
    agent: str | None = None

    def __post_init__(self):
        a = self.agent
        object.__setattr__(
            self, "k_rho", positive_scalar(a, "gains.k_rho", _scalar(a, "gains.k_rho", self.k_rho))
        )
        object.__setattr__(self, "K_nu", spd2(a, "gains.K_nu", self.K_nu))
        for name in ("c_R", "c_omega"):
            v = _scalar(a, "gains." + name, getattr(self, name))
            object.__setattr__(self, name, positive_scalar(a, "gains." + name, v))
        if self.p is not None:
            p = _scalar(a, "gains.p", self.p)
            if not p >= 1.0:
                raise ParameterError(
                    f"{_where(a, 'gains.p')}: saturation order must be ≥ 1 (2.55), got {p!r}"
                )
            object.__setattr__(self, "p", p)

    def input_bound(self) -> float:
        """k_ρ + ‖K_ν‖₂ (m/s²): bounds ‖u‖ of (3.25) with σ_p since ‖σ_p‖ < 1 (inf if linear)."""
        if self.p is None:
            return math.inf
        return self.k_rho + float(np.linalg.norm(self.K_nu, 2))


@dataclass(frozen=True)
class InitialState:
    """Initial physical state of one robot: ρ (m, I), heading φ (rad), forward speed v (m/s),
    rate ω (rad/s); phi_e (rad): the initial heading error φ_e of R_e = R_dᵀR_rᵀR (3.44a), which
    sets the initial desired heading R_d of the backstepping realisation (ignored by ``offaxle``)."""

    rho: tuple = (0.0, 0.0)
    phi: float = 0.0
    v: float = 1.0
    omega: float = 0.0
    phi_e: float = 0.0

    def validate(self, agent: str) -> None:
        _vec2(agent, "initial.rho", self.rho)
        for name in ("phi", "v", "omega", "phi_e"):
            _scalar(agent, "initial." + name, getattr(self, name))


@dataclass(frozen=True)
class InitialErrors:
    """Initial state given by error coordinates at t = 0, as the thesis does in (3.88).

    rho_e (m) and nu_e (m/s): (3.23) in the formation frame F, ρ_e = R_fᵀ(ρ_r − ρ),
    ν_e = R_fᵀ(ρ̇_r − R v e1); they fix ρ, v = ‖ρ̇‖ and the heading φ = atan2(ρ̇) (the no-side-slip
    constraint (3.4) ties the heading to the velocity: forward driving, v > 0); phi_e (rad): heading
    error of R_e = R_dᵀR_rᵀR (3.44a) — it fixes the initial desired heading R_d of the backstepping
    realisation; omega_e (rad/s): ω_e = ω − ω_r − ω_d (3.44b) (for ``offaxle``, with ω_d = 0:
    ω = ω_r + ω_e (3.16d), and phi_e is not used)."""

    rho_e: tuple = (0.0, 0.0)
    nu_e: tuple = (0.0, 0.0)
    phi_e: float = 0.0
    omega_e: float = 0.0

    def validate(self, agent: str) -> None:
        _vec2(agent, "initial.rho_e", self.rho_e)
        _vec2(agent, "initial.nu_e", self.nu_e)
        for name in ("phi_e", "omega_e"):
            _scalar(agent, "initial." + name, getattr(self, name))


@dataclass(frozen=True)
class UnicycleAgent:
    """One robot: a name, parameters, gains, its shape vector p_i(t) (m, in F, a 2-component signal,
    C⁴ for (3.58)) and its initial state."""

    name: str
    params: UnicycleParams = field(default_factory=UnicycleParams)
    gains: UnicycleGains = field(default_factory=UnicycleGains)
    shape: sig.Signal = field(default_factory=lambda: sig.constant((0.0, 0.0)))
    initial: InitialState | InitialErrors = field(default_factory=InitialState)


@dataclass(frozen=True)
class PlanarFormation:
    """The planar virtual structure (3.19)–(3.20): ρ_f(t) (m, I, 2 components) and the formation
    heading φ_f(t) (rad, 1 component), R_f = R(φ_f) maps F to I, Ṙ_f = R_f S̄(ω_f), ω_f = φ̇_f.

    v_min (m/s) > 0: every reference speed v_{i,r} = ‖ρ̇_{i,r}‖ must exceed it over the horizon
    (flatness (3.13)–(3.15) needs v_r > 0: the reference heading is undefined at v_r = 0);
    min_separation (m) ≥ 0: two references closer than this at a checked time are rejected."""

    rho_f: sig.Signal = field(
        default_factory=lambda: sig.sinusoid([1.0, 1.0], [1.0, 1.0], [0.5 * math.pi, 0.0])
    )
    psi: sig.Signal = field(default_factory=lambda: sig.scalar_line(0.0, 1.0))
    v_min: float = 1e-3
    min_separation: float = 0.05


@dataclass(frozen=True)
class UnicycleController:
    """How the virtual input is realised (``realisation``, see :data:`REALISATIONS`) and, for
    ``offaxle``, the distance d (m) > 0 of the controlled point ahead of the axle centre."""

    realisation: str = "backstepping"
    offaxle_distance: float = 0.2

    def __post_init__(self):
        if self.realisation not in REALISATIONS:
            raise ParameterError(
                f"controller.realisation: unknown {self.realisation!r}, expected one of {list(REALISATIONS)}"
            )
        d = self.offaxle_distance
        if isinstance(d, bool) or not (isinstance(d, int | float) and math.isfinite(d) and d > 0):
            raise ParameterError(f"controller.offaxle_distance: must be a finite number > 0 (m), got {d!r}")


@dataclass(frozen=True)
class UnicycleIntegration:
    """Fixed-step RK4 with the controller evaluated at every stage (the continuous-time closed
    loop, so the heading identity V(t) − V(0) + ∫c_ω ω_e² dt = 0 holds to the integrator's error).

    dt (s) > 0; duration (s) ≥ dt; record_every: store every k-th step; e_max (m): a position error
    ‖ρ_e‖ above it is declared divergence; check_samples: reference samples of :func:`check`;
    v_eps (m/s) > 0: |v| below it stops a backstepping run (its ω_d = e2ᵀRᵀa_d / v is singular at
    v = 0); on_wheel_saturation: ``"clip"`` (wheel forces are clipped at ±F_max and the run reports
    it) or ``"stop"`` (the run stops with a diagnosis at the first demand beyond F_max)."""

    dt: float = 2e-3
    duration: float = 15.0
    record_every: int = 5
    e_max: float = 1e3
    check_samples: int = 2001
    v_eps: float = 1e-3
    on_wheel_saturation: str = "clip"

    def validate(self) -> None:
        for name in ("dt", "duration", "e_max", "v_eps"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ParameterError(f"integration.{name}: must be finite and > 0, got {v!r}")
        for name in ("record_every", "check_samples"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, int) and v >= 1):
                raise ParameterError(f"integration.{name}: must be an integer ≥ 1, got {v!r}")
        if self.check_samples < 2:
            raise ParameterError(f"integration.check_samples: must be ≥ 2, got {self.check_samples!r}")
        if self.duration < self.dt:
            raise ParameterError(f"integration.duration: must be ≥ dt = {self.dt}, got {self.duration!r}")
        if self.on_wheel_saturation not in ("clip", "stop"):
            raise ParameterError(
                f"integration.on_wheel_saturation: must be 'clip' or 'stop', got {self.on_wheel_saturation!r}"
            )


@dataclass(frozen=True)
class UnicycleScenario(FleetScenario):
    """A complete unicycle simulation: robots, the planar formation, the coupling (law and graph,
    :class:`fleetform.coupling.graph.Coupling`; law ``none`` for independent robots), the
    realisation of the virtual input and the integration settings."""

    agents: tuple[UnicycleAgent, ...]
    formation: PlanarFormation = field(default_factory=PlanarFormation)
    coupling: Coupling = field(default_factory=Coupling)
    controller: UnicycleController = field(default_factory=UnicycleController)
    integration: UnicycleIntegration = field(default_factory=UnicycleIntegration)
    name: str = "custom-unicycle"
    description: str = ""
    seed: int = 0

    @property
    def n(self) -> int:
        return len(self.agents)
