"""The simulated overhead camera of thesis Appendix A: positions (and yaw) of every agent, late and
sometimes without the right ID.

Delay chain (thesis A.3, second learning point), per frame:

1. **frame age** ``a ~ U[0, frame_age_max_s)``: when the image search is ready for a new image it takes
   the last one available, which "can be as old as 1/5 seconds" (default ``frame_age_max_s = 1/rate_hz``);
2. **image search** ``s ~ U[search_min_s, search_max_s]``: "takes 1/5 seconds" (default 0.2 s fixed);
3. **hops** ``h_1 … h_n_hops ~ U[0, hop_s)``, default three of 1/100 s: the 100 Hz ground program reads
   the data at its next step, computes and sends the input during the next one, and the 100 Hz link to
   the vehicle reads it at its next step.

The worst case is ``frame_age_max_s + search_max_s + n_hops·hop_s = 0.2 + 0.2 + 3·0.01 = 0.43 s`` (A.3:
"inputs that are calculated based on measurements that are taken 0.43 s before"). The camera models the
whole chain as the age of the measurement at its arrival; a loop that already models its own hops (the
control period, the link) sets ``n_hops`` accordingly.

Timing model: the image search starts a frame at the *ready* times ``t_ready = phase_s + k/rate_hz``; the
image it uses was captured at ``t_capture = t_ready − a``; the detections arrive at ``t_arrival = t_ready +
s + Σh``. So captures are at most ``frame_age_max_s`` before a ready time, and the ready time of a capture
is the first grid time at or after it (:meth:`Camera.ready_time`).

Faults (thesis A.1.1, Fig. A.2): a whole frame is dropped with ``drop_prob``; an agent is not seen in a
frame with ``lost_prob``; a seen agent's marker is incomplete with ``miss_prob`` (the detection comes
without an ID, ``id = −1``) or read as another agent's pattern with ``wrong_id_prob`` (the detection
carries a wrong ID, drawn uniformly among the other agents). Rows in a frame come in a random order.

Interface (final)
-----------------
``LocalizationConfig(rate_hz=5, frame_age_max_s=None, search_min_s=0.2, search_max_s=0.2, hop_s=0.01,
n_hops=3, noise_std=0.01, yaw=True, yaw_noise_std=0.02, drop_prob=0, lost_prob=0, miss_prob=0,
wrong_id_prob=0, phase_s=0)`` — frozen, validated (``ParameterError`` naming ``localization.<field>``);
``.worst_delay_s``, ``.mean_delay_s``, ``.age_max_s``.

``Detections`` — frozen, batched over rows m: ``t_capture (m,)`` s, ``t_arrival (m,)`` s, ``position
(m, 3)`` m NED, ``yaw (m,)`` rad (NaN when the camera gives no yaw), ``id (m,)`` int (agent index, −1
unknown), ``truth (m,)`` int (the agent really seen, simulation only; −1 for real data). ``len``,
indexing by mask/indices, ``Detections.empty()``, ``Detections.concatenate(seq)``, ``.with_ids(ids)``,
``.rows()`` (iterates :class:`Detection` named tuples).

``Camera(config, n, rng)`` — ``capture_times(t0, t1) -> (k,)`` the capture times of the frames whose
capture lies in ``[t0, t1)`` (calls must move forward in time); ``ready_time(t_capture)``;
``observe(t_capture, rho (n, 3), psi (n,) | None) -> Detections`` one frame of the truth at ``t_capture``.

``ArrivalQueue`` — ``push(detections)``, ``pop(t) -> Detections`` (rows with ``t_arrival ≤ t``, in
arrival order), ``len``.

``check_delay(config, duration_s, field="localization")`` — ``ParameterError`` when the worst-case delay
is not shorter than ``duration_s`` (a run during which no measurement could arrive).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..errors import ParameterError
from ._checks import finite, nonnegative, positive, probability, vector3

__all__ = [
    "ArrivalQueue",
    "Camera",
    "Detection",
    "Detections",
    "LocalizationConfig",
    "check_delay",
    "frames_of",
    "wrap_angle",
]

_F = "localization"
_GRID_TOL = 1e-9  # relative slack when finding the ready time of a capture on the 1/rate grid


@dataclass(frozen=True)
class LocalizationConfig:
    """Overhead-camera parameters (thesis A.1.1, A.3). Times in s, rates in Hz, noise in m and rad.

    rate_hz: frames per second of the image search (thesis: 5 Hz); frame_age_max_s: largest age of the
    image the search takes (None → 1/rate_hz; at most 1/rate_hz); search_min_s, search_max_s: duration of
    the image search (uniform; thesis 1/5 s); hop_s, n_hops: each further hop waits U[0, hop_s) (thesis:
    three of 1/100 s); noise_std: standard deviation of the position noise, one value or (x, y, z);
    yaw: whether the marker pattern also gives the yaw ψ; yaw_noise_std: its noise (rad); drop_prob:
    probability that a whole frame is lost; lost_prob: that an agent is not seen in a frame; miss_prob:
    that a seen agent's marker is incomplete (no ID); wrong_id_prob: that it reads as another agent's
    (wrong ID); miss_prob + wrong_id_prob ≤ 1; phase_s: offset of the ready-time grid.
    """

    rate_hz: float = 5.0
    frame_age_max_s: float | None = None
    search_min_s: float = 0.2
    search_max_s: float = 0.2
    hop_s: float = 0.01
    n_hops: int = 3
    noise_std: float | tuple[float, float, float] = 0.01
    yaw: bool = True
    yaw_noise_std: float = 0.02
    drop_prob: float = 0.0
    lost_prob: float = 0.0
    miss_prob: float = 0.0
    wrong_id_prob: float = 0.0
    phase_s: float = 0.0

    def __post_init__(self):
        s = object.__setattr__
        s(self, "rate_hz", positive(f"{_F}.rate_hz", self.rate_hz))
        if self.frame_age_max_s is not None:
            age = nonnegative(f"{_F}.frame_age_max_s", self.frame_age_max_s)
            if age > 1.0 / self.rate_hz * (1.0 + _GRID_TOL):
                raise ParameterError(
                    f"{_F}.frame_age_max_s: must be ≤ 1/rate_hz = {1.0 / self.rate_hz!r} s, got {age!r}"
                )
            s(self, "frame_age_max_s", age)
        s(self, "search_min_s", nonnegative(f"{_F}.search_min_s", self.search_min_s))
        s(self, "search_max_s", nonnegative(f"{_F}.search_max_s", self.search_max_s))
        if self.search_max_s < self.search_min_s:
            raise ParameterError(
                f"{_F}.search_max_s: must be ≥ search_min_s = {self.search_min_s!r}, got {self.search_max_s!r}"
            )
        s(self, "hop_s", nonnegative(f"{_F}.hop_s", self.hop_s))
        if isinstance(self.n_hops, bool) or not float(self.n_hops).is_integer() or self.n_hops < 0:
            raise ParameterError(f"{_F}.n_hops: must be an integer ≥ 0, got {self.n_hops!r}")
        s(self, "n_hops", int(self.n_hops))
        s(self, "noise_std", vector3(f"{_F}.noise_std", self.noise_std))
        if not isinstance(self.yaw, bool | np.bool_):
            raise ParameterError(f"{_F}.yaw: must be true or false, got {self.yaw!r}")
        s(self, "yaw", bool(self.yaw))
        s(self, "yaw_noise_std", nonnegative(f"{_F}.yaw_noise_std", self.yaw_noise_std))
        for name in ("drop_prob", "lost_prob", "miss_prob", "wrong_id_prob"):
            s(self, name, probability(f"{_F}.{name}", getattr(self, name)))
        if self.miss_prob + self.wrong_id_prob > 1.0:
            raise ParameterError(
                f"{_F}.wrong_id_prob: miss_prob + wrong_id_prob must be ≤ 1, got "
                f"{self.miss_prob!r} + {self.wrong_id_prob!r}"
            )
        s(self, "phase_s", finite(f"{_F}.phase_s", self.phase_s))

    @property
    def age_max_s(self) -> float:
        """Largest frame age (s): ``frame_age_max_s`` or 1/rate_hz."""
        return 1.0 / self.rate_hz if self.frame_age_max_s is None else self.frame_age_max_s

    @property
    def worst_delay_s(self) -> float:
        """Largest capture-to-arrival delay (s): age + search + hops (0.43 s with the defaults, A.3)."""
        return self.age_max_s + self.search_max_s + self.n_hops * self.hop_s

    @property
    def mean_delay_s(self) -> float:
        """Mean capture-to-arrival delay (s)."""
        return 0.5 * (self.age_max_s + self.search_min_s + self.search_max_s + self.n_hops * self.hop_s)


def check_delay(config: LocalizationConfig, duration_s: float, field: str = _F) -> None:
    """Reject a localization whose worst-case delay is not shorter than ``duration_s`` (s), e.g. the run.

    Raises ParameterError naming ``<field>.worst_delay_s`` and both values."""
    d = positive("duration", duration_s)
    if not config.worst_delay_s < d:
        raise ParameterError(
            f"{field}.worst_delay_s: the delay {config.worst_delay_s!r} s must be shorter than the duration "
            f"{d!r} s"
        )


class Detection(NamedTuple):
    """One row of :class:`Detections` (see there for units and frames)."""

    t_capture: float
    t_arrival: float
    position: np.ndarray
    yaw: float
    id: int
    truth: int


def _ro(a, dtype, shape_tail) -> np.ndarray:
    a = np.array(a, dtype=dtype, copy=True)
    a = a.reshape((-1, *shape_tail)) if a.size or shape_tail else a.reshape((0, *shape_tail))
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Detections:
    """Localization rows, batched over m (any number of frames).

    t_capture (m,) s: when the image was taken; t_arrival (m,) s: when the row reaches the user;
    position (m, 3) m, NED inertial; yaw (m,) rad in (−π, π] (NaN without yaw); id (m,) int: the agent
    index the camera read, −1 unknown; truth (m,) int: the agent really seen (simulation ground truth,
    −1 for real data). Arrays are read-only copies.
    """

    t_capture: np.ndarray
    t_arrival: np.ndarray
    position: np.ndarray
    yaw: np.ndarray
    id: np.ndarray
    truth: np.ndarray = field(default=None)

    def __post_init__(self):
        s = object.__setattr__
        s(self, "t_capture", _ro(self.t_capture, float, ()))
        m = self.t_capture.shape[0]
        s(self, "t_arrival", _ro(self.t_arrival, float, ()))
        s(self, "position", _ro(self.position, float, (3,)))
        s(self, "yaw", _ro(self.yaw, float, ()))
        s(self, "id", _ro(self.id, np.int64, ()))
        s(self, "truth", _ro(np.full(m, -1) if self.truth is None else self.truth, np.int64, ()))
        for name in ("t_arrival", "position", "yaw", "id", "truth"):
            if getattr(self, name).shape[0] != m:
                raise ValueError(f"detections.{name}: {getattr(self, name).shape[0]} rows, t_capture has {m}")

    def __len__(self) -> int:
        return int(self.t_capture.shape[0])

    def __getitem__(self, idx) -> Detections:
        return Detections(self.t_capture[idx], self.t_arrival[idx], self.position[idx], self.yaw[idx],
                          self.id[idx], self.truth[idx])  # fmt: skip

    @staticmethod
    def empty() -> Detections:
        """No rows."""
        return Detections(
            np.zeros(0), np.zeros(0), np.zeros((0, 3)), np.zeros(0), np.zeros(0, int), np.zeros(0, int)
        )

    @staticmethod
    def concatenate(parts: Sequence[Detections]) -> Detections:
        """All rows of ``parts`` in order."""
        parts = [p for p in parts if len(p)]
        if not parts:
            return Detections.empty()
        return Detections(*(np.concatenate([getattr(p, k) for p in parts]) for k in _FIELDS))

    def with_ids(self, ids) -> Detections:
        """The same rows with the IDs replaced (e.g. by an identification rule)."""
        return Detections(self.t_capture, self.t_arrival, self.position, self.yaw, ids, self.truth)

    def rows(self) -> Iterator[Detection]:
        """The rows one by one."""
        for k in range(len(self)):
            yield Detection(float(self.t_capture[k]), float(self.t_arrival[k]), self.position[k],
                            float(self.yaw[k]), int(self.id[k]), int(self.truth[k]))  # fmt: skip


_FIELDS = ("t_capture", "t_arrival", "position", "yaw", "id", "truth")
_EMPTY = Detections.empty()


def frames_of(detections: Detections) -> Iterator[Detections]:
    """The rows grouped by capture time, oldest frame first."""
    if not len(detections):
        return
    tc = detections.t_capture
    for t in np.unique(tc):
        yield detections[np.flatnonzero(tc == t)]


def wrap_angle(a):
    """Angle(s) wrapped to (−π, π]."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2.0 * np.pi)


class Camera:
    """The overhead camera for ``n`` agents, drawing every random number from ``rng``.

    Reproducible: the same config, n, seed and sequence of calls give the same detections.
    """

    def __init__(self, config: LocalizationConfig, n: int, rng: np.random.Generator):
        if not isinstance(config, LocalizationConfig):
            raise TypeError(f"config: expected LocalizationConfig, got {type(config).__name__}")
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ParameterError(f"{_F}.n: the number of agents must be an integer ≥ 1, got {n!r}")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng: expected numpy.random.Generator, got {type(rng).__name__}")
        self.config, self.n, self.rng = config, int(n), rng
        self._k: int | None = None  # grid index of the next frame
        self._next_capture = math.nan
        self._t_last = -math.inf

    # -- timing -------------------------------------------------------------------------------------
    def _draw_next(self) -> None:
        c = self.config
        ready = c.phase_s + self._k / c.rate_hz
        self._next_capture = ready - c.age_max_s * self.rng.random()

    def capture_times(self, t0: float, t1: float) -> np.ndarray:
        """Capture times (s) of the frames whose capture lies in ``[t0, t1)``, ascending.

        Successive calls must not go back in time (``t0`` ≥ the previous ``t1``, up to round-off);
        frames whose capture precedes the first ``t0`` are skipped."""
        c = self.config
        if not t1 >= t0:
            raise ValueError(f"capture_times: t1 = {t1!r} must be ≥ t0 = {t0!r}")
        if t0 < self._t_last - _GRID_TOL * max(1.0, abs(self._t_last)):
            raise ValueError(
                f"capture_times: t0 = {t0!r} goes back before the previous t1 = {self._t_last!r}"
            )
        self._t_last = t1
        if self._k is None:
            self._k = math.ceil((t0 - c.phase_s) * c.rate_hz - _GRID_TOL)
            self._draw_next()
        out = []
        while self._next_capture < t1:
            if self._next_capture >= t0:
                out.append(self._next_capture)
            self._k += 1
            self._draw_next()
        return np.array(out, dtype=float)

    def ready_time(self, t_capture):
        """The first ready time (grid ``phase_s + k/rate_hz``) at or after ``t_capture`` (s)."""
        c = self.config
        t = np.asarray(t_capture, dtype=float)
        k = np.ceil((t - c.phase_s) * c.rate_hz - _GRID_TOL)
        return np.maximum(c.phase_s + k / c.rate_hz, t)

    # -- one frame ----------------------------------------------------------------------------------
    def observe(self, t_capture: float, rho, psi=None) -> Detections:
        """One frame: the detections of the true positions ``rho`` (n, 3) m NED and yaws ``psi`` (n,) rad
        (required when ``config.yaw``) at ``t_capture`` (s), with their arrival times."""
        c, n, rng = self.config, self.n, self.rng
        rho = np.asarray(rho, dtype=float)
        if rho.shape != (n, 3):
            raise ValueError(f"observe: rho must have shape ({n}, 3), got {rho.shape}")
        if c.yaw:
            if psi is None:
                raise ValueError("observe: psi (n,) is required when localization.yaw is on")
            psi = np.broadcast_to(np.asarray(psi, dtype=float), (n,))
        t_capture = float(t_capture)
        if rng.random() < c.drop_prob:
            return Detections.empty()
        delay_after_ready = rng.uniform(c.search_min_s, c.search_max_s) + c.hop_s * rng.random(c.n_hops).sum()
        t_arrival = float(self.ready_time(t_capture)) + delay_after_ready
        seen = np.flatnonzero(rng.random(n) >= c.lost_prob)
        seen = seen[rng.permutation(seen.size)]
        m = seen.size
        pos = rho[seen] + rng.standard_normal((m, 3)) * np.asarray(c.noise_std)
        if c.yaw:
            yaw = wrap_angle(psi[seen] + c.yaw_noise_std * rng.standard_normal(m))
        else:
            yaw = np.full(m, np.nan)
        u = rng.random(m)
        ids = seen.copy()
        ids[u < c.miss_prob] = -1
        wrong = (u >= c.miss_prob) & (u < c.miss_prob + c.wrong_id_prob)
        if n > 1:
            ids[wrong] = (seen[wrong] + rng.integers(1, n, size=m)[wrong]) % n
        else:
            ids[wrong] = -1
        return Detections(np.full(m, t_capture), np.full(m, t_arrival), pos, yaw, ids, seen)


class ArrivalQueue:
    """Detections in flight: push them when observed, pop them when they arrive."""

    def __init__(self):
        self._pending: list[Detections] = []

    def __len__(self) -> int:
        return sum(len(d) for d in self._pending)

    def push(self, detections: Detections) -> None:
        if len(detections):
            self._pending.append(detections)

    def pop(self, t: float) -> Detections:
        """The rows with ``t_arrival ≤ t``, ordered by arrival (then capture) time; they leave the queue."""
        if not self._pending or min(float(d.t_arrival.min()) for d in self._pending) > t:
            return _EMPTY
        allrows = Detections.concatenate(self._pending)
        due = allrows.t_arrival <= t
        rest = allrows[~due]
        self._pending = [rest] if len(rest) else []
        out = allrows[due]
        return out[np.lexsort((out.t_capture, out.t_arrival))]
