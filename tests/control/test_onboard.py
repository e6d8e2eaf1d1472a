"""The on-board attitude loop of split mode (control/onboard.py) is the attitude law of ``run``:
the final sweep's τ is ``attitude_torque`` of its own inputs bit for bit, and the on-board form
(reference frame I, the desired frame R_r R_d with its rates in that frame, as the station sends
it) gives the same τ to rounding. The setpoint's second-order hold follows the desired frame of
a flight to O(s³)."""

from __future__ import annotations

import dataclasses

import numpy as np

from fleetform.control.controller import Controller, FleetState
from fleetform.control.onboard import onboard_attitude
from fleetform.control.quadrotor import attitude_torque
from fleetform.geometry.rotations import exp_so3
from fleetform.geometry.so3 import minimal_tilt
from fleetform.scenarios import registry
from fleetform.sim.run import run
from fleetform.vehicles import layout as L

PAIR = "thesis-4.3-pair-k1"


def _t(a) -> tuple:
    return tuple(float(x) for x in np.ravel(a))


def _perturbed(sc, rng, t):
    """The scenario's initial state pushed off its reference: tilted, spinning, moving."""
    from fleetform.sim.run import pack

    X = pack(sc)[0].copy()
    n = X.shape[0]
    for i in range(n):
        R = exp_so3(rng.normal(0.0, 0.4, 3))
        X[i, L.ROT : L.ROT + 9] = R.ravel()
        X[i, L.OMEGA : L.OMEGA + 3] = rng.normal(0.0, 1.0, 3)
        X[i, L.NU : L.NU + 3] = rng.normal(0.0, 0.5, 3)
        X[i, L.RHO : L.RHO + 3] += rng.normal(0.0, 0.3, 3)
    return X


def test_final_sweep_torque_is_attitude_torque_bit_for_bit():
    sc = registry.get(PAIR)
    ctl = Controller.from_scenario(sc)
    rng = np.random.default_rng(7)
    checked = 0
    for t in (0.0, 1.3, 4.7):
        X = _perturbed(sc, rng, t)
        cmd = ctl.update(t, FleetState.from_packed(X))
        S, A, P = ctl._S, ctl._A, ctl.P
        for i in range(X.shape[0]):
            R_d = minimal_tilt(_t(A[i, L.A_FD : L.A_FD + 3]))  # (4.26) of the sweep's f_d
            tau, R_e, om_e = attitude_torque(
                _t(X[i, L.ROT : L.ROT + 9]), _t(X[i, L.OMEGA : L.OMEGA + 3]),
                _t(S[i, L.S_R_R : L.S_R_R + 9]), _t(S[i, L.S_OM_R : L.S_OM_R + 3]),
                _t(S[i, L.S_OMD_R : L.S_OMD_R + 3]), R_d, _t(A[i, L.A_OMD : L.A_OMD + 3]),
                _t(A[i, L.A_OMDD : L.A_OMDD + 3]), _t(P[i, L.P_J : L.P_J + 9]),
                _t(P[i, L.P_KOM : L.P_KOM + 9]), float(P[i, L.P_KAPPA]), float(P[i, L.P_KS]),
                float(P[i, L.P_KS + 1]), float(P[i, L.P_KS + 2]), False,
            )  # fmt: skip
            assert np.array_equal(np.array(tau), cmd.tau[i])  # bit for bit
            assert np.array_equal(np.array(R_e), cmd.R_e[i].ravel())
            assert np.array_equal(np.array(om_e), cmd.omega_e[i])
            assert np.linalg.norm(cmd.tau[i]) > 1e-3  # off the reference: a torque that matters
            checked += 1
    assert checked == 6


def test_onboard_form_is_the_same_law():
    """R_r = I with (R_D, ω_D, ω̇_D) of Commands: the τ of the final sweep to rounding."""
    sc = registry.get(PAIR)
    ctl = Controller.from_scenario(sc)
    rng = np.random.default_rng(11)
    for t in (0.0, 2.1, 6.4):
        X = _perturbed(sc, rng, t)
        cmd = ctl.update(t, FleetState.from_packed(X))
        n = X.shape[0]
        U = np.zeros((n, L.NU_OUT))
        onboard_attitude(X, ctl.P, cmd.R_d.reshape(n, 9), cmd.omega_d, cmd.omega_dot_d, cmd.f, 0.0, U)
        np.testing.assert_array_equal(U[:, L.U_F], cmd.f)
        scale = np.linalg.norm(cmd.tau, axis=1, keepdims=True)
        assert np.all(np.abs(U[:, L.U_TAU : L.U_TAU + 3] - cmd.tau) <= 1e-12 * (1.0 + scale))


def _angle(A, B) -> float:
    """The rotation angle between A and B (sin θ from the skew part: accurate for small θ)."""
    M = A.T @ B
    return float(np.linalg.norm(M - M.T) / (2.0 * np.sqrt(2.0)))


def test_setpoint_hold_follows_the_desired_frame():
    """Along a flight of run (controller at every step), the desired frame carried on from t_k
    with its own ω_D, ω̇_D (R_D exp(S(s ω_D + s²/2 ω̇_D))) follows the desired frame the
    controller computes at t_k + s to third order: halving s = 80 ms divides the error by more
    than 6 (a first-order hold, ω̇_D dropped, by about 4; R_D held still by about 2), and at
    40 ms it is below 1 % of holding R_D still."""
    sc = registry.get(PAIR)
    integ = dataclasses.replace(sc.integration, duration=1.2, hold=1, record_every=1)
    sc = dataclasses.replace(sc, integration=integ)
    res = run(sc)
    assert res.fault is None
    ctl = Controller.from_scenario(sc)
    dt = sc.integration.dt
    n = res.X.shape[1]
    for t0 in (0.2, 0.5, 1.0):
        k0 = int(round(t0 / dt))
        c0 = ctl.update(res.t[k0], FleetState.from_packed(res.X[k0]))
        err, still = [], []
        for s in (0.08, 0.04):
            ck = ctl.update(
                res.t[k0 + int(round(s / dt))], FleetState.from_packed(res.X[k0 + int(round(s / dt))])
            )
            w = c0.omega_d * s + 0.5 * s * s * c0.omega_dot_d
            err.append(max(_angle(c0.R_d[i] @ exp_so3(w[i]), ck.R_d[i]) for i in range(n)))
            still.append(max(_angle(c0.R_d[i], ck.R_d[i]) for i in range(n)))
        assert err[0] / err[1] > 6.0, (t0, err)
        assert err[1] < 0.01 * still[1], (t0, err, still)
