"""The agent-SIMD path of a coupled closed loop (laws ``thesis`` and ``consensus``): the sweeps of
:mod:`fleetform.sim.simd` cut where the coupling law sits, each a loop over agents that LLVM
vectorizes, with the law between them.

A coupled law maps every agent's errors of one order to the virtual inputs of that order for all
agents at once (docs/thesis-errata.md: all f, then all ḟ, then all jerks), so the controller cannot
run agent by agent to the end as it does without coupling. Per step:

  stage 0    sweep 0: the reference by flatness and the errors ρ_e, ν_e (4.7)     → S
  law 0      û = K̃_ν⁻¹Ũ (thesis) or the consensus sum, every agent               → S
  stage 1    sweep 1: h, f, the actual acceleration error a and ρ̇_e, ν̇_e         → S
  law 1      û̇
  stage 2    sweep 2: ḣ, ḟ, the jerk and ρ̈_e, ν̈_e                                → S
  law 2      û̈
  stage 3    the final sweep (attitude loop, torque) and the RK4 step with (f, τ) held

The stages read and write the same columns of the general loop's scratch rows S (n × NS) that the
general sweeps do. The law does the arithmetic of :mod:`fleetform.control.coupling` in its order:
the per-agent terms −k_ρ σ(·) − K_ν σ(·) and the consensus law's per-edge σ(x_i − x_j) as loops over
agents and edges that LLVM vectorizes, the sums over neighbours (K̃ρ_e, the consensus sum in the
general loop's edge order) and the sparse solve as scalar loops with the same helpers. So every
value is the one the general loop computes: X is bit-identical (tested). What a stage computes
for a later one (R_r, ω_r, ω̇_r, h, f, a, ḣ) goes through the carry rows C (n × NC, :data:`NC`)
instead of being computed again. Like :func:`fleetform.sim.simd.advance` it takes unrecorded steps
only and does not diagnose: at a step where any agent would fault it stops with X at that step,
and the general loop takes that step (and every recorded one).

It applies where :func:`fleetform.sim.simd.uniform_fleet` holds (every agent the same parameters
with every option off, p = 1, constant shapes, no disturbance, ``hold = 1``) and the law is
``thesis`` or ``consensus``.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import prange

from .._jit import njit
from ..control.coupling import LAW_CONSENSUS, LAW_THESIS, _sigma_order, solve_factored
from ..vehicles import layout as L
from .blocks import BLOCK_MIN
from .frame import frame_at
from .simd import (
    U1,
    U2,
    U3,
    U6,
    UNS,
    UNX,
    _at,
    _final,
    _frame,
    _integrate,
    _load,
    _params,
    _put3,
    _put9,
    _reference_position,
    _shared_pd,
    _store,
    _sweep0,
    _sweep1,
    _sweep2,
    uniform_fleet,
)

__all__ = ["BLOCK_MIN", "NC", "advance", "advance_blocks", "advance_one_block", "eligible"]

# numba issue #8578 (open): a cached function that calls a parallel one (simulate calls advance)
# does not start numba's thread pool when it is loaded from the cache, and its first parallel
# region then crashes the process (a segmentation fault). Asking for the thread count starts the
# pool, which costs a few milliseconds at import.
numba.get_num_threads()

#: the carry row of one agent: R_r (9), ω_r, ω̇_r (3 each) from stage 0; h, f, a from stage 1; ḣ
C_RR, C_OMR, C_OMDR, C_H, C_F, C_A, C_HD = 0, 9, 12, 15, 18, 19, 22
NC = 25
UNC = np.uint64(NC)


@njit
def eligible(law_code, X, P, shapes, dist, hold, continuous):
    """True if :func:`advance` can integrate this run (see the module's docstring)."""
    if law_code != LAW_THESIS and law_code != LAW_CONSENSUS:
        return False
    return uniform_fleet(X, P, shapes, dist, hold, continuous)


@njit(inline="always")
def _get3(Xf, o):
    return (Xf[o], Xf[o + U1], Xf[o + U2])


@njit(inline="always")
def _get9(Xf, o):
    return _get3(Xf, o) + _get3(Xf, o + U3) + _get3(Xf, o + U6)


@njit(inline="always")
def _u(c):
    """A column as an unsigned run-time value: a literal int argument would compile its callee
    once per value (numba types constants as literals), and unsigned + signed is a float."""
    return np.uint64(c)


@njit(inline="always")
def _shape(pf, i):
    q = U3 * i
    return (pf[q], pf[q + U1], pf[q + U2])


@njit(inline="always")
def _inputs(rfj, Rfj, wfj, P):
    """The frame jets (:func:`fleetform.sim.simd._frame`) and the shared parameters as tuples."""
    return _frame(rfj, Rfj, wfj), _params(P[0])


@njit  # each stage is its own function: its agent loop is the one LLVM vectorizes
def stage0(src, pf, Sf, Cf, rfj, Rfj, wfj, P, lo, hi):
    """Sweep 0 of agents lo … hi − 1 (unsigned): ρ_e, ν_e into S, R_r, ω_r, ω̇_r into C. Returns
    True if any agent's reference is singular (f_r ≤ 0 or f_r,3 near −1)."""
    fr, Pt = _inputs(rfj, Rfj, wfj, P)
    bad = False
    for i in range(lo, hi):
        o = UNX * i
        _, ref, b, rho_e, nu_e = _sweep0(
            _get3(src, o), _get3(src, _at(o, L.NU)), _get9(src, _at(o, L.ROT)), _shape(pf, i), fr, Pt
        )
        os_ = UNS * i
        _put3(Sf, _at(os_, L.S_RHO_E), rho_e)
        _put3(Sf, _at(os_, L.S_NU_E), nu_e)
        oc = UNC * i
        _put9(Cf, _at(oc, C_RR), ref[0])
        _put3(Cf, _at(oc, C_OMR), ref[1])
        _put3(Cf, _at(oc, C_OMDR), ref[2])
        bad = bad | b
    return bad


@njit
def stage1(src, pf, Sf, Cf, rfj, Rfj, wfj, P, lo, hi):
    """Sweep 1 of agents lo … hi − 1 from û in S: ρ̇_e, ν̇_e into S, h, f, a into C."""
    fr, Pt = _inputs(rfj, Rfj, wfj, P)
    for i in range(lo, hi):
        os_ = UNS * i
        rho_rdd = _reference_position(fr[0][2], fr[1][2], _shape(pf, i))
        h, f, a, rho_ed, nu_ed = _sweep1(
            _get3(Sf, _at(os_, L.S_U)), rho_rdd, _get9(src, _at(UNX * i, L.ROT)),
            _get3(Sf, _at(os_, L.S_RHO_E)), _get3(Sf, _at(os_, L.S_NU_E)), fr, Pt,
        )  # fmt: skip
        _put3(Sf, _at(os_, L.S_RHO_E + 3), rho_ed)
        _put3(Sf, _at(os_, L.S_NU_E + 3), nu_ed)
        oc = UNC * i
        _put3(Cf, _at(oc, C_H), h)
        Cf[_at(oc, C_F)] = f
        _put3(Cf, _at(oc, C_A), a)


@njit
def stage2(src, pf, Sf, Cf, rfj, Rfj, wfj, P, lo, hi):
    """Sweep 2 of agents lo … hi − 1 from û, û̇ in S: ρ̈_e, ν̈_e into S, ḣ into C."""
    fr, Pt = _inputs(rfj, Rfj, wfj, P)
    for i in range(lo, hi):
        o = UNX * i
        os_ = UNS * i
        oc = UNC * i
        rho_rddd = _reference_position(fr[0][3], fr[1][3], _shape(pf, i))
        hd, _, rho_edd, nu_edd = _sweep2(
            _get3(Sf, _at(os_, L.S_U)), _get3(Sf, _at(os_, L.S_U + 3)), rho_rddd,
            _get9(src, _at(o, L.ROT)), _get3(src, _at(o, L.OMEGA)),
            _get3(Cf, _at(oc, C_H)), Cf[_at(oc, C_F)], _get3(Cf, _at(oc, C_A)),
            _get3(Sf, _at(os_, L.S_RHO_E)), _get3(Sf, _at(os_, L.S_NU_E)),
            _get3(Sf, _at(os_, L.S_RHO_E + 3)), _get3(Sf, _at(os_, L.S_NU_E + 3)), fr, Pt,
        )  # fmt: skip
        _put3(Sf, _at(os_, L.S_RHO_E + 6), rho_edd)
        _put3(Sf, _at(os_, L.S_NU_E + 6), nu_edd)
        _put3(Cf, _at(oc, C_HD), hd)


@njit
def stage3(src, dst, pf, Sf, Cf, rfj, Rfj, wfj, P, dt, lo, hi):
    """The final sweep of agents lo … hi − 1 from û, û̇, û̈ in S and the RK4 step with (f, τ) held,
    from ``src`` into ``dst``. Returns True if any agent faults or its new state is not finite."""
    fr, Pt = _inputs(rfj, Rfj, wfj, P)
    bad = False
    for i in range(lo, hi):
        o = UNX * i
        os_ = UNS * i
        oc = UNC * i
        x = _load(src, o)
        rho_r4 = _reference_position(fr[0][4], fr[1][4], _shape(pf, i))
        f, tau, diss, b = _final(
            _get3(Sf, _at(os_, L.S_U)), _get3(Sf, _at(os_, L.S_U + 3)), _get3(Sf, _at(os_, L.S_U + 6)),
            rho_r4, x[6:15], x[15:18],
            _get9(Cf, _at(oc, C_RR)), _get3(Cf, _at(oc, C_OMR)), _get3(Cf, _at(oc, C_OMDR)),
            _get3(Cf, _at(oc, C_H)), _get3(Cf, _at(oc, C_HD)), _get3(Sf, _at(os_, L.S_RHO_E)), fr, Pt,
        )  # fmt: skip
        y, s = _integrate(x, f, tau, diss, Pt, dt)
        _store(dst, o, y)
        bad = bad | b | (not np.isfinite(s))
    return bad


# --- the laws (control/coupling.py's arithmetic, in its order; the per-agent and per-edge parts as
# loops that LLVM vectorizes, the sums over neighbours and the sparse solve as they are there) ---


@njit(inline="always")
def _pd_rows(Sf, Df, dstride, dcol, Pt, cx, cy, order, lo, hi):
    """D[i, dcol:dcol+3] = the order-th derivative of −k_ρ σ(x_i) − K_ν σ(y_i) (p = 1) for agents
    lo … hi − 1, x and y the jets in S's columns cx, cy (:func:`fleetform.control.quadrotor.saturated_pd`).
    dstride, dcol, cx, cy: unsigned (:func:`_u`), so that each pd_rows compiles once for both laws."""
    for i in range(lo, hi):
        ox = UNS * i + cx
        oy = UNS * i + cy
        u = _shared_pd(
            _get3(Sf, ox), _get3(Sf, ox + U3), _get3(Sf, ox + U6),
            _get3(Sf, oy), _get3(Sf, oy + U3), _get3(Sf, oy + U6),
            Pt, order,
        )  # fmt: skip
        _put3(Df, dstride * i + dcol, u)


@njit
def pd_rows0(Sf, Df, dstride, dcol, Pt, cx, cy, lo, hi):
    """:func:`_pd_rows` of order 0 (one function per order: the order is a constant in its loop)."""
    _pd_rows(Sf, Df, dstride, dcol, Pt, cx, cy, 0, lo, hi)


@njit
def pd_rows1(Sf, Df, dstride, dcol, Pt, cx, cy, lo, hi):
    """:func:`_pd_rows` of order 1."""
    _pd_rows(Sf, Df, dstride, dcol, Pt, cx, cy, 1, lo, hi)


@njit
def pd_rows2(Sf, Df, dstride, dcol, Pt, cx, cy, lo, hi):
    """:func:`_pd_rows` of order 2."""
    _pd_rows(Sf, Df, dstride, dcol, Pt, cx, cy, 2, lo, hi)


@njit(inline="always")
def _pd_all(Sf, Df, dstride, dcol, Pt, cx, cy, order, lo, hi):
    if order == 0:
        pd_rows0(Sf, Df, dstride, dcol, Pt, cx, cy, lo, hi)
    elif order == 1:
        pd_rows1(Sf, Df, dstride, dcol, Pt, cx, cy, lo, hi)
    else:
        pd_rows2(Sf, Df, dstride, dcol, Pt, cx, cy, lo, hi)


@njit(inline="always")
def _csr_row(ptr, idx, val, Sf, i, col):
    """Σ_j M_ij x_j for row i of the CSR matrix (ptr, idx, val), x the 3-vectors in S's column col,
    from the flat S (unsigned ptr, idx, i, col: no negative-index wrap-around): the terms of
    :func:`fleetform.control.coupling._csr_row_apply` in its order."""
    x = 0.0
    y = 0.0
    z = 0.0
    for q in range(ptr[i], ptr[i + U1]):
        o = UNS * idx[q] + col
        w = val[q]
        x += w * Sf[o]
        y += w * Sf[o + U1]
        z += w * Sf[o + U2]
    return (x, y, z)


@njit
def thesis_terms(Kr_p, Kr_i, Kr_v, Kn_p, Kn_i, Kn_v, Sf, P, order, lo, hi):
    """Agents lo … hi − 1 of :func:`fleetform.control.coupling.law_thesis` before the solve:
    ρ̃^(k) = [K̃_ρ ρ_e^(k)]_i, ν̃^(k) = [K̃_ν ν_e^(k)]_i (4.62) (sums over neighbours; the CSR
    arrays' ptr and idx unsigned, :func:`_unsigned_csr`) and Ũ_i^(k) (4.66)."""
    o3 = np.uint64(3 * order)
    c_r = _u(L.S_RHO_E) + o3
    c_n = _u(L.S_NU_E) + o3
    g_r = _u(L.S_GEN) + o3
    g_n = _u(L.S_GEN + 9) + o3
    for i in range(lo, hi):
        os_ = UNS * i
        _put3(Sf, os_ + g_r, _csr_row(Kr_p, Kr_i, Kr_v, Sf, i, c_r))
        _put3(Sf, os_ + g_n, _csr_row(Kn_p, Kn_i, Kn_v, Sf, i, c_n))
    _pd_all(Sf, Sf, UNS, _u(L.S_UT) + o3, _params(P[0]), _u(L.S_GEN), _u(L.S_GEN + 9), order, lo, hi)


@njit(inline="always")
def _unsigned_csr(law):
    """K̃_ρ's and K̃_ν's CSR arrays (law[1:7]) with ptr and idx unsigned, for :func:`thesis_terms`."""
    return (
        law[1].astype(np.uint64), law[2].astype(np.uint64), law[3],
        law[4].astype(np.uint64), law[5].astype(np.uint64), law[6],
    )  # fmt: skip


@njit
def edge_list(ptr, idx, val):
    """The undirected edges (i < j) of a symmetric CSR matrix in its row order, (lo, hi, k̃), and
    each agent's incident edges in that order, (start (n + 1), edge, agent is the edge's lo)."""
    n = ptr.shape[0] - 1
    m = 0
    for i in range(n):
        for q in range(ptr[i], ptr[i + 1]):
            if idx[q] > i:
                m += 1
    lo = np.empty(m, dtype=np.uint64)
    hi = np.empty(m, dtype=np.uint64)
    k = np.empty(m)
    count = np.zeros(n + 1, dtype=np.int64)
    e = 0
    for i in range(n):
        for q in range(ptr[i], ptr[i + 1]):
            if idx[q] > i:
                lo[e] = i
                hi[e] = idx[q]
                k[e] = val[q]
                count[i + 1] += 1
                count[idx[q] + 1] += 1
                e += 1
    start = np.cumsum(count).astype(np.uint64)  # an agent's incidences: start[a] … start[a + 1] − 1
    fill = start[:-1].copy()
    inc = np.empty(2 * m, dtype=np.uint64)
    at_lo = np.empty(2 * m, dtype=np.bool_)
    one = np.uint64(1)
    for e in range(m):  # in edge order: an agent's edges to lower agents first, then to higher ones
        i = lo[e]
        inc[fill[i]] = e
        at_lo[fill[i]] = True
        fill[i] = fill[i] + one
        j = hi[e]
        inc[fill[j]] = e
        at_lo[fill[j]] = False
        fill[j] = fill[j] + one
    return lo, hi, k, start, inc, at_lo


@njit(inline="always")
def _diff3(Sf, oi, oj):
    return (Sf[oi] - Sf[oj], Sf[oi + U1] - Sf[oj + U1], Sf[oi + U2] - Sf[oj + U2])


@njit(inline="always")
def _edge_sigma(Sf, elo, ehi, col, order, Ef, lo, hi):
    """E[e] = σ^(order)(x_i − x_j) (p = 1) of edges e = (i, j) lo … hi − 1, x the jet in S's column col."""
    for e in range(lo, hi):
        oi = _at(UNS * elo[e], col)
        oj = _at(UNS * ehi[e], col)
        s = _sigma_order(
            _diff3(Sf, oi, oj), _diff3(Sf, oi + U3, oj + U3), _diff3(Sf, oi + U6, oj + U6), 1.0, order
        )
        _put3(Ef, U3 * e, s)


@njit
def edge_sigma0(Sf, elo, ehi, col, Ef, lo, hi):
    """:func:`_edge_sigma` of order 0."""
    _edge_sigma(Sf, elo, ehi, col, 0, Ef, lo, hi)


@njit
def edge_sigma1(Sf, elo, ehi, col, Ef, lo, hi):
    """:func:`_edge_sigma` of order 1."""
    _edge_sigma(Sf, elo, ehi, col, 1, Ef, lo, hi)


@njit
def edge_sigma2(Sf, elo, ehi, col, Ef, lo, hi):
    """:func:`_edge_sigma` of order 2."""
    _edge_sigma(Sf, elo, ehi, col, 2, Ef, lo, hi)


@njit(inline="always")
def _edge_sigmas(Sf, elo, ehi, col, order, Ef, lo, hi):
    if order == 0:
        edge_sigma0(Sf, elo, ehi, col, Ef, lo, hi)
    elif order == 1:
        edge_sigma1(Sf, elo, ehi, col, Ef, lo, hi)
    else:
        edge_sigma2(Sf, elo, ehi, col, Ef, lo, hi)


@njit
def consensus_terms(Sf, P, order, lo_r, hi_r, lo_n, hi_n, Er, En, wf, lo, hi, elo_r, ehi_r, elo_n, ehi_n):
    """The consensus law's independent parts: the own terms −k_ρ σ(ρ_i) − K_ν σ(ν_i) of agents
    lo … hi − 1 into w, σ(ρ_i − ρ_j) of the position edges elo_r … ehi_r − 1 (ends lo_r, hi_r)
    into E_ρ and σ(ν_i − ν_j) of the velocity edges elo_n … ehi_n − 1 into E_ν (order-th derivatives)."""
    _pd_all(Sf, wf, U3, _u(0), _params(P[0]), _u(L.S_RHO_E), _u(L.S_NU_E), order, lo, hi)
    _edge_sigmas(Sf, lo_r, hi_r, L.S_RHO_E, order, Er, elo_r, ehi_r)
    _edge_sigmas(Sf, lo_n, hi_n, L.S_NU_E, order, En, elo_n, ehi_n)


@njit(inline="always")
def _incident(k, start, inc, at_lo, E, a, x):
    """x − Σ k̃ E[e] over agent a's incident edges e = (a, j), + k̃ E[e] over e = (j, a), in edge
    order (:func:`edge_list`): agent a's share of :func:`fleetform.control.coupling._edge_terms`,
    term by term."""
    x0, x1, x2 = x
    for q in range(start[a], start[a + np.uint64(1)]):
        e = inc[q]
        o = U3 * e
        ke = k[e]
        if at_lo[q]:
            x0 -= ke * E[o]
            x1 -= ke * E[o + U1]
            x2 -= ke * E[o + U2]
        else:
            x0 += ke * E[o]
            x1 += ke * E[o + U1]
            x2 += ke * E[o + U2]
    return (x0, x1, x2)


@njit
def consensus_sum(Sf, order, k_r, start_r, inc_r, at_lo_r, k_n, start_n, inc_n, at_lo_n, Er, En, wf, lo, hi):
    """û^(k) = u^(k) of agents lo … hi − 1: the own terms, then the position edges' terms, then the
    velocity edges' (the general loop's order of additions for every agent), into S's Ũ and û."""
    o3 = 3 * order
    for a in range(lo, hi):
        u = _get3(wf, U3 * a)
        u = _incident(k_r, start_r, inc_r, at_lo_r, Er, a, u)
        u = _incident(k_n, start_n, inc_n, at_lo_n, En, a, u)
        os_ = UNS * a
        _put3(Sf, _at(os_, L.S_UT + o3), u)
        _put3(Sf, _at(os_, L.S_U + o3), u)


@njit(inline="always")
def _bounds(m, nb):
    """nb + 1 block boundaries of m items (unsigned)."""
    b = np.empty(nb + 1, dtype=np.uint64)
    for k in range(nb + 1):
        b[k] = np.uint64((m * k) // nb)
    return b


@njit(inline="always")
def _prepare(X, Xn, S, law, nb):
    """What :func:`advance` works on: the flat views of X, Xn, S and the law's work rows; the edges
    (ends, weights) and each agent's incidences of both matrices (:func:`edge_list`); buffers for
    the edges' σ; the boundaries of nb blocks of agents and of each matrix's edges."""
    n = X.shape[0]
    edges_r = edge_list(law[1], law[2], law[3])
    edges_n = edge_list(law[4], law[5], law[6])
    m_r = edges_r[0].shape[0]
    m_n = edges_n[0].shape[0]
    return (
        X.reshape(n * L.NX), Xn.reshape(n * L.NX), S.reshape(n * L.NS), law[17].reshape(3 * n),
        edges_r, edges_n, np.empty(3 * m_r), np.empty(3 * m_n), _bounds(n, nb), _bounds(m_r, nb), _bounds(m_n, nb),
    )  # fmt: skip


@njit(inline="always")
def _law_terms(k, thesis, order, Kr_p, Kr_i, Kr_v, Kn_p, Kn_i, Kn_v, Sf, P, ab, rb, vb, lo_r, hi_r, lo_n,
               hi_n, Er, En, wf):  # fmt: skip
    """Block k's share of the law's terms of one order (thesis: ρ̃, ν̃ and Ũ; consensus: the own
    terms and the edges' σ). Arrays one by one: a parallel region takes no tuple of arrays."""
    if thesis:
        thesis_terms(Kr_p, Kr_i, Kr_v, Kn_p, Kn_i, Kn_v, Sf, P, order, ab[k], ab[k + 1])
    else:
        consensus_terms(Sf, P, order, lo_r, hi_r, lo_n, hi_n, Er, En, wf, ab[k], ab[k + 1],
                        rb[k], rb[k + 1], vb[k], vb[k + 1])  # fmt: skip


@njit(inline="always")
def _after_law(k, thesis, order, src, dst, pf, Sf, C, rfj, Rfj, wfj, P, dt, ab, k_r, st_r, inc_r, al_r, k_n,
               st_n, inc_n, al_n, Er, En, wf):  # fmt: skip
    """Block k after the law of one order (consensus: its sums first): stage order + 1. Returns
    stage 3's flag (False after stages 1 and 2)."""
    lo, hi = ab[k], ab[k + 1]
    if not thesis:
        consensus_sum(Sf, order, k_r, st_r, inc_r, al_r, k_n, st_n, inc_n, al_n, Er, En, wf, lo, hi)
    if order == 0:
        stage1(src, pf, Sf, C, rfj, Rfj, wfj, P, lo, hi)
    elif order == 1:
        stage2(src, pf, Sf, C, rfj, Rfj, wfj, P, lo, hi)
    else:
        return stage3(src, dst, pf, Sf, C, rfj, Rfj, wfj, P, dt, lo, hi)
    return False


@njit(nogil=True)
def advance(law_code, law, X, Xn, P, form, pf, t0, dt, first, stop, ws, S, C, blocks):
    """Steps ``first`` … ``stop`` − 1 of an :func:`eligible` run under law ``law_code`` (``law``:
    :func:`fleetform.coupling.pack.pack_law`) from t0 with the state X at step ``first`` (modified
    in place), stopping early at a step where the general loop would stop. Returns the step that X
    is at. Xn: scratch of X's shape; ``pf``: :func:`fleetform.sim.simd.shape_vectors`; ``ws``: the
    general loop's workspace; S: its scratch rows (n × NS, overwritten); C: the carry (n·NC).

    ``blocks``: the agents (and edges) are cut into this many contiguous blocks, which run side by
    side on numba's threads in every stage (:func:`advance_blocks`; one block: no parallel region,
    each of which costs ≈ 2 µs); each agent's arithmetic is the same whatever its block, so the
    result does not depend on it. Per step: stage 0 | the law's terms | (consensus: the sums;
    thesis: the solve) and stage 1 | … | stage 3."""
    if blocks > 1:
        step = advance_blocks(law_code, law, X, Xn, P, form, pf, t0, dt, first, stop, ws, S, C, blocks)
    else:
        step = advance_one_block(law_code, law, X, Xn, P, form, pf, t0, dt, first, stop, ws, S, C)
    if (step - first) % 2 == 1:  # the state is in Xn. Copied here: in the parallel function numba's
        X[:] = Xn  # dead-code pass dropped the copy into a view of X (X stayed a step behind)
    return step


@njit
def advance_one_block(law_code, law, X, Xn, P, form, pf, t0, dt, first, stop, ws, S, C):
    """:func:`advance` in one block, without parallel regions; returns the step reached, the state
    in Xn if step − first is odd (advance copies it)."""
    a, b, Sf, wf, edges_r, edges_n, Er, En, ab, rb, vb = _prepare(X, Xn, S, law, 1)
    thesis = law_code == LAW_THESIS
    Kr_p, Kr_i, Kr_v, Kn_p, Kn_i, Kn_v = _unsigned_csr(law)
    lo_r, hi_r, k_r, st_r, inc_r, al_r = edges_r
    lo_n, hi_n, k_n, st_n, inc_n, al_n = edges_n
    step = first
    while step < stop:
        rho_f_jet, Rf_jet, wf_jet, _ = frame_at(form, ws, t0 + step * dt)
        src, dst = (a, b) if (step - first) % 2 == 0 else (b, a)
        if stage0(src, pf, Sf, C, rho_f_jet, Rf_jet, wf_jet, P, ab[0], ab[1]):
            break
        bad = False
        for order in range(3):
            _law_terms(0, thesis, order, Kr_p, Kr_i, Kr_v, Kn_p, Kn_i, Kn_v, Sf, P, ab, rb, vb,
                       lo_r, hi_r, lo_n, hi_n, Er, En, wf)  # fmt: skip
            if thesis:  # û = K̃_ν⁻¹ Ũ
                solve_factored(law, S, L.S_UT + 3 * order, L.S_U + 3 * order, P, law[0][1] != 0.0)
            bad = _after_law(0, thesis, order, src, dst, pf, Sf, C, rho_f_jet, Rf_jet, wf_jet, P, dt, ab,
                             k_r, st_r, inc_r, al_r, k_n, st_n, inc_n, al_n, Er, En, wf)  # fmt: skip
        if bad:
            break
        step += 1
    return step


@njit(nogil=True, parallel=True)
def advance_blocks(law_code, law, X, Xn, P, form, pf, t0, dt, first, stop, ws, S, C, blocks):
    """:func:`advance` in ``blocks`` ≥ 2 agent blocks side by side on numba's threads (it returns the
    step reached, the state in Xn if step − first is odd; advance copies it): every stage
    is one parallel region over the blocks (the solve of the thesis law runs between them). The
    regions take their arrays one by one: a parallel region takes no tuple of arrays."""
    nb = blocks
    a, b, Sf, wf, edges_r, edges_n, Er, En, ab, rb, vb = _prepare(X, Xn, S, law, nb)
    thesis = law_code == LAW_THESIS
    Kr_p, Kr_i, Kr_v, Kn_p, Kn_i, Kn_v = _unsigned_csr(law)
    lo_r, hi_r, k_r, st_r, inc_r, al_r = edges_r  # one by one: a parallel region takes no tuples
    lo_n, hi_n, k_n, st_n, inc_n, al_n = edges_n
    flags = np.zeros(nb, dtype=np.bool_)
    step = first
    while step < stop:
        rho_f_jet, Rf_jet, wf_jet, _ = frame_at(form, ws, t0 + step * dt)
        src, dst = (a, b) if (step - first) % 2 == 0 else (b, a)
        for k in prange(nb):
            flags[k] = stage0(src, pf, Sf, C, rho_f_jet, Rf_jet, wf_jet, P, ab[k], ab[k + 1])
        if flags.any():
            break
        for order in range(3):
            for k in prange(nb):
                _law_terms(k, thesis, order, Kr_p, Kr_i, Kr_v, Kn_p, Kn_i, Kn_v, Sf, P, ab, rb, vb,
                           lo_r, hi_r, lo_n, hi_n, Er, En, wf)  # fmt: skip
            if thesis:  # û = K̃_ν⁻¹ Ũ, one solve for the fleet
                solve_factored(law, S, L.S_UT + 3 * order, L.S_U + 3 * order, P, law[0][1] != 0.0)
            for k in prange(nb):
                flags[k] = _after_law(k, thesis, order, src, dst, pf, Sf, C, rho_f_jet, Rf_jet, wf_jet, P,
                                      dt, ab, k_r, st_r, inc_r, al_r, k_n, st_n, inc_n, al_n, Er, En, wf)  # fmt: skip
        if flags.any():
            break
        step += 1
    return step
