"""Column layouts of the packed float64 arrays that the compiled hot path passes around.

Keeping every layout in one module lets the simulator, the ground station and the analysis read
the same arrays by name. Batched arrays have agents on the leading axis.

State ``X`` (n, NX) per agent, thesis (4.1): ρ (m, NED, in I), ν (m/s, in B), R (body→inertial,
row-major), ω (rad/s, in B), and W, the accumulated attitude dissipation ∫ ω_eᵀ K_ω ω_e dt (J),
integrated alongside so that V(t) − V(0) + W(t) can be checked at round-off.

Parameters ``P`` (n, NP) per agent: mass m (kg), gravity g (m/s²), k_ρ, κ (scalar K_R, docs/thesis-errata.md),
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
# optional blocks, present only when some agent needs them (X.shape[1] is read at run time)
X_XI = 19  # ξ (3, I, m): integrator of the integral action (fleetform.control.integral)
X_MHAT = 22  # mass estimate (kg), reserved (zero)
NX_ROBUST = 23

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
# robust options (fleetform.control.robust, 47..62); 0 = off, which is bit-identical to the thesis path
P_KI = 47  # integral gain k_i (m/s²): bound of the estimated disturbance acceleration; 0 = off
P_XIMAX = 48  # ξ_max (m): the integrator is free inside ‖ξ‖ ≤ ξ_max
P_XIBAND = 49  # anti-windup band (m): ‖ξ‖ ≤ ξ_max + band once inside
P_M_PLANT = 50  # plant mass (kg) used only by the dynamics; 0 = the controller's mass P_M
P_ALIGN = 51  # exponent k of the attitude-aware thrust f = ‖h‖ max(0, α)^k; 0 = thesis f = ‖h‖
P_XIRATE = 52  # integration rate γ (1/s): ξ̇ = γ (ρ_r − ρ) inside the free region
P_PLANT_EST = 53  # 1: the plant feels m D̂ as an external force (consistency check of the model; tests)
NP = 63

# --- optional appended blocks (present only when some agent needs them; docs in CONTRACTS) ---
# state: rotor thrusts (N) of the first-order motor model (vehicles/hardware.py)
X_ROTOR = 23
NX_HW = 27
# parameters of the vehicle hardware (vehicles/hardware.py; P_HW = 0: ideal f, τ as (4.1))
P_HW = 63  # 1: rotors, mixer and on-board saturation on
P_HW_SAT = 64  # saturation: 0 none, 1 clip (each motor to its limit), 2 keep-torque
P_HW_TAU = 65  # motor time constant τ_m (s); 0: the rotor thrust follows the command at once
P_HW_TMIN = 66  # per-rotor thrust limits (N)
P_HW_TMAX = 67
P_HW_MIX = 68  # M (4×4, row-major): (f, τ) = M T, T the rotor thrusts
P_HW_ALLOC = 84  # M⁻¹ (4×4): T = M⁻¹ (f, τ)
NP_HW = 100

# --- P_PRINTED bits: each reproduces one form marked C in docs/thesis-errata.md ---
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
S_XI = 104  # ξ, ξ̇, ξ̈ (3×3, I): integrator of the integral action and its exact rates
S_DHAT = 113  # D̂, D̂̇, D̂̈ (3×3, I, m/s²): estimated disturbance acceleration D̂ = −k_i σ(ξ)
S_ALIGN = 122  # α = (R e3)·h/‖h‖, α̇: alignment of the body thrust axis with the desired one
S_HNORM = 124  # ‖h‖ (N): the thrust the thesis would command
NS = 128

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
A_XI_DOT = 24  # ξ̇ (3): rate of the integrator state, integrated with the plant (0 when off)
A_DHAT = 27  # D̂ (3, I, m/s²): the estimated disturbance acceleration (0 when off)
A_FILTER = 30  # 0: the safety filter left the agent's û unchanged; k ≥ 1: changed it, k the index of the
# agent's active set, raised at every switch of the active rows touching it (control/safety.py)
NA = 31

# --- fault codes (A_STATUS) ---
FAULT_NONE = 0
FAULT_NAN = 1
FAULT_THRUST = 2
FAULT_FD3 = 3
FAULT_DIVERGED = 4
FAULT_REFERENCE = 5
FAULT_QP_INFEASIBLE = 6
FAULT_TRACK_LOST = 7  # measured runs (sim/measured.py): a localization track lost too long
FAULT_NAMES = {
    FAULT_NAN: "non-finite value (NaN/Inf) in state or input",
    FAULT_THRUST: "thrust f at or below its minimum (f ≤ f_min)",
    FAULT_FD3: "desired thrust direction f_d3 near −1 (R_d singular, (4.26))",
    FAULT_DIVERGED: "position error beyond the divergence limit",
    FAULT_REFERENCE: "reference infeasible (f_r ≤ 0 or r3 near −1)",
    FAULT_QP_INFEASIBLE: "safety filter QP infeasible (a pair cannot be kept apart within the thrust bound)",
    FAULT_TRACK_LOST: "localization track lost for longer than sensing.track_timeout",
}
