"""Plain-text summaries of a run: the final errors per agent, the setup line and the fault line.

Shared by the command line (``fleetform run``, ``fleetform demo``) and the demo's Markdown report
(:mod:`fleetform.viz.demo_report`); pure functions of a result (``SimResult`` or
``UnicycleResult``) and its scenario, no printing.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "ERROR_LABELS",
    "UNICYCLE_LABELS",
    "agent_names",
    "errors_text",
    "fault_text",
    "final_errors",
    "fmt",
    "is_unicycle",
    "labels",
    "setup_text",
]

#: error name → (label, units) in summaries
ERROR_LABELS = {
    "rho_e": ("‖ρ_e‖", "m"),
    "nu_e": ("‖ν_e‖", "m/s"),
    "att_err": ("∠R_e", "rad"),
    "omega_e": ("‖ω_e‖", "rad/s"),
}

#: the same for unicycles (heading error φ_e on SO(2), scalar ω_e; ERROR_LABELS keys)
UNICYCLE_LABELS = {
    "rho_e": ("‖ρ_e‖", "m"),
    "nu_e": ("‖ν_e‖", "m/s"),
    "att_err": ("‖φ_e‖", "rad"),
    "omega_e": ("‖ω_e‖", "rad/s"),
}


def fmt(x: float) -> str:
    """Three significant digits, ``nan`` for a non-finite value."""
    return "nan" if not np.isfinite(x) else f"{x:.3g}"


def is_unicycle(sc) -> bool:
    """Whether ``sc`` is a unicycle scenario (otherwise a quadrotor one)."""
    from ..unicycle.model import UnicycleScenario

    return isinstance(sc, UnicycleScenario)


def final_errors(result) -> dict[str, np.ndarray]:
    """Per agent (shape (n,)), the last recorded ‖ρ_e‖, ‖ν_e‖, ∠R_e (|φ_e| for a unicycle), ‖ω_e‖
    and shape error, under the keys of ERROR_LABELS and ``shape_err``; NaN without samples."""
    n = len(result.scenario.agents)
    if result.t.shape[0] == 0:
        return {k: np.full(n, np.nan) for k in (*ERROR_LABELS, "shape_err")}
    norms = result.error_norms()
    if "phi_e" in norms:  # a unicycle: the heading error stands where the attitude error does
        norms["att_err"] = norms.pop("phi_e")
    out = {k: np.asarray(v[-1], dtype=float) for k, v in norms.items() if k in ERROR_LABELS}
    out["shape_err"] = np.asarray(result.shape_err[-1], dtype=float)
    return out


def labels(result) -> dict[str, tuple[str, str]]:
    """The error labels of the result's vehicle kind (:mod:`fleetform.vehicles.kind`)."""
    from ..vehicles.kind import kind_of

    return kind_of(result.scenario).error_labels


def agent_names(result) -> list[str]:
    return [a.name for a in result.scenario.agents]


def fault_text(fault: dict) -> str:
    """``what at t = … s (step …, agent '…')`` of a result's fault record."""
    who = f", agent '{fault['agent']}'" if fault.get("agent") else ""
    return f"{fault['what']} at t = {fault['time']:.6g} s (step {fault['step']}{who})"


def setup_text(sc, result) -> str:
    """One line: fleet size, law, duration, integrator, number of samples."""
    from ..vehicles.kind import kind_of

    return kind_of(sc).summary(sc, result.t.shape[0])


def errors_text(result) -> str:
    """``final errors (worst agent): ‖ρ_e‖ = … m (uav2), …``."""
    final = final_errors(result)
    names = agent_names(result)
    many = len(names) > 1
    parts = []
    for key, (label, unit) in labels(result).items():
        v = final[key]
        if many and np.isfinite(v).any():
            i = int(np.nanargmax(v))
            parts.append(f"{label} = {fmt(v[i])} {unit} ({names[i]})")
        else:
            parts.append(f"{label} = {fmt(np.nanmax(v) if np.isfinite(v).any() else np.nan)} {unit}")
    if many:
        v = final["shape_err"]
        parts.append(f"shape error = {fmt(np.nanmax(v) if np.isfinite(v).any() else np.nan)} m")
    return ("final errors (worst agent): " if many else "final errors: ") + ", ".join(parts)
