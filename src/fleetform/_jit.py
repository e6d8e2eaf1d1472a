"""One place that decides how hot-path functions are compiled.

Every function of the hot path (reference, controller, dynamics, integrator) is decorated with
:func:`njit` from here: numba nopython mode with an on-disk cache, so a second run of a session
starts without recompiling. With the environment variable ``NUMBA_DISABLE_JIT=1`` numba returns
the plain Python functions, which the test suite runs on a small case to debug and to check that
both paths agree.

The first run after an install compiles (a minute or more); :func:`cache_is_cold` tells whether a
compiled function has an entry in the on-disk cache yet, and :func:`announce_if_cold` says so on
a terminal ("compiling (first run only)…") instead of waiting silently. ``fleetform compile``
fills the cache ahead of time.
"""

from __future__ import annotations

import sys

import numba

__all__ = ["announce_if_cold", "cache_is_cold", "njit"]

COMPILING_MESSAGE = "compiling (first run only)…"


def njit(fn=None, **kwargs):
    """``numba.njit`` with ``cache=True`` and IEEE semantics (no fastmath) by default."""
    kwargs.setdefault("cache", True)
    kwargs.setdefault("fastmath", False)
    kwargs.setdefault("error_model", "numpy")
    if fn is None:
        return lambda f: numba.njit(**kwargs)(f)
    return numba.njit(**kwargs)(fn)


def cache_is_cold(*dispatchers) -> bool:
    """True if one of the compiled functions is neither compiled in this process nor has a valid
    entry in numba's on-disk cache index (then its first call compiles). False with the JIT off."""
    for d in dispatchers:
        if not hasattr(d, "overloads"):  # NUMBA_DISABLE_JIT: a plain function
            continue
        if d.overloads:
            continue
        try:
            index = d._cache._cache_file._load_index()  # {} if missing or stale (source changed)
        except Exception:  # an unreadable or foreign index: numba will compile
            return True
        if not index:
            return True
    return False


_announced = False


def announce_if_cold(*dispatchers, stream=None) -> bool:
    """Print :data:`COMPILING_MESSAGE` once per process on a terminal's stderr (or on ``stream``) if
    the functions still have to be compiled; returns whether the cache was cold."""
    global _announced
    cold = cache_is_cold(*dispatchers)
    out = stream if stream is not None else sys.stderr
    if cold and not _announced and (stream is not None or out.isatty()):
        print(COMPILING_MESSAGE, file=out, flush=True)
        _announced = True
    return cold
