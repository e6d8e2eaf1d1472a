"""Per-run summaries of a sweep, reduced inside the batch from samples taken every ``every`` steps
(the full trajectories are never kept).

A run is one scenario (one or more agents). At every sample time t (every ``every`` integration
steps, and at the end) the measures of a run are

- ``tracking`` (m): max over its agents of ‖ρ_e‖ = ‖ρ_r − ρ‖ (4.90), the tracking error;
- ``attitude`` (rad): max over its agents of the angle of R_e (2.19), the attitude error;
- ``shape`` (m): RMS over its agents of the shape error (:mod:`fleetform.analysis.metrics`, zero for
  one agent);
- the thrust f (N) and the distances between its own agents (m).

The summaries (:data:`SUMMARIES`, chosen with ``keep``):

``converged``      no fault, and every measure named in ``epsilon`` stays ≤ its ε on every sample of
                   the last ``window`` seconds of the horizon, i.e. ``time_to_eps ≤ T − window``
``time_to_eps``    (s) the first sample time from which every measure in ``epsilon`` stays ≤ ε up to
                   the horizon T (NaN if it is above ε at T or the run faulted)
``peak_*_error``   the largest sample of ``tracking``, ``attitude`` or ``shape``
``final_*_error``  its last sample (at T, or the last one before a fault)
``rms_*_error``    the root mean square of its samples in the last ``window`` seconds (t ≥ T − window;
                   NaN if a fault came before the window): one sample of an oscillating error says
                   little, the RMS over the window does (docs/sweeps.md, ``sensing-map``)
``min_thrust``     (N) the smallest sampled f of its agents
``min_separation`` (m) the smallest sampled distance between two of its agents (inf for one agent)
``fault_code``     0, or the fault code of :mod:`fleetform.vehicles.layout` that stopped the run
``fault_time``     (s) the time of the fault (NaN without one)

Sampled extremes are those of the samples: with ``every = 1`` they are the extremes over every step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..geometry.rotations import angle_so3
from ..vehicles import layout as L

MEASURES = ("tracking", "attitude", "shape")
SUMMARIES = (
    "converged", "time_to_eps",
    "peak_tracking_error", "final_tracking_error", "peak_attitude_error", "final_attitude_error",
    "peak_shape_error", "final_shape_error", "rms_tracking_error", "rms_attitude_error", "rms_shape_error",
    "min_thrust", "min_separation", "fault_code", "fault_time",
)  # fmt: skip
UNITS = {
    "converged": "1", "time_to_eps": "s", "peak_tracking_error": "m", "final_tracking_error": "m",
    "peak_attitude_error": "rad", "final_attitude_error": "rad", "peak_shape_error": "m",
    "final_shape_error": "m", "rms_tracking_error": "m", "rms_attitude_error": "rad", "rms_shape_error": "m",
    "min_thrust": "N", "min_separation": "m", "fault_code": "1", "fault_time": "s",
}  # fmt: skip
_KEYS = {"keep", "epsilon", "window", "every", "worst", "worst_by", "trajectories"}


@dataclass(frozen=True)
class SummarySettings:
    """What a sweep keeps per run. epsilon: measure → ε (m or rad); window (s; at most the runs'
    duration, checked with the plan: plan.check_window); every (steps
    between samples); worst: how many worst runs the report lists, ranked by ``worst_by``
    (descending, faults first, NaN as worst); trajectories: how many of them are re-run with their
    full trajectories saved."""

    keep: tuple[str, ...] = SUMMARIES
    epsilon: tuple[tuple[str, float], ...] = (("tracking", 0.01),)
    window: float = 1.0
    every: int = 10
    worst: int = 5
    worst_by: str = "final_tracking_error"
    trajectories: int = 0

    @classmethod
    def parse(cls, raw) -> SummarySettings:
        if not isinstance(raw, dict):
            raise ParameterError(f"sweep.summary: a table, got {raw!r}")
        unknown = sorted(set(raw) - _KEYS)
        if unknown:
            raise ParameterError(
                f"sweep.summary: unknown key {unknown[0]!r}; known: {', '.join(sorted(_KEYS))}"
            )
        keep = raw.get("keep", list(SUMMARIES))
        if not isinstance(keep, list) or not keep or any(k not in SUMMARIES for k in keep):
            bad = [k for k in keep if k not in SUMMARIES] if isinstance(keep, list) else keep
            raise ParameterError(
                f"sweep.summary.keep: unknown summary {bad!r}; known: {', '.join(SUMMARIES)}"
            )
        eps = raw.get("epsilon", {"tracking": 0.01})
        if not isinstance(eps, dict) or not eps:
            raise ParameterError(f"sweep.summary.epsilon: a table measure = ε, got {eps!r}")
        for k, v in eps.items():
            if k not in MEASURES:
                raise ParameterError(
                    f"sweep.summary.epsilon: unknown measure {k!r}; known: {', '.join(MEASURES)}"
                )
            if not (isinstance(v, int | float) and not isinstance(v, bool) and np.isfinite(v) and v > 0):
                raise ParameterError(f"sweep.summary.epsilon.{k}: a number > 0, got {v!r}")
        out = cls(keep=tuple(keep), epsilon=tuple((k, float(v)) for k, v in sorted(eps.items())))
        kw = {}
        w = raw.get("window", out.window)
        if not (isinstance(w, int | float) and not isinstance(w, bool) and np.isfinite(w) and w >= 0):
            raise ParameterError(f"sweep.summary.window: a time ≥ 0 (s), got {w!r}")
        kw["window"] = float(w)
        for k in ("every", "worst", "trajectories"):
            v = raw.get(k, getattr(out, k))
            lo = 1 if k == "every" else 0
            if not isinstance(v, int) or isinstance(v, bool) or v < lo:
                raise ParameterError(f"sweep.summary.{k}: an integer ≥ {lo}, got {v!r}")
            kw[k] = v
        by = raw.get("worst_by", out.worst_by)
        if by not in SUMMARIES or by in ("converged", "fault_code"):
            raise ParameterError(f"sweep.summary.worst_by: a numeric summary, got {by!r}")
        if kw["trajectories"] > kw["worst"]:
            raise ParameterError(
                f"sweep.summary.trajectories: at most worst = {kw['worst']}, got {kw['trajectories']}"
            )
        return cls(keep=out.keep, epsilon=out.epsilon, worst_by=by, **kw)

    def canonical(self) -> dict:
        return {"keep": list(self.keep), "epsilon": dict(self.epsilon), "window": self.window,
                "every": self.every, "worst": self.worst, "worst_by": self.worst_by,
                "trajectories": self.trajectories}  # fmt: skip


@dataclass
class Accumulator:
    """Running reductions of the summaries of ``nruns`` runs (arrays of shape (nruns,))."""

    nruns: int
    duration: float
    sample_dt: float
    settings: SummarySettings
    peak: dict = field(default_factory=dict)
    final: dict = field(default_factory=dict)
    square: dict = field(default_factory=dict)  # measure → Σ v² over the samples of the last window

    def __post_init__(self):
        n = self.nruns
        for m in MEASURES:
            self.peak[m] = np.full(n, np.nan)
            self.final[m] = np.full(n, np.nan)
            self.square[m] = np.zeros(n)
        self.in_window = np.zeros(n, dtype=np.int64)  # samples in the last window, per run
        self.min_thrust = np.full(n, np.inf)
        self.min_separation = np.full(n, np.inf)
        self.last_above = np.full(n, -np.inf)
        self.fault_code = np.zeros(n, dtype=np.int64)
        self.fault_time = np.full(n, np.nan)

    def update(self, t, X, U, A, Srho_e, Srho_r, runs, pairs):
        """Fold samples in: t (k,); X (k, n, NX), U (k, n, NU), A (k, n, NA), Srho_e and Srho_r
        (k, n, 3) of the n active agents whose run is ``runs`` (n,), contiguous per run; pairs:
        (ia, ib, run) of the agent pairs within one run."""
        if t.shape[0] == 0 or runs.shape[0] == 0:
            return
        starts = np.flatnonzero(np.r_[True, runs[1:] != runs[:-1]])
        ids = runs[starts]
        count = np.diff(np.r_[starts, runs.shape[0]])
        Re = A[:, :, L.A_RE : L.A_RE + 9].reshape(*A.shape[:2], 3, 3)
        per_agent = {
            "tracking": np.linalg.norm(Srho_e, axis=-1),
            "attitude": angle_so3(Re),
        }
        values = {m: np.maximum.reduceat(v, starts, axis=1) for m, v in per_agent.items()}
        d = X[:, :, L.RHO : L.RHO + 3] - Srho_r  # ρ − ρ_r (I)
        tot = np.add.reduceat(d, starts, axis=1)
        m = np.repeat(count, count)[None, :, None]
        sv = np.where(m > 1, d - (np.repeat(tot, count, axis=1) - d) / np.maximum(m - 1, 1), 0.0)
        values["shape"] = np.sqrt(np.add.reduceat(np.sum(sv * sv, axis=-1), starts, axis=1) / count)
        w = t >= self.duration - self.settings.window - 1e-9 * max(self.duration, 1.0)
        for k, v in values.items():
            self.peak[k][ids] = np.fmax(self.peak[k][ids], v.max(axis=0))
            self.final[k][ids] = v[-1]
            sq = self.square[k][ids]
            for row in v[w]:  # one sample after the other: the same sum however the steps are chunked
                sq += row * row
            self.square[k][ids] = sq
        self.in_window[ids] += int(w.sum())
        self.min_thrust[ids] = np.fmin(
            self.min_thrust[ids], np.minimum.reduceat(U[:, :, L.U_F], starts, axis=1).min(axis=0)
        )
        ia, ib, pr = pairs
        if ia.shape[0]:
            dist = np.linalg.norm(X[:, ia, L.RHO : L.RHO + 3] - X[:, ib, L.RHO : L.RHO + 3], axis=-1).min(
                axis=0
            )
            np.minimum.at(self.min_separation, pr, dist)
        above = np.zeros(values["tracking"].shape, dtype=bool)
        for k, eps in self.settings.epsilon:
            above |= ~(values[k] <= eps)
        last = np.where(above.any(axis=0), t[above.shape[0] - 1 - np.argmax(above[::-1], axis=0)], -np.inf)
        self.last_above[ids] = np.maximum(self.last_above[ids], last)

    def fault(self, run: int, code: int, time: float) -> None:
        self.fault_code[run] = code
        self.fault_time[run] = time

    def result(self) -> dict[str, np.ndarray]:
        """Every summary of :data:`SUMMARIES`, arrays (nruns,)."""
        ok = self.fault_code == 0
        T = self.duration
        settle = np.where(np.isfinite(self.last_above), np.minimum(self.last_above + self.sample_dt, T), 0.0)
        settled = ok & (self.last_above < T)
        out = {
            "converged": settled & (settle <= T - self.settings.window),
            "time_to_eps": np.where(settled, settle, np.nan),
        }
        for m in MEASURES:
            out[f"peak_{m}_error"] = self.peak[m]
            out[f"final_{m}_error"] = self.final[m]
            with np.errstate(invalid="ignore", divide="ignore"):
                out[f"rms_{m}_error"] = np.sqrt(self.square[m] / self.in_window)  # NaN: no sample
        out["min_thrust"] = self.min_thrust
        out["min_separation"] = self.min_separation
        out["fault_code"] = self.fault_code
        out["fault_time"] = self.fault_time
        return out
