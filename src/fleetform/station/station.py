"""The ground unit (``fleetform station SCENARIO``): the scenario's controller for every agent at
the control rate on the flight clock, from the vehicles' state reports (central mode: thesis A.2).

Cycle k at flight time t_k = k T: wait (up to half a period) for every active vehicle's report
stamped t_k, evaluate :meth:`Controller.update` (the compiled function of ``run``) on the newest
reports, send each vehicle its SET_ACTUATOR_CONTROL_TARGET (central) or its attitude setpoint
SET_ATTITUDE_TARGET + DEBUG_VECT of ω̇_D (split: f, R_D, ω_D, ω̇_D of :class:`Commands`), record. A vehicle silent for
``network.lost_after`` s, or reporting a failsafe mode, is marked lost and the fleet goes on
with :meth:`Controller.without` (K̃ refactored, checks re-run); if those checks fail the station
stops commanding and every vehicle lands on its watchdog. A controller fault stops commanding
likewise, with a diagnosis.

With ``[sensing]`` the controller acts on the observer's estimates (station/observe.py) from the
vehicles' HIGHRES_IMU and the localization's ATT_POS_MOCAP (station/locate.py) instead of the
state reports (which then serve as liveness and as the flight's record). No detection of some
agent for ``network.localization_timeout`` s → every agent holds at its estimated position on the
observer (the same controller on a constant external reference); no detection for
``sensing.track_timeout_s`` (the observer's timeout) → the station stops commanding and the
vehicles land on their watchdogs. Detections of every agent again end a hold.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from .._jit import first_calls, overload_counts
from ..control.controller import Controller, FleetState
from ..errors import ControllerFault, ParameterError
from ..reference.external import ExternalReference
from ..sim.run import pack
from ..vehicles import layout as L
from . import wire
from .keys import LOCATE_LINK_ID, read_key
from .locate import read_detection
from .protocol import REASONS, LinkKey, Receiver, Sender, StreamStore, UdpEndpoint, bind_udp
from .runtime import Ports, check_rate, control_period, measure, save_record, wait_start

__all__ = ["Station"]


class Station:
    def __init__(self, scenario, keys_dir, state_dir=None, down_ports=None, handshake_s: float = 60.0):
        from .network import NetworkConfig

        self.sc = scenario
        self.net = scenario.network or NetworkConfig()
        self.net.validate(scenario.names)
        self.names = list(scenario.names)
        n = len(self.names)
        ports = Ports(self.net.port, n)
        self.T, _, _ = control_period(self.net, scenario.integration.dt)
        keys = {v: LinkKey(read_key(keys_dir, f"vehicle-{v}"), v) for v in range(1, n + 1)}
        loc = LinkKey(read_key(keys_dir, "locate"), LOCATE_LINK_ID)
        self.senders = {v: Sender(k, wire.STATION_SYSTEM, wire.STATION_COMPONENT) for v, k in keys.items()}
        store = StreamStore(None if state_dir is None else f"{state_dir}/station.streams.json")
        receiver = Receiver({**keys, wire.LOCATE_SYSTEM: loc}, store, window_s=self.net.signing_window)
        self.end = UdpEndpoint(bind_udp(ports.station), receiver)
        self.to = {
            v: ("127.0.0.1", ports.vehicle(v) if down_ports is None else down_ports[v])
            for v in range(1, n + 1)
        }
        self.ctrl = Controller.from_scenario(scenario)
        self.hash = wire.scenario_hash(scenario)
        self.announced = -math.inf  # when announce last sent
        self.f_full = self.net.thrust_full_scale * self.ctrl.hover_thrust()
        self.tau_full = self.net.torque_full_scale
        # latest report per vehicle: ms stamps and arrival
        self.pos = {v: (-1, None, None) for v in keys}
        self.att = {v: (-1, None, None) for v in keys}
        self.heard = {v: None for v in keys}
        self.hash_seen = {v: False for v in keys}  # the handshake needs each vehicle's hash
        self.vmode = {v: "fly" for v in keys}
        self.active = list(keys)
        self.lost: dict[str, float] = {}
        self.handshake_s = handshake_s
        self.split = self.net.mode == "split"
        X0 = pack(scenario)[0]
        self.observer = None
        self.start = None
        self.locate_heard = scenario.sensing is None  # with [sensing] the handshake waits for it
        if scenario.sensing is not None:
            from .observe import StationObserver, check_timeouts

            check_timeouts(scenario, self.net)
            _, steps, _ = control_period(self.net, scenario.integration.dt)
            self.observer = StationObserver(scenario, steps * scenario.integration.dt, X0)
        self.loc_events: list[tuple[float, str]] = []
        self.hold_ref: ExternalReference | None = None

        def cycle():  # one cycle's work: the controller and every vehicle's signed command
            cmd = self.ctrl.update(0.0, FleetState.from_packed(X0))
            for v, s in self.senders.items():
                for msg in self.commands(s.mav, v, 0.0, 0, v - 1, cmd):
                    s.pack(msg)

        check_rate("control_rate", self.T, measure(cycle, 50))
        if self.observer is not None:  # compile the localization hold's path now, not mid-flight
            self.ctrl.evaluate(0.0, X0.copy(), self._hold_reference(FleetState.from_packed(X0)))

    @staticmethod
    def _hold_reference(state) -> ExternalReference:
        """Every agent of ``state`` at rest where it is, heading kept (the localization hold)."""
        m = state.n
        rho = np.zeros((m, 5, 3))
        rho[:, 0] = state.rho
        psi = np.zeros((m, 3))
        psi[:, 0] = np.arctan2(state.R[:, 1, 0], state.R[:, 0, 0])
        return ExternalReference(rho, psi)

    def commands(self, mav, v: int, tk: float, k: int, j: int, cmd) -> tuple:
        """The messages commanding vehicle v (row j of ``cmd``) for the state of tk (cycle k)."""
        f_full = self.f_full[v - 1]
        if self.split:
            return wire.attitude_target_messages(
                mav, v, tk, cmd.f[j], cmd.R_d[j], cmd.omega_d[j], cmd.omega_dot_d[j], f_full
            )
        return (wire.command_message(mav, v, tk, k, cmd.f[j], cmd.tau[j], f_full, self.tau_full),)

    def _take(self, msgs, now: float) -> None:
        for msg in msgs:
            v = msg.get_srcSystem()
            typ = msg.get_type()
            if v == wire.LOCATE_SYSTEM:
                if typ == "ATT_POS_MOCAP" and self.observer is not None and self.start is not None:
                    self.observer.take_detection(read_detection(msg, len(self.names), now - self.start))
                elif typ == "STATUSTEXT" and wire.check_hash(msg, self.hash, lambda h: (
                        f"handshake: the localization source (locate) flies scenario {h}, the station {self.hash}")):  # fmt: skip
                    self.locate_heard = True
                continue
            if v not in self.heard:
                continue
            self.heard[v] = now
            if typ == "LOCAL_POSITION_NED":
                ms, rho, vel = wire.read_position(msg)
                if ms > self.pos[v][0]:
                    self.pos[v] = (ms, rho, vel)
            elif typ == "ATTITUDE_QUATERNION":
                ms, R, om = wire.read_attitude(msg)
                if ms > self.att[v][0]:
                    self.att[v] = (ms, R, om)
            elif typ == "HIGHRES_IMU" and self.observer is not None:
                t, gyro, accel = wire.read_imu(msg)
                self.observer.take_imu(v - 1, t, gyro, accel)
            elif typ == "HEARTBEAT":
                self.vmode[v] = wire.STATUS_MODE.get(msg.system_status, "fly")
            elif typ == "STATUSTEXT" and wire.check_hash(msg, self.hash, lambda h, v=v: (
                    f"handshake: vehicle {v} ({self.names[v - 1]}) flies scenario {h}, the station {self.hash}")):  # fmt: skip
                self.hash_seen[v] = True

    def handshake(self) -> None:
        """Wait until every vehicle, and with ``[sensing]`` the localization source, has sent its
        scenario hash (STATUSTEXT), the station's own (a mismatched one stops the station in
        :meth:`_take`); any other message (a HEARTBEAT) does not complete it."""
        deadline = time.monotonic() + self.handshake_s
        while time.monotonic() < deadline:
            self._take(self.end.poll(0.1), time.monotonic())
            if all(self.hash_seen.values()) and self.locate_heard:
                return
        missing = [self.names[v - 1] for v, h in self.hash_seen.items() if not h]
        missing += [] if self.locate_heard else ["the localization source (locate)"]
        raise ParameterError(
            f"handshake: no scenario hash from {', '.join(missing)} within {self.handshake_s:g} s"
        )

    def announce(self, now: float, every: float) -> None:
        """HEARTBEAT and the handshake's STATUSTEXT ``scenario <hash>`` to every active vehicle, at
        most once per ``every`` s."""
        if now - self.announced < every:
            return
        self.announced = now
        for v in self.active:
            s = self.senders[v]
            self.end.send(s, wire.heartbeat(s.mav, False), self.to[v])
            self.end.send(s, wire.hash_text(s.mav, self.hash), self.to[v])

    def _mark_lost(self, vs, t: float, why: str) -> bool:
        names = [self.names[v - 1] for v in vs]
        for nm in names:
            self.lost[nm] = t
        print(f"station: t = {t:.2f} s: {', '.join(names)} lost ({why})", file=sys.stderr, flush=True)
        self.active = [v for v in self.active if v not in vs]
        self.hold_ref = None  # a localization hold is rebuilt for the remaining agents
        if not self.active:
            return False
        try:
            self.ctrl = self.ctrl.without(names)
        except ParameterError as exc:
            print(f"station: remaining graph fails the checks ({exc}); all land", file=sys.stderr, flush=True)
            return False
        return True

    def _wait_reports(self, start: float, tk: float, ms: int) -> None:
        """Take messages until every active vehicle reported t_k (stamp ``ms``) after the instant
        start + tk, or max(T/2, command_wait) past it. Each poll sleeps in select up to 1 ms, never
        past the next deadline (the instant, then the end of the wait): after the instant the old
        poll(0) spun a core while a report was late."""
        due = start + tk
        end = due + max(0.5 * self.T, self.net.command_wait)
        while True:
            now = time.monotonic()
            if now >= due:
                got = all(self.pos[v][0] >= ms and self.att[v][0] >= ms for v in self.active)
                if got or now >= end:
                    return
            self._take(self.end.poll(min(0.001, (due if now < due else end) - now)), now)

    def fly(self, now_start: bool, record_path, status: bool) -> int:
        self.handshake()

        def idle():  # about every 0.1 s until the start: take messages, announce at 4 Hz
            now = time.monotonic()
            self._take(self.end.poll(), now)
            self.announce(now, 0.25)

        start = wait_start(now_start, idle)
        self.heard = {v: max(start, h) for v, h in self.heard.items()}  # silence counts from the start
        self.start = start
        duration = self.sc.integration.duration
        K = int(round(duration / self.T))
        n = len(self.names)
        rec_X = np.full((K + 1, n, L.NX), np.nan)
        rec_U = np.full((K + 1, n, L.NU_OUT), np.nan)
        late = np.zeros(K + 1)
        waited = np.zeros(K + 1)
        compute = np.zeros(K + 1)
        fresh = np.zeros((K + 1, n), dtype=bool)
        commanding, fault, k = True, None, 0
        last_status = 0.0
        compiled = overload_counts()  # what the flight loop then compiles or loads is a stall
        try:
            for k in range(K + 1):
                tk = k * self.T
                ms = int(round(tk * 1000))
                self._wait_reports(start, tk, ms)
                t_cycle = time.monotonic()
                late[k] = t_cycle - (start + tk)
                gone = [
                    v for v in self.active
                    # silence counts from the start: a message taken while waiting for it is older
                    if (self.heard[v] is not None and t_cycle - max(self.heard[v], start) > self.net.lost_after)
                    or self.vmode[v] != "fly"
                ]  # fmt: skip
                if gone and commanding:
                    commanding = self._mark_lost(
                        gone, tk, "silent" if self.vmode[gone[0]] == "fly" else "failsafe"
                    )
                reported = all(self.pos[v][1] is not None and self.att[v][1] is not None for v in self.active)
                if commanding and reported:  # no command before every active vehicle reported once
                    idx = [v - 1 for v in self.active]
                    for v in self.active:
                        fresh[k, v - 1] = self.pos[v][0] == ms and self.att[v][0] == ms
                    if self.observer is None:
                        state = FleetState.from_inertial_velocity(
                            [self.pos[v][1] for v in self.active], [self.pos[v][2] for v in self.active],
                            [self.att[v][1] for v in self.active], [self.att[v][2] for v in self.active],
                        )  # fmt: skip
                    else:
                        self.observer.advance(tk)
                        state = self.observer.estimate(tk, idx)
                        commanding = self._watch_localization(tk, idx, state)
                        if not commanding:
                            continue
                    c0 = time.perf_counter()
                    try:
                        cmd = self.ctrl.update(tk, state, reference=self.hold_ref)
                    except ControllerFault as exc:
                        fault = str(exc)
                        print(
                            f"station: {fault}; stopped commanding, vehicles land",
                            file=sys.stderr,
                            flush=True,
                        )
                        commanding = False
                        continue
                    compute[k] = time.perf_counter() - c0
                    for j, v in enumerate(self.active):
                        s = self.senders[v]
                        for msg in self.commands(s.mav, v, tk, k, j, cmd):
                            self.end.send(s, msg, self.to[v])
                    rec_X[k, idx] = state.packed()
                    rec_U[k, idx] = cmd.U
                waited[k] = time.monotonic() - t_cycle
                now = time.monotonic()
                self.announce(now, 1.0)
                if status and now - last_status > 0.5:
                    last_status = now
                    print("\r" + self.status_line(tk, late[: k + 1]), end="", file=sys.stderr, flush=True)
        finally:
            if status:
                print(file=sys.stderr)
            in_flight = first_calls(compiled)
            if in_flight:
                print(f"station: compiled during the flight (a stall each): {', '.join(in_flight)}",
                      file=sys.stderr, flush=True)  # fmt: skip
            c = self.end.receiver.counts
            if record_path is not None:
                save_record(
                    record_path, t=np.arange(K + 1) * self.T, X=rec_X, U=rec_U, late=late, compute=compute,
                    fresh=fresh, count_names=np.array(["accepted", *REASONS]),
                    counts=np.array([c[r] for r in ("accepted", *REASONS)]),
                    lost_names=np.array(list(self.lost), dtype=str), lost_t=np.array(list(self.lost.values())),
                    fault=np.array(fault or ""),
                    loc_events_t=np.array([e[0] for e in self.loc_events]),
                    loc_events=np.array([e[1] for e in self.loc_events], dtype=str),
                    detections=np.array(0 if self.observer is None else self.observer.applied),
                    imu_samples=np.array(0 if self.observer is None else self.observer.imu_count),
                    cycles=np.array(k + 1), compiled_in_flight=np.array(in_flight, dtype=str),
                )  # fmt: skip
            self.end.close()
        return 1 if fault else 0

    def _watch_localization(self, tk: float, idx, state) -> bool:
        """Hold on the observer when localization of some agent is lost, land after the observer's
        timeout (module docstring); False: stop commanding."""
        age = tk - self.observer.last_seen[idx]
        lost = age > self.net.localization_timeout
        if lost.any() and self.hold_ref is None:
            self.hold_ref = self._hold_reference(state)
            who = ", ".join(self.names[i] for i in np.asarray(idx)[lost])
            self._loc_event(tk, "hold", f"localization lost ({who}): all hold on the observer")
        elif not lost.any() and self.hold_ref is not None:
            self.hold_ref = None
            self._loc_event(tk, "fly", "localization back: formation resumed")
        if self.hold_ref is not None and age.max() > self.sc.sensing.track_timeout_s:
            self._loc_event(
                tk, "land", "no localization for the observer's timeout: stopped commanding, vehicles land"
            )
            return False
        return True

    def _loc_event(self, t: float, what: str, text: str) -> None:
        self.loc_events.append((t, what))
        print(f"station: t = {t:.2f} s: {text}", file=sys.stderr, flush=True)

    def status_line(self, t: float, late: np.ndarray) -> str:
        c = self.end.receiver.counts
        refused = " ".join(f"{r}={c[r]}" for r in REASONS if c[r])
        p99 = np.percentile(late, 99) * 1e3 if late.size else 0.0
        return (
            f"t={t:6.2f}s agents {len(self.active)}/{len(self.names)}"
            f"{' lost ' + ','.join(self.lost) if self.lost else ''}"
            f"{' LOCALIZATION LOST: holding' if self.hold_ref is not None else ''} late p99 {p99:.2f} ms "
            f"accepted {c['accepted']} refused {self.end.receiver.refused()} {refused}"
        )
