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
from .run import check, run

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
        return check(scenario)

    @staticmethod
    def run(scenario, progress=None) -> SimResult:
        return run(scenario, progress=progress)

    @staticmethod
    def summary(scenario, nt: int) -> str:
        cfg, n = scenario.integration, len(scenario.agents)
        hold = f" hold {cfg.hold}" if cfg.control == "zoh" and cfg.hold > 1 else ""
        return (
            f"{n} agent{'s' if n != 1 else ''}, law {scenario.law}, {cfg.duration:g} s (RK4, dt = {cfg.dt:g} s, "
            f"{cfg.control}{hold}), {nt} samples"
        )


QUADROTOR = Quadrotor()
