"""Running a unicycle scenario: validation before any work, the initial state, the RK4 loop and the
result. ``check(scenario)`` raises :class:`~fleetform.errors.ParameterError` naming the field, the
agent and the value, and returns the analysis; ``run(scenario)`` returns a
:class:`~fleetform.unicycle.result.UnicycleResult` (partial, with ``fault``, if the run stopped).
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter

import numpy as np

from ..coupling.graph import input_bounds as coupling_input_bounds
from ..coupling.graph import validate as validate_coupling
from ..errors import ParameterError
from ..reference.signals import Signal
from ..sim.limits import check_agent_count, check_integration_size
from ..sim.run import check_separation, coupling_analysis
from .control import (
    FAULT_NAMES,
    NX,
    X_OMEGA,
    X_PHI,
    X_RHO,
    X_THD,
    X_V,
    evaluate,
    plan,
    reference,
    reference_grid,
    wheel_forces,
)
from .model import (
    InitialErrors,
    InitialState,
    PlanarFormation,
    UnicycleAgent,
    UnicycleController,
    UnicycleGains,
    UnicycleIntegration,
    UnicycleParams,
    UnicycleScenario,
)
from .result import UnicycleResult, pad3
from .simulate import integrate

__all__ = ["check", "initial_state", "input_bounds", "reference_scan", "run"]

#: float64 values per robot recorded per sample (state and records; planar vectors count twice),
#: and reserved per integration step by the reference grid (two RK4 half steps × NPOS × 2), for
#: the memory budget of sim/limits.py
RECORD_VALUES = 7 + 2 * 25
STEP_VALUES = 2 * 5 * 2


def _type(obj, cls, where: str) -> None:
    if not isinstance(obj, cls):
        raise ParameterError(f"{where}: must be a {cls.__name__}, got {type(obj).__name__}")


def _check_signal(s, ncomp: int, where: str) -> None:
    _type(s, Signal, where)
    if s.ncomp != ncomp:
        raise ParameterError(f"{where}: must have {ncomp} component{'s' * (ncomp > 1)}, got {s.ncomp}")
    s.check_smooth(4, where)  # (3.58): ρ_f, R_f and p_i four times differentiable


def _check_agents(scenario: UnicycleScenario) -> None:
    agents = scenario.agents
    if not isinstance(agents, tuple | list) or not agents:
        raise ParameterError("agents: at least one robot is required, got 0")
    check_agent_count(len(agents), getattr(scenario.coupling, "law", "none"))  # sim/limits.py
    names = []
    for k, a in enumerate(agents):
        _type(a, UnicycleAgent, f"agents[{k}]")
        if not isinstance(a.name, str) or not a.name:
            raise ParameterError(f"agents[{k}].name: must be a non-empty string, got {a.name!r}")
        names.append(a.name)
    dup = sorted(x for x, count in Counter(names).items() if count > 1)  # linear time
    if dup:
        raise ParameterError(f"agents.name: duplicate agent names {dup[:10]}{' …' if len(dup) > 10 else ''}")
    for a in agents:
        where = f"agent '{a.name}'"
        _type(a.params, UnicycleParams, f"{where}: params")
        _type(a.gains, UnicycleGains, f"{where}: gains")
        dataclasses.replace(a.params, agent=a.name)  # re-validates, messages name the agent
        dataclasses.replace(a.gains, agent=a.name)
        _check_signal(a.shape, 2, f"{where}: shape")
        if not isinstance(a.initial, InitialState | InitialErrors):
            raise ParameterError(
                f"{where}: initial: must be an InitialState or InitialErrors, got {type(a.initial).__name__}"
            )
        a.initial.validate(a.name)


def _check_formation(f: PlanarFormation) -> None:
    _type(f, PlanarFormation, "formation")
    _check_signal(f.rho_f, 2, "formation.rho_f")
    _check_signal(f.psi, 1, "formation.psi")
    for name, lo_ok in (("v_min", lambda x: x > 0), ("min_separation", lambda x: x >= 0)):
        v = getattr(f, name)
        if isinstance(v, bool) or not (isinstance(v, int | float) and math.isfinite(v) and lo_ok(v)):
            bound = "> 0" if name == "v_min" else "≥ 0"
            raise ParameterError(f"formation.{name}: must be a finite number {bound}, got {v!r}")


def input_bounds(scenario: UnicycleScenario) -> np.ndarray:
    """Per agent, a bound on ‖û‖ (m/s²) of the law (‖σ_p‖ < 1; inf for the linear (3.25)):
    none k_ρ + ‖K_ν‖₂; thesis Σ_j |[K̃_ν⁻¹]_ij| (k_ρ,j + ‖K_ν,j‖₂); consensus
    k_ρ + ‖K_ν‖₂ + Σ_j (k̃_ρ,ij + k̃_ν,ij)."""
    own = np.array([a.gains.input_bound() for a in scenario.agents])
    return coupling_input_bounds(scenario.coupling, scenario.names, own)


def reference_scan(scenario: UnicycleScenario, times: np.ndarray) -> dict:
    """The reference unicycles at the sample times: arrays (time, agent) of v_r, ω_r, f_r, τ_r,
    the reference wheel forces and ρ_r (complex)."""
    P = plan(scenario)
    g = reference_grid(P, times)
    FL, FR = wheel_forces(g.f[:, 0], g.tau, P.b)
    return {
        "v_r": g.v[:, 0], "omega_r": g.omega[:, 0], "f_r": g.f[:, 0], "tau_r": g.tau,
        "F_r": np.maximum(np.abs(FL), np.abs(FR)), "rho_r": g.rho[:, 0], "rho_r_ddot": g.rho[:, 2],
    }  # fmt: skip


def initial_state(scenario: UnicycleScenario) -> np.ndarray:
    """The initial state X0 (n, NX) from each agent's InitialState or InitialErrors (at t = 0).

    Raises ParameterError for a heading singularity: an initial velocity ρ̇ = 0 given by errors
    (the heading atan2(ρ̇) is undefined) or, for the backstepping realisation, |v| < v_eps."""
    P = plan(scenario)
    _, _, R_f, ref = reference(P, 0.0)
    Rf = R_f[0]
    X = np.zeros((P.n, NX))
    omega_e = np.zeros(P.n)
    from_errors = np.zeros(P.n, dtype=bool)
    v_eps = scenario.integration.v_eps
    for i, a in enumerate(scenario.agents):
        ini = a.initial
        if isinstance(ini, InitialErrors):
            rho = ref.rho[0][i] - Rf * complex(*ini.rho_e)
            rho_dot = ref.rho[1][i] - Rf * complex(*ini.nu_e)
            if not abs(rho_dot) >= v_eps:
                raise ParameterError(
                    f"agent '{a.name}': initial.nu_e: {tuple(ini.nu_e)!r} makes the robot's velocity "
                    f"ρ̇ = ρ̇_r − R_f ν_e = ({rho_dot.real:.3g}, {rho_dot.imag:.3g}) m/s vanish (|ρ̇| < "
                    f"integration.v_eps = {v_eps:g}): heading singularity, φ = atan2(ρ̇) is undefined "
                    f"under the no-side-slip constraint (3.4)"
                )
            X[i, X_RHO], X[i, X_RHO + 1] = rho.real, rho.imag
            X[i, X_PHI] = math.atan2(rho_dot.imag, rho_dot.real)
            X[i, X_V] = abs(rho_dot)
            omega_e[i] = ini.omega_e
            from_errors[i] = True
        else:
            X[i, X_RHO], X[i, X_RHO + 1] = ini.rho
            X[i, X_PHI] = ini.phi
            X[i, X_V] = ini.v
            X[i, X_OMEGA] = ini.omega
        if P.backstepping:
            if not abs(X[i, X_V]) >= v_eps:
                raise ParameterError(
                    f"agent '{a.name}': initial.v: |v| = {abs(X[i, X_V]):.3g} m/s < integration.v_eps = {v_eps:g}: "
                    f"heading singularity of the backstepping realisation, ω_d = e2ᵀRᵀa_d / v is undefined at "
                    f"v = 0 (start moving, or use controller.realisation = 'offaxle')"
                )
            X[i, X_THD] = X[i, X_PHI] - ref.phi[i] - ini.phi_e  # R_e(0) = R(φ_e(0)) (3.44a)
    if from_errors.any():
        ev = evaluate(P, 0.0, X)  # ω_d does not depend on ω (no algebraic loop)
        om = ref.omega[0] + ev.omega_d + omega_e  # (3.44b) resp. (3.16d)
        X[from_errors, X_OMEGA] = om[from_errors]
    return X


def check(scenario: UnicycleScenario) -> dict:
    """Validate a unicycle scenario before anything runs; returns the analysis dict.

    Raises ParameterError naming the field, the agent and the value."""
    _type(scenario, UnicycleScenario, "scenario")
    _check_agents(scenario)
    names = scenario.names
    _check_formation(scenario.formation)
    _type(scenario.controller, UnicycleController, "controller")
    _type(scenario.integration, UnicycleIntegration, "integration")
    scenario.integration.validate()
    check_integration_size(scenario.integration, len(names), RECORD_VALUES, STEP_VALUES)  # sim/limits.py
    validate_coupling(scenario.coupling, names)
    analysis = {"agents": names, "realisation": scenario.controller.realisation}
    # graph, components, K̃ spectra; singular K̃, unstiff shape modes, unequal consensus σ orders rejected
    analysis.update(coupling_analysis(scenario))
    T = scenario.integration.duration
    times = np.linspace(0.0, T, scenario.integration.check_samples)
    scan = reference_scan(scenario, times)
    v_min = scenario.formation.v_min
    for i, a in enumerate(scenario.agents):
        v = scan["v_r"][:, i]
        k = int(np.argmin(np.where(np.isfinite(v), v, -np.inf)))
        if not v[k] > v_min:
            raise ParameterError(
                f"agent '{a.name}': reference: speed v_r = {v[k]:.4g} m/s ≤ formation.v_min = {v_min:g} m/s at "
                f"t = {times[k]:.4g} s: flatness (3.13)–(3.15) needs v_r > 0 (heading singularity: "
                f"φ_r = atan2(ẏ_r, ẋ_r) is undefined where the reference stops or reverses)"
            )
        F = scan["F_r"][:, i]
        k = int(np.argmax(F))
        if F[k] > a.params.wheel_force_max:
            raise ParameterError(
                f"agent '{a.name}': reference: needs a wheel force {F[k]:.4g} N > params.wheel_force_max = "
                f"{a.params.wheel_force_max:g} N at t = {times[k]:.4g} s (f_r = m v̇_r = {scan['f_r'][k, i]:.4g} N, "
                f"τ_r = J ω̇_r = {scan['tau_r'][k, i]:.4g} N m, (3.11)): the reference is infeasible"
            )
    check_separation(scenario, times, pad3(scan["rho_r"]))  # the quadrotor check, in the plane z = 0
    X0 = initial_state(scenario)
    bound = input_bounds(scenario)
    m = np.array([a.params.mass for a in scenario.agents])
    acc = np.max(np.abs(scan["rho_r_ddot"]), axis=0)
    analysis.update(
        v_r_min=scan["v_r"].min(axis=0).tolist(),
        v_r_max=scan["v_r"].max(axis=0).tolist(),
        omega_r_min=scan["omega_r"].min(axis=0).tolist(),
        omega_r_max=scan["omega_r"].max(axis=0).tolist(),
        f_r_abs_max=np.abs(scan["f_r"]).max(axis=0).tolist(),
        reference_wheel_force_max=scan["F_r"].max(axis=0).tolist(),
        wheel_force_limit=[a.params.wheel_force_max for a in scenario.agents],
        input_bound=bound.tolist(),
        # backstepping: |f| = m|e1ᵀRᵀa_d| ≤ m(‖ρ̈_r‖ + ‖û‖); τ has no a-priori bound (1/v terms)
        force_bound=(m * (acc + bound)).tolist()
        if scenario.controller.realisation == "backstepping"
        else None,
        initial_state={
            a.name: {
                "rho": X0[i, 0:2].tolist(),
                "phi": float(X0[i, X_PHI]),
                "v": float(X0[i, X_V]),
                "omega": float(X0[i, X_OMEGA]),
                "theta_d": float(X0[i, X_THD]),
            }
            for i, a in enumerate(scenario.agents)
        },  # fmt: skip
    )
    return analysis


def run(scenario: UnicycleScenario, check_first: bool = True) -> UnicycleResult:
    """Validate and simulate; returns a UnicycleResult (partial with ``fault`` if the run stopped).

    ``analysis["wheel"]`` reports, per agent, the peak demanded wheel force, the limit and how long
    the wheel forces were clipped (``analysis["wheel_saturated"]``: any clipping at all)."""
    analysis = check(scenario) if check_first else {}
    P = plan(scenario)
    X0 = initial_state(scenario)
    cfg = scenario.integration
    nsteps = int(round(cfg.duration / cfg.dt))
    tr = integrate(P, X0, cfg.dt, nsteps, cfg.record_every)
    fault = None
    if tr.fault is not None:
        f = tr.fault
        fault = {
            "code": f["code"],
            "what": FAULT_NAMES.get(f["code"], "unknown"),
            "agent": scenario.agents[f["agent"]].name if f["agent"] >= 0 else None,
            "time": f["time"],
            "step": f["step"],
            "value": f["value"],
        }
    wheel = {}
    for i, a in enumerate(scenario.agents):
        wheel[a.name] = {
            "peak_demand": float(tr.peak_cmd[i]),
            "peak_time": float(tr.peak_cmd_time[i]),
            "limit": a.params.wheel_force_max,
            "saturated_steps": int(tr.sat_steps[i]),
            "saturated_time": float(tr.sat_steps[i] * cfg.dt),
            "first_saturation": None if np.isnan(tr.sat_first[i]) else float(tr.sat_first[i]),
        }
    analysis = dict(analysis)
    analysis["wheel"] = wheel
    analysis["wheel_saturated"] = bool(np.any(tr.sat_steps > 0))
    return UnicycleResult(scenario=scenario, trace=tr, fault=fault, analysis=analysis)
