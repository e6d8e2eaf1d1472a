"""The simulated overhead camera: the A.3 delay chain, noise, faults, reproducibility, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleetform.errors import ParameterError
from fleetform.sensing.localization import (
    ArrivalQueue,
    Camera,
    Detections,
    LocalizationConfig,
    check_delay,
)


def frames(cfg, n=3, duration=200.0, seed=1, rho=None, psi=None):
    cam = Camera(cfg, n, np.random.default_rng(seed))
    rho = np.zeros((n, 3)) if rho is None else rho
    psi = np.zeros(n) if psi is None else psi
    tc = cam.capture_times(0.0, duration)
    return cam, tc, [cam.observe(t, rho, psi) for t in tc]


def test_default_chain_is_the_thesis_chain():
    cfg = LocalizationConfig()
    assert cfg.rate_hz == 5.0 and cfg.age_max_s == pytest.approx(0.2)
    assert cfg.worst_delay_s == pytest.approx(0.43)  # A.3: 1/5 + 1/5 + 3/100


def test_delays_fill_the_chain_and_never_exceed_the_worst_case():
    cfg = LocalizationConfig()
    cam, tc, dets = frames(cfg, duration=400.0)
    delay = np.array([d.t_arrival[0] - d.t_capture[0] for d in dets])
    assert delay.min() >= cfg.search_min_s and delay.max() <= cfg.worst_delay_s + 1e-12
    assert delay.max() > 0.41 and delay.min() < 0.23  # the whole range is reached
    # age U(0, 0.2) + 3 hops U(0, 0.01): mean 0.215 + 0.015, variance 0.2²/12 + 3·0.01²/12
    sd = math.sqrt((0.2**2 + 3 * 0.01**2) / 12 / delay.size)
    assert abs(delay.mean() - cfg.mean_delay_s) < 5 * sd
    assert cfg.mean_delay_s == pytest.approx(0.315)


def test_captures_precede_their_ready_time_on_the_rate_grid():
    cfg = LocalizationConfig(rate_hz=7.0, phase_s=0.03)
    cam, tc, _ = frames(cfg, duration=50.0)
    ready = cam.ready_time(tc)
    k = (ready - 0.03) * 7.0
    np.testing.assert_allclose(k, np.round(k), atol=1e-9)
    assert np.all(ready - tc >= 0) and np.all(ready - tc < 1 / 7.0)
    np.testing.assert_allclose(np.diff(ready), 1 / 7.0, atol=1e-9)  # one frame per grid time, none lost
    assert np.all(np.diff(tc) > 0)


def test_capture_times_in_pieces_equal_one_call():
    cfg = LocalizationConfig()
    whole = Camera(cfg, 2, np.random.default_rng(5)).capture_times(0.0, 10.0)
    cam = Camera(cfg, 2, np.random.default_rng(5))
    pieces = np.concatenate([cam.capture_times(t, t + 0.01) for t in np.arange(0, 10.0, 0.01)])
    np.testing.assert_allclose(pieces, whole, atol=1e-12)
    with pytest.raises(ValueError, match="back"):
        cam.capture_times(5.0, 6.0)


def test_arrivals_come_in_capture_order_with_the_thesis_chain():
    _, tc, dets = frames(LocalizationConfig(), duration=100.0)
    assert np.all(np.diff([d.t_arrival[0] for d in dets]) > 0)


def test_position_and_yaw_noise_have_the_configured_spread():
    cfg = LocalizationConfig(noise_std=(0.01, 0.02, 0.05), yaw_noise_std=0.03)
    rho = np.array([[1.0, 2.0, -1.0], [0.0, 0.0, -2.0]])
    psi = np.array([3.1, -0.5])  # 3.1 + noise wraps past π
    _, _, dets = frames(cfg, n=2, duration=400.0, rho=rho, psi=psi)
    d = Detections.concatenate(dets)
    err = d.position - rho[d.truth]
    m = len(d)
    for k, s in enumerate((0.01, 0.02, 0.05)):
        ratio = (err[:, k] ** 2).mean() / s**2  # χ²_m / m: sd √(2/m)
        assert abs(ratio - 1) < 5 * math.sqrt(2 / m)
    assert np.all(np.abs(d.yaw) <= np.pi)
    dpsi = np.angle(np.exp(1j * (d.yaw - psi[d.truth])))
    assert abs((dpsi**2).mean() / 0.03**2 - 1) < 5 * math.sqrt(2 / m)
    assert np.any(d.yaw < 0) and np.any(d.yaw[d.truth == 0] > 3.0)  # wrapped, not clipped


def test_without_yaw_the_yaw_is_nan():
    _, _, dets = frames(LocalizationConfig(yaw=False), duration=2.0)
    assert np.all(np.isnan(Detections.concatenate(dets).yaw))


def test_fault_rates_follow_the_probabilities_and_wrong_ids_are_wrong():
    cfg = LocalizationConfig(drop_prob=0.1, lost_prob=0.05, miss_prob=0.2, wrong_id_prob=0.1)
    n = 4
    _, tc, dets = frames(cfg, n=n, duration=1000.0)
    nf = len(tc)
    dropped = sum(len(d) == 0 for d in dets)

    def near(count, trials, p):
        return abs(count - p * trials) < 5 * math.sqrt(trials * p * (1 - p)) + 1

    assert near(dropped, nf, 0.1 + 0.9 * 0.05**n)
    d = Detections.concatenate(dets)
    kept = nf - dropped
    assert near(n * kept - len(d), n * kept, 0.05)
    assert near(int((d.id == -1).sum()), len(d), 0.2)
    wrong = (d.id >= 0) & (d.id != d.truth)
    assert near(int(wrong.sum()), len(d), 0.1)
    assert np.all(d.id[wrong] < n)
    assert set(np.unique(d.id[wrong]).tolist()) == set(range(n))  # every other agent's pattern occurs
    for f in dets:  # one detection per agent and frame at most, in a random order
        assert len(np.unique(f.truth)) == len(f)
    assert any(np.any(np.diff(f.truth) < 0) for f in dets if len(f) > 1)


def test_same_seed_same_frames_other_seed_other_frames():
    cfg = LocalizationConfig(miss_prob=0.3, drop_prob=0.1)
    a = Detections.concatenate(frames(cfg, seed=7, duration=20.0)[2])
    b = Detections.concatenate(frames(cfg, seed=7, duration=20.0)[2])
    c = Detections.concatenate(frames(cfg, seed=8, duration=20.0)[2])
    for k in ("t_capture", "t_arrival", "position", "id", "truth"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    assert len(a) != len(c) or not np.array_equal(a.position, c.position)


def test_arrival_queue_releases_rows_only_once_they_arrived():
    cfg = LocalizationConfig()
    cam = Camera(cfg, 2, np.random.default_rng(0))
    q = ArrivalQueue()
    out = []
    t = 0.0
    while t < 5.0:
        for tc in cam.capture_times(t, t + 0.01):
            q.push(cam.observe(tc, np.zeros((2, 3)), np.zeros(2)))
        got = q.pop(t + 0.01)
        assert np.all(got.t_arrival <= t + 0.01)
        out.append(got)
        t += 0.01
    d = Detections.concatenate(out)
    assert len(d) + len(q) == 2 * len(Camera(cfg, 2, np.random.default_rng(0)).capture_times(0.0, 5.0 + 1e-9))
    assert np.all(np.diff(d.t_arrival) >= 0)


def test_check_delay():
    check_delay(LocalizationConfig(), 10.0)
    with pytest.raises(ParameterError, match=r"localization\.worst_delay_s.*0\.43.*0\.3"):
        check_delay(LocalizationConfig(), 0.3)


@pytest.mark.parametrize(
    ("kwargs", "field", "value"),
    [
        ({"rate_hz": 0.0}, "rate_hz", "0.0"),
        ({"rate_hz": -5.0}, "rate_hz", "-5.0"),
        ({"rate_hz": math.inf}, "rate_hz", "inf"),
        ({"noise_std": -0.01}, "noise_std", "-0.01"),
        ({"noise_std": math.nan}, "noise_std", "nan"),
        ({"noise_std": (0.01, 0.01, -1.0)}, "noise_std[2]", "-1.0"),
        ({"yaw_noise_std": math.inf}, "yaw_noise_std", "inf"),
        ({"drop_prob": 1.5}, "drop_prob", "1.5"),
        ({"miss_prob": -0.1}, "miss_prob", "-0.1"),
        ({"wrong_id_prob": math.nan}, "wrong_id_prob", "nan"),
        ({"lost_prob": 2.0}, "lost_prob", "2.0"),
        ({"miss_prob": 0.6, "wrong_id_prob": 0.6}, "wrong_id_prob", "0.6"),
        ({"frame_age_max_s": 0.5}, "frame_age_max_s", "0.5"),
        ({"search_min_s": 0.3, "search_max_s": 0.2}, "search_max_s", "0.2"),
        ({"hop_s": -0.01}, "hop_s", "-0.01"),
        ({"n_hops": 1.5}, "n_hops", "1.5"),
    ],
)
def test_bad_localization_config(kwargs, field, value):
    with pytest.raises(ParameterError) as e:
        LocalizationConfig(**kwargs)
    msg = str(e.value)
    assert f"localization.{field}:" in msg and value in msg and "\n" not in msg, msg
