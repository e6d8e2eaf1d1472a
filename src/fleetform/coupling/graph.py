"""The coupling graph: agents by name, weighted undirected edges with a position gain k̃_ρ and a
velocity gain k̃_ν, and the matrices of thesis Section 4.2.2.

- L: the weighted graph Laplacian, [L]_ii = Σ_j k̃_ij, [L]_ij = −k̃_ij (one for ρ, one for ν).
- K̃ = I − L: the generalized coordinates (4.62) are ρ̃ = (K̃_ρ ⊗ I₃) ρ_e, ν̃ = (K̃_ν ⊗ I₃) ν_e
  (docs/thesis-errata.md, (4.62) vs (4.65): identical for scalar gains). Its eigenvalues are 1 − λ_k(L), so it is
  singular iff some Laplacian eigenvalue equals 1 (docs/thesis-errata.md, Findings).
- (4.63a) ρ̃̇ = −S(ω_f)ρ̃ + ν̃ holds only when K̃_ρ = K̃_ν (docs/thesis-errata.md); the analysis says so.

Edges may be given as a list or as a networkx graph (:meth:`Coupling.from_graph`); both are
validated with messages that name the edge, the agent and the value.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ParameterError

if TYPE_CHECKING:
    import networkx as nx
    import scipy.sparse as sp

#: coupling laws: "none" (independent agents), "thesis" ((4.62), (4.66), (4.70)–(4.73) corrected),
#: "consensus" (the saturated edge-potential law of docs/thesis-errata.md, Findings)
LAWS = ("none", "thesis", "consensus")


@dataclass(frozen=True)
class Edge:
    """An undirected coupling edge between agents ``a`` and ``b`` (names): position gain k̃_ρ ≥ 0
    and velocity gain k̃_ν ≥ 0 (1/1, dimensionless in (4.62)); ``k_nu = None`` means k̃_ν = k̃_ρ."""

    a: str
    b: str
    k_rho: float = 1.0
    k_nu: float | None = None

    @property
    def gains(self) -> tuple[float, float]:
        return float(self.k_rho), float(self.k_rho if self.k_nu is None else self.k_nu)

    def label(self) -> str:
        return f"edge ({self.a!s}, {self.b!s})"


@dataclass(frozen=True)
class Coupling:
    """The coupling law and its graph. ``max_condition``: K̃ with a larger 2-norm condition number
    is rejected as (nearly) singular before the run (thesis law)."""

    law: str = "none"
    edges: tuple[Edge, ...] = ()
    max_condition: float = 1e6

    @classmethod
    def from_graph(cls, graph: nx.Graph, law: str = "thesis", k_rho: float | None = None,
                   k_nu: float | None = None, **kw) -> Coupling:  # fmt: skip
        """Edges of a networkx graph whose nodes are agent names. Each edge's gains come from its
        attributes ``k_rho`` / ``k_nu`` (else ``weight``), else from the arguments, else 1.
        A directed graph is accepted if it is symmetric: every arc a → b has its reverse b → a
        with the same gains, and the pair becomes one edge; an arc without its reverse, or with
        other gains, is refused (the coupling is mutual, K̃ symmetric)."""

        def gains(data):
            kr = data.get("k_rho", data.get("weight", 1.0 if k_rho is None else k_rho))
            kn = data.get("k_nu", data.get("weight", k_nu))
            return kr, kn

        edges = []
        directed = graph.is_directed()
        for a, b, data in graph.edges(data=True):
            if directed:
                if not graph.has_edge(b, a):
                    raise ParameterError(
                        f"coupling.edges: arc ({a}, {b}) of the directed graph has no reverse ({b}, {a}); "
                        "the coupling is mutual: give both arcs with the same gains, or an undirected graph"
                    )
                back = gains(graph.edges[b, a])
                if back != gains(data):
                    raise ParameterError(
                        f"coupling.edges: arcs ({a}, {b}) and ({b}, {a}) of the directed graph have different gains "
                        f"(k_rho, k_nu) {gains(data)!r} and {back!r}; the coupling is mutual: make them equal"
                    )
                if str(a) > str(b):
                    continue  # the pair is taken once, from its arc a → b with a < b (a self loop: validate)
            edges.append(Edge(str(a), str(b), *gains(data)))
        return cls(law=law, edges=tuple(edges), **kw)

    @classmethod
    def uniform(cls, names: Sequence[str], topology: str, k: float, law: str = "thesis",
                k_nu: float | None = None, **kw) -> Coupling:  # fmt: skip
        """All edges of a ``path``, ``ring``, ``complete`` or ``star`` (centre: first) graph over
        ``names`` in order, with k̃_ρ = k (and k̃_ν = k_nu, default k)."""
        n = len(names)
        if topology == "path":
            pairs = [(i, i + 1) for i in range(n - 1)]
        elif topology == "ring":
            pairs = [(i, (i + 1) % n) for i in range(n)] if n > 2 else [(0, 1)] * (n == 2)
        elif topology == "complete":
            pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
        elif topology == "star":
            pairs = [(0, j) for j in range(1, n)]
        else:
            raise ParameterError(
                f"coupling.topology: unknown {topology!r}; known: path, ring, complete, star"
            )
        return cls(law=law, edges=tuple(Edge(names[i], names[j], k, k_nu) for i, j in pairs), **kw)

    def graph(self, names: Sequence[str]) -> nx.Graph:
        """The (validated) graph as networkx, nodes in agent order, edge attributes k_rho, k_nu."""
        import networkx as nx  # imported on use: it takes a second or more to import

        G = nx.Graph()
        G.add_nodes_from(names)
        for e, (kr, kn) in zip(self.edges, _validated_gains(self, names), strict=True):
            G.add_edge(e.a, e.b, k_rho=kr, k_nu=kn)
        return G


def _num(value, what: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{what}: must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ParameterError(f"{what}: must be finite, got {value!r}")
    if v < 0.0:
        raise ParameterError(f"{what}: must be ≥ 0 (coupling weights are non-negative), got {value!r}")
    return v


def _validated_gains(coupling: Coupling, names: Sequence[str]) -> list[tuple[float, float]]:
    known = set(names)
    seen: dict[frozenset, tuple[int, tuple[float, float]]] = {}
    out = []
    for k, e in enumerate(coupling.edges):
        where = f"coupling.edges[{k}] {e.label()}"
        for end in (e.a, e.b):
            if end not in known:
                raise ParameterError(
                    f"{where}: unknown agent {end!r}; agents are {', '.join(map(str, names))}"
                )
        if e.a == e.b:
            raise ParameterError(
                f"{where}: self loop on agent {e.a!r} (an agent cannot be coupled to itself)"
            )
        gains = (
            _num(e.k_rho, f"{where}: k_rho"),
            _num(e.k_rho if e.k_nu is None else e.k_nu, f"{where}: k_nu"),
        )
        key = frozenset((e.a, e.b))
        if key in seen:
            j, g0 = seen[key]
            if g0 != gains:
                raise ParameterError(
                    f"{where}: asymmetric weights: coupling.edges[{j}] gives (k_rho, k_nu) = {g0} for the same "
                    f"pair, this one {gains}; the coupling must be symmetric (k̃_ij = k̃_ji)"
                )
            raise ParameterError(f"{where}: duplicate of coupling.edges[{j}]; list each pair once")
        seen[key] = (k, gains)
        out.append(gains)
    return out


def validate(coupling: Coupling, names: Sequence[str]) -> None:
    """Raise ParameterError for an unknown law, unknown agents, self loops, negative or non-finite
    weights, duplicate or asymmetric edges."""
    if coupling.law not in LAWS:
        raise ParameterError(f"coupling.law: unknown law {coupling.law!r}, expected one of {list(LAWS)}")
    mc = coupling.max_condition
    if not (isinstance(mc, int | float) and math.isfinite(mc) and mc > 1.0):
        raise ParameterError(f"coupling.max_condition: must be a finite number > 1, got {mc!r}")
    _validated_gains(coupling, names)


def laplacians(coupling: Coupling, names: Sequence[str]) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Weighted Laplacians (L_ρ, L_ν), sparse (n, n), agents in the order of ``names``."""
    import scipy.sparse as sp  # scipy.sparse on use, as below: `check` of an uncoupled fleet needs none

    index = {nm: i for i, nm in enumerate(names)}
    n = len(names)
    gains = _validated_gains(coupling, names)
    out = []
    for c in range(2):
        rows, cols, vals = [], [], []
        for e, g in zip(coupling.edges, gains, strict=True):
            i, j, w = index[e.a], index[e.b], g[c]
            rows += [i, j, i, j]
            cols += [j, i, i, j]
            vals += [-w, -w, w, w]
        out.append(sp.csr_matrix((vals, (rows, cols)), shape=(n, n)))
    return out[0], out[1]


def k_tilde(coupling: Coupling, names: Sequence[str]) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """K̃_ρ = I − L_ρ and K̃_ν = I − L_ν (sparse CSR, sorted indices, explicit diagonal)."""
    import scipy.sparse as sp

    n = len(names)
    eye = sp.identity(n, format="csr")
    out = []
    for Lap in laplacians(coupling, names):
        K = (eye - Lap).tocsr()
        K.sum_duplicates()
        K.sort_indices()
        out.append(K)
    return out[0], out[1]


def components(coupling: Coupling, names: Sequence[str]) -> list[list[str]]:
    """Connected components (edges with k̃_ρ = k̃_ν = 0 do not connect), in agent order
    (scipy.sparse.csgraph, O(n + edges))."""
    index = {nm: i for i, nm in enumerate(names)}
    n = len(names)
    rows, cols = [], []
    for e, (kr, kn) in zip(coupling.edges, _validated_gains(coupling, names), strict=True):
        if kr > 0.0 or kn > 0.0:
            rows.append(index[e.a])
            cols.append(index[e.b])
    if not rows:  # every agent alone
        return [[nm] for nm in names]
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    A = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    _, labels = connected_components(A, directed=False)
    comps: dict[int, list[str]] = {}
    for i, lab in enumerate(labels):  # agents in order: each component sorted, first-seen order
        comps.setdefault(int(lab), []).append(names[i])
    return list(comps.values())


#: up to this many agents the analysis computes dense quantities (every eigenvalue of K̃, K̃⁻¹);
#: above it only sparse ones (extreme eigenvalues, K̃⁻¹ by column blocks of the sparse factor)
DENSE_MAX = 256
#: columns of K̃⁻¹ solved at once by :func:`abs_inverse_times` (memory n × SOLVE_BLOCK)
SOLVE_BLOCK = 128


def spectrum(K: sp.spmatrix) -> np.ndarray:
    """Eigenvalues of the symmetric K̃, ascending (dense; n up to a few thousand)."""
    return np.linalg.eigvalsh(K.toarray())


def extreme_eigenvalues(K: sp.spmatrix) -> np.ndarray:
    """The eigenvalues of the symmetric K̃ of smallest and of largest magnitude, ascending, by
    sparse Lanczos (ARPACK): the largest directly, the smallest by shift-invert about 0 with a
    sparse LU of K̃ — O(nnz) memory and about O(nnz) time per iteration. A singular K̃ gives 0."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import ArpackNoConvergence, eigsh

    K = sp.csc_matrix(K, dtype=float)
    n = K.shape[0]
    if n <= DENSE_MAX:
        eig = spectrum(K)
        a = np.abs(eig)
        return np.unique(np.array([eig[np.argmin(a)], eig[np.argmax(a)]]))
    big = eigsh(K, k=1, which="LM", return_eigenvectors=False, tol=1e-10)[0]
    try:
        small = eigsh(K, k=1, sigma=0.0, which="LM", return_eigenvectors=False, tol=1e-10)[0]
    except RuntimeError:  # exactly singular: the LU of the shift-invert fails
        small = 0.0
    except ArpackNoConvergence:
        small = 0.0
    return np.unique(np.array([small, big]))


def abs_inverse_times(K: sp.spmatrix, w: np.ndarray) -> np.ndarray:
    """b_i = Σ_j |[K⁻¹]_ij| w_j for the symmetric K (n, n) and w ≥ 0 (n,), exactly (up to round-off).

    n ≤ DENSE_MAX: the dense inverse. Larger: K⁻¹ = K⁻ᵀ, so column j of K⁻¹ is row j; the columns
    are solved SOLVE_BLOCK at a time with one sparse LU (SuperLU) and b += |K⁻¹ E_J| w_J, so memory
    stays O(n · SOLVE_BLOCK + nnz(LU)) and time is O(n · nnz(LU)) (milliseconds at n = 1000 on a
    ring; no n × n array). Raises ParameterError if K is singular."""
    w = np.asarray(w, dtype=float)
    n = K.shape[0]
    if n <= DENSE_MAX:
        return np.abs(np.linalg.inv(K.toarray())) @ w
    import scipy.sparse as sp
    from scipy.sparse.linalg import splu

    try:
        lu = splu(sp.csc_matrix(K, dtype=float), permc_spec="COLAMD")
    except RuntimeError as e:
        raise ParameterError(f"coupling.edges: K̃_nu = I − L is singular ({e}); change the gains") from None
    b = np.zeros(n)
    for j0 in range(0, n, SOLVE_BLOCK):
        j1 = min(n, j0 + SOLVE_BLOCK)
        E = np.zeros((n, j1 - j0))
        E[np.arange(j0, j1), np.arange(j1 - j0)] = 1.0
        b += np.abs(lu.solve(E)) @ w[j0:j1]
    return b


def condition_number(eigs: np.ndarray) -> float:
    """2-norm condition number of a symmetric matrix from its eigenvalues (inf if singular)."""
    a = np.abs(eigs)
    lo = float(a.min()) if a.size else 1.0
    return math.inf if lo == 0.0 else float(a.max() / lo)


def edge_pairs(coupling: Coupling, names: Sequence[str]) -> Iterable[tuple[int, int, float, float]]:
    """(i, j, k̃_ρ, k̃_ν) for every edge, as agent indices."""
    index = {nm: i for i, nm in enumerate(names)}
    for e, (kr, kn) in zip(coupling.edges, _validated_gains(coupling, names), strict=True):
        yield index[e.a], index[e.b], kr, kn


def input_bounds(coupling: Coupling, names: Sequence[str], own: np.ndarray) -> np.ndarray:
    """Per agent, a bound on ‖û_i‖ under the coupling law, given each agent's own bound ``own``
    (k_ρ + ‖K_ν‖₂ for the saturated law, since ‖σ‖ < 1): ``none`` own; ``thesis``
    Σ_j |[K̃_ν⁻¹]_ij| own_j (û = K̃_ν⁻¹Ũ); ``consensus`` own + Σ_j (k̃_ρ,ij + k̃_ν,ij) (one σ per edge)
    (docs/thesis-errata.md, Findings). Times the mass it bounds the thrust the law takes from the reference."""
    own = np.asarray(own, dtype=float)
    if coupling.law == "thesis":
        _, Kn = k_tilde(coupling, names)
        return abs_inverse_times(Kn, own)
    if coupling.law == "consensus":
        Lr, Ln = laplacians(coupling, names)
        return own + Lr.diagonal() + Ln.diagonal()
    return own
