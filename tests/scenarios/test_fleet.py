"""Thesis Section 4.3 claims for fleets, under both coupling laws, and the findings of docs/thesis-errata.md
(and docs/coupling.md) where the thesis law falls short.

Every assertion here is a property of the closed loop that a wrong law, a wrong solve or a wrong
sign would break: identities between runs, convergence, who moves where, and Lyapunov functions.
"""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
import pytest

from conftest import omega_d_defects
from fleetform.analysis.metrics import shape_error_rms
from fleetform.coupling.graph import Coupling, Edge, edge_pairs, k_tilde
from fleetform.geometry.saturation import sigma_potential
from fleetform.scenarios import registry
from fleetform.scenarios.thesis import LINE5_OFFSET, thesis_line5, thesis_pair
from fleetform.sim.model import Formation, InitialState
from fleetform.sim.run import aligned_initial_state, run
from fleetform.vehicles import layout as L

ROUND_OFF = 1e-9


@cache
def shipped(name: str, *sets: str):
    return run(registry.override(registry.get(name), list(sets)))


def norms(v):
    return np.linalg.norm(v, axis=-1)


def first_time_below(res, x, fraction):
    """First recorded time at which x(t) ≤ fraction · x(0)."""
    idx = np.nonzero(x <= fraction * x[0])[0]
    return float(res.t[idx[0]]) if idx.size else np.inf


def displacement_toward_5(res):
    """Per time, how far agents 1–4 have moved off their references in the direction in which agent
    5 is off its own: (ρ_i − ρ_ir)·d̂_5 with d_5 = ρ_5 − ρ_5r; positive = toward agent 5's side."""
    d = res.rho - res.rho_r
    d5 = d[:, 4]
    u = d5 / np.maximum(norms(d5), 1e-300)[:, None]
    return np.einsum("tic,tc->ti", d[:, :4], u)


def assert_converged(res, tol=2e-3):
    assert res.ok, res.fault
    last = res.t >= res.t[-1] - 1.0
    for key, v in res.error_norms().items():
        assert float(v[last].max()) < tol, (key, float(v[last].max()))


# ---------------------------------------------------------------- identities predicted by docs/thesis-errata.md


def test_k0_fleet_is_independent_single_agents():
    """k̃ = 0 under the thesis law (solve with K̃ = I): each agent's run equals its run alone."""
    res = shipped("thesis-4.3-pair-k0", "integration.duration=8")
    for i, agent in enumerate(res.scenario.agents):
        alone = dataclasses.replace(res.scenario, agents=(agent,), coupling=Coupling())
        r1 = run(alone)
        np.testing.assert_allclose(res.X[:, i], r1.X[:, 0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(res.U[:, i], r1.U[:, 0], rtol=0, atol=1e-12)


def test_pair_k1_equals_the_uncoupled_run():
    """Two agents with k̃ = 1: K̃ = [[0, 1], [1, 0]] is a permutation, so the 'coupled' run of
    (4.85a) is the uncoupled one (docs/thesis-errata.md Findings)."""
    K = k_tilde(registry.get("thesis-4.3-pair-k1").coupling, ["uav1", "uav2"])[1].toarray()
    np.testing.assert_array_equal(K, [[0.0, 1.0], [1.0, 0.0]])
    r1 = shipped("thesis-4.3-pair-k1")
    r0 = shipped("thesis-4.3-pair-k0")
    np.testing.assert_allclose(r1.X, r0.X, rtol=0, atol=1e-12)


# ---------------------------------------------------------------- the 2-agent study, Figures 4.3–4.5


@pytest.mark.parametrize("name", ["thesis-4.3-pair-k1", "thesis-4.3-pair-k5"])
def test_pair_errors_converge(name):
    """Figure 4.3: every error goes to zero for k̃ = 1 and k̃ = 5."""
    assert_converged(shipped(name))


def test_pair_k5_has_larger_generalized_coordinates_and_a_detour():
    """Figures 4.3–4.5: with k̃ = 5 the generalized coordinates are larger and the tracking errors
    take a detour (larger peak, slower decay) than without coupling."""
    r5, r0 = shipped("thesis-4.3-pair-k5"), shipped("thesis-4.3-pair-k0")
    for i in range(2):
        assert norms(r5.rho_tilde[:, i]).max() > 2.0 * norms(r0.rho_tilde[:, i]).max()
        assert norms(r5.nu_tilde[:, i]).max() > 2.0 * norms(r0.nu_tilde[:, i]).max()
        e5, e0 = norms(r5.rho_e[:, i]), norms(r0.rho_e[:, i])
        assert e5.max() > 1.3 * e0.max()
        for level in (0.1, 0.01):  # absolute levels (m): later with coupling
            t5 = r5.t[np.nonzero(e5 > level)[0][-1]]
            t0 = r0.t[np.nonzero(e0 > level)[0][-1]]
            assert t5 > t0, (i, level, t5, t0)


# ---------------------------------------------------------------- the 5-agent study, Figure 4.6


def test_line5_uncoupled_agents_1_to_4_stay_on_their_references():
    res = shipped("thesis-4.3-line5-uncoupled")
    assert norms(res.rho_e[:, :4]).max() < ROUND_OFF and norms(res.nu_e[:, :4]).max() < ROUND_OFF
    assert norms(res.rho_e[0, 4]) > 2.0
    assert_converged(res)


@pytest.mark.parametrize("graph", ["path", "complete"])
def test_line5_consensus_others_move_toward_agent_5_and_the_shape_recovers_first(graph):
    """Figure 4.6b under the consensus law: agents 1–4 leave their references toward agent 5 by a
    measurable amount, the shape error falls faster than agent 5's own tracking error, and
    everything converges."""
    res = shipped(f"thesis-4.3-line5-{graph}-consensus")
    toward = displacement_toward_5(res)
    assert toward.max() > 0.05  # m: measurable
    early = res.t <= 4.0
    assert toward[early].min() > -1e-3  # toward agent 5, never away, while it is far
    e5 = norms(res.rho_e[:, 4])
    shape = shape_error_rms(res.rho, res.rho_r)
    for fraction in (0.5, 0.2):
        assert first_time_below(res, shape, fraction) < first_time_below(res, e5, fraction)
    assert_converged(res)


def test_line5_thesis_law_on_the_path_is_an_exact_no_op():
    """Finding (docs/coupling.md): on the path with k̃ = 1 agent 5's column of K̃ is (0, 0, 0, 1, 0),
    so ρ̃_4 = ρ_5,e and Ũ = K̃ (e5 ⊗ u_uncoupled) exactly (σ is odd): the thesis coupling leaves
    agents 1–4 on their references, as if uncoupled — the run equals the uncoupled one."""
    res = shipped("thesis-4.3-line5-path")
    unc = shipped("thesis-4.3-line5-uncoupled")
    assert norms(res.rho_e[:, :4]).max() < ROUND_OFF
    np.testing.assert_allclose(res.X, unc.X, rtol=0, atol=1e-9)


def test_line5_thesis_law_on_the_complete_graph_pushes_the_others_away_first():
    """Finding: on the complete graph (k̃ = 1, K̃ = 11ᵀ − 4I) the thesis law moves agents 1–4 by a
    measurable amount, but the first push is AWAY from agent 5: û_i = (σ(3x) − 3σ(x))/4 with
    x = ρ_5,e points along −x whenever σ saturates. Everything still converges."""
    res = shipped("thesis-4.3-line5-complete")
    toward = displacement_toward_5(res)
    assert np.abs(toward).max() > 0.1
    k = np.nonzero(np.abs(toward[:, 0]) > 0.05)[0][0]  # the first measurable move
    assert np.all(toward[k] < 0.0)
    assert_converged(res)


# ---------------------------------------------------------------- constant perturbation, Figure 4.7


def settled(res, seconds=5.0):
    last = res.t >= res.t[-1] - seconds
    return displacement_toward_5(res)[last]


@cache
def constant_consensus(k: float):
    sc = thesis_line5("path", law="consensus", k=k, constant=True, duration=40.0)
    return run(sc)


def test_constant_perturbation_others_settle_toward_agent_5_more_for_larger_gains():
    """Figure 4.7 under the consensus law: with agent 5 pushed by a constant force the others
    settle displaced toward it (a steady state: the last 5 s move < 1 mm), more for larger k̃."""
    held = []
    for k in (0.25, 0.5, 1.0):
        res = constant_consensus(k)
        assert res.ok
        s = settled(res)
        assert np.ptp(s, axis=0).max() < 1e-3
        assert np.all(s[-1] > 1e-4) and s[-1, 3] > 0.02  # all toward agent 5; its neighbour by cm
        held.append(s[-1])
        assert norms(res.rho_e[-1, 4]) > 0.5  # agent 5 cannot reach its reference
    held = np.array(held)
    assert np.all(np.diff(held, axis=0) > 0.0), held  # every agent, monotone in k̃
    assert np.all(np.diff(held[:, ::-1], axis=1) < 0.0)  # and decaying along the path away from 5


def test_constant_perturbation_thesis_law_on_the_path_does_nothing():
    """The same no-op as above: under the thesis law (path, k̃ = 1) the others stay put."""
    res = shipped("thesis-4.3-line5-constant")
    assert res.ok and norms(res.rho_e[:, :4]).max() < ROUND_OFF
    assert norms(res.rho_e[-1, 4]) > 0.5


# ---------------------------------------------------------------- where the two laws differ


def small_push(law: str, scale: float):
    sc = thesis_line5("complete", law=law, duration=6.0)
    offset = scale * np.asarray(LINE5_OFFSET)
    agents = list(sc.agents)
    a5 = agents[4]
    rho5 = tuple(np.asarray(a5.initial.rho) - np.asarray(LINE5_OFFSET) + offset)
    agents[4] = dataclasses.replace(a5, initial=dataclasses.replace(a5.initial, rho=rho5))
    return run(dataclasses.replace(sc, agents=tuple(agents)))


def test_linear_range_thesis_coupling_vanishes_consensus_does_not():
    """docs/thesis-errata.md Findings: with σ in its linear range the thesis coupling cancels, K̃⁻¹(−kK̃ρ_e −
    KK̃ν_e) = −kρ_e − Kν_e, so a small perturbation of agent 5 moves the others only at third
    order (σ(x) = x − x³/2 + …); the consensus coupling moves them at first order."""
    moved = {}
    for law in ("thesis", "consensus"):
        for scale in (0.005, 0.01):  # agent 5 pushed 1.1 cm and 2.2 cm
            res = small_push(law, scale)
            moved[law, scale] = np.abs(displacement_toward_5(res)).max()
    for scale in (0.005, 0.01):
        assert moved["thesis", scale] < 0.02 * moved["consensus", scale]
    # orders: doubling the push multiplies the thesis response by ≈ 8, the consensus one by ≈ 2
    assert 6.0 < moved["thesis", 0.01] / moved["thesis", 0.005] < 10.0
    assert 1.7 < moved["consensus", 0.01] / moved["consensus", 0.005] < 2.3


# ---------------------------------------------------------------- Lyapunov functions along coupled runs


def continuous(sc, duration=5.0):
    return dataclasses.replace(
        sc,
        integration=dataclasses.replace(
            sc.integration, duration=duration, control="continuous", record_every=1
        ),
    )


@pytest.mark.parametrize("law", ["thesis", "consensus"])
def test_attitude_lyapunov_never_increases_along_coupled_runs(law):
    """V_att of every agent (which starts with an attitude error: agent 5 is level while R_d tilts)
    never increases, and its energy balance holds, in the exact continuous-time loop."""
    res = run(continuous(thesis_line5("complete", law=law), 4.0))
    assert res.ok
    V, W = res.V_att, res.dissipated
    assert V[0, 4] > 1e-3
    assert np.diff(V, axis=0).max() <= 1e-12
    assert np.abs(V - V[0] + (W - W[0])).max() <= 1e-9


def position_lyapunov(res, law):
    """thesis: Σ_i k_ρ V_σ(ρ̃_i) + ½‖ν̃_i‖²; consensus: Σ_i k_ρ V_σ(ρ_i,e) + Σ_edges k̃_ρ V_σ(ρ_i,e −
    ρ_j,e) + ½Σ_i ‖ν_i,e‖² (docs/coupling.md). Requires K_ν = I (the thesis gains)."""
    k = res.P[:, L.P_KRHO]
    p = float(res.P[0, L.P_PSAT])
    if law == "thesis":
        return np.sum(k * sigma_potential(res.rho_tilde, p) + 0.5 * np.sum(res.nu_tilde**2, -1), axis=1)
    V = np.sum(k * sigma_potential(res.rho_e, p) + 0.5 * np.sum(res.nu_e**2, -1), axis=1)
    for i, j, kr, _ in edge_pairs(res.scenario.coupling, res.scenario.names):
        V = V + kr * sigma_potential(res.rho_e[:, i] - res.rho_e[:, j], p)
    return V


def aligned(sc):
    """The scenario with every agent's attitude error zero at t = 0 (R = R_r R_d, ω_e = 0)."""
    X = aligned_initial_state(sc, [a.initial.rho for a in sc.agents], [a.initial.nu for a in sc.agents])
    agents = tuple(
        dataclasses.replace(a, initial=InitialState(rho=tuple(x[L.RHO : L.RHO + 3]), nu=tuple(x[L.NU : L.NU + 3]),
                                                    R=x[L.ROT : L.ROT + 9].reshape(3, 3), omega=tuple(x[L.OMEGA : L.OMEGA + 3])))
        for a, x in zip(sc.agents, X, strict=True)
    )  # fmt: skip
    return dataclasses.replace(sc, agents=agents)


@pytest.mark.parametrize(
    "law, build",
    [
        ("thesis", lambda: thesis_line5("complete")),
        ("consensus", lambda: thesis_line5("complete", law="consensus")),
        ("consensus", lambda: thesis_line5("path", law="consensus")),
        ("thesis", lambda: thesis_pair(5.0)),
        ("consensus", lambda: thesis_pair(5.0, law="consensus")),
    ],
)
def test_position_lyapunov_does_not_increase_with_zero_attitude_error(law, build):
    """Started with zero attitude errors, V_att stays 0 and each law's position-level Lyapunov
    function is non-increasing (the thesis one needs K̃_ρ = K̃_ν, true here)."""
    res = run(continuous(aligned(build()), 4.0))
    assert res.ok
    assert res.V_att.max() < 1e-12
    V = position_lyapunov(res, law)
    assert V[0] > 0.1
    assert np.diff(V).max() <= 1e-10 * V[0]
    assert V[-1] < 0.5 * V[0]


# ---------------------------------------------------------------- the mass matrix, (4.70)–(4.72)

MASSES = (0.8, 1.0, 1.3, 1.6, 0.7)


def unequal_masses(printed: bool):
    sc = thesis_line5("complete")
    agents = tuple(
        dataclasses.replace(
            a,
            params=dataclasses.replace(a.params, mass=m),
            printed_forms=L.PRINTED_MASS_MATRIX if printed else 0,
        )
        for a, m in zip(sc.agents, MASSES, strict=True)
    )
    return continuous(aligned(dataclasses.replace(sc, agents=agents)), 1.0)


def realised_generalized_input_residual(res):
    """max |K̃_ν a − Ũ| over the run, with a = R_fᵀ(ρ̈_r − ρ̈) computed here from the recorded state
    and thrust through the vehicle model ρ̈ = g e3 − R e3 f/m (R_f = I in this scenario)."""
    m = res.P[:, L.P_M]
    g = res.P[:, L.P_G]
    acc = np.zeros_like(res.rho)
    acc[..., 2] += g
    acc -= res.R[..., :, 2] * (res.f / m)[..., None]
    rho_r_dd = np.zeros_like(acc)  # the line moves at constant velocity
    a = rho_r_dd - acc
    _, Kn = k_tilde(res.scenario.coupling, res.scenario.names)
    return np.abs(np.einsum("ij,tjc->tic", Kn.toarray(), a) - res.u_cmd).max()


def test_unequal_masses_corrected_solve_realises_the_commanded_inputs():
    """With unequal masses the corrected M K̃⁻¹ realises ũ = K̃_ν a = Ũ at round-off along the run;
    the printed K̃⁻¹ M does not."""
    good = run(unequal_masses(False))
    bad = run(unequal_masses(True))
    assert good.ok and bad.ok
    assert realised_generalized_input_residual(good) < 1e-12
    assert realised_generalized_input_residual(bad) > 1e-2


def test_equal_masses_printed_solve_is_harmless():
    """Control: with equal masses the printed form coincides with the corrected one."""
    sc = continuous(aligned(thesis_line5("complete")), 0.5)
    bad = dataclasses.replace(
        sc, agents=tuple(dataclasses.replace(a, printed_forms=L.PRINTED_MASS_MATRIX) for a in sc.agents)
    )
    np.testing.assert_allclose(run(bad).X, run(sc).X, rtol=0, atol=1e-12)


# ---------------------------------------------------------------- exact ω_d, ω̇_d along coupled runs


@pytest.mark.parametrize("law", ["thesis", "consensus"])
def test_omega_d_exact_along_coupled_runs(law):
    """ω_d and its derivative match 4th-order finite differences of the recorded f_d and ω_d along a
    coupled closed loop with unequal masses: the network-wide sweeps give exact rates."""
    sc = thesis_pair(5.0, law=law)  # starts with ω ≠ 0 and strongly coupled
    agents = tuple(dataclasses.replace(a, params=dataclasses.replace(a.params, mass=m))
                   for a, m in zip(sc.agents, (0.8, 1.3), strict=True))  # fmt: skip
    dt = 1e-3
    res = run(continuous(dataclasses.replace(sc, agents=agents), 1.0))
    d_om, d_omd = omega_d_defects(res, dt)
    omdd = res.A[:, :, L.A_OMDD : L.A_OMDD + 3]
    assert np.abs(res.omega_d).max() > 0.02 and np.abs(omdd).max() > 0.02
    assert d_om < 1e-6 * np.abs(res.omega_d).max()
    assert d_omd < 1e-6 * np.abs(omdd).max()


# ---------------------------------------------------------------- run-time faults in a coupled fleet


def test_amplified_coupling_stops_the_run_with_a_diagnosis_and_keeps_the_result():
    """docs/thesis-errata.md Findings: two agents with k̃ = 0.45 (K̃⁻¹ = [[5.5, −4.5], [−4.5, 5.5]]) and opposite
    saturated errors need û ≈ 10 Ũ: the thrust of one agent vanishes or points up. The check
    rejects the gains; overridden, the run stops with a diagnosis naming the agent."""
    from fleetform.errors import ParameterError
    from fleetform.sim.run import check

    sc = thesis_pair(0.45, duration=5.0)
    agents = (  # hovering at ρ_f = 0: agent 1 200 m below its reference, agent 2 200 m above
        dataclasses.replace(sc.agents[0], initial=InitialState(rho=(0.0, -0.3, 200.0))),
        dataclasses.replace(sc.agents[1], initial=InitialState(rho=(0.0, 0.3, -200.0))),
    )
    sc = dataclasses.replace(sc, agents=agents, formation=Formation())
    with pytest.raises(ParameterError, match=r"agent 'uav1'.*exceeds f_r\^min"):
        check(sc)
    sc = dataclasses.replace(sc, integration=dataclasses.replace(sc.integration, allow_thrust_margin=True))
    res = run(sc)
    assert not res.ok
    assert res.fault["code"] in (L.FAULT_THRUST, L.FAULT_FD3)
    assert res.fault["agent"] in ("uav1", "uav2")
    assert res.t.size >= 1 and res.t[-1] == pytest.approx(res.fault["time"])


def test_edge_list_and_networkx_graph_give_the_same_run():
    """The coupling given as a networkx graph is the same coupling as the edge list."""
    import networkx as nx

    sc = thesis_line5("path", law="consensus", duration=2.0)
    G = nx.path_graph([a.name for a in sc.agents])
    nx.set_edge_attributes(G, 1.0, "k_rho")
    nx.set_edge_attributes(G, 1.0, "k_nu")
    other = dataclasses.replace(sc, coupling=Coupling.from_graph(G, law="consensus"))
    np.testing.assert_array_equal(run(other).X, run(sc).X)
    same = dataclasses.replace(sc, coupling=Coupling(law="consensus", edges=tuple(
        Edge(e.b, e.a, e.k_rho, e.k_nu) for e in reversed(sc.coupling.edges))))  # fmt: skip
    np.testing.assert_allclose(run(same).X, run(sc).X, rtol=0, atol=1e-12)


def test_force_and_torque_windows_act_only_inside_their_window():
    """External force (I) and torque (B) on one agent over [1, 1.5) s: the run equals the undisturbed
    one before t_on, agent 3's attitude and position are knocked off inside the window (the others,
    coupled, react), and everything converges again."""
    from fleetform.sim.model import Disturbance

    base = thesis_line5("complete", law="consensus", duration=25.0)
    base = dataclasses.replace(base, agents=tuple(
        dataclasses.replace(a, initial=dataclasses.replace(a.initial, rho=tuple(np.asarray(a.initial.rho) - (
            np.asarray(LINE5_OFFSET) if a.name == "uav5" else 0.0)))) for a in base.agents))  # fmt: skip
    calm = run(base)
    assert norms(calm.rho_e).max() < ROUND_OFF  # everyone on the reference
    push = Disturbance(force=(2.0, 0.0, 0.0), torque=(0.0, 0.5, 0.0), t_on=1.0, t_off=1.5)
    agents = tuple(dataclasses.replace(a, disturbance=push) if a.name == "uav3" else a for a in base.agents)
    res = run(dataclasses.replace(base, agents=agents))
    before = res.t < 1.0  # (the last RK4 stage of the step ending at t_on already sees it)
    np.testing.assert_array_equal(res.X[before], calm.X[before])
    assert res.att_err[:, 2].max() > 0.05 and norms(res.rho_e[:, 2]).max() > 0.05
    assert norms(res.rho_e[:, [0, 1, 3, 4]]).max() > 1e-3  # the coupled neighbours react
    assert_converged(res)
