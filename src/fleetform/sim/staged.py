"""The controller in stages, for a filter that runs in Python between the sweeps (the safety filter
of :mod:`fleetform.control.safety`: OSQP cannot be called from numba).

The stages are those of :func:`fleetform.sim.integrate.controller_coupled` — all agents' sweep 0 and
the law's û, all sweep 1 and û̇, all sweep 2 and û̈, all final sweeps — so that a filter can replace
û^(k) in S between them. The compiled default path does not use this module.
"""

from __future__ import annotations

from .._jit import njit
from ..control.coupling import coupled_law
from ..control.quadrotor import law_uncoupled
from .integrate import PART_FINAL, PART_SWEEP1, PART_SWEEP2, agent_after_reference, agent_reference, frame_at


@njit
def _law(law_code, law, P, S, order):
    if law_code == 0:
        for i in range(S.shape[0]):
            law_uncoupled(i, P, S, order)
    else:
        coupled_law(law_code, law, P, S, order)


@njit
def stage(k, law_code, t, X, P, form, shapes, law, ws, S, U, A):
    """Stage k of the controller at time t: 0, 1, 2 (sweep k of every agent, then the law's û^(k))
    or 3 (the final sweeps). Returns (fault code, agent)."""
    # the sweeps through the general loop's compiled per-agent functions (integrate.py), not inlined
    # here again: the safety filter's compile shares them
    rho_f_jet, Rf_jet, wf_jet, p_jet = frame_at(form, ws, t)
    n = X.shape[0]
    if k == 0:
        for i in range(n):
            code = agent_reference(i, t, X, P, shapes, rho_f_jet, Rf_jet, p_jet, S, A)  # sets A_STATUS
            if code != 0:
                return code, i
    elif k == 1:
        for i in range(n):
            agent_after_reference(PART_SWEEP1, i, X, P, Rf_jet, wf_jet, S, U, A)
    elif k == 2:
        for i in range(n):
            agent_after_reference(PART_SWEEP2, i, X, P, Rf_jet, wf_jet, S, U, A)
    else:
        first = 0
        agent = -1
        for i in range(n):
            code = agent_after_reference(PART_FINAL, i, X, P, Rf_jet, wf_jet, S, U, A)
            if code != 0 and first == 0:
                first = code
                agent = i
        return first, agent
    _law(law_code, law, P, S, k)
    return 0, -1
