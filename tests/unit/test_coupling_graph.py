"""The coupling graph, K̃ = I − L, its spectrum, and the factored solve of the compiled thesis law."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp

from fleetform.control.coupling import solve_factored
from fleetform.coupling.graph import (
    Coupling,
    Edge,
    components,
    condition_number,
    k_tilde,
    laplacians,
    spectrum,
)
from fleetform.coupling.pack import LAW_CODES, pack_law
from fleetform.vehicles import layout as L

NAMES5 = [f"a{i}" for i in range(5)]


def dense_laplacian(n, pairs):
    Lm = np.zeros((n, n))
    for i, j, w in pairs:
        Lm[i, j] -= w
        Lm[j, i] -= w
        Lm[i, i] += w
        Lm[j, j] += w
    return Lm


def random_coupling(rng, n, p=0.3, scale=1.0):
    names = [f"q{i}" for i in range(n)]
    edges, pairs_r, pairs_n = [], [], []
    for i in range(n):
        for j in range(i + 1, n):
            if rng.random() < p:
                kr, kn = scale * rng.uniform(0.05, 1.0), scale * rng.uniform(0.05, 1.0)
                edges.append(Edge(names[i], names[j], kr, kn))
                pairs_r.append((i, j, kr))
                pairs_n.append((i, j, kn))
    return names, Coupling("thesis", tuple(edges)), pairs_r, pairs_n


def test_laplacian_and_k_tilde_match_the_definitions():
    rng = np.random.default_rng(3)
    names, c, pr, pn = random_coupling(rng, 9)
    Lr, Ln = laplacians(c, names)
    np.testing.assert_allclose(Lr.toarray(), dense_laplacian(9, pr), atol=1e-15)
    np.testing.assert_allclose(Ln.toarray(), dense_laplacian(9, pn), atol=1e-15)
    Kr, Kn = k_tilde(c, names)
    np.testing.assert_allclose(Kr.toarray(), np.eye(9) - dense_laplacian(9, pr), atol=1e-15)
    # (4.62a): ρ̃_i = ρ_i + Σ_j k̃_ij (ρ_j − ρ_i)
    x = rng.normal(size=(9, 3))
    direct = x.copy()
    for i, j, w in pr:
        direct[i] += w * (x[j] - x[i])
        direct[j] += w * (x[i] - x[j])
    np.testing.assert_allclose(Kr @ x, direct, atol=1e-14)
    assert np.allclose(Lr.toarray().sum(axis=1), 0.0)


def test_spectrum_is_one_minus_laplacian_eigenvalues_and_singular_cases():
    """docs/thesis-errata.md Findings: eig(K̃) = 1 − eig(L); singular for 2 agents at k̃ = ½, the complete graph
    at k̃ = 1/n, and a 5-agent path at 2 − 2cos(kπ/5) = 1/k̃."""
    c = Coupling.uniform(["a", "b"], "path", 0.5)
    assert condition_number(spectrum(k_tilde(c, ["a", "b"])[1])) > 1e15
    for n in (3, 5, 8):
        names = [f"q{i}" for i in range(n)]
        c = Coupling.uniform(names, "complete", 1.0 / n)
        eig = spectrum(k_tilde(c, names)[1])
        assert np.abs(eig).min() < 1e-14
    for lam in (2 - 2 * math.cos(k * math.pi / 5) for k in range(1, 5)):
        c = Coupling.uniform(NAMES5, "path", 1.0 / lam)
        assert condition_number(spectrum(k_tilde(c, NAMES5)[0])) > 1e12
    c = Coupling.uniform(NAMES5, "path", 1.0)
    eig = spectrum(k_tilde(c, NAMES5)[0])
    lap = np.linalg.eigvalsh(laplacians(c, NAMES5)[0].toarray())
    np.testing.assert_allclose(np.sort(eig), np.sort(1.0 - lap), atol=1e-14)
    np.testing.assert_allclose(
        np.sort(lap), [2 - 2 * math.cos(k * math.pi / 5) for k in range(5)], atol=1e-14
    )


def test_topologies_and_components():
    n = 6
    names = [f"q{i}" for i in range(n)]
    assert len(Coupling.uniform(names, "path", 1).edges) == n - 1
    assert len(Coupling.uniform(names, "ring", 1).edges) == n
    assert len(Coupling.uniform(names, "complete", 1).edges) == n * (n - 1) // 2
    assert len(Coupling.uniform(names, "star", 1).edges) == n - 1
    c = Coupling("thesis", (Edge("q0", "q1"), Edge("q3", "q4"), Edge("q4", "q5", 0.0, 0.0)))
    assert components(c, names) == [["q0", "q1"], ["q2"], ["q3", "q4"], ["q5"]]


def test_from_networkx_graph():
    G = nx.Graph()
    G.add_edge("a", "b", k_rho=0.3, k_nu=0.4)
    G.add_edge("b", "c", weight=0.2)
    G.add_edge("c", "a")
    c = Coupling.from_graph(G, law="consensus", k_rho=0.7)
    g = {frozenset((e.a, e.b)): e.gains for e in c.edges}
    assert g[frozenset("ab")] == (0.3, 0.4)
    assert g[frozenset("bc")] == (0.2, 0.2)
    assert g[frozenset("ca")] == (0.7, 0.7)
    back = c.graph(["a", "b", "c"])
    assert back["a"]["b"] == {"k_rho": 0.3, "k_nu": 0.4}


@pytest.mark.parametrize("scale", [0.1, 1.0, 3.0])  # K̃ positive definite … strongly indefinite
def test_factored_solve_matches_dense_solve(scale):
    """The compiled triangular solves with the SuperLU factors solve K̃_ν x = b (also indefinite K̃),
    and the printed (4.72) form gives M⁻¹K̃⁻¹M b instead."""
    rng = np.random.default_rng(int(10 * scale))
    for n in (1, 2, 7, 30):
        names, c, _, pn = random_coupling(rng, n, p=0.4, scale=scale)
        K = np.eye(n) - dense_laplacian(n, pn)
        if np.abs(np.linalg.eigvalsh(K)).min() < 1e-6:
            continue
        for printed in (False, True):
            law = pack_law(c, names, printed)
            S = np.zeros((n, L.NS))
            b = rng.normal(size=(n, 3))
            S[:, L.S_UT : L.S_UT + 3] = b
            P = np.zeros((n, L.NP))
            m = rng.uniform(0.5, 2.0, n)
            P[:, L.P_M] = m
            solve_factored(law, S, L.S_UT, L.S_U, P, printed)
            x = S[:, L.S_U : L.S_U + 3]
            want = np.linalg.solve(K, m[:, None] * b) / m[:, None] if printed else np.linalg.solve(K, b)
            np.testing.assert_allclose(x, want, rtol=1e-10, atol=1e-12)


def test_ring_factor_is_sparse():
    """Factor once, O(n) fill on a ring: the solve is not O(n²) work (FACTOR sizes)."""
    n = 2000
    names = [f"q{i}" for i in range(n)]
    law = pack_law(Coupling.uniform(names, "ring", 0.1), names)
    nnz = law[9].size + law[13].size  # strict L and U entries
    assert nnz < 10 * n


def test_pack_consensus_holds_the_edge_weights():
    names, c, pr, pn = random_coupling(np.random.default_rng(5), 8)
    c = Coupling("consensus", c.edges)
    law = pack_law(c, names)
    assert law[0][0] == LAW_CODES["consensus"]
    A = sp.csr_matrix((law[3], law[2], law[1]), shape=(8, 8)).toarray()
    np.testing.assert_allclose(
        A, np.diag(np.diag(dense_laplacian(8, pr))) - dense_laplacian(8, pr), atol=1e-15
    )
