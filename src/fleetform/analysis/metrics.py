"""Metrics of a fleet run, thesis (4.88)–(4.90) and the generalized coordinates (4.62).

All inputs are recorded error arrays in the formation frame F, shape (time, agent, 3):
ρ_e = R_fᵀ(ρ_r − ρ) and ν_e = R_fᵀ(ρ̇_r − ρ̇) (4.90). Since R_{j,r}ν_{j,r} − R_jν_j = ρ̇_{j,r} − ρ̇_j,
the velocity coupling errors (4.88b) are differences of ν_e.

- pair coupling errors (4.88): ρ_ij,ε = ρ_{j,e} − ρ_{i,e} for every edge (i, j): (time, edge, 3);
- agent coupling errors (4.89): ρ_i,ε = Σ_{j∈N_i} (ρ_{j,e} − ρ_{i,e}) (unweighted, as printed);
- generalized coordinates (4.62): ρ̃ = (K̃_ρ ⊗ I₃)ρ_e, ν̃ = (K̃_ν ⊗ I₃)ν_e;
- shape error: the agent's position relative to the fleet centroid, actual minus desired,
  (ρ_i − ρ̄) − (ρ_{i,r} − ρ̄_r) = −R_f(ρ_{i,e} − ρ̄_e); its norm is independent of where the fleet
  is (invariant to a common translation of all agents). ``shape_error_rms`` is the fleet's RMS.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..coupling.graph import Coupling, edge_pairs, k_tilde


def _neighbours(coupling: Coupling, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    pairs = [(i, j) for i, j, kr, kn in edge_pairs(coupling, names) if kr > 0.0 or kn > 0.0]
    if not pairs:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    a = np.array(pairs, dtype=int)
    return a[:, 0], a[:, 1]


def pair_coupling_errors(e: np.ndarray, coupling: Coupling, names: Sequence[str]) -> np.ndarray:
    """(4.88): e_j − e_i for every coupled edge (i, j); (time, edge, 3)."""
    i, j = _neighbours(coupling, names)
    return e[:, j] - e[:, i]


def agent_coupling_errors(e: np.ndarray, coupling: Coupling, names: Sequence[str]) -> np.ndarray:
    """(4.89): Σ_{j∈N_i} (e_j − e_i) for every agent; (time, agent, 3) (zero for isolated agents)."""
    i, j = _neighbours(coupling, names)
    out = np.zeros_like(e)
    d = e[:, j] - e[:, i]
    np.add.at(out, (slice(None), i), d)
    np.add.at(out, (slice(None), j), -d)
    return out


def generalized_coordinates(rho_e: np.ndarray, nu_e: np.ndarray, coupling: Coupling,
                            names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(4.62): ρ̃ = K̃_ρ ρ_e, ν̃ = K̃_ν ν_e with K̃ = I − L (for any law; it is the thesis law's state)."""
    Kr, Kn = k_tilde(coupling, names)
    return np.einsum("ij,tjc->tic", Kr.toarray(), rho_e), np.einsum("ij,tjc->tic", Kn.toarray(), nu_e)


def shape_error(rho_e: np.ndarray) -> np.ndarray:
    """Per-agent shape error vectors ρ_{i,e} − ρ̄_e (in F; the negative of actual − desired relative
    position in F), (time, agent, 3). Zero iff the fleet holds its shape, wherever it is."""
    return rho_e - rho_e.mean(axis=1, keepdims=True)


def shape_error_rms(rho_e: np.ndarray) -> np.ndarray:
    """RMS over agents of ‖shape error‖ (m), (time,)."""
    s = shape_error(rho_e)
    return np.sqrt(np.mean(np.sum(s**2, axis=-1), axis=1))
