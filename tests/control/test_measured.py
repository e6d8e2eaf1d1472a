"""Measured runs: the perfect-state estimator reproduces the compiled loop, bad sensing input is
refused before the run naming the field, a lost track stops the run with a diagnosis and keeps the
partial result, and the Appendix A pair: what the latest-measurement controller does and what the
observer achieves."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fleetform.errors import ParameterError
from fleetform.scenarios.appendix_a import appendix_a_pair
from fleetform.sensing.imu import ImuConfig
from fleetform.sensing.localization import LocalizationConfig
from fleetform.sim.measured import SensingConfig, run_any
from fleetform.sim.model import Disturbance
from fleetform.sim.run import run
from fleetform.vehicles import layout as L


def _short(sc, duration):
    return dataclasses.replace(sc, integration=dataclasses.replace(sc.integration, duration=duration))


def test_truth_estimator_reproduces_the_compiled_loop_with_the_same_hold():
    sc = _short(appendix_a_pair("latest"), 1.0)
    sc = dataclasses.replace(sc, sensing=dataclasses.replace(sc.sensing, estimator="truth"))
    m = run_any(sc)
    perfect = dataclasses.replace(
        sc, sensing=None, integration=dataclasses.replace(sc.integration, hold=8, record_every=8)
    )
    p = run(perfect)
    assert m.fault is None and len(m.t) == len(p.t) == 101
    np.testing.assert_array_equal(m.X[:, :, : L.WDISS], p.X[:, :, : L.WDISS])
    np.testing.assert_array_equal(m.U, p.U)
    assert np.all(m.extra["est_err"][1] == 0.0)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: SensingConfig(control_rate_hz=0.0), "sensing.control_rate_hz: must be finite and > 0"),
        (lambda: SensingConfig(control_rate_hz=-5.0), "sensing.control_rate_hz"),
        (lambda: SensingConfig(imu=ImuConfig(rate_hz=50.0)), "sensing.imu.rate_hz"),
        (
            lambda: SensingConfig(localization=LocalizationConfig(search_min_s=2.0, search_max_s=2.0)),
            "worst_delay_s",
        ),
        (lambda: SensingConfig(localization=LocalizationConfig(rate_hz=0.0)), "localization.rate_hz"),
        (lambda: SensingConfig(localization=LocalizationConfig(noise_std=-0.01)), "localization.noise_std"),
        (
            lambda: SensingConfig(localization=LocalizationConfig(noise_std=float("nan"))),
            "localization.noise_std",
        ),
        (lambda: SensingConfig(estimator="kalman"), "sensing.estimator"),
        (lambda: SensingConfig(track_timeout_s=0.0), "sensing.track_timeout_s"),
        (lambda: SensingConfig(control_rate_hz=300.0), "sensing.control_rate_hz: its period"),
    ],
)
def test_bad_sensing_input_is_refused_before_the_run(make, match):
    sc = _short(appendix_a_pair("latest"), 1.0)
    with pytest.raises(ParameterError, match=match):
        run_any(dataclasses.replace(sc, sensing=make()))


def test_a_lost_track_stops_the_run_with_a_diagnosis_and_keeps_the_partial_result():
    sc = _short(appendix_a_pair("latest"), 3.0)
    cam = LocalizationConfig(lost_prob=1.0)  # no agent is ever seen
    sc = dataclasses.replace(
        sc, sensing=dataclasses.replace(sc.sensing, localization=cam, track_timeout_s=0.5)
    )
    r = run_any(sc)
    assert r.fault is not None and r.fault["code"] == L.FAULT_TRACK_LOST
    assert r.fault["agent"] == "uav1" and r.fault["time"] == pytest.approx(0.51, abs=0.011)
    assert "track_timeout_s = 0.5" in r.fault["what"]
    assert len(r.t) == 52 and r.t[-1] == pytest.approx(r.fault["time"])
    ds = r.to_dataset()
    assert ds.attrs["complete"] == 0 and {"rho_hat", "est_err", "meas_id"} <= set(ds.data_vars)
    assert ds["est_err"].attrs["units"] == "m"


def test_an_observer_whose_every_detection_is_gated_out_has_lost_its_track():
    """Every detection carries the other agent's ID (wrong_id_prob = 1), 0.3 m and more from the
    estimate it is given to: the observer's gate rejects them all. Seen but never applied, the
    track is lost (as at the station, station/observe.py), the run stops after track_timeout_s
    instead of flying on the IMU alone; with correct IDs the same run goes on."""
    sc = _short(appendix_a_pair("observer"), 2.5)
    swap = LocalizationConfig(wrong_id_prob=1.0)
    bad = dataclasses.replace(
        sc, sensing=dataclasses.replace(sc.sensing, localization=swap, track_timeout_s=1.0)
    )
    r = run_any(bad)
    assert r.fault is not None and r.fault["code"] == L.FAULT_TRACK_LOST, r.fault
    assert 1.0 < r.fault["time"] < 1.5  # at the first control instant after the timeout
    assert "no detection applied" in r.fault["what"]
    good = dataclasses.replace(sc, sensing=dataclasses.replace(sc.sensing, track_timeout_s=1.0))
    assert run_any(good).fault is None


def _every(sc, record_every):
    return dataclasses.replace(sc, integration=dataclasses.replace(sc.integration, record_every=record_every))


def _same_samples(coarse, full, idx):
    np.testing.assert_array_equal(coarse.t, full.t[idx])
    for name in ("X", "U", "A", "S"):
        np.testing.assert_array_equal(getattr(coarse, name), getattr(full, name)[idx], err_msg=name)
    for name in ("rho_hat", "R_hat", "est_err"):
        np.testing.assert_array_equal(coarse.extra[name][1], full.extra[name][1][idx], err_msg=name)
    for name in ("meas_t_capture", "meas_position", "meas_id"):  # every detection, whatever is recorded
        np.testing.assert_array_equal(coarse.extra[name][1], full.extra[name][1], err_msg=name)


def test_record_every_subsamples_a_measured_run_without_changing_it():
    """record_every of a measured run (steps of dt) records every ⌊record_every / 8⌋-th control
    instant (100 Hz on dt = 1.25 ms) and the last one: the same run, fewer samples."""
    sc = _short(appendix_a_pair("observer"), 1.03)  # 103 control periods
    full = run_any(sc)
    assert full.fault is None and len(full.t) == 104
    coarse = run_any(_every(sc, 5 * 8 + 3))  # rounds down to every 5th instant
    _same_samples(coarse, full, [*range(0, 104, 5), 103])


def test_a_fault_between_recorded_instants_is_still_the_last_sample():
    sc = _short(appendix_a_pair("latest"), 3.0)
    cam = LocalizationConfig(lost_prob=1.0)  # no agent is ever seen: the track is lost at t = 0.51 s
    sc = dataclasses.replace(
        sc, sensing=dataclasses.replace(sc.sensing, localization=cam, track_timeout_s=0.5)
    )
    full = run_any(sc)
    coarse = run_any(_every(sc, 10 * 8))
    assert coarse.fault == full.fault and len(full.t) == 52
    _same_samples(coarse, full, [*range(0, 52, 10), 51])
    # a state that turns non-finite inside a control period (a force of 1e308 N from t = 0.333 s):
    # the instant that period started from (t = 0.33 s) is kept
    sc = _short(appendix_a_pair("latest"), 3.0)
    blow = Disturbance(force=(1e308, 0.0, 0.0), t_on=0.333)
    sc = dataclasses.replace(sc, agents=(dataclasses.replace(sc.agents[0], disturbance=blow), *sc.agents[1:]))
    full = run_any(sc, check_first=False)
    coarse = run_any(_every(sc, 10 * 8), check_first=False)
    assert full.fault is not None and full.fault["code"] == L.FAULT_NAN and coarse.fault == full.fault
    assert len(full.t) == 34 and full.t[-1] == pytest.approx(0.33)
    _same_samples(coarse, full, [0, 10, 20, 30, 33])


def _tail_rms(r, t0):
    e = np.linalg.norm(r.rho_e, axis=2)
    tail = r.t >= t0
    return float(np.sqrt((e[tail] ** 2).mean()))


def test_appendix_a_pair_observer_meets_the_5_cm_goal_where_the_latest_measurement_does_not():
    """Issue 9's goal: tracking error below 5 cm RMS after the transient with the observer; the thesis's
    set-up (the controller on the latest, 0.2–0.43 s old camera fix) is far worse. 20 s runs, window
    [10, 20] s; the perfect-state run of the same scenario has settled by then (its own error < 5 mm)."""
    sc = appendix_a_pair("observer", duration=20.0)
    perfect = dataclasses.replace(
        sc, sensing=None, integration=dataclasses.replace(sc.integration, hold=8, record_every=8)
    )
    assert _tail_rms(run(perfect), 10.0) < 0.005
    rms = {}
    for est in ("observer", "latest"):
        r = run_any(appendix_a_pair(est, duration=20.0))
        assert r.fault is None
        rms[est] = _tail_rms(r, 10.0)
    assert rms["observer"] < 0.05
    assert rms["latest"] > 10.0 * rms["observer"]


def test_with_precise_undelayed_measurements_the_measured_run_follows_the_perfect_state_run():
    """Issue 9: with perfect, undelayed measurements the measured run equals the perfect-state run within
    the estimation noise. Camera 1 mm at 50 Hz without delay, a noise-free IMU, the observer's prior
    matched to its exact initialisation: the estimate stays within 3 mm and the flown paths within 1 cm
    of the perfect-state run through a transient of 1.5 m (the controller amplifies the estimate's
    error, docs/sensing.md)."""
    from fleetform.estimation.observer import ObserverConfig

    imu = ImuConfig(gyro_noise_density=0.0, accel_noise_density=0.0, gyro_bias_std=0.0, gyro_bias_rw=0.0,
                    accel_bias_std=0.0, accel_bias_rw=0.0)  # fmt: skip
    cam = LocalizationConfig(rate_hz=50.0, frame_age_max_s=0.0, search_min_s=0.0, search_max_s=0.0, n_hops=0,
                             noise_std=1e-3, yaw_noise_std=1e-3)  # fmt: skip
    obs = ObserverConfig.matching(imu, cam, init_att_std=1e-3, init_vel_std=1e-3, init_pos_std=1e-3)
    sc = appendix_a_pair("observer", duration=6.0)
    sc = dataclasses.replace(
        sc, sensing=dataclasses.replace(sc.sensing, localization=cam, imu=imu, observer=obs)
    )
    m = run_any(sc)
    p = run(
        dataclasses.replace(
            sc, sensing=None, integration=dataclasses.replace(sc.integration, hold=8, record_every=8)
        )
    )
    assert m.fault is None and m.t.shape == p.t.shape
    assert np.linalg.norm(p.rho_e, axis=2)[0].max() > 1.0  # a real transient, not a hover
    assert m.extra["est_err"][1].max() < 0.003
    assert np.linalg.norm(m.rho - p.rho, axis=2).max() < 0.01
