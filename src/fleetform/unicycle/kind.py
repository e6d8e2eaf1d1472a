"""The unicycle as a vehicle kind (:class:`fleetform.vehicles.kind.VehicleKind`): robots on SE(2),
model (3.9) and the controller (:mod:`fleetform.unicycle.control`), planar flatness (3.13)–(3.15)
(:mod:`fleetform.unicycle.flatness`), the RK4 loop (:mod:`fleetform.unicycle.simulate`, the
controller at every stage), and :class:`~fleetform.unicycle.result.UnicycleResult`."""

from __future__ import annotations

from dataclasses import dataclass

from .control import evaluate
from .flatness import planar_flatness
from .model import UnicycleScenario
from .result import UnicycleResult
from .run import check, run

__all__ = ["UNICYCLE", "Unicycle"]

#: names of the packed state columns (fleetform.unicycle.control X_*), NX = 7
STATE_NAMES = ("rho_x", "rho_y", "phi", "v", "omega", "theta_d", "dissipated")


@dataclass(frozen=True)
class Unicycle:
    name: str = "unicycle"
    description: str = "unicycle robots on SE(2), thesis Chapter 3"
    scenario_type: type = UnicycleScenario
    result_type: type = UnicycleResult
    state_names: tuple[str, ...] = STATE_NAMES

    @staticmethod
    def dynamics(P, t, X, ref=None):
        """Closed loop (3.9) with the controller: ``evaluate(P, t, X).dX`` (batched over robots)."""
        return evaluate(P, t, X, ref).dX

    @staticmethod
    def reference(rho_jet, m, J):
        """Planar flatness (3.13)–(3.15) (:func:`fleetform.unicycle.flatness.planar_flatness`)."""
        return planar_flatness(rho_jet, m, J)

    @staticmethod
    def controller(P, t, X, ref=None):
        """The controller and the model at one time (:func:`fleetform.unicycle.control.evaluate`)."""
        return evaluate(P, t, X, ref)

    @property
    def error_labels(self) -> dict[str, tuple[str, str]]:
        return {"rho_e": ("‖ρ_e‖", "m"), "nu_e": ("‖ν_e‖", "m/s"), "att_err": ("‖φ_e‖", "rad"),
                "omega_e": ("‖ω_e‖", "rad/s")}  # fmt: skip

    @staticmethod
    def check(scenario) -> dict:
        return check(scenario)

    @staticmethod
    def run(scenario, progress=None) -> UnicycleResult:
        return run(scenario)  # one loop call; the unicycle loop reports no progress

    view_label: str = "Interactive view of the robots in the plane"

    @staticmethod
    def figures(scenario) -> list[tuple[str, str]]:
        """(stem, caption) of the figures beyond ``errors`` and ``paths`` (viz/unicycle.py)."""
        return [("wheels", "Wheel forces of the differential drive (3.10)–(3.11) against their limits")]

    @staticmethod
    def check_text(scenario, analysis: dict) -> list[str]:
        """What ``fleetform check`` prints of the analysis (before the coupling lines)."""
        cfg, n, names = scenario.integration, len(scenario.agents), analysis["agents"]
        w = max(5, *(len(a) for a in names))
        lines = [
            f"{scenario.name}: valid; {n} unicycle{'s' if n != 1 else ''}, law {scenario.coupling.law}, "
            f"realisation {analysis['realisation']}, {cfg.duration:g} s, dt = {cfg.dt:g} s",
            f"  {'agent':<{w}}  {'v_r min (m/s)':>13}  {'v_r max (m/s)':>13}  {'force bound (N)':>15}  "
            f"{'wheel limit (N)':>15}",
        ]
        bounds = analysis["force_bound"]  # None for offaxle: no a-priori bound
        for i, a in enumerate(names):
            bound = f"{bounds[i]:>15.6g}" if bounds is not None else f"{'-':>15}"
            lines.append(
                f"  {a:<{w}}  {analysis['v_r_min'][i]:>13.6g}  {analysis['v_r_max'][i]:>13.6g}  "
                f"{bound}  {analysis['wheel_force_limit'][i]:>15.6g}"
            )
        lines.append(
            "  v_r: reference speed over the run (must stay > 0, (3.13)); force bound: the largest force the law "
            "can ask"
        )
        return lines

    @staticmethod
    def summary(scenario, nt: int) -> str:
        cfg, n = scenario.integration, len(scenario.agents)
        return (
            f"{n} unicycle{'s' if n != 1 else ''}, law {scenario.coupling.law}, {scenario.controller.realisation}, "
            f"{cfg.duration:g} s (RK4, dt = {cfg.dt:g} s, continuous), {nt} samples"
        )


UNICYCLE = Unicycle()
