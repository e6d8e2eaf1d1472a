"""Unicycle robots on SE(2): formation tracking with mutual coupling (thesis Chapter 3, corrected
per docs/thesis-errata.md; design and stability argument in docs/unicycle.md).

- :mod:`.model` — validated dataclasses (robots, planar formation, controller, integration);
- :mod:`.flatness` — the planar virtual structure (3.19)–(3.22), (3.58) and flatness (3.13)–(3.15);
- :mod:`.control` — position errors (3.23), coupling laws (3.68)/(3.72)/consensus, the realisation
  of the virtual input (backstepping R1 with the SO(2) heading law (3.59), or off-axle R2) and the
  differential drive (3.10)–(3.11);
- :mod:`.simulate` — fixed-step RK4; :mod:`.run` — ``check`` and ``run``; :mod:`.result` — the
  result and its dataset; :mod:`.kind` — the vehicle kind (:mod:`fleetform.vehicles.kind`). Figure
  3.2-like figures: :mod:`fleetform.viz.unicycle`.
"""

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

__all__ = [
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
