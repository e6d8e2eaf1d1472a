"""Packing a coupling into the arrays of the compiled loop, with K̃ factored once.

The thesis law solves K̃_ν û = Ũ (three times per control evaluation: for Ũ, Ũ̇, Ũ̈, each with
three components). K̃ is constant, symmetric and in general indefinite (both thesis studies have
negative eigenvalues), so it is factored once with SuperLU (scipy.sparse.linalg.splu, partial
pivoting, minimum degree ordering on the structure of K̃ + K̃ᵀ): P_r K̃ P_c = L U. The compiled
law then does two sparse triangular solves per right-hand side, O(nnz(L) + nnz(U)) — for a ring or a grid O(n), never the O(n²) of a
dense K̃⁻¹ (which is dense on a connected graph, docs/thesis-errata.md).

Why minimum degree (``MMD_AT_PLUS_A``) and not COLAMD: a triangular solve is a chain of rows, each
waiting for the rows it reads, so its time is set by the longest chain (the elimination tree's
height), not by the flops. K̃ is structurally symmetric, the case this ordering is made for. On
the 1000-agent ring COLAMD's chains are 681 rows long, minimum degree's 10 (2996 entries in L
instead of 2361); on a 32 × 31 grid 123 instead of 225 rows, with 11 296 entries instead of
17 729. Each row is then multiplied by the reciprocal of its pivot, computed once here, instead of
divided by the pivot; x·(1/d) and x/d differ by at most one unit in the last place. Together
with unsigned indices in the compiled rows, at n = 1000 on the ring, the solve went from 21 to
≈ 10 ns per agent, and results differ from those of COLAMD with division in the rounding only:
the thesis studies of Section 4.3 by at most 8.4·10⁻¹⁵ m in ρ over 30 s (docs/design.md).

The law tuple (all members always present, so the compiled loop has one signature and is cached):

  0 par      float64[4]   [law code, printed mass-matrix flag (4.72), agent blocks, 0]: the blocks
                          of the coupled SIMD path on numba's threads (sim/simd_coupled.py; 0: one)
  1-3 Kr     CSR of K̃_ρ (thesis) or of the position edge weights k̃_ρ,ij (consensus)
  4-6 Kn     CSR of K̃_ν (thesis) or of the velocity edge weights k̃_ν,ij (consensus)
  7-10 L     strictly lower CSR of L and the reciprocals of its diagonal (all 1: SuperLU's L is unit)
  11-14 U    strictly upper CSR of U and the reciprocals of its diagonal
  15 perm_r, 16 perm_c   int64[n]
  17 work    float64[n, 3]
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .graph import Coupling, k_tilde, laplacians

if TYPE_CHECKING:
    import scipy.sparse as sp

LAW_CODES = {"none": 0, "thesis": 1, "consensus": 2}


def _csr(M: sp.spmatrix):
    import scipy.sparse as sp  # imported on use: `check` of an uncoupled fleet needs none of it

    M = sp.csr_matrix(M)
    M.sort_indices()
    return (M.indptr.astype(np.int64), M.indices.astype(np.int64), M.data.astype(np.float64))


def _split(M: sp.spmatrix, lower: bool):
    import scipy.sparse as sp

    M = sp.csr_matrix(M)
    d_inv = 1.0 / M.diagonal().astype(np.float64)  # the solve multiplies by them (one ulp, see above)
    off = sp.tril(M, k=-1) if lower else sp.triu(M, k=1)
    return (*_csr(off), d_inv)


def factor(K: sp.spmatrix):
    """SuperLU factors of K as the tuple (L strict CSR, 1/diag L, U strict CSR, 1/diag U, perm_r, perm_c)."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import splu  # imported on use (slow to import)

    lu = splu(sp.csc_matrix(K), permc_spec="MMD_AT_PLUS_A")  # shallow chains: see above
    return (*_split(lu.L, True), *_split(lu.U, False), lu.perm_r.astype(np.int64), lu.perm_c.astype(np.int64))


def _empty_csr(n: int):
    """(indptr, indices, data) of an n × n matrix without entries."""
    return (np.zeros(n + 1, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0))


def _identity_factor(n: int):
    perm = np.arange(n, dtype=np.int64)
    return (*_empty_csr(n), np.ones(n), *_empty_csr(n), np.ones(n), perm, perm.copy())


def pack_law(coupling: Coupling, names: Sequence[str], printed_mass_matrix: bool = False) -> tuple:
    """The law tuple of the compiled loop for ``coupling`` over agents ``names`` (validated)."""
    n = len(names)
    code = LAW_CODES[coupling.law]
    par = np.array([code, 1.0 if printed_mass_matrix else 0.0, 0.0, 0.0])
    if code == LAW_CODES["none"]:  # no edges: empty CSR arrays, identity factor, without scipy
        return (par, *_empty_csr(n), *_empty_csr(n), *_identity_factor(n), np.zeros((n, 3)))
    import scipy.sparse as sp

    if code == LAW_CODES["consensus"]:
        Lr, Ln = laplacians(coupling, names)
        # adjacency weights k̃_ij = −[L]_ij off the diagonal
        Kr = -sp.triu(Lr, 1) - sp.tril(Lr, -1)
        Kn = -sp.triu(Ln, 1) - sp.tril(Ln, -1)
        fac = _identity_factor(n)
    elif code == LAW_CODES["thesis"]:
        Kr, Kn = k_tilde(coupling, names)
        fac = factor(Kn)
    return (par, *_csr(Kr), *_csr(Kn), *fac, np.zeros((n, 3)))
