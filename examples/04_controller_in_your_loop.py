"""The controller as an object in your own loop: fleetform.Controller + the compiled plant stepper.

Flies the thesis pair (k = 1) for 5 s with the controller at 100 Hz and the plant at 1 kHz
(zero-order hold), writes the trajectory to OUT/trajectory.csv, and prints what one
``update`` call costs per agent for small fleets (a benchmark: figures, not asserts).

    python examples/04_controller_in_your_loop.py OUT
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

import fleetform
from fleetform.sim.plant import step_plant
from fleetform.sim.run import pack
from fleetform.vehicles import layout as L


def fly(out: Path) -> None:
    sc = fleetform.load("thesis-4.3-pair-k1")
    ctl = fleetform.Controller.from_scenario(sc)
    X, P, _, _, dist = pack(sc)
    dt, hold = 1e-3, 10  # plant step (s), control period = hold · dt
    rows = []
    for k in range(500):
        t = k * hold * dt
        cmd = ctl.update(t, X)  # FleetState or packed rows
        rows.append([t, *X[:, L.RHO : L.RHO + 3].ravel(), *cmd.f, *np.linalg.norm(cmd.rho_e, axis=1)])
        step_plant(X, P, cmd.U, dist, t, dt, hold)
    out.mkdir(parents=True, exist_ok=True)
    names = sc.names
    head = ["t"] + [f"{n}_{c}" for n in names for c in "xyz"] + [f"f_{n}" for n in names]
    head += [f"err_{n}" for n in names]
    np.savetxt(out / "trajectory.csv", np.array(rows), delimiter=",", header=",".join(head), comments="")
    print(f"final position errors: {np.linalg.norm(cmd.rho_e, axis=1).round(4).tolist()} m")


def bench(ns=(1, 2, 5, 10, 20), calls=2000) -> None:
    """Cost of one ``update`` (evaluation + Commands) and of the bare compiled evaluation."""
    print(f"{'n':>4} {'update µs/call':>15} {'µs/agent':>9} {'evaluate µs/call':>17} {'µs/agent':>9}")
    for n in ns:
        from fleetform.bench import bench_scenario

        sc = bench_scenario(n, 1000)
        ctl = fleetform.Controller.from_scenario(sc)
        X = pack(sc)[0]
        ctl.update(0.0, X)
        t0 = time.perf_counter()
        for k in range(calls):
            ctl.update(k * 1e-3, X)
        upd = (time.perf_counter() - t0) / calls * 1e6
        t0 = time.perf_counter()
        for k in range(calls):
            ctl.evaluate(k * 1e-3, X)
        ev = (time.perf_counter() - t0) / calls * 1e6
        print(f"{n:>4} {upd:>15.1f} {upd / n:>9.2f} {ev:>17.1f} {ev / n:>9.2f}")


if __name__ == "__main__":
    fly(Path(sys.argv[1] if len(sys.argv) > 1 else "out-controller"))
    bench()
