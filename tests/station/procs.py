"""fly's child processes started by hand in the station tests (``fleetform vehicle|locate ...``),
and their end: killed and reaped whatever the test did meanwhile, so that none outlives it."""

from __future__ import annotations

import subprocess
import sys
from contextlib import contextmanager

from fleetform.station import fly as fly_mod


def started(scenario_file, keys, *argvs) -> list[subprocess.Popen]:
    """Processes of fly's (``fleetform vehicle|locate ...``, one per argv) started side by side
    and waiting for their start, once each printed ``ready`` (bound, compiled, handshaking)."""
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", fly_mod._MAIN, *argv, str(scenario_file), "--keys", str(keys)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        for argv in argvs
    ]
    for p in procs:
        assert p.stdout.readline().strip() == "ready", p.stderr.read()
    return procs


@contextmanager
def killed_after(procs):
    """Run the body, then kill and reap every process of ``procs``, also if the body raised."""
    try:
        yield procs
    finally:
        for p in procs:
            p.kill()
            p.wait()


def nothing_compiled_in_flight(stats) -> None:
    """No numba function compiled (or loaded from the cache) inside a real-time loop, the
    station's or a vehicle's: each is a stall (a cold ESKF compile on the first detection held
    the station 4-5 s and its vehicles' watchdogs landed them)."""
    if "station" in stats:  # absent: a station killed (SIGKILL) before it wrote its record
        assert stats["station"]["compiled_in_flight"] == [], stats["station"]
    for nm, v in stats["vehicles"].items():
        assert v["compiled_in_flight"] == [], (nm, v)
