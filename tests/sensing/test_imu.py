"""The IMU: specific force in body FRD, white noise and bias random walk discretised for the sample
period (statistics independent of the rate), reproducibility, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fleetform.errors import ParameterError
from fleetform.sensing.imu import Imu, ImuConfig, check_imu_rate, specific_force

G = 9.81


def var_ratio_ok(x, var, sigmas=5.0):
    """x (m,) zero-mean samples: the sample variance matches var within a χ² tolerance."""
    m = x.size
    return abs((x**2).mean() / var - 1.0) < sigmas * math.sqrt(2.0 / m)


def test_specific_force_at_hover_free_fall_and_tilted():
    I3 = np.eye(3)
    np.testing.assert_allclose(specific_force(I3, np.zeros(3), G), [0, 0, -G])  # support pushes up (−z)
    np.testing.assert_allclose(specific_force(I3, [0, 0, G], G), 0.0, atol=1e-15)  # free fall reads 0
    rng = np.random.default_rng(0)
    R = Rotation.random(5, random_state=1).as_matrix()
    acc = rng.normal(size=(5, 3))
    expected = np.stack([R[i].T @ (acc[i] - G * np.array([0, 0, 1.0])) for i in range(5)])
    np.testing.assert_allclose(specific_force(R, acc, G), expected, atol=1e-14)


def quiet(**kw):
    base = dict(gyro_noise_density=0.0, accel_noise_density=0.0, gyro_bias_rw=0.0, accel_bias_rw=0.0,
                gyro_bias_std=0.0, accel_bias_std=0.0)  # fmt: skip
    base.update(kw)
    return ImuConfig(**base)


def test_noise_free_imu_reads_the_truth():
    imu = Imu(quiet(), 3, np.random.default_rng(0))
    f = np.arange(9.0).reshape(3, 3)
    w = -np.arange(9.0).reshape(3, 3)
    g, a = imu.sample(0.0, f, w)
    np.testing.assert_array_equal(g, w)
    np.testing.assert_array_equal(a, f)


@pytest.mark.parametrize("rate", [400.0, 100.0])
def test_white_noise_integrates_to_the_density_at_any_rate(rate):
    """Σ gyro·Δt over T has variance σ² T whatever the rate (σ the density): per-sample sd σ √rate."""
    sg, sa, T, n = 2e-3, 5e-3, 1.0, 400
    imu = Imu(quiet(gyro_noise_density=sg, accel_noise_density=sa, rate_hz=rate), n, np.random.default_rng(3))
    t = imu.sample_times(0.0, T)
    assert t.size == int(rate * T)
    g, a = imu.sample_series(t, np.zeros((t.size, n, 3)), np.zeros((t.size, n, 3)))
    assert var_ratio_ok(g.reshape(-1), sg**2 * rate)
    angle = g.sum(axis=0) / rate  # (n, 3)
    dv = a.sum(axis=0) / rate
    assert var_ratio_ok(angle.reshape(-1), sg**2 * T)
    assert var_ratio_ok(dv.reshape(-1), sa**2 * T)


@pytest.mark.parametrize("rate", [400.0, 50.0])
def test_bias_random_walk_spreads_as_sigma_squared_t_at_any_rate(rate):
    sbg, sba, T, n = 1e-3, 2e-2, 2.0, 1000
    imu = Imu(quiet(gyro_bias_rw=sbg, accel_bias_rw=sba, rate_hz=rate), n, np.random.default_rng(4))
    t = imu.sample_times(0.0, T + 1e-9)
    g, a = imu.sample_series(t, np.zeros((t.size, n, 3)), np.zeros((t.size, n, 3)))
    elapsed = t[-1] - t[0]
    assert var_ratio_ok(g[-1].reshape(-1), sbg**2 * elapsed)
    assert var_ratio_ok(a[-1].reshape(-1), sba**2 * elapsed)
    b_g, b_a = imu.bias()
    np.testing.assert_array_equal(b_g, g[-1])  # noise off: the reading is the bias
    # increments are independent: the walk's variance is linear in time (half-way: half the variance)
    half = t.size // 2
    assert var_ratio_ok(g[half].reshape(-1), sbg**2 * (t[half] - t[0]))


def test_turn_on_bias_spread_and_constancy_without_random_walk():
    imu = Imu(quiet(gyro_bias_std=0.01, accel_bias_std=0.1), 2000, np.random.default_rng(2))
    g0, a0 = imu.sample(0.0, np.zeros((2000, 3)), np.zeros((2000, 3)))
    g1, a1 = imu.sample(1.0, np.zeros((2000, 3)), np.zeros((2000, 3)))
    assert var_ratio_ok(g0.reshape(-1), 0.01**2) and var_ratio_ok(a0.reshape(-1), 0.1**2)
    np.testing.assert_array_equal(g0, g1)


def test_series_equals_sample_by_sample_and_seeds_reproduce():
    cfg = ImuConfig()
    t = np.arange(20) / 400.0
    rng = np.random.default_rng(1)
    f = rng.normal(size=(20, 2, 3))
    w = rng.normal(size=(20, 2, 3))
    g1, a1 = Imu(cfg, 2, np.random.default_rng(9)).sample_series(t, f, w)
    imu = Imu(cfg, 2, np.random.default_rng(9))
    one = [imu.sample(t[k], f[k], w[k]) for k in range(20)]
    np.testing.assert_allclose(np.stack([o[0] for o in one]), g1, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.stack([o[1] for o in one]), a1, rtol=0, atol=1e-15)
    g3, _ = Imu(cfg, 2, np.random.default_rng(10)).sample_series(t, f, w)
    assert not np.allclose(g3, g1)


def test_sample_times_are_the_rate_grid():
    imu = Imu(ImuConfig(), 1, np.random.default_rng(0))
    t = np.concatenate([imu.sample_times(k * 0.01, (k + 1) * 0.01) for k in range(100)])
    np.testing.assert_allclose(t, np.arange(400) / 400.0, atol=1e-12)


def test_check_imu_rate():
    check_imu_rate(ImuConfig(), 100.0)
    with pytest.raises(ParameterError, match=r"imu\.rate_hz: .*100\.0 Hz, got 50\.0"):
        check_imu_rate(ImuConfig(rate_hz=50.0), 100.0)


@pytest.mark.parametrize(
    ("kwargs", "field", "value"),
    [
        ({"rate_hz": 0.0}, "rate_hz", "0.0"),
        ({"rate_hz": -400.0}, "rate_hz", "-400.0"),
        ({"rate_hz": math.nan}, "rate_hz", "nan"),
        ({"gyro_noise_density": -1e-3}, "gyro_noise_density", "-0.001"),
        ({"accel_noise_density": math.inf}, "accel_noise_density", "inf"),
        ({"gyro_bias_rw": math.nan}, "gyro_bias_rw", "nan"),
        ({"accel_bias_rw": -1.0}, "accel_bias_rw", "-1.0"),
        ({"gyro_bias_std": -0.1}, "gyro_bias_std", "-0.1"),
        ({"accel_bias_std": "x"}, "accel_bias_std", "'x'"),
    ],
)
def test_bad_imu_config(kwargs, field, value):
    with pytest.raises(ParameterError) as e:
        ImuConfig(**kwargs)
    msg = str(e.value)
    assert f"imu.{field}:" in msg and value in msg and "\n" not in msg, msg
