"""Station timing figures (a benchmark that prints, never a test):
``python -m fleetform.station.bench [--agents 100] [--seconds 10] [--rate 100]``.

1. compute per cycle: :meth:`Controller.update` for n agents (thesis law on a ring, shapes on a
   circle, the thesis path), and the station's per-vehicle message work per cycle (check and
   decode two signed reports, pack and sign one command);
2. lateness of a bare loop at the control rate on the monotonic clock (the station's waiting
   scheme without any work): p50, p99 and max of (wake-up − due) over ``seconds``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ..control.controller import Controller
from ..coupling.graph import Coupling
from ..reference import signals as sig
from ..scenarios.thesis import thesis_formation, thesis_gains
from ..sim.model import Integration
from ..sim.run import pack
from ..vehicles.params import QuadrotorParams
from . import wire
from .protocol import LinkKey, Receiver, Sender


def fleet(n: int) -> Controller:
    names = [f"q{i + 1}" for i in range(n)]
    ang = 2 * np.pi * np.arange(n) / n
    shapes = [sig.constant((2.0 * np.cos(a), 2.0 * np.sin(a), 0.0)) for a in ang]
    return Controller.from_parts(
        QuadrotorParams(), thesis_gains(), names=names, shapes=shapes, formation=thesis_formation(),
        coupling=Coupling.uniform(names, "ring", 1.0), integration=Integration(allow_thrust_margin=True),
    )  # fmt: skip


def _percentiles(x: np.ndarray) -> str:
    return f"p50 {np.percentile(x, 50) * 1e3:.3f} ms, p99 {np.percentile(x, 99) * 1e3:.3f} ms, max {x.max() * 1e3:.3f} ms"


def compute_per_cycle(n: int, repeats: int = 500) -> tuple[np.ndarray, np.ndarray]:
    ctrl = fleet(n)
    X0 = pack(ctrl.scenario)[0]
    ctrl.update(0.0, X0)
    ts = np.empty(repeats)
    for k in range(repeats):
        t = time.perf_counter()
        ctrl.update(0.01 * k, X0)
        ts[k] = time.perf_counter() - t
    key = LinkKey(bytes(32), 1)
    veh, st = Sender(key, 1, 1), Sender(key, 255, 190)
    rx = Receiver({1: key})
    R = np.eye(3)
    msg = np.empty(repeats)
    for k in range(repeats):
        frames = [
            veh.pack(m)
            for m in wire.state_messages(veh.mav, 0.01 * k, np.zeros(3), np.zeros(3), R, np.zeros(3))
        ]
        t = time.perf_counter()
        for f in frames:
            for m in rx.accept(f):
                (wire.read_position if m.get_type() == "LOCAL_POSITION_NED" else wire.read_attitude)(m)
        st.pack(wire.command_message(st.mav, 1, 0.01 * k, k, 9.81, (0.0, 0.0, 0.0), 40.0, 10.0))
        msg[k] = time.perf_counter() - t
    return ts, msg


def lateness(rate: float, seconds: float) -> np.ndarray:
    T = 1.0 / rate
    K = int(seconds * rate)
    late = np.empty(K)
    start = time.monotonic() + 0.05
    for k in range(K):
        due = start + k * T
        while True:
            wait = due - time.monotonic()
            if wait <= 0:
                break
            time.sleep(min(wait, 0.001) if wait > 0.0015 else 0)
        late[k] = time.monotonic() - due
    return late


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m fleetform.station.bench", description=__doc__.splitlines()[0])
    p.add_argument("--agents", type=int, default=100)
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--rate", type=float, default=100.0)
    a = p.parse_args(argv)
    ts, msg = compute_per_cycle(a.agents)
    print(f"Controller.update, {a.agents} agents (thesis law, ring): {_percentiles(ts)} per cycle")
    print(
        f"messages per vehicle per cycle (2 reports checked+decoded, 1 command signed): {_percentiles(msg)}"
    )
    print(
        f"  → {a.agents} vehicles: about {np.median(msg) * a.agents * 1e3:.2f} ms of message work per cycle"
    )
    late = lateness(a.rate, a.seconds)
    print(f"loop lateness at {a.rate:g} Hz over {a.seconds:g} s: {_percentiles(late)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
