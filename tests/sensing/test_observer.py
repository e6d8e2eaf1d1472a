"""The delay-compensated observer (ESKF) on a known 3D trajectory: tracking with near-perfect fixes,
NEES consistency under the thesis's delay chain, delay compensation exact and delay-independent, the
uncompensated negative control growing with the delay, gating, bad input."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from harness import fixed_delay, initial, measured_run
from scipy.spatial.transform import Rotation
from scipy.stats import chi2
from truth import truth

from fleetform.errors import ParameterError
from fleetform.estimation.observer import Observer, ObserverConfig, _yaw, _yaw_jacobian, check_buffer, nees
from fleetform.geometry.rotations import exp_so3
from fleetform.sensing.imu import Imu, ImuConfig, specific_force
from fleetform.sensing.localization import Detections, LocalizationConfig


def pos_rms(dx, skip):
    return float(np.sqrt((np.linalg.norm(dx[skip:, :, :3], axis=-1) ** 2).mean()))


def test_truth_trajectory_is_self_consistent():
    """ω of truth.py equals vee(Rᵀ Ṙ) and v, acc the derivatives of ρ (central differences)."""
    t = np.linspace(0.5, 20.0, 40)
    h = 1e-5
    rho, v, acc, R, om, _ = truth(t)
    rp, vp, _, Rp, _, _ = truth(t + h)
    rm, vm, _, Rm, _, _ = truth(t - h)
    np.testing.assert_allclose((rp - rm) / (2 * h), v, atol=1e-8)
    np.testing.assert_allclose((vp - vm) / (2 * h), acc, atol=1e-8)
    W = np.swapaxes(R, 1, 2) @ (Rp - Rm) / (2 * h)
    np.testing.assert_allclose(np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], 1), om, atol=1e-8)


def test_yaw_jacobian_matches_finite_differences():
    R = Rotation.random(20, random_state=3).as_matrix()
    h = 1e-6
    J = np.stack([(_yaw(R @ exp_so3(h * e)) - _yaw(R @ exp_so3(-h * e))) / (2 * h) for e in np.eye(3)], -1)
    np.testing.assert_allclose(_yaw_jacobian(R), J, atol=1e-7)


def test_near_perfect_undelayed_fixes_track_the_truth_within_the_estimation_noise():
    loc = fixed_delay(0.0, noise_std=1e-3, yaw_noise_std=1e-3)
    t, dx, P, est, tr, obs = measured_run(n=6, duration=20.0, seed=1, loc=loc, eval_every=0.25)
    sd = np.sqrt(np.diagonal(P, axis1=2, axis2=3))
    late = slice(8, None)
    z = np.abs(dx[late, :, :9]) / sd[late, :, :9]
    assert (z < 3.0).mean() > 0.98 and z.max() < 5.0  # errors within the filter's own σ
    assert pos_rms(dx, 8) < 2e-3  # m
    assert np.sqrt((dx[late, :, 3:6] ** 2).sum(-1).mean()) < 0.02  # m/s
    assert np.sqrt((dx[late, :, 6:9] ** 2).sum(-1).mean()) < 5e-3  # rad
    rho_hat, nu_hat, R_hat, omega_hat = est[-1]
    np.testing.assert_allclose(rho_hat, np.repeat(tr.rho[-1:], 6, 0), atol=6e-3)
    nu = tr.R[-1].T @ tr.v[-1]
    np.testing.assert_allclose(nu_hat, np.repeat(nu[None], 6, 0), atol=0.05)
    np.testing.assert_allclose(omega_hat, tr.gyro_last - obs.b_g, atol=1e-15)  # the bias-corrected gyro
    np.testing.assert_allclose(omega_hat, np.repeat(tr.omega[-1:], 6, 0), atol=0.02)


def test_nees_inside_the_95_percent_band_under_the_thesis_delays():
    """30 agents = 30 independent runs, 60 s, the A.3 delay chain (0.2 … 0.43 s): at each evaluation time
    the average NEES over the runs lies in the two-sided 95 % χ² band [χ²_{Nd}(0.025), χ²_{Nd}(0.975)]/N."""
    t, dx, P, *_ = measured_run(n=30, duration=60.0, seed=0, loc=LocalizationConfig(), eval_every=1.0)
    late = slice(10, None)
    N = dx.shape[1]
    for sl in (slice(0, 15), slice(0, 6), slice(6, 9)):
        d = sl.stop - sl.start
        anees = nees(dx[late, :, sl], P[late, :, sl, sl]).mean(axis=1)
        lo, hi = chi2.ppf([0.025, 0.975], N * d) / N
        print(
            f"NEES dims {d}: mean {anees.mean():.2f}, inside band {np.mean((anees > lo) & (anees < hi)):.2f}"
        )
        assert lo < anees.mean() < hi
        assert np.mean((anees > lo) & (anees < hi)) >= 0.8


def test_nees_negative_control_an_overconfident_filter_fails_the_band():
    """The same run with a filter that believes the fixes 5× better than they are: far outside."""
    t, dx, P, *_ = measured_run(n=30, duration=20.0, seed=0, eval_every=1.0, position_std=0.002)
    anees = nees(dx[5:, :, :6], P[5:, :, :6, :6]).mean(axis=1)
    assert anees.mean() > chi2.ppf(0.975, 30 * 6) / 30 * 2


@pytest.fixture(scope="module")
def delay_runs():
    """Position RMS (m) with and without compensation at constant delays 0 … 0.43 s (seed shared)."""
    out = {}
    for comp in (True, False):
        for d in (0.0, 0.1, 0.2, 0.43):
            # without compensation the fixes are inconsistent with the state; the gate would refuse them
            kw = {} if comp else {"gate_prob": 1.0}
            _, dx, *_ = measured_run(
                n=8, duration=25.0, seed=3, loc=fixed_delay(d), compensate_delay=comp, **kw
            )
            out[comp, d] = pos_rms(dx, 10)
    print({f"{'comp' if c else 'raw'} {d}": round(100 * e, 2) for (c, d), e in out.items()}, "cm")
    return out


def test_compensated_error_is_bounded_and_nearly_independent_of_the_delay(delay_runs):
    e0, e43 = delay_runs[True, 0.0], delay_runs[True, 0.43]
    assert e0 < 0.02 and e43 < 0.03  # m
    assert e43 < 2.0 * e0  # only the IMU dead reckoning over the delay is added


def test_without_compensation_the_error_grows_with_the_delay(delay_runs):
    raw = [delay_runs[False, d] for d in (0.0, 0.1, 0.2, 0.43)]
    assert np.all(np.diff(raw) > 0)
    assert raw[-1] > 10 * delay_runs[True, 0.43]  # speed ~1 m/s × 0.43 s
    assert raw[0] == pytest.approx(delay_runs[True, 0.0], rel=1e-9)  # no delay: the switch changes nothing


def _three_on_the_truth():
    """1.5 s of seeded IMU samples (times, gyro, accel) of three agents flying the truth trajectory."""
    n = 3
    imu = Imu(ImuConfig(), n, np.random.default_rng(5))
    ts = imu.sample_times(0.0, 1.5)
    rho, v, acc, R, om, psi = truth(ts)
    g, a = imu.sample_series(
        ts, np.repeat(specific_force(R, acc)[:, None], n, 1), np.repeat(om[:, None], n, 1)
    )
    return ts, g, a


def test_a_late_fix_gives_the_same_estimate_as_the_same_fix_on_time():
    """Roll back and re-propagate: applying a detection 0.43 s after its capture equals applying it at the
    first sample after the capture (to round-off); without compensation it does not."""
    n = 3
    ts, g, a = _three_on_the_truth()
    tc = 0.5 + 0.3 / 400
    r_c, *_, psi_c = truth([tc])
    det = Detections(np.full(n, tc), np.full(n, tc + 0.43), np.repeat(r_c, n, 0) + 0.01, np.full(n, psi_c[0]),
                     np.arange(n), np.arange(n))  # fmt: skip
    obs = {k: Observer(n, ObserverConfig(buffer_s=0.6, compensate_delay=k != "raw"), initial(n))
           for k in ("on-time", "late", "raw")}  # fmt: skip
    for k, t in enumerate(ts):
        for o in obs.values():
            o.propagate_imu(t, g[k], a[k])
        if ts[k - 1] < tc <= t:
            obs["on-time"].correct(det)
        if ts[k - 1] < tc + 0.43 <= t:
            obs["late"].correct(det)
            obs["raw"].correct(det)
    x_on, x_late, x_raw = (np.concatenate([e.reshape(n, -1) for e in o.estimate()], 1) for o in obs.values())
    np.testing.assert_allclose(x_late, x_on, rtol=0, atol=1e-9)
    np.testing.assert_allclose(obs["late"].covariance(), obs["on-time"].covariance(), rtol=0, atol=1e-12)
    assert np.abs(x_raw - x_on).max() > 1e-3
    assert obs["late"].applied == n and obs["late"].stale == 0


@pytest.mark.parametrize("second", ["outlier first", "outlier last", "both good"])
def test_an_agent_named_twice_in_a_late_frame_gets_both_rows_as_on_time(second):
    """A frame that names agent 0 twice (a wrong ID, or two blobs read as one marker), applied 0.43 s
    late, gives the estimate of the same frame applied on time, its rows one after the other: an
    outlier (rejected by the gate) in either order leaves exactly the estimate of the good rows
    alone, and a second good row is used too. (Before: each row rolled back to the uncorrected
    buffered state, so the second row's pass threw the first one's correction away.)"""
    n = 3
    ts, g, a = _three_on_the_truth()
    tc = float(ts[np.searchsorted(ts, 0.5)])  # a sample time: on time, the rows correct the current
    r_c, *_, psi_c = truth([tc])  # state one after the other (no roll-back): the reference
    good = np.repeat(r_c, n, 0) + 0.01
    extra = r_c[0] + (0.012 if second == "both good" else 1.5)  # 1.5 m off: outside the gate

    def frame(rows):
        pos = np.array([p for p, _ in rows])
        return Detections(np.full(len(rows), tc), np.full(len(rows), tc + 0.43), pos, np.full(len(rows), psi_c[0]),
                          [i for _, i in rows], [i for _, i in rows])  # fmt: skip

    rows = [(good[i], i) for i in range(n)]
    rows = [(extra, 0), *rows] if second == "outlier first" else [*rows, (extra, 0)]
    two, alone = frame(rows), frame([(good[i], i) for i in range(n)])
    runs = {"on-time": two, "late": two, "late-alone": alone}
    obs = {k: Observer(n, ObserverConfig(buffer_s=0.6), initial(n)) for k in runs}
    for k, t in enumerate(ts):
        for o in obs.values():
            o.propagate_imu(t, g[k], a[k])
        if t == tc:
            obs["on-time"].correct(two)
        if ts[k - 1] < tc + 0.43 <= t:
            obs["late"].correct(two)
            obs["late-alone"].correct(alone)
    x = {k: np.concatenate([e.reshape(n, -1) for e in o.estimate()], 1) for k, o in obs.items()}
    np.testing.assert_allclose(x["late"], x["on-time"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(obs["late"].covariance(), obs["on-time"].covariance(), rtol=0, atol=1e-12)
    if second == "both good":
        assert obs["late"].applied == n + 1 and obs["late"].rejected == 0
        assert np.abs(x["late"][0] - x["late-alone"][0]).max() > 1e-4  # the second row was used
    else:
        assert obs["late"].applied == n and obs["late"].rejected == 1
        np.testing.assert_array_equal(x["late"], x["late-alone"])  # a rejected row changes nothing
        np.testing.assert_array_equal(obs["late"].covariance(), obs["late-alone"].covariance())


def test_stale_fixes_and_wrong_ids_are_refused_and_counted():
    n = 2
    rho = np.array([[0.0, 0.0, -1.0]])
    at_rest = SimpleNamespace(rho=np.repeat(rho, n, 0), nu=np.zeros((n, 3)), R=np.tile(np.eye(3), (n, 1, 1)))
    o = Observer(n, ObserverConfig(buffer_s=0.2), at_rest)
    for t in np.arange(400) / 400:  # hovering: the accelerometer reads −g e3
        o.propagate_imu(t, np.zeros((n, 3)), np.tile([0.0, 0.0, -9.81], (n, 1)))
    old = Detections([0.1, 0.1], [0.99, 0.99], np.repeat(rho, 2, 0), [np.nan, np.nan], [0, 1], [0, 1])
    assert o.correct(old) == 0 and o.stale == 2  # captured before the buffer
    # agent 1's row carries agent 0's ID and lies 2 m from agent 0: outside the gate
    far = Detections([0.9, 0.9], [0.99, 0.99], np.repeat(rho, 2, 0) + [[0, 0, 0], [2.0, 0, 0]],
                     [np.nan, np.nan], [0, 0], [0, 1])  # fmt: skip
    assert o.correct(far) == 1 and o.rejected == 1
    unknown = Detections([0.9], [0.99], rho, [np.nan], [-1], [0])
    assert o.correct(unknown) == 0  # no ID: not used


def test_estimate_between_samples_and_from_the_buffer():
    n = 1
    o = Observer(n, ObserverConfig(), initial(n))
    f = np.array([[0.0, 0.0, -9.81]])
    for t in np.arange(40) / 400:
        o.propagate_imu(t, [[0.0, 0.0, 0.5]], f + [[1.0, 0.0, 0.0]])
    rho_now, *_ = o.estimate()
    rho_ahead, _, R_ahead, _ = o.estimate(o.t + 0.01)
    _, nu_now, R_now, _ = o.estimate()
    # extrapolation with the held sample: ρ + v Δ + ½ a_I Δ², R exp(S(ω Δ))
    a_I = R_now[0] @ np.array([1.0, 0.0, -9.81]) + [0.0, 0.0, 9.81]
    expect = rho_now[0] + (R_now[0] @ nu_now[0]) * 0.01 + 0.5 * a_I * 0.01**2
    np.testing.assert_allclose(rho_ahead[0], expect, atol=1e-12)
    np.testing.assert_allclose(R_ahead[0], R_now[0] @ exp_so3([0.0, 0.0, 0.005]), atol=1e-14)
    past, *_ = o.estimate(0.05)
    assert np.all(np.isfinite(past))
    with pytest.raises(ValueError, match="older than the buffer"):
        Observer(n, ObserverConfig(buffer_s=0.01), initial(n)).estimate(-1.0)
    with pytest.raises(ValueError, match="older than the last"):
        o.propagate_imu(0.0, np.zeros((1, 3)), f)


def test_check_buffer():
    check_buffer(ObserverConfig(), LocalizationConfig())
    with pytest.raises(ParameterError, match=r"observer\.buffer_s: .*0\.43.*got 0\.3"):
        check_buffer(ObserverConfig(buffer_s=0.3), LocalizationConfig())
    check_buffer(ObserverConfig(buffer_s=0.3, compensate_delay=False), LocalizationConfig())
    assert ObserverConfig.matching(ImuConfig(), LocalizationConfig()).buffer_s == pytest.approx(0.53)


@pytest.mark.parametrize(
    ("kwargs", "field", "value"),
    [
        ({"position_std": 0.0}, "position_std", "0.0"),
        ({"position_std": -0.01}, "position_std", "-0.01"),
        ({"position_std": (0.01, math.nan, 0.01)}, "position_std[1]", "nan"),
        ({"yaw_std": math.inf}, "yaw_std", "inf"),
        ({"g": 0.0}, "g", "0.0"),
        ({"buffer_s": -1.0}, "buffer_s", "-1.0"),
        ({"gate_prob": 0.0}, "gate_prob", "0.0"),
        ({"gate_prob": 1.2}, "gate_prob", "1.2"),
        ({"init_att_std": math.nan}, "init_att_std", "nan"),
        ({"compensate_delay": "yes"}, "compensate_delay", "'yes'"),
        ({"imu": 400.0}, "imu", "float"),
    ],
)
def test_bad_observer_config(kwargs, field, value):
    with pytest.raises(ParameterError) as e:
        ObserverConfig(**kwargs)
    msg = str(e.value)
    assert f"observer.{field}:" in msg and value in msg and "\n" not in msg, msg


def test_bad_initial_state():
    init = initial(2)
    init.rho = init.rho.copy()
    init.rho[1, 0] = math.nan
    with pytest.raises(ParameterError, match=r"observer\.initial\.rho: must be finite"):
        Observer(2, ObserverConfig(), init)
    with pytest.raises(ParameterError, match=r"observer\.n: .*got 0"):
        Observer(0, ObserverConfig(), init)


def test_compiled_step_equals_the_documented_equations():
    """The kernel's sparse F P Fᵀ + Q and nominal step against a dense numpy build of the module's equations."""
    from fleetform.estimation._eskf import NXO, propagate
    from fleetform.geometry.rotations import hat

    rng = np.random.default_rng(4)
    m, dt, g = 5, 0.01, 9.81
    R = Rotation.random(m, random_state=2).as_matrix()
    x = np.zeros((m, NXO))
    x[:, 0:6] = rng.normal(size=(m, 6))
    x[:, 6:15] = R.reshape(m, 9)
    x[:, 15:21] = 0.1 * rng.normal(size=(m, 6))
    A = rng.normal(size=(m, 15, 15))
    P = A @ np.swapaxes(A, 1, 2)
    u = rng.normal(size=(m, 6)) + [0, 0, 0, 0, 0, -9.81]
    q = (1e-4, 2e-4, 3e-5, 4e-5)
    x1, P1 = x.copy(), P.copy()
    propagate(x1, P1, u, dt, g, *q, True)
    for i in range(m):
        w, a = u[i, :3] - x[i, 15:18], u[i, 3:] - x[i, 18:21]
        aI = R[i] @ a + [0, 0, g]
        np.testing.assert_allclose(x1[i, 0:3], x[i, 0:3] + x[i, 3:6] * dt + 0.5 * aI * dt**2, atol=1e-13)
        np.testing.assert_allclose(x1[i, 3:6], x[i, 3:6] + aI * dt, atol=1e-13)
        np.testing.assert_allclose(x1[i, 6:15].reshape(3, 3), R[i] @ exp_so3(w * dt), atol=1e-13)
        F = np.eye(15)
        F[0:3, 3:6] = dt * np.eye(3)
        F[0:3, 6:9] = -0.5 * dt**2 * R[i] @ hat(a)
        F[0:3, 12:15] = -0.5 * dt**2 * R[i]
        F[3:6, 6:9] = -dt * R[i] @ hat(a)
        F[3:6, 12:15] = -dt * R[i]
        F[6:9, 6:9] = exp_so3(-w * dt)
        F[6:9, 9:12] = -dt * np.eye(3)
        Q = np.diag(np.repeat([0.0, *q], 3))
        np.testing.assert_allclose(P1[i], F @ P[i] @ F.T + Q, rtol=1e-12, atol=1e-12)
