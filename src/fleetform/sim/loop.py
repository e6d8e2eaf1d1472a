"""One entry to the simulation loop for every vehicle kind: ``check`` and ``run`` dispatch to the
scenario's kind (:data:`fleetform.vehicles.kind.VEHICLES`), so callers never branch on it."""

from __future__ import annotations

from ..vehicles.kind import kind_of

__all__ = ["check", "run"]


def check(scenario) -> dict:
    """Validate without running (the kind's checks); returns the analysis. Raises
    :class:`fleetform.errors.ParameterError` naming the field, the agent and the value."""
    return kind_of(scenario).check(scenario)


def run(scenario, progress=None):
    """Validate and simulate; returns the kind's result (partial, with ``fault``, after a fault).
    ``progress(steps_done, steps_total)`` is called between chunks where the kind's loop supports it."""
    return kind_of(scenario).run(scenario, progress=progress)
