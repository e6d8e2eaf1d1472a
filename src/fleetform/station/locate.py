"""The external localization source (``fleetform locate SCENARIO``): the simulated overhead camera
of thesis Appendix A (:class:`fleetform.sensing.localization.Camera`: rate, the A.3 delay chain,
noise, drops, misses, wrong IDs) as its own process, sending every detection to the station as a
signed ATT_POS_MOCAP stamped with its capture time.

Truth (software in the loop only): each vehicle sends its true state on a separate
simulation-only link to this process (LOCAL_POSITION_NED and ATTITUDE_QUATERNION every tick, to
UDP ``network.port + 3S``, S = 100 up to 98 vehicles (:class:`~fleetform.station.runtime.Ports`),
signed with the vehicle's own key): a real set-up has a camera instead. Frames are captured on
the flight clock as the camera's model draws them; a capture at t_c is taken once every live
vehicle's truth is known past t_c (linear interpolation of ρ and of the heading ψ between the two
ticks around t_c; a vehicle silent for ``network.lost_after`` keeps its last truth, as a camera
still sees a vehicle that stopped reporting). A detection is
sent when the flight clock reaches its modelled arrival t_capture + delay, so the station sees
the thesis's delay chain plus the real link.

Handshake (as between the station and its vehicles): locate sends STATUSTEXT ``scenario <hash>``
to the station (4 Hz while waiting for the start, 1 Hz in flight) and compares the hash each
vehicle sends on the truth link; a mismatch on either side stops that process with one line
(exit 2).

ATT_POS_MOCAP (MAVLink 2 common; docs/station.md): ``time_usec`` = t_capture (flight time, µs);
x, y, z = ρ (m, NED); q = (cos ψ/2, 0, 0, sin ψ/2) the heading the camera read, all NaN without
yaw. The agent a detection was identified as is the sending component: MAV_COMP_ID_USER1 + i for
agent index i (at most 75 agents), LOCATE_COMPONENT (VISUAL_INERTIAL_ODOMETRY) for a detection
without an ID (an incomplete marker). All go signed on the localization link (system
LOCATE_SYSTEM, link id LOCATE_LINK_ID).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from ..errors import ParameterError
from ..sensing.localization import ArrivalQueue, Camera, Detections
from . import wire
from .keys import LOCATE_LINK_ID, read_key
from .network import check_port
from .protocol import LinkKey, Receiver, Sender, StreamStore, UdpEndpoint, bind_udp
from .runtime import Ports, save_record, wait_start

__all__ = ["ID_COMPONENT0", "Locate", "detection_message", "read_detection"]

#: component of the detections identified as agent index 0 (agent i: ID_COMPONENT0 + i)
ID_COMPONENT0 = mavlink2.MAV_COMP_ID_USER1
MAX_AGENTS = mavlink2.MAV_COMP_ID_USER75 - mavlink2.MAV_COMP_ID_USER1 + 1


def detection_message(mav, t_capture: float, position, yaw: float):
    """ATT_POS_MOCAP of one detection (module docstring); the sender's component carries the ID."""
    if math.isnan(yaw):
        q = [math.nan] * 4
    else:
        q = [math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)]
    return mav.att_pos_mocap_encode(int(round(t_capture * 1e6)), q, *(float(x) for x in position))


def read_detection(msg, n: int, t_arrival: float) -> Detections:
    """One detection row from an ATT_POS_MOCAP (id from the source component; −1 unknown)."""
    comp = msg.get_srcComponent()
    i = comp - ID_COMPONENT0 if ID_COMPONENT0 <= comp < ID_COMPONENT0 + n else -1
    q = msg.q
    yaw = math.nan if any(math.isnan(x) for x in q) else 2.0 * math.atan2(q[3], q[0])
    return Detections(
        np.array([msg.time_usec * 1e-6]), np.array([t_arrival]), np.array([[msg.x, msg.y, msg.z]]),
        np.array([yaw]), np.array([i]), np.array([-1]),
    )  # fmt: skip


class _Truth:
    """The true ρ and ψ of one vehicle at its ticks (flight time s), kept for the last seconds."""

    def __init__(self):
        self.t: list[float] = []
        self.rho: list[np.ndarray] = []
        self.psi: list[float] = []
        self.pending: dict[int, np.ndarray] = {}  # ms → ρ waiting for its attitude
        self.heard = None

    def position(self, ms: int, rho) -> None:
        self.pending[ms] = rho

    def attitude(self, ms: int, R) -> None:
        rho = self.pending.pop(ms, None)
        if rho is None or (self.t and ms * 1e-3 <= self.t[-1]):
            return
        self.t.append(ms * 1e-3)
        self.rho.append(rho)
        self.psi.append(math.atan2(R[1, 0], R[0, 0]))
        if len(self.t) > 1000:
            del self.t[:500], self.rho[:500], self.psi[:500]
        self.pending = {m: r for m, r in self.pending.items() if m > ms}

    def at(self, t: float) -> tuple[np.ndarray, float]:
        ts = self.t
        k = int(np.searchsorted(ts, t))
        if k <= 0:
            return self.rho[0], self.psi[0]
        if k >= len(ts):
            return self.rho[-1], self.psi[-1]
        w = (t - ts[k - 1]) / (ts[k] - ts[k - 1])
        dpsi = math.remainder(self.psi[k] - self.psi[k - 1], 2 * math.pi)
        return (1 - w) * self.rho[k - 1] + w * self.rho[k], self.psi[k - 1] + w * dpsi


class Locate:
    def __init__(self, scenario, keys_dir, state_dir=None, to_port: int | None = None):
        from .network import NetworkConfig

        if scenario.sensing is None:
            raise ParameterError(
                f"locate: scenario {scenario.name!r} has no [sensing] table (no camera to simulate)"
            )
        self.sc = scenario
        self.net = scenario.network or NetworkConfig()
        self.net.validate(scenario.names)
        if to_port is not None:
            check_port("locate --to-port", to_port)
        self.n = n = len(scenario.names)
        if n > MAX_AGENTS:
            raise ParameterError(
                f"locate: {n} agents; the detection IDs (components) cover at most {MAX_AGENTS}"
            )
        ports = Ports(self.net.port, n)
        cfg = scenario.sensing
        # the camera's own generator, independent of the vehicles' IMUs (seeded from sensing.seed)
        self.camera = Camera(cfg.localization, n, np.random.default_rng([cfg.seed, 0]))
        keys = {v: LinkKey(read_key(keys_dir, f"vehicle-{v}"), v) for v in range(1, n + 1)}
        store = StreamStore(None if state_dir is None else f"{state_dir}/locate.streams.json")
        self.end = UdpEndpoint(
            bind_udp(ports.locate), Receiver(keys, store, window_s=self.net.signing_window)
        )
        key = LinkKey(read_key(keys_dir, "locate"), LOCATE_LINK_ID)
        comps = [ID_COMPONENT0 + i for i in range(n)] + [wire.LOCATE_COMPONENT]
        self.senders = {c: Sender(key, wire.LOCATE_SYSTEM, c) for c in comps}
        self.to = ("127.0.0.1", ports.station if to_port is None else to_port)
        self.truth = [_Truth() for _ in range(n)]
        self.hash = wire.scenario_hash(scenario)
        self.sent = 0
        self.announced = -math.inf

    def announce(self, now: float, every: float) -> None:
        """The handshake: STATUSTEXT ``scenario <hash>`` to the station, at most once per ``every`` s."""
        if now - self.announced >= every:
            s = self.senders[wire.LOCATE_COMPONENT]
            self.end.send(s, wire.hash_text(s.mav, self.hash), self.to)
            self.announced = now

    def _take(self, msgs, now: float) -> None:
        for msg in msgs:
            v = msg.get_srcSystem()
            if not 1 <= v <= self.n:
                continue
            tr = self.truth[v - 1]
            tr.heard = now
            typ = msg.get_type()
            if typ == "STATUSTEXT":
                wire.check_hash(msg, self.hash, lambda h, v=v: (
                    f"handshake: vehicle {v} ({self.sc.names[v - 1]}) flies scenario {h}, "
                    f"the localization source {self.hash}"))  # fmt: skip
            elif typ == "LOCAL_POSITION_NED":
                ms, rho, _ = wire.read_position(msg)
                tr.position(ms, rho)
            elif typ == "ATTITUDE_QUATERNION":
                ms, R, _ = wire.read_attitude(msg)
                tr.attitude(ms, R)

    def fly(self, now_start: bool, record_path) -> int:
        duration = self.sc.integration.duration

        def idle():  # while waiting for the start: the handshake with the vehicles and the station
            now = time.monotonic()
            self._take(self.end.poll(), now)
            self.announce(now, 0.25)

        start = wait_start(now_start, idle)
        queue = ArrivalQueue()
        t_done = 0.0
        rec: list[Detections] = []
        try:
            while True:
                now = time.monotonic()
                t = now - start
                if t > duration + 1.0:
                    break
                self._take(self.end.poll(0.002), now)
                self.announce(now, 1.0)
                live = [
                    tr
                    for tr in self.truth
                    if tr.t and tr.heard is not None and now - tr.heard < self.net.lost_after
                ]
                if live and all(tr.t for tr in self.truth):
                    t_known = min(tr.t[-1] for tr in live)
                    if t_known > t_done:
                        for tc in self.camera.capture_times(t_done, t_known):
                            at = [tr.at(tc) for tr in self.truth]
                            queue.push(
                                self.camera.observe(
                                    tc, np.array([a[0] for a in at]), np.array([a[1] for a in at])
                                )
                            )
                        t_done = t_known
                due = queue.pop(time.monotonic() - start)
                for d in due.rows():
                    comp = ID_COMPONENT0 + int(d.id) if d.id >= 0 else wire.LOCATE_COMPONENT
                    s = self.senders[comp]
                    self.end.send(s, detection_message(s.mav, d.t_capture, d.position, d.yaw), self.to)
                    self.sent += 1
                if len(due):
                    rec.append(due)
        finally:
            if record_path is not None:
                d = Detections.concatenate(rec) if rec else Detections.empty()
                save_record(record_path, **{f.name: getattr(d, f.name) for f in dataclasses.fields(d)},
                            sent=self.sent)  # fmt: skip
            self.end.close()
        return 0
