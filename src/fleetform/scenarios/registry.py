"""The shipped scenarios by name: the one list that the command line (``scenarios``, ``run``,
``check``, ``demo``) reads.

:data:`SCENARIOS` maps a name to ``(builder, description)``: ``builder()`` returns a fresh, frozen
:class:`~fleetform.sim.model.Scenario` and ``description`` is one line for listings. The command
line looks names up here at call time, so tests (and plugins) may replace entries.
"""

from __future__ import annotations

from collections.abc import Callable

from ..sim.model import Scenario
from ..vehicles.params import ParameterError
from .thesis import thesis_single

__all__ = ["SCENARIOS", "describe", "get", "names"]

#: name → (builder returning a Scenario, one-line description)
SCENARIOS: dict[str, tuple[Callable[[], Scenario], str]] = {
    "thesis-4.3-single": (
        thesis_single,
        "one quadrotor from (4.83) tracking the circular formation path (4.87), gains (4.84), 20 s",
    ),
}


def names() -> list[str]:
    """Names of the shipped scenarios, in registry order."""
    return list(SCENARIOS)


def _entry(name: str) -> tuple[Callable[[], Scenario], str]:
    try:
        return SCENARIOS[name]
    except (KeyError, TypeError):
        known = ", ".join(SCENARIOS) or "(none)"
        raise ParameterError(f"scenario: unknown name {name!r}; known: {known}") from None


def describe(name: str) -> str:
    """The one-line description of a shipped scenario (ParameterError if the name is unknown)."""
    return _entry(name)[1]


def get(name: str) -> Scenario:
    """Build the shipped scenario ``name``; ParameterError naming the known ones if it is unknown."""
    builder, _ = _entry(name)
    scenario = builder()
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario {name!r}: builder returned {type(scenario).__name__}, not a Scenario")
    return scenario
