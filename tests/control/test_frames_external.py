"""Frame helpers (round trips exact, against the matrices), the yaw-aware flatness (finite
differences and the open-loop round trip) and the external reference of the Controller."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fleetform.control.controller import Controller, FleetState
from fleetform.errors import ParameterError, ReferenceFault
from fleetform.geometry import frames
from fleetform.geometry.rotations import matrix_from_quaternion, quaternion_from_matrix, rpy_from_matrix, vee
from fleetform.reference import signals as sig
from fleetform.reference.external import ExternalReference
from fleetform.reference.flatness import heading_attitude, quadrotor_reference_yaw
from fleetform.sim.model import Formation
from fleetform.sim.plant import step_plant
from fleetform.sim.run import pack
from fleetform.vehicles import layout as L
from fleetform.vehicles.params import QuadrotorGains, QuadrotorParams
from fleetform.vehicles.quadrotor import quadrotor_derivative

T = np.array([[0.0, 1, 0], [1, 0, 0], [0, 0, -1]])
F = np.diag([1.0, -1, -1])
RNG = np.random.default_rng(7)


def test_vector_and_rotation_conversions_are_exact_round_trips():
    v = RNG.normal(size=(50, 3))
    R = Rotation.random(50, random_state=2).as_matrix()
    np.testing.assert_array_equal(frames.enu_from_ned(frames.ned_from_enu(v)), v)
    np.testing.assert_array_equal(frames.flu_from_frd(frames.frd_from_flu(v)), v)
    np.testing.assert_array_equal(frames.ned_from_enu(v), v @ T.T)
    np.testing.assert_array_equal(frames.frd_from_flu(v), v @ F.T)
    Rn = frames.rotation_ned_frd_from_enu_flu(R)
    np.testing.assert_array_equal(Rn, T @ R @ F)
    np.testing.assert_array_equal(frames.rotation_enu_flu_from_ned_frd(Rn), R)
    # a body vector mapped to the inertial frame commutes with the conversions
    vb = RNG.normal(size=(50, 3))
    lhs = np.einsum("nij,nj->ni", Rn, frames.frd_from_flu(vb))
    np.testing.assert_allclose(lhs, frames.ned_from_enu(np.einsum("nij,nj->ni", R, vb)), atol=1e-15)
    # level, facing east in ENU/FLU (R = I) is level with yaw +90° in NED/FRD
    np.testing.assert_allclose(
        rpy_from_matrix(frames.rotation_ned_frd_from_enu_flu(np.eye(3))), [0, 0, np.pi / 2]
    )


def test_quaternion_conversions():
    q = Rotation.random(50, random_state=3).as_quat()  # SciPy: scalar last
    wxyz = frames.wxyz_from_xyzw(q)
    np.testing.assert_array_equal(frames.xyzw_from_wxyz(wxyz), q)
    np.testing.assert_allclose(matrix_from_quaternion(wxyz), Rotation.from_quat(q).as_matrix(), atol=1e-15)
    qn = frames.quaternion_ned_frd_from_enu_flu(wxyz)
    np.testing.assert_allclose(np.linalg.norm(qn, axis=1), 1.0, atol=1e-15)
    R = matrix_from_quaternion(wxyz)
    np.testing.assert_allclose(matrix_from_quaternion(qn), T @ R @ F, atol=1e-15)
    back = frames.quaternion_enu_flu_from_ned_frd(qn)
    sign = np.sign(np.sum(back * wxyz, axis=1))[:, None]
    np.testing.assert_allclose(back * sign, wxyz, rtol=0, atol=4e-16)


def _jets(t, psi_amp=0.7):
    rho = sig.signal_jet_array(sig.thesis_487a().params, t, 6)  # (7, 3): up to the 6th derivative
    psi = np.array([psi_amp * np.sin(0.8 * t) + 0.3 * t, psi_amp * 0.8 * np.cos(0.8 * t) + 0.3,
                    -psi_amp * 0.64 * np.sin(0.8 * t), -psi_amp * 0.512 * np.cos(0.8 * t)])  # fmt: skip
    return rho, psi


def _ref(t, m=0.8, J=(0.01, 0.0, 0.0, 0.0, 0.015, 0.0, 0.0, 0.0, 0.02)):
    rho, psi = _jets(t)
    return quadrotor_reference_yaw(*(tuple(rho[k]) for k in range(1, 5)), psi[0], psi[1], psi[2], m, 9.81, J)


def test_heading_attitude_has_the_thrust_axis_and_the_yaw():
    for t in np.linspace(0.0, 6.0, 13):
        R_r, *_ = _ref(t)
        R = np.array(R_r).reshape(3, 3)
        rho, psi = _jets(t)
        h = 0.8 * (np.array([0, 0, 9.81]) - rho[2])
        np.testing.assert_allclose(R @ [0, 0, 1], h / np.linalg.norm(h), atol=1e-15)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
        yaw = rpy_from_matrix(R)[2]
        assert np.angle(np.exp(1j * (yaw - psi[0]))) == pytest.approx(0.0, abs=1e-13)


def test_yaw_reference_rates_match_finite_differences():
    h = 1e-5
    for t in (0.3, 1.7, 4.2):
        (R0, w0, *_), (R1, w1, wd1, *_), (R2, w2, *_) = (_ref(t - h), _ref(t), _ref(t + h))
        Rm, Rc, Rp = (np.array(x).reshape(3, 3) for x in (R0, R1, R2))
        np.testing.assert_allclose(vee(Rc.T @ (Rp - Rm) / (2 * h)), w1, atol=1e-8)
        np.testing.assert_allclose((np.array(w2) - np.array(w0)) / (2 * h), wd1, atol=1e-6)


def test_yaw_reference_open_loop_round_trip():
    """(4.1) integrated open loop with f_r, τ_r of the yaw-aware flatness from its reference state
    follows ρ_r and R_r to integration accuracy (RK4, inputs at every stage)."""
    m, J = 0.8, (0.01, 0.002, 0.0, 0.002, 0.015, 0.0, 0.0, 0.0, 0.02)
    Pi = np.zeros(L.NP)
    Pi[L.P_M], Pi[L.P_G] = m, 9.81
    Pi[L.P_J : L.P_J + 9] = J
    Pi[L.P_JINV : L.P_JINV + 9] = np.linalg.inv(np.reshape(J, (3, 3))).ravel()

    def state(t):
        R_r, om_r, _, nu_r, *_ = _ref(t, m, J)
        x = np.zeros(L.NX)
        x[L.RHO : L.RHO + 3] = _jets(t)[0][0]
        x[L.NU : L.NU + 3], x[L.ROT : L.ROT + 9], x[L.OMEGA : L.OMEGA + 3] = nu_r, R_r, om_r
        return x

    def deriv(t, x):
        _, _, _, _, tau_r, f_r, *_ = _ref(t, m, J)
        dx = np.zeros(L.NX)
        quadrotor_derivative(x, Pi, f_r, tau_r, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, dx)
        return dx

    x, dt, worst = state(0.0), 2e-3, 0.0
    for k in range(1500):
        t = k * dt
        k1 = deriv(t, x)
        k2 = deriv(t + dt / 2, x + dt / 2 * k1)
        k3 = deriv(t + dt / 2, x + dt / 2 * k2)
        k4 = deriv(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        ref = state(t + dt)
        worst = max(worst, np.abs(x[: L.WDISS] - ref[: L.WDISS]).max())
    assert worst < 1e-8


def _flat_formation_controller(**kw):
    """A single agent on the helix (4.87a) with a fixed formation frame (ψ_f = 0, R_f = I)."""
    form = Formation(rho_f=sig.thesis_487a(), psi=sig.constant((0.0,)))
    return Controller.from_parts(QuadrotorParams(mass=0.8, inertia=(0.01, 0.015, 0.02)), QuadrotorGains(),
                                 names=["a"], formation=form, **kw)  # fmt: skip


def test_external_reference_of_the_formation_jets_is_bit_identical():
    ctl = _flat_formation_controller()
    for t in (0.0, 0.9, 3.3):
        X = np.zeros((1, L.NX))
        X[0, L.RHO : L.RHO + 3] = (0.9, 0.2, -0.3)
        X[0, L.NU : L.NU + 3] = (0.1, -0.2, 0.3)
        X[0, L.ROT : L.ROT + 9] = Rotation.from_rotvec([0.1, -0.2, 0.3]).as_matrix().ravel()
        X[0, L.OMEGA : L.OMEGA + 3] = (0.1, 0.2, -0.1)
        a = ctl.update(t, X)
        jets = sig.signal_jet_array(sig.thesis_487a().params, t, 4)[None]
        b = ctl.update(t, X, ExternalReference(jets))
        c = ctl.update(t, X, ExternalReference(jets, psi=np.full((1, 3), np.nan)))
        np.testing.assert_array_equal(a.U, b.U)
        np.testing.assert_array_equal(a.U, c.U)
        np.testing.assert_array_equal(a.R_d, b.R_d)


def test_external_reference_with_yaw_is_tracked_in_closed_loop():
    """Helix + turning yaw as an external reference: position and heading errors decay."""
    ctl = _flat_formation_controller()
    sc = ctl.scenario
    X, P, _, _, dist = pack(sc)
    X[0, L.RHO : L.RHO + 3] = (1.5, -0.4, 0.3)  # start 0.8 m off
    dt, hold = 1e-3, 5
    for k in range(int(15.0 / (hold * dt))):
        t = k * hold * dt
        rho, psi = _jets(t)
        cmd = ctl.update(t, X, ExternalReference(rho[None, :5], psi[None, :3]))
        step_plant(X, P, cmd.U, dist, t, dt, hold)
    assert np.linalg.norm(cmd.rho_e) < 5e-3  # from 0.8 m
    yaw = rpy_from_matrix(X[0, L.ROT : L.ROT + 9].reshape(3, 3))[2]
    assert abs(np.angle(np.exp(1j * (yaw - _jets(15.0)[1][0])))) < 1e-2
    # the commanded attitude has the heading
    assert abs(np.angle(np.exp(1j * (rpy_from_matrix(cmd.R_d[0])[2] - _jets(t)[1][0])))) < 1e-2


def test_external_reference_bad_input():
    with pytest.raises(ParameterError, match="reference.rho"):
        ExternalReference(np.zeros((1, 4, 3)))
    with pytest.raises(ParameterError, match=r"reference.rho\[0, 2, 1\]"):
        r = np.zeros((1, 5, 3))
        r[0, 2, 1] = np.inf
        ExternalReference(r)
    with pytest.raises(ParameterError, match=r"reference.psi\[0\]"):
        ExternalReference(np.zeros((1, 5, 3)), np.array([[0.0, np.nan, 0.0]]))
    ctl = _flat_formation_controller()
    st = FleetState(rho=np.zeros((1, 3)), nu=np.zeros((1, 3)), R=np.eye(3), omega=np.zeros((1, 3)))
    with pytest.raises(ParameterError, match="agents"):
        ctl.update(0.0, st, ExternalReference(np.zeros((2, 5, 3))))
    free_fall = np.zeros((1, 5, 3))
    free_fall[0, 2, 2] = 9.81  # ρ̈ = g e3: f_r = 0
    with pytest.raises(ReferenceFault):
        ctl.update(0.0, st, ExternalReference(free_fall))


def test_heading_attitude_quaternion_matches():
    R_r, *_ = heading_attitude((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.4, 0.0, 0.0)
    q = quaternion_from_matrix(np.array(R_r).reshape(3, 3))
    np.testing.assert_allclose(q, [np.cos(0.2), 0, 0, np.sin(0.2)], atol=1e-15)
