"""The compiled simulation loop: fixed-step RK4 with the controller evaluated either once per
control period and held (zero-order hold, the default: every step) or at every RK4 stage
("continuous": the exact continuous-time closed loop, used to check Lyapunov identities at
round-off).

Attitude is kept on SO(3) by re-projection: R is integrated as 9 numbers by RK4 (error O(dt⁵)
per step off the manifold) and re-orthonormalised after every step
(:func:`fleetform.geometry.so3.orthonormalize`), which changes R only at round-off.

The coupling law is selected by an integer code (``LAW_CODES``) dispatched in :func:`control`, so
the uncoupled and the coupled laws share this loop and the compiled loop is cached on disk
(numba cannot cache functions that take other compiled functions as arguments).
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from ..control.coupling import coupled_law
from ..control.integral import robust_state_derivative
from ..control.quadrotor import final_sweep, law_uncoupled, sweep0, sweep1, sweep2
from ..geometry.so3 import orthonormalize
from ..geometry.vec import load3, load9, matTvec, norm, store9, sub
from ..reference.formation import agent_reference_position
from ..reference.signals import signal_jet
from ..vehicles import layout as L
from ..vehicles.mixer import rotor_dynamics
from ..vehicles.quadrotor import quadrotor_derivative
from . import simd, simd_coupled
from .frame import frame_at, make_workspace

#: what :func:`agent_after_reference` evaluates for one agent once sweep 0 is in S
PART_SWEEP1 = 1  # sweep 1 of a coupled law
PART_SWEEP2 = 2  # sweep 2 of a coupled law
PART_FINAL = 3  # the final sweep (attitude loop)


@njit
def agent_reference(i, t, X, P, shapes, rho_f_jet, Rf_jet, p_jet, S, A):
    """Sweep 0 of agent i (reference and errors); returns its fault code, also set in A_STATUS."""
    code = sweep0(i, t, X, P, shapes, rho_f_jet, Rf_jet, p_jet, S)
    if code != 0:
        A[i, L.A_STATUS] = code
    return code


@njit
def agent_after_reference(part, i, X, P, Rf_jet, wf_jet, S, U, A):
    """One agent's share of the controller after sweep 0 (``part``: PART_*); returns its fault code.
    Each sweep appears once, so each literal ``part`` compiles one sweep (compile time)."""
    if part == PART_SWEEP1:
        sweep1(i, X, P, Rf_jet, wf_jet, S)
        return 0
    if part == PART_SWEEP2:
        sweep2(i, X, P, Rf_jet, wf_jet, S)
        return 0
    return final_sweep(i, X, P, Rf_jet, S, U, A)


@njit
def reference_fleet(t, X, P, shapes, rho_f_jet, Rf_jet, ws, S, A):
    """Sweep 0 of every agent; returns (first fault code, its agent) or (0, −1). Every agent is
    evaluated even if one faults."""
    first = 0
    agent = -1
    p_jet = ws[5]
    for i in range(X.shape[0]):
        code = agent_reference(i, t, X, P, shapes, rho_f_jet, Rf_jet, p_jet, S, A)
        if code != 0 and first == 0:
            first = code
            agent = i
    return first, agent


@njit
def after_reference_fleet(part, X, P, Rf_jet, wf_jet, S, U, A):
    """``part`` (PART_*) of the controller for every agent; returns (first fault code, its agent)
    or (0, −1). Every agent is evaluated even if one faults."""
    first = 0
    agent = -1
    for i in range(X.shape[0]):
        code = agent_after_reference(part, i, X, P, Rf_jet, wf_jet, S, U, A)
        if code != 0 and first == 0:
            first = code
            agent = i
    return first, agent


@njit
def uncoupled_law_fleet(P, S, order):
    """The single-agent law (4.11) of order ``order`` for every agent (law ``none``)."""
    for i in range(S.shape[0]):
        law_uncoupled(i, P, S, order)


@njit
def controller_uncoupled(X, P, Rf_jet, wf_jet, S, U, A):
    """All agents with the single-agent law (4.11) (no coupling: law ``none``), after sweep 0: the
    sweeps of :func:`controller_coupled` with the law of each agent alone; per agent the same
    arithmetic in the same order as law, sweep 1, law, sweep 2, law, final sweep in turn."""
    uncoupled_law_fleet(P, S, 0)
    after_reference_fleet(PART_SWEEP1, X, P, Rf_jet, wf_jet, S, U, A)
    uncoupled_law_fleet(P, S, 1)
    after_reference_fleet(PART_SWEEP2, X, P, Rf_jet, wf_jet, S, U, A)
    uncoupled_law_fleet(P, S, 2)
    return after_reference_fleet(PART_FINAL, X, P, Rf_jet, wf_jet, S, U, A)


@njit
def controller_coupled(law_code, X, P, Rf_jet, wf_jet, law, S, U, A):
    """All agents with a coupling law (``thesis`` or ``consensus``), after sweep 0: every û_i
    depends on other agents' errors, so each sweep runs over the whole fleet before the law maps
    the errors of that order to û^(k) (docs/thesis-errata.md: all f, then all ḟ, then all jerks)."""
    coupled_law(law_code, law, P, S, 0)
    after_reference_fleet(PART_SWEEP1, X, P, Rf_jet, wf_jet, S, U, A)
    coupled_law(law_code, law, P, S, 1)
    after_reference_fleet(PART_SWEEP2, X, P, Rf_jet, wf_jet, S, U, A)
    coupled_law(law_code, law, P, S, 2)
    return after_reference_fleet(PART_FINAL, X, P, Rf_jet, wf_jet, S, U, A)


@njit
def control_after_reference(law_code, X, P, Rf_jet, wf_jet, law, S, U, A):
    """The coupling law, position and attitude loops of every agent once sweep 0 (reference and
    errors) is in S; shared by the formation reference (:func:`control`) and an external one
    (:func:`fleetform.reference.external.control_external`)."""
    if law_code == 0:
        return controller_uncoupled(X, P, Rf_jet, wf_jet, S, U, A)
    return controller_coupled(law_code, X, P, Rf_jet, wf_jet, law, S, U, A)


@njit
def control(law_code, t, X, P, form, shapes, law, ws, S, U, A):
    """Evaluate the controller of every agent with the coupling law ``law_code`` (LAW_CODES);
    ``law`` is the tuple of :func:`fleetform.coupling.pack.pack_law`. Returns (fault code, agent)
    of the first faulting agent, or (0, −1); every agent of a stage is evaluated even if one faults
    (a fault in sweep 0 stops before the law)."""
    rho_f_jet, Rf_jet, wf_jet, _ = frame_at(form, ws, t)
    code, agent = reference_fleet(t, X, P, shapes, rho_f_jet, Rf_jet, ws, S, A)
    if code != 0:
        return code, agent
    return control_after_reference(law_code, X, P, Rf_jet, wf_jet, law, S, U, A)


@njit
def diverged_between_controls(t, X, P, form, shapes, ws, A):
    """Between two evaluations of a held controller: the first agent whose position error
    ‖R_fᵀ(ρ_r − ρ)‖ at time t reaches its limit P_EMAX (its A_STATUS set to FAULT_DIVERGED), else −1.
    The same test as the controller's, so a divergence is noticed at the step it happens."""
    rho_f_jet, Rf_jet, wf_jet, p_jet = frame_at(form, ws, t)
    Rf = load9(Rf_jet[0], 0)
    for i in range(X.shape[0]):
        signal_jet(shapes[i], t, 0, p_jet)
        rho_r = agent_reference_position(rho_f_jet, Rf_jet, p_jet, 0)
        if not (norm(matTvec(Rf, sub(rho_r, load3(X[i], L.RHO)))) < P[i, L.P_EMAX]):
            A[i, L.A_STATUS] = L.FAULT_DIVERGED
            return i
    return -1


@njit
def _disturbance(dist, i, t):
    """External force (I) and torque (B) on agent i at time t: active on t_on ≤ t < t_off."""
    d = dist[i]
    if d[6] <= t < d[7]:
        return (d[0], d[1], d[2]), (d[3], d[4], d[5])
    return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)


@njit  # called, not inlined: rk4_agent's four stages share one compiled copy (compile time)
def _agent_derivative(x, P_i, f, tau, F_ext, tau_ext, a, dx):
    """(4.1) for one agent's row (the dissipation rate from its diagnostics ``a``) and the optional
    appended state blocks when the state has them: the rotors with the mixer, the on-board
    saturation and the motor lag (vehicles/mixer.py), which turn the commanded (f, τ) into the
    delivered wrench, and the integrator of the integral action (control/integral.py)."""
    nx = x.shape[0]
    if nx > L.NX:  # appended state blocks: zero unless their feature writes them
        for j in range(L.NX, nx):
            dx[j] = 0.0
        if nx >= L.NX_HW and P_i[L.P_HW] != 0.0:  # rotors, mixer, saturation, motor lag
            f, tau = rotor_dynamics(x, P_i, f, tau, dx)
    quadrotor_derivative(x, P_i, f, tau, F_ext, tau_ext, a[L.A_DISS], dx)
    if nx > L.NX:
        robust_state_derivative(x, P_i, a, dx)


@njit
def _derivative_all(t, X, P, U, A, dist, dX):
    n = X.shape[0]
    for i in range(n):
        F_ext, tau_ext = _disturbance(dist, i, t)
        _agent_derivative(X[i], P[i], U[i, L.U_F], (U[i, 1], U[i, 2], U[i, 3]), F_ext, tau_ext, A[i], dX[i])


@njit
def rk4_agent(i, t, dt, X, P, U, A, dist, k1, k2, k3, k4, Xs):
    """One RK4 step of agent i with its inputs U[i] held (zero-order hold), re-projected onto SO(3);
    returns False if the new state is not finite. The arithmetic of the fleet-wide stages."""
    nx = X.shape[1]
    F_ext, tau_ext = _disturbance(dist, i, t)
    f = U[i, L.U_F]
    tau = (U[i, 1], U[i, 2], U[i, 3])
    x = X[i]
    xs = Xs[i]
    _agent_derivative(x, P[i], f, tau, F_ext, tau_ext, A[i], k1[i])
    for j in range(nx):
        xs[j] = x[j] + 0.5 * dt * k1[i, j]
    F_ext, tau_ext = _disturbance(dist, i, t + 0.5 * dt)
    _agent_derivative(xs, P[i], f, tau, F_ext, tau_ext, A[i], k2[i])
    for j in range(nx):
        xs[j] = x[j] + 0.5 * dt * k2[i, j]
    _agent_derivative(xs, P[i], f, tau, F_ext, tau_ext, A[i], k3[i])
    for j in range(nx):
        xs[j] = x[j] + dt * k3[i, j]
    F_ext, tau_ext = _disturbance(dist, i, t + dt)
    _agent_derivative(xs, P[i], f, tau, F_ext, tau_ext, A[i], k4[i])
    for j in range(nx):
        x[j] += dt / 6.0 * (k1[i, j] + 2.0 * k2[i, j] + 2.0 * k3[i, j] + k4[i, j])
    store9(x, L.ROT, orthonormalize(load9(x, L.ROT)))
    s = 0.0
    for j in range(nx):
        s += x[j]
    return np.isfinite(s)


@njit
def rk4_fleet(t, dt, X, P, U, A, dist, k1, k2, k3, k4, Xs, ok):
    """One RK4 step of every agent with held inputs (agents are independent in the dynamics, so
    each agent's four stages run back to back, in cache); returns the first agent with a
    non-finite state or −1."""
    bad = -1
    for i in range(X.shape[0]):
        if not rk4_agent(i, t, dt, X, P, U, A, dist, k1, k2, k3, k4, Xs) and bad < 0:
            bad = i
    return bad


@njit
def _record(nrec, t, X, U, A, S, S_cols, Xrec, Urec, Arec, Srec, trec):
    """Append one sample to the record arrays (if there is room); returns the new count."""
    if nrec < trec.shape[0] and (nrec == 0 or trec[nrec - 1] != t):
        trec[nrec] = t
        Xrec[nrec] = X
        Urec[nrec] = U
        Arec[nrec] = A
        for i in range(X.shape[0]):
            for c in range(S_cols.shape[0]):
                Srec[nrec, i, c] = S[i, S_cols[c]]
        nrec += 1
    return nrec


@njit(nogil=True)  # agent blocks of an uncoupled fleet run in threads side by side (sim/blocks.py)
def simulate(
    law_code, X, P, form, shapes, law, dist, t0, dt, nsteps, hold, continuous, record_every,
    S_cols, Xrec, Urec, Arec, Srec, trec, first=0, last=-1, nrec=0,
):  # fmt: skip
    """Integrate RK4 steps ``first`` … ``last`` − 1 of a run of ``nsteps`` steps from t0, with the
    state X at step ``first`` (modified in place); ``last = -1`` means nsteps. A run may be done
    in chunks (for progress reports) whose boundaries are multiples of ``hold``; the results are
    those of one call.

    hold: controller period in steps (ZOH); continuous: evaluate the controller at every RK4
    stage instead. Every ``record_every`` steps (and at steps 0 and nsteps) the state, the
    inputs, the diagnostics and the scratch columns ``S_cols`` are written to the record arrays,
    after the ``nrec`` records already there.
    Returns (steps_done, fault_code, fault_agent, fault_time, records_written).
    """
    if last < 0:
        last = nsteps
    n = X.shape[0]
    nx = X.shape[1]
    ws = make_workspace(n)
    S = np.zeros((n, L.NS))
    U = np.zeros((n, L.NU_OUT))
    A = np.zeros((n, L.NA))
    ok = np.ones(n, dtype=np.bool_)
    k1 = np.empty((n, nx))
    k2 = np.empty((n, nx))
    k3 = np.empty((n, nx))
    k4 = np.empty((n, nx))
    Xs = np.empty((n, nx))
    t = t0 + first * dt
    fast = simd.eligible(law_code, X, P, shapes, dist, hold, continuous)
    coupled_fast = simd_coupled.eligible(law_code, X, P, shapes, dist, hold, continuous)
    Xn = np.empty_like(X) if fast or coupled_fast else X  # the SIMD paths' second state buffer
    pf = simd.shape_vectors(shapes, t0, ws) if fast or coupled_fast else np.empty(0)
    C = np.empty(n * simd_coupled.NC if coupled_fast else 0)  # the coupled SIMD path's carry rows
    # and its agent blocks on numba's threads (law[0][2], coupling/pack.py; BLOCK_MIN agents at least)
    blocks = max(1, min(int(law[0][2]), n // simd_coupled.BLOCK_MIN))
    general_at = -1  # a step that the agent-SIMD path stopped at: the general loop takes it
    step = first - 1
    while step < last:
        step += 1
        t = t0 + step * dt
        if step == last and last != nsteps:
            break  # the next chunk starts here
        if (fast or coupled_fast) and step != general_at and step % record_every != 0 and step != nsteps:
            # unrecorded steps: the agent-SIMD paths (bit-identical, sim/simd.py and
            # sim/simd_coupled.py); recorded ones and a step where any agent would fault: the general loop
            stop = min(last, (step // record_every + 1) * record_every)
            if fast:
                reached = simd.advance(X, Xn, P, form, pf, t0, dt, step, stop, ws)
            else:
                reached = simd_coupled.advance(
                    law_code, law, X, Xn, P, form, pf, t0, dt, step, stop, ws, S, C, blocks
                )
            if reached < stop:
                general_at = reached
            step = reached - 1
            continue
        if continuous or step % hold == 0:
            code, agent = control(law_code, t, X, P, form, shapes, law, ws, S, U, A)
            if code != 0:
                # keep the faulted sample: the state and what the controller computed from it
                nrec = _record(nrec, t, X, U, A, S, S_cols, Xrec, Urec, Arec, Srec, trec)
                return step, code, agent, t, nrec
        elif step > first:  # a held controller: the state is still checked at every step
            agent = diverged_between_controls(t, X, P, form, shapes, ws, A)
            if agent >= 0:
                nrec = _record(nrec, t, X, U, A, S, S_cols, Xrec, Urec, Arec, Srec, trec)
                return step, L.FAULT_DIVERGED, agent, t, nrec
        if step % record_every == 0 or step == nsteps:
            nrec = _record(nrec, t, X, U, A, S, S_cols, Xrec, Urec, Arec, Srec, trec)
        if step == nsteps:
            break
        if not continuous:  # --- RK4 with the inputs held: agent by agent ---
            bad = rk4_fleet(t, dt, X, P, U, A, dist, k1, k2, k3, k4, Xs, ok)
            if bad >= 0:
                return step + 1, L.FAULT_NAN, bad, t + dt, nrec
            continue
        # --- RK4 with the controller at every stage ---
        _derivative_all(t, X, P, U, A, dist, k1)
        for i in range(n):
            for j in range(nx):
                Xs[i, j] = X[i, j] + 0.5 * dt * k1[i, j]
        if continuous:
            code, agent = control(law_code, t + 0.5 * dt, Xs, P, form, shapes, law, ws, S, U, A)
            if code != 0:
                return step, code, agent, t, nrec
        _derivative_all(t + 0.5 * dt, Xs, P, U, A, dist, k2)
        for i in range(n):
            for j in range(nx):
                Xs[i, j] = X[i, j] + 0.5 * dt * k2[i, j]
        if continuous:
            code, agent = control(law_code, t + 0.5 * dt, Xs, P, form, shapes, law, ws, S, U, A)
            if code != 0:
                return step, code, agent, t, nrec
        _derivative_all(t + 0.5 * dt, Xs, P, U, A, dist, k3)
        for i in range(n):
            for j in range(nx):
                Xs[i, j] = X[i, j] + dt * k3[i, j]
        if continuous:
            code, agent = control(law_code, t + dt, Xs, P, form, shapes, law, ws, S, U, A)
            if code != 0:
                return step, code, agent, t, nrec
        _derivative_all(t + dt, Xs, P, U, A, dist, k4)
        bad = -1
        for i in range(n):
            for j in range(nx):
                X[i, j] += dt / 6.0 * (k1[i, j] + 2.0 * k2[i, j] + 2.0 * k3[i, j] + k4[i, j])
            store9(X[i], L.ROT, orthonormalize(load9(X[i], L.ROT)))
            s = 0.0
            for j in range(nx):
                s += X[i, j]
            if not np.isfinite(s) and bad < 0:
                bad = i
        if bad >= 0:
            return step + 1, L.FAULT_NAN, bad, t + dt, nrec
    return last, 0, -1, t, nrec


@njit
def _reference_inputs(t, P, form, shapes, ws, S, U, A):
    """U = (f_r, τ_r) of every agent at time t (the flatness feed-forward, (4.42), (4.50))."""
    rho_f_jet, Rf_jet, wf_jet, p_jet = frame_at(form, ws, t)
    n = P.shape[0]
    X = np.zeros((n, L.NX))
    for i in range(n):
        # sweep 0 through the general loop's compiled agent_reference, not inlined a second time
        # (this function then compiled in ≈ 40 s on its own)
        agent_reference(i, t, X, P, shapes, rho_f_jet, Rf_jet, p_jet, S, A)
        U[i, 0] = S[i, L.S_F_R]
        for k in range(3):
            U[i, 1 + k] = S[i, L.S_TAU_R + k]


@njit
def open_loop_reference(X, P, form, shapes, t0, dt, nsteps):
    """Integrate (4.2) open loop with the flatness inputs f_r(t), τ_r(t) from state X (in place),
    evaluated at every RK4 stage. Returns the largest ‖ρ − ρ_r‖ (m) seen at the steps, per agent.

    Starting from the reference state this reproduces ρ_r(t) to integration accuracy iff the
    flatness map (4.42)–(4.55) is right: the round trip of the thesis's feasibility claim."""
    n, nx = X.shape
    ws = make_workspace()
    S = np.zeros((n, L.NS))
    U = np.zeros((n, L.NU_OUT))
    A = np.zeros((n, L.NA))
    dist = np.zeros((n, 8))
    ks = np.empty((4, n, nx))
    Xs = np.empty((n, nx))
    err = np.zeros(n)
    c = (0.0, 0.5, 0.5, 1.0)
    for step in range(nsteps):
        t = t0 + step * dt
        for s in range(4):
            for i in range(n):
                for j in range(nx):
                    Xs[i, j] = X[i, j] + (c[s] * dt * ks[s - 1, i, j] if s > 0 else 0.0)
            _reference_inputs(t + c[s] * dt, P, form, shapes, ws, S, U, A)
            _derivative_all(t + c[s] * dt, Xs, P, U, A, dist, ks[s])
        for i in range(n):
            for j in range(nx):
                X[i, j] += dt / 6.0 * (ks[0, i, j] + 2.0 * ks[1, i, j] + 2.0 * ks[2, i, j] + ks[3, i, j])
            store9(X[i], L.ROT, orthonormalize(load9(X[i], L.ROT)))
        _reference_inputs(t + dt, P, form, shapes, ws, S, U, A)
        for i in range(n):
            e = 0.0
            for k in range(3):
                e += (X[i, L.RHO + k] - S[i, L.S_RHO_R + k]) ** 2
            err[i] = max(err[i], np.sqrt(e))
    return err
