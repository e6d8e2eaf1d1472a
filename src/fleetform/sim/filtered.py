"""A run with the safety filter (:mod:`fleetform.control.safety`): the controller is evaluated in
stages (:mod:`fleetform.sim.staged`) and the filter replaces û, û̇, û̈ of every agent between them;
the RK4 step (agent by agent, inputs held) and the records use the compiled functions of :mod:`fleetform.sim.integrate`.

Cost: one Python-level controller evaluation per control period (zero-order hold only) with an
OSQP solve when some pair constraint would be violated, instead of the compiled loop; a few ms per
step for a handful of agents (docs/robust.md, "Cost") against microseconds. A period whose nominal
û already meets every row and bound with a margin (:func:`nominal_is_clear`, compiled) skips the
filter's Python (≈ 1 ms of a 4-agent step) with the same bits: the filter would leave û unchanged.
The default path is untouched.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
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


#: relative margin of :func:`nominal_is_clear`: far above the rounding by which its sums differ
#: from the filter's numpy sums (a few ulps), far below anything a configuration can set
CLEAR_MARGIN = 1e-9
#: fleets above this size give :func:`nominal_is_clear` the candidate pairs of a k-d tree (O(n log n))
#: instead of letting it test all n(n − 1)/2 (at 512 agents ≈ 0.13 M pairs, ≈ 0.2 ms a period)
CLEAR_ALL_PAIRS_MAX = 512


def clear_candidates(X, horizon):
    """The pairs (k, 2) that :func:`nominal_is_clear` tests above CLEAR_ALL_PAIRS_MAX agents: the
    k-d tree's pairs closer than the horizon widened by 10⁻⁶, a superset of the filter's own pairs
    (its tree's radius is widened by 10⁻⁹: safety.py, _pairs); none at or below it (every pair is
    tested there)."""
    if X.shape[0] <= CLEAR_ALL_PAIRS_MAX:
        return np.zeros((0, 2), dtype=np.int64)
    from scipy.spatial import cKDTree

    pairs = cKDTree(X[:, L.RHO : L.RHO + 3]).query_pairs(horizon * (1.0 + 1e-6), output_type="ndarray")
    return np.ascontiguousarray(pairs.reshape(-1, 2), dtype=np.int64)


@njit(inline="always")
def _pair_clear(X, S, rd, Rf, Q, k0, k1, h2, i, j):
    """The test of :func:`nominal_is_clear` for the pair (i, j): True if it is farther apart than
    the (widened) horizon, or outside its region with its row met by the margin."""
    m = CLEAR_MARGIN
    d0, d1, d2 = (
        X[i, L.RHO] - X[j, L.RHO],
        X[i, L.RHO + 1] - X[j, L.RHO + 1],
        X[i, L.RHO + 2] - X[j, L.RHO + 2],
    )
    if not (d0 * d0 + d1 * d1 + d2 * d2 < h2):
        return True
    e0, e1, e2 = rd[i, 0] - rd[j, 0], rd[i, 1] - rd[j, 1], rd[i, 2] - rd[j, 2]  # ḋ
    o = L.S_RHO_R + 6  # ρ̈_r
    r0, r1, r2 = S[i, o] - S[j, o], S[i, o + 1] - S[j, o + 1], S[i, o + 2] - S[j, o + 2]
    q0 = Q[0, 0] * d0 + Q[0, 1] * d1 + Q[0, 2] * d2  # Q d
    q1 = Q[1, 0] * d0 + Q[1, 1] * d1 + Q[1, 2] * d2
    q2 = Q[2, 0] * d0 + Q[2, 1] * d1 + Q[2, 2] * d2
    dQd = d0 * q0 + d1 * q1 + d2 * q2
    B = dQd - 1.0
    if not (B > m * (dQd + 1.0)):
        return False  # inside (or at) the region: the filter stops the run there
    eQe = (e0 * (Q[0, 0] * e0 + Q[0, 1] * e1 + Q[0, 2] * e2) + e1 * (Q[1, 0] * e0 + Q[1, 1] * e1 + Q[1, 2] * e2)
           + e2 * (Q[2, 0] * e0 + Q[2, 1] * e1 + Q[2, 2] * e2))  # fmt: skip
    dQr = q0 * r0 + q1 * r1 + q2 * r2
    dQe = q0 * e0 + q1 * e1 + q2 * e2
    gi = 0.0
    gj = 0.0
    for c in range(3):  # a = 2 R_fᵀ Q d
        ac = 2.0 * (Rf[0, c] * q0 + Rf[1, c] * q1 + Rf[2, c] * q2)
        gi += ac * S[i, L.S_U + c]
        gj += ac * S[j, L.S_U + c]
    beta = 2.0 * eQe + 2.0 * dQr + 2.0 * k1 * dQe + k0 * B
    scale = 2.0 * abs(eQe) + 2.0 * abs(dQr) + 2.0 * k1 * abs(dQe) + k0 * abs(B) + abs(gi) + abs(gj)
    return gi - gj < beta - m * scale


@njit
def nominal_is_clear(X, S, Rf, Q, k0, k1, horizon, ubar, pairs):
    """True if the nominal û (S[:, S_U], in F) of sweep 0 meets, with the relative margin
    CLEAR_MARGIN, every condition under which :meth:`fleetform.control.safety.SafetyQP.solve`
    returns it unchanged with no active row: every pair closer than the horizon (a superset of the
    filter's pairs) outside its region (B = dᵀQd − 1 > 0), its row a_ijᵀ(û_i − û_j) ≤ β_ij
    (safety.py's a, β with ρ̇ = Rν and r̈ = ρ̈_{i,r} − ρ̈_{j,r}), and ‖û_i‖ within the thrust bound.
    False (NaN included) leaves the decision to the filter itself.

    X (n, nx), S (n, NS) after stage 0; Rf (3, 3) R_f; Q (3, 3); ubar (n,); pairs: above
    CLEAR_ALL_PAIRS_MAX agents the pairs (k, 2) to test (:func:`clear_candidates`), else unread:
    every pair is tested."""
    n = X.shape[0]
    for i in range(n):
        u0, u1, u2 = S[i, L.S_U], S[i, L.S_U + 1], S[i, L.S_U + 2]
        if not (np.sqrt(u0 * u0 + u1 * u1 + u2 * u2) < ubar[i] * (1.0 + 1e-6) * (1.0 - CLEAR_MARGIN)):
            return False
    rd = np.empty((n, 3))  # ρ̇_i = R_i ν_i
    for i in range(n):
        for a in range(3):
            rd[i, a] = (X[i, L.ROT + 3 * a] * X[i, L.NU] + X[i, L.ROT + 3 * a + 1] * X[i, L.NU + 1]
                        + X[i, L.ROT + 3 * a + 2] * X[i, L.NU + 2])  # fmt: skip
    h2 = (horizon * (1.0 + 1e-6)) ** 2
    if n <= CLEAR_ALL_PAIRS_MAX:  # every pair
        for i in range(n):
            for j in range(i + 1, n):
                if not _pair_clear(X, S, rd, Rf, Q, k0, k1, h2, i, j):
                    return False
        return True
    for p in range(pairs.shape[0]):
        if not _pair_clear(X, S, rd, Rf, Q, k0, k1, h2, pairs[p, 0], pairs[p, 1]):
            return False
    return True


def filtered_control(qp, law_code, t, X, P, form, shapes, law, ws, S, U, A):
    """The controller with the safety filter between the stages; returns (code, agent)."""
    code, agent = stage(0, law_code, t, X, P, form, shapes, law, ws, S, U, A)
    if code:
        return code, agent
    # the nominal û meets every row and bound: the filter would leave û, û̇, û̈ unchanged
    clear = nominal_is_clear(X, S, ws[2][0].reshape(3, 3), qp.Q, qp.cfg.k0, qp.cfg.k1, qp.cfg.horizon, qp.ubar,
                             clear_candidates(X, qp.cfg.horizon))  # fmt: skip
    if clear:
        qp.leave_unchanged()
    else:
        nominal = [S[:, L.S_U : L.S_U + 3].copy()]
        Rf, rho, rr = _jets(ws, S, X, 0)
        S[:, L.S_U : L.S_U + 3] = qp.solve(t, nominal[0], Rf, rho, rr)
    for k in (1, 2):
        stage(k, law_code, t, X, P, form, shapes, law, ws, S, U, A)
        if not clear:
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
