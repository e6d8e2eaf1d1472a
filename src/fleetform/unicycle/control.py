"""The formation-tracking controller of thesis Chapter 3 for unicycles, made well posed
(docs/thesis-errata.md, Chapter 3; docs/unicycle.md).

Per agent i and time t, batched over agents (arrays (n,); planar vectors as complex numbers,
:mod:`fleetform.unicycle.flatness`):

1. reference: ρ_f, R_f jets, ρ_{i,r} … ρ_{i,r}⁽⁴⁾ (3.20), (3.22), (3.58) and the flatness map
   (3.13)–(3.15) corrected: φ_r, v_r, ω_r, ω̇_r, f_r, τ_r;
2. position errors of the tracked point in F (3.23): ρ_e = R_fᵀ(ρ_r − ρ), ν_e = R_fᵀ(ρ̇_r − ρ̇);
3. coupling law → the virtual input û (3.25)/(3.72): ``none`` û = −k_ρσ(ρ_e) − K_νσ(ν_e);
   ``thesis`` generalized coordinates (3.68) ρ̃ = K̃_ρρ_e, ν̃ = K̃_νν_e, Ũ = −k_ρσ(ρ̃) − K_νσ(ν̃),
   û = K̃_ν⁻¹Ũ (the acceleration error each robot realises; its force is m_i times it, i.e. the
   stacked forces are (M K̃⁻¹)Ũ — docs/thesis-errata.md (3.75)/(3.80), not K̃⁻¹MŨ); ``consensus`` the saturated
   edge-potential law of docs/thesis-errata.md (Findings). The desired inertial acceleration is
   a_d = ρ̈_r − R_f û, so that ν̇_e = −S̄(ω_f)ν_e + û (3.24b) when it is realised;
4. realisation of a_d by (f, τ):

   ``backstepping`` (R1) — f along the body axis, the heading rate as the virtual input of the
   lateral part: with q = Rᵀa_d (body frame), f = m q₁, and the robot's acceleration
   R(f/m e1 + vω e2) equals a_d iff ω = ω_c = q₂ / v. The desired heading R_d (D → R_i) has the
   rate ω_d = ω_c − ω_r (Ṙ_d = R_d S̄(ω_d), (3.53a)) and is a controller state; R_e = R_dᵀR_rᵀR
   (3.44a), ω_e = ω − ω_r − ω_d (3.44b), and (3.59) τ = τ_r + Jω̇_d + ½c_R Tr(R_eḠ) − c_ω ω_e gives
   exactly the closed loop (2.57) of Theorem 2.2.2 with V = ½c_R Tr(I − R_e) + ½Jω_e² (2.58),
   V̇ = −c_ω ω_e². ω̇_d = ω̇_c − ω̇_r with ω̇_c = Im(q̇)/v − Im(q) v̇/v², q̇ = −iωq + Rᵀȧ_d,
   ȧ_d = ρ⃛_r − Ṙ_f û − R_f û̇, û̇ from the law along the *actual* ν̇_e (the robot's acceleration
   with the commanded f and the measured ω), v̇ = f/m: nothing needs τ, so there is **no algebraic
   loop** (docs/thesis-errata.md (3.51)–(3.59)); there is no square root either, so no feasibility condition
   (docs/thesis-errata.md (3.36)). Singular only at v = 0; the position loop is perturbed by the cascade term
   ν̇_e − (−S̄(ω_f)ν_e + û) = −v ω_e R_fᵀR e2.

   ``offaxle`` (R2) — the point p = ρ + d R e1 is tracked instead of ρ: p̈ = R[(f/m − dω²),
   (vω + dτ/J)], so f = m(q₁ + dω²), τ = (J/d)(q₂ − vω) with q = Rᵀa_d realise a_d exactly, with
   no derivative of û, no loop and no singularity; the heading is internal dynamics (for a
   reference with v_r > 0 it converges to φ_r, docs/unicycle.md). Reported heading errors are
   (3.16c)–(3.16d): φ_e = φ − φ_r, ω_e = ω − ω_r.

5. differential drive (3.10)–(3.11): F_L = ½(f − τ/b), F_R = ½(f + τ/b), each limited to ±F_max;
   the realised f = F_L + F_R, τ = b(F_R − F_L).

The printed design (3.33)–(3.43), (3.48)–(3.53) is kept as :func:`printed_force_and_heading` and
:func:`printed_omega_d` for the negative-control tests (docs/thesis-errata.md (3.36), (3.37), (3.51)–(3.59)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..coupling.graph import edge_pairs, k_tilde
from ..geometry.saturation import sigma_jet
from ..reference.signals import signal_jet, signal_jet_array
from .flatness import NPOS, PlanarReference, formation_jets, planar_flatness, reference_jets, rotation_jet
from .model import UnicycleScenario

__all__ = [
    "FAULT_NAMES",
    "Plan",
    "Evaluation",
    "ReferenceGrid",
    "reference",
    "reference_grid",
    "evaluate",
    "plan",
    "printed_force_and_heading",
    "printed_omega_d",
    "virtual_input",
    "wheel_forces",
]

# state layout per agent (columns of X, shape (n, NX))
X_RHO = 0  #: ρ = (x, y) (m, I): columns 0, 1
X_PHI = 2  #: heading φ (rad), R = R(φ): B_i → I
X_V = 3  #: forward speed v (m/s), ρ̇ = R v e1 (3.9a)
X_OMEGA = 4  #: rate ω (rad/s) (3.9c)
X_THD = 5  #: angle θ_d (rad) of the desired heading R_d (D_i → R_i), backstepping only
X_W = 6  #: dissipated ∫ c_ω ω_e² dt (J), backstepping only
NX = 7

FAULT_NONE = 0
FAULT_NONFINITE = 1
FAULT_SINGULAR_V = 2
FAULT_DIVERGED = 3
FAULT_REFERENCE = 4
FAULT_WHEEL = 5
FAULT_NAMES = {
    FAULT_NONFINITE: "non-finite value in the state or the controller",
    FAULT_SINGULAR_V: "singular heading rate: the backstepping ω_d = e2ᵀRᵀa_d / v needs v ≠ 0",
    FAULT_DIVERGED: "position error beyond integration.e_max (divergence)",
    FAULT_REFERENCE: "reference speed v_r ≤ formation.v_min (flatness (3.13)–(3.15) needs v_r > 0)",
    FAULT_WHEEL: "wheel force demand beyond params.wheel_force_max (integration.on_wheel_saturation = 'stop')",
}

LAW_NONE, LAW_THESIS, LAW_CONSENSUS = 0, 1, 2
_LAW_CODES = {"none": LAW_NONE, "thesis": LAW_THESIS, "consensus": LAW_CONSENSUS}


@dataclass(frozen=True)
class Plan:
    """Per-agent constants of one scenario, as arrays (n,) (packed once before a run)."""

    n: int
    m: np.ndarray
    J: np.ndarray
    b: np.ndarray
    F_max: np.ndarray
    k_rho: np.ndarray
    K_nu: np.ndarray  # (n, 2, 2)
    K_a: np.ndarray  # (n,) complex: K_ν z = K_a z + K_b z̄
    K_b: np.ndarray
    c_R: np.ndarray
    c_omega: np.ndarray
    p: tuple  # per agent: float or None (linear)
    law: int
    Kt_rho: np.ndarray  # (n, n) K̃_ρ = I − L_ρ
    Kt_nu: np.ndarray  # (n, n) K̃_ν = I − L_ν
    Kt_nu_inv: np.ndarray | None  # K̃_ν⁻¹ (thesis law; dense, K̃ checked for conditioning first)
    edges: tuple  # ((i, j, k̃_ρ, k̃_ν, p_edge), …)
    shapes: np.ndarray  # (n, 2, NPAR) signal parameters of p_i
    formation: object
    backstepping: bool
    d: float
    v_eps: float
    v_min: float
    e_max: float
    stop_on_wheel: bool


def plan(scenario: UnicycleScenario) -> Plan:
    """Pack a (checked) scenario into the constant arrays of the controller."""
    agents = scenario.agents
    names = scenario.names
    n = len(agents)
    law = _LAW_CODES[scenario.law]
    Kr, Kn = (K.toarray() for K in k_tilde(scenario.coupling, names))
    Kinv = np.linalg.inv(Kn) if law == LAW_THESIS else None
    ps = tuple(a.gains.p for a in agents)
    edges = tuple(
        (i, j, kr, kn, ps[min(i, j)]) for i, j, kr, kn in edge_pairs(scenario.coupling, names) if kr or kn
    )
    integ = scenario.integration
    K = np.array([a.gains.K_nu for a in agents])
    return Plan(
        n=n,
        m=np.array([a.params.mass for a in agents]),
        J=np.array([a.params.inertia for a in agents]),
        b=np.array([a.params.wheel_base for a in agents]),
        F_max=np.array([a.params.wheel_force_max for a in agents]),
        k_rho=np.array([a.gains.k_rho for a in agents]),
        K_nu=K,
        K_a=0.5 * ((K[:, 0, 0] + K[:, 1, 1]) + 1j * (K[:, 1, 0] - K[:, 0, 1])),
        K_b=0.5 * ((K[:, 0, 0] - K[:, 1, 1]) + 1j * (K[:, 1, 0] + K[:, 0, 1])),
        c_R=np.array([a.gains.c_R for a in agents]),
        c_omega=np.array([a.gains.c_omega for a in agents]),
        p=ps,
        law=law,
        Kt_rho=Kr,
        Kt_nu=Kn,
        Kt_nu_inv=Kinv,
        edges=edges,
        shapes=np.stack([np.ascontiguousarray(a.shape.params) for a in agents]),
        formation=scenario.formation,
        backstepping=scenario.controller.realisation == "backstepping",
        d=float(scenario.controller.offaxle_distance),
        v_eps=float(integ.v_eps),
        v_min=float(scenario.formation.v_min),
        e_max=float(integ.e_max),
        stop_on_wheel=integ.on_wheel_saturation == "stop",
    )


# --- references -----------------------------------------------------------------------------------


def reference(P: Plan, t: float):
    """Formation jets (ρ_f, φ_f, R_f; (NPOS,)) and every agent's reference unicycle at time t."""
    rho_f, psi, R_f = formation_jets(P.formation, t)
    pj = np.empty((NPOS, P.n), dtype=complex)
    for i in range(P.n):
        jet = signal_jet_array(P.shapes[i], t, NPOS - 1)
        pj[:, i] = jet[:, 0] + 1j * jet[:, 1]
    ref = planar_flatness(reference_jets(rho_f, R_f, pj), P.m, P.J)
    return rho_f, psi, R_f, ref


@dataclass(frozen=True)
class ReferenceGrid:
    """:func:`reference` on a time grid, time-first: rho_f, R_f (T, NPOS) complex, psi (T, NPOS),
    rho (T, NPOS, n) complex, phi, tau, H (T, n), v (T, 4, n), omega, f (T, 3, n)."""

    rho_f: np.ndarray
    psi: np.ndarray
    R_f: np.ndarray
    rho: np.ndarray
    phi: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    f: np.ndarray
    tau: np.ndarray
    H: np.ndarray

    def at(self, k: int):
        """(ρ_f, φ_f, R_f jets, PlanarReference) at grid index k, as :func:`reference` returns."""
        ref = PlanarReference(rho=self.rho[k], phi=self.phi[k], v=self.v[k], omega=self.omega[k], f=self.f[k],
                              tau=self.tau[k], H=self.H[k])  # fmt: skip
        return self.rho_f[k], self.psi[k], self.R_f[k], ref


def reference_grid(P: Plan, times: np.ndarray) -> ReferenceGrid:
    """The formation and every reference unicycle at all ``times`` (s) at once (vectorized flatness)."""
    T = len(times)
    rf = np.empty((T, NPOS, 2))
    ps = np.empty((T, NPOS, 1))
    pj = np.empty((P.n, T, NPOS, 2))
    rf_par = np.ascontiguousarray(P.formation.rho_f.params)
    psi_par = np.ascontiguousarray(P.formation.psi.params)
    for k, t in enumerate(times):
        t = float(t)
        signal_jet(rf_par, t, NPOS - 1, rf[k])
        signal_jet(psi_par, t, NPOS - 1, ps[k])
        for i in range(P.n):
            signal_jet(P.shapes[i], t, NPOS - 1, pj[i, k])
    rho_f = (rf[..., 0] + 1j * rf[..., 1]).T  # (NPOS, T)
    psi = ps[..., 0].T
    R_f = rotation_jet(psi)
    p = (pj[..., 0] + 1j * pj[..., 1]).transpose(2, 1, 0)  # (NPOS, T, n)
    ref = planar_flatness(reference_jets(rho_f, R_f, p), P.m, P.J)
    return ReferenceGrid(
        rho_f=rho_f.T.copy(), psi=psi.T.copy(), R_f=R_f.T.copy(), rho=np.moveaxis(ref.rho, 0, 1).copy(),
        phi=ref.phi, v=np.moveaxis(ref.v, 0, 1).copy(), omega=np.moveaxis(ref.omega, 0, 1).copy(),
        f=np.moveaxis(ref.f, 0, 1).copy(), tau=ref.tau, H=ref.H,
    )  # fmt: skip


# --- coupling laws (3.25), (3.68), (3.72), consensus ------------------------------------------------


def _sat(x: complex, xd: complex, p) -> tuple[complex, complex]:
    """σ_p(x) and its time derivative along ẋ; x embedded in R³ with z = 0 (σ is radial)."""
    if p is None:  # the linear virtual input (3.25) as printed
        return x, xd
    s, sd, _ = sigma_jet((x.real, x.imag, 0.0), (xd.real, xd.imag, 0.0), (0.0, 0.0, 0.0), p)
    return complex(s[0], s[1]), complex(sd[0], sd[1])


def _K(P: Plan, z: np.ndarray) -> np.ndarray:
    """K_ν z for the 2×2 gains K_ν (n, 2, 2) on planar vectors z (n,) complex: a real-linear map of
    R² is z ↦ a z + b z̄ with a = ((K₀₀ + K₁₁) + i(K₁₀ − K₀₁))/2, b = ((K₀₀ − K₁₁) + i(K₁₀ + K₀₁))/2."""
    return P.K_a * z + P.K_b * np.conj(z)


def _pd(P: Plan, e, ed, w, wd):
    """−k_ρσ(e) − K_νσ(w) and its time derivative, per agent."""
    n = P.n
    se = np.empty(n, dtype=complex)
    sed = np.empty(n, dtype=complex)
    sw = np.empty(n, dtype=complex)
    swd = np.empty(n, dtype=complex)
    for i in range(n):
        se[i], sed[i] = _sat(complex(e[i]), complex(ed[i]), P.p[i])
        sw[i], swd[i] = _sat(complex(w[i]), complex(wd[i]), P.p[i])
    return -P.k_rho * se - _K(P, sw), -P.k_rho * sed - _K(P, swd)


def _solve(P: Plan, b: np.ndarray) -> np.ndarray:
    """K̃_ν⁻¹ b: the solve of (3.75) corrected. K̃⁻¹ is dense on a connected graph (every robot's
    input depends on its whole component), so it is formed once (n is small for ground robots)."""
    return P.Kt_nu_inv @ b


def virtual_input(P: Plan, rho_e, nu_e, rho_e_d=None, nu_e_d=None):
    """The virtual input û (n,) (m/s², in F) of the coupling law and its time derivative û̇ along
    the given error derivatives (zeros if omitted). Returns (û, û̇, Ũ) with Ũ the law's generalized
    input (Ũ = û for laws ``none`` and ``consensus``)."""
    z = np.zeros(P.n, dtype=complex)
    rho_e_d = z if rho_e_d is None else rho_e_d
    nu_e_d = z if nu_e_d is None else nu_e_d
    if P.law == LAW_THESIS:  # (3.68), (3.72), (3.75) corrected
        Ut, Utd = _pd(P, P.Kt_rho @ rho_e, P.Kt_rho @ rho_e_d, P.Kt_nu @ nu_e, P.Kt_nu @ nu_e_d)
        return _solve(P, Ut), _solve(P, Utd), Ut
    u, ud = _pd(P, rho_e, rho_e_d, nu_e, nu_e_d)
    if P.law == LAW_CONSENSUS:  # − Σ_j k̃_ρ,ij σ(ρ_i − ρ_j) − Σ_j k̃_ν,ij σ(ν_i − ν_j)
        for i, j, kr, kn, p in P.edges:
            s, sd = _sat(complex(rho_e[i] - rho_e[j]), complex(rho_e_d[i] - rho_e_d[j]), p)
            w, wd = _sat(complex(nu_e[i] - nu_e[j]), complex(nu_e_d[i] - nu_e_d[j]), p)
            u[i] -= kr * s + kn * w
            u[j] += kr * s + kn * w
            ud[i] -= kr * sd + kn * wd
            ud[j] += kr * sd + kn * wd
    return u, ud, u


# --- differential drive (3.10)–(3.11) ----------------------------------------------------------------


def wheel_forces(f, tau, b):
    """(F_L, F_R) = ½(f ∓ τ/b) (3.11) (N)."""
    return 0.5 * (f - tau / b), 0.5 * (f + tau / b)


@dataclass
class Evaluation:
    """One controller evaluation for all agents (arrays (n,), SI units; complex = planar (x, y)).

    dX: (n, NX) time derivative of the state; fault: code (0 none), agent index, value."""

    dX: np.ndarray
    fault: int
    fault_agent: int
    fault_value: float
    rho_f: complex
    phi_f: float
    rho_r: np.ndarray
    phi_r: np.ndarray
    v_r: np.ndarray
    omega_r: np.ndarray
    f_r: np.ndarray
    tau_r: np.ndarray
    rho_e: np.ndarray  # (3.23a) of the centre ρ
    nu_e: np.ndarray  # (3.23b) of the centre ρ
    rho_e_point: np.ndarray  # errors of the tracked point (ρ, or p for offaxle)
    nu_e_point: np.ndarray
    u: np.ndarray  # û
    u_dot: np.ndarray  # û̇ along the actual loop (backstepping; zeros for offaxle, which needs none)
    U_t: np.ndarray  # Ũ
    f_cmd: np.ndarray
    tau_cmd: np.ndarray
    f: np.ndarray
    tau: np.ndarray
    F_L: np.ndarray
    F_R: np.ndarray
    F_L_cmd: np.ndarray
    F_R_cmd: np.ndarray
    saturated: np.ndarray
    phi_e: np.ndarray
    omega_e: np.ndarray
    omega_d: np.ndarray
    omega_d_dot: np.ndarray
    V_heading: np.ndarray


def evaluate(P: Plan, t: float, X: np.ndarray, ref=None) -> Evaluation:
    """The controller and the closed-loop vector field at time t (s) and state X (n, NX).

    ref: the reference at t as :func:`reference` returns it (e.g. ``ReferenceGrid.at(k)``), or None
    to compute it here."""
    rho_f, psi, R_f, ref = reference(P, t) if ref is None else ref
    Rf = R_f[0]
    Rf_t = np.conj(Rf)
    wf = psi[1]  # ω_f = φ̇_f
    rho = X[:, X_RHO] + 1j * X[:, X_RHO + 1]
    phi = X[:, X_PHI]
    v = X[:, X_V]
    om = X[:, X_OMEGA]
    H = np.exp(1j * phi)  # R = R(φ)
    rr = ref.rho
    om_r, omd_r = ref.omega[0], ref.omega[1]
    rho_e = Rf_t * (rr[0] - rho)  # (3.23a)
    nu_e = Rf_t * (rr[1] - v * H)  # (3.23b)
    fault, agent, value = FAULT_NONE, -1, 0.0
    bad = np.flatnonzero(~(ref.v[0] > P.v_min))
    if bad.size:
        fault, agent, value = FAULT_REFERENCE, int(bad[0]), float(ref.v[0][bad[0]])
    if P.backstepping:
        pe, ne = rho_e, nu_e
        u, _, Ut = virtual_input(P, pe, ne)
        a_d = rr[2] - Rf * u  # desired inertial acceleration
        q = np.conj(H) * a_d  # in B
        f = P.m * q.real
        ok_v = np.abs(v) >= P.v_eps
        if not ok_v.all():
            if fault == FAULT_NONE:
                k = int(np.flatnonzero(~ok_v)[0])
                fault, agent, value = FAULT_SINGULAR_V, k, float(v[k])
            v = np.where(ok_v, v, P.v_eps)  # keeps the (discarded) stage finite
        om_c = q.imag / v
        om_d = om_c - om_r
        rho_dd = H * (f / P.m + 1j * v * om)  # the robot's actual acceleration (3.9)
        pe_d = -1j * wf * pe + ne  # (3.24a)
        ne_d = -1j * wf * ne + Rf_t * (rr[2] - rho_dd)  # (3.24b), along the actual loop
        _, ud, _ = virtual_input(P, pe, ne, pe_d, ne_d)
        a_d_dot = rr[3] - 1j * wf * Rf * u - Rf * ud
        q_dot = -1j * om * q + np.conj(H) * a_d_dot
        om_c_dot = q_dot.imag / v - q.imag * (f / P.m) / v**2
        omd_d = om_c_dot - omd_r
        phi_e = phi - ref.phi - X[:, X_THD]  # R_e = R_dᵀ R_rᵀ R (3.44a)
        om_e = om - om_r - om_d  # (3.44b)
        # (3.59): ½ c_R Tr(R_e Ḡ) = −c_R sin φ_e
        tau = ref.tau + P.J * omd_d - P.c_R * np.sin(phi_e) - P.c_omega * om_e
    else:
        d = P.d
        Hr = ref.H
        pe = Rf_t * (rr[0] + d * Hr - (rho + d * H))
        ne = Rf_t * (rr[1] + 1j * d * om_r * Hr - H * (v + 1j * d * om))
        u, _, Ut = virtual_input(P, pe, ne)
        a_d = rr[2] + d * Hr * (1j * omd_r - om_r**2) - Rf * u
        q = np.conj(H) * a_d
        f = P.m * (q.real + d * om**2)
        tau = (P.J / d) * (q.imag - v * om)
        om_d = np.zeros(P.n)
        omd_d = np.zeros(P.n)
        ud = np.zeros(P.n, dtype=complex)
        phi_e = phi - ref.phi  # (3.16c)
        om_e = om - om_r  # (3.16d)
    F_Lc, F_Rc = wheel_forces(f, tau, P.b)
    F_L = np.clip(F_Lc, -P.F_max, P.F_max)
    F_R = np.clip(F_Rc, -P.F_max, P.F_max)
    sat = (F_L != F_Lc) | (F_R != F_Rc)
    if sat.any() and P.stop_on_wheel and fault == FAULT_NONE:
        k = int(np.flatnonzero(sat)[0])
        fault, agent, value = FAULT_WHEEL, k, float(max(abs(F_Lc[k]), abs(F_Rc[k])))
    f_real = F_L + F_R
    tau_real = P.b * (F_R - F_L)
    dX = np.empty((P.n, NX))
    vel = X[:, X_V] * H
    dX[:, X_RHO] = vel.real
    dX[:, X_RHO + 1] = vel.imag
    dX[:, X_PHI] = om
    dX[:, X_V] = f_real / P.m
    dX[:, X_OMEGA] = tau_real / P.J
    if P.backstepping:
        dX[:, X_THD] = om_d
        dX[:, X_W] = P.c_omega * om_e**2
    else:
        dX[:, X_THD] = 0.0
        dX[:, X_W] = 0.0
    V = P.c_R * (1.0 - np.cos(phi_e)) + 0.5 * P.J * om_e**2  # (2.58)
    if fault == FAULT_NONE and not np.all(np.isfinite(dX)):
        k = int(np.flatnonzero(~np.all(np.isfinite(dX), axis=1))[0])
        fault, agent, value = FAULT_NONFINITE, k, math.nan
    return Evaluation(
        dX=dX, fault=fault, fault_agent=agent, fault_value=value, rho_f=complex(rho_f[0]), phi_f=float(psi[0]),
        rho_r=rr[0], phi_r=ref.phi, v_r=ref.v[0], omega_r=om_r, f_r=ref.f[0], tau_r=ref.tau,
        rho_e=rho_e, nu_e=nu_e, rho_e_point=pe, nu_e_point=ne, u=u, u_dot=ud, U_t=Ut, f_cmd=f, tau_cmd=tau,
        f=f_real, tau=tau_real, F_L=F_L, F_R=F_R, F_L_cmd=F_Lc, F_R_cmd=F_Rc, saturated=sat,
        phi_e=np.angle(np.exp(1j * phi_e)), omega_e=om_e, omega_d=om_d, omega_d_dot=omd_d, V_heading=V,
    )  # fmt: skip


# --- the printed design, for the negative-control tests ------------------------------------------------


def printed_force_and_heading(F: complex, m: float, v: float, omega: float):
    """The printed realisation (3.33)–(3.43) for one agent.

    F = F_x + i F_y (N, in R_i) of (3.33); returns (margin, f, R_d) with margin = ‖F‖² − (m v ω)²
    ((3.35)–(3.36); negative: no real f), f = sgn(F_x)√margin (3.37) (NaN if margin < 0) and the
    desired heading (3.43) as a unit complex number (l_o + i l_a)/l_h, (3.48)–(3.49)."""
    margin = abs(F) ** 2 - (m * v * omega) ** 2
    f = math.copysign(math.sqrt(margin), F.real) if margin >= 0 else math.nan
    l_o = F.real * f + F.imag * m * v * omega  # (3.48a)
    l_a = F.imag * f - F.real * m * v * omega  # (3.48b)
    l_h = abs(F) ** 2  # (3.48c)
    return margin, f, complex(l_o, l_a) / l_h


def printed_omega_d(
    F: complex, F_dot: complex, m: float, v: float, v_dot: float, omega: float, omega_dot: float
):
    """ω_d of the printed design (3.50)–(3.53b), with ḟ of (3.52d).

    The inputs include ω̇ = τ/J: ω_d depends on the torque it is used to compute — the algebraic
    loop of docs/thesis-errata.md (3.51)–(3.59) (and ω̇_d then needs ω̈, i.e. τ̇)."""
    margin, f, Rd = printed_force_and_heading(F, m, v, omega)
    Fx, Fy, Fxd, Fyd = F.real, F.imag, F_dot.real, F_dot.imag
    c = m * v * omega
    cd = m * (v_dot * omega + v * omega_dot)
    fd = (Fx * Fxd + Fy * Fyd - c * cd) / f  # (3.52d)
    l_o = Fx * f + Fy * c
    l_a = Fy * f - Fx * c
    l_h = Fx * Fx + Fy * Fy
    l_o_d = Fxd * f + Fx * fd + Fyd * c + Fy * cd  # (3.51a)
    l_a_d = Fyd * f + Fy * fd - Fxd * c - Fx * cd  # (3.51b)
    l_h_d = 2.0 * (Fxd * Fx + Fyd * Fy)  # (3.51c)
    g_cos = l_o_d / l_h - l_o * l_h_d / l_h**2  # (3.50a)
    g_sin = l_a_d / l_h - l_a * l_h_d / l_h**2  # (3.50b)
    return Rd.real * g_sin - Rd.imag * g_cos  # (3.53b)
