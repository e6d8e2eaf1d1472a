"""Fixed-step RK4 of the closed loop (3.9) + controller, batched over agents.

The controller is evaluated at every RK4 stage (the continuous-time closed loop): the recorded
heading Lyapunov function (2.58) and the dissipation ∫c_ω ω_e² dt carried in the state then satisfy
V(t) − V(0) + W(t) = 0 up to the integrator's truncation error (docs/unicycle.md).

Faults (codes in :data:`fleetform.unicycle.control.FAULT_NAMES`) stop the loop at the step where
they are first seen; everything recorded before is returned, together with the step, time, agent
and offending value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .control import (
    FAULT_DIVERGED,
    FAULT_NONE,
    FAULT_NONFINITE,
    FAULT_SINGULAR_V,
    NX,
    X_V,
    Evaluation,
    Plan,
    evaluate,
    reference_grid,
)

__all__ = ["RECORDED", "Trace", "integrate"]

#: Evaluation fields recorded at every record step (time, agent) or (time,)
RECORDED = (
    "rho_r", "phi_r", "v_r", "omega_r", "f_r", "tau_r", "rho_e", "nu_e", "rho_e_point", "nu_e_point", "u",
    "U_t", "f_cmd", "tau_cmd", "f", "tau", "F_L", "F_R", "F_L_cmd", "F_R_cmd", "saturated", "phi_e",
    "omega_e", "omega_d", "V_heading",
)  # fmt: skip


@dataclass
class Trace:
    """Recorded run: t (T,), X (T, n, NX), per-agent records (T, n) (complex for planar vectors),
    the formation centre rho_f (T,) complex and heading phi_f (T,); fault dict or None; the
    saturation bookkeeping sat_steps (n,) (steps with a clipped wheel force) and the peak demanded
    wheel force peak_cmd (n,) over all evaluations (N)."""

    t: np.ndarray
    X: np.ndarray
    rec: dict
    rho_f: np.ndarray
    phi_f: np.ndarray
    fault: dict | None
    steps: int
    sat_steps: np.ndarray
    sat_first: np.ndarray
    peak_cmd: np.ndarray
    peak_cmd_time: np.ndarray


def _record(buf: dict, k: int, ev: Evaluation, X: np.ndarray, t: float, tbuf, Xbuf, rf, pf) -> None:
    tbuf[k] = t
    Xbuf[k] = X
    rf[k] = ev.rho_f
    pf[k] = ev.phi_f
    for name in RECORDED:
        buf[name][k] = getattr(ev, name)


def integrate(P: Plan, X0: np.ndarray, dt: float, nsteps: int, record_every: int) -> Trace:
    """Integrate from X0 (n, NX) at t = 0 for nsteps steps of dt (s); record every record_every-th
    step (and the last one reached)."""
    n = P.n
    nrec = nsteps // record_every + 2
    tbuf = np.zeros(nrec)
    Xbuf = np.zeros((nrec, n, NX))
    rf = np.zeros(nrec, dtype=complex)
    pf = np.zeros(nrec)
    grid = reference_grid(P, 0.5 * dt * np.arange(2 * nsteps + 1))  # steps and RK4 half steps
    ev0 = evaluate(P, 0.0, X0, grid.at(0))
    buf = {}
    for name in RECORDED:
        a = np.asarray(getattr(ev0, name))
        buf[name] = np.zeros((nrec, n), dtype=a.dtype)
    sat_steps = np.zeros(n, dtype=int)
    sat_first = np.full(n, np.nan)
    peak = np.zeros(n)
    peak_t = np.zeros(n)
    X = X0.copy()
    k = 0
    fault = None
    step = 0
    t = 0.0
    ev = ev0
    while True:
        t = step * dt
        if step > 0:
            ev = evaluate(P, t, X, grid.at(2 * step))
        code, agent, value = ev.fault, ev.fault_agent, ev.fault_value
        if code == FAULT_NONE:
            err = np.abs(ev.rho_e)
            if not np.all(err <= P.e_max):
                code, agent, value = FAULT_DIVERGED, int(np.argmax(~(err <= P.e_max))), float(np.max(err))
        demand = np.maximum(np.abs(ev.F_L_cmd), np.abs(ev.F_R_cmd))
        new_peak = demand > peak
        peak = np.where(new_peak, demand, peak)
        peak_t = np.where(new_peak, t, peak_t)
        if code != FAULT_NONE:
            if code != FAULT_DIVERGED and np.all(np.isfinite(X)):
                _record(buf, k, ev, X, t, tbuf, Xbuf, rf, pf)
                k += 1
            fault = {"code": int(code), "agent": int(agent), "time": float(t), "step": int(step),
                     "value": float(value)}  # fmt: skip
            break
        sat_steps += ev.saturated
        sat_first = np.where(ev.saturated & np.isnan(sat_first), t, sat_first)
        if step % record_every == 0 or step == nsteps:
            _record(buf, k, ev, X, t, tbuf, Xbuf, rf, pf)
            k += 1
        if step == nsteps:
            break
        # RK4, the controller at every stage (stage faults surface at the next step's evaluation)
        k1 = ev.dX
        mid = grid.at(2 * step + 1)
        k2 = evaluate(P, t + 0.5 * dt, X + 0.5 * dt * k1, mid).dX
        k3 = evaluate(P, t + 0.5 * dt, X + 0.5 * dt * k2, mid).dX
        k4 = evaluate(P, t + dt, X + dt * k3, grid.at(2 * step + 2)).dX
        X_old = X
        X = X + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        step += 1
        if P.backstepping:  # v crossed 0 within the step: the singular ω_d = q₂/v was passed
            crossed = np.flatnonzero(np.sign(X[:, X_V]) != np.sign(X_old[:, X_V]))
            if crossed.size:
                fault = {"code": FAULT_SINGULAR_V, "agent": int(crossed[0]), "time": float(step * dt),
                         "step": int(step), "value": float(X[crossed[0], X_V])}  # fmt: skip
                break
        if not np.all(np.isfinite(X)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(X), axis=1))[0])
            fault = {
                "code": FAULT_NONFINITE,
                "agent": bad,
                "time": float(step * dt),
                "step": int(step),
                "value": float("nan"),
            }
            break
    return Trace(
        t=tbuf[:k], X=Xbuf[:k], rec={name: a[:k] for name, a in buf.items()}, rho_f=rf[:k], phi_f=pf[:k],
        fault=fault, steps=step, sat_steps=sat_steps, sat_first=sat_first, peak_cmd=peak, peak_cmd_time=peak_t,
    )  # fmt: skip
