"""The Controller object: the same commands as the compiled loop of ``run`` bit for bit, hover,
the desired frame's rates against finite differences, typed faults, and ``without``."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import fleetform
from fleetform import errors
from fleetform.control.controller import Controller, FleetState
from fleetform.coupling.graph import Coupling
from fleetform.geometry.rotations import quaternion_from_matrix, vee
from fleetform.reference import signals as sig
from fleetform.scenarios import registry
from fleetform.sim.model import Formation, Integration
from fleetform.sim.run import run
from fleetform.unicycle.model import UnicycleScenario
from fleetform.vehicles import layout as L
from fleetform.vehicles.params import QuadrotorGains, QuadrotorParams

QUADS = [n for n in registry.names() if not isinstance(registry.get(n), UnicycleScenario)]


def _short(sc, duration=0.5, hold=1, record_every=10):
    integ = dataclasses.replace(sc.integration, duration=duration, hold=hold, record_every=record_every)
    return dataclasses.replace(sc, integration=integ)


@pytest.mark.parametrize("name", QUADS)
def test_update_replays_the_compiled_loop_bit_for_bit(name):
    """Recorded states of a run fed through update give the recorded inputs exactly."""
    sc = _short(registry.get(name))
    res = run(sc)
    assert res.fault is None
    ctl = fleetform.Controller.from_scenario(sc)
    own_state = res.X.shape[2] >= L.NX_ROBUST  # the integral action's ξ is in the recorded rows
    for k in range(0, len(res.t), 3):
        cmd = ctl.update(res.t[k], res.X[k] if own_state else FleetState.from_packed(res.X[k]))
        np.testing.assert_array_equal(cmd.U, res.U[k])
        np.testing.assert_array_equal(cmd.f, res.U[k][:, L.U_F])


@pytest.mark.parametrize("name", ["robust-wind", "robust-mass-error"])
def test_integral_action_state_is_kept_by_the_controller(name):
    """With integral action the integrator ξ is the controller's own state: called at every
    control step with the plant state only (no ξ), update advances ξ itself and gives run's inputs
    bit for bit; a controller that never advanced ξ (a fresh one each call) does not."""
    sc = _short(registry.get(name), duration=0.3, record_every=1)
    res = run(sc)
    assert res.fault is None and res.X.shape[2] >= L.NX_ROBUST
    ctl = Controller.from_scenario(sc)
    for k in range(len(res.t) - 1):
        cmd = ctl.update(res.t[k], FleetState.from_packed(res.X[k]))
        np.testing.assert_array_equal(cmd.U, res.U[k])
    assert np.any(res.X[-1][:, L.X_XI : L.X_XI + 3] != 0.0)
    fresh = Controller.from_scenario(sc).update(res.t[-2], FleetState.from_packed(res.X[-2]))
    assert not np.array_equal(fresh.U, res.U[-2])


def test_zero_order_hold_timing_matches():
    """With hold = 3 the input recorded at step s is the one computed at the last multiple of 3:
    update at that step's state gives it exactly, and differs elsewhere."""
    sc = _short(registry.get("thesis-4.3-pair-k1"), duration=0.2, hold=3, record_every=1)
    res = run(sc)
    ctl = Controller.from_scenario(sc)
    differ = 0
    for k in range(len(res.t)):
        U = ctl.update(res.t[k], res.X[k]).U
        if k % 3 == 0:
            np.testing.assert_array_equal(U, res.U[k])
        else:
            np.testing.assert_array_equal(res.U[k], res.U[k - k % 3])
            differ += not np.array_equal(U, res.U[k])
    assert differ > 0


def _hover(psi=0.3, mass=0.7):
    p = QuadrotorParams(mass=mass, inertia=(0.01, 0.012, 0.02))
    form = Formation(rho_f=sig.constant((1.0, -2.0, -3.0)), psi=sig.constant((psi,)))
    return Controller.from_parts(p, QuadrotorGains(), names=["a"], formation=form)


def test_hover_gives_m_g_and_zero_torque():
    ctl = _hover()
    st = FleetState(rho=[[1.0, -2.0, -3.0]], nu=np.zeros((1, 3)), R=np.eye(3), omega=np.zeros((1, 3)))
    cmd = ctl.update(0.0, st)
    assert cmd.f[0] == pytest.approx(0.7 * 9.81, rel=1e-15)
    np.testing.assert_allclose(cmd.tau, 0.0, atol=1e-15)
    np.testing.assert_allclose(cmd.R_d[0], np.eye(3), atol=1e-15)
    np.testing.assert_allclose(cmd.omega_d, 0.0, atol=1e-15)


def test_state_constructors_agree():
    rng = np.random.default_rng(3)
    from scipy.spatial.transform import Rotation

    R = Rotation.random(4, random_state=1).as_matrix()
    rho, v, w = rng.normal(size=(3, 4, 3))
    a = FleetState.from_inertial_velocity(rho, v, R, w)
    b = FleetState.from_quaternion(rho, v, quaternion_from_matrix(R), w)
    np.testing.assert_allclose(a.R, b.R, atol=1e-15)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", a.R, a.nu), v, atol=1e-14)
    np.testing.assert_array_equal(FleetState.from_packed(a.packed()).nu, a.nu)


def test_desired_frame_rates_match_finite_differences():
    """d/dt (R_r R_d) = (R_r R_d) S(ω_d) and d/dt ω_d = ω̇_d along a run's recorded trajectory
    (central differences of the commands at the exact states of a continuous-control run)."""
    sc = registry.get("thesis-4.3-single")
    integ = dataclasses.replace(sc.integration, duration=1.0, dt=1e-4, control="continuous", record_every=1)
    sc = dataclasses.replace(sc, integration=integ)
    res = run(sc)
    ctl = Controller.from_scenario(sc)
    h = integ.dt
    for k in (2000, 6000, 9000):
        c = [ctl.update(res.t[j], res.X[j]) for j in (k - 1, k, k + 1)]
        Rd_dot = (c[2].R_d[0] - c[0].R_d[0]) / (2 * h)
        w_fd = vee(c[1].R_d[0].T @ Rd_dot)
        np.testing.assert_allclose(w_fd, c[1].omega_d[0], atol=1e-5 * (1 + np.abs(c[1].omega_d).max()))
        wd_fd = (c[2].omega_d[0] - c[0].omega_d[0]) / (2 * h)
        np.testing.assert_allclose(wd_fd, c[1].omega_dot_d[0], atol=1e-4 * (1 + np.abs(wd_fd).max()))


def _above(dz, k_rho, f_min=1e-6, e_max=1e3):
    p = QuadrotorParams(mass=1.0, f_min=f_min)
    g = QuadrotorGains(k_rho=k_rho, K_nu=0.5)
    integ = Integration(e_max=e_max, allow_thrust_margin=True)
    ctl = Controller.from_parts(p, g, names=["a"], integration=integ, check=False)
    st = FleetState(rho=[[0.0, 0.0, -dz]], nu=np.zeros((1, 3)), R=np.eye(3), omega=np.zeros((1, 3)))
    return ctl, st


@pytest.mark.parametrize(
    ("args", "exc", "code"),
    [
        ((10.0, 30.0), errors.AttitudeSingularityFault, L.FAULT_FD3),  # h points up: f_d = −e3
        ((10.0, 8.0, 5.0), errors.ThrustFault, L.FAULT_THRUST),  # f = m(g − 8) < f_min = 5 N
        ((3.0, 1.0, 1e-6, 2.0), errors.DivergenceFault, L.FAULT_DIVERGED),  # ‖ρ_e‖ = 3 > e_max = 2
    ],
)
def test_faults_raise_typed_errors(args, exc, code):
    ctl, st = _above(*args)
    with pytest.raises(exc) as info:
        ctl.update(1.5, st)
    assert info.value.agent == "a" and info.value.time == 1.5 and info.value.code == code
    assert isinstance(info.value, errors.ControllerFault)


def test_non_finite_state_raises():
    ctl, st = _above(0.1, 1.0)
    bad = dataclasses.replace(st, omega=np.array([[np.nan, 0.0, 0.0]]))
    with pytest.raises(errors.NonFiniteFault):
        ctl.update(0.0, bad)


@pytest.mark.parametrize("field", ["rho", "nu", "omega"])
def test_a_non_finite_estimate_is_a_non_finite_fault_not_a_thrust_fault(field):
    """A NaN position (an estimate gone bad) made f NaN, and the fault was reported as the thrust's
    (an audit finding): the state is checked first, and the compiled sweep tests finiteness first."""
    ctl, st = _above(0.1, 1.0)
    v = np.array(getattr(st, field), copy=True)
    v[0, 1] = np.nan
    with pytest.raises(errors.NonFiniteFault) as info:
        ctl.update(0.5, dataclasses.replace(st, **{field: v}))
    assert info.value.code == L.FAULT_NAN and info.value.agent == "a"
    # the compiled fault test alone (the state check bypassed): NaN thrust is FAULT_NAN
    from fleetform.control.quadrotor import agent_fault

    assert agent_fault(np.nan, 1e-6, 0.0, (0.0, 0.0, 0.0), 1e3, (0.0, 0.0, 0.0)) == L.FAULT_NAN
    assert agent_fault(0.0, 1e-6, 0.0, (0.0, 0.0, 0.0), 1e3, (0.0, 0.0, 0.0)) == L.FAULT_THRUST


def test_a_non_finite_time_or_an_attitude_that_is_not_a_rotation_is_refused():
    ctl, st = _above(0.1, 1.0)
    with pytest.raises(errors.ParameterError, match=r"^t: must be finite, got nan"):
        ctl.update(float("nan"), st)
    with pytest.raises(errors.ParameterError, match=r"^state.R of agent 'a': not a rotation matrix"):
        ctl.update(0.0, dataclasses.replace(st, R=2.0 * np.eye(3)[None]))


def test_infeasible_reference_raises():
    """A formation accelerating downward faster than g (NED): f_r ≤ 0."""
    form = Formation(rho_f=sig.polynomial([[0, 0, 0], [0, 0, 0], [0, 0, 6.0]]))
    ctl = Controller.from_parts(QuadrotorParams(), QuadrotorGains(), names=["a"], formation=form, check=False)
    st = FleetState(rho=np.zeros((1, 3)), nu=np.zeros((1, 3)), R=np.eye(3), omega=np.zeros((1, 3)))
    with pytest.raises(errors.ReferenceFault):
        ctl.update(0.0, st)


def test_without_refactors_the_remaining_graph():
    sc = registry.get("thesis-4.3-line5-path")
    ctl = Controller.from_scenario(sc)
    gone = sc.names[2]
    rest = ctl.without([gone])
    assert rest.names == [n for n in sc.names if n != gone] and rest.n == 4
    # the same as a controller built from the reduced scenario directly
    agents = tuple(a for a in sc.agents if a.name != gone)
    edges = tuple(e for e in sc.coupling.edges if gone not in (e.a, e.b))
    direct = Controller.from_scenario(
        dataclasses.replace(sc, agents=agents, coupling=dataclasses.replace(sc.coupling, edges=edges))
    )
    X = fleetform.sim.run.reference_state(direct.scenario, 0.4) + 0.05
    X[:, L.ROT : L.ROT + 9] = np.eye(3).ravel()
    np.testing.assert_array_equal(rest.update(0.4, X).U, direct.update(0.4, X).U)
    with pytest.raises(errors.ParameterError, match="unknown agents"):
        ctl.without(["nobody"])


def test_without_reruns_the_checks():
    """Removing the agent whose removal makes K̃ singular is refused (thesis law)."""
    names = ["a", "b", "c"]
    # path a-b-c with k = 0.5: removing c leaves the pair a-b with L eigenvalues {0, 1}: K̃ singular
    cp = Coupling.uniform(names, "path", 0.5, law="thesis")
    shapes = [sig.constant((0.0, float(i), 0.0)) for i in range(3)]
    integ = Integration(allow_thrust_margin=True)
    ctl = Controller.from_parts(QuadrotorParams(), QuadrotorGains(), names=names, coupling=cp, shapes=shapes,
                                integration=integ)  # fmt: skip
    with pytest.raises(errors.ParameterError, match="K̃_(rho|nu) = I − L is singular"):
        ctl.without(["c"])


def test_bad_state_shape_is_refused():
    ctl = _hover()
    with pytest.raises(errors.ParameterError, match="state"):
        ctl.update(0.0, np.zeros((2, L.NX)))


def test_step_plant_matches_the_loop_of_run():
    """Controller.update + step_plant over control periods reproduce run with the same hold bit for
    bit (every column but the dissipation W, which step_plant does not accumulate)."""
    from fleetform.sim.plant import step_plant
    from fleetform.sim.run import pack

    sc = _short(registry.get("thesis-4.3-pair-k1"), duration=0.3, hold=10, record_every=10)
    res = run(sc)
    ctl = Controller.from_scenario(sc)
    X, P, _, _, dist = pack(sc)
    dt = sc.integration.dt
    for k in range(len(res.t) - 1):
        np.testing.assert_array_equal(X[:, : L.WDISS], res.X[k][:, : L.WDISS])
        cmd = ctl.update(k * 10 * dt, X)
        assert step_plant(X, P, cmd.U, dist, k * 10 * dt, dt, 10) == (10, 0, -1)
    np.testing.assert_array_equal(X[:, : L.WDISS], res.X[-1][:, : L.WDISS])
