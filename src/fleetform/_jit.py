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

Cache invalidation. numba keys a function's cache entry to its own source file only (a hash of
that file). A compiled function also contains every helper it calls, most inlined from other
modules (``geometry``, ``control``, …), and an edit of one of those left the old machine code in
use without a word: the same results and the same speed as before the edit. :func:`njit` adds to
each entry's key a hash of every module of the function's package that compiles with numba
(:func:`package_stamp`), so an edit of any of them recompiles, and nothing else does.
"""

from __future__ import annotations

import functools
import hashlib
import sys
from pathlib import Path

import llvmlite.binding as _llvm

# LLVM's loop vectorizer gives up on a loop whose runtime overlap and no-wrap checks exceed 16;
# the agent loop of the SIMD path (sim/simd.py) reads and writes 19 strided state entries per
# agent and needs more. Set before numba compiles anything (it only raises a limit: where LLVM
# vectorized before, it still does; where it adds checks they are run, not assumed).
_llvm.set_option("", "-vectorize-scev-check-threshold=1000")


import numba  # noqa: E402


def _import_arraymath_with_blas_probe_deferred() -> None:
    """Import ``numba.np.arraymath`` (numba imports it when it first loads or compiles a function)
    without its import-time BLAS probe.

    That probe imports ``scipy.linalg.cython_blas``, i.e. all of scipy.linalg: ≈ 0.2–0.3 s of a
    warm ``fleetform check`` (≈ 1 s, issue 11), only to set ``arraymath._HAVE_BLAS``, which numba
    reads when it types a 1-D ``np.dot``/``np.vdot`` (BLAS if set, a plain loop if not). No compiled
    function of fleetform calls either. The import is answered "not found" for the moment of
    arraymath's import (``sys.modules[name] = None`` fails that one import without importing scipy)
    and the flag is then set to what the probe would have found: scipy is a dependency of fleetform
    and numba imports its BLAS by itself where a function needs it (``numba.np.linalg.ensure_blas``
    when ``np.dot``, ``@`` or ``np.linalg`` is typed). So numba compiles the same code as with the
    probe (tests/unit/test_jit_cache.py). Done once, before anything else imports arraymath; if
    something already has, or scipy's BLAS is already imported, there is nothing to save."""
    import importlib.util

    probe = "scipy.linalg.cython_blas"
    if (
        "numba.np.arraymath" in sys.modules
        or probe in sys.modules
        or importlib.util.find_spec("scipy") is None
    ):
        return
    sys.modules[probe] = None  # type: ignore[assignment]
    try:
        import numba.np.arraymath as arraymath
    finally:
        if sys.modules.get(probe, 0) is None:
            del sys.modules[probe]
    if hasattr(arraymath, "_HAVE_BLAS"):
        arraymath._HAVE_BLAS = True


_import_arraymath_with_blas_probe_deferred()

__all__ = ["announce_if_cold", "cache_is_cold", "first_calls", "njit", "overload_counts", "package_stamp"]

#: every dispatcher made by :func:`njit`, for :func:`overload_counts`
_DISPATCHERS: list = []

COMPILING_MESSAGE = "compiling (first run only)…"


def njit(fn=None, **kwargs):
    """``numba.njit`` with ``cache=True`` and IEEE semantics (no fastmath) by default."""
    kwargs.setdefault("cache", True)
    kwargs.setdefault("fastmath", False)
    kwargs.setdefault("error_model", "numpy")
    if fn is None:
        return lambda f: _stamped(numba.njit(**kwargs)(f))
    return _stamped(numba.njit(**kwargs)(fn))


@functools.cache
def package_stamp(root: str) -> str:
    """SHA-256 of every ``.py`` file under ``root`` (a package's directory) that uses numba
    (contains "njit"), paths and contents in sorted order: what a compiled function of that package
    may contain. Computed once per process and package (≈ 150 files, a few milliseconds)."""
    h = hashlib.sha256()
    for path in sorted(Path(root).rglob("*.py")):
        data = path.read_bytes()
        if b"njit" in data:
            h.update(path.relative_to(root).as_posix().encode())
            h.update(hashlib.sha256(data).digest())
    return h.hexdigest()


def _stamped(dispatcher):
    """Key ``dispatcher``'s cache entries to :func:`package_stamp` of its top-level package as well
    as to its own file (numba's stamp), so an edited helper in another module recompiles."""
    if hasattr(dispatcher, "overloads"):
        _DISPATCHERS.append(dispatcher)
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    stamp = getattr(cache_file, "_source_stamp", None)
    if stamp is None:  # no cache: NUMBA_DISABLE_JIT (a plain function), or cache=False
        return dispatcher
    module = getattr(dispatcher.py_func, "__module__", None) or ""
    root = getattr(sys.modules.get(module.partition(".")[0]), "__path__", None)
    if not root:  # a function outside a package (a script, a test module)
        return dispatcher
    cache_file._source_stamp = (stamp, package_stamp(str(list(root)[0])))
    return dispatcher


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


def overload_counts() -> dict[str, int]:
    """{module.qualname: number of compiled signatures} of every :func:`njit` function imported so far
    (compiled in this process or loaded from the cache). Empty with the JIT off."""
    return {f"{d.py_func.__module__}.{d.py_func.__qualname__}": len(d.overloads) for d in _DISPATCHERS}


def first_calls(before: dict[str, int]) -> list[str]:
    """The functions that gained a compiled signature since ``before`` (an :func:`overload_counts`):
    in a real-time loop each is a stall (a compile takes seconds, a cache load tens of ms)."""
    return sorted(k for k, c in overload_counts().items() if c > before.get(k, 0))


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
