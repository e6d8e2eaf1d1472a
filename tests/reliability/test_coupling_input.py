"""Bad coupling input is rejected before the run, with a message naming the edge, the agent and
the value (issue: fleets, "Bad input and faults")."""

from __future__ import annotations

import dataclasses

import networkx as nx
import pytest

from fleetform.coupling.graph import Coupling, Edge
from fleetform.errors import ParameterError
from fleetform.reference import signals as sig
from fleetform.scenarios.thesis import thesis_line5, thesis_pair
from fleetform.sim.run import check, run


def with_coupling(sc, coupling):
    return dataclasses.replace(sc, coupling=coupling)


PAIR = thesis_pair(1.0)
LINE = thesis_line5("path")
NAMES = [a.name for a in LINE.agents]


@pytest.mark.parametrize(
    "coupling, pattern",
    [
        (
            Coupling("thesis", (Edge("uav1", "uav1"),)),
            r"edges\[0\] edge \(uav1, uav1\): self loop on agent 'uav1'",
        ),
        (
            Coupling("thesis", (Edge("uav1", "uav9"),)),
            r"edges\[0\] edge \(uav1, uav9\): unknown agent 'uav9'",
        ),
        (Coupling("thesis", (Edge("uav1", "uav2", -0.5),)), r"edge \(uav1, uav2\): k_rho: must be ≥ 0.*-0.5"),
        (
            Coupling("thesis", (Edge("uav1", "uav2", 1.0, float("nan")),)),
            r"edge \(uav1, uav2\): k_nu: must be finite.*nan",
        ),
        (Coupling("thesis", (Edge("uav1", "uav2", "x"),)), r"k_rho: must be a number, got 'x'"),
        (
            Coupling("thesis", (Edge("uav1", "uav2", 1.0), Edge("uav2", "uav1", 2.0))),
            r"edges\[1\] edge \(uav2, uav1\): asymmetric weights: coupling.edges\[0\] gives \(k_rho, k_nu\) = \(1.0, 1.0\)",
        ),
        (
            Coupling("thesis", (Edge("uav1", "uav2", 1.0), Edge("uav2", "uav1", 1.0))),
            r"edges\[1\] edge \(uav2, uav1\): duplicate of coupling.edges\[0\]",
        ),
        (Coupling("telepathy", ()), r"coupling.law: unknown law 'telepathy'"),
        (
            Coupling("thesis", (Edge("uav1", "uav2", 0.5),)),
            r"K̃_rho = I − L is singular .*Laplacian eigenvalue 1",  # K̃_rho first: both are singular
        ),
        (
            Coupling("thesis", (Edge("uav1", "uav2", 0.5 + 1e-9),)),
            r"ill-conditioned \(condition number .*uav1, uav2",
        ),
        (Coupling("thesis", (Edge("uav1", "uav2"),), max_condition=float("nan")), r"coupling.max_condition"),
    ],
)
def test_bad_pair_coupling(coupling, pattern):
    sc = with_coupling(PAIR, coupling)
    with pytest.raises(ParameterError, match=pattern):
        check(sc)
    with pytest.raises(ParameterError, match=pattern):
        run(sc)


def test_complete_graph_at_one_over_n_is_singular():
    sc = with_coupling(LINE, Coupling.uniform(NAMES, "complete", 0.2))
    with pytest.raises(ParameterError, match=r"singular .*eigenvalue .*Laplacian eigenvalue 1"):
        check(sc)


def test_asymmetric_directed_networkx_graph_is_rejected():
    G = nx.DiGraph()
    G.add_edge("uav1", "uav2", k_rho=1.0)
    G.add_edge("uav2", "uav1", k_rho=2.0)
    with pytest.raises(ParameterError, match=r"arcs \(uav1, uav2\) and \(uav2, uav1\) .* different gains"):
        Coupling.from_graph(G)


def test_a_symmetric_directed_graph_is_one_edge_per_pair_and_a_one_way_arc_is_refused():
    """from_graph's docstring: a directed graph is accepted if it is symmetric. Both arcs with the
    same gains give the undirected graph's coupling (they were refused as a duplicate pair); a
    single arc is refused (it was silently made mutual)."""
    G = nx.DiGraph()
    G.add_edge("uav1", "uav2", weight=0.3)
    G.add_edge("uav2", "uav1", weight=0.3)
    U = nx.Graph()
    U.add_edge("uav1", "uav2", weight=0.3)
    a, b = (
        check(with_coupling(PAIR, Coupling.from_graph(G))),
        check(with_coupling(PAIR, Coupling.from_graph(U))),
    )
    assert a["edges"] == b["edges"] == [["uav1", "uav2", 0.3, 0.3]]
    one = nx.DiGraph()
    one.add_edge("uav1", "uav2", weight=0.3)
    with pytest.raises(ParameterError, match=r"arc \(uav1, uav2\) of the directed graph has no reverse"):
        Coupling.from_graph(one)


@pytest.mark.parametrize(
    "coupling, agent, formula",
    [
        (Coupling.uniform(NAMES, "path", 0.5), "uav1", r"Σ_j \|\[K̃_ν⁻¹\]_ij\|"),
        (Coupling.uniform(NAMES, "path", 2.0, law="consensus"), "uav2", r"Σ_j \(k̃_rho,ij \+ k̃_nu,ij\)"),
    ],
)
def test_thrust_condition_names_the_agent_and_the_amount(coupling, agent, formula):
    """docs/thesis-errata.md Findings: m_i Σ_j |[K̃⁻¹]_ij|(k_ρ,j + ‖K_ν,j‖) ≤ f_r^min (thesis) and the explicit
    bound of the consensus law; an error naming the agent and by how much, unless overridden."""
    sc = with_coupling(LINE, coupling)
    with pytest.raises(
        ParameterError, match=rf"agent '{agent}': gains: .*{formula}.* exceeds f_r\^min = 9.81 N by [0-9.]+ N"
    ):
        check(sc)
    ok = dataclasses.replace(sc, integration=dataclasses.replace(sc.integration, allow_thrust_margin=True))
    analysis = check(ok)
    assert min(analysis["thrust_margin"]) < 0


def test_references_closer_than_the_safety_distance_are_rejected():
    agents = list(PAIR.agents)
    agents[1] = dataclasses.replace(agents[1], shape=sig.constant((0.0, -0.25, 0.0)))  # 5 cm from uav1's
    sc = dataclasses.replace(PAIR, agents=tuple(agents))
    with pytest.raises(
        ParameterError,
        match=r"agent 'uav1': shape: its reference comes within 0.05 m of the reference of agent 'uav2'",
    ):
        check(sc)
    relaxed = dataclasses.replace(sc, formation=dataclasses.replace(sc.formation, min_separation=0.01))
    check(relaxed)


def test_crossing_time_varying_shapes_are_caught_at_the_crossing():
    """Two shapes that swap sides smoothly (segments) cross at t = 1.5 s: rejected, naming the time."""
    agents = list(PAIR.agents)
    agents[0] = dataclasses.replace(
        agents[0], shape=sig.segment((0.0, -0.3, 0.0), (0.0, 0.3, 0.0), 1.0, 2.0, k=5)
    )
    agents[1] = dataclasses.replace(
        agents[1], shape=sig.segment((0.0, 0.3, 0.0), (0.0, -0.3, 0.0), 1.0, 2.0, k=5)
    )
    with pytest.raises(
        ParameterError,
        match=r"within 0.0[0-9]+ m of the reference of agent 'uav2' at t = 1\.[45][0-9]* s, closer than",
    ):
        check(dataclasses.replace(PAIR, agents=tuple(agents)))


def test_check_reports_graph_spectrum_and_components():
    a = check(LINE)
    assert a["law"] == "thesis" and a["components"] == [NAMES]
    assert len(a["edges"]) == 4 and a["edges"][0] == ["uav1", "uav2", 1.0, 1.0]
    assert a["K_tilde_nu_condition"] == pytest.approx(2.618034 / 0.381966, rel=1e-5)
    assert sorted(a["K_tilde_rho_spectrum"])[0] == pytest.approx(-2.618034, rel=1e-6)
    assert a["equal_position_velocity_gains"] is True


def _pair_with(k_rho, k_nu, law="thesis"):
    return with_coupling(PAIR, Coupling(law=law, edges=(Edge("uav1", "uav2", k_rho, k_nu),)))


def test_the_thesis_law_refuses_a_singular_k_tilde_rho():
    """ρ̃ = K̃_ρ ρ_e → 0 gives ρ_e → 0 only for an invertible K̃_ρ: with k̃_ρ = 0.5 on a pair
    (eigenvalues 0 and 1) the shape error stayed for ever (an audit ran 60 s: ρ_e1 = −ρ_e2 ≈ 0.4 m)."""
    with pytest.raises(ParameterError, match=r"^coupling.edges: K̃_rho = I − L is singular"):
        check(_pair_with(0.5, 1.0))


def test_the_thesis_law_refuses_a_shape_mode_without_stiffness():
    """k̃_ρ = 0.3, k̃_ν = 0.7: K̃_ν⁻¹K̃_ρ has the eigenvalue 0.4/(−0.4) = −1 on the shape mode, a
    negative stiffness (the audit's run grew to 408 m in 60 s); the same on a 300-agent ring, above
    the dense size (ARPACK): (1 − 0.3 s)/(1 − 0.1 s) < 0 at the Laplacian eigenvalues s near 4.
    Unequal gains with a positive spectrum pass and report its smallest real part."""
    with pytest.raises(ParameterError, match=r"K̃_nu⁻¹ K̃_rho has the eigenvalue -1"):
        check(_pair_with(0.3, 0.7))
    ok = check(_pair_with(0.3, 0.2))  # (1 − 0.6)/(1 − 0.4) = 2/3
    assert ok["K_tilde_stiffness_min_real"] == pytest.approx(2.0 / 3.0)
    from fleetform.bench import bench_scenario

    ring = bench_scenario(300, 10, law="thesis")
    names = ring.names
    cp = Coupling.uniform(names, "ring", 0.3, law="thesis", k_nu=0.1)
    with pytest.raises(ParameterError, match=r"K̃_nu⁻¹ K̃_rho has the eigenvalue -0\.3"):
        check(
            dataclasses.replace(
                with_coupling(ring, cp),
                integration=dataclasses.replace(ring.integration, allow_thrust_margin=True),
            )
        )


def test_the_consensus_law_refuses_unequal_saturation_orders_on_an_edge():
    """An edge's σ(x_i − x_j) takes one order: with p = 1.5 and 1 at its ends the result depended on
    which agent is listed first (an audit: 3.4 cm apart after 8 s with the agents permuted)."""
    a = dataclasses.replace(PAIR.agents[0], gains=dataclasses.replace(PAIR.agents[0].gains, p=1.5))
    sc = dataclasses.replace(_pair_with(1.0, 1.0, law="consensus"), agents=(a, PAIR.agents[1]))
    with pytest.raises(
        ParameterError, match=r"edge \(uav1, uav2\): the consensus law needs equal saturation orders"
    ):
        check(sc)
