"""Column layouts of the packed float64 arrays that the compiled hot path passes around.

Keeping every layout in one module lets the simulator, the ground station and the analysis read
the same arrays by name. Batched arrays have agents on the leading axis.

State ``X`` (n, NX) per agent, thesis (4.1): ρ (m, NED, in I), ν (m/s, in B), R (body→inertial,
row-major), ω (rad/s, in B), and W, the accumulated attitude dissipation ∫ ω_eᵀ K_ω ω_e dt (J),
integrated alongside so that V(t) − V(0) + W(t) can be checked at round-off.

Parameters ``P`` (n, NP) per agent: mass m (kg), gravity g (m/s²), k_ρ, κ (scalar K_R, ERRATA),
saturation order p, k_s (3), J (kg m², 3×3), J⁻¹, K_ν (3×3), K_ω (3×3), and the agent's
per-agent fault limits.
"""

from __future__ import annotations

# --- state X ---
RHO = 0
NU = 3
ROT = 6
OMEGA = 15
WDISS = 18
NX = 19

# --- parameters P ---
P_M = 0
P_G = 1
P_KRHO = 2
P_KAPPA = 3
P_PSAT = 4
P_KS = 5
P_J = 8
P_JINV = 17
P_KNU = 26
P_KOM = 35
P_FMIN = 44  # thrust below which the run stops (N)
P_EMAX = 45  # position error norm above which the run is declared divergent (m)
P_PRINTED = 46  # bit flags reproducing printed (wrong) thesis forms — negative-control tests only
NP = 47

# --- P_PRINTED bits: each reproduces one form marked C in ERRATA.md ---
PRINTED_THRUST_SIGN = 1  # (4.17)–(4.20): f = ‖f_r e3 − R_rᵀR_f m u‖ (realises −u)
PRINTED_OMEGA_D = 2  # (4.27): f_d3 where ḟ_d3 belongs
PRINTED_NO_J = 4  # (4.32): the J factor missing on the bracket
PRINTED_OMEGA_R_DOT = 8  # (4.52): three wrong terms in ω̇_r
PRINTED_MASS_MATRIX = 16  # (4.70)–(4.72): K̃⁻¹ M Ũ instead of M K̃⁻¹ Ũ (thesis law; any agent sets it)

# --- controller scratch S (n, NS): one row per agent, written by the sweeps ---
S_RHO_R = 0  # ρ_r, ρ̇_r, ρ̈_r, ρ⃛_r, ρ_r⁽⁴⁾ (5×3, I)
S_R_R = 15  # R_r (9)
S_OM_R = 24  # ω_r (3, R frame)
S_OMD_R = 27  # ω̇_r
S_NU_R = 30  # ν_r = R_rᵀ ρ̇_r
S_TAU_R = 33  # τ_r
S_F_R = 36  # f_r, ḟ_r, f̈_r
S_RHO_E = 39  # ρ_e, ρ̇_e, ρ̈_e (3×3, F)
S_NU_E = 48  # ν_e, ν̇_e, ν̈_e (3×3, F)
S_U = 57  # û, û̇, û̈ (3×3, F): the virtual input realised by the thrust vector
S_H = 66  # h, ḣ (2×3, I): h = m(g e3 − ρ̈_r + R_f û)
S_F = 72  # f, ḟ
S_A = 74  # a = R_fᵀ(ρ̈_r − ρ̈): actual acceleration error (F)
S_GEN = 77  # generalized coordinates (4.62): ρ̃, ρ̃̇, ρ̃̈ (9) then ν̃, ν̃̇, ν̃̈ (9), F (thesis law)
S_UT = 95  # commanded virtual input and derivatives (3×3, F): Ũ (4.66) (thesis) or u (consensus)
NS = 104

# --- control output U (n, NU_OUT): f (N), τ (N m, B) ---
U_F = 0
U_TAU = 1
NU_OUT = 4

# --- per-agent diagnostics written with every control evaluation (n, NA) ---
A_FD = 0  # f_d (3): desired thrust direction in R
A_OMD = 3  # ω_d (3)
A_OMDD = 6  # ω̇_d (3)
A_RE = 9  # R_e (9)
A_OME = 18  # ω_e (3)
A_VATT = 21  # V = ½ω_eᵀJω_e + κ Σ k_s (1 − e_sᵀR_e e_s)
A_DISS = 22  # ω_eᵀ K_ω ω_e
A_STATUS = 23  # 0 ok, else a FAULT_* code
NA = 24

# --- fault codes (A_STATUS) ---
FAULT_NONE = 0
FAULT_NAN = 1
FAULT_THRUST = 2
FAULT_FD3 = 3
FAULT_DIVERGED = 4
FAULT_REFERENCE = 5
FAULT_TRACK_LOST = 7  # measured runs (sim/measured.py): a localization track lost too long
FAULT_NAMES = {
    FAULT_NAN: "non-finite value (NaN/Inf) in state or input",
    FAULT_THRUST: "thrust f at or below its minimum (f ≤ f_min)",
    FAULT_FD3: "desired thrust direction f_d3 near −1 (R_d singular, (4.26))",
    FAULT_DIVERGED: "position error beyond the divergence limit",
    FAULT_REFERENCE: "reference infeasible (f_r ≤ 0 or r3 near −1)",
    FAULT_TRACK_LOST: "localization track lost for longer than sensing.track_timeout",
}
