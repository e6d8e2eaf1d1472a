"""Integral action in the position loop: a bounded integrator ξ and the disturbance acceleration it
estimates, with exact time derivatives (issue 13, docs/robust.md).

The controller's model of the plant gains an estimated external acceleration D̂ (m/s², inertial I):

  ρ̈ = g e3 − R e3 f/m + D̂,        D̂ = −k_i σ_p(ξ)                  (‖D̂‖ < k_i)
  ξ̇ = γ (e_p − c(e_p) ψ(‖ξ‖) ξ/‖ξ‖),   e_p = ρ_r − ρ, c = √(1 + ‖e_p‖²)   (anti-windup)
  ψ(s) = ((s − ξ_max)/w)³ for s > ξ_max, else 0

so h = m(g e3 − ρ̈_r + R_f û + D̂) (the thrust also cancels the estimate) and the model acceleration
that the sweeps differentiate contains D̂. In steady state (ρ_e = 0, so ξ̇ = 0) D̂ equals the true
unmodelled acceleration: the model the exact ω_d, ω̇_d are computed for is then the plant.

Exactness: ξ̇ needs e_p and ξ̈ needs ė_p = e_v = ρ̇_r − Rν, both *measured* quantities of sweep 0, so
D̂, D̂̇, D̂̈ are exact along the actual closed loop whatever the disturbance (no model enters them).

ξ (m) integrates the position error at the rate γ (1/s); near ξ = 0 the loop is
s³ + K_ν s² + k_ρ s + γ k_i (scalar gains: stable iff K_ν k_ρ > γ k_i, Routh).

Anti-windup: inside ‖ξ‖ ≤ ξ_max the integrator is a pure integral; beyond, d‖ξ‖/dt ≤ γ(‖e_p‖ − c ψ) < 0
as soon as ψ ≥ 1, so ‖ξ‖ ≤ max(‖ξ(0)‖, ξ_max + w) for all t (ψ is C², so ξ̈ is C¹ and ω̇_d
continuous; ξ⃛ has a kink where ‖ξ‖ crosses ξ_max).
"""

from __future__ import annotations

import math

from .._jit import njit
from ..geometry.saturation import sigma_jet
from ..geometry.vec import add, dot, load3, load9, matTvec, matvec, scale, store3, sub
from ..vehicles import layout as L


@njit(inline="always")
def integrator_jet(xi, e_p, e_v, gamma, xi_max, band):
    """(ξ̇, ξ̈) of the bounded integrator (module docstring) for ξ (m), e_p (m), e_v = ė_p (m/s)."""
    s = math.sqrt(dot(xi, xi))
    if not s > xi_max:
        return scale(gamma, e_p), scale(gamma, e_v)
    c = math.sqrt(1.0 + dot(e_p, e_p))
    cd = dot(e_p, e_v) / c
    z = (s - xi_max) / band
    psi = z * z * z
    n = scale(1.0 / s, xi)
    xid = scale(gamma, sub(e_p, scale(c * psi, n)))
    sd = dot(n, xid)
    psid = 3.0 * z * z * sd / band
    nd = scale(1.0 / s, sub(xid, scale(sd, n)))
    # ξ̈ = γ (e_v − (ċψ + cψ̇) n − cψ ṅ)
    xidd = scale(gamma, sub(sub(e_v, scale(cd * psi + c * psid, n)), scale(c * psi, nd)))
    return xid, xidd


@njit(inline="always")
def integral_sweep(i, X, P, Rf, S):
    """ξ, ξ̇, ξ̈ and D̂, D̂̇, D̂̈ = −k_i d^k/dt^k σ_p(ξ) of agent i, written to S (after sweep 0).

    Rf: R_f (3×3 tuple). ξ is read from X[i, X_XI] when the state has the block (else 0: a controller evaluated on a
    bare 19-column state, e.g. a reference scan)."""
    row = S[i]
    xi = load3(X[i], L.X_XI) if X.shape[1] >= L.NX_ROBUST else (0.0, 0.0, 0.0)
    e_p = matvec(Rf, load3(row, L.S_RHO_E))  # ρ_r − ρ  (I)
    e_v = matvec(Rf, load3(row, L.S_NU_E))  # ρ̇_r − Rν (I)
    xid, xidd = integrator_jet(xi, e_p, e_v, P[i, L.P_XIRATE], P[i, L.P_XIMAX], P[i, L.P_XIBAND])
    store3(row, L.S_XI, xi)
    store3(row, L.S_XI + 3, xid)
    store3(row, L.S_XI + 6, xidd)
    s0, s1, s2 = sigma_jet(xi, xid, xidd, P[i, L.P_PSAT])
    k_i = P[i, L.P_KI]
    store3(row, L.S_DHAT, scale(-k_i, s0))
    store3(row, L.S_DHAT + 3, scale(-k_i, s1))
    store3(row, L.S_DHAT + 6, scale(-k_i, s2))


@njit(inline="always")
def integral_on(P, i):
    """True if agent i uses integral action (k_i > 0)."""
    return P[i, L.P_KI] > 0.0


@njit(inline="always")
def with_estimate(P, i, row, order, v):
    """v + D̂^(order) if agent i uses integral action, else v unchanged (the thesis path)."""
    if P[i, L.P_KI] > 0.0:
        return add(v, load3(row, L.S_DHAT + 3 * order))
    return v


@njit(inline="always")
def robust_state_derivative(x, P_i, a, dx):
    """dx of the optional state block (columns NX … NX_ROBUST − 1): ξ̇ from the controller's last
    evaluation (held like the thrust under zero-order hold), and 0 for the reserved mass estimate.

    With P_PLANT_EST set, the plant also feels the estimated force m D̂ (ν̇ += Rᵀ D̂): the plant is
    then the controller's certainty-equivalence model, for which ω_d, ω̇_d must be exact (tests)."""
    on = P_i[L.P_KI] > 0.0
    for k in range(3):
        dx[L.X_XI + k] = a[L.A_XI_DOT + k] if on else 0.0
    dx[L.X_MHAT] = 0.0
    if on and P_i[L.P_PLANT_EST] != 0.0:
        dv = matTvec(load9(x, L.ROT), (a[L.A_DHAT], a[L.A_DHAT + 1], a[L.A_DHAT + 2]))
        for k in range(3):
            dx[L.NU + k] += dv[k]
