"""The observer inside the station (scenarios with ``[sensing]``): per agent the ESKF of
:mod:`fleetform.estimation.observer` fed from the vehicles' HIGHRES_IMU and the localization's
ATT_POS_MOCAP, with the identification rule of the scenario, the same parts as the measured run
(:mod:`fleetform.sim.measured`: ``ObserverConfig.matching``, its identifier); the station's
controller then acts on the estimates instead of the vehicles' state reports.

IMU samples come stamped with the vehicle tick they end (flight time); before each control
instant t_k the observer is propagated through every tick up to t_k, all agents at once: an
agent whose sample of a tick was lost (or not yet received) holds its previous one (zero-order
hold of the IMU, as the filter does between samples). Detections are identified and corrected
(delay compensated from their capture time, the observer's buffer) after that propagation.
``last_seen`` (n,) is the latest capture time the observer applied per agent (inside its χ² gate):
the station's localization-lost watch, so an estimate that lost its agent, whose detections all
fall outside the gate, makes the station hold and land instead of flying on.

Nothing is compiled or imported mid-flight: the constructor rehearses a scratch copy of itself
(same configuration, same identification rule) through IMU samples, a late detection (the
roll-back and the compiled re-propagation of the ESKF) and an estimate, before the station says
it is ready. On a cold numba cache that compile took 4–5 s on the first detection; the station
missed every control instant meanwhile, the vehicles' watchdogs held and landed them.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..control.controller import FleetState
from ..errors import ParameterError
from ..sensing.localization import Detections
from ..vehicles import layout as L

__all__ = ["StationObserver", "check_timeouts", "worst_age"]


def worst_age(camera, link) -> float:
    """The oldest the newest capture of an agent can be at the station with nothing lost (s):
    the camera's worst delay (frame age + image search + hops, A.3: 0.43 s), plus one frame
    period (the next frame can arrive that late too: 0.2 s at 5 Hz), plus what the localization
    link adds at worst (``delay`` + 4 ``jitter`` + ``reorder_delay`` when it reorders). The A.3
    camera on an ideal link: 0.63 s. ``camera``: a LocalizationConfig; ``link``: a LinkImpairment."""
    extra = link.delay + 4.0 * link.jitter + (link.reorder_delay if link.reorder > 0 else 0.0)
    return camera.worst_delay_s + 1.0 / camera.rate_hz + extra


def check_timeouts(scenario, net) -> None:
    """Refuse localization timeouts the camera trips without any loss (one line naming the field):
    ``network.localization_timeout`` (the station's hold) must be at least :func:`worst_age`, and
    ``sensing.track_timeout_s`` (its landing) longer than the hold's timeout. Each frame lost in
    a row adds one frame period to the age (docs/station.md)."""
    cam = scenario.sensing.localization
    age = worst_age(cam, net.localization)
    if net.localization_timeout < age:
        raise ParameterError(
            f"network.localization_timeout: {net.localization_timeout:g} s is shorter than the newest "
            f"detection's worst age {age:.3g} s (camera worst delay {cam.worst_delay_s:.3g} s + frame "
            f"period {1.0 / cam.rate_hz:.3g} s + localization link {age - cam.worst_delay_s - 1.0 / cam.rate_hz:.3g} s): "
            "the station would hold without any loss"
        )
    if scenario.sensing.track_timeout_s <= net.localization_timeout:
        raise ParameterError(
            f"sensing.track_timeout_s: {scenario.sensing.track_timeout_s:g} s must exceed "
            f"network.localization_timeout = {net.localization_timeout:g} s (the station holds, then lands)"
        )


class StationObserver:
    def __init__(self, scenario, tick: float, X0: np.ndarray, rehearse: bool = True):
        from ..estimation.observer import Observer, ObserverConfig
        from ..sim.measured import _identifier

        cfg = scenario.sensing
        n = X0.shape[0]
        imu = dataclasses.replace(cfg.imu, rate_hz=1.0 / tick)  # the vehicles sample at their tick
        oc = cfg.observer or ObserverConfig.matching(imu, cfg.localization)
        self.obs = Observer(n, oc, FleetState.from_packed(X0))
        self.identify = _identifier(cfg, X0)
        self.n, self.tick = n, tick
        self.samples: list[dict[int, tuple[np.ndarray, np.ndarray]]] = [{} for _ in range(n)]
        # until an agent's first sample: its initial rate and the specific force of hover, Rᵀ(−g e3)
        R0 = X0[:, L.ROT : L.ROT + 9].reshape(n, 3, 3)
        g = oc.g
        self.held = [(X0[i, L.OMEGA : L.OMEGA + 3].copy(), -g * R0[i, 2, :]) for i in range(n)]
        self.newest = np.full(n, -1)  # newest tick index received per agent
        self.j = 0  # ticks propagated
        self.pending: list[Detections] = []
        self.last_seen = np.zeros(n)
        self.applied = 0
        self.imu_count = 0
        if rehearse:
            StationObserver(scenario, tick, X0, rehearse=False)._rehearsal(X0)

    def _rehearsal(self, X0: np.ndarray) -> None:
        """Run this (scratch) observer through every path a flight takes, on the initial state held
        still: IMU samples of 4 ticks, one detection per agent captured between ticks 1 and 2
        (delayed: roll-back and re-propagation), one captured at tick 4 (on arrival), estimates."""
        n, tick = self.n, self.tick
        R0 = X0[:, L.ROT : L.ROT + 9].reshape(n, 3, 3)
        yaw = np.arctan2(R0[:, 1, 0], R0[:, 0, 0])
        rho0 = X0[:, L.RHO : L.RHO + 3]
        ids = np.arange(n)
        for j in range(1, 5):
            for i in range(n):
                self.take_imu(i, j * tick, *self.held[i])
            if j == 2:
                self.take_detection(Detections(np.full(n, 1.5 * tick), np.full(n, 2 * tick), rho0, yaw, ids))
            self.advance(j * tick)
        self.take_detection(Detections(np.full(n, 4 * tick), np.full(n, 4 * tick), rho0, yaw, ids))
        self.advance(4 * tick)
        self.estimate(3.5 * tick, ids)
        self.estimate(4.5 * tick, ids)

    def take_imu(self, i: int, t: float, gyro, accel) -> None:
        j = int(round(t / self.tick))
        if j > self.j:
            self.samples[i][j] = (gyro, accel)
            self.newest[i] = max(self.newest[i], j)
            self.imu_count += 1

    def take_detection(self, d: Detections) -> None:
        self.pending.append(d)

    def advance(self, t: float) -> None:
        """Propagate through the ticks up to t, then apply the detections that have arrived."""
        jk = int(round(t / self.tick))
        for j in range(self.j + 1, jk + 1):
            for i in range(self.n):
                s = self.samples[i].pop(j, None)
                if s is not None:
                    self.held[i] = s
            G = np.array([h[0] for h in self.held])
            A = np.array([h[1] for h in self.held])
            self.obs.propagate_imu(j * self.tick, G, A)
        self.j = max(self.j, jk)
        if self.pending:
            det = self.identify(Detections.concatenate(self.pending), t)
            self.pending = []
            self.applied += self.obs.correct(det)
            # a detection outside the observer's gate does not count: an estimate that lost its
            # agent (every detection rejected) makes the station hold, then land
            self.last_seen = np.maximum(self.last_seen, self.obs.last_applied)

    def estimate(self, t: float, rows) -> FleetState:
        rho, nu, R, om = self.obs.estimate(t)
        return FleetState(rho[rows], nu[rows], R[rows], om[rows])
