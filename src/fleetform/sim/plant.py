"""The plant alone: RK4 steps of the fleet's dynamics with the inputs held, for loops outside
:func:`fleetform.sim.integrate.simulate` (measured runs, the software-in-the-loop vehicle).

The same RK4 step as ``simulate`` under a zero-order hold
(:func:`fleetform.sim.integrate.rk4_fleet`: thesis (4.1) with the optional appended state blocks,
re-orthonormalisation of R after every step): ``simulate`` with a hold of ``nsteps`` and
``step_plant`` for ``nsteps`` steps give the same state bit for bit.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from ..vehicles import layout as L
from .integrate import rk4_fleet


@njit
def step_plant(X, P, U, dist, t0, dt, nsteps):
    """Integrate the fleet ``nsteps`` RK4 steps of dt (s) from t0 (s) with U (n, NU_OUT) = (f, τ)
    held; X (n, nx) is modified in place. dist (n, 8): external force (N, I), torque (N m, B),
    t_on, t_off (:func:`fleetform.sim.run.pack`).

    Returns (steps done, fault code, agent): code layout.FAULT_NAN and the first agent whose state
    turned non-finite (the state is then that of the faulted step), else (nsteps, 0, −1)."""
    n, nx = X.shape
    A = np.zeros((n, L.NA))  # no dissipation accumulated: the W column stays as it is
    k1 = np.empty((n, nx))
    k2 = np.empty((n, nx))
    k3 = np.empty((n, nx))
    k4 = np.empty((n, nx))
    Xs = np.empty((n, nx))
    ok = np.empty(n, dtype=np.bool_)
    for step in range(nsteps):
        bad = rk4_fleet(t0 + step * dt, dt, X, P, U, A, dist, k1, k2, k3, k4, Xs, ok)  # simulate's ZOH step
        if bad >= 0:
            return step + 1, L.FAULT_NAN, bad
    return nsteps, 0, -1
