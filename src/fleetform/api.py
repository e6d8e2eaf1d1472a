"""The Python API, mirroring the command line: ``scenarios`` ↔ ``fleetform scenarios``,
``load`` ↔ the NAME-or-FILE argument with ``--set``, ``check`` ↔ ``fleetform check``, ``run`` ↔
``fleetform run`` (returns a :class:`~fleetform.sim.result.SimResult` that plots, reports and
exports itself), ``load_result`` ↔ what ``plot``/``report``/``export`` read.

    import fleetform as ff
    sc = ff.load("thesis-4.3-pair-k5", ["integration.duration=10"])
    res = ff.run(sc)
    res.plot("out/pair")
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["check", "is_unicycle", "load", "load_result", "run", "save", "scenarios", "sweep"]


def scenarios() -> dict[str, str]:
    """The shipped scenarios: name → one-line description."""
    from .scenarios import registry

    return {name: registry.describe(name) for name in registry.names()}


def load(name_or_path: str, overrides: Sequence[str] = ()):
    """A shipped scenario by name or a scenario file (.toml), with ``KEY=VALUE`` overrides applied
    (the ``--set`` option, e.g. ``"agents.uav1.params.mass=1.2"``)."""
    from .scenarios import catalog, registry

    return registry.override(catalog.resolve(str(name_or_path)), list(overrides))


def save(scenario, path):
    """Write a scenario as a TOML scenario file (atomically); returns the path."""
    from .scenarios.files import save as _save

    return _save(scenario, path)


def is_unicycle(scenario) -> bool:
    """True for a :class:`~fleetform.unicycle.model.UnicycleScenario` (else a quadrotor scenario);
    in general :func:`fleetform.vehicles.kind.kind_of` names any scenario's vehicle kind."""
    from .unicycle.model import UnicycleScenario

    return isinstance(scenario, UnicycleScenario)


def check(scenario) -> dict:
    """Validate without running; returns the analysis (agents, thrust or wheel-force margins, graph,
    K̃ spectra), for every vehicle kind (:func:`fleetform.sim.loop.check`). Raises
    :class:`fleetform.errors.ParameterError` naming the field, the agent and the value."""
    from .sim.loop import check as _check

    return _check(scenario)


def run(scenario, overrides: Sequence[str] = (), progress=None):
    """Validate and simulate; ``scenario`` may also be a name or a file path (see :func:`load`).
    Returns the kind's result — a SimResult or a UnicycleResult (partial, with ``.fault`` set, if
    the run stopped on a fault)."""
    from .sim.loop import run as _run

    if isinstance(scenario, str):
        scenario = load(scenario, overrides)
    elif overrides:
        from .scenarios import registry

        scenario = registry.override(scenario, list(overrides))
    return _run(scenario, progress=progress)


def load_result(path):
    """A result saved by ``fleetform run`` (or ``to_netcdf``), loaded back losslessly: a
    :class:`~fleetform.sim.result.SimResult` or a :class:`~fleetform.unicycle.result.UnicycleResult`
    (:func:`fleetform.vehicles.kind.load_result`)."""
    from .vehicles.kind import load_result as _load

    return _load(path)


def sweep(spec, out=None, **kw):
    """Run a sweep (``fleetform sweep``) and return its dataset:
    :func:`fleetform.sweep.engine.sweep` (docs/sweeps.md)."""
    from .sweep.engine import sweep as _sweep

    return _sweep(spec, out, **kw)
