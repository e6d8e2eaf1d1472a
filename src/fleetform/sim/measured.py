"""Measured runs (thesis Appendix A in simulation): the controller acts on estimates at its control rate
while the plant integrates at dt.

A scenario with ``sensing`` set (:class:`SensingConfig`) runs here instead of the perfect-state loop of
:func:`fleetform.sim.run.run`. Per control period T_c = 1/control_rate_hz (a multiple of dt):

1. the estimate at t_k = k T_c from the chosen ``estimator``:
   ``truth`` (the perfect state: the same run as the compiled loop with ``hold = T_c/dt``);
   ``latest`` (what the thesis's set-up did, A.2–A.3: the latest arrived camera position, the velocity
   from the last two positions (difference over their capture times), the attitude from the on-board
   estimate (taken as the true R) and ω from the latest gyro sample);
   ``observer`` (:class:`fleetform.estimation.observer.Observer`: IMU fused with the delayed camera,
   delay compensated);
2. ``Controller.update(t_k, estimate)`` (the same compiled code as ``run``), held for the period;
   the result records the control instants, every ⌊``record_every`` / (T_c/dt)⌋-th (at least
   each one), the last, and the instant that a fault stops the run at or after;
3. the plant (:func:`fleetform.sim.plant.step_plant`) in steps of the IMU period; at every IMU instant the
   IMU samples the true specific force and rate, the observer propagates, the camera frames captured
   in the interval are taken from the true state (interpolated to the capture time), queued, and the
   ones that have arrived are identified (``identify``: the ``marker`` IDs as read, the ``nearest``
   rule, the ``thesis`` rule (A.1.1) or the ``tracker``) and given to the estimator.

An agent whose last applied detection is older than ``track_timeout_s`` stops the run with the fault
FAULT_TRACK_LOST (time, agent, cause); a controller fault stops it likewise; the partial result is kept.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..control.controller import Controller, FleetState
from ..errors import ControllerFault, ParameterError
from ..sensing.imu import Imu
from ..sensing.localization import ArrivalQueue, Camera, Detections
from ..vehicles import layout as L
from .integrate import _derivative_all
from .plant import step_plant
from .result import REC_S_COLS, SimResult
from .run import check, pack
from .run import run as run_perfect
from .sensing_config import ESTIMATORS, IDENTIFY, SensingConfig  # noqa: F401  (re-exported)

_TOL = 1e-9


def _yaw(R: np.ndarray) -> np.ndarray:
    return np.arctan2(R[:, 1, 0], R[:, 0, 0])


class _Latest:
    """The thesis's set-up: the controller on the latest measurement (module docstring)."""

    def __init__(self, X0: np.ndarray):
        n = X0.shape[0]
        self.rho = X0[:, L.RHO : L.RHO + 3].copy()
        R = X0[:, L.ROT : L.ROT + 9].reshape(n, 3, 3)
        self.v = np.einsum("nij,nj->ni", R, X0[:, L.NU : L.NU + 3])
        self.t_last = np.zeros(n)
        self.have = np.zeros(n, dtype=bool)
        self.gyro = X0[:, L.OMEGA : L.OMEGA + 3].copy()

    def imu(self, t, gyro, accel):
        self.gyro = gyro

    def correct(self, det: Detections) -> None:
        for k in np.argsort(det.t_capture, kind="stable"):
            i = int(det.id[k])
            if i < 0 or i >= self.rho.shape[0] or det.t_capture[k] <= self.t_last[i]:
                continue
            if self.have[i]:
                self.v[i] = (det.position[k] - self.rho[i]) / (det.t_capture[k] - self.t_last[i])
            self.rho[i] = det.position[k]
            self.t_last[i] = det.t_capture[k]
            self.have[i] = True

    def estimate(self, t, X_true):
        n = X_true.shape[0]
        R = X_true[:, L.ROT : L.ROT + 9].reshape(n, 3, 3)  # the on-board attitude estimate
        nu = np.einsum("nji,nj->ni", R, self.v)
        return self.rho.copy(), nu, R.copy(), self.gyro.copy()


class _Observer:
    def __init__(self, cfg: SensingConfig, X0: np.ndarray):
        from ..estimation.observer import Observer, ObserverConfig

        oc = cfg.observer or ObserverConfig.matching(cfg.imu, cfg.localization)
        self.obs = Observer(X0.shape[0], oc, FleetState.from_packed(X0))

    def imu(self, t, gyro, accel):
        self.obs.propagate_imu(t, gyro, accel)

    def correct(self, det: Detections) -> None:
        self.obs.correct(det)

    def estimate(self, t, X_true):
        return self.obs.estimate(t)


class _Truth:
    def imu(self, t, gyro, accel):
        pass

    def correct(self, det):
        pass

    def estimate(self, t, X_true):
        return FleetState.from_packed(X_true)


def _identifier(cfg: SensingConfig, X0: np.ndarray):
    if cfg.identify == "marker":
        return lambda det, t: det
    from ..sensing import identify as idm

    rho0 = X0[:, L.RHO : L.RHO + 3].copy()
    if cfg.identify in ("nearest", "thesis"):
        rule = idm.NearestRule(rho0, trust_marker_ids=cfg.identify == "thesis")
        return lambda det, t: rule.assign(det)
    tracker = idm.Tracker(idm.TrackerConfig(), rho0)
    return lambda det, t: tracker.assign(det)


def _specific_force(t, X, P, U, dist) -> np.ndarray:
    """a_B = ν̇ + ω × ν − g Rᵀe3 (= Rᵀ(ρ̈ − g e3)) of the true state, from the dynamics."""
    n, nx = X.shape
    dX = np.zeros((n, nx))
    _derivative_all(t, X, P, U, np.zeros((n, L.NA)), dist, dX)
    R = X[:, L.ROT : L.ROT + 9].reshape(n, 3, 3)
    nu = X[:, L.NU : L.NU + 3]
    om = X[:, L.OMEGA : L.OMEGA + 3]
    g = P[:, L.P_G]
    return dX[:, L.NU : L.NU + 3] + np.cross(om, nu) - g[:, None] * R[:, 2, :]


def check_measured(scenario) -> None:
    """Bad sensing input, before the run (ParameterError naming the field and the value)."""
    integ = scenario.integration
    scenario.sensing.validate(integ.dt, integ.duration)
    if integ.control != "zoh":
        raise ParameterError(
            f"integration.control: a measured run holds the controller ('zoh'), got {integ.control!r}"
        )


def run_measured(scenario, analysis: dict | None = None) -> SimResult:
    """Simulate a scenario with ``scenario.sensing`` (module docstring); returns a SimResult with the
    estimates, estimation errors and measurements in ``extra`` (partial with a diagnosis on a fault)."""
    cfg: SensingConfig = scenario.sensing
    check_measured(scenario)
    integ = scenario.integration
    dt = integ.dt
    X, P, _, _, dist = pack(scenario)
    n, nx = X.shape
    ctl = Controller(scenario, analysis, nx=nx)
    hold = int(round(1.0 / cfg.control_rate_hz / dt))
    imu_steps = int(round(1.0 / cfg.imu.rate_hz / dt))
    if hold % imu_steps:
        raise ParameterError(
            f"imu.rate_hz: the control period ({hold} steps) must be a whole number of IMU periods ({imu_steps} steps)"
        )
    ncontrol = int(math.floor(integ.duration / (hold * dt) + _TOL))
    rng = np.random.default_rng(cfg.seed)
    camera = Camera(cfg.localization, n, rng)
    imu = Imu(cfg.imu, n, rng)
    queue = ArrivalQueue()
    identify = _identifier(cfg, X)
    est = {"truth": _Truth, "latest": _Latest, "observer": _Observer}[cfg.estimator]
    est = est(X) if cfg.estimator == "latest" else est(cfg, X) if cfg.estimator == "observer" else est()
    last_seen = np.zeros(n)
    rec = {k: [] for k in ("t", "X", "U", "A", "S", "rho_hat", "nu_hat", "R_hat", "omega_hat")}
    dets: list[Detections] = []
    fault = None
    U = np.zeros((n, L.NU_OUT))
    # recorded: every `every`-th control instant, the last one, and the one before a fault
    every = max(1, int(integ.record_every) // hold)
    pending = None  # the latest control instant's sample when it was not recorded
    for k in range(ncontrol + 1):
        t = k * hold * dt
        e = est.estimate(t, X)
        st = e if isinstance(e, FleetState) else FleetState(*e)
        try:
            cmd = ctl.update(t, st)
            U = cmd.U
        except ControllerFault as exc:
            fault = {"code": exc.code, "what": L.FAULT_NAMES.get(exc.code, str(exc)), "agent": exc.agent,
                     "time": float(t), "step": k * hold}  # fmt: skip
        lost = np.flatnonzero(t - last_seen > cfg.track_timeout_s) if cfg.estimator != "truth" else []
        if fault is None and len(lost):
            i = int(lost[0])
            fault = {"code": L.FAULT_TRACK_LOST, "agent": scenario.agents[i].name, "time": float(t), "step": k * hold,
                     "what": f"{L.FAULT_NAMES[L.FAULT_TRACK_LOST]}: no detection applied since "
                             f"t = {last_seen[i]:.4g} s (sensing.track_timeout_s = {cfg.track_timeout_s:g} s)"}  # fmt: skip
        sample = {"t": t, "X": X.copy(), "U": ctl._U.copy(), "A": ctl._A.copy(), "S": ctl._S[:, REC_S_COLS].copy(),
                  "rho_hat": np.array(st.rho, copy=True), "nu_hat": np.array(st.nu, copy=True),
                  "R_hat": np.array(st.R, copy=True), "omega_hat": np.array(st.omega, copy=True)}  # fmt: skip
        if k % every == 0 or fault is not None or k == ncontrol:
            for name, v in sample.items():
                rec[name].append(v)
            pending = None
        else:
            pending = sample
        if fault is not None or k == ncontrol:
            break
        for j in range(hold // imu_steps):
            t0 = t + j * imu_steps * dt
            t1 = t0 + imu_steps * dt
            rho0 = X[:, L.RHO : L.RHO + 3].copy()
            psi0 = _yaw(X[:, L.ROT : L.ROT + 9].reshape(n, 3, 3))
            steps, code, agent = step_plant(X, P, U, dist, t0, dt, imu_steps)
            if code != 0:
                fault = {"code": int(code), "what": L.FAULT_NAMES[int(code)], "agent": scenario.agents[agent].name,
                         "time": float(t0 + steps * dt), "step": k * hold}  # fmt: skip
                if pending is not None:  # the state the faulted period started from is kept
                    for name, v in pending.items():
                        rec[name].append(v)
                break
            # camera frames captured in [t0, t1): the truth interpolated to the capture time
            rho1 = X[:, L.RHO : L.RHO + 3]
            psi1 = _yaw(X[:, L.ROT : L.ROT + 9].reshape(n, 3, 3))
            for tc in camera.capture_times(t0, t1):
                w = (tc - t0) / (t1 - t0)
                dpsi = np.angle(np.exp(1j * (psi1 - psi0)))
                queue.push(camera.observe(tc, (1 - w) * rho0 + w * rho1, psi0 + w * dpsi))
            gyro, accel = imu.sample(t1, _specific_force(t1, X, P, U, dist), X[:, L.OMEGA : L.OMEGA + 3])
            est.imu(t1, gyro, accel)
            arrived = queue.pop(t1 + _TOL * dt)
            if len(arrived):
                arrived = identify(arrived, t1)
                dets.append(arrived)
                est.correct(arrived)
                if cfg.estimator == "observer":  # a detection outside the observer's gate does not
                    # count: an estimate that lost its agent (every detection rejected) stops the run
                    np.maximum(last_seen, est.obs.last_applied, out=last_seen)
                else:
                    ok = (arrived.id >= 0) & (arrived.id < n)
                    for i in np.unique(arrived.id[ok]):
                        last_seen[i] = max(last_seen[i], arrived.t_capture[ok & (arrived.id == i)].max())
        if fault is not None:
            break
    return _result(scenario, rec, dets, P, fault, analysis or {})


def _result(scenario, rec, dets, P, fault, analysis) -> SimResult:
    a = {k: np.asarray(v) for k, v in rec.items()}
    extra = {}
    vec = ("time", "agent", "component")
    units = {"rho_hat": "m", "nu_hat": "m s-1", "R_hat": "1", "omega_hat": "rad s-1"}
    desc = {
        "rho_hat": "estimated position rho_hat, in I (what the controller used)",
        "nu_hat": "estimated velocity nu_hat, in B",
        "R_hat": "estimated attitude R_hat, rotation matrix from B to I, R_hat[row, col]",
        "omega_hat": "estimated angular velocity omega_hat, in B",
    }
    for name in ("rho_hat", "nu_hat", "omega_hat"):
        extra[name] = (vec, a[name], units[name], desc[name])
    extra["R_hat"] = (("time", "agent", "row", "col"), a["R_hat"], "1", desc["R_hat"])
    err = np.linalg.norm(a["rho_hat"] - a["X"][:, :, L.RHO : L.RHO + 3], axis=-1)
    extra["est_err"] = (("time", "agent"), err, "m", "estimation error |rho_hat - rho|")
    d = Detections.concatenate(dets) if dets else Detections.empty()
    extra["meas_t_capture"] = (
        ("detection",),
        np.asarray(d.t_capture, float),
        "s",
        "capture time of each detection",
    )
    extra["meas_t_arrival"] = (
        ("detection",),
        np.asarray(d.t_arrival, float),
        "s",
        "arrival time of each detection",
    )
    extra["meas_position"] = (("detection", "component"), np.asarray(d.position, float).reshape(-1, 3), "m",
                              "measured position, in I (NED)")  # fmt: skip
    extra["meas_yaw"] = (("detection",), np.asarray(d.yaw, float), "rad", "measured yaw (NaN: none)")
    extra["meas_id"] = (
        ("detection",),
        np.asarray(d.id, np.int64),
        "1",
        "agent index assigned by the identification (-1: none)",
    )
    extra["meas_truth"] = (("detection",), np.asarray(d.truth, np.int64), "1", "agent index really seen")
    if P.shape[1] >= L.NP_HW:
        from ..vehicles.mixer import rotor_thrust_record

        T = np.zeros((len(a["t"]), P.shape[0], 4))
        rotor_thrust_record(a["X"], P, a["U"], T)
        extra["rotor_thrust"] = (
            ("time", "agent", "rotor"),
            T,
            "N",
            "thrust of each rotor (NaN: agent without hardware)",
        )
    return SimResult(scenario=scenario, t=a["t"], X=a["X"], U=a["U"], A=a["A"], S=a["S"], P=P, fault=fault,
                     analysis=analysis, extra=extra)  # fmt: skip


def run_any(scenario, check_first: bool = True, progress=None) -> SimResult:
    """:func:`fleetform.sim.run.run`, or :func:`run_measured` when the scenario has ``sensing``."""
    if getattr(scenario, "sensing", None) is None:
        return run_perfect(scenario, check_first=check_first, progress=progress)
    if check_first:
        check_measured(scenario)
    analysis = check(scenario) if check_first else {}
    return run_measured(scenario, analysis)


def with_sensing(scenario, **kw):
    """The scenario with a SensingConfig built from keyword arguments (tests, studies)."""
    return dataclasses.replace(scenario, sensing=SensingConfig(**kw))
