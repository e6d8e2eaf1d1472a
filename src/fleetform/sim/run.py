"""Running a scenario: validation before any work, packing into arrays, the compiled loop, and the
result. ``check(scenario)`` raises :class:`ParameterError` with the field, agent and value;
``run(scenario)`` returns a :class:`SimResult` (partial, with a diagnosis, if the run faulted).
"""

from __future__ import annotations

from collections import Counter

import numba
import numpy as np

from .._jit import announce_if_cold, njit
from ..control.quadrotor import FD3_EPS, sweep0
from ..control.robust import estimate_bounds, pack_robust, state_width
from ..control.safety import SafetyQP, pair_clearance
from ..coupling.graph import (
    DENSE_MAX,
    components,
    condition_number,
    edge_pairs,
    extreme_eigenvalues,
    input_bounds,
    k_tilde,
    spectrum,
)
from ..coupling.graph import validate as validate_coupling
from ..coupling.pack import LAW_CODES, pack_law
from ..geometry.so3 import minimal_tilt
from ..reference.signals import NPAR
from ..vehicles import layout as L
from ..vehicles.params import ParameterError, pack_parameters
from . import simd_continuous as continuous_simd
from .blocks import agent_threads, simulate_in_blocks
from .filtered import simulate_filtered
from .integrate import control, frame_at, make_workspace, open_loop_reference, simulate
from .limits import MAX_COORDINATE, check_agent_count, check_integration_size
from .model import Scenario, initial_rotations
from .result import REC_S_COLS, SimResult

#: float64 values recorded per agent and sample (X, U, A and the recorded S columns)
RECORD_VALUES = L.NX + L.NU_OUT + L.NA + int(REC_S_COLS.size)


@njit
def reference_scan(times, P, form, shapes, ws):
    """Minimum reference thrust f_r and minimum 1 + r3 of every agent over the sample times.

    Returns (fmin (n,), tfmin (n,), r3min (n,), tr3min (n,), rho_r (times, n, 3))."""
    n = P.shape[0]
    X = np.zeros((n, L.NX))
    S = np.zeros((n, L.NS))
    fmin = np.full(n, np.inf)
    tf = np.zeros(n)
    r3min = np.full(n, np.inf)
    tr = np.zeros(n)
    rho_r = np.zeros((times.shape[0], n, 3))
    for k in range(times.shape[0]):
        t = times[k]
        rho_f_jet, Rf_jet, wf_jet, p_jet = frame_at(form, ws, t)
        for i in range(n):
            sweep0(i, t, X, P, shapes, rho_f_jet, Rf_jet, p_jet, S)
            for c in range(3):
                rho_r[k, i, c] = S[i, L.S_RHO_R + c]
            fr = S[i, L.S_F_R]
            r3 = S[i, L.S_R_R + 8]
            if not (fr >= fmin[i]):
                fmin[i] = fr
                tf[i] = t
            if not (1.0 + r3 >= r3min[i]):
                r3min[i] = 1.0 + r3
                tr[i] = t
    return fmin, tf, r3min, tr, rho_r


def pack(scenario: Scenario):
    """Arrays of the compiled loop: X0 (n, NX), P (n, NP), form, shapes (n, 3, NPAR), dist (n, 8)."""
    agents = scenario.agents
    n = len(agents)
    X0 = np.zeros((n, state_width(a.robust for a in agents)))
    dist = np.zeros((n, 8))
    shapes = np.zeros((n, 3, NPAR))
    # field by field over the fleet (at n = 1000 the per-agent loop took 45 ms, a fifth of a
    # 1000-step bench run); R from roll-pitch-yaw in one call for every agent that gives rpy
    if n:
        X0[:, L.RHO : L.RHO + 3] = [a.initial.rho for a in agents]
        X0[:, L.NU : L.NU + 3] = [a.initial.nu for a in agents]
        X0[:, L.OMEGA : L.OMEGA + 3] = [a.initial.omega for a in agents]
        X0[:, L.ROT : L.ROT + 9] = initial_rotations([a.initial for a in agents]).reshape(n, 9)
        shapes[:] = [a.shape.params for a in agents]
    for i, a in enumerate(agents):
        if a.disturbance is not None:
            d = a.disturbance
            dist[i, 0:3] = d.force
            dist[i, 3:6] = d.torque
            dist[i, 6] = d.t_on
            dist[i, 7] = d.t_off
    P = pack_parameters(
        [a.params for a in agents], [a.gains for a in agents], scenario.integration.e_max,
        [a.printed_forms for a in agents],
    )  # fmt: skip
    pack_robust(P, [a.robust for a in agents])
    if any(a.hardware is not None for a in agents):  # rotor states and the hardware P block
        from ..vehicles.hardware import hover_rotor_state, pack_hardware

        P = pack_hardware(P, [a.hardware for a in agents])
        X0 = np.hstack([X0, np.zeros((n, L.NX_HW - X0.shape[1]))])
        for i, a in enumerate(agents):
            if a.hardware is not None:
                X0[i, L.X_ROTOR : L.X_ROTOR + 4] = hover_rotor_state(a.hardware, a.plant_mass, a.params.g)
    f = scenario.formation
    axis = np.asarray(f.axis, dtype=float)
    form = (
        np.ascontiguousarray(f.rho_f.params),
        np.ascontiguousarray(f.psi.params),
        axis / np.linalg.norm(axis),
    )
    return X0, P, form, shapes, dist


def law_tuple(scenario: Scenario, lo: int = 0, hi: int | None = None) -> tuple:
    """The coupling arrays of the compiled loop (K̃ factored once, :mod:`fleetform.coupling.pack`),
    of agents lo … hi − 1 (default: all; a block of an uncoupled fleet, sim/blocks.py)."""
    printed = any(a.printed_forms & L.PRINTED_MASS_MATRIX for a in scenario.agents)
    return pack_law(scenario.coupling, scenario.names[lo:hi], printed)


def check(scenario: Scenario) -> dict:
    """Validate a scenario before anything runs; returns the analysis (reference thrust margins).

    Raises ParameterError naming the field, the agent and the value."""
    if not scenario.agents:
        raise ParameterError("agents: at least one agent is required, got 0")
    check_agent_count(len(scenario.agents), getattr(scenario.coupling, "law", "none"))  # sim/limits.py
    names = [a.name for a in scenario.agents]
    for nm in names:
        if not isinstance(nm, str) or not nm:
            raise ParameterError(f"agents.name: must be a non-empty string, got {nm!r}")
    dup = sorted(x for x, count in Counter(names).items() if count > 1)  # linear time
    if dup:
        raise ParameterError(f"agents.name: duplicate agent names {dup[:10]}{' …' if len(dup) > 10 else ''}")
    validate_coupling(scenario.coupling, names)
    scenario.integration.validate()
    check_integration_size(scenario.integration, len(names), RECORD_VALUES)
    f = scenario.formation
    if f.rho_f.ncomp != 3:
        raise ParameterError(f"formation.rho_f: must have 3 components, got {f.rho_f.ncomp}")
    if f.psi.ncomp != 1:
        raise ParameterError(f"formation.psi: must have 1 component, got {f.psi.ncomp}")
    f.rho_f.check_smooth(4, "formation.rho_f")
    f.psi.check_smooth(4, "formation.psi")
    axis = np.asarray(f.axis, dtype=float)
    if axis.shape != (3,) or not np.all(np.isfinite(axis)) or np.linalg.norm(axis) < 1e-12:
        raise ParameterError(f"formation.axis: must be a finite non-zero 3-vector, got {f.axis!r}")
    for a in scenario.agents:
        a.initial.validate(a.name)
        if a.shape.ncomp != 3:
            raise ParameterError(f"agent '{a.name}': shape: must have 3 components, got {a.shape.ncomp}")
        a.shape.check_smooth(4, f"agent '{a.name}': shape")
    X0, P, form, shapes, dist = pack(scenario)
    T = scenario.integration.duration
    times = np.linspace(0.0, T, scenario.integration.check_samples)
    announce_if_cold(reference_scan)
    fmin, tf, r3min, tr, rho_r = reference_scan(times, P, form, shapes, make_workspace())
    check_coordinates(scenario, times, rho_r)
    analysis = {"agents": names, "f_r_min": fmin.tolist(), "thrust_bound": []}
    for i, a in enumerate(scenario.agents):
        if not fmin[i] > a.params.f_min:
            raise ParameterError(
                f"agent '{a.name}': reference: needs thrust f_r = {fmin[i]:.6g} N ≤ f_min = {a.params.f_min} at "
                f"t = {tf[i]:.4g} s (free fall or upward acceleration beyond g); the reference is infeasible"
            )
        if not r3min[i] > FD3_EPS:
            raise ParameterError(
                f"agent '{a.name}': reference: thrust direction r = R_r e3 reaches the minimal-tilt singularity "
                f"r3 = −1 (1 + r3 = {r3min[i]:.3g}) at t = {tr[i]:.4g} s"
            )
    check_separation(scenario, times, rho_r)
    if any(a.hardware is not None for a in scenario.agents):
        from ..vehicles.hardware import hardware_analysis

        analysis.update(hardware_analysis(scenario))
    if scenario.safety is not None:
        check_safety(scenario, times, rho_r)
    analysis.update(coupling_analysis(scenario))
    need = thrust_bounds(scenario, analysis)
    analysis["thrust_bound"] = need.tolist()
    analysis["thrust_margin"] = (fmin - need).tolist()
    for i, a in enumerate(scenario.agents):
        if need[i] > fmin[i] and not scenario.integration.allow_thrust_margin:
            raise ParameterError(
                f"agent '{a.name}': gains: {THRUST_FORMULA[scenario.law]} = {need[i]:.4g} N exceeds f_r^min = "
                f"{fmin[i]:.4g} N by {need[i] - fmin[i]:.4g} N, so f > 0 and f_d3 > 0 are not guaranteed "
                f"((4.19), docs/thesis-errata.md Findings); lower the gains or set integration.allow_thrust_margin"
            )
    return analysis


#: the sufficient thrust condition per law (docs/thesis-errata.md (4.19) and Findings), as printed in messages
THRUST_FORMULA = {
    "none": "m(k_rho + ‖K_nu‖₂)",
    "thesis": "m Σ_j |[K̃_ν⁻¹]_ij| (k_rho,j + ‖K_nu,j‖₂)",
    "consensus": "m(k_rho + ‖K_nu‖₂ + Σ_j (k̃_rho,ij + k̃_nu,ij))",
}


def coupling_analysis(scenario: Scenario) -> dict:
    """Graph, components, K̃ spectra and condition numbers; rejects a (nearly) singular K̃ for the
    thesis law (docs/thesis-errata.md, Findings: K̃ = I − L is singular iff L has an eigenvalue 1)."""
    c = scenario.coupling
    names = scenario.names
    out = {
        "law": c.law,
        "edges": [[names[i], names[j], kr, kn] for i, j, kr, kn in edge_pairs(c, names)],
        "components": components(c, names),
    }
    if c.law == "none":
        return out
    Kr, Kn = k_tilde(c, names)
    complete = len(names) <= DENSE_MAX  # larger fleets: the extreme eigenvalues only (sparse)
    for key, K in (("rho", Kr), ("nu", Kn)):
        eig = spectrum(K) if complete else extreme_eigenvalues(K)
        cond = condition_number(eig)
        out[f"K_tilde_{key}_spectrum"] = eig.tolist()
        out[f"K_tilde_{key}_spectrum_complete"] = complete
        out[f"K_tilde_{key}_condition"] = cond
        # the thesis law inverts K̃_ν (û = K̃_ν⁻¹Ũ) and needs K̃_ρ invertible too: ρ̃ = K̃_ρ ρ_e → 0
        # gives ρ_e → 0 only then (a singular K̃_ρ left a pair's shape error for ever: an audit finding)
        if c.law == "thesis" and not cond <= c.max_condition:
            k = int(np.argmin(np.abs(eig)))
            lap = 1.0 - eig[k]
            raise ParameterError(
                f"coupling.edges: K̃_{key} = I − L is {'singular' if cond > 1e12 else 'ill-conditioned'} "
                f"(condition number {cond:.3g} > coupling.max_condition = {c.max_condition:g}): eigenvalue "
                f"{eig[k]:.3g}, the Laplacian eigenvalue {lap:.6g} ≈ 1 (docs/thesis-errata.md Findings); change the gains "
                f"(edges: {_edge_list(out['edges'])})"
            )
    equal = bool(abs(Kr - Kn).max() == 0.0) if Kr.nnz else True
    out["equal_position_velocity_gains"] = equal
    if c.law == "thesis" and not equal:
        out["K_tilde_stiffness_min_real"] = _check_stiffness(Kr, Kn, out["edges"])
    if c.law == "consensus":
        _check_edge_orders(scenario)
    return out


def _check_stiffness(Kr, Kn, edges) -> float:
    """With K̃_ρ ≠ K̃_ν the thesis law's linear range is ρ̈_e = −k_ρ K̃_ν⁻¹K̃_ρ ρ_e − K_ν ρ̇_e + …: an
    eigenvalue λ of K̃_ν⁻¹K̃_ρ with Re λ ≤ 0 is a shape mode with no (or a negative) stiffness, which
    no positive k_ρ, K_ν stabilise (an audit found k̃_ρ = 0.3, k̃_ν = 0.7 on a pair: λ = −1, the
    fleet diverged to 400 m without a fault). Refused; returns min Re λ otherwise. Dense up to
    DENSE_MAX agents, else the eigenvalue of smallest real part by ARPACK on K̃_ν⁻¹K̃_ρ applied
    through a sparse LU of K̃_ν (O(nnz) per iteration)."""
    from ..coupling.graph import DENSE_MAX

    n = Kr.shape[0]
    if n <= DENSE_MAX:
        lam = np.linalg.eigvals(np.linalg.solve(Kn.toarray(), Kr.toarray()))
    else:
        import scipy.sparse as sp
        from scipy.sparse.linalg import LinearOperator, eigs, splu

        lu = splu(sp.csc_matrix(Kn))
        A = LinearOperator((n, n), matvec=lambda x: lu.solve(np.asarray(Kr @ x, dtype=float)), dtype=float)
        lam = eigs(A, k=1, which="SR", tol=1e-10, maxiter=100 * n, return_eigenvectors=False)
    k = int(np.argmin(lam.real))
    if not lam[k].real > 0.0:
        raise ParameterError(
            f"coupling.edges: under the thesis law with unequal position and velocity gains, K̃_nu⁻¹ K̃_rho has "
            f"the eigenvalue {complex(lam[k]):.4g} (real part ≤ 0): a shape mode without position stiffness, "
            f"unstable for any gains; make k_rho and k_nu of the edges equal or closer "
            f"(edges: {_edge_list(edges)})"
        )
    return float(lam[k].real)


def _check_edge_orders(scenario) -> None:
    """The consensus law's edge terms k̃ σ(x_i − x_j) take one saturation order per edge: its two
    agents' gains.p must be equal (else the result depends on which agent is listed first)."""
    agents = scenario.agents
    for i, j, kr, kn in edge_pairs(scenario.coupling, scenario.names):
        if (kr or kn) and agents[i].gains.p != agents[j].gains.p:
            raise ParameterError(
                f"coupling.edges: edge ({agents[i].name}, {agents[j].name}): the consensus law needs equal "
                f"saturation orders gains.p on both ends, got {agents[i].gains.p!r} and {agents[j].gains.p!r}"
            )


def _edge_list(edges) -> str:
    shown = ", ".join(f"({a}, {b}: k_rho={kr:g}, k_nu={kn:g})" for a, b, kr, kn in edges[:6])
    return shown + (f", … {len(edges) - 6} more" if len(edges) > 6 else "")


def thrust_bounds(scenario: Scenario, analysis: dict) -> np.ndarray:
    """Per agent, the bound on the thrust the law can take from the reference (N): the sufficient
    condition for f > 0 and f_d3 > 0 is bound ≤ f_r^min (docs/thesis-errata.md (4.19) and Findings)."""
    own = np.array([a.gains.thrust_bound() for a in scenario.agents])  # k_rho + ‖K_nu‖₂ (‖σ‖ < 1)
    m = np.array([a.params.mass for a in scenario.agents])
    # + m k_i: the integral action's estimate adds at most that (control/robust.py)
    return m * input_bounds(scenario.coupling, scenario.names, own) + estimate_bounds(
        [a.robust for a in scenario.agents], m
    )


def check_coordinates(scenario: Scenario, times: np.ndarray, rho_r: np.ndarray) -> None:
    """Reject references that leave the finite range of sim/limits.py (MAX_COORDINATE m), naming
    the agent's shape or the formation's rho_f, whichever is out of range."""
    with np.errstate(invalid="ignore"):
        bad = ~(np.abs(rho_r) <= MAX_COORDINATE)  # NaN counts as out of range
    if not bad.any():
        return
    k, i, c = (int(x) for x in np.argwhere(bad)[0])
    a, t = scenario.agents[i], float(times[k])
    own = np.asarray(a.shape(t), dtype=float).ravel()
    what = f"agent '{a.name}': shape" if not np.all(np.abs(own) <= MAX_COORDINATE / 2) else "formation.rho_f"
    raise ParameterError(
        f"{what}: the reference of agent '{a.name}' reaches {rho_r[k, i, c]:.3g} m (component {c}) at t = {t:.4g} s, "
        f"beyond ±{MAX_COORDINATE:.0e} m (sim/limits.py); shape = {own.tolist()} there"
    )


def check_separation(scenario: Scenario, times: np.ndarray, rho_r: np.ndarray) -> None:
    """Reject references of two agents closer than formation.min_separation at a checked time."""
    d_min = scenario.formation.min_separation
    if not (isinstance(d_min, int | float) and np.isfinite(d_min) and d_min >= 0.0):
        raise ParameterError(f"formation.min_separation: must be a finite number ≥ 0, got {d_min!r}")
    n = rho_r.shape[1]
    if n < 2 or d_min == 0.0:
        return
    from scipy.spatial import cKDTree

    for k in range(times.shape[0]):
        pairs = cKDTree(rho_r[k]).query_pairs(d_min, output_type="ndarray")
        if len(pairs):
            i, j = (int(x) for x in pairs[0])
            d = float(np.linalg.norm(rho_r[k, i] - rho_r[k, j]))
            a, b = scenario.agents[i].name, scenario.agents[j].name
            raise ParameterError(
                f"agent '{a}': shape: its reference comes within {d:.4g} m of the reference of agent '{b}' at t = {times[k]:.4g} s, "
                f"closer than formation.min_separation = {d_min:g} m"
            )


def check_safety(scenario: Scenario, times: np.ndarray, rho_r: np.ndarray) -> None:
    """The safety filter's settings, and a formation that allows them: at the start and at the end
    (where the filter cannot move the references) no two references, and at t = 0 no two agents,
    may be inside each other's protected region (ParameterError naming the pair)."""
    sf = scenario.safety
    sf.validate()
    if sf.enabled and scenario.integration.control != "zoh":
        raise ParameterError(
            f"integration.control: the safety filter runs with 'zoh', got {scenario.integration.control!r}"
        )
    rho0 = np.array([[a.initial.rho for a in scenario.agents]], dtype=float)
    for what, k, pts in (
        ("shape points", 0, rho_r[:1]),
        ("shape points", -1, rho_r[-1:]),
        ("initial positions", 0, rho0),
    ):
        c, pair = pair_clearance(pts, sf.radius, sf.height)
        if c[0] <= 0.0:
            a, b = (scenario.agents[int(x)].name for x in pair[0])
            raise ParameterError(
                f"safety.radius: {sf.radius:g} m (height {sf.height:g} m) is larger than the formation allows: the "
                f"{what} of agents '{a}' and '{b}' at t = {times[k]:.4g} s are already inside each other's "
                f"protected region (clearance {c[0]:.4g} m)"
            )


#: agent-steps per chunk when a run reports progress (about 0.1–0.2 s of work)
PROGRESS_CHUNK = 200_000


def run(scenario: Scenario, check_first: bool = True, progress=None) -> SimResult:
    """Validate and simulate a scenario; returns a SimResult (partial with a diagnosis on a fault).

    progress: None, or a callable ``progress(steps_done, steps_total)`` called between chunks of
    the compiled loop (the result is the same as without it)."""
    analysis = check(scenario) if check_first else {}
    X0, P, form, shapes, dist = pack(scenario)
    cfg = scenario.integration
    nsteps = int(round(cfg.duration / cfg.dt))
    nrec = nsteps // cfg.record_every + 2
    n = X0.shape[0]
    Xrec = np.zeros((nrec, n, X0.shape[1]))
    Urec = np.zeros((nrec, n, L.NU_OUT))
    Arec = np.zeros((nrec, n, L.NA))
    Srec = np.zeros((nrec, n, REC_S_COLS.size))
    trec = np.zeros(nrec)
    X = X0.copy()
    law = law_tuple(scenario)
    diagnosis = None
    if scenario.safety is not None and scenario.safety.enabled:  # staged controller, sim/filtered.py
        steps, code, agent, t_fault, k, diagnosis = _simulate_safety(
            scenario, analysis, X, P, form, shapes, law, dist, nsteps, Xrec, Urec, Arec, Srec, trec
        )
    else:  # with safety.enabled false too: the same loop as without the filter, its clearance recorded
        steps, code, agent, t_fault, k = _simulate(scenario, X, P, form, shapes, law, dist, nsteps, progress,
                                                   Xrec, Urec, Arec, Srec, trec)  # fmt: skip
    fault = None
    if code != 0:
        fault = {
            "code": int(code),
            "what": L.FAULT_NAMES.get(int(code), "unknown"),
            "agent": scenario.agents[agent].name if agent >= 0 else None,
            "time": float(t_fault),
            "step": int(steps),
        }
        if diagnosis:
            fault["diagnosis"] = diagnosis
    extra = {}
    if P.shape[1] >= L.NP_HW:
        from ..vehicles.mixer import rotor_thrust_record

        T = np.zeros((k, n, 4))
        rotor_thrust_record(Xrec[:k], P, Urec[:k], T)
        extra["rotor_thrust"] = (
            ("time", "agent", "rotor"),
            T,
            "N",
            "thrust of each rotor (NaN: agent without hardware)",
        )
    return SimResult(
        scenario=scenario, t=trec[:k], X=Xrec[:k], U=Urec[:k], A=Arec[:k], S=Srec[:k], P=P,
        fault=fault, analysis=analysis, extra=extra,
    )  # fmt: skip


def _simulate(scenario, X, P, form, shapes, law, dist, nsteps, progress, Xrec, Urec, Arec, Srec, trec):
    """The compiled loop over the run (in chunks where ``progress`` is given; in agent blocks on
    every core for a large uncoupled fleet; the continuous mode's SIMD path where it applies).
    Returns (steps, code, agent, t_fault, records)."""
    cfg = scenario.integration
    n = X.shape[0]
    chunk = nsteps
    if progress is not None:
        chunk = max(cfg.hold, (max(1, PROGRESS_CHUNK // n) // cfg.hold) * cfg.hold)
        progress(0, nsteps)
    loop, compiled = simulate, (simulate,)
    if cfg.control == "continuous" and continuous_simd.eligible(LAW_CODES[scenario.law], X, P, shapes, dist):
        # the same loop, its stretches of unrecorded steps on the continuous mode's SIMD path
        loop, compiled = continuous_simd.simulate, (simulate, continuous_simd.advance)
    announce_if_cold(*compiled)
    args = (LAW_CODES[scenario.law], X, P, form, shapes, law, dist, 0.0, cfg.dt, nsteps, cfg.hold,
            cfg.control == "continuous", cfg.record_every, REC_S_COLS)  # fmt: skip
    threads = agent_threads(n, scenario.law == "none")
    if scenario.law != "none":  # the coupled SIMD path's agent blocks, on numba's threads
        law[0][2] = min(numba.config.NUMBA_NUM_THREADS, agent_threads(n, True))
    if threads > 1:  # an uncoupled fleet on every core, bit-identical (sim/blocks.py)
        done = simulate_in_blocks(threads, loop, lambda lo, hi: law_tuple(scenario, lo, hi), args,
                                  (Xrec, Urec, Arec, Srec, trec), nsteps, chunk, progress)  # fmt: skip
        if done is not None:
            return done
    first, k = 0, 0
    while True:  # one call over the fleet, in chunks (after a fault in a block: again, here)
        last = min(nsteps, first + chunk)
        steps, code, agent, t_fault, k = loop(*args, Xrec, Urec, Arec, Srec, trec, first, last, k)
        if progress is not None:
            progress(steps, nsteps)
        if code != 0 or last == nsteps:
            return steps, code, agent, t_fault, k
        first = last


def _simulate_safety(scenario, analysis, X, P, form, shapes, law, dist, nsteps, Xrec, Urec, Arec, Srec, trec):
    """The loop with the safety filter (issue 13): its thrust bounds ū_i from the checks' minimum
    reference thrust. Returns (steps, code, agent, t_fault, records, diagnosis or None); the result
    has the variables clearance (time) and filter_active (time × agent) (sim/dataset.py)."""
    cfg, sf = scenario.integration, scenario.safety
    fmin = np.asarray(analysis["f_r_min"] if "f_r_min" in analysis else check(scenario)["f_r_min"])
    ubar = sf.thrust_fraction * fmin / P[:, L.P_M] - P[:, L.P_KI]
    qp = SafetyQP(sf, ubar, scenario.names)
    return simulate_filtered(
        qp, LAW_CODES[scenario.law], X, P, form, shapes, law, dist, cfg.dt, nsteps, cfg.hold,
        cfg.record_every, REC_S_COLS, Xrec, Urec, Arec, Srec, trec,
    )  # fmt: skip


def reference_state(scenario: Scenario, t: float = 0.0) -> np.ndarray:
    """The state (n, NX) of every agent's reference quadrotor at time t: ρ_r, ν_r, R_r, ω_r (4.2)."""
    _, P, form, shapes, _ = pack(scenario)
    n = P.shape[0]
    S = _reference_rows(scenario, t)
    X = np.zeros((n, L.NX))
    X[:, L.RHO : L.RHO + 3] = S[:, L.S_RHO_R : L.S_RHO_R + 3]
    X[:, L.NU : L.NU + 3] = S[:, L.S_NU_R : L.S_NU_R + 3]
    X[:, L.ROT : L.ROT + 9] = S[:, L.S_R_R : L.S_R_R + 9]
    X[:, L.OMEGA : L.OMEGA + 3] = S[:, L.S_OM_R : L.S_OM_R + 3]
    return X


def _reference_rows(scenario: Scenario, t: float) -> np.ndarray:
    _, P, form, shapes, _ = pack(scenario)
    rho_f_jet, Rf_jet, wf_jet, p_jet = frame_at(form, make_workspace(), float(t))
    n = P.shape[0]
    S = np.zeros((n, L.NS))
    X = np.zeros((n, L.NX))
    for i in range(n):
        sweep0(i, t, X, P, shapes, rho_f_jet, Rf_jet, p_jet, S)
    return S


def flatness_round_trip(scenario: Scenario, duration: float, dt: float = 1e-3) -> np.ndarray:
    """Largest ‖ρ − ρ_r‖ (m) per agent when (4.2) is integrated open loop with f_r, τ_r from the
    reference state at t = 0 (see :func:`fleetform.sim.integrate.open_loop_reference`)."""
    _, P, form, shapes, _ = pack(scenario)
    X = reference_state(scenario, 0.0)
    return open_loop_reference(X, P, form, shapes, 0.0, dt, int(round(duration / dt)))


def controller_snapshot(scenario: Scenario, X: np.ndarray, t: float = 0.0):
    """Evaluate the controller once at state X (n, NX) and time t; returns (U, A, S, fault_code)."""
    _, P, form, shapes, _ = pack(scenario)
    n = P.shape[0]
    S = np.zeros((n, L.NS))
    U = np.zeros((n, L.NU_OUT))
    A = np.zeros((n, L.NA))
    code, _ = control(LAW_CODES[scenario.law], t, np.ascontiguousarray(X), P, form, shapes, law_tuple(scenario),
                      make_workspace(), S, U, A)  # fmt: skip
    return U, A, S, code


def aligned_initial_state(scenario: Scenario, rho: np.ndarray, rho_dot: np.ndarray) -> np.ndarray:
    """An initial state (n, NX) with given positions ρ (n, 3) and inertial velocities ρ̇ (n, 3)
    whose attitude error is zero at t = 0: R = R_r R_d, ω such that ω_e = 0.

    f_d and ω_d do not depend on ω (docs/thesis-errata.md, well-posedness), and f_d depends on R only
    through ρ̇ = Rν, so R_d follows from one controller evaluation and ω from a second."""
    rho = np.atleast_2d(np.asarray(rho, dtype=float))
    rho_dot = np.atleast_2d(np.asarray(rho_dot, dtype=float))
    n = rho.shape[0]
    X = np.zeros((n, L.NX))
    X[:, L.RHO : L.RHO + 3] = rho
    X[:, L.NU : L.NU + 3] = rho_dot
    X[:, L.ROT : L.ROT + 9] = np.eye(3).ravel()
    _, A, S, _ = controller_snapshot(scenario, X)
    for i in range(n):
        R_r = S[i, L.S_R_R : L.S_R_R + 9].reshape(3, 3)
        R = R_r @ _minimal_tilt_np(A[i, L.A_FD : L.A_FD + 3])
        X[i, L.ROT : L.ROT + 9] = R.ravel()
        X[i, L.NU : L.NU + 3] = R.T @ rho_dot[i]
    _, A, S, _ = controller_snapshot(scenario, X)
    for i in range(n):
        R = X[i, L.ROT : L.ROT + 9].reshape(3, 3)
        R_r = S[i, L.S_R_R : L.S_R_R + 9].reshape(3, 3)
        X[i, L.OMEGA : L.OMEGA + 3] = R.T @ R_r @ S[i, L.S_OM_R : L.S_OM_R + 3] + A[i, L.A_OMD : L.A_OMD + 3]
    return X


def _minimal_tilt_np(r) -> np.ndarray:
    return np.asarray(minimal_tilt(tuple(float(x) for x in r))).reshape(3, 3)
