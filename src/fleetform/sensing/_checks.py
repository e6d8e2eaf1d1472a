"""Validation helpers shared by the sensor and estimator configs.

Each raises :class:`fleetform.errors.ParameterError` with ONE line naming the field (a dotted path
such as ``localization.rate_hz``) and the offending value, before any work starts.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError

__all__ = ["finite", "nonnegative", "positive", "probability", "vector3"]


def finite(field: str, value) -> float:
    """``value`` as a finite float."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{field}: must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ParameterError(f"{field}: must be finite, got {v!r}")
    return v


def positive(field: str, value) -> float:
    """A finite float > 0."""
    v = finite(field, value)
    if not v > 0.0:
        raise ParameterError(f"{field}: must be > 0, got {v!r}")
    return v


def nonnegative(field: str, value) -> float:
    """A finite float ≥ 0."""
    v = finite(field, value)
    if v < 0.0:
        raise ParameterError(f"{field}: must be ≥ 0, got {v!r}")
    return v


def probability(field: str, value) -> float:
    """A finite float in [0, 1]."""
    v = finite(field, value)
    if not 0.0 <= v <= 1.0:
        raise ParameterError(f"{field}: must be a probability in [0, 1], got {v!r}")
    return v


def vector3(field: str, value) -> tuple[float, float, float]:
    """A scalar (the same on all three axes) or three values, each finite and ≥ 0."""
    a = np.asarray(value, dtype=float) if not isinstance(value, str) else None
    if a is None or a.shape not in ((), (3,)):
        raise ParameterError(f"{field}: must be one value or three values, got {value!r}")
    a = np.broadcast_to(a, (3,))
    return tuple(nonnegative(f"{field}[{k}]" if np.ndim(value) else field, x) for k, x in enumerate(a))
