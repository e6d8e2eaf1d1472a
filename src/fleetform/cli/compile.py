"""``fleetform compile``: compile the hot path into numba's on-disk cache ahead of the first run.

A fresh install compiles on first use (a minute or more); this command does it where a wait is
expected, with one progress line per part, so that the first ``check`` and ``run`` start at once.
It runs tiny scenarios of each vehicle kind (the compiled loop has one signature for every law and
mode, so one run per kind compiles it all) and prints where the cache lives.

With ``--jobs 2`` (the default) the parts run in two processes that share the cache: this one
compiles the quadrotor loop, a forked one the controller object first and then the other parts.
The loop's body reaches the controller's sweeps only after its agent-SIMD paths, and by then the
other process has cached them, so the loop loads them instead of compiling them again. A last
pass in a new process runs every part once more on the warm cache (seconds): it compiles
whatever the two processes' writes of one cache index left out."""

from __future__ import annotations

import argparse
import sys
import time

from .common import EXIT_FAILURE, EXIT_OK

HELP = "compile the simulation code ahead of the first run (a minute or more, once per install)"
DESCRIPTION = (
    "Compile the numba hot path (checks, quadrotor loop, unicycle loop, controller object, measured runs, "
    "safety filter) into the on-disk cache, with "
    "a progress line per part; later commands start without compiling. Safe to rerun: a warm cache "
    "loads in seconds."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("--jobs", type=int, choices=(1, 2), default=2,
                   help="processes that compile side by side (default 2: the loop here, the other parts beside it)")  # fmt: skip


def _parts():
    """(label, callable) of the compile steps: each runs a tiny case through the compiled code."""
    from .. import api

    def quad_check():
        api.check(api.load("thesis-4.3-single", ["integration.duration=0.01"]))

    def quad_run():  # the checks are a part of their own (compiled beside this one with --jobs 2)
        from ..sim.run import run

        run(api.load("thesis-4.3-pair-k5", ["integration.duration=0.01"]), check_first=False)

    def unicycle():
        api.run(api.load("thesis-3.4-unicycles", ["integration.duration=0.01"]))

    def controller():  # at the initial state: the controller's sweeps without the loop
        from ..control.controller import Controller
        from ..sim.run import pack

        sc = api.load("thesis-4.3-pair-k5", ["integration.duration=0.01"])
        Controller.from_scenario(sc).update(0.0, pack(sc)[0])

    def measured():  # longer than the camera's worst delay (0.43 s), or the run is refused
        api.run(api.load("appendix-a-pair-observer", ["integration.duration=0.5"]))

    def safety():
        api.run(api.load("robust-swap", ["integration.duration=0.01"]))

    def continuous():  # its stage sweeps alone: through a run it would compile the loop beside the other process
        import numpy as np

        from ..sim import simd_continuous as sc_simd
        from ..sim.frame import make_workspace
        from ..sim.run import pack
        from ..sim.simd import shape_vectors

        X, P, form, shapes, dist = pack(api.load("thesis-4.3-single", ["integration.control='continuous'"]))
        assert sc_simd.eligible(0, X, P, shapes, dist)
        ws = make_workspace(X.shape[0])
        e = np.empty_like(X)
        sc_simd.advance(
            X,
            e,
            P,
            form,
            shape_vectors(shapes, 0.0, ws),
            0.0,
            1e-3,
            0,
            1,
            ws,
            np.empty(4 * X.size),
            e.copy(),
            e.copy(),
        )

    return (
        ("quadrotor checks (reference scan)", quad_check),
        ("quadrotor loop (controller, coupling laws, RK4)", quad_run),
        ("unicycle loop", unicycle),
        ("controller object (Controller.update)", controller),
        ("measured runs (camera, IMU, observer)", measured),
        ("safety filter (staged controller)", safety),
        ("continuous mode's SIMD path (stage sweeps)", continuous),
    )


#: the parts that a second process compiles with --jobs 2 (indices into _parts(); the controller
#: object first: the loop of this process loads its sweeps from the cache; the continuous mode's
#: stage sweeps last, done before the loop here)
BESIDE = (3, 0, 2, 4, 5, 6)


def _run_parts(indices, say, total) -> None:
    parts = _parts()
    for k in indices:
        label, fn = parts[k]
        say(f"  [{k + 1}/{total}] {label} …")
        t0 = time.perf_counter()
        fn()
        say(f"  [{k + 1}/{total}] {label}: {time.perf_counter() - t0:.1f} s")


def _beside(indices, quiet: bool, total: int) -> None:
    """The forked process's parts (its exit code says whether they ran)."""
    import os
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's: it stops this process
    say = (lambda *a: None) if quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
    try:
        _run_parts(indices, say, total)
    except Exception as exc:  # reported here in one line, and by the parent with the exit code
        print(f"error: compile: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
        os._exit(1)
    os._exit(0)


def handler(args: argparse.Namespace) -> int:
    say = (lambda *a: None) if args.quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
    t_all = time.perf_counter()
    say("compiling fleetform's simulation code (once per install; later runs start at once)")
    total = len(_parts())
    import multiprocessing

    if args.jobs == 1 or "fork" not in multiprocessing.get_all_start_methods():  # no fork: one process
        _run_parts(range(total), say, total)
    else:
        import subprocess

        # forked before this process compiles or loads a compiled function: no threads yet
        child = multiprocessing.get_context("fork").Process(target=_beside, args=(BESIDE, args.quiet, total))
        child.start()
        try:
            _run_parts([k for k in range(total) if k not in BESIDE], say, total)
        except BaseException:  # Ctrl-C or an error here: the other process stops as well
            child.terminate()
            raise
        finally:
            child.join()
        if child.exitcode != 0:
            print(f"error: compile: the second compiling process ended with exit code {child.exitcode}",
                  file=sys.stderr)  # fmt: skip
            return EXIT_FAILURE
        # every part once more, in a new process on the warm cache: it compiles what the two
        # processes' concurrent writes of one cache index may have left out (seconds otherwise)
        t0 = time.perf_counter()
        again = subprocess.run([sys.executable, "-m", "fleetform.cli", "compile", "--quiet", "--jobs", "1"],
                               check=False)  # fmt: skip
        if again.returncode != 0:
            return again.returncode
        say(f"  checked: every part loads from the cache ({time.perf_counter() - t0:.1f} s)")
    import numba

    say(
        f"done in {time.perf_counter() - t_all:.1f} s (cache: {numba.config.CACHE_DIR or 'next to the sources'})"
    )
    return EXIT_OK
