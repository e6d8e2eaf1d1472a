"""A run with the safety filter (:mod:`fleetform.control.safety`): the controller is evaluated in
stages (:mod:`fleetform.sim.staged`) and the filter replaces û, û̇, û̈ of every agent between them;
the RK4 step (agent by agent, inputs held) and the records use the compiled functions of :mod:`fleetform.sim.integrate`.

Cost: one Python-level controller evaluation per control period (zero-order hold only) with an
OSQP solve when some pair constraint would be violated, instead of the compiled loop; a few ms per
step for a handful of agents (docs/robust.md, "Cost") against microseconds. The default path is
untouched.
"""

from __future__ import annotations

import numpy as np

from ..control.safety import FilterInfeasible
from ..vehicles import layout as L
from .integrate import _record, make_workspace, rk4_fleet
from .staged import stage


def _jets(ws, S, X, law_stage):
    """R_f jets (3 × (3, 3)), ω_f, ω̇_f, and the actual ρ jets of every agent known after stage
    ``law_stage`` (0: ρ, ρ̇; 1: + ρ̈; 2: + ρ⃛), and the reference jets ρ̈_r, ρ⃛_r, ρ_r⁽⁴⁾."""
    Rf = [ws[2][k].reshape(3, 3) for k in range(3)]
    wf, wfd = ws[3][0], ws[3][1]
    n = X.shape[0]
    R = X[:, L.ROT : L.ROT + 9].reshape(n, 3, 3)
    rho = [X[:, L.RHO : L.RHO + 3], np.einsum("nab,nb->na", R, X[:, L.NU : L.NU + 3])]
    rr = [S[:, L.S_RHO_R + 3 * k : L.S_RHO_R + 3 * k + 3] for k in range(2, 5)]
    if law_stage >= 1:  # ρ̈ = ρ̈_r − R_f a
        a = S[:, L.S_A : L.S_A + 3]
        rho.append(rr[0] - a @ Rf[0].T)
    if law_stage >= 2:  # ρ⃛ = ρ⃛_r − Ṙ_f a − R_f ȧ, ȧ = ν̈_e + ω̇_f × ν_e + ω_f × ν̇_e
        nu_e = [S[:, L.S_NU_E + 3 * k : L.S_NU_E + 3 * k + 3] for k in range(3)]
        ad = nu_e[2] + np.cross(wfd, nu_e[0]) + np.cross(wf, nu_e[1])
        rho.append(rr[1] - a @ Rf[1].T - ad @ Rf[0].T)
    return Rf, rho, rr


def filtered_control(qp, law_code, t, X, P, form, shapes, law, ws, S, U, A):
    """The controller with the safety filter between the stages; returns (code, agent)."""
    code, agent = stage(0, law_code, t, X, P, form, shapes, law, ws, S, U, A)
    if code:
        return code, agent
    nominal = [S[:, L.S_U : L.S_U + 3].copy()]
    Rf, rho, rr = _jets(ws, S, X, 0)
    S[:, L.S_U : L.S_U + 3] = qp.solve(t, nominal[0], Rf, rho, rr)
    for k in (1, 2):
        stage(k, law_code, t, X, P, form, shapes, law, ws, S, U, A)
        nominal.append(S[:, L.S_U + 3 * k : L.S_U + 3 * k + 3].copy())
        Rf, rho, rr = _jets(ws, S, X, k)
        S[:, L.S_U + 3 * k : L.S_U + 3 * k + 3] = qp.rate(k, nominal, Rf, rho, rr)
    A[:, L.A_FILTER] = qp.set_index  # 0: û unchanged; else the index of the agent's active set
    return stage(3, law_code, t, X, P, form, shapes, law, ws, S, U, A)


def simulate_filtered(qp, law_code, X, P, form, shapes, law, dist, dt, nsteps, hold, record_every,
                      S_cols, Xrec, Urec, Arec, Srec, trec):  # fmt: skip
    """RK4 with the filtered controller under zero-order hold (the filter's activity and active-set
    index are recorded in A[:, A_FILTER]). Returns (steps, code, agent, time, records, diagnosis or None)."""
    n, nx = X.shape
    ws = make_workspace()
    S = np.zeros((n, L.NS))
    U = np.zeros((n, L.NU_OUT))
    A = np.zeros((n, L.NA))
    ks = [np.empty((n, nx)) for _ in range(4)]
    Xs = np.empty((n, nx))
    ok = np.ones(n, dtype=np.bool_)
    nrec = 0
    for step in range(nsteps + 1):
        t = step * dt
        if step % hold == 0:
            try:
                code, agent = filtered_control(qp, law_code, t, X, P, form, shapes, law, ws, S, U, A)
            except FilterInfeasible as exc:
                nrec = _record(nrec, t, X, U, A, S, S_cols, Xrec, Urec, Arec, Srec, trec)
                names = list(qp.names)
                agent = names.index(exc.pair[0]) if exc.pair else -1
                return step, L.FAULT_QP_INFEASIBLE, agent, t, nrec, str(exc)
            if code:
                nrec = _record(nrec, t, X, U, A, S, S_cols, Xrec, Urec, Arec, Srec, trec)
                return step, code, agent, t, nrec, None
        if step % record_every == 0 or step == nsteps:
            nrec = _record(nrec, t, X, U, A, S, S_cols, Xrec, Urec, Arec, Srec, trec)
        if step == nsteps:
            break
        bad = rk4_fleet(t, dt, X, P, U, A, dist, *ks, Xs, ok)  # the compiled loop's RK4 step
        if bad >= 0:
            return step + 1, L.FAULT_NAN, bad, t + dt, nrec, None
    return nsteps, 0, -1, nsteps * dt, nrec, None
