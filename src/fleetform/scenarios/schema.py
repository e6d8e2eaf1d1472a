"""The schema of scenario files (TOML): pydantic v2 models, one per table, with every field's
type, unit, default and meaning; the reference page generated from them is
:func:`fleetform.scenarios.schema_docs.render_docs` (``docs/scenario-files.md``).

The models check what one field can check on its own: its type (strict: ``"1.0"`` is not a
number, ``1.0`` is not an integer, ``true`` is neither), finiteness and range, vector lengths and
unknown keys (``extra = "forbid"``). What needs several fields or the physics is checked where it
already lives, after the objects are built: :mod:`fleetform.scenarios.files` (names, edges,
signals, the dataclasses' own validation) and :func:`fleetform.sim.run.check` (K̃ singular,
thrust margins, separation).

Fields left out of a file take the library's defaults (the dataclasses of
:mod:`fleetform.sim.model`, :mod:`fleetform.vehicles.params`, :mod:`fleetform.coupling.graph`);
this module reads the documented defaults from those classes, so the page cannot drift from them.
A field of an agent's ``params``/``gains`` left out falls back to ``[defaults.params]`` /
``[defaults.gains]`` first.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from ..control.robust import RobustOptions
from ..control.safety import SafetyFilter
from ..coupling.graph import Coupling
from ..reference import signals as sig
from ..sim.limits import STEP_COUNT_MAX
from ..sim.model import Disturbance, Formation, InitialState, Integration, Scenario
from ..unicycle import model as U
from ..vehicles.params import QuadrotorGains, QuadrotorParams
from .schema_base import (  # noqa: F401 (Check and NAME_PATTERN are public here)
    NAME_PATTERN,
    Check,
    F,
    Matrix,
    NonNegative,
    Number,
    Positive,
    SignalSpec,
    Values,
    Vec2,
    Vec3,
    _doc_default,
    _fail,
    _is_number,
    _Model,
    _numbers,
)
from .schema_sensing import HardwareModel, ImuModel, LocalizationModel, ObserverModel, SensingModel

__all__ = [
    "GRAPHS",
    "NAME_PATTERN",
    "SIGNAL_KINDS",
    "TABLES",
    "UNICYCLE_TABLES",
    "VEHICLES",
    "AgentModel",
    "Check",
    "CouplingModel",
    "DefaultsModel",
    "DisturbanceModel",
    "EdgeModel",
    "FormationModel",
    "GainsModel",
    "InitialModel",
    "IntegrationModel",
    "ParamsModel",
    "ScenarioModel",
    "UnicycleAgentModel",
    "UnicycleControllerModel",
    "UnicycleDefaultsModel",
    "UnicycleFormationModel",
    "UnicycleGainsModel",
    "UnicycleInitialModel",
    "UnicycleIntegrationModel",
    "UnicycleParamsModel",
    "UnicycleScenarioModel",
    "all_fields",
]

#: the compact graph form of [coupling] (:meth:`fleetform.coupling.graph.Coupling.uniform`)
GRAPHS = ("path", "ring", "complete", "star")
#: the values of the top-level key ``vehicle``, which selects the schema (left out: the first)
VEHICLES = ("quadrotor", "unicycle")


# --- tables ---------------------------------------------------------------------------------------


class IntegrationModel(_Model):
    """`[integration]`: fixed-step RK4 (:class:`fleetform.sim.model.Integration`)."""

    dt: Positive = F("RK4 step", "s", lib=(Integration, "dt"))
    duration: Positive = F("simulated time; must be ≥ dt", "s", lib=(Integration, "duration"))
    control: Literal["zoh", "continuous"] = F(
        '"zoh": the controller runs every `hold` steps and is held; "continuous": evaluated at every RK4 stage',
        lib=(Integration, "control"),
    )
    hold: Annotated[Any, Check("integer", lo=1, hi=STEP_COUNT_MAX)] = F(
        "steps the zoh controller output is held", "steps", lib=(Integration, "hold")
    )
    record_every: Annotated[Any, Check("integer", lo=1, hi=STEP_COUNT_MAX)] = F(
        "store every k-th step in the result (a measured run: every ⌊k / control period⌋-th control instant)",
        "steps",
        lib=(Integration, "record_every"),
    )
    e_max: Positive = F(
        "position error declared divergence (the run stops with a diagnosis)", "m", lib=(Integration, "e_max")
    )
    check_samples: Annotated[Any, Check("integer", ge=1)] = F(
        "times on [0, duration] at which `check` scans the reference (thrust, tilt, separation)",
        lib=(Integration, "check_samples"),
    )
    allow_thrust_margin: bool = F(
        "run even if the sufficient thrust condition (4.19) fails (docs/thesis-errata.md)",
        lib=(Integration, "allow_thrust_margin"),
    )


class FormationModel(_Model):
    """`[formation]`: the virtual structure (4.40)–(4.41), ρ_f(t) and R_f(t) = exp(ψ(t) S(axis))."""

    rho_f: SignalSpec = F("formation path ρ_f(t) in I (NED), 3 components, C⁴", "m", lib=(Formation, "rho_f"))
    psi: SignalSpec = F(
        "rotation angle ψ(t) of R_f about `axis`, 1 component, C⁴", "rad", lib=(Formation, "psi")
    )
    axis: Vec3 = F("rotation axis of R_f (normalised; non-zero)", lib=(Formation, "axis"))
    min_separation: NonNegative = F(
        "two agents' references closer than this at a checked time are rejected (0: off)",
        "m",
        lib=(Formation, "min_separation"),
    )


class EdgeModel(_Model):
    """An element of `[[coupling.edges]]`: an undirected edge with gains k̃_ρ, k̃_ν (4.62)."""

    a: Annotated[Any, Check("name")] = F("one end (an agent's name)")
    b: Annotated[Any, Check("name")] = F("the other end (an agent's name)")
    k_rho: NonNegative = F("position coupling gain k̃_ρ", "1")
    k_nu: NonNegative = F("velocity coupling gain k̃_ν", "1", default=None, show="k_rho")


class CouplingModel(_Model):
    """`[coupling]`: the law and its graph: `edges` listed, or `graph` + `k` (all edges of a path,
    ring, complete or star graph over the agents in file order; the star's centre is the first)."""

    law: Literal["none", "thesis", "consensus"] = F(
        '"none": independent agents (edges, if given, are accepted and unused; check says so); "thesis": (4.62)–(4.73) corrected; "consensus": the edge-potential law '
        "(docs/thesis-errata.md Findings)",
        lib=(Coupling, "law"),
    )
    max_condition: Annotated[Any, Check("number", gt=1)] = F(
        "K̃ with a larger 2-norm condition number is rejected as (nearly) singular (thesis law)",
        lib=(Coupling, "max_condition"),
    )
    edges: list[EdgeModel] = F("the edges, each pair once", default=None, show="[] (no edges)")
    graph: Literal["path", "ring", "complete", "star"] = F(
        "instead of `edges`: every edge of this graph over the agents in file order", default=None, show="—"
    )
    k: NonNegative = F("with `graph`: k̃_ρ of every edge", "1", default=None, show="— (required with graph)")
    k_nu: NonNegative = F("with `graph`: k̃_ν of every edge", "1", default=None, show="k")


class ParamsModel(_Model):
    """`[agents.params]` and `[defaults.params]`: the quadrotor (thesis (4.1))."""

    mass: Positive = F("mass m", "kg", lib=(QuadrotorParams, "mass"))
    inertia: Matrix = F(
        "inertia J in the body frame, symmetric positive definite (a number means J = number·I, "
        "3 numbers a diagonal)",
        "kg m²",
        lib=(QuadrotorParams, "inertia"),
    )
    g: Positive = F("gravity (along +e3, NED)", "m/s²", lib=(QuadrotorParams, "g"))
    f_min: NonNegative = F(
        "thrust at or below which a run stops with a diagnosis", "N", lib=(QuadrotorParams, "f_min")
    )


class GainsModel(_Model):
    """`[agents.gains]` and `[defaults.gains]`: the cascaded controller (4.11), (4.32) corrected."""

    k_rho: Positive = F("position gain k_ρ", "1/s²", lib=(QuadrotorGains, "k_rho"))
    K_nu: Matrix = F(
        "velocity gain K_ν ≻ 0 (number ×I, diagonal or 3×3)", "1/s", lib=(QuadrotorGains, "K_nu")
    )
    kappa: Positive = F(
        "attitude gain κ, the scalar K_R (docs/thesis-errata.md: “K_R = 0.5 I” means κ = 0.5)",
        "N m",
        lib=(QuadrotorGains, "kappa"),
    )
    k_s: Annotated[Any, Check("vector", length=3)] = F(
        "weights of ψ(R_e) (2.65): three distinct positive numbers", "1", lib=(QuadrotorGains, "k_s")
    )
    K_omega: Matrix = F("angular velocity gain K_ω ≻ 0", "N m s", lib=(QuadrotorGains, "K_omega"))
    p: Annotated[Any, Check("number", ge=1)] = F(
        "order of the saturation σ_p (2.55)", lib=(QuadrotorGains, "p")
    )


class DefaultsModel(_Model):
    """`[defaults]`: params and gains every agent gets unless its own table sets the field, and the
    hardware of every agent without its own `[agents.hardware]`."""

    params: ParamsModel = F("defaults of every agent's `params`", default=None, show="library defaults")
    gains: GainsModel = F("defaults of every agent's `gains`", default=None, show="library defaults")
    hardware: HardwareModel = F(
        "the `hardware` of every agent without its own table (which replaces it whole)", default=None,
        show="none: ideal f, τ (4.1)",
    )  # fmt: skip


class InitialModel(_Model):
    """`[agents.initial]`: the initial state (4.83)."""

    rho: Vec3 = F("position ρ in I (NED)", "m", lib=(InitialState, "rho"))
    nu: Vec3 = F("velocity ν in the body frame", "m/s", lib=(InitialState, "nu"))
    rpy: Vec3 = F(
        "roll, pitch, yaw: R = R_z(yaw) R_y(pitch) R_x(roll) ((2.2) corrected); not with `R`",
        "rad",
        lib=(InitialState, "rpy"),
    )
    R: Annotated[Any, Check("rows")] = F(
        "attitude as a rotation matrix (body → I), instead of `rpy`", default=None, show="— (from rpy)"
    )
    omega: Vec3 = F("angular velocity ω in the body frame", "rad/s", lib=(InitialState, "omega"))


class DisturbanceModel(_Model):
    """`[agents.disturbance]`: an external force and torque, active on t_on ≤ t < t_off."""

    force: Vec3 = F("force F in I (NED)", "N", lib=(Disturbance, "force"))
    torque: Vec3 = F("torque τ in the body frame", "N m", lib=(Disturbance, "torque"))
    t_on: Number = F("start", "s", lib=(Disturbance, "t_on"))
    t_off: Annotated[Any, Check("t_off")] = F('end, > t_on; "inf": constant', "s", default=None, show='"inf"')


class RobustModel(_Model):
    """`[agents.robust]`: integral action, attitude-aware thrust, plant mass error (docs/robust.md)."""

    k_i: NonNegative = F("integral gain k_i, bound of the estimated disturbance; 0: off", "m/s²",
                         lib=(RobustOptions, "k_i"))  # fmt: skip
    gamma: Positive = F("integration rate γ of ξ̇ = γ(ρ_r − ρ)", "1/s", lib=(RobustOptions, "gamma"))
    xi_max: Positive = F("radius of the free integrator ξ", "m", lib=(RobustOptions, "xi_max"))
    xi_band: Positive = F("anti-windup band: ‖ξ‖ ≤ xi_max + xi_band", "m", lib=(RobustOptions, "xi_band"))
    thrust_alignment: NonNegative = F(
        "exponent k of the thrust ‖h‖ max(0, α)^k; 0: the thesis f = ‖h‖, else ≥ 1",
        lib=(RobustOptions, "thrust_alignment"),
    )
    plant_mass: Positive = F("mass of the simulated vehicle if not params.mass", "kg", default=None,
                             show="params.mass")  # fmt: skip


class SafetyModel(_Model):
    """`[safety]`: the CBF safety filter on û of all agents (docs/robust.md)."""

    radius: Positive = F("horizontal radius r of each protected region", "m", lib=(SafetyFilter, "radius"))
    height: Positive = F("vertical half-height c ≥ r (downwash)", "m", lib=(SafetyFilter, "height"))
    k0: Positive = F("CBF gain k0 of B̈ + k1 Ḃ + k0 B ≥ 0", "1/s²", lib=(SafetyFilter, "k0"))
    k1: Positive = F("CBF gain k1", "1/s", lib=(SafetyFilter, "k1"))
    horizon: Positive = F("pairs farther apart are left out of the QP", "m", lib=(SafetyFilter, "horizon"))
    thrust_fraction: Positive = F(
        "ū_i = thrust_fraction · f_r^min/m − k_i bounds ‖û'_i‖", lib=(SafetyFilter, "thrust_fraction")
    )
    active_tol: Positive = F("multiplier above which a row is active", lib=(SafetyFilter, "active_tol"))
    enabled: bool = F("false: run without the filter (same records)", lib=(SafetyFilter, "enabled"))


class AgentModel(_Model):
    """`[[agents]]`: one quadrotor; the agents' order is the order of K̃'s rows."""

    name: Annotated[Any, Check("name")] = F("unique name (letters, digits, _ and -)")
    params: ParamsModel = F(
        "physical parameters", default=None, show="[defaults.params], else library defaults"
    )
    gains: GainsModel = F("controller gains", default=None, show="[defaults.gains], else library defaults")
    shape: SignalSpec = F(
        "shape vector p_i(t) in F (4.40b), 3 components, C⁴", "m", default=None, show="[0.0, 0.0, 0.0]"
    )
    initial: InitialModel = F("initial state", default=None, show="at rest at the origin, level")
    disturbance: DisturbanceModel = F("external force and torque", default=None, show="none")
    robust: RobustModel = F("robustness options (issue 13)", default=None, show="all off")
    hardware: HardwareModel = F(
        "rotors, mixer, on-board saturation", default=None, show="[defaults.hardware], else ideal f, τ (4.1)"
    )


_VEHICLE_DOC = (
    'the kind of scenario, which selects the schema of the file: "quadrotor" or "unicycle" (see '
    "Unicycle files)"
)


#: the top-level seed: a label, read by no run
_SEED_DOC = (
    "a label kept with the scenario and its result (attribute `seed`); no run reads it: a measured "
    "run's noise is drawn from `sensing.seed` (recorded as `sensing_seed`), a sweep from its own "
    "`seed`, and a study drawn at build time (robust-inverted's attitudes) records here the seed it "
    "was drawn with, so changing it redraws nothing"
)


class ScenarioModel(_Model):
    """The top level of a scenario file."""

    vehicle: Literal["quadrotor", "unicycle"] = F(_VEHICLE_DOC, default=None, show='"quadrotor"')
    name: str = F("scenario name", default=None, show="the file's stem")
    description: str = F("one line for listings and results", lib=(Scenario, "description"))
    seed: Annotated[Any, Check("integer", ge=0)] = F(_SEED_DOC, lib=(Scenario, "seed"))
    integration: IntegrationModel = F("integration settings", default=None, show="library defaults")
    formation: FormationModel = F("the formation reference", default=None, show="library defaults")
    coupling: CouplingModel = F("coupling law and graph", default=None, show='law "none"')
    defaults: DefaultsModel = F("params/gains shared by all agents", default=None, show="none")
    agents: list[AgentModel] = F("the quadrotors, at least one", min_length=1)
    safety: SafetyModel = F("the safety filter on û", default=None, show="off")
    network: dict = F("ground station and links (docs/station.md)", default=None, show="none")
    sensing: SensingModel = F("what the controller sees (Appendix A)", default=None, show="the true state")


# --- unicycle tables (vehicle = "unicycle") -------------------------------------------------------


class UnicycleIntegrationModel(_Model):
    """`[integration]` of a unicycle file: fixed-step RK4 with the controller evaluated at every stage
    (:class:`fleetform.unicycle.model.UnicycleIntegration`)."""

    dt: Positive = F("RK4 step", "s", lib=(U.UnicycleIntegration, "dt"))
    duration: Positive = F("simulated time; must be ≥ dt", "s", lib=(U.UnicycleIntegration, "duration"))
    record_every: Annotated[Any, Check("integer", ge=1)] = F(
        "store every k-th step in the result", "steps", lib=(U.UnicycleIntegration, "record_every")
    )
    e_max: Positive = F(
        "position error ‖ρ_e‖ declared divergence (the run stops with a diagnosis)",
        "m",
        lib=(U.UnicycleIntegration, "e_max"),
    )
    check_samples: Annotated[Any, Check("integer", ge=2)] = F(
        "times on [0, duration] at which `check` scans the reference (speed, wheel forces, separation)",
        lib=(U.UnicycleIntegration, "check_samples"),
    )
    v_eps: Positive = F(
        "a speed |v| below this stops a backstepping run (ω_d = e2ᵀRᵀa_d / v is singular at v = 0)",
        "m/s",
        lib=(U.UnicycleIntegration, "v_eps"),
    )
    on_wheel_saturation: Literal["clip", "stop"] = F(
        '"clip": wheel forces beyond ±wheel_force_max are clipped and the run reports it; "stop": the run '
        "stops with a diagnosis at the first such demand",
        lib=(U.UnicycleIntegration, "on_wheel_saturation"),
    )


class UnicycleFormationModel(_Model):
    """`[formation]` of a unicycle file: the planar virtual structure (3.19)–(3.20), ρ_f(t) and the
    formation heading φ_f(t), R_f = R(φ_f)."""

    rho_f: SignalSpec = F(
        "formation path ρ_f(t) in the plane (x, y), 2 components, C⁴", "m", lib=(U.PlanarFormation, "rho_f")
    )
    psi: SignalSpec = F("formation heading φ_f(t), 1 component, C⁴", "rad", lib=(U.PlanarFormation, "psi"))
    v_min: Positive = F(
        "every reference speed v_r = ‖ρ̇_r‖ must exceed this over the run (flatness (3.13)–(3.15))",
        "m/s",
        lib=(U.PlanarFormation, "v_min"),
    )
    min_separation: NonNegative = F(
        "two robots' references closer than this at a checked time are rejected (0: off)",
        "m",
        lib=(U.PlanarFormation, "min_separation"),
    )


class UnicycleControllerModel(_Model):
    """`[controller]`: how the virtual input is realised by the force and torque (docs/unicycle.md,
    docs/thesis-errata.md R1/R2)."""

    realisation: Literal["backstepping", "offaxle"] = F(
        '"backstepping": f along the body axis and the SO(2) heading law (3.59) (R1); "offaxle": the point '
        "`offaxle_distance` ahead of the axle is controlled, the heading is internal dynamics (R2)",
        lib=(U.UnicycleController, "realisation"),
    )
    offaxle_distance: Positive = F(
        "distance d of the controlled point ahead of the axle centre (offaxle only)",
        "m",
        lib=(U.UnicycleController, "offaxle_distance"),
    )


class UnicycleParamsModel(_Model):
    """`[agents.params]` and `[defaults.params]` of a unicycle file: the differential-drive robot
    (3.9)–(3.11)."""

    mass: Positive = F("mass m", "kg", lib=(U.UnicycleParams, "mass"))
    inertia: Positive = F("inertia J about the vertical axis", "kg m²", lib=(U.UnicycleParams, "inertia"))
    wheel_base: Positive = F(
        "lever arm b of each wheel about the centre, τ = (F_R − F_L) b (the track is 2b)",
        "m",
        lib=(U.UnicycleParams, "wheel_base"),
    )
    wheel_radius: Positive = F(
        "wheel radius (wheel torques and speeds in the results)", "m", lib=(U.UnicycleParams, "wheel_radius")
    )
    wheel_force_max: Positive = F(
        "limit F_max of each wheel force, |F_L|, |F_R| ≤ F_max",
        "N",
        lib=(U.UnicycleParams, "wheel_force_max"),
    )


class UnicycleGainsModel(_Model):
    """`[agents.gains]` and `[defaults.gains]` of a unicycle file: the position loop (3.25)/(3.72)
    and the heading law (3.59)."""

    k_rho: Positive = F(
        "position gain k_ρ (a scalar: Proposition 3.2.1)", "1/s²", lib=(U.UnicycleGains, "k_rho")
    )
    K_nu: Annotated[Any, Check("matrix2")] = F(
        "velocity gain K_ν ≻ 0 (number ×I, 2 numbers diagonal or 2×2)", "1/s", lib=(U.UnicycleGains, "K_nu")
    )
    c_R: Positive = F("heading gain c_R of Theorem 2.2.2", "N m", lib=(U.UnicycleGains, "c_R"))
    c_omega: Positive = F("rate gain c_ω of Theorem 2.2.2", "N m s", lib=(U.UnicycleGains, "c_omega"))
    p: Annotated[Any, Check("order", ge=1)] = F(
        'order of the saturation σ_p (2.55); "linear": the linear virtual input (3.25) as printed',
        lib=(U.UnicycleGains, "p"),
    )


class UnicycleDefaultsModel(_Model):
    """`[defaults]` of a unicycle file: params and gains every robot gets unless its own table sets
    the field."""

    params: UnicycleParamsModel = F(
        "defaults of every robot's `params`", default=None, show="library defaults"
    )
    gains: UnicycleGainsModel = F("defaults of every robot's `gains`", default=None, show="library defaults")


class UnicycleInitialModel(_Model):
    """`[agents.initial]` of a unicycle file, in one of two forms: the state (`rho`, `phi`, `v`,
    `omega`; :class:`fleetform.unicycle.model.InitialState`) or the tracking errors at t = 0 as in
    (3.88) (`rho_e`, `nu_e`, `omega_e`; :class:`fleetform.unicycle.model.InitialErrors`), not both;
    `phi_e` belongs to both. A table with neither (only `phi_e`, or empty) is the state form."""

    rho: Vec2 = F("state form: position ρ (x, y)", "m", lib=(U.InitialState, "rho"))
    phi: Number = F("state form: heading φ (from x towards y)", "rad", lib=(U.InitialState, "phi"))
    v: Number = F("state form: forward speed v", "m/s", lib=(U.InitialState, "v"))
    omega: Number = F("state form: heading rate ω", "rad/s", lib=(U.InitialState, "omega"))
    rho_e: Vec2 = F(
        "error form: position error ρ_e = R_fᵀ(ρ_r − ρ) (3.23), in F", "m", lib=(U.InitialErrors, "rho_e")
    )
    nu_e: Vec2 = F(
        "error form: velocity error ν_e = R_fᵀ(ρ̇_r − R v e1), in F (fixes v and φ: no side slip)",
        "m/s",
        lib=(U.InitialErrors, "nu_e"),
    )
    omega_e: Number = F(
        "error form: rate error ω_e = ω − ω_r − ω_d (3.44b)", "rad/s", lib=(U.InitialErrors, "omega_e")
    )
    phi_e: Number = F(
        "heading error φ_e of R_e = R_dᵀR_rᵀR (3.44a): sets the initial desired heading (backstepping)",
        "rad",
        lib=(U.InitialState, "phi_e"),
    )


class UnicycleAgentModel(_Model):
    """`[[agents]]` of a unicycle file: one robot; the agents' order is the order of K̃'s rows."""

    name: Annotated[Any, Check("name")] = F("unique name (letters, digits, _ and -)")
    params: UnicycleParamsModel = F(
        "physical parameters", default=None, show="[defaults.params], else library defaults"
    )
    gains: UnicycleGainsModel = F(
        "controller gains", default=None, show="[defaults.gains], else library defaults"
    )
    shape: SignalSpec = F(
        "shape vector p_i(t) in F (3.20), 2 components, C⁴", "m", default=None, show="[0.0, 0.0]"
    )
    initial: UnicycleInitialModel = F(
        "initial state or initial errors", default=None, show="at the origin, heading 0, v = 1 m/s"
    )


class UnicycleScenarioModel(_Model):
    """The top level of a unicycle scenario file."""

    vehicle: Literal["unicycle"] = F(_VEHICLE_DOC)
    name: str = F("scenario name", default=None, show="the file's stem")
    description: str = F("one line for listings and results", lib=(U.UnicycleScenario, "description"))
    seed: Annotated[Any, Check("integer", ge=0)] = F(_SEED_DOC, lib=(U.UnicycleScenario, "seed"))
    integration: UnicycleIntegrationModel = F("integration settings", default=None, show="library defaults")
    formation: UnicycleFormationModel = F("the formation reference", default=None, show="library defaults")
    coupling: CouplingModel = F("coupling law and graph", default=None, show='law "none"')
    controller: UnicycleControllerModel = F(
        "realisation of the virtual input", default=None, show="library defaults"
    )
    defaults: UnicycleDefaultsModel = F("params/gains shared by all robots", default=None, show="none")
    agents: list[UnicycleAgentModel] = F("the robots, at least one", min_length=1)


# --- signals ------------------------------------------------------------------------------------


class _SignalModel(_Model):
    description: str = F("label of the signal (results and messages)", default=None, show="from the kind")


class ConstantSignal(_SignalModel):
    """`kind = "constant"`: p (a bare number or array means the same)."""

    kind: Literal["constant"] = F("")
    value: Values = F("the constant p", "m or rad")


class LineSignal(_SignalModel):
    """`kind = "line"`: p0 + v t."""

    kind: Literal["line"] = F("")
    p0: Values = F("value at t = 0", "m or rad")
    v: Values = F("rate, as many components as p0", "m/s or rad/s")


class PolynomialSignal(_SignalModel):
    """`kind = "polynomial"`: Σ_i coeffs[i] t^i, degree ≤ 9."""

    kind: Literal["polynomial"] = F("")
    coeffs: Annotated[Any, Check("poly")] = F(
        "rows c0, c1, …: row i is the vector coefficient of t^i (all rows of equal length)", "m/sⁱ"
    )


class SinusoidSignal(_SignalModel):
    """`kind = "sinusoid"`: offset + amplitude sin(omega t + phase), per component."""

    kind: Literal["sinusoid"] = F("")
    amplitude: Values = F("amplitude a", "m or rad")
    omega: Values = F("angular frequency w", "rad/s")
    phase: Values = F("phase φ", "rad", default=0.0, show="0")
    offset: Values = F("offset", "m or rad", default=0.0, show="0")


class HelixSignal(_SignalModel):
    """`kind = "helix"`: x = cx + r cos(ωt + phase), y = cy + r sin(ωt + phase),
    z = cz + climb t + z_amplitude sin(ωt + z_phase)."""

    kind: Literal["helix"] = F("")
    center: Vec3 = F("centre", "m")
    radius: Number = F("radius r", "m")
    omega: Number = F("angular rate ω", "rad/s")
    phase: Number = F("phase", "rad", default=0.0, show="0")
    climb: Number = F("vertical rate", "m/s", default=0.0, show="0")
    z_amplitude: Number = F("vertical oscillation amplitude", "m", default=0.0, show="0")
    z_phase: Number = F("vertical oscillation phase", "rad", default=0.0, show="0")


class CircleSignal(_SignalModel):
    """`kind = "circle"`: a horizontal circle (helix without climb or vertical oscillation)."""

    kind: Literal["circle"] = F("")
    center: Vec3 = F("centre", "m")
    radius: Number = F("radius r", "m")
    omega: Number = F("angular rate ω", "rad/s")
    phase: Number = F("phase", "rad", default=0.0, show="0")


class Thesis487aSignal(_SignalModel):
    """`kind = "thesis_487a"`: the formation path (4.87a), ρ_f(t) = [cos t, sin t, sin t]."""

    kind: Literal["thesis_487a"] = F("")


class SegmentSignal(_SignalModel):
    """`kind = "segment"`: a rest-to-rest move of class C^k from p0 to p1 over [t0, t1]."""

    kind: Literal["segment"] = F("")
    p0: Values = F("value before t0", "m or rad")
    p1: Values = F("value after t1, as many components as p0", "m or rad")
    t0: Number = F("start", "s")
    t1: Number = F("end, > t0", "s")
    k: Annotated[Any, Check("integer", lo=1, hi=sig.MAX_SEG_K)] = F(
        "smoothness class (C^k); the reference needs k ≥ 4", default=5, show="5"
    )


class TermsSignal(_SignalModel):
    """`kind = "terms"`: the exact parameter table of :mod:`fleetform.reference.signals`, one row per
    component: Σ c_i t^i + a sin(w t + φ) + δ s_k((t − t0)/(t1 − t0)). What `save` writes when no
    friendlier form reproduces a signal bit for bit."""

    kind: Literal["terms"] = F("")
    poly: Annotated[Any, Check("poly")] = F(
        "per component: c0, c1, … (up to c9)", "m/sⁱ", default=None, show="0"
    )
    sin: Annotated[Any, Check("table_rows", length=3)] = F(
        "per component: a, w, φ", "m, rad/s, rad", default=None, show="0"
    )
    segment: Annotated[Any, Check("table_rows", length=4)] = F(
        "per component: t0, t1, δ, k (δ = 0: no segment)", "s, s, m, 1", default=None, show="0"
    )


#: kind → model of the signal table
SIGNAL_KINDS: dict[str, type[_SignalModel]] = {
    "constant": ConstantSignal,
    "line": LineSignal,
    "polynomial": PolynomialSignal,
    "sinusoid": SinusoidSignal,
    "helix": HelixSignal,
    "circle": CircleSignal,
    "thesis_487a": Thesis487aSignal,
    "segment": SegmentSignal,
    "terms": TermsSignal,
}

#: the tables of the file: (TOML header, model)
TABLES: tuple[tuple[str, type[_Model]], ...] = (
    ("top level", ScenarioModel),
    ("[integration]", IntegrationModel),
    ("[formation]", FormationModel),
    ("[coupling]", CouplingModel),
    ("[[coupling.edges]] (or edges = [{ … }, …])", EdgeModel),
    ("[defaults]", DefaultsModel),
    ("[[agents]]", AgentModel),
    ("[agents.params], [defaults.params]", ParamsModel),
    ("[agents.gains], [defaults.gains]", GainsModel),
    ("[agents.initial]", InitialModel),
    ("[agents.disturbance]", DisturbanceModel),
    ("[agents.robust]", RobustModel),
    ("[agents.hardware], [defaults.hardware]", HardwareModel),
    ("[safety]", SafetyModel),
    ("[sensing]", SensingModel),
    ("[sensing.localization]", LocalizationModel),
    ("[sensing.imu], [sensing.observer.imu]", ImuModel),
    ("[sensing.observer]", ObserverModel),
)


#: the tables of a unicycle file (vehicle = "unicycle"): (TOML header, model); the coupling tables
#: are those of the quadrotor files
UNICYCLE_TABLES: tuple[tuple[str, type[_Model]], ...] = (
    ("top level", UnicycleScenarioModel),
    ("[integration]", UnicycleIntegrationModel),
    ("[formation]", UnicycleFormationModel),
    ("[controller]", UnicycleControllerModel),
    ("[defaults]", UnicycleDefaultsModel),
    ("[[agents]]", UnicycleAgentModel),
    ("[agents.params], [defaults.params]", UnicycleParamsModel),
    ("[agents.gains], [defaults.gains]", UnicycleGainsModel),
    ("[agents.initial]", UnicycleInitialModel),
)


def all_fields() -> dict[str, list[str]]:
    """Every model (tables and signal kinds) → its field names: what the page must list."""
    out = {m.__name__: list(m.model_fields) for _, m in TABLES + UNICYCLE_TABLES}
    out.update({m.__name__: list(m.model_fields) for m in SIGNAL_KINDS.values()})
    return out


EXAMPLE = """\
# Three quadrotors on a triangle, flying a line in +x that climbs 1 m, coupled on a ring.
name = "triangle-climb"
description = "three quadrotors on a triangle, climbing line, thesis coupling on the ring"
seed = 0

[integration]
dt = 0.001              # s
duration = 12.0         # s
control = "zoh"
record_every = 10

[formation]
# a sum of signals: a line moving in +x at 1 m altitude (NED: z = -1) plus a C^5 climb of 1 m
rho_f = [
    { kind = "line", p0 = [0.0, 0.0, -1.0], v = [0.5, 0.0, 0.0] },
    { kind = "segment", p0 = [0.0, 0.0, 0.0], p1 = [0.0, 0.0, -1.0], t0 = 2.0, t1 = 6.0, k = 5 },
]
psi = 0.0               # rad: R_f = I
axis = [0.0, 0.0, 1.0]
min_separation = 0.2    # m

[coupling]
law = "thesis"
graph = "ring"          # uav1-uav2, uav2-uav3, uav3-uav1
k = 1.0

[defaults.params]
mass = 1.0              # kg
inertia = [0.02, 0.02, 0.04]   # kg m², diagonal
g = 9.81

[defaults.gains]
k_rho = 1.0
K_nu = 1.0              # = I
kappa = 0.5
k_s = [0.9, 1.0, 1.1]
K_omega = 0.1

[[agents]]
name = "uav1"
shape = [0.5, 0.0, 0.0]          # a constant: p_1 = (0.5, 0, 0) m in F
initial = { rho = [0.5, 0.0, -1.0], nu = [0.5, 0.0, 0.0] }

[[agents]]
name = "uav2"
shape = [-0.25, 0.433, 0.0]
initial = { rho = [-0.25, 0.433, -1.0], nu = [0.5, 0.0, 0.0] }

[[agents]]
name = "uav3"
shape = [-0.25, -0.433, 0.0]
params = { mass = 1.2 }          # overrides [defaults.params] for this agent only

[agents.initial]
rho = [-0.5, -1.0, 0.0]
rpy = [0.0, 0.0, 0.3]

[agents.disturbance]
force = [0.0, 0.2, 0.0]          # N, in I
t_on = 3.0
t_off = 5.0
"""


UNICYCLE_EXAMPLE = """\
# Three unicycles in a line abreast, driving a circle of radius 3 m, consensus coupling on the path.
vehicle = "unicycle"
name = "three-abreast"
description = "three unicycles abreast on a circle, consensus coupling on the path"

[integration]
dt = 0.002              # s
duration = 20.0         # s
record_every = 5

[formation]
rho_f = { kind = "sinusoid", amplitude = [3.0, 3.0], omega = 0.5, phase = [1.5707963267948966, 0.0] }
psi = { kind = "line", p0 = 0.0, v = 0.5 }   # rad: F turns with the circle (x radially outward)
v_min = 0.1             # m/s: every reference keeps moving

[coupling]
law = "consensus"
graph = "path"          # r1-r2, r2-r3
k = 2.0

[controller]
realisation = "backstepping"

[defaults.params]
mass = 1.0              # kg
inertia = 0.5           # kg m²
wheel_base = 0.3        # m: track 0.6 m
wheel_force_max = 200.0 # N

[defaults.gains]
k_rho = 2.0
K_nu = 2.0              # = 2 I
p = 1.0

[[agents]]
name = "r1"
shape = [0.0, -0.5]     # m, in F
initial = { rho = [3.0, -0.5], phi = 1.5707963267948966, v = 1.5 }

[[agents]]
name = "r2"
shape = [0.0, 0.0]
initial = { rho_e = [0.5, 0.0], nu_e = [0.0, 0.1] }   # the errors form: ρ, v and φ follow

[[agents]]
name = "r3"
shape = [0.0, 0.5]
gains = { K_nu = [2.0, 3.0] }    # a diagonal, for this robot only

[agents.initial]
rho = [2.5, 1.0]
phi = 1.2
v = 1.0
"""
