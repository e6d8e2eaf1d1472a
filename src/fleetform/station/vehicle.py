"""One software-in-the-loop vehicle in real time (``fleetform vehicle --id N SCENARIO``).

Every tick (about ``network.imu_rate``, a whole number of plant steps dt) the vehicle integrates
its plant over the tick just ended with the command it holds
(:func:`fleetform.sim.plant.step_plant`, the dynamics of ``run``); at every control instant
t_k = k T it reports its state (LOCAL_POSITION_NED, ATTITUDE_QUATERNION,
:mod:`fleetform.station.wire`). A command computed by
the station from the state of instant t_k and received before the tick after t_k ends is
therefore applied on exactly [t_k, t_k + T): the zero-order hold of ``run``. With
``network.command_wait`` > 0 (a software-in-the-loop aid for loaded machines) the simulated
vehicle waits up to that long past t_k for the command of t_k before integrating on; a real
vehicle cannot wait, and the default 0 is strict real time.

Split mode (``network.mode = "split"``): the command is an attitude setpoint (f, R_D, ω_D, ω̇_D;
SET_ATTITUDE_TARGET and DEBUG_VECT, :mod:`fleetform.station.wire`) and every tick the vehicle
evaluates the attitude law (4.32) on board from its own R, ω
(:func:`fleetform.control.onboard.onboard_attitude`, the compiled law of ``run``), carrying the
setpoint on between control instants with its own rates (for at most ``HOLDOVER`` periods).

With ``[sensing]`` the vehicle also samples its IMU (:class:`fleetform.sensing.imu.Imu`, the
scenario's noise model at the tick rate, seeded from ``sensing.seed`` and the id) at the end of
every tick and sends HIGHRES_IMU to the station, and sends its true state on the simulation-only
truth link to ``fleetform locate`` (station/locate.py).

Watchdog (times from ``[network]``): no valid command for ``hold_after`` s → hold: level at the
position and heading where it fired and hover; for ``land_after`` s → descend at
``descent_rate`` m/s and stop the motors at the ground (NED z = ``ground``). Hold and landing use a
one-agent :class:`fleetform.control.controller.Controller` with a constant (or descending)
reference: the same compiled law as the station, never a second implementation. A valid command
ends a hold; a landing is final.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from .._jit import first_calls, overload_counts
from ..control.controller import Controller, FleetState
from ..control.onboard import onboard_attitude
from ..coupling.graph import Coupling
from ..errors import ControllerFault, ParameterError
from ..reference import signals as sig
from ..sim.model import Formation
from ..sim.plant import step_plant
from ..sim.run import pack
from ..vehicles import layout as L
from . import wire
from .keys import read_key
from .network import check_port
from .protocol import LinkKey, Receiver, Sender, StreamStore, UdpEndpoint, bind_udp
from .runtime import Ports, check_rate, control_period, measure, save_record, wait_start

__all__ = ["MODES", "run_vehicle", "vehicle_index"]

MODES = ("fly", "hold", "land", "landed")
#: split mode: how many control periods a setpoint is carried on with its own rates (a lost
#: setpoint or two is bridged; beyond, the extrapolation's s² term is not trusted)
HOLDOVER = 3


def vehicle_index(scenario, vid: int) -> int:
    """The agent index of vehicle id ``vid`` (ids are 1..n in the scenario's agent order)."""
    n = len(scenario.agents)
    if not 1 <= vid <= n:
        names = ", ".join(f"{k + 1}: {a.name}" for k, a in enumerate(scenario.agents))
        raise ParameterError(f"vehicle --id: {vid} is not a vehicle of scenario {scenario.name!r} ({names})")
    return vid - 1


def failsafe_controller(scenario, i: int, rho, R, t: float, descent: float = 0.0) -> Controller:
    """Agent i alone on the reference ρ(s) = ρ + (0, 0, descent)(s − t), heading of R: the same
    compiled controller as the fleet's (hold: descent = 0; landing: descent_rate, NED down)."""
    a = scenario.agents[i]
    v = np.array([0.0, 0.0, descent])
    psi = float(np.arctan2(R[1, 0], R[0, 0]))
    form = Formation(
        rho_f=sig.line(np.asarray(rho) - v * t, v), psi=sig.constant((psi,)), axis=(0.0, 0.0, 1.0)
    )
    agent = dataclasses.replace(a, shape=sig.constant((0.0, 0.0, 0.0)))
    one = dataclasses.replace(scenario, agents=(agent,), coupling=Coupling(), formation=form, network=None)
    return Controller.from_scenario(one, check=False)


class Vehicle:
    def __init__(self, scenario, vid: int, keys_dir, state_dir, to_port: int | None = None):
        self.sc = scenario
        self.net = scenario.network or _default_network()
        self.net.validate(scenario.names)
        if to_port is not None:
            check_port("vehicle --to-port", to_port)
        self.i = vehicle_index(scenario, vid)
        self.vid = vid
        self.name = scenario.agents[self.i].name
        ports = Ports(self.net.port, len(scenario.names))
        X0, P, _, _, dist = pack(scenario)
        self.X = X0[self.i : self.i + 1].copy()
        self.P = P[self.i : self.i + 1].copy()
        self.dist = dist[self.i : self.i + 1].copy()
        self.dt = scenario.integration.dt
        self.T, self.steps, self.ticks = control_period(self.net, self.dt)
        self.tick = self.steps * self.dt
        self.m_g = float(self.P[0, L.P_M] * self.P[0, L.P_G])
        self.f_full = self.net.thrust_full_scale * self.m_g
        self.tau_full = self.net.torque_full_scale
        key = LinkKey(read_key(keys_dir, f"vehicle-{vid}"), vid)
        self.sender = Sender(key, vid, wire.VEHICLE_COMPONENT)
        store = StreamStore(None if state_dir is None else f"{state_dir}/vehicle-{vid}.streams.json")
        receiver = Receiver({wire.STATION_SYSTEM: key}, store, window_s=self.net.signing_window)
        self.end = UdpEndpoint(bind_udp(ports.vehicle(vid)), receiver)
        self.to = ("127.0.0.1", ports.station if to_port is None else to_port)
        self.hash = wire.scenario_hash(scenario)
        self.announced = -math.inf  # when announce last sent
        self.U = np.zeros((1, L.NU_OUT))
        self.U[0, L.U_F] = self.m_g  # hover until the first command
        self.mode = "fly"
        self.failsafe: Controller | None = None
        self.events: list[tuple[float, str]] = []
        self.late = 0
        self.commands = 0
        self.last_k = -1
        self.split = self.net.mode == "split"
        self.T_ms = int(round(self.T * 1000))
        # split mode: the attitude setpoint held (f, R_D, ω_D, ω̇_D) and its instant (ms)
        self.sp_ms = -1
        self.sp_f = np.array([self.m_g])
        self.R_D = np.eye(3).reshape(1, 9).copy()
        self.om_D = np.zeros((1, 3))
        self.omd_D = np.zeros((1, 3))
        self.omd_ms = -1  # the instant of the ω̇_D held (−1: none yet for this setpoint)
        self.omd_pending: dict[int, np.ndarray] = {}  # ω̇_D that came before its setpoint
        # a rate the machine cannot hold is refused before the flight
        Xt = self.X.copy()

        def period():  # one control period's work: the plant's ticks and one signed report
            Ut = self.U.copy()
            for _ in range(self.ticks):
                if self.split:
                    onboard_attitude(Xt, self.P, self.R_D, self.om_D, self.omd_D, self.sp_f, 0.0, Ut)
                step_plant(Xt, self.P, Ut, self.dist, 0.0, self.dt, self.steps)
            s = FleetState.from_packed(Xt)
            for msg in wire.state_messages(self.sender.mav, 0.0, s.rho[0], s.nu[0], s.R[0], s.omega[0]):
                self.sender.pack(msg)

        check_rate("control_rate", self.T, measure(period, 50))
        # the watchdog's hold and landing controller, compiled (or loaded) now, not when the link is
        # lost (docs/station.md, "Nothing compiles in flight")
        s0 = FleetState.from_packed(self.X)
        landing = failsafe_controller(scenario, self.i, s0.rho[0], s0.R[0], 0.0, self.net.descent_rate)
        try:
            landing.update(0.0, Xt)
        except ControllerFault:  # compiled all the same; the watchdog handles a fault in flight
            pass
        self.imu = None
        if scenario.sensing is not None:
            from ..sensing.imu import Imu
            from ..sim.measured import _specific_force

            cfg = scenario.sensing
            imu_cfg = dataclasses.replace(cfg.imu, rate_hz=1.0 / self.tick)
            self.imu = Imu(imu_cfg, 1, np.random.default_rng([cfg.seed, vid]))
            self.to_locate = ("127.0.0.1", ports.locate)
            _specific_force(0.0, self.X, self.P, self.U, self.dist)  # its dynamics, compiled now

    def sense(self, t: float) -> None:
        """At the end of a tick: the IMU sample to the station, the truth to the localization."""
        from ..sim.measured import _specific_force

        fB = _specific_force(t, self.X, self.P, self.U, self.dist)
        gyro, accel = self.imu.sample(t, fB, self.X[:, L.OMEGA : L.OMEGA + 3])
        self.send(wire.imu_message(self.sender.mav, t, gyro[0], accel[0]))
        s = FleetState.from_packed(self.X)
        for msg in wire.state_messages(self.sender.mav, t, s.rho[0], s.R[0] @ s.nu[0], s.R[0], s.omega[0]):
            self.end.send(self.sender, msg, self.to_locate)

    def send(self, msg) -> None:
        self.end.send(self.sender, msg, self.to)

    def announce(self, now: float, every: float) -> None:
        """HEARTBEAT and the handshake's STATUSTEXT ``scenario <hash>`` (to the localization source
        too), at most once per ``every`` s."""
        if now - self.announced < every:
            return
        self.announced = now
        self.send(wire.heartbeat(self.sender.mav, True, self.mode))
        self.send(wire.hash_text(self.sender.mav, self.hash))
        if self.imu is not None:  # the localization source compares it too (station/locate.py)
            self.end.send(self.sender, wire.hash_text(self.sender.mav, self.hash), self.to_locate)

    def report(self, t: float) -> None:
        s = FleetState.from_packed(self.X)
        v = s.R[0] @ s.nu[0]
        for msg in wire.state_messages(self.sender.mav, t, s.rho[0], v, s.R[0], s.omega[0]):
            self.send(msg)

    def handle(self, msgs, t: float, now: float) -> float | None:
        """Take the commands among ``msgs``; returns the arrival time of the last valid one."""
        got = None
        for msg in msgs:
            typ = msg.get_type()
            if typ == "STATUSTEXT":
                wire.check_hash(msg, self.hash, lambda h: (
                    f"handshake: vehicle {self.vid} ({self.name}) flies scenario {self.hash}, the station {h}"))  # fmt: skip
            elif typ == "SET_ACTUATOR_CONTROL_TARGET" and not self.split and self.mode in ("fly", "hold"):
                tk, f, tau, k = wire.read_command(msg, self.f_full, self.tau_full)
                if not self._accept(k, tk, t):
                    continue  # an older command overtaken by a newer one
                got = now
                self.U[0, L.U_F] = f
                self.U[0, L.U_TAU : L.U_TAU + 3] = tau
            elif typ == "SET_ATTITUDE_TARGET" and self.split and self.mode in ("fly", "hold"):
                ms, f, R_D, w = wire.read_attitude_target(msg, self.f_full)
                if not self._accept(int(round(ms / self.T_ms)), ms * 1e-3, t):
                    continue
                got = now
                self.sp_ms, self.sp_f[0] = ms, f
                self.R_D[0], self.om_D[0] = R_D.ravel(), w
                self.omd_ms = ms if ms in self.omd_pending else -1
                if ms in self.omd_pending:  # else the previous ω̇_D until (unless) its own comes
                    self.omd_D[0] = self.omd_pending.pop(ms)
                self.omd_pending = {m: v for m, v in self.omd_pending.items() if m > ms}
            elif typ == "DEBUG_VECT" and self.split:
                r = wire.read_omega_dot(msg)
                if r is not None and r[0] == self.sp_ms:
                    self.omd_D[0], self.omd_ms = r[1], r[0]
                elif r is not None and r[0] > self.sp_ms and len(self.omd_pending) < 16:
                    self.omd_pending[r[0]] = r[1]
        return got

    def _accept(self, k: int, tk: float, t: float) -> bool:
        """Book a command of cycle k computed from the state of tk, received at flight time t;
        False for one overtaken by a newer command."""
        if k <= self.last_k:
            return False
        self.last_k = k
        self.commands += 1
        if t - tk > self.T + 1e-9:
            self.late += 1
        if self.mode == "hold":
            self._event(t, "fly")
        return True

    def _event(self, t: float, mode: str) -> None:
        self.mode = mode
        self.events.append((t, mode))
        self.send(wire.heartbeat(self.sender.mav, True, mode))

    def watchdog(self, t: float, silent: float) -> None:
        net = self.net
        s = FleetState.from_packed(self.X)
        if self.mode == "fly" and silent > net.hold_after:
            self._event(t, "hold")
            self.failsafe = failsafe_controller(self.sc, self.i, s.rho[0], s.R[0], t)
        if self.mode in ("fly", "hold") and silent > net.land_after:
            self._event(t, "land")
            self.failsafe = failsafe_controller(self.sc, self.i, s.rho[0], s.R[0], t, net.descent_rate)
        if self.mode == "land" and s.rho[0, 2] >= net.ground:
            self._event(t, "landed")
            self.U[:] = 0.0  # motors stopped; the vehicle rests on the ground
            self.X[0, L.NU : L.NU + 3] = 0.0
            self.X[0, L.OMEGA : L.OMEGA + 3] = 0.0
            self.X[0, L.RHO + 2] = net.ground
        if self.mode in ("hold", "land"):
            try:
                self.U[:] = self.failsafe.update(t, self.X).U
            except ControllerFault:
                self.U[0, L.U_F] = self.m_g  # keep hovering thrust
                self.U[0, L.U_TAU : L.U_TAU + 3] = 0.0

    def fly(self, now_start: bool, record_path) -> int:
        duration = self.sc.integration.duration
        nticks = int(round(duration / self.tick))

        def idle():
            self.announce(time.monotonic(), 0.25)
            self.handle(self.end.poll(), 0.0, time.monotonic())

        start = wait_start(now_start, idle)
        compiled = overload_counts()  # what the flight loop then compiles or loads is a stall
        last_cmd = start
        nrec = nticks // self.ticks + 1
        rec_t, rec_X, rec_U = np.zeros(nrec), np.zeros((nrec, L.NX)), np.zeros((nrec, L.NU_OUT))
        rec_mode = np.zeros(nrec, dtype=np.int8)
        r = 0
        flushed = time.monotonic()

        def flush():
            save_record(
                record_path, t=rec_t[:r], X=rec_X[:r], U=rec_U[:r], mode=rec_mode[:r],
                events_t=np.array([e[0] for e in self.events]), events=np.array([e[1] for e in self.events]),
                late=self.late, commands=self.commands, count_names=np.array(list(self.end.receiver.counts)),
                counts=np.array(list(self.end.receiver.counts.values())),
                compiled_in_flight=np.array(first_calls(compiled), dtype=str),
            )  # fmt: skip

        try:
            for k in range(nticks + 1):
                t = k * self.tick
                if k > 0:
                    j = (k - 1) // self.ticks  # the control period this tick belongs to
                    if (k - 1) % self.ticks == 0 and self.mode == "fly":
                        due_cmd = start + j * self.T + self.net.command_wait
                        while (self.last_k < j or self.omd_ms != self.sp_ms) and time.monotonic() < due_cmd:
                            got = self.handle(
                                self.end.poll(min(0.002, max(0.0, due_cmd - time.monotonic()))),
                                t,
                                time.monotonic(),
                            )
                            if got is not None:
                                last_cmd = got
                    self.watchdog(t, time.monotonic() - last_cmd)
                    if self.split and self.mode == "fly" and self.sp_ms >= 0:
                        # the setpoint's age; carried on for at most HOLDOVER periods, then held
                        s = min(max(0.0, t - self.tick - self.sp_ms * 1e-3), HOLDOVER * self.T)
                        onboard_attitude(
                            self.X, self.P, self.R_D, self.om_D, self.omd_D, self.sp_f, s, self.U
                        )
                    if self.mode != "landed":
                        step_plant(self.X, self.P, self.U, self.dist, t - self.tick, self.dt, self.steps)
                    if self.imu is not None:
                        self.sense(t)
                if k % self.ticks == 0:
                    self.report(t)  # at the control instants (what the station's cycle reads)
                if k % self.ticks == 0 and r < nrec:
                    rec_t[r], rec_X[r], rec_U[r], rec_mode[r] = (
                        t,
                        self.X[0, : L.NX],
                        self.U[0],
                        MODES.index(self.mode),
                    )
                    r += 1
                self.announce(time.monotonic(), 1.0)
                if record_path is not None and time.monotonic() - flushed > 1.0:
                    flush()
                    flushed = time.monotonic()
                # wait for the end of the next tick, taking commands meanwhile
                due = start + (k + 1) * self.tick
                while True:
                    wait = due - time.monotonic()
                    got = self.handle(self.end.poll(max(wait, 0.0)), t, time.monotonic())
                    if got is not None:
                        last_cmd = got
                    if wait <= 0:
                        break
        finally:
            if record_path is not None:
                flush()
            self.end.close()
        return 0


def _default_network():
    from .network import NetworkConfig

    return NetworkConfig()


def run_vehicle(
    scenario, vid: int, keys_dir, state_dir=None, record=None, now: bool = False, to_port=None
) -> int:
    return Vehicle(scenario, vid, keys_dir, state_dir, to_port).fly(now, record)
