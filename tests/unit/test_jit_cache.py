"""A cold on-disk cache (empty when the test starts: the code is compiled, not loaded) and a warm
one (the same directory, loaded by a second process) give bit-identical runs, across the laws, a
fleet large enough for the parallel path, the continuous mode, the agent-SIMD path (which
session 6 found scalar in the compiling process and vectorized in a loading one; not reproduced
in session 15 with numba 0.68.1: docs/design.md) and the coupled SIMD path in agent blocks on
numba's threads.

On a machine whose cache is warm, the cold cache is an empty NUMBA_CACHE_DIR of this test's own
and the first process compiles everything. On a fresh checkout (CI) it is the suite's own cache,
still empty: the first process compiles the loop into it while a second one compiles the
controller object's sweeps (which the loop then loads) and the other parts, as ``fleetform
compile`` does, so that the suite compiles each once (tests/conftest.py, FILL_ENV)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from conftest import FILL_ENV

SCRIPT = """
import sys, numpy as np
from fleetform._jit import cache_is_cold
from fleetform.bench import bench_scenario
from fleetform.scenarios.thesis import thesis_line5, thesis_single
from fleetform.sim.integrate import simulate
from fleetform.sim.run import reference_scan, run
cold = cache_is_cold(simulate, reference_scan)
cases = [("single", thesis_single(duration=0.05, record_every=5, check_samples=11)),
         ("thesis", thesis_line5("complete", duration=0.05, record_every=5, check_samples=11)),
         ("consensus_cont", thesis_line5("path", law="consensus", duration=0.02, record_every=3,
                                         check_samples=11, control="continuous")),
         ("parallel", bench_scenario(80, 20, law="thesis")),
         ("simd", bench_scenario(37, 30)),  # the agent-SIMD path: scalar code when compiled, vector when loaded
         # the coupled SIMD path in two agent blocks on numba's threads: a cached function calling a
         # parallel one crashed when loaded from the cache (numba #8578, sim/simd_coupled.py)
         ("blocks_thesis", bench_scenario(131, 20, law="thesis")),
         ("blocks_consensus", bench_scenario(131, 20, law="consensus", graph="grid"))]
arrays = {}
for key, sc in cases:
    r = run(sc)
    for name in ("X", "U", "A", "S"):
        arrays[f"{key}_{name}"] = getattr(r, name)
np.savez(sys.argv[1], cold=cold, loaded=bool(simulate.stats.cache_hits), **arrays)
"""


#: the parts of ``fleetform compile`` that the cases above do not reach (the controller object
#: first: its sweeps are the loop's, which the cold process then loads, as in ``fleetform compile``),
#: then compiled functions that no part reaches and later tests call without the loop (the
#: reference state, the open-loop round trip, external references, the vehicle's on-board
#: attitude law, the rotor record). Each would else be compiled after the fill, beside the other
#: worker's tests, while the loop's last ≈ 100 s left a core idle here (session 17's CI timeline)
BESIDE = """
import numpy as np
from fleetform import api
from fleetform.cli.compile import _parts
from fleetform.control.controller import Controller
from fleetform.control.onboard import onboard_attitude
from fleetform.reference.external import ExternalReference
from fleetform.sim.run import flatness_round_trip, pack
from fleetform.vehicles import layout as L
from fleetform.vehicles.mixer import rotor_thrust_record
ran = []
for label, fn in _parts():
    if label.startswith(("controller object", "measured runs", "safety filter", "continuous mode")):
        fn()
        ran.append(label)
assert len(ran) == 4, ran  # a renamed part would else be left out without a word
sc = api.load("thesis-4.3-single", ["integration.duration=0.01"])
flatness_round_trip(sc, 0.002)
X, P = pack(sc)[:2]
Controller.from_scenario(sc).update(0.0, X, ExternalReference(np.zeros((1, 5, 3))))
onboard_attitude(X, P, np.eye(3).reshape(1, 9).copy(), np.zeros((1, 3)), np.zeros((1, 3)), np.ones(1), 0.0,
                 np.zeros((1, L.NU_OUT)))
rotor_thrust_record(np.zeros((2, 1, L.NX_HW)), P, np.zeros((2, 1, L.NU_OUT)), np.zeros((2, 1, 4)))
"""


def _env(cache):
    env = dict(os.environ, NUMBA_NUM_THREADS="2", FLEETFORM_THREADS="2")
    if cache is not None:  # None: the suite's own cache (empty on a fresh checkout)
        env["NUMBA_CACHE_DIR"] = str(cache)
    env.pop("NUMBA_DISABLE_JIT", None)
    return env


def _run(cache, out):
    res = subprocess.run([sys.executable, "-c", SCRIPT, str(out)], env=_env(cache), capture_output=True,
                         text=True, timeout=1800)  # fmt: skip
    assert res.returncode == 0, res.stderr
    return np.load(out)


def test_cold_and_warm_cache_give_identical_results(tmp_path):
    """In an empty cache of its own; or, where the suite's own cache had no quadrotor loop when the
    suite started (a fresh checkout: tests/conftest.py sets FILL_ENV), in that cache, which this
    test then fills for the rest of the suite (the other worker waits instead of compiling too),
    with a second process beside it that compiles the other parts of ``fleetform compile``."""
    fill = os.environ.get(FILL_ENV)
    beside = None
    if fill:
        cache = None
        Path(fill, "filling").touch()
        beside_log = open(tmp_path / "beside.log", "w")  # a file, not a pipe: it never blocks the process
        beside = subprocess.Popen([sys.executable, "-c", BESIDE], env=_env(None), stdout=subprocess.DEVNULL,
                                  stderr=beside_log)  # fmt: skip
    else:
        cache = tmp_path / "numba-cache"
        cache.mkdir()
    try:
        cold = _run(cache, tmp_path / "cold.npz")
    finally:
        if beside is not None:
            try:
                beside.wait(timeout=1800)
            except subprocess.TimeoutExpired:
                beside.kill()
                beside.wait()
            beside_log.close()
        if fill:
            Path(fill, "filled").touch()
    if beside is not None:
        assert beside.returncode == 0, (tmp_path / "beside.log").read_text()
    assert bool(cold["cold"]) and not bool(cold["loaded"])  # compiled in the process
    assert cache is None or any(cache.rglob("*.nbi"))  # and written to the cache (the next run loads it)
    warm = _run(cache, tmp_path / "warm.npz")
    assert not bool(warm["cold"]) and bool(warm["loaded"])  # loaded from the cache
    keys = [k for k in cold.files if k not in ("cold", "loaded")]
    assert len(keys) == 28
    for k in keys:
        assert np.array_equal(cold[k], warm[k], equal_nan=True), k


# --- an edited helper in another module recompiles (fleetform._jit.package_stamp) ---------------

HELPER = "from fleetform._jit import njit\n\n\n@njit\ndef helper(x):\n    return x + {value}\n"
CALLER = """import numba
from fleetform._jit import njit
from .helper import helper


@njit
def stamped(x):  # fleetform's njit: keyed to every numba module of the package
    return helper(x)


@numba.njit(cache=True)
def plain(x):  # numba's own key: this file only
    return helper(x)
"""
CALL = """
import sys
from pkg.caller import plain, stamped
print(stamped(1.0), bool(stamped.stats.cache_hits), plain(1.0), bool(plain.stats.cache_hits))
"""


def test_an_edited_helper_recompiles_its_callers(tmp_path):
    """A caller cached with fleetform's njit is recompiled when a helper in another module changes,
    and loaded from the cache otherwise. numba's own key (the caller's file) keeps the old machine
    code: the trap this guards against (if numba ever tracks helpers, the last check says so)."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "caller.py").write_text(CALLER)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), PYTHONPATH=f"{tmp_path}{os.pathsep}"
               + os.environ.get("PYTHONPATH", ""))  # fmt: skip
    env.pop("NUMBA_DISABLE_JIT", None)

    edits = iter(range(1, 100))

    def call(value: float):
        helper = pkg / "helper.py"
        helper.write_text(HELPER.format(value=value))
        # each write a later modification time, whole seconds apart, and no bytecode of the last
        # one: Python reuses a .pyc whose recorded source size and whole-second time still match
        # (the same size here), which would run the old helper (seen once in CI, under load)
        t = helper.stat().st_mtime + 2 * next(edits)
        os.utime(helper, (t, t))
        shutil.rmtree(pkg / "__pycache__", ignore_errors=True)
        out = subprocess.run(
            [sys.executable, "-c", CALL], env=env, capture_output=True, text=True, timeout=300
        )
        assert out.returncode == 0, out.stderr
        s, s_hit, p, p_hit = out.stdout.split()
        return float(s), s_hit == "True", float(p), p_hit == "True"

    assert call(1.0) == (2.0, False, 2.0, False)  # compiled and cached
    assert call(1.0) == (2.0, True, 2.0, True)  # unchanged: both loaded from the cache
    stamped, stamped_hit, plain, plain_hit = call(5.0)  # the helper edited
    assert (stamped, stamped_hit) == (6.0, False)  # recompiled with the new helper
    assert (plain, plain_hit) == (2.0, True), "numba now tracks helpers; fleetform._jit._stamped may go"


def test_first_calls_name_what_a_loop_compiled():
    """overload_counts/first_calls (the station's and vehicles' in-flight watch): a function's first
    call in the process is reported, a second call with the same types is not, new types are."""
    from fleetform._jit import first_calls, njit, overload_counts

    @njit(cache=False)
    def twice(x):
        return 2 * x

    name = f"{twice.py_func.__module__}.{twice.py_func.__qualname__}"
    before = overload_counts()
    assert before[name] == 0 and first_calls(before) == []
    twice(1.0)
    assert first_calls(before) == [name]
    again = overload_counts()
    twice(2.0)
    assert first_calls(again) == []
    twice(np.arange(3))
    assert first_calls(again) == [name]


_BLAS_PROBE = """
import sys
import fleetform._jit  # imports numba.np.arraymath with its BLAS probe deferred
import numba
import numba.np.arraymath as arraymath
import numpy as np
print("AFTER_IMPORT", "scipy.linalg" in sys.modules, arraymath._HAVE_BLAS)

@numba.njit(cache=False)
def dot(a, b):
    return np.dot(a, b), a @ b

a = np.arange(1.0, 8.0) / 3.0
b = np.cos(np.arange(7.0))
d, m = dot(a, b)
print("AFTER_COMPILE", "scipy.linalg.cython_blas" in sys.modules, d == np.dot(a, b), m == a @ b)
"""


def test_numba_keeps_blas_with_its_import_time_probe_deferred():
    """Issue 11: fleetform imports numba.np.arraymath without the BLAS probe it runs at import (all
    of scipy.linalg, ≈ 0.2–0.3 s of a warm `check`). numba's flag ends as the probe would set it,
    and a function that needs BLAS still gets it: a 1-D np.dot and @ compiled after fleetform's
    import import scipy's BLAS then and agree with numpy's to the bit."""
    out = subprocess.run([sys.executable, "-c", _BLAS_PROBE], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "AFTER_IMPORT False True" in out.stdout, out.stdout
    assert "AFTER_COMPILE True True True" in out.stdout, out.stdout
