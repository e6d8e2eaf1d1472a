"""Metrics of a fleet run, thesis (4.88)–(4.90) and the generalized coordinates (4.62).

All inputs are recorded error arrays in the formation frame F, shape (time, agent, 3):
ρ_e = R_fᵀ(ρ_r − ρ) and ν_e = R_fᵀ(ρ̇_r − ρ̇) (4.90). Since R_{j,r}ν_{j,r} − R_jν_j = ρ̇_{j,r} − ρ̇_j,
the velocity coupling errors (4.88b) are differences of ν_e.

- pair coupling errors (4.88): ρ_ij,ε = ρ_{j,e} − ρ_{i,e} for every edge (i, j): (time, edge, 3);
- agent coupling errors (4.89): ρ_i,ε = Σ_{j∈N_i} (ρ_{j,e} − ρ_{i,e}) (unweighted, as printed);
- generalized coordinates (4.62): ρ̃ = (K̃_ρ ⊗ I₃)ρ_e, ν̃ = (K̃_ν ⊗ I₃)ν_e;
- shape error of agent i: its mean relative position to the others, actual minus desired,
  mean_{j≠i} ((ρ_i − ρ_j) − (ρ_{i,r} − ρ_{j,r})) = d_i − mean_{j≠i} d_j with d = ρ − ρ_r (in I);
  zero whenever the fleet has the reference shape wherever it is (a common translation cancels),
  and its norm is the same in every frame. ``shape_error_rms`` is the fleet's RMS over agents.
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


def shape_error_vectors(rho: np.ndarray, rho_r: np.ndarray) -> np.ndarray:
    """d_i − mean_{j≠i} d_j with d = ρ − ρ_r, (time, agent, 3) in the frame of the inputs; zero
    for a single agent."""
    rho = np.asarray(rho, dtype=float)
    rho_r = np.asarray(rho_r, dtype=float)
    n = rho.shape[1]
    if n < 2:
        return np.zeros(rho.shape)
    d = rho - rho_r
    others = (d.sum(axis=1, keepdims=True) - d) / (n - 1)
    return d - others


def shape_error(rho: np.ndarray, rho_r: np.ndarray) -> np.ndarray:
    """Per-agent shape error ‖d_i − mean_{j≠i} d_j‖ (m), (time, agent). ρ_e may be passed for ρ and
    0 for ρ_r (the norm is frame-invariant and ρ_e = −R_fᵀ d)."""
    return np.linalg.norm(shape_error_vectors(rho, rho_r), axis=-1)


def shape_error_rms(rho: np.ndarray, rho_r: np.ndarray) -> np.ndarray:
    """RMS over agents of the shape error (m), (time,)."""
    return np.sqrt(np.mean(shape_error(rho, rho_r) ** 2, axis=1))
