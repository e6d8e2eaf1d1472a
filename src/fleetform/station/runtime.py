"""What every station process shares: the flight clock, the start handshake with ``fly``, the
ports, the records and the measurement of what rate the machine holds.

The flight clock is ``time.monotonic()`` (CLOCK_MONOTONIC, one clock for all processes of the
machine) minus the start instant. Under ``fly`` a process prints ``ready`` on stdout once it is
bound, compiled and has shaken hands, then reads ``start T`` (T: the monotonic start instant) on
stdin; run by hand (``--now``) it starts when ready.
"""

from __future__ import annotations

import ctypes
import io
import select
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._atomic import write_bytes
from ..errors import ParameterError
from .network import NetworkConfig, port_stride

__all__ = [
    "Ports",
    "die_with_parent",
    "measure",
    "port_stride",
    "save_record",
    "stop_on_sigterm",
    "wait_start",
]


@dataclass(frozen=True)
class Ports:
    """Loopback ports of a fleet of ``n`` vehicles from ``network.port`` = B, in blocks of
    S = :func:`port_stride` (100 up to 98 vehicles): the station listens on B, vehicle N on B + N,
    the relays of vehicle N on B + S + N (uplink) and B + 2S + N (downlink), the localization
    relay on B + S − 1, the localization source's truth port on B + 3S. The last port is B + 3S."""

    base: int
    n: int = 0

    @property
    def stride(self) -> int:
        return port_stride(self.n)

    @property
    def station(self) -> int:
        return self.base

    def vehicle(self, n: int) -> int:
        return self.base + n

    def uplink_relay(self, n: int) -> int:
        return self.base + self.stride + n

    def downlink_relay(self, n: int) -> int:
        return self.base + 2 * self.stride + n

    @property
    def localization_relay(self) -> int:
        return self.base + self.stride - 1

    @property
    def locate(self) -> int:
        """The localization source's truth port (simulation only, station/locate.py)."""
        return self.base + 3 * self.stride


def die_with_parent() -> None:
    """Ask Linux to SIGKILL this process when its parent dies (prctl PR_SET_PDEATHSIG): children
    of ``fly`` never outlive it. A no-op elsewhere."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1
    except OSError:
        pass


def stop_on_sigterm() -> None:
    """Make SIGTERM a clean stop: ``SystemExit(143)`` raised in the main thread, so that the
    ``finally`` of a flight loop runs (the record saved, the stream store persisted) and the
    process exits with 128 + 15. ``fly`` stops its children with SIGTERM (SIGKILL after a grace
    period); with the default action the station died without its record and ``flight.json``
    lacked its ``station`` section. A second SIGTERM is ignored while the first one's stop runs."""

    def stop(signum, frame):
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, stop)


def wait_start(now: bool, idle=None, timeout: float = 600.0) -> float:
    """The monotonic start instant: immediately with ``now``, else print ``ready`` and wait for
    ``start T`` on stdin, calling ``idle()`` about every 0.1 s meanwhile (heartbeats)."""
    if now:
        return time.monotonic()
    print("ready", flush=True)
    deadline = time.monotonic() + timeout
    buf = ""
    while time.monotonic() < deadline:
        ready, _, _ = select.select([sys.stdin], [], [], 0.1)
        if ready:
            chunk = sys.stdin.readline()
            if not chunk:
                raise ParameterError("start: stdin closed before the start instant came")
            buf = chunk.strip()
            if buf.startswith("start "):
                return float(buf.split()[1])
        if idle is not None:
            idle()
    raise ParameterError("start: no start instant within the timeout")


def measure(fn, repeats: int = 200) -> float:
    """The median (s) of ``repeats`` calls of ``fn()`` after one warm-up call (the median: on a
    shared machine a tail percentile measures the other processes, not this loop's work)."""
    fn()
    ts = np.empty(repeats)
    for k in range(repeats):
        t = time.perf_counter()
        fn()
        ts[k] = time.perf_counter() - t
    return float(np.median(ts))


def check_rate(what: str, period: float, cost: float, share: float = 0.5) -> None:
    """Refuse a loop whose measured cost per cycle exceeds ``share`` of its period."""
    if cost > share * period:
        raise ParameterError(
            f"network.{what}: {1 / period:g} Hz leaves {period * 1e3:.3g} ms per cycle; this machine "
            f"needs {cost * 1e3:.3g} ms (median measured at start), more than {share:.0%} of it"
        )


def control_period(net: NetworkConfig, dt: float) -> tuple[float, int, int]:
    """(control period T (s), plant steps per vehicle tick, ticks per control period): the vehicle
    ticks at about imu_rate with a whole number of plant steps dt, and T is a whole number of
    ticks and of milliseconds (states are stamped in ms)."""
    T = 1.0 / net.control_rate
    steps = max(1, int(round(1.0 / (net.imu_rate * dt))))
    tick = steps * dt
    ticks = int(round(T / tick))
    if ticks < 1 or abs(ticks * tick - T) > 1e-9 or abs(T * 1000 - round(T * 1000)) > 1e-9:
        raise ParameterError(
            f"network.control_rate: the period 1/{net.control_rate:g} s must be a whole number of "
            f"milliseconds and of vehicle ticks ({steps} × dt = {tick:g} s at imu_rate {net.imu_rate:g} Hz)"
        )
    return T, steps, ticks


def save_record(path, **arrays) -> None:
    """Write arrays to an .npz file atomically."""
    bio = io.BytesIO()
    np.savez(bio, **arrays)
    write_bytes(Path(path), bio.getvalue())
