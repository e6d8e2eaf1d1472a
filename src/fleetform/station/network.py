"""The ``[network]`` settings of a scenario: architecture, rates, ports, failsafe times and the
impairment of every link (validated, frozen; the file schema is
:mod:`fleetform.scenarios.schema_network`).

Times are seconds; probabilities are per datagram. Impairments apply per direction: ``uplink``
(vehicle → station), ``downlink`` (station → vehicle), ``localization`` (locate → station);
``agents`` overrides the uplink/downlink of named agents (a command blackout of one vehicle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..errors import ParameterError

__all__ = ["MAX_VEHICLES", "MODES", "LinkImpairment", "NetworkConfig", "check_port"]

MODES = ("central", "split")


#: MAVLink system ids of the localization source and the station (station/wire.py uses these)
LOCATE_SYSTEM, STATION_SYSTEM = 254, 255
#: vehicle N is system N: at most 253 vehicles
MAX_VEHICLES = LOCATE_SYSTEM - 1


def check_port(what: str, port) -> int:
    """A UDP port given on the command line (``--to-port``, ``--down-port``): 1..65535, else one
    line naming the option and the value."""
    if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
        raise ParameterError(f"{what}: a UDP port is 1..65535, got {port!r}")
    return port


def port_stride(n: int) -> int:
    """The spacing S of a fleet's port blocks: 100 up to 98 vehicles, else the next multiple of
    100 that leaves room for vehicles 1..n and the localization relay (S − 1) in each block."""
    return 100 * max(1, math.ceil((n + 2) / 100))


def _need(ok: bool, name: str, problem: str, value) -> None:
    if not ok:
        raise ParameterError(f"network.{name}: {problem}, got {value!r}")


@dataclass(frozen=True)
class LinkImpairment:
    """What the relay of one link does to each datagram (:mod:`fleetform.station.relay`).

    loss: drop probability; delay: added one-way delay (s); jitter: standard deviation of a normal
    term added to the delay, the total clipped at 0 (s); reorder: probability that a datagram is
    held back ``reorder_delay`` s more (so later ones overtake it); duplicate: probability of a
    second copy; blackouts: windows ``(t_on, t_off)`` of flight time in which every datagram is
    dropped."""

    loss: float = 0.0
    delay: float = 0.0
    jitter: float = 0.0
    reorder: float = 0.0
    reorder_delay: float = 0.02
    duplicate: float = 0.0
    blackouts: tuple[tuple[float, float], ...] = ()

    def validate(self, name: str) -> None:
        for k in ("loss", "reorder", "duplicate"):
            v = getattr(self, k)
            _need(math.isfinite(v) and 0 <= v <= 1, f"{name}.{k}", "must be a probability in [0, 1]", v)
        for k in ("delay", "jitter", "reorder_delay"):
            v = getattr(self, k)
            _need(math.isfinite(v) and v >= 0, f"{name}.{k}", "must be a finite time ≥ 0", v)
        for w in self.blackouts:
            _need(
                len(w) == 2 and 0 <= w[0] < w[1],
                f"{name}.blackouts",
                "windows are [t_on, t_off], 0 ≤ t_on < t_off",
                w,
            )

    @property
    def ideal(self) -> bool:
        return self == LinkImpairment(reorder_delay=self.reorder_delay)


@dataclass(frozen=True)
class NetworkConfig:
    """mode: ``central`` (the station sends f, τ) or ``split`` (f, R_d, ω_d, ω̇_d; the attitude law
    on board). control_rate: the station's loop (Hz); imu_rate: the vehicles' loop and report rate
    (Hz); port: the first UDP port on 127.0.0.1 (the station, then the vehicles, then the relays).
    hold_after / land_after: the vehicle watchdog (no valid command for that long → level at hover
    thrust / descend at ``descent_rate`` m/s and stop the motors on the ground); lost_after: the
    station marks a silent vehicle lost; localization_timeout: the station holds on the observer
    once the newest detection of some agent is this old (from its capture), and lands everyone
    after ``sensing.track_timeout_s``; at least the camera's worst age without loss
    (:func:`fleetform.station.observe.check_timeouts`, checked at the start). signing_window: clock skew allowed on a
    stream's first signed frame. command_wait: how long past t_k a simulated vehicle waits for the
    command of t_k, and the station for the reports of t_k (s; 0 = strict real time; a
    software-in-the-loop aid on loaded machines). thrust_full_scale (× m g) and torque_full_scale (N m): the
    vehicle's calibration of the normalised central-mode command (beyond it the vehicle
    saturates). ground: the NED z (m) of the ground where a landing vehicle stops its motors.
    seed: the relays' generator."""

    mode: str = "central"
    control_rate: float = 100.0
    imu_rate: float = 400.0
    port: int = 14600
    hold_after: float = 0.5
    land_after: float = 2.0
    descent_rate: float = 0.5
    lost_after: float = 0.5
    localization_timeout: float = 1.0
    signing_window: float = 2.0
    command_wait: float = 0.0
    thrust_full_scale: float = 4.0
    torque_full_scale: float = 10.0
    ground: float = 1.0
    seed: int = 0
    uplink: LinkImpairment = field(default_factory=LinkImpairment)
    downlink: LinkImpairment = field(default_factory=LinkImpairment)
    localization: LinkImpairment = field(default_factory=LinkImpairment)
    agents: tuple[tuple[str, LinkImpairment, LinkImpairment], ...] = ()

    def validate(self, names=None) -> None:
        _need(self.mode in MODES, "mode", f"must be one of {', '.join(MODES)}", self.mode)
        for k in ("control_rate", "imu_rate", "descent_rate", "lost_after", "localization_timeout",
                  "thrust_full_scale", "torque_full_scale"):  # fmt: skip
            v = getattr(self, k)
            _need(math.isfinite(v) and v > 0, k, "must be a finite number > 0", v)
        _need(
            self.imu_rate >= self.control_rate,
            "imu_rate",
            f"must be ≥ control_rate = {self.control_rate}",
            self.imu_rate,
        )
        _need(
            0 < self.hold_after < self.land_after,
            "hold_after",
            f"must be in (0, land_after = {self.land_after})",
            self.hold_after,
        )
        _need(math.isfinite(self.land_after), "land_after", "must be finite", self.land_after)
        _need(math.isfinite(self.ground), "ground", "must be finite", self.ground)
        _need(
            0 <= self.command_wait < self.hold_after,
            "command_wait",
            f"must be in [0, hold_after = {self.hold_after})",
            self.command_wait,
        )
        _need(
            math.isfinite(self.signing_window) and self.signing_window >= 0,
            "signing_window",
            "must be a finite time ≥ 0",
            self.signing_window,
        )
        _need(
            isinstance(self.seed, int) and not isinstance(self.seed, bool) and self.seed >= 0,
            "seed",
            "must be an integer ≥ 0",
            self.seed,
        )
        _need(1024 <= self.port <= 60000, "port", "must be in [1024, 60000]", self.port)
        if names is not None and len(names) > MAX_VEHICLES:
            raise ParameterError(
                f"network: {len(names)} vehicles, at most {MAX_VEHICLES} (MAVLink system ids 1..255:"
                f" {LOCATE_SYSTEM} is the localization source, {STATION_SYSTEM} the station)"
            )
        if names is not None:
            last = self.port + 3 * port_stride(len(names))
            _need(
                last <= 65535,
                "port",
                f"the {len(names)} vehicles' ports run from it to {last}, past 65535",
                self.port,
            )
        for k in ("uplink", "downlink", "localization"):
            getattr(self, k).validate(k)
        for name, up, down in self.agents:
            if names is not None and name not in names:
                raise ParameterError(
                    f"network.agents.{name}: no agent of that name (agents: {', '.join(names)})"
                )
            up.validate(f"agents.{name}.uplink")
            down.validate(f"agents.{name}.downlink")

    def link(self, name: str, direction: str) -> LinkImpairment:
        """The impairment of agent ``name``'s ``uplink`` or ``downlink``."""
        for nm, up, down in self.agents:
            if nm == name:
                return up if direction == "uplink" else down
        return getattr(self, direction)
