"""Identification: the thesis's nearest-previous-position rule (A.1.1) and the robust tracker; the
crossing study measured (swaps of each rule), the tracker's model and gate, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

from fleetform.errors import ParameterError
from fleetform.sensing.identify import (
    NearestRule,
    Tracker,
    TrackerConfig,
    crossing_pair,
    crossing_study,
    cv_transition,
    nearest_previous,
)
from fleetform.sensing.localization import Detections, LocalizationConfig


def frame(t, pos, truth=None, ids=None):
    pos = np.atleast_2d(np.asarray(pos, dtype=float))
    m = len(pos)
    truth = np.arange(m) if truth is None else np.asarray(truth)
    return Detections(np.full(m, t), np.full(m, t + 0.3), pos, np.full(m, np.nan),
                      truth if ids is None else ids, truth)  # fmt: skip


def test_fig_a2_right_decision_when_steps_are_short_and_swap_when_agents_pass():
    prev = np.array([[0.0, 0.0, -1.0], [2.0, 0.0, -1.0]])
    # both moved 0.4 m, still far apart: right IDs (the black vectors of Fig. A.2)
    np.testing.assert_array_equal(nearest_previous(prev, prev + [[0.4, 0.0, 0.0], [-0.4, 0.1, 0.0]]), [0, 1])
    # they passed each other within one frame: each takes the other's ID (red vectors)
    np.testing.assert_array_equal(nearest_previous(prev, prev + [[1.6, 0.1, 0.0], [-1.6, -0.1, 0.0]]), [1, 0])


def test_nearest_rule_keeps_complete_marker_ids_only_when_asked():
    prev = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    f = frame(0.2, [[0.9, 0.0, 0.0], [0.1, 0.0, 0.0]], truth=[0, 1], ids=[0, -1])
    np.testing.assert_array_equal(NearestRule(prev).assign(f).id, [1, 0])
    np.testing.assert_array_equal(NearestRule(prev, trust_marker_ids=True).assign(f).id, [0, 0])


def test_cv_discretisation_is_exact_over_split_intervals():
    """Q(a + b) = F(b) Q(a) F(b)ᵀ + Q(b) and F(a + b) = F(b) F(a): the exact white-noise-acceleration
    discretisation (a wrong Q or F fails)."""
    (Fa, Fb, Fab), (Qa, Qb, Qab) = cv_transition(np.array([0.13, 0.29, 0.42]))
    np.testing.assert_allclose(Fb @ Fa, Fab, atol=1e-15)
    np.testing.assert_allclose(Fb @ Qa @ Fb.T + Qb, Qab, atol=1e-15)


def cv_target(rng, n_frames=400, dt=0.2, sigma=0.01, q=0.5):
    """A target driven by white acceleration noise of PSD q, sampled exactly, with measurement noise."""
    x = np.array([0.0, 0.0, -1.0, 1.0, 0.5, 0.0])
    F, Q = cv_transition(np.array([dt]))
    L = np.linalg.cholesky(q * Q[0])
    xs = []
    for _ in range(n_frames):
        x = F[0] @ x + L @ rng.standard_normal(6)
        xs.append(x.copy())
    xs = np.array(xs)
    return xs, xs[:, :3] + sigma * rng.standard_normal((n_frames, 3))


def test_tracker_innovations_are_chi_square_on_its_own_model():
    rng = np.random.default_rng(0)
    xs, z = cv_target(rng, n_frames=1500)
    cfg = TrackerConfig(accel_psd=0.5, noise_std=0.01, gate_prob=0.99999)
    tr = Tracker(cfg, xs[:1, :3], t0=0.0, initial_velocities=xs[:1, 3:])
    nis = []
    for k in range(1, len(z)):
        p, Ppp = tr.predict(0.2 * k)
        y = z[k] - p[0]
        nis.append(y @ np.linalg.solve(Ppp[0] + 1e-4 * np.eye(3), y))
        assert tr.assign(frame(0.2 * k, z[k])).id[0] == 0
    nis = np.array(nis[50:])
    lo, hi = chi2.ppf([0.0005, 0.9995], 3 * nis.size) / nis.size
    assert lo < nis.mean() < hi, nis.mean()


def test_tracks_coast_through_misses_with_growing_covariance_and_keep_their_id():
    cfg = TrackerConfig()
    p0 = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, -1.0]])
    v = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    tr = Tracker(cfg, p0, initial_velocities=v)
    for k in range(1, 6):
        tr.assign(frame(0.2 * k, p0 + v * 0.2 * k))
    traces = [np.trace(tr.predict(1.0 + dt)[1][0]) for dt in (0.2, 0.4, 0.6, 0.8)]
    assert np.all(np.diff(traces) > 0)
    np.testing.assert_allclose(tr.time_since_update(1.8), [0.8, 0.8])
    assert not tr.lost(1.8).any() and tr.lost(2.1).all()
    # agent 0 unseen for 0.8 s, agent 1 seen: agent 0 comes back with its own ID
    for k in range(6, 10):
        tr.assign(frame(0.2 * k, (p0 + v * 0.2 * k)[1:], truth=[1]))
    np.testing.assert_allclose(tr.time_since_update(1.8), [0.8, 0.0], atol=1e-12)
    back = tr.assign(frame(2.0, (p0 + v * 2.0)[::-1], truth=[1, 0]))
    np.testing.assert_array_equal(back.id, [1, 0])


def test_gate_rejects_an_outlier_and_lost_tracks_come_back_by_marker():
    tr = Tracker(TrackerConfig(lost_after_s=0.5), [[0.0, 0.0, 0.0]])
    out = tr.assign(frame(0.2, [[3.0, 0.0, 0.0]], truth=[0], ids=[-1]))
    assert out.id[0] == -1 and np.allclose(tr.x[0, :3], 0.0)  # outside the gate: not used
    assert tr.lost(0.6)[0]
    # still far away, without a marker: stays lost; with its marker ID: taken up again
    assert tr.assign(frame(0.6, [[3.0, 0.0, 0.0]], ids=[-1])).id[0] == -1
    assert tr.assign(frame(0.8, [[3.0, 0.0, 0.0]], ids=[0])).id[0] == 0
    assert not tr.lost(0.8)[0] and np.allclose(tr.x[0, :3], [3.0, 0.0, 0.0])


def test_tracker_does_not_depend_on_the_order_of_rows():
    t, rho = crossing_pair(speed=2.0, miss_distance=0.3, duration=2.0)
    a = Tracker(TrackerConfig(), rho[0])
    b = Tracker(TrackerConfig(), rho[0])
    for k in range(40, t.size, 40):
        f = frame(t[k], rho[k])
        ia = a.assign(f).id
        ib = b.assign(f[::-1]).id
        np.testing.assert_array_equal(ia, ib[::-1])
    np.testing.assert_allclose(a.x, b.x, atol=1e-12)


def test_crossing_at_speed_robust_swaps_less_than_the_nearest_rule():
    """Measured: two agents 0.3 m apart passing head-on at 2 m/s each (0.8 m closing per 5 Hz frame)."""
    t, rho = crossing_pair(speed=2.0, miss_distance=0.3, duration=2.0)
    st = crossing_study(t, rho, runs=200, seed=1)
    print(st.summary())
    assert st.swaps_nearest.sum() >= 40  # the nearest rule fails often here ...
    assert st.swaps_robust.sum() < st.swaps_nearest.sum() / 10  # ... the tracker rarely
    assert st.ends_swapped_robust.sum() < st.ends_swapped_nearest.sum()


def test_the_thesis_rule_uses_distance_only_for_incomplete_markers():
    """A.1.1: the nearest previous position decides only "when not all LEDs are located". With every
    marker complete the thesis rule never swaps where the nearest rule (every row by distance) swaps
    in many runs; with 30 % incomplete markers it swaps on those rows, but the next complete marker
    gives the ID back: few rows are wrong, and a run ends swapped only if its last frames are incomplete."""
    t, rho = crossing_pair(speed=2.0, miss_distance=0.3, duration=2.0)
    full = crossing_study(t, rho, runs=60, seed=3)  # miss_prob 0: every marker complete
    assert full.swaps_nearest.sum() >= 10 and full.swaps_thesis.sum() == 0 and full.wrong_thesis.max() == 0.0
    part = crossing_study(t, rho, runs=60, seed=3, camera=LocalizationConfig(yaw=False, miss_prob=0.3))
    assert part.swaps_thesis.sum() > 0 and part.wrong_thesis.mean() < part.wrong_nearest.mean() / 5
    assert part.ends_swapped_thesis.sum() <= part.ends_swapped_nearest.sum() / 10


def test_crossing_far_apart_no_swaps_for_either_rule():
    """The thesis's premise holds (agents 3 m apart, 0.4 m per frame): neither rule swaps."""
    t, rho = crossing_pair(speed=2.0, miss_distance=3.0, duration=2.0)
    st = crossing_study(t, rho, runs=200, seed=2, camera=LocalizationConfig(yaw=False, drop_prob=0.1))
    assert st.swaps_nearest.sum() == 0 and st.swaps_robust.sum() == 0 and st.swaps_thesis.sum() == 0
    assert st.wrong_nearest.max() == 0.0 and st.wrong_robust.max() == 0.0


def test_study_is_reproducible():
    t, rho = crossing_pair(duration=2.0)
    a = crossing_study(t, rho, runs=20, seed=5)
    b = crossing_study(t, rho, runs=20, seed=5)
    np.testing.assert_array_equal(a.swaps_nearest, b.swaps_nearest)
    np.testing.assert_array_equal(a.wrong_robust, b.wrong_robust)


@pytest.mark.parametrize(
    ("kwargs", "field", "value"),
    [
        ({"accel_psd": 0.0}, "accel_psd", "0.0"),
        ({"noise_std": -0.01}, "noise_std", "-0.01"),
        ({"noise_std": math.nan}, "noise_std", "nan"),
        ({"gate_prob": 1.0}, "gate_prob", "1.0"),
        ({"gate_prob": 1.5}, "gate_prob", "1.5"),
        ({"lost_after_s": -1.0}, "lost_after_s", "-1.0"),
        ({"init_vel_std": math.inf}, "init_vel_std", "inf"),
    ],
)
def test_bad_tracker_config(kwargs, field, value):
    with pytest.raises(ParameterError) as e:
        TrackerConfig(**kwargs)
    msg = str(e.value)
    assert f"tracker.{field}:" in msg and value in msg and "\n" not in msg, msg


def test_bad_study_input():
    t, rho = crossing_pair()
    with pytest.raises(ParameterError, match="crossing.rho"):
        crossing_study(t, rho[:, :1], runs=2)
    with pytest.raises(ParameterError, match="crossing.runs"):
        crossing_study(t, rho, runs=0)
    with pytest.raises(ParameterError, match="crossing.speed: must be > 0, got -1.0"):
        crossing_pair(speed=-1.0)
