"""What the controller of a measured run sees (thesis Appendix A in simulation): the settings of
:mod:`fleetform.sim.measured`, in a leaf module so that the scenario-file schema can build them
without importing the simulator."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..errors import ParameterError
from ..sensing.imu import ImuConfig, check_imu_rate
from ..sensing.localization import LocalizationConfig, check_delay

__all__ = ["ESTIMATORS", "IDENTIFY", "SensingConfig"]

ESTIMATORS = ("truth", "latest", "observer")
IDENTIFY = ("marker", "nearest", "thesis", "tracker")


@dataclass(frozen=True)
class SensingConfig:
    """What the controller sees. control_rate_hz (Hz, default 100: thesis A.2); localization, imu: the
    sensor models (:mod:`fleetform.sensing`); estimator ``latest`` | ``observer`` | ``truth``; observer:
    an ObserverConfig (None: matched to the sensors); identify ``marker`` (the IDs the camera read) | ``nearest`` (every detection by distance) |
    ``thesis`` (A.1.1: read IDs kept, incomplete markers by distance) | ``tracker``;
    track_timeout_s: an agent without an applied detection for longer stops the run; seed: of the
    sensors' numpy Generator."""

    control_rate_hz: float = 100.0
    localization: LocalizationConfig = field(default_factory=LocalizationConfig)
    imu: ImuConfig = field(default_factory=ImuConfig)
    estimator: str = "observer"
    observer: object | None = None
    identify: str = "marker"
    track_timeout_s: float = 1.5
    seed: int = 0

    def validate(self, dt: float, duration: float) -> None:
        r = self.control_rate_hz
        if not (isinstance(r, int | float) and math.isfinite(r) and r > 0):
            raise ParameterError(f"sensing.control_rate_hz: must be finite and > 0, got {r!r}")
        for name, rate in (("sensing.control_rate_hz", r), ("sensing.imu.rate_hz", self.imu.rate_hz)):
            steps = 1.0 / rate / dt
            if abs(steps - round(steps)) > 1e-6 * steps or round(steps) < 1:
                raise ParameterError(
                    f"{name}: its period 1/{rate:g} s must be a whole number of integration.dt = {dt:g} s steps"
                )
        check_imu_rate(self.imu, r, field="sensing.imu.rate_hz")
        check_delay(self.localization, duration, field="sensing.localization")
        if self.estimator not in ESTIMATORS:
            raise ParameterError(
                f"sensing.estimator: must be one of {list(ESTIMATORS)}, got {self.estimator!r}"
            )
        if self.identify not in IDENTIFY:
            raise ParameterError(f"sensing.identify: must be one of {list(IDENTIFY)}, got {self.identify!r}")
        to = self.track_timeout_s
        if not (isinstance(to, int | float) and math.isfinite(to) and to > 0):
            raise ParameterError(f"sensing.track_timeout_s: must be finite and > 0, got {to!r}")
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise ParameterError(f"sensing.seed: must be an integer ≥ 0, got {self.seed!r}")
