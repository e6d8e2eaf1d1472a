"""``fleetform compile``: compile the hot path into numba's on-disk cache ahead of the first run.

A fresh install compiles on first use (a minute or more); this command does it where a wait is
expected, with one progress line per part, so that the first ``check`` and ``run`` start at once.
It runs tiny scenarios of each vehicle kind (the compiled loop has one signature for every law and
mode, so one run per kind compiles it all) and prints where the cache lives."""

from __future__ import annotations

import argparse
import sys
import time

from .common import EXIT_OK

HELP = "compile the simulation code ahead of the first run (a minute or more, once per install)"
DESCRIPTION = (
    "Compile the numba hot path (checks, quadrotor loop, unicycle loop, controller object, measured runs, "
    "safety filter) into the on-disk cache, with "
    "a progress line per part; later commands start without compiling. Safe to rerun: a warm cache "
    "loads in seconds."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")


def _parts():
    """(label, callable) of the compile steps: each runs a tiny case through the compiled code."""
    from .. import api

    def quad_check():
        api.check(api.load("thesis-4.3-single", ["integration.duration=0.01"]))

    def quad_run():
        api.run(api.load("thesis-4.3-pair-k5", ["integration.duration=0.01"]))

    def unicycle():
        api.run(api.load("thesis-3.4-unicycles", ["integration.duration=0.01"]))

    def controller():
        from ..control.controller import Controller

        sc = api.load("thesis-4.3-pair-k5", ["integration.duration=0.01"])
        Controller.from_scenario(sc).update(0.0, api.run(sc).X[0])

    def measured():  # longer than the camera's worst delay (0.43 s), or the run is refused
        api.run(api.load("appendix-a-pair-observer", ["integration.duration=0.5"]))

    def safety():
        api.run(api.load("robust-swap", ["integration.duration=0.01"]))

    return (
        ("quadrotor checks (reference scan)", quad_check),
        ("quadrotor loop (controller, coupling laws, RK4)", quad_run),
        ("unicycle loop", unicycle),
        ("controller object (Controller.update)", controller),
        ("measured runs (camera, IMU, observer)", measured),
        ("safety filter (staged controller)", safety),
    )


def handler(args: argparse.Namespace) -> int:
    say = (lambda *a: None) if args.quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
    t_all = time.perf_counter()
    say("compiling fleetform's simulation code (once per install; later runs start at once)")
    parts = _parts()
    for k, (label, fn) in enumerate(parts, 1):
        say(f"  [{k}/{len(parts)}] {label} …")
        t0 = time.perf_counter()
        fn()
        say(f"  [{k}/{len(parts)}] {label}: {time.perf_counter() - t0:.1f} s")
    import numba

    say(
        f"done in {time.perf_counter() - t_all:.1f} s (cache: {numba.config.CACHE_DIR or 'next to the sources'})"
    )
    return EXIT_OK
