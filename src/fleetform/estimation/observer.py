"""Delay-compensated state observer of every agent: an error-state Kalman filter (ESKF) that fuses the IMU
at its rate with the late, slow overhead-camera fixes (thesis A.3: "some kind of observer should be
included"; Section 5.2).

Nominal state per agent (NED, R body → inertial, the conventions of docs/conventions.md):
ρ̂ (3) m, v̂ = ρ̂̇ (3) m/s inertial, R̂ (3×3), gyro bias b̂_g (3) rad/s and accelerometer bias b̂_a (3) m/s².
Propagation with the IMU sample (ω_m, a_m) held from its time to the next (zero-order hold, step Δ):

    ω = ω_m − b̂_g,  a = a_m − b̂_a,  a_I = R̂ a + g e3                  (NED: a_B = Rᵀ(ρ̈ − g e3))
    ρ̂⁺ = ρ̂ + v̂ Δ + ½ a_I Δ²,   v̂⁺ = v̂ + a_I Δ,   R̂⁺ = R̂ exp(S(ω Δ)),   b̂⁺ = b̂.

Error state δx = (δρ, δv, δθ, δb_g, δb_a) ∈ R¹⁵ with R = R̂ exp(S(δθ)) (body-frame attitude error);
its transition over Δ (first order in Δ, exact rotation block):

    F = I + [[0, IΔ, −½R̂S(a)Δ², 0, −½R̂Δ²], [0, 0, −R̂S(a)Δ, 0, −R̂Δ], [0, 0, exp(−S(ωΔ)) − I, −IΔ, 0],
             [0]…, [0]…],
    Q = blockdiag(0, σ_a² r Δ² I, σ_g² r Δ² I, σ_bg² Δ I, σ_ba² Δ I),    P⁺ = F P Fᵀ + Q,

with r the IMU rate (a held sample's white noise has variance σ² r, see :mod:`fleetform.sensing.imu`).
Measurement of a detection: z = (ρ, ψ) + noise, ψ the yaw of R (when the camera gives it), H_ρ = [I 0 0 0
0], H_ψ = [0 0 h 0 0] with h = (0, (R10 R02 − R00 R12)/c, (R00 R11 − R10 R01)/c), c = R00² + R10²; a row
with a normalised innovation squared above the χ² gate (``gate_prob``) is rejected (a wrong ID, an
outlier); otherwise K = P Hᵀ S⁻¹, Joseph update of P, and the correction is injected (ρ̂ += δρ, v̂ += δv,
R̂ ← R̂ exp(S(δθ)), b̂ += δb).

Delay compensation: the observer keeps a buffer of its past states, covariances and IMU inputs (at least
``buffer_s`` of them). A detection captured at t_c (arriving later) rolls the agent back to the last
buffered state before t_c, propagates it to t_c, applies the correction there, and re-propagates the
agent through the buffered inputs to now — the result equals a filter that had the measurement on time.
With ``compensate_delay=False`` (the negative control: what the thesis's set-up did) the detection is
applied to the current state as if it had been captured now.

Why an ESKF and not a position filter plus an accelerometer-levelled attitude: a quadrotor's
accelerometer reads only the thrust direction, −(f/m) e3 in the body frame, whatever the tilt, so it
cannot level the attitude; the tilt is observable only through the coupling of attitude and position
(a tilt error makes a horizontal acceleration error that the position fixes reveal), which the joint
error state carries. Yaw does not enter the thrust direction and needs the camera's yaw (the marker
pattern, ``LocalizationConfig.yaw``). See docs/sensing.md for the tuning.

Interface (final)
-----------------
``ObserverConfig(imu=ImuConfig(), position_std=0.01, yaw_std=0.02, g=9.81, buffer_s=0.6,
compensate_delay=True, gate_prob=0.9999, init_pos_std=0.05, init_vel_std=0.1, init_att_std=0.05)`` —
frozen, validated (``ParameterError`` naming ``observer.<field>``); ``ObserverConfig.matching(imu,
localization, **overrides)`` takes the noise model and buffer length from the sensors.
``check_buffer(config, localization)`` — ``ParameterError`` when the buffer is shorter than the worst delay.

``Observer(n, config, initial, t0=0.0)`` — ``initial``: any object with ``rho`` (n, 3) m NED, ``nu`` (n, 3)
m/s body and ``R`` (n, 3, 3) (e.g. a ``FleetState``). Methods: ``propagate_imu(t, gyro (n, 3), accel (n,
3))`` advances to the sample time t (s, non-decreasing) and holds the sample; ``correct(detections)``
applies rows with ``0 ≤ id < n`` (IDs from an identification rule), returns the number applied;
``estimate(t) -> (rho_hat (n, 3), nu_hat (n, 3) body, R_hat (n, 3, 3), omega_hat (n, 3) body)`` at any t
within the buffer or ahead of the last sample (extrapolated with the held sample; ω̂ is the bias-corrected
gyro); ``covariance() -> (n, 15, 15)`` of δx at the last sample; ``error_state(rho, v, R, b_g=None,
b_a=None) -> (n, 15)`` δx of a true state; attributes ``t`` (time of the last sample), ``velocity`` (n, 3)
inertial, ``b_g``, ``b_a``, counters ``applied``, ``rejected``, ``stale``; ``last_applied`` (n,) the newest capture time
applied per agent (s, −inf before the first).
``nees(dx (..., d), P (..., d, d)) -> (...)`` the normalised estimation error squared.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..geometry.rotations import exp_so3, log_so3
from ..sensing._checks import nonnegative, positive, vector3
from ..sensing.imu import ImuConfig
from ..sensing.localization import Detections, LocalizationConfig, frames_of, wrap_angle
from ._eskf import NDX, NXO, X_BA, X_BG, X_P, X_R, X_UG, X_V, propagate, repropagate

__all__ = ["Observer", "ObserverConfig", "check_buffer", "nees"]

_F = "observer"
I_P, I_V, I_TH, I_BG, I_BA = (slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15))


@dataclass(frozen=True)
class ObserverConfig:
    """imu: the IMU noise model the filter assumes; position_std (m, one or three values) and yaw_std
    (rad): detection noise; g (m/s²); buffer_s: history kept for delayed detections (s, ≥ the worst
    delay); compensate_delay: roll back to the capture time (True) or apply on arrival (False);
    gate_prob: χ² gate of a detection's innovation; init_pos_std (m), init_vel_std (m/s), init_att_std
    (rad): prior spread around ``initial`` (the bias priors are the IMU's turn-on spreads)."""

    imu: ImuConfig = field(default_factory=ImuConfig)
    position_std: float | tuple[float, float, float] = 0.01
    yaw_std: float = 0.02
    g: float = 9.81
    buffer_s: float = 0.6
    compensate_delay: bool = True
    gate_prob: float = 0.9999
    init_pos_std: float = 0.05
    init_vel_std: float = 0.1
    init_att_std: float = 0.05

    def __post_init__(self):
        s = object.__setattr__
        if not isinstance(self.imu, ImuConfig):
            raise ParameterError(f"{_F}.imu: must be an ImuConfig, got {type(self.imu).__name__}")
        sp = vector3(f"{_F}.position_std", self.position_std)
        if min(sp) <= 0:
            raise ParameterError(f"{_F}.position_std: must be > 0, got {self.position_std!r}")
        s(self, "position_std", sp)
        for name in ("yaw_std", "g", "buffer_s", "init_pos_std", "init_vel_std", "init_att_std"):
            s(self, name, positive(f"{_F}.{name}", getattr(self, name)))
        if not isinstance(self.compensate_delay, bool | np.bool_):
            raise ParameterError(
                f"{_F}.compensate_delay: must be true or false, got {self.compensate_delay!r}"
            )
        s(self, "compensate_delay", bool(self.compensate_delay))
        gp = nonnegative(f"{_F}.gate_prob", self.gate_prob)
        if not 0.0 < gp <= 1.0:
            raise ParameterError(f"{_F}.gate_prob: must be in (0, 1], got {gp!r}")
        s(self, "gate_prob", gp)

    @staticmethod
    def matching(imu: ImuConfig, localization: LocalizationConfig, **overrides) -> ObserverConfig:
        """The config whose noise model is that of the given sensors, with a buffer 0.1 s longer than
        the worst delay."""
        kw = dict(imu=imu, position_std=tuple(max(s, 1e-6) for s in localization.noise_std),
                  yaw_std=max(localization.yaw_noise_std, 1e-6),
                  buffer_s=localization.worst_delay_s + 0.1)  # fmt: skip
        kw.update(overrides)
        return ObserverConfig(**kw)


def check_buffer(config: ObserverConfig, localization: LocalizationConfig) -> None:
    """Reject an observer buffer shorter than the localization's worst delay (late fixes would be lost)."""
    if config.compensate_delay and config.buffer_s < localization.worst_delay_s:
        raise ParameterError(
            f"{_F}.buffer_s: must be ≥ the worst localization delay {localization.worst_delay_s!r} s, "
            f"got {config.buffer_s!r}"
        )


def nees(dx, P) -> np.ndarray:
    """Normalised estimation error squared δxᵀ P⁻¹ δx, batched: dx (..., d), P (..., d, d)."""
    dx = np.asarray(dx, dtype=float)
    return np.einsum("...i,...i->...", dx, np.linalg.solve(P, dx[..., None])[..., 0])


def _yaw(R) -> np.ndarray:
    return np.arctan2(R[..., 1, 0], R[..., 0, 0])


def _yaw_jacobian(R) -> np.ndarray:
    """∂ψ/∂δθ (..., 3) of ψ(R exp(S(δθ))) at δθ = 0."""
    c = R[..., 0, 0] ** 2 + R[..., 1, 0] ** 2
    h = np.zeros(R.shape[:-2] + (3,))
    h[..., 1] = (R[..., 1, 0] * R[..., 0, 2] - R[..., 0, 0] * R[..., 1, 2]) / c
    h[..., 2] = (R[..., 0, 0] * R[..., 1, 1] - R[..., 1, 0] * R[..., 0, 1]) / c
    return h


class _Buffer:
    """Ring buffer of the packed states (n, 27) and covariances (n, 15, 15) at the IMU sample times."""

    def __init__(self, capacity: int, n: int):
        self.cap, self.count, self.start = capacity, 0, 0
        self.t = np.full(capacity, np.nan)
        self.x = np.zeros((capacity, n, NXO))
        self.P = np.zeros((capacity, n, NDX, NDX))

    def slot(self, k: int) -> int:
        """Array slot of the k-th entry (0 oldest, count − 1 newest)."""
        return (self.start + k) % self.cap

    def push(self, t: float, x, P) -> None:
        if self.count < self.cap:
            j = self.slot(self.count)
            self.count += 1
        else:
            j = self.start
            self.start = (self.start + 1) % self.cap
        self.t[j], self.x[j], self.P[j] = t, x, P

    def times(self) -> np.ndarray:
        return np.roll(self.t, -self.start)[: self.count]


class Observer:
    """ESKF with delay compensation for n agents (see the module docstring)."""

    def __init__(self, n: int, config: ObserverConfig, initial, t0: float = 0.0):
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ParameterError(f"{_F}.n: the number of agents must be an integer ≥ 1, got {n!r}")
        if not isinstance(config, ObserverConfig):
            raise TypeError(f"config: expected ObserverConfig, got {type(config).__name__}")
        n = int(n)
        self.n, self.config = n, config
        rho = np.array(initial.rho, dtype=float).reshape(n, 3)
        R = np.array(initial.R, dtype=float).reshape(n, 3, 3)
        nu = np.array(initial.nu, dtype=float).reshape(n, 3)
        for name, a in (("rho", rho), ("nu", nu), ("R", R)):
            if not np.all(np.isfinite(a)):
                raise ParameterError(f"{_F}.initial.{name}: must be finite, got {a.tolist()}")
        c, imu = config, config.imu
        P0 = np.diag(np.concatenate([np.full(3, c.init_pos_std**2), np.full(3, c.init_vel_std**2),
                                     np.full(3, c.init_att_std**2), np.full(3, imu.gyro_bias_std**2),
                                     np.full(3, imu.accel_bias_std**2)]))  # fmt: skip
        self._x = np.zeros((n, NXO))
        self._x[:, X_P : X_P + 3] = rho
        self._x[:, X_V : X_V + 3] = np.einsum("nij,nj->ni", R, nu)
        self._x[:, X_R : X_R + 9] = R.reshape(n, 9)
        self._P = np.tile(P0, (n, 1, 1))
        self._has_input = False
        self.t = float(t0)
        self._buf = _Buffer(max(4, math.ceil(c.buffer_s * imu.rate_hz) + 2), n)
        self._buf.push(self.t, self._x, self._P)
        self._Rm = np.diag(np.square(c.position_std))
        from scipy.stats import chi2  # on use: scipy.stats takes seconds to import (issue 11)

        self._gate = {
            d: (math.inf if c.gate_prob >= 1.0 else float(chi2.ppf(c.gate_prob, d))) for d in (3, 4)
        }
        self.applied = self.rejected = self.stale = 0
        self.last_applied = np.full(n, -np.inf)  # per agent: the newest capture time applied (s)

    # -- properties -----------------------------------------------------------------------------------
    @property
    def velocity(self) -> np.ndarray:
        """v̂ (n, 3) m/s, inertial."""
        return self._x[:, X_V : X_V + 3].copy()

    @property
    def b_g(self) -> np.ndarray:
        """b̂_g (n, 3) rad/s."""
        return self._x[:, X_BG : X_BG + 3].copy()

    @property
    def b_a(self) -> np.ndarray:
        """b̂_a (n, 3) m/s²."""
        return self._x[:, X_BA : X_BA + 3].copy()

    def covariance(self) -> np.ndarray:
        """P (n, 15, 15) of δx = (δρ, δv, δθ, δb_g, δb_a) at the last sample."""
        return self._P.copy()

    # -- propagation ----------------------------------------------------------------------------------
    def _step(self, x, P, u, dt: float, with_cov: bool = True) -> None:
        """x (m, 27), P (m, 15, 15) propagated in place by dt (s) with the input u (m, 6) held over the step."""
        imu = self.config.imu
        r = imu.rate_hz
        propagate(x, P, u, dt, self.config.g, imu.accel_noise_density**2 * r * dt * dt,
                  imu.gyro_noise_density**2 * r * dt * dt, imu.gyro_bias_rw**2 * dt,
                  imu.accel_bias_rw**2 * dt, with_cov)  # fmt: skip

    def propagate_imu(self, t: float, gyro, accel) -> None:
        """Advance every agent to the IMU sample time t (s) and hold the sample (gyro (n, 3) rad/s, accel
        (n, 3) m/s², body FRD) until the next one. The first sample also covers [t0, t]."""
        t = float(t)
        if t < self.t:
            raise ValueError(f"observer: IMU sample at {t!r} s is older than the last one at {self.t!r} s")
        gyro = np.asarray(gyro, dtype=float).reshape(self.n, 3)
        accel = np.asarray(accel, dtype=float).reshape(self.n, 3)
        u = np.concatenate([gyro, accel], axis=1)
        if not self._has_input:
            self._x[:, X_UG:] = u
            self._has_input = True
        if t > self.t:  # trapezoid: the mean of the held and the new sample over the step
            self._step(self._x, self._P, 0.5 * (self._x[:, X_UG:] + u), t - self.t)
        self._x[:, X_UG:] = u
        self.t = t
        buf = self._buf
        last = buf.slot(buf.count - 1)
        if buf.t[last] == t:
            buf.x[last], buf.P[last] = self._x, self._P
        else:
            buf.push(t, self._x, self._P)

    # -- correction -----------------------------------------------------------------------------------
    def _update(self, x, P, z, yaw) -> np.ndarray:
        """Correct x (m, 27), P (m, 15, 15) in place with positions z (m, 3) m and yaws (m,) rad (NaN:
        none). Returns the mask (m,) of the rows applied (inside the gate)."""
        m = z.shape[0]
        R = x[:, X_R : X_R + 9].reshape(m, 3, 3)
        has_yaw = np.isfinite(yaw)
        H = np.zeros((m, 4, NDX))
        H[:, :3, I_P] = np.eye(3)
        H[:, 3, I_TH] = np.where(has_yaw[:, None], _yaw_jacobian(R), 0.0)
        y = np.zeros((m, 4))
        y[:, :3] = z - x[:, X_P : X_P + 3]
        y[:, 3] = np.where(has_yaw, wrap_angle(np.where(has_yaw, yaw, 0.0) - _yaw(R)), 0.0)
        Rm = np.zeros((m, 4, 4))
        Rm[:, :3, :3] = self._Rm
        Rm[:, 3, 3] = np.where(has_yaw, self.config.yaw_std**2, 1.0)
        S = H @ P @ np.swapaxes(H, 1, 2) + Rm
        Sinv = np.linalg.inv(S)
        d2 = np.einsum("mi,mij,mj->m", y, Sinv, y)
        ok = d2 <= np.where(has_yaw, self._gate[4], self._gate[3])
        K = P @ np.swapaxes(H, 1, 2) @ Sinv * ok[:, None, None]  # rejected rows: K = 0
        dx = np.einsum("mij,mj->mi", K, y)
        IKH = np.eye(NDX) - K @ H
        P[:] = IKH @ P @ np.swapaxes(IKH, 1, 2) + K @ Rm @ np.swapaxes(K, 1, 2)
        x[:, X_P : X_P + 3] += dx[:, I_P]
        x[:, X_V : X_V + 3] += dx[:, I_V]
        x[:, X_R : X_R + 9] = (R @ exp_so3(dx[:, I_TH])).reshape(m, 9)
        x[:, X_BG : X_BG + 3] += dx[:, I_BG]
        x[:, X_BA : X_BA + 3] += dx[:, I_BA]
        return ok

    def _correct_frame(self, frame: Detections) -> None:
        """Apply one frame's rows (one capture time). An agent named twice in a frame (a wrong ID)
        gets its rows one after the other at t_c, as a filter that had the frame on time would: a
        pass takes each named agent's first remaining row, and every pass corrects the state that
        the pass before left (at t_c: delay compensation rolls each agent back and re-propagates
        it once, after the last pass)."""
        rows = np.flatnonzero((frame.id >= 0) & (frame.id < self.n))
        passes = []
        while rows.size:
            _, first = np.unique(frame.id[rows], return_index=True)
            passes.append(frame[rows[first]])
            rows = np.delete(rows, first)
        if passes:
            self._apply(passes)

    def _apply(self, passes: list[Detections]) -> None:
        """The passes of one frame (each at most one row per agent; the first names every agent of
        the frame, its ids sorted), in order, at their capture time t_c."""
        idx = passes[0].id
        tc = float(passes[0].t_capture[0])
        buf = self._buf
        delayed = self.config.compensate_delay and tc < self.t
        if delayed:
            times = buf.times()
            j = int(np.searchsorted(times, tc, side="right")) - 1
            if j < 0:
                self.stale += sum(f.id.size for f in passes)
                return
            s = buf.slot(j)
            x, P = buf.x[s, idx], buf.P[s, idx]  # copies (fancy indexing)
            u0 = x[:, X_UG:].copy()
            u1 = buf.x[buf.slot(j + 1), idx, X_UG:]
            alpha = (tc - times[j]) / (times[j + 1] - times[j])
            uc = u0 + alpha * (u1 - u0)  # the input at t_c, interpolated
            self._step(x, P, 0.5 * (u0 + uc), tc - times[j])
        else:
            x, P = self._x[idx], self._P[idx]
        for f in passes:
            at = np.searchsorted(idx, f.id)  # f's agents among idx (all of them in the first pass)
            xs, Ps = x[at], P[at]
            ok = self._update(xs, Ps, f.position, f.yaw)
            x[at], P[at] = xs, Ps
            self.applied += int(ok.sum())
            self.rejected += int((~ok).sum())
            self.last_applied[f.id[ok]] = np.maximum(self.last_applied[f.id[ok]], tc)
        if delayed:
            later = np.arange(j + 1, buf.count)
            if later.size:  # re-propagate through the buffered inputs (compiled loop)
                imu = self.config.imu
                r = imu.rate_hz
                repropagate(buf.x, buf.P, (buf.start + later) % buf.cap, times[later], tc, idx, x, P, uc.copy(),
                            self.config.g, imu.accel_noise_density**2 * r, imu.gyro_noise_density**2 * r,
                            imu.gyro_bias_rw**2, imu.accel_bias_rw**2)  # fmt: skip
        else:  # corrected now: the newest buffered state too
            last = buf.slot(buf.count - 1)
            buf.x[last, idx], buf.P[last, idx] = x, P
        self._x[idx], self._P[idx] = x, P

    def correct(self, detections: Detections) -> int:
        """Apply the detections (rows with 0 ≤ id < n; others ignored), frame by frame in capture order,
        each at its capture time (or on arrival without delay compensation). Rows captured before the
        buffer are counted in ``stale``, rows outside the gate in ``rejected``. Returns the rows applied."""
        before = self.applied
        for frame in frames_of(detections):
            self._correct_frame(frame)
        return self.applied - before

    # -- output ---------------------------------------------------------------------------------------
    def estimate(self, t: float | None = None):
        """(ρ̂ (n, 3) m NED, ν̂ (n, 3) m/s body, R̂ (n, 3, 3), ω̂ (n, 3) rad/s body) at t (s; default the
        last sample): from the last buffered state at or before t, extrapolated with its held IMU sample."""
        t = self.t if t is None else float(t)
        if t >= self.t:
            x, dt = self._x.copy(), t - self.t
        else:
            times = self._buf.times()
            j = int(np.searchsorted(times, t, side="right")) - 1
            if j < 0:
                raise ValueError(
                    f"observer.estimate: t = {t!r} s is older than the buffer (from {times[0]!r} s)"
                )
            x, dt = self._buf.x[self._buf.slot(j)].copy(), t - times[j]
        if dt > 0:
            self._step(x, np.zeros((self.n, NDX, NDX)), x[:, X_UG:].copy(), dt, with_cov=False)
        R = x[:, X_R : X_R + 9].reshape(self.n, 3, 3)
        nu = np.einsum("nji,nj->ni", R, x[:, X_V : X_V + 3])
        return x[:, X_P : X_P + 3].copy(), nu, R.copy(), x[:, X_UG : X_UG + 3] - x[:, X_BG : X_BG + 3]

    def error_state(self, rho, v, R, b_g=None, b_a=None) -> np.ndarray:
        """δx (n, 15) of the true state (ρ (n, 3), inertial v (n, 3), R (n, 3, 3), biases) against the
        estimate at the last sample: (ρ − ρ̂, v − v̂, log(R̂ᵀ R), b_g − b̂_g, b_a − b̂_a)."""
        x = self._x
        dx = np.zeros((self.n, NDX))
        dx[:, I_P] = np.asarray(rho) - x[:, X_P : X_P + 3]
        dx[:, I_V] = np.asarray(v) - x[:, X_V : X_V + 3]
        Rh = x[:, X_R : X_R + 9].reshape(self.n, 3, 3)
        dx[:, I_TH] = log_so3(np.swapaxes(Rh, 1, 2) @ np.asarray(R))
        if b_g is not None:
            dx[:, I_BG] = np.asarray(b_g) - x[:, X_BG : X_BG + 3]
        if b_a is not None:
            dx[:, I_BA] = np.asarray(b_a) - x[:, X_BA : X_BA + 3]
        return dx
