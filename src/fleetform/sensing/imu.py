"""Strapdown IMU of every agent: gyroscope and accelerometer at 400 Hz (thesis A.3: "the sampling
frequency of the IMU is 400 Hz"), with white noise and a bias random walk.

Measurement model, sample k at time t_k, body frame FRD (x forward, y right, z down):

    gyro_k  = ω_B(t_k) + b_g,k + σ_g √rate · w_g,k          (rad/s)
    accel_k = a_B(t_k) + b_a,k + σ_a √rate · w_a,k          (m/s²)
    a_B     = Rᵀ (ρ̈ − g e3)                                  specific force, NED (gravity +g e3)
    b_·,k+1 = b_·,k + σ_b· √Δt_k · w_b·,k,   Δt_k = t_k+1 − t_k

with independent standard normal w. σ_g, σ_a are the noise densities (rad/s/√Hz, m/s²/√Hz) of the
continuous white noise; sampled at ``rate_hz`` (the integrate-and-dump of one period 1/rate) they give a
per-sample standard deviation σ √rate. σ_bg, σ_ba (rad/s²/√Hz, m/s³/√Hz) drive the Wiener bias processes;
over Δt the increment has variance σ_b² Δt (exact for a random walk). The turn-on biases b_·,0 are
N(0, bias_std²) per axis. At rest and level the accelerometer reads −g e3 (it measures the reaction of
the support, upward = −z in FRD).

Defaults: the noise densities and random walks of the ADIS16448 in the EuRoC MAV data set's sensor
description (gyro 1.7e-4 rad/s/√Hz, accel 2.0e-3 m/s²/√Hz, 1.9e-5 rad/s²/√Hz, 3.0e-3 m/s³/√Hz), a typical
MEMS IMU on small research quadrotors.

Interface (final)
-----------------
``ImuConfig(rate_hz=400, gyro_noise_density, accel_noise_density, gyro_bias_rw, accel_bias_rw,
gyro_bias_std=0.005, accel_bias_std=0.05)`` — frozen, validated (``ParameterError`` naming ``imu.<field>``);
``.period_s``.

``Imu(config, n, rng)`` — ``sample_times(t0, t1) -> (k,)`` the sample instants ``k/rate_hz`` in ``[t0, t1)``;
``sample(t, specific_force_body (n, 3), omega_body (n, 3)) -> (gyro (n, 3), accel (n, 3))`` one sample at
``t`` (s); ``sample_series(t (k,), specific_force_body (k, n, 3), omega_body (k, n, 3)) -> (gyro, accel)``
each (k, n, 3), the same draws as k calls of ``sample``; ``bias() -> (b_g (n, 3), b_a (n, 3))`` the true
biases of the last sample (simulation ground truth).

``specific_force(R (..., 3, 3), rho_ddot (..., 3), g=9.81) -> (..., 3)`` — ``Rᵀ(ρ̈ − g e3)``.

``check_imu_rate(config, control_rate_hz, field="imu.rate_hz")`` — ``ParameterError`` when the IMU is
slower than the control loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ._checks import nonnegative, positive

__all__ = ["Imu", "ImuConfig", "check_imu_rate", "specific_force"]

_F = "imu"


@dataclass(frozen=True)
class ImuConfig:
    """IMU parameters: rate_hz (Hz); gyro_noise_density (rad/s/√Hz); accel_noise_density (m/s²/√Hz);
    gyro_bias_rw (rad/s²/√Hz) and accel_bias_rw (m/s³/√Hz), the bias random-walk densities;
    gyro_bias_std (rad/s) and accel_bias_std (m/s²), the spread of the turn-on biases."""

    rate_hz: float = 400.0
    gyro_noise_density: float = 1.7e-4
    accel_noise_density: float = 2.0e-3
    gyro_bias_rw: float = 1.9e-5
    accel_bias_rw: float = 3.0e-3
    gyro_bias_std: float = 0.005
    accel_bias_std: float = 0.05

    def __post_init__(self):
        object.__setattr__(self, "rate_hz", positive(f"{_F}.rate_hz", self.rate_hz))
        for name in ("gyro_noise_density", "accel_noise_density", "gyro_bias_rw", "accel_bias_rw",
                     "gyro_bias_std", "accel_bias_std"):  # fmt: skip
            object.__setattr__(self, name, nonnegative(f"{_F}.{name}", getattr(self, name)))

    @property
    def period_s(self) -> float:
        """Sample period 1/rate_hz (s)."""
        return 1.0 / self.rate_hz


def check_imu_rate(config: ImuConfig, control_rate_hz: float, field: str = f"{_F}.rate_hz") -> None:
    """Reject an IMU slower than the control loop (every control step needs a fresh sample)."""
    c = positive("control_rate_hz", control_rate_hz)
    if config.rate_hz < c:
        raise ParameterError(f"{field}: must be ≥ the control rate {c!r} Hz, got {config.rate_hz!r}")


def specific_force(R, rho_ddot, g: float = 9.81) -> np.ndarray:
    """Specific force in the body frame, ``a_B = Rᵀ (ρ̈ − g e3)`` (NED: gravity is +g e3).

    R (..., 3, 3) body → inertial; rho_ddot (..., 3) m/s² inertial. Returns (..., 3) m/s², body FRD."""
    a = np.asarray(rho_ddot, dtype=float).copy()
    a[..., 2] -= g
    return np.einsum("...ji,...j->...i", np.asarray(R, dtype=float), a)


class Imu:
    """The IMUs of ``n`` agents; every random number comes from ``rng`` (reproducible)."""

    def __init__(self, config: ImuConfig, n: int, rng: np.random.Generator):
        if not isinstance(config, ImuConfig):
            raise TypeError(f"config: expected ImuConfig, got {type(config).__name__}")
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ParameterError(f"{_F}.n: the number of agents must be an integer ≥ 1, got {n!r}")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng: expected numpy.random.Generator, got {type(rng).__name__}")
        self.config, self.n, self.rng = config, int(n), rng
        self._b_g = config.gyro_bias_std * rng.standard_normal((self.n, 3))
        self._b_a = config.accel_bias_std * rng.standard_normal((self.n, 3))
        self._t_last = math.nan  # time of the last sample (the biases are those of that sample)

    def sample_times(self, t0: float, t1: float) -> np.ndarray:
        """The sample instants ``k / rate_hz`` (s) in ``[t0, t1)``."""
        r = self.config.rate_hz
        k0 = math.ceil(t0 * r - 1e-9)
        k1 = math.ceil(t1 * r - 1e-9)
        return np.arange(k0, max(k0, k1)) / r

    def bias(self) -> tuple[np.ndarray, np.ndarray]:
        """True gyro (rad/s) and accelerometer (m/s²) biases (n, 3) of the last sample."""
        return self._b_g.copy(), self._b_a.copy()

    def sample_series(self, t, specific_force_body, omega_body) -> tuple[np.ndarray, np.ndarray]:
        """Samples at the ascending times ``t`` (k,) s of the true specific force (k, n, 3) m/s² and body
        rate (k, n, 3) rad/s, both body FRD. Returns (gyro, accel), each (k, n, 3)."""
        c, n = self.config, self.n
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k = t.shape[0]
        f = np.broadcast_to(np.asarray(specific_force_body, dtype=float), (k, n, 3))
        w = np.broadcast_to(np.asarray(omega_body, dtype=float), (k, n, 3))
        t_prev = t[0] if math.isnan(self._t_last) else self._t_last
        dt = np.diff(t, prepend=t_prev)
        if np.any(dt < 0):
            raise ValueError(f"imu: sample times must not decrease (previous sample at {self._t_last!r} s)")
        z = self.rng.standard_normal((k, 4, n, 3))  # sample by sample: k calls of sample() draw the same
        sq = np.sqrt(dt)[:, None, None]
        b_g = self._b_g + np.cumsum(c.gyro_bias_rw * sq * z[:, 0], axis=0)
        b_a = self._b_a + np.cumsum(c.accel_bias_rw * sq * z[:, 1], axis=0)
        root_rate = math.sqrt(c.rate_hz)
        gyro = w + b_g + c.gyro_noise_density * root_rate * z[:, 2]
        accel = f + b_a + c.accel_noise_density * root_rate * z[:, 3]
        self._b_g, self._b_a, self._t_last = b_g[-1].copy(), b_a[-1].copy(), float(t[-1])
        return gyro, accel

    def sample(self, t: float, specific_force_body, omega_body) -> tuple[np.ndarray, np.ndarray]:
        """One sample at ``t`` (s): (gyro (n, 3) rad/s, accel (n, 3) m/s²), body FRD."""
        g, a = self.sample_series([t], np.asarray(specific_force_body)[None], np.asarray(omega_body)[None])
        return g[0], a[0]
