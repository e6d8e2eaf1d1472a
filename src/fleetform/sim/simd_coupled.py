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

import numpy as np

from .._jit import njit
from ..control.coupling import LAW_CONSENSUS, LAW_THESIS, _csr_row_apply, _sigma_order, solve_factored
from ..control.quadrotor import saturated_pd
from ..geometry.vec import store3
from ..reference.formation import formation_frame_jets
from ..vehicles import layout as L
from .simd import (
    U1,
    U2,
    U3,
    U6,
    UNS,
    UNX,
    _final,
    _frame,
    _integrate,
    _load,
    _params,
    _put3,
    _put9,
    _reference_position,
    _store,
    _sweep0,
    _sweep1,
    _sweep2,
    uniform_fleet,
)

__all__ = ["NC", "advance", "eligible"]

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
def _col(o, col):
    return o + np.uint64(col)


@njit(inline="always")
def _shape(pf, i):
    q = U3 * i
    return (pf[q], pf[q + U1], pf[q + U2])


@njit  # each stage is its own function: its agent loop is the one LLVM vectorizes
def stage0(src, pf, Sf, Cf, fr, Pt, lo, hi):
    """Sweep 0 of agents lo … hi − 1 (unsigned): ρ_e, ν_e into S, R_r, ω_r, ω̇_r into C. Returns
    True if any agent's reference is singular (f_r ≤ 0 or f_r,3 near −1)."""
    bad = False
    for i in range(lo, hi):
        o = UNX * i
        _, ref, b, rho_e, nu_e = _sweep0(
            _get3(src, o), _get3(src, _col(o, L.NU)), _get9(src, _col(o, L.ROT)), _shape(pf, i), fr, Pt
        )
        os_ = UNS * i
        _put3(Sf, _col(os_, L.S_RHO_E), rho_e)
        _put3(Sf, _col(os_, L.S_NU_E), nu_e)
        oc = UNC * i
        _put9(Cf, _col(oc, C_RR), ref[0])
        _put3(Cf, _col(oc, C_OMR), ref[1])
        _put3(Cf, _col(oc, C_OMDR), ref[2])
        bad = bad | b
    return bad


@njit
def stage1(src, pf, Sf, Cf, fr, Pt, lo, hi):
    """Sweep 1 of agents lo … hi − 1 from û in S: ρ̇_e, ν̇_e into S, h, f, a into C."""
    for i in range(lo, hi):
        os_ = UNS * i
        rho_rdd = _reference_position(fr[0][2], fr[1][2], _shape(pf, i))
        h, f, a, rho_ed, nu_ed = _sweep1(
            _get3(Sf, _col(os_, L.S_U)), rho_rdd, _get9(src, _col(UNX * i, L.ROT)),
            _get3(Sf, _col(os_, L.S_RHO_E)), _get3(Sf, _col(os_, L.S_NU_E)), fr, Pt,
        )  # fmt: skip
        _put3(Sf, _col(os_, L.S_RHO_E + 3), rho_ed)
        _put3(Sf, _col(os_, L.S_NU_E + 3), nu_ed)
        oc = UNC * i
        _put3(Cf, _col(oc, C_H), h)
        Cf[_col(oc, C_F)] = f
        _put3(Cf, _col(oc, C_A), a)


@njit
def stage2(src, pf, Sf, Cf, fr, Pt, lo, hi):
    """Sweep 2 of agents lo … hi − 1 from û, û̇ in S: ρ̈_e, ν̈_e into S, ḣ into C."""
    for i in range(lo, hi):
        o = UNX * i
        os_ = UNS * i
        oc = UNC * i
        rho_rddd = _reference_position(fr[0][3], fr[1][3], _shape(pf, i))
        hd, _, rho_edd, nu_edd = _sweep2(
            _get3(Sf, _col(os_, L.S_U)), _get3(Sf, _col(os_, L.S_U + 3)), rho_rddd,
            _get9(src, _col(o, L.ROT)), _get3(src, _col(o, L.OMEGA)),
            _get3(Cf, _col(oc, C_H)), Cf[_col(oc, C_F)], _get3(Cf, _col(oc, C_A)),
            _get3(Sf, _col(os_, L.S_RHO_E)), _get3(Sf, _col(os_, L.S_NU_E)),
            _get3(Sf, _col(os_, L.S_RHO_E + 3)), _get3(Sf, _col(os_, L.S_NU_E + 3)), fr, Pt,
        )  # fmt: skip
        _put3(Sf, _col(os_, L.S_RHO_E + 6), rho_edd)
        _put3(Sf, _col(os_, L.S_NU_E + 6), nu_edd)
        _put3(Cf, _col(oc, C_HD), hd)


@njit
def stage3(src, dst, pf, Sf, Cf, fr, Pt, dt, lo, hi):
    """The final sweep of agents lo … hi − 1 from û, û̇, û̈ in S and the RK4 step with (f, τ) held,
    from ``src`` into ``dst``. Returns True if any agent faults or its new state is not finite."""
    bad = False
    for i in range(lo, hi):
        o = UNX * i
        os_ = UNS * i
        oc = UNC * i
        x = _load(src, o)
        rho_r4 = _reference_position(fr[0][4], fr[1][4], _shape(pf, i))
        f, tau, diss, b, _ = _final(
            _get3(Sf, _col(os_, L.S_U)), _get3(Sf, _col(os_, L.S_U + 3)), _get3(Sf, _col(os_, L.S_U + 6)),
            rho_r4, x[6:15], x[15:18],
            _get9(Cf, _col(oc, C_RR)), _get3(Cf, _col(oc, C_OMR)), _get3(Cf, _col(oc, C_OMDR)),
            _get3(Cf, _col(oc, C_H)), _get3(Cf, _col(oc, C_HD)), _get3(Sf, _col(os_, L.S_RHO_E)), fr, Pt,
        )  # fmt: skip
        y, s = _integrate(x, f, tau, diss, Pt, dt)
        _store(dst, o, y)
        bad = bad | b | (not np.isfinite(s))
    return bad


# --- the laws (control/coupling.py's arithmetic, in its order; the per-agent and per-edge parts as
# loops that LLVM vectorizes, the sums over neighbours and the sparse solve as they are there) ---


@njit(inline="always")
def _pd_rows(Sf, Df, dstride, dcol, Pt, cx, cy, order, n):
    """D[i, dcol:dcol+3] = the order-th derivative of −k_ρ σ(x_i) − K_ν σ(y_i) (p = 1) for every
    agent, x and y the jets in S's columns cx, cy (:func:`fleetform.control.quadrotor.saturated_pd`)."""
    for i in range(np.uint64(0), n):
        o = UNS * i
        u = saturated_pd(
            Pt[2], Pt[7], 1.0,
            _get3(Sf, _col(o, cx)), _get3(Sf, _col(o, cx + 3)), _get3(Sf, _col(o, cx + 6)),
            _get3(Sf, _col(o, cy)), _get3(Sf, _col(o, cy + 3)), _get3(Sf, _col(o, cy + 6)),
            order,
        )  # fmt: skip
        _put3(Df, _col(dstride * i, dcol), u)


@njit
def pd_rows0(Sf, Df, dstride, dcol, Pt, cx, cy, n):
    """:func:`_pd_rows` of order 0 (one function per order: the order is a constant in its loop)."""
    _pd_rows(Sf, Df, dstride, dcol, Pt, cx, cy, 0, n)


@njit
def pd_rows1(Sf, Df, dstride, dcol, Pt, cx, cy, n):
    """:func:`_pd_rows` of order 1."""
    _pd_rows(Sf, Df, dstride, dcol, Pt, cx, cy, 1, n)


@njit
def pd_rows2(Sf, Df, dstride, dcol, Pt, cx, cy, n):
    """:func:`_pd_rows` of order 2."""
    _pd_rows(Sf, Df, dstride, dcol, Pt, cx, cy, 2, n)


@njit(inline="always")
def _pd_all(Sf, Df, dstride, dcol, Pt, cx, cy, order, n):
    if order == 0:
        pd_rows0(Sf, Df, dstride, dcol, Pt, cx, cy, n)
    elif order == 1:
        pd_rows1(Sf, Df, dstride, dcol, Pt, cx, cy, n)
    else:
        pd_rows2(Sf, Df, dstride, dcol, Pt, cx, cy, n)


@njit
def thesis_law(law, S, Sf, P, Pt, order):
    """:func:`fleetform.control.coupling.law_thesis`: ρ̃^(k) = K̃_ρ ρ_e^(k), ν̃^(k) = K̃_ν ν_e^(k)
    (4.62), Ũ^(k) (4.66) and û^(k) = K̃_ν⁻¹ Ũ^(k) ((4.70)–(4.73) corrected)."""
    n = S.shape[0]
    o3 = 3 * order
    for i in range(n):  # the generalized coordinates: sums over neighbours
        store3(S[i], L.S_GEN + o3, _csr_row_apply(law[1], law[2], law[3], S, i, L.S_RHO_E + o3))
        store3(S[i], L.S_GEN + 9 + o3, _csr_row_apply(law[4], law[5], law[6], S, i, L.S_NU_E + o3))
    _pd_all(Sf, Sf, UNS, L.S_UT + o3, Pt, L.S_GEN, L.S_GEN + 9, order, np.uint64(n))
    solve_factored(law, S, L.S_UT + o3, L.S_U + o3, P, law[0][1] != 0.0)


@njit
def edge_list(ptr, idx, val):
    """The undirected edges (i < j) of a symmetric CSR matrix in its row order: (i, j, k̃_ij)."""
    n = ptr.shape[0] - 1
    m = 0
    for i in range(n):
        for q in range(ptr[i], ptr[i + 1]):
            if idx[q] > i:
                m += 1
    lo = np.empty(m, dtype=np.uint64)
    hi = np.empty(m, dtype=np.uint64)
    k = np.empty(m)
    e = 0
    for i in range(n):
        for q in range(ptr[i], ptr[i + 1]):
            if idx[q] > i:
                lo[e] = i
                hi[e] = idx[q]
                k[e] = val[q]
                e += 1
    return lo, hi, k


@njit(inline="always")
def _diff3(Sf, oi, oj):
    return (Sf[oi] - Sf[oj], Sf[oi + U1] - Sf[oj + U1], Sf[oi + U2] - Sf[oj + U2])


@njit(inline="always")
def _edge_sigma(Sf, lo, hi, col, order, Ef):
    """E[e] = σ^(order)(x_i − x_j) (p = 1) of every edge e = (i, j), x the jet in S's column col."""
    for e in range(np.uint64(0), np.uint64(lo.shape[0])):
        oi = _col(UNS * lo[e], col)
        oj = _col(UNS * hi[e], col)
        s = _sigma_order(
            _diff3(Sf, oi, oj), _diff3(Sf, oi + U3, oj + U3), _diff3(Sf, oi + U6, oj + U6), 1.0, order
        )
        _put3(Ef, U3 * e, s)


@njit
def edge_sigma0(Sf, lo, hi, col, Ef):
    """:func:`_edge_sigma` of order 0."""
    _edge_sigma(Sf, lo, hi, col, 0, Ef)


@njit
def edge_sigma1(Sf, lo, hi, col, Ef):
    """:func:`_edge_sigma` of order 1."""
    _edge_sigma(Sf, lo, hi, col, 1, Ef)


@njit
def edge_sigma2(Sf, lo, hi, col, Ef):
    """:func:`_edge_sigma` of order 2."""
    _edge_sigma(Sf, lo, hi, col, 2, Ef)


@njit(inline="always")
def _edges(Sf, edges, col, order, Ef, w):
    """w[i] −= k̃_ij E[e], w[j] += k̃_ij E[e] for every edge e = (i, j) in order: the consensus sum
    of :func:`fleetform.control.coupling._edge_terms`."""
    lo, hi, k = edges
    if order == 0:
        edge_sigma0(Sf, lo, hi, col, Ef)
    elif order == 1:
        edge_sigma1(Sf, lo, hi, col, Ef)
    else:
        edge_sigma2(Sf, lo, hi, col, Ef)
    for e in range(lo.shape[0]):
        i = lo[e]
        j = hi[e]
        for c in range(3):
            w[i, c] -= k[e] * Ef[3 * e + c]
            w[j, c] += k[e] * Ef[3 * e + c]


@njit
def consensus_law(S, Sf, Pt, order, edges_r, edges_n, Ef, w):
    """:func:`fleetform.control.coupling.law_consensus`: the own terms −k_ρ σ(ρ_i) − K_ν σ(ν_i),
    then − Σ_j k̃_ρ,ij σ(ρ_i − ρ_j) and − Σ_j k̃_ν,ij σ(ν_i − ν_j); û = u."""
    n = S.shape[0]
    o3 = 3 * order
    _pd_all(Sf, w.reshape(3 * n), U3, 0, Pt, L.S_RHO_E, L.S_NU_E, order, np.uint64(n))
    _edges(Sf, edges_r, L.S_RHO_E, order, Ef, w)
    _edges(Sf, edges_n, L.S_NU_E, order, Ef, w)
    for i in range(n):
        for c in range(3):
            S[i, L.S_UT + o3 + c] = w[i, c]
            S[i, L.S_U + o3 + c] = w[i, c]


@njit(inline="always")
def _law(law_code, law, S, Sf, P, Pt, order, edges_r, edges_n, Ef):
    if law_code == LAW_THESIS:
        thesis_law(law, S, Sf, P, Pt, order)
    else:
        consensus_law(S, Sf, Pt, order, edges_r, edges_n, Ef, law[17])


@njit(nogil=True)
def advance(law_code, law, X, Xn, P, form, pf, t0, dt, first, stop, ws, S, C):
    """Steps ``first`` … ``stop`` − 1 of an :func:`eligible` run under law ``law_code`` (``law``:
    :func:`fleetform.coupling.pack.pack_law`) from t0 with the state X at step ``first`` (modified
    in place), stopping early at a step where the general loop would stop. Returns the step that X
    is at. Xn: scratch of X's shape; ``pf``: :func:`fleetform.sim.simd.shape_vectors`; ``ws``: the
    general loop's workspace; S: its scratch rows (n × NS, overwritten); C: the carry (n·NC)."""
    n = X.shape[0]
    hi = np.uint64(n)
    lo = np.uint64(0)
    Pt = _params(P[0])
    a = X.reshape(n * L.NX)
    b = Xn.reshape(n * L.NX)
    Sf = S.reshape(n * L.NS)
    rho_f_par, psi_par, axis = form
    rho_f_jet, psi_jet, Rf_jet, wf_jet, W_jet, _, _ = ws
    edges_r = edge_list(law[1], law[2], law[3])  # consensus: the edges and their weights
    edges_n = edge_list(law[4], law[5], law[6])
    Ef = np.empty(3 * max(edges_r[0].shape[0], edges_n[0].shape[0]))
    step = first
    while step < stop:
        formation_frame_jets(
            rho_f_par, psi_par, axis, t0 + step * dt, rho_f_jet, psi_jet, Rf_jet, wf_jet, W_jet
        )
        fr = _frame(rho_f_jet, Rf_jet, wf_jet)
        src, dst = (a, b) if (step - first) % 2 == 0 else (b, a)
        if stage0(src, pf, Sf, C, fr, Pt, lo, hi):
            break
        _law(law_code, law, S, Sf, P, Pt, 0, edges_r, edges_n, Ef)
        stage1(src, pf, Sf, C, fr, Pt, lo, hi)
        _law(law_code, law, S, Sf, P, Pt, 1, edges_r, edges_n, Ef)
        stage2(src, pf, Sf, C, fr, Pt, lo, hi)
        _law(law_code, law, S, Sf, P, Pt, 2, edges_r, edges_n, Ef)
        if stage3(src, dst, pf, Sf, C, fr, Pt, dt, lo, hi):
            break
        step += 1
    if (step - first) % 2 == 1:  # the state is in b
        a[:] = b
    return step
