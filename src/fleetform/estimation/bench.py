"""Per-call cost of the sensing and estimation parts a real-time loop calls (prints figures; never a
test). ``python -m fleetform.estimation.bench [n ...]`` (default n = 2, 10, 100 agents).

For each fleet size: Imu.sample (one 400 Hz sample of the fleet), Observer.propagate_imu (one ESKF
step of the fleet), Observer.correct of one camera frame captured 0.43 s earlier (roll back 172 IMU
steps and re-propagate), Observer.estimate, Camera.observe (one frame) and Tracker.assign (one frame).
"""

from __future__ import annotations

import sys
import time
from types import SimpleNamespace

import numpy as np

from ..sensing.identify import Tracker, TrackerConfig
from ..sensing.imu import Imu, ImuConfig
from ..sensing.localization import Camera, LocalizationConfig
from .observer import Observer, ObserverConfig


def _per_call(fn, repeat: int) -> float:
    fn()  # warm (compilation, caches)
    t0 = time.perf_counter()
    for _ in range(repeat):
        fn()
    return (time.perf_counter() - t0) / repeat


def bench(n: int) -> dict[str, float]:
    """Seconds per call of each part for n agents."""
    rng = np.random.default_rng(0)
    imu_cfg, loc = ImuConfig(), LocalizationConfig()
    imu, cam = Imu(imu_cfg, n, rng), Camera(loc, n, rng)
    rho = rng.normal(size=(n, 3)) * 5.0
    init = SimpleNamespace(rho=rho, nu=np.zeros((n, 3)), R=np.tile(np.eye(3), (n, 1, 1)))
    obs = Observer(n, ObserverConfig.matching(imu_cfg, loc), init)
    f = np.tile([0.0, 0.0, -9.81], (n, 1))
    w = np.zeros((n, 3))
    clock = {"t": 0.0}

    def step():
        clock["t"] += imu_cfg.period_s
        g, a = imu.sample(clock["t"], f, w)
        obs.propagate_imu(clock["t"], g, a)

    for _ in range(400):
        step()
    other = Imu(imu_cfg, n, rng)
    out = {"Imu.sample": _per_call(lambda: other.sample(0.0, f, w), 200)}
    out["Observer.propagate_imu"] = _per_call(step, 400)

    def late_frame():
        step()
        d = cam.observe(clock["t"] - 0.43, rho, np.zeros(n))
        obs.correct(d)

    out["Observer.correct (0.43 s late)"] = _per_call(late_frame, 10)
    out["Observer.estimate"] = _per_call(lambda: obs.estimate(clock["t"] + 0.004), 200)
    out["Camera.observe"] = _per_call(lambda: cam.observe(clock["t"], rho, np.zeros(n)), 100)
    tr = Tracker(TrackerConfig(), rho)
    tframe = {"t": 0.0}

    def assign():
        tframe["t"] += 0.2
        tr.assign(cam.observe(tframe["t"], rho, np.zeros(n)))

    out["Tracker.assign"] = _per_call(assign, 50)
    return out


def main(argv: list[str] | None = None) -> int:
    sizes = [int(a) for a in (argv if argv is not None else sys.argv[1:])] or [2, 10, 100]
    for n in sizes:
        for name, s in bench(n).items():
            print(f"n = {n:4d}  {name:32s} {1e6 * s:10.1f} µs/call  {1e6 * s / n:8.2f} µs/agent")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
