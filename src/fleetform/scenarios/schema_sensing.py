"""The ``[sensing]`` table (what the controller sees: camera, IMU, estimator; built into
:class:`fleetform.sim.measured.SensingConfig`) and the ``[agents.hardware]`` table (rotors, mixer,
on-board saturation: :class:`fleetform.vehicles.hardware.HardwareConfig`) of a scenario file.

```toml
[sensing]
control_rate_hz = 100.0
estimator = "observer"        # or "latest", "truth"
[sensing.localization]        # the camera (thesis A.1.1)
rate_hz = 5.0
noise_std = 0.01
[sensing.imu]
rate_hz = 400.0

[[agents]]
name = "uav1"
[agents.hardware]
set = "ardrone2"              # a shipped vehicle set (src/fleetform/vehicles/sets), then overrides
saturation = "keep-torque"
```

The writer states every field (the file says what runs); a hardware table written by it does not
name a set."""

from __future__ import annotations

import dataclasses
from typing import Annotated, Any, Literal

from ..estimation.observer import ObserverConfig
from ..sensing.imu import ImuConfig
from ..sensing.localization import LocalizationConfig
from ..sim.sensing_config import ESTIMATORS, IDENTIFY, SensingConfig
from ..vehicles.hardware import SETS, HardwareConfig, vehicle_set
from ..vehicles.mixer import SATURATIONS
from .schema_base import Check, F, NonNegative, Positive, Values, _Model

__all__ = ["HardwareModel", "ImuModel", "LocalizationModel", "ObserverModel", "SensingModel",
           "hardware_from_model", "hardware_out", "sensing_from_model", "sensing_out"]  # fmt: skip

_Int0 = Annotated[Any, Check("integer", ge=0)]
_Prob = Annotated[Any, Check("number", ge=0)]


class LocalizationModel(_Model):
    """`[sensing.localization]`: the camera (:class:`fleetform.sensing.localization.LocalizationConfig`)."""

    rate_hz: Positive = F(
        "frames per second of the image search (thesis 5 Hz)", "Hz", lib=(LocalizationConfig, "rate_hz")
    )
    frame_age_max_s: NonNegative = F(
        "largest age of the image the search takes, ≤ 1/rate_hz", "s", default=None, show="1/rate_hz"
    )
    search_min_s: NonNegative = F(
        "shortest image search (uniform)", "s", lib=(LocalizationConfig, "search_min_s")
    )
    search_max_s: NonNegative = F(
        "longest image search, ≥ search_min_s", "s", lib=(LocalizationConfig, "search_max_s")
    )
    hop_s: NonNegative = F("each further hop waits U[0, hop_s)", "s", lib=(LocalizationConfig, "hop_s"))
    n_hops: _Int0 = F("further hops (thesis: three)", lib=(LocalizationConfig, "n_hops"))
    noise_std: Values = F(
        "position noise, one value or (x, y, z), ≥ 0", "m", lib=(LocalizationConfig, "noise_std")
    )
    yaw: bool = F("whether the marker pattern also gives the yaw ψ", lib=(LocalizationConfig, "yaw"))
    yaw_noise_std: NonNegative = F("noise of the yaw", "rad", lib=(LocalizationConfig, "yaw_noise_std"))
    drop_prob: _Prob = F("probability that a whole frame is lost", lib=(LocalizationConfig, "drop_prob"))
    lost_prob: _Prob = F(
        "probability that an agent is not seen in a frame", lib=(LocalizationConfig, "lost_prob")
    )
    miss_prob: _Prob = F(
        "probability that a seen marker is incomplete (no ID)", lib=(LocalizationConfig, "miss_prob")
    )
    wrong_id_prob: _Prob = F(
        "probability that it reads as another agent's", lib=(LocalizationConfig, "wrong_id_prob")
    )
    phase_s: NonNegative = F("offset of the ready-time grid", "s", lib=(LocalizationConfig, "phase_s"))


class ImuModel(_Model):
    """`[sensing.imu]`, `[sensing.observer.imu]`: the IMU (:class:`fleetform.sensing.imu.ImuConfig`)."""

    rate_hz: Positive = F("sample rate, ≥ control_rate_hz", "Hz", lib=(ImuConfig, "rate_hz"))
    gyro_noise_density: NonNegative = F(
        "gyro white noise", "rad/s/√Hz", lib=(ImuConfig, "gyro_noise_density")
    )
    accel_noise_density: NonNegative = F(
        "accelerometer white noise", "m/s²/√Hz", lib=(ImuConfig, "accel_noise_density")
    )
    gyro_bias_rw: NonNegative = F("gyro bias random walk", "rad/s²/√Hz", lib=(ImuConfig, "gyro_bias_rw"))
    accel_bias_rw: NonNegative = F(
        "accelerometer bias random walk", "m/s³/√Hz", lib=(ImuConfig, "accel_bias_rw")
    )
    gyro_bias_std: NonNegative = F(
        "spread of the gyro turn-on bias", "rad/s", lib=(ImuConfig, "gyro_bias_std")
    )
    accel_bias_std: NonNegative = F(
        "spread of the accelerometer turn-on bias", "m/s²", lib=(ImuConfig, "accel_bias_std")
    )


class ObserverModel(_Model):
    """`[sensing.observer]`: the observer's noise model (:class:`fleetform.estimation.observer.ObserverConfig`);
    left out, it is matched to the sensors."""

    imu: ImuModel = F("the IMU noise model the filter assumes", default=None, show="library defaults")
    position_std: Values = F(
        "detection position noise, one or three values, > 0", "m", lib=(ObserverConfig, "position_std")
    )
    yaw_std: Positive = F("detection yaw noise", "rad", lib=(ObserverConfig, "yaw_std"))
    g: Positive = F("gravity", "m/s²", lib=(ObserverConfig, "g"))
    buffer_s: Positive = F(
        "history kept for delayed detections, ≥ the worst delay", "s", lib=(ObserverConfig, "buffer_s")
    )
    compensate_delay: bool = F(
        "roll back to the capture time (else apply on arrival)", lib=(ObserverConfig, "compensate_delay")
    )
    gate_prob: Positive = F("χ² gate of an innovation, in (0, 1]", lib=(ObserverConfig, "gate_prob"))
    init_pos_std: Positive = F("prior position spread", "m", lib=(ObserverConfig, "init_pos_std"))
    init_vel_std: Positive = F("prior velocity spread", "m/s", lib=(ObserverConfig, "init_vel_std"))
    init_att_std: Positive = F("prior attitude spread", "rad", lib=(ObserverConfig, "init_att_std"))


class SensingModel(_Model):
    """`[sensing]`: the controller acts on estimates at its control rate (thesis Appendix A; docs/sensing.md)."""

    control_rate_hz: Positive = F(
        "controller rate; 1/rate a whole number of dt", "Hz", lib=(SensingConfig, "control_rate_hz")
    )
    estimator: Literal[ESTIMATORS] = F(
        '"latest" (the thesis set-up), "observer" or "truth"', lib=(SensingConfig, "estimator")
    )
    identify: Literal[IDENTIFY] = F(
        '"marker" (IDs as read), "nearest" (every detection by distance), "thesis" (A.1.1: read IDs kept, incomplete markers by distance) or "tracker"',
        lib=(SensingConfig, "identify"),
    )
    track_timeout_s: Positive = F(
        "an agent without a detection for longer stops the run", "s", lib=(SensingConfig, "track_timeout_s")
    )
    seed: _Int0 = F("seed of the sensors' random generator", lib=(SensingConfig, "seed"))
    localization: LocalizationModel = F("the camera", default=None, show="library defaults")
    imu: ImuModel = F("the IMU", default=None, show="library defaults")
    observer: ObserverModel = F("the observer's noise model", default=None, show="matched to the sensors")


class HardwareModel(_Model):
    """`[agents.hardware]`: rotors, mixer and on-board saturation (:class:`fleetform.vehicles.hardware.HardwareConfig`);
    left out: ideal f, τ (4.1)."""

    set: Literal[SETS] = F(
        "a shipped vehicle set whose rotor fields the others override", default=None, show="none"
    )
    layout: Literal["x", "+"] = F("rotor layout", lib=(HardwareConfig, "layout"))
    arm: Positive = F("arm length", "m", lib=(HardwareConfig, "arm"))
    c_tau: Positive = F("drag torque / thrust", "m", lib=(HardwareConfig, "c_tau"))
    thrust_min: NonNegative = F("per-rotor thrust lower limit", "N", lib=(HardwareConfig, "thrust_min"))
    thrust_max: Positive = F("per-rotor thrust upper limit", "N", lib=(HardwareConfig, "thrust_max"))
    motor_time_constant: NonNegative = F(
        "motor lag τ_m; 0: instant", "s", lib=(HardwareConfig, "motor_time_constant")
    )
    saturation: Literal[tuple(SATURATIONS)] = F("on-board saturation", lib=(HardwareConfig, "saturation"))
    k_thrust: NonNegative = F("rotor thrust constant T = k ω²", "N s²", default=None, show="none")
    omega_min: NonNegative = F("rotor speed lower limit (needs k_thrust)", "rad/s", default=None, show="none")
    omega_max: NonNegative = F("rotor speed upper limit (needs k_thrust)", "rad/s", default=None, show="none")
    pwm: Values = F(
        "PWM calibration points (strictly increasing; with pwm_thrust)", default=None, show="none"
    )
    pwm_thrust: Values = F("per-rotor thrust at the pwm points", "N", default=None, show="none")
    spin: Annotated[Any, Check("vector", length=4)] = F(
        "rotor spin directions, four ±1", lib=(HardwareConfig, "spin")
    )


def _tuples(g: dict, keys) -> dict:
    """``g`` with the lists of ``keys`` as tuples (one value: the number, as the dataclasses take it)."""
    return {k: ((v[0] if len(v) == 1 else tuple(v)) if k in keys and isinstance(v, list) else v)
            for k, v in g.items()}  # fmt: skip


def sensing_from_model(m: SensingModel | None) -> SensingConfig | None:
    """The :class:`SensingConfig` of a validated ``[sensing]`` table (None when absent); the
    dataclasses check what needs several fields."""
    if m is None:
        return None
    kw = {k: v for k, v in m.given().items() if k not in ("localization", "imu", "observer")}
    if m.localization is not None:
        kw["localization"] = LocalizationConfig(**_tuples(m.localization.given(), ("noise_std",)))
    if m.imu is not None:
        kw["imu"] = ImuConfig(**m.imu.given())
    if m.observer is not None:
        ok = _tuples(m.observer.given(), ("position_std",))
        if m.observer.imu is not None:
            ok["imu"] = ImuConfig(**m.observer.imu.given())
        kw["observer"] = ObserverConfig(**ok)
    return SensingConfig(**kw)


def hardware_from_model(m: HardwareModel | None, agent: str) -> HardwareConfig | None:
    """The :class:`HardwareConfig` of agent ``agent``'s ``[agents.hardware]`` (None when absent)."""
    if m is None:
        return None
    g = _tuples(m.given(), ("pwm", "pwm_thrust", "spin"))
    base = vehicle_set(g.pop("set"), agent=agent)[1] if "set" in g else HardwareConfig(agent=agent)
    return dataclasses.replace(base, **g)


def _out(obj) -> dict:
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if v is None or f.name == "agent":
            continue
        out[f.name] = [float(x) for x in v] if isinstance(v, tuple | list) else v
    return out


def sensing_out(s: SensingConfig) -> dict:
    """The ``[sensing]`` table of ``s`` (every field written)."""
    out = _out(s)
    for k in ("localization", "imu"):
        out[k] = _out(getattr(s, k))
    if s.observer is not None:
        out["observer"] = _out(s.observer)
        out["observer"]["imu"] = _out(s.observer.imu)
    return out


def hardware_out(hw: HardwareConfig) -> dict:
    """The ``[agents.hardware]`` table of ``hw`` (every field written, no set named)."""
    return _out(hw)
