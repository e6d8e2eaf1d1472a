"""The quadrotor as a vehicle kind (:class:`fleetform.vehicles.kind.VehicleKind`): rigid bodies on
SE(3) in NED, model (4.1) (:mod:`fleetform.vehicles.quadrotor`), flatness (4.2)
(:mod:`fleetform.reference.flatness`), the controller sweeps (:mod:`fleetform.control.quadrotor`,
evaluated by :func:`fleetform.sim.integrate.control`), the compiled loop (:mod:`fleetform.sim.run`)
and :class:`~fleetform.sim.result.SimResult`."""

from __future__ import annotations

from dataclasses import dataclass

from ..reference.flatness import quadrotor_reference
from ..vehicles.quadrotor import quadrotor_derivative
from .integrate import control
from .model import Scenario
from .result import SimResult
from .run import THRUST_FORMULA, check, run

__all__ = ["QUADROTOR", "Quadrotor"]

#: names of the packed state columns (fleetform.vehicles.layout), NX = 19
STATE_NAMES = (
    "rho_x", "rho_y", "rho_z", "nu_x", "nu_y", "nu_z",
    *(f"R_{r}{c}" for r in "xyz" for c in "xyz"),
    "omega_x", "omega_y", "omega_z", "dissipated",
)  # fmt: skip


@dataclass(frozen=True)
class Quadrotor:
    name: str = "quadrotor"
    description: str = "quadrotor UAVs on SE(3), thesis Chapter 4"
    scenario_type: type = Scenario
    result_type: type = SimResult
    state_names: tuple[str, ...] = STATE_NAMES

    @staticmethod
    def dynamics(x, P_i, f, tau, F_ext, tau_ext, diss, dx):
        """(4.1) for one agent's state row (:func:`fleetform.vehicles.quadrotor.quadrotor_derivative`)."""
        return quadrotor_derivative(x, P_i, f, tau, F_ext, tau_ext, diss, dx)

    @staticmethod
    def reference(*args, **kw):
        """Flatness (4.2) (:func:`fleetform.reference.flatness.quadrotor_reference`)."""
        return quadrotor_reference(*args, **kw)

    @staticmethod
    def controller(*args):
        """The controller of the whole fleet at one time (:func:`fleetform.sim.integrate.control`)."""
        return control(*args)

    @property
    def error_labels(self) -> dict[str, tuple[str, str]]:
        return {"rho_e": ("‖ρ_e‖", "m"), "nu_e": ("‖ν_e‖", "m/s"), "att_err": ("∠R_e", "rad"),
                "omega_e": ("‖ω_e‖", "rad/s")}  # fmt: skip

    @staticmethod
    def check(scenario) -> dict:
        if getattr(scenario, "sensing", None) is not None:  # rates, delays, noise: before the rest
            from .measured import check_measured

            check_measured(scenario)
        return check(scenario)

    @staticmethod
    def run(scenario, progress=None) -> SimResult:
        if getattr(scenario, "sensing", None) is not None:  # a measured run (sim/measured.py)
            from .measured import run_any

            return run_any(scenario, progress=progress)
        return run(scenario, progress=progress)

    view_label: str = "Interactive 3D view"

    @staticmethod
    def figures(scenario) -> list[tuple[str, str]]:
        """(stem, caption) of the figures beyond ``errors`` and ``paths`` (viz/figures.py)."""
        if len(scenario.agents) < 2:
            return []
        return [
            ("fleet-error-magnitudes", "Generalized coordinates and tracking errors (cf. thesis Fig. 4.3)"),
            ("fleet-paths", "Formation, references and vehicles (cf. thesis Figs 4.4, 4.6, 4.7)"),
            (
                "fleet-tracking-coupling",
                "Tracking vs coupling errors and the shape error (cf. thesis Fig. 4.5)",
            ),
        ]

    @staticmethod
    def check_text(scenario, analysis: dict) -> list[str]:
        """What ``fleetform check`` prints of the analysis (before the coupling lines)."""
        cfg, n, names = scenario.integration, len(scenario.agents), analysis["agents"]
        w = max(5, *(len(a) for a in names))
        lines = [
            f"{scenario.name}: valid; {n} agent{'s' if n != 1 else ''}, law {scenario.law}, {cfg.duration:g} s, "
            f"dt = {cfg.dt:g} s, control {cfg.control}",
            f"  {'agent':<{w}}  {'f_r_min (N)':>12}  {'thrust bound (N)':>17}  {'margin (N)':>11}",
        ]
        for a, fmin, need in zip(names, analysis["f_r_min"], analysis["thrust_bound"], strict=True):
            lines.append(f"  {a:<{w}}  {fmin:>12.6g}  {need:>17.6g}  {fmin - need:>11.6g}")
        lines.append(
            f"  f_r_min: least reference thrust over the run; thrust bound: {THRUST_FORMULA[scenario.law]}; f > 0 "
            "is guaranteed where bound <= f_r_min ((4.19), docs/thesis-errata.md)"
        )
        return lines

    @staticmethod
    def summary(scenario, nt: int) -> str:
        cfg, n = scenario.integration, len(scenario.agents)
        hold = f" hold {cfg.hold}" if cfg.control == "zoh" and cfg.hold > 1 else ""
        return (
            f"{n} agent{'s' if n != 1 else ''}, law {scenario.law}, {cfg.duration:g} s (RK4, dt = {cfg.dt:g} s, "
            f"{cfg.control}{hold}), {nt} samples"
        )


QUADROTOR = Quadrotor()
