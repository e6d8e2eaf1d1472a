"""The scenarios a command line can name: the registry's shipped scenarios and scenario files.

:func:`resolve` turns an argument (a shipped name or a path) into a scenario, :func:`scenario_path`
says whether it is a file, :func:`shipped` and :func:`export` map the registry to
``scenarios/files/NAME.toml``. Kept apart from :mod:`fleetform.scenarios.files` (which only reads
and writes files) so that the file reader does not import the registry: the registry's builders
import the simulator, whose saved results read scenario files back.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import ParameterError
from ..sim.model import Scenario
from ..unicycle.model import UnicycleScenario
from . import registry

__all__ = ["FILE_KINDS", "export", "resolve", "scenario_path", "shipped"]


#: the scenario types that have a file form
FILE_KINDS = (Scenario, UnicycleScenario)


def _file_scenarios() -> dict[str, Scenario | UnicycleScenario]:
    """The registry's entries whose builder returns a scenario with a file form (quadrotor or
    unicycle); other scenario types are skipped by type."""
    out = {}
    for name, (builder, _) in registry.SCENARIOS.items():
        sc = builder()
        if isinstance(sc, FILE_KINDS):
            out[name] = sc
    return out


def shipped() -> dict[str, Path]:
    """Registry name → its shipped file (``scenarios/files/NAME.toml``), for the quadrotor and
    unicycle scenarios."""
    from .files import SHIPPED_DIR

    return {name: SHIPPED_DIR / f"{name}.toml" for name in _file_scenarios()}


def export(directory: str | os.PathLike) -> list[Path]:
    """Write every quadrotor and unicycle scenario of the registry to ``directory/NAME.toml``;
    returns the paths."""
    from .files import save

    directory = Path(directory)
    return [save(sc, directory / f"{name}.toml") for name, sc in _file_scenarios().items()]


def scenario_path(name: str) -> Path | None:
    """The file that a command-line scenario argument means, or None for a registry name: a
    registry name wins; otherwise an existing path, a ``.toml`` suffix or a path separator make it
    a file."""
    if name in registry.SCENARIOS:
        return None
    p = Path(name)
    if p.suffix.lower() == ".toml" or p.exists() or "/" in name or os.sep in name:
        return p
    return None


def resolve(name: str) -> Scenario | UnicycleScenario:
    """The scenario that a command-line argument names: a shipped one or a file (:func:`load`)."""
    path = scenario_path(name)
    if path is not None:
        from .files import load  # on use: a shipped name needs neither the file reader nor its schema

        return load(path)
    try:
        return registry.get(name)
    except ParameterError as exc:
        raise ParameterError(f"{exc}; nor is it a scenario file (a path to a .toml file)") from None
