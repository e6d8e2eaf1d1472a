"""The formation frame of one time, shared by every agent: the workspace of its jets and their
evaluation (thesis 4.2.1, :mod:`fleetform.reference.formation`). Used by the general loop
(:mod:`fleetform.sim.integrate`), the agent-SIMD path (:mod:`fleetform.sim.simd`) and the checks."""

from __future__ import annotations

import numpy as np

from .._jit import njit
from ..reference.formation import NPOS, formation_frame_jets


@njit
def make_workspace(n=1):
    """Scratch arrays of the formation frame jets (shared by all agents at one time) and a p_i jet
    buffer per agent (n of them, for callers that evaluate agents concurrently)."""
    return (
        np.zeros((NPOS, 3)),  # ρ_f jet
        np.zeros((NPOS, 1)),  # ψ jet
        np.zeros((NPOS, 9)),  # R_f jet
        np.zeros((NPOS - 1, 3)),  # ω_f jet
        np.zeros((NPOS - 1, 9)),  # S(ω_f) jet
        np.zeros((NPOS, 3)),  # p_i jet (per agent, reused)
        np.zeros((max(n, 1), NPOS, 3)),  # p_i jet of agent i (concurrent callers)
    )


@njit
def frame_at(form, ws, t):
    """Evaluate the formation frame jets at time t into the workspace ``ws``; returns the jets the
    sweeps read: (ρ_f jet, R_f jet, ω_f jet, the per-agent p_i jet buffer)."""
    rho_f_par, psi_par, axis = form
    rho_f_jet, psi_jet, Rf_jet, wf_jet, W_jet, p_jet, _ = ws
    formation_frame_jets(rho_f_par, psi_par, axis, t, rho_f_jet, psi_jet, Rf_jet, wf_jet, W_jet)
    return rho_f_jet, Rf_jet, wf_jet, p_jet
