"""Open-loop measured runs for the observer tests: the known trajectory of ``truth.py`` seen by the IMU
and the camera, fed to an Observer; n agents fly the same trajectory with independent sensor noise
(n Monte Carlo runs in one batch)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from truth import truth

from fleetform.estimation.observer import Observer, ObserverConfig
from fleetform.sensing.imu import Imu, ImuConfig, specific_force
from fleetform.sensing.localization import ArrivalQueue, Camera, LocalizationConfig


def fixed_delay(d: float, **kw) -> LocalizationConfig:
    """The thesis camera with a constant delay d (s): no frame-age or hop jitter."""
    return LocalizationConfig(frame_age_max_s=0.0, search_min_s=d, search_max_s=d, hop_s=0.0, **kw)


def initial(n: int):
    rho, v, _, R, _, _ = truth([0.0])
    nu = np.einsum("kji,kj->ki", R, v)
    return SimpleNamespace(rho=np.repeat(rho, n, 0), nu=np.repeat(nu, n, 0), R=np.repeat(R, n, 0))


def measured_run(n=10, duration=30.0, seed=0, loc=None, imu_cfg=None, eval_every=0.5, **observer):
    """Returns (times (T,), δx (T, n, 15), P (T, n, 15, 15), estimates at those times, truth, observer)."""
    loc = loc or LocalizationConfig()
    imu_cfg = imu_cfg or ImuConfig()
    rng = np.random.default_rng(seed)
    imu, cam = Imu(imu_cfg, n, rng), Camera(loc, n, rng)
    obs = Observer(n, ObserverConfig.matching(imu_cfg, loc, **observer), initial(n))
    queue = ArrivalQueue()
    ts = imu.sample_times(0.0, duration)
    rho, v, acc, R, om, _ = truth(ts)
    fB = specific_force(R, acc)
    step = int(round(eval_every * imu_cfg.rate_hz))
    T, DX, PP, EST = [], [], [], []
    for c0 in range(0, ts.size, step):
        ks = np.arange(c0, min(c0 + step, ts.size))
        g, a = imu.sample_series(ts[ks], np.repeat(fB[ks, None], n, 1), np.repeat(om[ks, None], n, 1))
        for j, k in enumerate(ks):
            for tc in cam.capture_times(ts[k], ts[k] + imu_cfg.period_s):
                r_c, _, _, _, _, psi_c = truth([tc])
                queue.push(cam.observe(tc, np.repeat(r_c, n, 0), np.repeat(psi_c, n)))
            obs.propagate_imu(ts[k], g[j], a[j])
            obs.correct(queue.pop(ts[k]))
        k = ks[-1]
        b_g, b_a = imu.bias()
        T.append(ts[k])
        DX.append(obs.error_state(*(np.repeat(x[k : k + 1], n, 0) for x in (rho, v, R)), b_g, b_a))
        PP.append(obs.covariance())
        EST.append(obs.estimate())
    tr = SimpleNamespace(t=ts, rho=rho, v=v, R=R, omega=om, gyro_last=g[-1])
    return np.array(T), np.array(DX), np.array(PP), EST, tr, obs
