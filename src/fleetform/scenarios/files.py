"""Scenario files: TOML in, :class:`~fleetform.sim.model.Scenario` (quadrotors) or
:class:`~fleetform.unicycle.model.UnicycleScenario` (unicycles) out, and back, losslessly.

- :func:`load` / :func:`loads` parse and validate a file (schema: :mod:`fleetform.scenarios.schema`,
  reference: ``docs/scenario-files.md``) and build the frozen objects; the top-level key
  ``vehicle`` (``"quadrotor"``, the default, or ``"unicycle"``) selects the schema. Any problem raises
  :class:`~fleetform.errors.ParameterError` with one line ``FILE: dotted.path: problem, got VALUE``
  (agents by name where the name is usable: ``agents[uav2].params.mass``), before any work starts.
  What needs the whole scenario (K̃ singular, thrust margins, separation) is left to
  :func:`fleetform.sim.run.check` (:func:`fleetform.unicycle.run.check` for unicycles).
- :func:`dumps` / :func:`save` write a scenario (``save`` atomically). Each signal is written in the
  friendliest form that rebuilds it bit for bit (a bare constant, a kind, or the exact
  ``kind = "terms"`` parameter table), matrices as a number when they are number·I, floats as
  ``repr`` and integers as integers, so ``loads(dumps(s))`` equals ``s`` (see :func:`difference`)
  and ``dumps(loads(dumps(s))) == dumps(s)``.
- :func:`export` writes the registry's scenarios (both kinds) as files (the shipped copies live in
  ``scenarios/files/NAME.toml``); :func:`resolve` turns a command-line argument (a shipped name or a
  path) into a scenario.

Not representable, and so refused by :func:`dumps`: ``Agent.printed_forms`` ≠ 0 (negative-control
test flags), an initial state with both ``R`` and a non-zero ``rpy``, and a unicycle's initial that
is neither an ``InitialState`` nor an ``InitialErrors``. The ``agent`` label of
``QuadrotorParams`` / ``QuadrotorGains`` (``UnicycleParams`` / ``UnicycleGains``) is not stored:
loading sets it to the agent's name. A unicycle file writes ``vehicle = "unicycle"``; a quadrotor
file leaves ``vehicle`` out (its default).

The reader lives in :mod:`fleetform.scenarios.reader`, the writer in
:mod:`fleetform.scenarios.writer` (both on :mod:`fleetform.scenarios.toml_text`); this module
gathers them (the names above import from here) with the shipped files and the comparison.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from ..reference import signals as sig
from .reader import HEADER, load, loads  # noqa: F401 (the public reader)
from .writer import dumps, save, value_text  # noqa: F401 (the public writer)

__all__ = [
    "SHIPPED_DIR",
    "difference",
    "dumps",
    "load",
    "loads",
    "save",
    "value_text",
]

#: the shipped scenario files, one per scenario of the registry (quadrotors and unicycles)
SHIPPED_DIR = Path(__file__).with_name("files")


# === comparison ===================================================================================


def _same_number(a, b) -> bool:
    if isinstance(a, int | np.integer) and isinstance(b, int | np.integer):
        return int(a) == int(b)
    x, y = float(a), float(b)
    if math.isnan(x) or math.isnan(y):
        return math.isnan(x) and math.isnan(y)
    return x == y and math.copysign(1.0, x) == math.copysign(1.0, y)


def _is_num(v) -> bool:
    return isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool | np.bool_)


def difference(a, b, path: str = "scenario") -> str | None:
    """The first difference between two scenarios (or any parts of them) as ``"path: a vs b"``,
    or None if they are equal by value: dataclasses field by field, numpy arrays and signal
    parameters bit for bit (so 0.0 and −0.0 differ), signal descriptions, numbers by value (an
    int equals the float of the same value), containers by type and element."""
    if isinstance(a, sig.Signal) or isinstance(b, sig.Signal):
        if not (isinstance(a, sig.Signal) and isinstance(b, sig.Signal)):
            return f"{path}: {type(a).__name__} vs {type(b).__name__}"
        if a.params.shape != b.params.shape:
            return f"{path}.params: shape {a.params.shape} vs {b.params.shape}"
        if a.params.tobytes() != b.params.tobytes():
            c, j = (int(i) for i in np.argwhere(a.params.view(np.uint64) != b.params.view(np.uint64))[0])
            return f"{path}.params[{c}, {sig.SLOT_NAMES[j]}]: {a.params[c, j]!r} vs {b.params[c, j]!r}"
        if a.description != b.description:
            return f"{path}.description: {a.description!r} vs {b.description!r}"
        return None
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        if type(a) is not type(b):
            return f"{path}: {type(a).__name__} vs {type(b).__name__}"
        for f in dataclasses.fields(a):
            d = difference(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
            if d:
                return d
        return None
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        try:
            A, B = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        except (TypeError, ValueError):
            return f"{path}: {a!r} vs {b!r}"
        if A.shape != B.shape or A.tobytes() != B.tobytes():
            return f"{path}: {A.tolist()!r} vs {B.tolist()!r}"
        return None
    if isinstance(a, tuple | list) or isinstance(b, tuple | list):
        if type(a) is not type(b) or len(a) != len(b):
            return f"{path}: {a!r} vs {b!r}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            d = difference(x, y, f"{path}[{i}]")
            if d:
                return d
        return None
    if _is_num(a) and _is_num(b):
        return None if _same_number(a, b) else f"{path}: {a!r} vs {b!r}"
    if type(a) is not type(b) or a != b:
        return f"{path}: {a!r} vs {b!r}"
    return None
