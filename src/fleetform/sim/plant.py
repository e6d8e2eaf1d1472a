"""The plant alone: RK4 steps of the fleet's dynamics with the inputs held, for loops outside
:func:`fleetform.sim.integrate.simulate` (measured runs, the software-in-the-loop vehicle).

The same dynamics code as ``simulate`` (:func:`fleetform.sim.integrate._derivative_all`, thesis
(4.1) with the optional rotor states), the same RK4 stages and the same re-orthonormalisation of
R after every step: ``simulate`` with a hold of ``nsteps`` and ``step_plant`` for ``nsteps``
steps give the same state bit for bit.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from ..geometry.so3 import orthonormalize
from ..geometry.vec import load9, store9
from ..vehicles import layout as L
from .integrate import _derivative_all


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
    for step in range(nsteps):
        t = t0 + step * dt
        _derivative_all(t, X, P, U, A, dist, k1)
        for i in range(n):
            for j in range(nx):
                Xs[i, j] = X[i, j] + 0.5 * dt * k1[i, j]
        _derivative_all(t + 0.5 * dt, Xs, P, U, A, dist, k2)
        for i in range(n):
            for j in range(nx):
                Xs[i, j] = X[i, j] + 0.5 * dt * k2[i, j]
        _derivative_all(t + 0.5 * dt, Xs, P, U, A, dist, k3)
        for i in range(n):
            for j in range(nx):
                Xs[i, j] = X[i, j] + dt * k3[i, j]
        _derivative_all(t + dt, Xs, P, U, A, dist, k4)
        bad = -1
        for i in range(n):
            for j in range(nx):
                X[i, j] += dt / 6.0 * (k1[i, j] + 2.0 * k2[i, j] + 2.0 * k3[i, j] + k4[i, j])
            store9(X[i], L.ROT, orthonormalize(load9(X[i], L.ROT)))
            s = 0.0
            for j in range(nx):
                s += X[i, j]
            if not np.isfinite(s) and bad < 0:
                bad = i
        if bad >= 0:
            return step + 1, L.FAULT_NAN, bad
    return nsteps, 0, -1
