"""The two coupling laws between the controller sweeps (thesis Section 4.2.2, docs/thesis-errata.md).

Each law maps every agent's position errors (the jets ρ_e, ρ̇_e, ρ̈_e and ν_e, ν̇_e, ν̈_e written by
the sweeps of :mod:`fleetform.control.quadrotor`) to the virtual inputs û^(k) that the thrust
realises, at order k = 0, 1, 2, for all agents at once ("three network-wide sweeps").

``thesis`` — generalized coordinates (4.62) ρ̃ = (K̃_ρ ⊗ I₃)ρ_e, ν̃ = (K̃_ν ⊗ I₃)ν_e, the law (4.66)
Ũ_i = −k_ρ,i σ(ρ̃_i) − K_ν,i σ(ν̃_i), and the stacked solve (4.70)–(4.73) corrected: the thrust of
agent i realises the acceleration error a_i = û_i = [K̃_ν⁻¹ Ũ]_i, so that the generalized input is
ũ = (K̃_ν ⊗ I₃) a = Ũ. The sweeps build h_i = m_i(g e3 − ρ̈_r + R_f û_i), which is the row i of
(M K̃⁻¹ ⊗ I₃) Ũ scaled back per agent — the mass matrix where docs/thesis-errata.md (4.70)–(4.72) puts it. The
printed K̃⁻¹ M Ũ is kept behind a flag for the negative-control test. Derivatives: Ũ̇, Ũ̈ from the
jets of σ along ρ̃^(k) = K̃_ρ ρ_e^(k) (K̃ is constant), and û^(k) = K̃_ν⁻¹ Ũ^(k).

``consensus`` — the saturated edge-potential law of docs/thesis-errata.md (Findings):
u_i = −k_ρ,i σ(ρ_i) − Σ_j k̃_ρ,ij σ(ρ_i − ρ_j) − K_ν,i σ(ν_i) − Σ_j k̃_ν,ij σ(ν_i − ν_j) with
ρ_i = ρ_{i,e}, ν_i = ν_{i,e}: only neighbours' errors, no solve, û = u (stability: docs/coupling.md).

Per-agent saturation orders are used for the agent's own terms; an edge uses the order of its lower
index agent, so the edge potential is symmetric. Each undirected edge is evaluated once and its
term added to both ends with opposite signs (σ is odd).
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from ..geometry.saturation import sigma, sigma_jet
from ..geometry.vec import load3, load9, store3
from ..vehicles import layout as L
from .quadrotor import runtime_order, saturated_pd_at

LAW_NONE = 0
LAW_THESIS = 1
LAW_CONSENSUS = 2


@njit(inline="always")
def _csr_row_apply(ptr, idx, val, S, i, col):
    """Σ_j M_ij S[j, col:col+3] for the CSR matrix (ptr, idx, val)."""
    x = 0.0
    y = 0.0
    z = 0.0
    for q in range(ptr[i], ptr[i + 1]):
        j = idx[q]
        w = val[q]
        x += w * S[j, col]
        y += w * S[j, col + 1]
        z += w * S[j, col + 2]
    return (x, y, z)


@njit(inline="always")
def _substitute(ptr, idx, val, d_inv, w, r):
    """Row r (unsigned) of a triangular solve, the three right-hand sides side by side:
    w[r] = (w[r] − Σ_q val_q w[idx_q]) · (1/d_r), each component's terms in the order of the row,
    with the pivots' reciprocals ``d_inv`` (coupling/pack.py; 1 for SuperLU's unit L: exact).
    Unsigned indices: no negative-index wrap-around in the row's loop (a third of its time)."""
    x = w[r, 0]
    y = w[r, 1]
    z = w[r, 2]
    for q in range(np.uint64(ptr[r]), np.uint64(ptr[r + np.uint64(1)])):
        j = np.uint64(idx[q])
        v = val[q]
        x -= v * w[j, 0]
        y -= v * w[j, 1]
        z -= v * w[j, 2]
    d = d_inv[r]
    w[r, 0] = x * d
    w[r, 1] = y * d
    w[r, 2] = z * d


@njit
def solve_factored(law, S, src, dst, P, printed_mass):
    """S[:, dst:dst+3] = K̃⁻¹ S[:, src:src+3] with the SuperLU factors in ``law`` (P_r K̃ P_c = LU).

    printed_mass: reproduce the printed (4.70)–(4.72), û = M⁻¹ K̃⁻¹ M Ũ (wrong for unequal masses)."""
    Lp, Li, Lv, Ld_inv = law[7], law[8], law[9], law[10]
    Up, Ui, Uv, Ud_inv = law[11], law[12], law[13], law[14]
    perm_r, perm_c, w = law[15], law[16], law[17]
    n = w.shape[0]
    for k in range(np.uint64(0), np.uint64(n)):  # y = P_r b
        s = P[k, L.P_M] if printed_mass else 1.0
        r = np.uint64(perm_r[k])
        for c in range(3):
            w[r, c] = s * S[k, src + c]
    un = np.uint64(n)
    for r in range(np.uint64(0), un):  # forward: L z = y
        _substitute(Lp, Li, Lv, Ld_inv, w, r)
    for r in range(np.uint64(0), un):  # backward: U v = z
        _substitute(Up, Ui, Uv, Ud_inv, w, un - np.uint64(1) - r)
    for k in range(np.uint64(0), np.uint64(n)):  # x = v[perm_c]
        s = 1.0 / P[k, L.P_M] if printed_mass else 1.0
        r = np.uint64(perm_c[k])
        for c in range(3):
            S[k, dst + c] = s * w[r, c]


@njit
def _thesis_agent(law, P, S, order, i):
    """Agent i's generalized coordinates ρ̃_i^(k) = [K̃_ρ ρ_e^(k)]_i, ν̃_i^(k) = [K̃_ν ν_e^(k)]_i (4.62)
    and Ũ_i^(k) = d^k/dt^k [−k_ρ σ(ρ̃_i) − K_ν σ(ν̃_i)] (4.66); reads other agents' errors only."""
    Kr_p, Kr_i, Kr_v = law[1], law[2], law[3]
    Kn_p, Kn_i, Kn_v = law[4], law[5], law[6]
    o3 = 3 * order
    store3(S[i], L.S_GEN + o3, _csr_row_apply(Kr_p, Kr_i, Kr_v, S, i, L.S_RHO_E + o3))
    store3(S[i], L.S_GEN + 9 + o3, _csr_row_apply(Kn_p, Kn_i, Kn_v, S, i, L.S_NU_E + o3))
    row = S[i]
    Ut = saturated_pd_at(
        P[i, L.P_KRHO], load9(P[i], L.P_KNU), P[i, L.P_PSAT],
        load3(row, L.S_GEN), load3(row, L.S_GEN + 3), load3(row, L.S_GEN + 6),
        load3(row, L.S_GEN + 9), load3(row, L.S_GEN + 12), load3(row, L.S_GEN + 15),
        runtime_order(order),
    )  # fmt: skip
    store3(row, L.S_UT + o3, Ut)


@njit
def _consensus_own(P, S, order, i, w):
    """w[i] = the agent's own terms −k_ρ σ(ρ_i) − K_ν σ(ν_i), order-th derivative."""
    row = S[i]
    u = saturated_pd_at(
        P[i, L.P_KRHO], load9(P[i], L.P_KNU), P[i, L.P_PSAT],
        load3(row, L.S_RHO_E), load3(row, L.S_RHO_E + 3), load3(row, L.S_RHO_E + 6),
        load3(row, L.S_NU_E), load3(row, L.S_NU_E + 3), load3(row, L.S_NU_E + 6),
        runtime_order(order),
    )  # fmt: skip
    for c in range(3):
        w[i, c] = u[c]


@njit
def _agent_rows(code, law, P, S, order, w):
    for i in range(S.shape[0]):
        if code == LAW_THESIS:
            _thesis_agent(law, P, S, order, i)
        else:
            _consensus_own(P, S, order, i, w)


@njit
def agent_terms(code, law, P, S, order, w):
    """The per-agent part of law ``code`` for every agent."""
    _agent_rows(code, law, P, S, order, w)


@njit
def law_thesis(law, P, S, order):
    """Order-th derivative of û for all agents under the thesis law (see the module docstring)."""
    o3 = 3 * order
    agent_terms(LAW_THESIS, law, P, S, order, law[17])  # ρ̃^(k), ν̃^(k) (4.62) and Ũ^(k) (4.66)
    # û^(k) = K̃_ν⁻¹ Ũ^(k)   ((4.70)–(4.73) corrected: M K̃⁻¹, docs/thesis-errata.md)
    solve_factored(law, S, L.S_UT + o3, L.S_U + o3, P, law[0][1] != 0.0)


@njit(inline="always")
def _sigma_order(x, xd, xdd, p, order):
    if order == 0:
        return sigma(x, p)
    s0, s1, s2 = sigma_jet(x, xd, xdd, p)
    return s1 if order == 1 else s2


@njit  # called, not inlined: the general loop's edge terms share one compiled copy (compile time)
def sigma_order_at(x, xd, xdd, p, order):
    """:func:`_sigma_order` with the order a run-time value (:func:`runtime_order`)."""
    return _sigma_order(x, xd, xdd, p, order)


@njit(inline="always")
def _diff3(S, i, j, col):
    return (S[i, col] - S[j, col], S[i, col + 1] - S[j, col + 1], S[i, col + 2] - S[j, col + 2])


@njit(inline="always")
def _edge_terms(ptr, idx, val, S, P, col, order, w):
    """w[i] −= k̃_ij σ^(order)(x_i − x_j), w[j] += the same, once per undirected edge (σ is odd)."""
    n = S.shape[0]
    for i in range(n):
        for q in range(ptr[i], ptr[i + 1]):
            j = idx[q]
            if j <= i:
                continue
            s = sigma_order_at(
                _diff3(S, i, j, col),
                _diff3(S, i, j, col + 3),
                _diff3(S, i, j, col + 6),
                P[i, L.P_PSAT],
                runtime_order(order),
            )
            k = val[q]
            for c in range(3):
                w[i, c] -= k * s[c]
                w[j, c] += k * s[c]


@njit
def law_consensus(law, P, S, order):
    """Order-th derivative of û = u for all agents under the saturated consensus law."""
    w = law[17]
    n = S.shape[0]
    o3 = 3 * order
    agent_terms(LAW_CONSENSUS, law, P, S, order, w)  # own terms −k_ρ σ(ρ_i) − K_ν σ(ν_i)
    _edge_terms(law[1], law[2], law[3], S, P, L.S_RHO_E, order, w)  # − Σ_j k̃_ρ,ij σ(ρ_i − ρ_j)
    _edge_terms(law[4], law[5], law[6], S, P, L.S_NU_E, order, w)  # − Σ_j k̃_ν,ij σ(ν_i − ν_j)
    for i in range(n):
        for c in range(3):
            S[i, L.S_UT + o3 + c] = w[i, c]
            S[i, L.S_U + o3 + c] = w[i, c]


@njit
def coupled_law(code, law, P, S, order):
    """Dispatch: the order-th derivative of û for every agent under law ``code`` (1 or 2)."""
    if code == LAW_THESIS:
        law_thesis(law, P, S, order)
    else:
        law_consensus(law, P, S, order)
