"""One place that decides how hot-path functions are compiled.

Every function of the hot path (reference, controller, dynamics, integrator) is decorated with
:func:`njit` from here: numba nopython mode with an on-disk cache, so a second run of a session
starts without recompiling. With the environment variable ``NUMBA_DISABLE_JIT=1`` numba returns
the plain Python functions, which the test suite runs on a small case to debug and to check that
both paths agree.
"""

from __future__ import annotations

import numba

__all__ = ["njit"]


def njit(fn=None, **kwargs):
    """``numba.njit`` with ``cache=True`` and IEEE semantics (no fastmath) by default."""
    kwargs.setdefault("cache", True)
    kwargs.setdefault("fastmath", False)
    kwargs.setdefault("error_model", "numpy")
    if fn is None:
        return lambda f: numba.njit(**kwargs)(f)
    return numba.njit(**kwargs)(fn)
