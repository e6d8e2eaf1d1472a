"""What a vehicle kind gives the simulation loop: one small protocol, and the registry of kinds.

A vehicle kind (quadrotor on SE(3), unicycle on SE(2), …) is an object with the attributes of
:class:`VehicleKind`. Everything above the vehicles — the API (:mod:`fleetform.api`), the loop
entry :mod:`fleetform.sim.loop`, the command line, the result files — reaches a kind through
:data:`VEHICLES` and never branches on the kind itself:

==================  ==========================================================================
``name``            the kind's name, also the ``vehicle`` attribute of its results and files
``scenario_type``   the validated (frozen dataclass) scenario of the kind
``result_type``     its result class, a :class:`fleetform.sim.base.Result` (``vehicle`` = name)
``state_names``     names of the packed state columns X[:, k] (the state layout)
``dynamics``        the vehicle model ẋ = f(x, u) (per agent or batched; thesis equation cited)
``reference``       flatness: the reference vehicle of a flat output (the feedforward)
``controller``      the controller core evaluated by the loop (same function the run uses)
``error_labels``    key of ``result.error_norms()`` → (label, units) of the four error norms,
                    under the keys rho_e, nu_e, att_err, omega_e (summaries and the demo report)
``check(sc)``       validate before any work (ParameterError naming field, agent, value) → analysis
``run(sc, progress)``  validate and simulate → result (partial, with ``fault``, after a fault)
``summary(sc, nt)``  one line describing the fleet and the run of ``nt`` samples (the CLI prints it)
``check_text(sc, analysis)``  the lines ``fleetform check`` prints of the analysis
``figures(sc)``     (stem, caption) of the figures beyond ``errors`` and ``paths`` (demo report)
``view_label``      how the demo report names the kind's interactive view
==================  ==========================================================================

Figures, animation and the HTML report read results by their variables and ``vehicle``
(:mod:`fleetform.viz.figures`); a kind without figures of its own gets the generic error-norm
figure. Adding a kind (docs/design.md, "Architecture"): one new package ``fleetform/<kind>/``
with its model, flatness, control, a result class and a ``kind.py`` defining an object with the
attributes above, then one line in :data:`VEHICLES` below.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

from ..sim.kind import QUADROTOR
from ..unicycle.kind import UNICYCLE

__all__ = ["VEHICLES", "VehicleKind", "kind", "kind_of", "load_result"]


@runtime_checkable
class VehicleKind(Protocol):
    """The protocol of a vehicle kind (see the module doc for each attribute)."""

    name: str
    description: str
    scenario_type: type
    result_type: type
    state_names: tuple[str, ...]
    dynamics: Callable
    reference: Callable
    controller: Callable
    error_labels: dict[str, tuple[str, str]]
    view_label: str

    def check(self, scenario) -> dict: ...

    def run(self, scenario, progress=None): ...

    def summary(self, scenario, nt: int) -> str: ...

    def check_text(self, scenario, analysis: dict) -> list[str]: ...

    def figures(self, scenario) -> list[tuple[str, str]]: ...


#: the registry: kind name → kind (add one line per kind)
VEHICLES: dict[str, VehicleKind] = {
    QUADROTOR.name: QUADROTOR,
    UNICYCLE.name: UNICYCLE,
}


def kind(name: str) -> VehicleKind:
    """The kind called ``name``; ParameterError naming the known kinds otherwise."""
    if name not in VEHICLES:
        from ..errors import ParameterError

        raise ParameterError(f"vehicle: unknown vehicle kind {name!r} (known: {', '.join(VEHICLES)})")
    return VEHICLES[name]


def kind_of(scenario) -> VehicleKind:
    """The kind whose scenario type ``scenario`` is; ParameterError for anything else."""
    for k in VEHICLES.values():
        if isinstance(scenario, k.scenario_type):
            return k
    from ..errors import ParameterError

    raise ParameterError(
        f"scenario: must be a scenario of a vehicle kind ({', '.join(VEHICLES)}), got {type(scenario).__name__}"
    )


def load_result(path):
    """The result saved in ``path`` (``to_netcdf`` or ``fleetform run``), rebuilt losslessly as the
    result class of the file's ``vehicle`` attribute ("quadrotor" for files without it)."""
    from ..sim.dataset import load_netcdf

    ds = load_netcdf(path)
    return kind(str(ds.attrs.get("vehicle", "quadrotor"))).result_type.from_dataset(ds, str(path))
