"""Limits on what a scenario may ask for, checked before any work.

A scenario is bad input (ParameterError, exit 2 on the command line) when it asks for more than
these; each limit is documented in docs/scenario-files.md ("Limits"):

- :data:`MAX_AGENTS` agents (``check`` and the packed arrays grow linearly with the fleet; the
  coupled laws' K̃ spectra are dense, O(n³), so :data:`MAX_COUPLED_AGENTS` holds for them);
- :data:`MAX_CHECK_SAMPLES` reference samples (``integration.check_samples``);
- :data:`MAX_STEPS` integration steps (``integration.duration / integration.dt``);
- :data:`STEP_COUNT_MAX` for a count of steps (``integration.hold``, ``record_every``): the compiled
  loop counts in int64;
- the memory that the run will reserve for its recorded samples (and ``check`` for its reference
  samples) must fit in :func:`memory_budget` bytes: 4 GiB, or ``FLEETFORM_MEMORY_BUDGET`` (bytes)
  from the environment; the message says which ``integration.record_every`` would fit;
- reference positions must stay within :data:`MAX_COORDINATE` metres of the origin (beyond, the
  differences between agents lose every digit and the separation check overflows).

The functions only need ``len(agents)`` and the integration settings; they are the same for
every vehicle kind (the caller passes the width of one recorded row).
"""

from __future__ import annotations

import math
import os

from ..errors import ParameterError

__all__ = [
    "MAX_AGENTS",
    "MAX_CHECK_SAMPLES",
    "MAX_COORDINATE",
    "MAX_COUPLED_AGENTS",
    "MAX_STEPS",
    "STEP_COUNT_MAX",
    "check_agent_count",
    "check_integration_size",
    "memory_budget",
    "size_text",
]

MAX_AGENTS = 10_000
#: the largest count of steps (``integration.hold``, ``record_every``): the compiled loop's int64
STEP_COUNT_MAX = 2**63 - 1
MAX_COUPLED_AGENTS = 2_000
MAX_CHECK_SAMPLES = 100_000
MAX_STEPS = 10**11
MAX_COORDINATE = 1e9
DEFAULT_MEMORY_BUDGET = 4 * 2**30


def memory_budget() -> int:
    """Bytes a run may reserve for its records: ``FLEETFORM_MEMORY_BUDGET`` or 4 GiB."""
    raw = os.environ.get("FLEETFORM_MEMORY_BUDGET")
    if raw is None:
        return DEFAULT_MEMORY_BUDGET
    try:
        value = float(raw)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(f"FLEETFORM_MEMORY_BUDGET: must be a number of bytes > 0, got {raw!r}")
    return int(value)


def size_text(nbytes: float) -> str:
    """``13.4 GB`` style (decimal units)."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{int(nbytes)} bytes"


def check_agent_count(n: int, law: str = "none") -> None:
    """Reject a fleet larger than the documented limits (fast: before any per-agent work)."""
    if n > MAX_AGENTS:
        raise ParameterError(
            f"agents: {n:,} agents exceed the limit of {MAX_AGENTS:,} agents per scenario (docs/scenario-files.md, Limits)"
        )
    if law != "none" and n > MAX_COUPLED_AGENTS:
        raise ParameterError(
            f"agents: {n:,} agents exceed the limit of {MAX_COUPLED_AGENTS:,} for a coupled law "
            f"(coupling.law = {law!r}: the K̃ spectra of check are dense, O(n³); docs/scenario-files.md, Limits)"
        )


def check_integration_size(integration, n: int, row_values: int, step_values: int = 0) -> None:
    """Reject settings that ask for too many steps, reference samples or recorded bytes.

    integration: has dt, duration, record_every, check_samples (already validated as positive);
    n: number of agents; row_values: float64 values recorded per agent and sample; step_values:
    float64 values a run reserves per agent and integration step whatever record_every is (a
    precomputed reference grid)."""
    cs = integration.check_samples
    if cs > MAX_CHECK_SAMPLES:
        raise ParameterError(
            f"integration.check_samples: at most {MAX_CHECK_SAMPLES:,} reference samples, got {cs!r}"
        )
    steps = integration.duration / integration.dt
    if not steps <= MAX_STEPS:
        raise ParameterError(
            f"integration.duration: duration / dt = {integration.duration:g} s / {integration.dt:g} s = {steps:.3g} steps "
            f"exceeds the limit of {MAX_STEPS:.0e} steps; shorten integration.duration or raise integration.dt"
        )
    nsteps = int(round(steps))
    nrec = nsteps // integration.record_every + 2
    stored = 8.0 * n * (nrec * row_values + cs * 3 + nsteps * step_values)
    budget = memory_budget()
    if stored > budget and step_values and 8.0 * n * nsteps * step_values > budget / 2:
        raise ParameterError(
            f"integration.duration: the run would reserve {size_text(8.0 * n * nsteps * step_values)} for its "
            f"reference grid ({nsteps:,} steps × {n:,} agents), above the memory budget of {size_text(budget)} "
            "(FLEETFORM_MEMORY_BUDGET); shorten integration.duration or raise integration.dt"
        )
    if stored > budget:
        fit = (budget / (8.0 * n) - cs * 3 - nsteps * step_values) / row_values - 2  # records that fit
        hint = (
            f"; integration.record_every ≥ {math.ceil(nsteps / fit):,} would fit"
            if fit >= 1
            else "; fewer agents or integration.check_samples would fit"
        )
        raise ParameterError(
            f"integration.record_every: the run would store {nrec:,} samples × {n:,} agents × {row_values} values = "
            f"{size_text(stored)}, above the memory budget of {size_text(budget)} (FLEETFORM_MEMORY_BUDGET){hint}"
        )
