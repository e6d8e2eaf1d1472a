"""The virtual structure of thesis Section 4.2.1: formation frame (ρ_f(t), R_f(t)) and shape
vectors p_i(t) composed into per-agent reference jets ρ_{i,r} = ρ_f + R_f p_i (4.41), (4.56).

R_f(t) = exp(ψ(t) S(a)) rotates the formation frame F about a fixed unit axis a by the angle
ψ(t) (thesis (4.87b): a = e3, ψ = t). Then Ṙ_f = R_f S(ω_f) with ω_f = ψ̇ a in F, and all
derivatives of R_f follow from one Leibniz recursion R_f^(k+1) = Σ_j C(k,j) R_f^(j) S(ω_f^(k−j)).

Jets are arrays (K+1, …): row k is the k-th time derivative. Matrices are flattened row-major
to 9 entries. Orders used: ρ_f, p_i up to ρ⁽⁴⁾ (the reference thrust and torque need it, (4.55)),
R_f up to R_f⁽⁴⁾, ω_f up to ω_f⁽³⁾.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from ..geometry.so3 import exp_so3
from ..geometry.vec import load3, load9, matvec, skew
from .signals import signal_jet_inline

#: binomial coefficients C(k, j) for k, j ≤ 5
BINOM = np.array([[1, 0, 0, 0, 0, 0],
                  [1, 1, 0, 0, 0, 0],
                  [1, 2, 1, 0, 0, 0],
                  [1, 3, 3, 1, 0, 0],
                  [1, 4, 6, 4, 1, 0],
                  [1, 5, 10, 10, 5, 1]], dtype=np.float64)  # fmt: skip

#: number of derivative rows kept for positions (value … 4th derivative); formation_frame_jets
#: writes its rows one by one for this value
NPOS = 5


@njit(inline="always")
def leibniz_matmat(A, B, k, out):
    """out[:] = d^k/dt^k (A B) = Σ_j C(k, j) A^(j) B^(k−j) for matrix jets A, B (≥k+1, 9)."""
    # accumulated in registers and stored once (out may be a row of A: no aliasing through memory);
    # the same sums in the same order as Σ_j over out[e] += c acc. A term whose B row is exactly
    # zero (ω_f⁽ᵐ⁾ = 0: ψ affine in t) is ±0 and is skipped: tot starts at +0 and is never −0
    # (+0 + ±0 = +0, x + ±0 = x, and a sum that cancels rounds to +0), so the result is the
    # same bits.
    live = 0  # bit j set: row k − j of B is not all zero
    for j in range(k + 1):
        for e in range(9):
            if B[k - j, e] != 0.0:
                live |= 1 << j
                break
    for r in range(3):
        for s in range(3):
            tot = 0.0
            for j in range(k + 1):
                if not (live >> j) & 1:
                    continue
                acc = 0.0
                for q in range(3):
                    acc += A[j, 3 * r + q] * B[k - j, 3 * q + s]
                tot += BINOM[k, j] * acc
            out[3 * r + s] = tot


@njit(inline="always")
def _row_times_skew(A, j, r, w):
    """Row r of A^(j) S(w), S(w) = skew(w) (:func:`fleetform.geometry.vec.skew`), without the
    products with S's diagonal (+0) that :func:`leibniz_matmat` adds. Each entry is that sum's
    value up to the sign of a zero: the left-out product is ±0, S's other entries are ±w exactly
    (A (−w) = −(A w)), and addition commutes."""
    a0 = A[j, 3 * r]
    a1 = A[j, 3 * r + 1]
    a2 = A[j, 3 * r + 2]
    return (a1 * w[2] - a2 * w[1], a2 * w[0] - a0 * w[2], a0 * w[1] - a1 * w[0])


@njit(inline="always")
def leibniz_skew(A, w_jet, k, out):
    """out[:] = d^k/dt^k (A S(w)) = Σ_j C(k, j) A^(j) S(w^(k−j)) for a matrix jet A (≥k+1, 9) and
    a vector jet w (≥k+1, 3): :func:`leibniz_matmat` with B = S(w), bit for bit for finite A
    (tested), in 2 products per entry instead of 3 (R_f⁽ᵏ⁺¹⁾ of the formation frame, docs/design.md).
    The entries of :func:`_row_times_skew` may differ from leibniz_matmat's only in the sign of a
    zero, and the sum over j starts at +0 as there, which removes it (+0 + ±0 = +0, and a partial
    sum begun at +0 is never −0). A term whose w row is zero is skipped, as there."""
    live = 0  # bit j set: row k − j of w is not all zero
    for j in range(k + 1):
        m = k - j
        if w_jet[m, 0] != 0.0 or w_jet[m, 1] != 0.0 or w_jet[m, 2] != 0.0:
            live |= 1 << j
    for r in range(3):
        t0 = 0.0
        t1 = 0.0
        t2 = 0.0
        for j in range(k + 1):
            if not (live >> j) & 1:
                continue
            m = k - j
            x = _row_times_skew(A, j, r, (w_jet[m, 0], w_jet[m, 1], w_jet[m, 2]))
            c = BINOM[k, j]
            t0 += c * x[0]
            t1 += c * x[1]
            t2 += c * x[2]
        out[3 * r] = t0
        out[3 * r + 1] = t1
        out[3 * r + 2] = t2


@njit
def leibniz_matvec(A, v, k):
    """d^k/dt^k (A v) = Σ_j C(k, j) A^(j) v^(k−j) for a matrix jet A (≥k+1, 9) and a vector jet
    v (≥k+1, 3). Returns a 3-tuple. This is (4.56a–d)."""
    x = 0.0
    y = 0.0
    z = 0.0
    for j in range(k + 1):
        c = BINOM[k, j]
        w = matvec(load9(A[j], 0), load3(v[k - j], 0))
        x += c * w[0]
        y += c * w[1]
        z += c * w[2]
    return (x, y, z)


@njit
def formation_frame_jets(rho_f_par, psi_par, axis, t, rho_f_jet, psi_jet, Rf_jet, wf_jet, W_jet):
    """Evaluate the formation frame at time t into preallocated jets.

    rho_f_par: (3, NPAR) signal parameters of ρ_f (m, NED); psi_par: (1, NPAR) of ψ (rad);
    axis: (3,) unit rotation axis a of R_f (the same in I and F). Writes rho_f_jet (NPOS, 3),
    psi_jet (NPOS, 1), Rf_jet (NPOS, 9) = R_f … R_f⁽⁴⁾, wf_jet (NPOS−1, 3) = ω_f … ω_f⁽³⁾
    (rad/s, in F) and W_jet (NPOS−1, 9) = S(ω_f) … S(ω_f⁽³⁾).
    """
    formation_frame_jets_inline(
        rho_f_par, psi_par, axis, t, rho_f_jet, psi_jet, Rf_jet, wf_jet, W_jet, None, None
    )


@njit(inline="always")
def formation_frame_jets_inline(
    rho_f_par, psi_par, axis, t, rho_f_jet, psi_jet, Rf_jet, wf_jet, W_jet, rho_f_npoly, psi_npoly
):
    """:func:`formation_frame_jets` inlined into its caller (the agent-SIMD path's step loop, where
    the call's ≈ 60 arguments cost ≈ 17 ns of a 700 ns step at n = 1). ``rho_f_npoly``,
    ``psi_npoly``: the signals' :func:`fleetform.reference.signals.poly_lengths`, found once for
    a run, or None (found at each call). ``W_jet`` None: S(ω_f)'s jet is not written (R_f's
    jets are computed from ω_f's rows, :func:`leibniz_skew`)."""
    # the orders are constants, each call inlined and its loops unrolled (at n = 1 the frame is
    # most of a step of the agent-SIMD path); the same operations in the same order as loops
    signal_jet_inline(rho_f_par, t, NPOS - 1, rho_f_jet, rho_f_npoly)
    signal_jet_inline(psi_par, t, NPOS - 1, psi_jet, psi_npoly)
    a = (axis[0], axis[1], axis[2])
    psi = psi_jet[0, 0]
    R0 = exp_so3((psi * a[0], psi * a[1], psi * a[2]))
    for e in range(9):
        Rf_jet[0, e] = R0[e]
    _omega_row(psi_jet, a, 0, wf_jet, W_jet)
    _omega_row(psi_jet, a, 1, wf_jet, W_jet)
    _omega_row(psi_jet, a, 2, wf_jet, W_jet)
    _omega_row(psi_jet, a, 3, wf_jet, W_jet)
    # R_f^(k+1) = d^k/dt^k (R_f S(ω_f)), k = 0 … NPOS − 2 (W_jet's products, from ω_f's rows)
    leibniz_skew(Rf_jet, wf_jet, 0, Rf_jet[1])
    leibniz_skew(Rf_jet, wf_jet, 1, Rf_jet[2])
    leibniz_skew(Rf_jet, wf_jet, 2, Rf_jet[3])
    leibniz_skew(Rf_jet, wf_jet, 3, Rf_jet[4])


@njit(inline="always")
def _omega_row(psi_jet, a, k, wf_jet, W_jet):
    """Row k of the ω_f and S(ω_f) jets: ω_f^(k) = ψ^(k+1) a (S(ω_f) not written if W_jet is None)."""
    w = psi_jet[k + 1, 0]
    wf_jet[k, 0] = w * a[0]
    wf_jet[k, 1] = w * a[1]
    wf_jet[k, 2] = w * a[2]
    if W_jet is not None:
        S = skew((wf_jet[k, 0], wf_jet[k, 1], wf_jet[k, 2]))
        for e in range(9):
            W_jet[k, e] = S[e]


@njit
def agent_reference_position(rho_f_jet, Rf_jet, p_jet, k):
    """ρ_{i,r}^(k) = ρ_f^(k) + d^k/dt^k (R_f p_i), (4.41) and (4.56); returns a 3-tuple."""
    w = leibniz_matvec(Rf_jet, p_jet, k)
    return (rho_f_jet[k, 0] + w[0], rho_f_jet[k, 1] + w[1], rho_f_jet[k, 2] + w[2])
