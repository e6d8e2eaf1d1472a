"""Which agent is which: the thesis's rule (A.1.1, Fig. A.2), the nearest-previous-position rule for
every detection, and a robust multi-target tracker, plus the crossing study that compares them.

Thesis rule (A.1.1): "when not all LEDs are located the new locations of the quadrotor UAVs are provided
with the same ID numbers as the closest quadrotor in the previous time step". A complete marker keeps
the ID the camera read; an incomplete one (no ID) takes the ID of the nearest previous position
(``NearestRule(..., trust_marker_ids=True)``, ``identify = "thesis"``). The nearest rule
(``trust_marker_ids=False``, ``identify = "nearest"``, the reading of the issue that specified the
study) gives every detection the ID of the nearest previous position, read IDs or not. In both,
nothing stops two detections from taking the same ID, and when two agents pass closer than the
distance they fly between frames the distance-given IDs swap (the red vectors of Fig. A.2). The thesis
argues that at 5 Hz and 5 m/s one step is under 1 m, less than the spacing of the agents; the study
below measures what happens when that assumption fails. Under the thesis rule a complete marker read
later gives the right ID back (unless the camera misreads it: ``wrong_id_prob``).

Robust tracker: per track (one per agent, track index = agent ID) a constant-velocity Kalman filter,
state x = (p, v) ∈ R⁶ in NED, white-noise acceleration of PSD q (m²/s³):

    F(Δ) = [[I, Δ I], [0, I]],   Q(Δ) = q [[Δ³/3 I, Δ²/2 I], [Δ²/2 I, Δ I]],   z = p + n, n ~ N(0, σ² I).

For a frame captured at t_c every track is predicted to t_c (Δ = t_c − its last update: a track kept
through misses has a covariance that grows with Δ³), the cost of detection j for track i is the negative
log-likelihood ``d²_ij + ln det S_i`` with the Mahalanobis distance ``d²_ij = y_ijᵀ S_i⁻¹ y_ij``, ``y_ij =
z_j − p̂_i``, ``S_i = P_pp,i + σ² I``; all detections are assigned at once by
``scipy.optimize.linear_sum_assignment`` and a pair is kept only inside the chi-square gate ``d² ≤
χ²_3(gate_prob)``. Kept pairs update their tracks; the other tracks coast; detections outside every gate
get ID −1. A track not updated for ``lost_after_s`` is *lost*; a lost track is taken up again by an
unassigned detection whose marker carries its ID. Frames older than a track's last update are ignored for
that track. The tracker works on positions only (marker IDs may be wrong, A.1.1); the rows' capture stamps
give the Δ of the prediction, so jittered frame ages and dropped frames are handled.

Interface (final)
-----------------
``nearest_previous(previous (n, 3), positions (m, 3)) -> (m,)`` the nearest previous position's ID for
each detection of one frame.

``NearestRule(initial_positions (n, 3), trust_marker_ids=False)`` — ``assign(detections) -> Detections``
(ids replaced, frames processed in capture order), ``.previous`` (n, 3); ``trust_marker_ids=True``: the
thesis rule (read IDs kept), else the nearest rule.

``TrackerConfig(accel_psd=4.0, noise_std=0.01, gate_prob=0.999, init_pos_std=0.05, init_vel_std=1.0,
lost_after_s=1.0)`` — frozen, validated (``ParameterError`` naming ``tracker.<field>``).

``Tracker(config, initial_positions (n, 3), t0=0.0, initial_velocities=None)`` — ``assign(detections) ->
Detections`` (ids replaced; −1: outside every gate), ``predict(t) -> (p (n, 3), P_pp (n, 3, 3))``,
``time_since_update(t) -> (n,)`` s, ``lost(t) -> (n,) bool``, ``.x`` (n, 6), ``.P`` (n, 6, 6), ``.t_last``.

``crossing_pair(speed=2.0, miss_distance=0.3, duration=4.0, dt=0.005, altitude=-1.0) -> (t (k,), rho (k, 2,
3))`` two agents flying head-on past each other; ``crossing_study(t, rho, runs=200, seed=0, camera=None,
tracker=None) -> CrossingStudy`` (per run and rule — nearest, thesis, robust — swap events, mislabelled
rows, runs ending swapped).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..errors import ParameterError
from ._checks import nonnegative, positive, probability
from .localization import Camera, Detections, LocalizationConfig, frames_of

__all__ = [
    "CrossingStudy",
    "NearestRule",
    "Tracker",
    "TrackerConfig",
    "crossing_pair",
    "score_labels",
    "crossing_study",
    "nearest_previous",
]

_F = "tracker"
_GATED = 1e12  # cost of a pair outside the gate (never kept)


def _positions(name: str, a, n: int | None = None) -> np.ndarray:
    a = np.array(a, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3 or (n is not None and a.shape[0] != n) or not np.all(np.isfinite(a)):
        raise ParameterError(f"{name}: must be finite positions of shape (n, 3), got shape {a.shape}")
    return a


# --------------------------------------------------------------------------------------------------
# thesis rule (A.1.1)
# --------------------------------------------------------------------------------------------------
def nearest_previous(previous, positions) -> np.ndarray:
    """Fig. A.2: the ID of the nearest previous position for each detection (m,).

    previous (n, 3), positions (m, 3), m NED. Each detection is decided on its own."""
    d2 = ((np.asarray(positions)[:, None, :] - np.asarray(previous)[None, :, :]) ** 2).sum(axis=-1)
    return np.argmin(d2, axis=1) if d2.size else np.zeros(len(positions), dtype=int)


class NearestRule:
    """The nearest-previous-position rule with its memory of the previous positions (n, 3).

    trust_marker_ids: keep the ID the camera read when the marker was complete (id ≥ 0), as the thesis
    does (A.1.1: the distance is only for incomplete markers); off (default: the nearest rule), every
    detection goes by distance."""

    def __init__(self, initial_positions, trust_marker_ids: bool = False):
        self.previous = _positions("initial_positions", initial_positions)
        self.trust_marker_ids = bool(trust_marker_ids)

    def assign(self, detections: Detections) -> Detections:
        ids = np.full(len(detections), -1, dtype=np.int64)
        n = self.previous.shape[0]
        for frame in frames_of(detections):
            rows = np.flatnonzero(detections.t_capture == frame.t_capture[0])
            a = nearest_previous(self.previous, frame.position)
            if self.trust_marker_ids:
                a = np.where((frame.id >= 0) & (frame.id < n), frame.id, a)
            ids[rows] = a
            # each ID's new previous position: its detection closest to the old one
            d = np.linalg.norm(frame.position - self.previous[a], axis=1)
            for k in np.argsort(-d):  # closest last, so it wins
                self.previous[a[k]] = frame.position[k]
        return detections.with_ids(ids)


# --------------------------------------------------------------------------------------------------
# robust tracker
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TrackerConfig:
    """accel_psd: q, PSD of the white-noise acceleration (m²/s³); noise_std: σ of a detection (m);
    gate_prob: probability mass of the χ²₃ gate; init_pos_std (m), init_vel_std (m/s): prior spread;
    lost_after_s: time without update after which a track counts as lost (s)."""

    accel_psd: float = 4.0
    noise_std: float = 0.01
    gate_prob: float = 0.999
    init_pos_std: float = 0.05
    init_vel_std: float = 1.0
    lost_after_s: float = 1.0

    def __post_init__(self):
        for name in ("accel_psd", "noise_std", "init_pos_std", "init_vel_std", "lost_after_s"):
            object.__setattr__(self, name, positive(f"{_F}.{name}", getattr(self, name)))
        g = probability(f"{_F}.gate_prob", self.gate_prob)
        if not 0.0 < g < 1.0:
            raise ParameterError(f"{_F}.gate_prob: must be in (0, 1), got {g!r}")
        object.__setattr__(self, "gate_prob", g)

    @property
    def gate(self) -> float:
        """χ²₃ quantile of gate_prob: the largest squared Mahalanobis distance kept."""
        from scipy.stats import chi2  # on use: scipy.stats takes seconds to import (issue 11)

        return float(chi2.ppf(self.gate_prob, 3))


def cv_transition(dt) -> tuple[np.ndarray, np.ndarray]:
    """F(Δ) (k, 6, 6) and Q(Δ)/q (k, 6, 6) of the constant-velocity model for Δ (k,) s."""
    dt = np.asarray(dt, dtype=float)
    I3 = np.eye(3)
    k = dt.shape[0]
    F = np.tile(np.eye(6), (k, 1, 1))
    F[:, :3, 3:] = dt[:, None, None] * I3
    Q = np.empty((k, 6, 6))
    Q[:, :3, :3] = (dt**3 / 3.0)[:, None, None] * I3
    Q[:, :3, 3:] = Q[:, 3:, :3] = (dt**2 / 2.0)[:, None, None] * I3
    Q[:, 3:, 3:] = dt[:, None, None] * I3
    return F, Q


class Tracker:
    """Constant-velocity tracks of n agents (track i = agent ID i), see the module docstring."""

    def __init__(self, config: TrackerConfig, initial_positions, t0: float = 0.0, initial_velocities=None):
        self.config = config
        p0 = _positions("initial_positions", initial_positions)
        n = p0.shape[0]
        v0 = (
            np.zeros((n, 3))
            if initial_velocities is None
            else _positions("initial_velocities", initial_velocities, n)
        )
        self.x = np.concatenate([p0, v0], axis=1)
        self.P = np.tile(np.diag([config.init_pos_std**2] * 3 + [config.init_vel_std**2] * 3), (n, 1, 1))
        self.t_last = np.full(n, float(t0))
        self._gate = config.gate

    @property
    def n(self) -> int:
        return self.x.shape[0]

    def _predicted(self, t: float):
        dt = np.maximum(t - self.t_last, 0.0)
        F, Qn = cv_transition(dt)
        x = np.einsum("nij,nj->ni", F, self.x)
        P = F @ self.P @ np.swapaxes(F, 1, 2) + self.config.accel_psd * Qn
        return x, P

    def predict(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Predicted positions (n, 3) m and their covariances (n, 3, 3) m² at t (s); the tracks are unchanged."""
        x, P = self._predicted(t)
        return x[:, :3], P[:, :3, :3]

    def time_since_update(self, t: float) -> np.ndarray:
        """Seconds since each track's last update (n,)."""
        return t - self.t_last

    def lost(self, t: float) -> np.ndarray:
        """Tracks not updated for longer than ``lost_after_s`` (n,) bool."""
        return self.time_since_update(t) > self.config.lost_after_s

    def _frame(self, frame: Detections) -> np.ndarray:
        t = float(frame.t_capture[0])
        x, P = self._predicted(t)
        r2 = self.config.noise_std**2
        S = P[:, :3, :3] + r2 * np.eye(3)
        Sinv = np.linalg.inv(S)
        y = frame.position[None, :, :] - x[:, None, :3]  # (n, m, 3)
        d2 = np.einsum("nmi,nij,nmj->nm", y, Sinv, y)
        cost = d2 + np.linalg.slogdet(S)[1][:, None]
        usable = (t >= self.t_last) & ~self.lost(t)
        ok = (d2 <= self._gate) & usable[:, None]
        rows, cols = linear_sum_assignment(np.where(ok, cost, _GATED))
        keep = ok[rows, cols]
        rows, cols = rows[keep], cols[keep]
        ids = np.full(len(frame), -1, dtype=np.int64)
        ids[cols] = rows
        if rows.size:  # Kalman update of the assigned tracks, Joseph form
            K = P[rows][:, :, :3] @ Sinv[rows]  # (k, 6, 3)
            self.x[rows] = x[rows] + np.einsum("kij,kj->ki", K, y[rows, cols])
            IKH = np.tile(np.eye(6), (rows.size, 1, 1))
            IKH[:, :, :3] -= K
            self.P[rows] = IKH @ P[rows] @ np.swapaxes(IKH, 1, 2) + r2 * K @ np.swapaxes(K, 1, 2)
            self.t_last[rows] = t
        # a lost track is taken up again by a free detection that carries its marker ID
        lost = np.flatnonzero(self.lost(t) & (t >= self.t_last))
        for i in lost:
            free = np.flatnonzero((ids == -1) & (frame.id == i))
            if free.size:
                j = free[0]
                ids[j] = i
                self.x[i] = np.concatenate([frame.position[j], np.zeros(3)])
                c = self.config
                self.P[i] = np.diag([c.init_pos_std**2] * 3 + [c.init_vel_std**2] * 3)
                self.t_last[i] = t
        return ids

    def assign(self, detections: Detections) -> Detections:
        """The detections with the IDs of the tracks they were assigned to (−1: outside every gate);
        frames are processed in capture order and update the tracks."""
        ids = np.full(len(detections), -1, dtype=np.int64)
        for frame in frames_of(detections):
            rows = np.flatnonzero(detections.t_capture == frame.t_capture[0])
            ids[rows] = self._frame(frame)
        return detections.with_ids(ids)


# --------------------------------------------------------------------------------------------------
# the crossing study
# --------------------------------------------------------------------------------------------------
def crossing_pair(speed: float = 2.0, miss_distance: float = 0.3, duration: float = 4.0, dt: float = 0.005,
                  altitude: float = -1.0) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Two agents flying head-on along ±x at ``speed`` (m/s) each, ``miss_distance`` (m) apart in y, closest
    at mid-run, at height ``altitude`` (NED z, m). Returns t (k,) s and rho (k, 2, 3) m NED."""
    speed = positive("crossing.speed", speed)
    miss = nonnegative("crossing.miss_distance", miss_distance)
    duration = positive("crossing.duration", duration)
    t = np.arange(0.0, duration + 0.5 * dt, positive("crossing.dt", dt))
    s = speed * (t - 0.5 * duration)
    rho = np.empty((t.size, 2, 3))
    rho[:, 0] = np.stack([s, np.full_like(s, -0.5 * miss), np.full_like(s, altitude)], axis=1)
    rho[:, 1] = np.stack([-s, np.full_like(s, 0.5 * miss), np.full_like(s, altitude)], axis=1)
    return t, rho


@dataclass(frozen=True)
class CrossingStudy:
    """Per run (runs,) and rule: ``swaps_*`` the ID-swap events (an agent's rows switching from its own ID
    to another agent's), ``wrong_*`` the fraction of its rows labelled with another agent's ID, ``ends_swapped_*``
    whether the last frame's labels are wrong."""

    runs: int
    swaps_nearest: np.ndarray
    swaps_robust: np.ndarray
    wrong_nearest: np.ndarray
    wrong_robust: np.ndarray
    ends_swapped_nearest: np.ndarray
    ends_swapped_robust: np.ndarray
    swaps_thesis: np.ndarray
    wrong_thesis: np.ndarray
    ends_swapped_thesis: np.ndarray

    def summary(self) -> str:
        """One line per rule with the totals."""
        lines = []
        for rule in ("nearest", "thesis", "robust"):
            sw = getattr(self, f"swaps_{rule}")
            lines.append(
                f"{rule:8s} swaps {int(sw.sum()):5d} in {int((sw > 0).sum()):4d}/{self.runs} runs, "
                f"mislabelled rows {100 * float(getattr(self, f'wrong_{rule}').mean()):5.1f} %, "
                f"runs ending swapped {int(getattr(self, f'ends_swapped_{rule}').sum())}"
            )
        return "\n".join(lines)


def score_labels(frames: list[Detections], n: int) -> tuple[int, float, bool]:
    """(ID-swap events, fraction of rows labelled with another agent's ID, whether the last frame is
    wrong) of labelled frames (``id`` assigned by a rule, ``truth`` the agent really seen), in order."""
    label_ok = np.ones(n, dtype=bool)
    swaps, wrong, total = 0, 0, 0
    last_wrong = False
    for f in frames:
        assigned = f.id >= 0
        bad = assigned & (f.id != f.truth)
        swaps += int((bad & label_ok[f.truth]).sum())
        label_ok[f.truth[assigned]] = ~bad[assigned]
        wrong += int(bad.sum())
        total += len(f)
        if len(f):
            last_wrong = bool(bad.any())
    return swaps, wrong / max(total, 1), last_wrong


def crossing_study(t, rho, runs: int = 200, seed: int = 0, camera: LocalizationConfig | None = None,
                   tracker: TrackerConfig | None = None) -> CrossingStudy:  # fmt: skip
    """ID swaps of the nearest rule, the thesis rule and the robust tracker on the trajectories ``rho`` (k, n, 3) m NED
    sampled at ``t`` (k,) s (any kinematic trajectories, e.g. a scenario's references), over ``runs``
    seeded camera realisations (run r uses ``numpy.random.default_rng([seed, r])``).

    camera: default the thesis camera without yaw (5 Hz, A.3 delays, 1 cm); tracker: default
    TrackerConfig with the camera's noise. The rules start from the true positions at t[0] and see the
    same detections; the camera is sampled by linear interpolation of ``rho``."""
    t = np.asarray(t, dtype=float)
    rho = np.asarray(rho, dtype=float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise ParameterError(f"crossing.t: must be increasing times, got shape {t.shape}")
    if rho.shape[:1] != t.shape or rho.ndim != 3 or rho.shape[2] != 3 or rho.shape[1] < 2:
        raise ParameterError(f"crossing.rho: must have shape ({t.size}, n ≥ 2, 3), got {rho.shape}")
    if isinstance(runs, bool) or int(runs) != runs or runs < 1:
        raise ParameterError(f"crossing.runs: must be an integer ≥ 1, got {runs!r}")
    camera = camera or LocalizationConfig(yaw=False)
    tracker = tracker or TrackerConfig(noise_std=max(max(camera.noise_std), 1e-6))
    n = rho.shape[1]
    flat = rho.reshape(t.size, -1)
    out = {k: np.zeros(runs) for k in ("sn", "sr", "wn", "wr", "en", "er", "st", "wt", "et")}
    for r in range(int(runs)):
        cam = Camera(camera, n, np.random.default_rng([seed, r]))
        frames = []
        for tc in cam.capture_times(t[0], t[-1]):
            pos = np.array([np.interp(tc, t, flat[:, k]) for k in range(flat.shape[1])]).reshape(n, 3)
            frames.append(cam.observe(tc, pos, np.zeros(n)))
        near = NearestRule(rho[0])
        thesis = NearestRule(rho[0], trust_marker_ids=True)
        track = Tracker(tracker, rho[0], t0=t[0])
        s, w, e = score_labels([near.assign(f) for f in frames], n)
        out["sn"][r], out["wn"][r], out["en"][r] = s, w, e
        s, w, e = score_labels([thesis.assign(f) for f in frames], n)
        out["st"][r], out["wt"][r], out["et"][r] = s, w, e
        s, w, e = score_labels([track.assign(f) for f in frames], n)
        out["sr"][r], out["wr"][r], out["er"][r] = s, w, e
    return CrossingStudy(int(runs), out["sn"].astype(int), out["sr"].astype(int), out["wn"], out["wr"],
                         out["en"].astype(bool), out["er"].astype(bool), out["st"].astype(int), out["wt"],
                         out["et"].astype(bool))  # fmt: skip
