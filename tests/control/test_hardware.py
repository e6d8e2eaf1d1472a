"""Rotors, mixer and on-board saturation: allocation round trip, keep-torque keeps τ exactly when a
collective thrust fits and clip does not, the motor lag in the dynamics, the shipped vehicle sets,
bad hardware input, the attitude-margin check, and the appendix-a saturation claim."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fleetform.control.robust import RobustOptions
from fleetform.errors import ParameterError
from fleetform.scenarios.appendix_a import appendix_a_saturation
from fleetform.sim.run import check, pack, run
from fleetform.vehicles import layout as L
from fleetform.vehicles.hardware import SETS, HardwareConfig, attitude_margin, pack_hardware, vehicle_set
from fleetform.vehicles.mixer import allocate, recombine, saturated_rotor_thrusts

RNG = np.random.default_rng(11)


def _row(hw: HardwareConfig) -> np.ndarray:
    return pack_hardware(np.zeros((1, L.NP)), [hw])[0]


@pytest.mark.parametrize("layout", ["x", "+"])
def test_allocation_then_recombination_returns_f_tau(layout):
    hw = HardwareConfig(layout=layout, arm=0.17, c_tau=0.016, thrust_max=50.0)
    M = hw.mixer()
    f = RNG.uniform(2, 8, 100)
    tau = RNG.normal(scale=0.05, size=(100, 3))
    T = allocate(M, f, tau)
    f2, tau2 = recombine(M, T)
    np.testing.assert_allclose(f2, f, rtol=1e-14)
    np.testing.assert_allclose(tau2, tau, atol=1e-15)
    P = _row(dataclasses.replace(hw, saturation="none"))
    for k in range(5):  # the compiled allocation is the same
        np.testing.assert_allclose(saturated_rotor_thrusts(P, f[k], tuple(tau[k])), T[k], rtol=1e-14)


def test_rotor_torques_have_the_right_signs():
    """Rotors on the right (y > 0) raise a negative roll torque; in front (x > 0) a positive pitch."""
    M = HardwareConfig(layout="+", arm=0.2, c_tau=0.01).mixer()
    _, tau = recombine(M, np.array([0.0, 1.0, 0.0, 0.0]))  # rotor 2: right
    assert tau[0] == pytest.approx(-0.2) and tau[1] == pytest.approx(0.0, abs=1e-16)
    _, tau = recombine(M, np.array([1.0, 0.0, 0.0, 0.0]))  # rotor 1: front
    assert tau[1] == pytest.approx(0.2)


def test_keep_torque_delivers_tau_exactly_when_a_collective_thrust_fits_and_clip_does_not():
    base = HardwareConfig(arm=0.17, c_tau=0.016, thrust_min=0.0, thrust_max=2.0)
    keep, clip = _row(dataclasses.replace(base, saturation="keep-torque")), _row(base)
    M = base.mixer()
    lost_by_clip = 0
    checked = 0
    for _ in range(400):
        f = RNG.uniform(0.5, 10.0)
        tau = RNG.normal(scale=[0.08, 0.08, 0.02])
        Tk = np.array(saturated_rotor_thrusts(keep, f, tuple(tau)))
        assert np.all(Tk >= 0.0) and np.all(Tk <= 2.0)
        # does a collective thrust exist for which every rotor fits? (a grid over f')
        grid = np.linspace(0, 8, 4001)
        fits = np.all((allocate(M, grid, np.tile(tau, (grid.size, 1))) >= -1e-12)
                      & (allocate(M, grid, np.tile(tau, (grid.size, 1))) <= 2 + 1e-12), axis=1)  # fmt: skip
        _, tk = recombine(M, Tk)
        _, tc = recombine(M, np.array(saturated_rotor_thrusts(clip, f, tuple(tau))))
        if fits.any():
            checked += 1
            np.testing.assert_allclose(tk, tau, atol=1e-12)
            lost_by_clip += not np.allclose(tc, tau, atol=1e-6)
        else:  # infeasible: yaw is given up before roll and pitch
            if abs(tk[0] - tau[0]) > 1e-9 or abs(tk[1] - tau[1]) > 1e-9:
                assert abs(tk[2]) < 1e-9
    assert checked > 100 and lost_by_clip > 50


def test_hardware_off_is_bit_identical_and_on_changes_nothing_without_saturation():
    """No hardware: NX = 19, NP = layout.NP. Ideal rotors (no lag, no limits reached): the same run to
    round-off (the mixer round trip)."""
    from fleetform.scenarios import registry

    sc = registry.get("thesis-4.3-single")
    sc = dataclasses.replace(sc, integration=dataclasses.replace(sc.integration, duration=2.0))
    X0, P, *_ = pack(sc)
    assert X0.shape[1] == L.NX and P.shape[1] == L.NP
    a = run(sc)
    hw = HardwareConfig(thrust_max=100.0, thrust_min=0.0, saturation="none")  # limits not applied
    sc2 = dataclasses.replace(sc, agents=(dataclasses.replace(sc.agents[0], hardware=hw),))
    b = run(sc2)
    assert b.X.shape[2] == L.NX_HW and "rotor_thrust" in b.extra
    np.testing.assert_allclose(b.X[:, :, : L.WDISS], a.X[:, :, : L.WDISS], atol=1e-9)
    T = b.extra["rotor_thrust"][1]
    np.testing.assert_allclose(T.sum(axis=2), b.f, rtol=1e-12)


def test_motor_lag_is_a_first_order_response():
    """τ_m = 0.05 s: after a step of the command the rotor thrust follows 1 − e^(−t/τ_m)."""
    from fleetform.sim.plant import step_plant

    hw = HardwareConfig(thrust_max=10.0, motor_time_constant=0.05, saturation="none")
    P = pack_hardware(np.zeros((1, L.NP)), [hw])
    P[0, L.P_M], P[0, L.P_G] = 1.0, 9.81
    P[0, L.P_J : L.P_J + 9] = P[0, L.P_JINV : L.P_JINV + 9] = np.eye(3).ravel()
    X = np.zeros((1, L.NX_HW))
    X[0, L.ROT : L.ROT + 9] = np.eye(3).ravel()
    U = np.array([[8.0, 0.0, 0.0, 0.0]])
    step_plant(X, P, U, np.zeros((1, 8)), 0.0, 1e-3, 100)
    np.testing.assert_allclose(X[0, L.X_ROTOR : L.X_ROTOR + 4], 2.0 * (1 - np.exp(-0.1 / 0.05)), rtol=1e-9)


@pytest.mark.parametrize("name", SETS)
def test_shipped_vehicle_sets_hover(name):
    body, hw = vehicle_set(name)
    hw.check_hover(body["mass"], 9.81)
    J = np.asarray(body["inertia"])
    assert np.all(np.linalg.eigvalsh(np.diag(J) if J.ndim == 1 else J) > 0)
    if hw.pwm is not None:
        assert hw.thrust_from_pwm(hw.pwm_from_thrust(0.5 * hw.limits()[1])) == pytest.approx(
            0.5 * hw.limits()[1]
        )


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        (
            {"pwm": (0, 100, 90), "pwm_thrust": (0, 1, 2)},
            "hardware.pwm: the PWM calibration must be strictly increasing",
        ),
        (
            {"pwm": (0, 100, 200), "pwm_thrust": (0, 1, 0.5)},
            r"hardware.pwm_thrust: .*monotonic\), got 1 then 0\.5 at entries 1, 2",
        ),
        ({"layout": "h"}, "hardware.layout"),
        ({"saturation": "scale"}, "hardware.saturation"),
        ({"arm": -0.1}, "hardware.arm"),
        ({"motor_time_constant": float("nan")}, "hardware.motor_time_constant"),
        ({"omega_max": 100.0}, "hardware.k_thrust"),
        ({"spin": (1, 1, 1, -1)}, "hardware.spin"),
    ],
)
def test_bad_hardware_is_refused_naming_the_field(kw, match):
    with pytest.raises(ParameterError, match=match):
        HardwareConfig(agent="uav1", **kw)


def test_rotor_limits_that_cannot_hover_are_refused_before_the_run():
    sc = appendix_a_saturation("clip")
    hw = dataclasses.replace(sc.agents[0].hardware, k_thrust=2e-7, omega_max=1500.0)  # 0.45 N per rotor
    bad = dataclasses.replace(sc, agents=(dataclasses.replace(sc.agents[0], hardware=hw),))
    with pytest.raises(ParameterError, match=r"agent 'uav1': hardware.thrust_max: the rotors cannot hover"):
        check(bad)


def test_the_rotors_must_lift_the_plant_mass_not_the_controllers():
    """robust.plant_mass is the simulated vehicle's: a plant the rotors cannot lift is refused
    before the run although the controller's params.mass hovers, and the rotors start at the
    plant's hover thrust (Σ T = m_plant g, which a 4 × 2 N vehicle carrying 1 kg cannot reach)."""
    sc = appendix_a_saturation("clip")
    a = sc.agents[0]
    lo, hi = a.hardware.limits()

    def with_plant(m):
        robust = RobustOptions(plant_mass=m, agent=a.name)
        return dataclasses.replace(sc, agents=(dataclasses.replace(a, robust=robust),))

    heavy = 4.0 * hi / a.params.g * 1.05  # 5 % above what the rotors lift
    assert 4.0 * hi > a.params.mass * a.params.g  # the controller's mass hovers
    with pytest.raises(
        ParameterError, match=r"agent 'uav1': hardware.thrust_max: .*cannot hover.* m_plant g / 4"
    ):
        check(with_plant(heavy))
    light = 0.5 * (4.0 * lo / a.params.g + a.params.mass)  # between T_min's floor and params.mass
    X0 = pack(with_plant(light))[0]
    assert X0[0, L.X_ROTOR : L.X_ROTOR + 4].sum() == pytest.approx(light * a.params.g, rel=1e-12)
    assert X0[0, L.X_ROTOR : L.X_ROTOR + 4].sum() != pytest.approx(a.params.mass * a.params.g, rel=1e-6)


def test_attitude_margin_warns_for_fast_gains_with_a_slow_motor():
    """The finding: fast attitude gains with a ~70 ms lag and a 100 Hz hold oscillate; slow ones do not."""
    J = 1.66e-5
    fast = attitude_margin(J, J * 40.0**2, 2 * 0.7 * 40.0 * J, 0.072, 0.01)
    slow = attitude_margin(J, J * 8.0**2, 2 * 0.7 * 8.0 * J, 0.072, 0.01)
    assert fast["rho"] > 1.0 and slow["rho"] < 1.0 and slow["gain_margin"] > 2.0
    sc = appendix_a_saturation("clip")
    a = sc.agents[0]
    hot = dataclasses.replace(a, hardware=dataclasses.replace(a.hardware, motor_time_constant=0.3))
    sc = dataclasses.replace(sc, agents=(hot,), integration=dataclasses.replace(sc.integration, hold=10))
    warn = check(sc)["warnings"]
    assert warn and "agent 'uav1'" in warn[0] and "motor_time_constant = 0.3" in warn[0]
    assert not check(appendix_a_saturation("clip"))["warnings"]


def test_keep_torque_keeps_attitude_control_where_clip_loses_it():
    """appendix-a-saturation-*: with clip the rotors sit at their limits (clipped one by one), so the
    commanded torque is not delivered and the attitude is lost; keep-torque lowers the collective
    thrust, delivers the torque and keeps the attitude error at the disturbance's small offset."""
    res = {m: run(appendix_a_saturation(m)) for m in ("clip", "keep-torque")}
    late = res["clip"].t > 0.5
    assert res["keep-torque"].att_err[late, 0].max() < 0.2
    assert res["clip"].att_err[late, 0].max() > 1.0
    e = {m: np.linalg.norm(r.rho_e[-1, 0]) for m, r in res.items()}
    assert e["keep-torque"] < 1.5 < 10.0 < e["clip"]
    T = res["clip"].extra["rotor_thrust"][1][late, 0]
    at_limit = np.isclose(T, 2.0) | np.isclose(T, 0.0, atol=1e-3)  # the 2 N limit or the floor
    assert np.mean(np.any(at_limit, axis=1)) > 0.5  # clip keeps rotors at their limits


def _ardrone_gains_case(K_nu: float, duration: float = 6.0):
    """The audit's set-up: the ardrone2 set (70 ms motor lag) under a 100 Hz hold, an attitude loop
    at ω_n = 14 rad/s, ζ = 0.7 about x (κ = J_x ω_n²/1.9 with k_s = (1.1, 1, 0.9)), k_ρ = 2 and
    K_ν = ``K_nu``; started 0.1 m off in x with 0.05 rad of roll, rotors unlimited."""
    from fleetform.sim.model import Disturbance, InitialState
    from fleetform.vehicles.params import QuadrotorGains

    sc = appendix_a_saturation("clip", duration=duration, payload=0.0)
    a = sc.agents[0]
    J = np.diag(a.params.inertia)
    wn = 14.0
    gains = QuadrotorGains(k_rho=2.0, K_nu=K_nu * np.eye(3), kappa=J[0] * wn**2 / 1.9, k_s=(1.1, 1.0, 0.9),
                           K_omega=2 * 0.7 * wn * J, agent="uav1")  # fmt: skip
    hw = dataclasses.replace(a.hardware, saturation="none", thrust_max=50.0)
    a = dataclasses.replace(a, gains=gains, hardware=hw, disturbance=Disturbance(),
                            initial=InitialState(rho=(0.1, 0.0, 0.0), rpy=(0.05, 0.0, 0.0)))  # fmt: skip
    integ = dataclasses.replace(sc.integration, allow_thrust_margin=True, control="zoh", hold=10,
                                duration=duration, record_every=50)  # fmt: skip
    return dataclasses.replace(sc, agents=(a,), integration=integ)


def test_attitude_margin_includes_the_position_loops_feed_forward():
    """The audit finding: the exact ω_d, ω̇_d feed-forward stiffens the tilt loop to k + d K_ν + J k_ρ,
    so with K_ν = 4 the ardrone2's 70 ms lag makes the roll loop oscillate (the flight's attitude
    error grows) while the attitude loop alone has ρ < 1 and a gain margin above 2; with K_ν = 0.5 it
    converges. check warns for the first (naming K_ν) and not for the second, and the runs agree."""
    fast, slow = _ardrone_gains_case(4.0), _ardrone_gains_case(0.5)
    a = fast.agents[0]
    Jx, k, d = a.params.inertia[0][0], a.gains.kappa * 1.9, a.gains.K_omega[0][0]
    alone = attitude_margin(Jx, k, d, 0.07, 0.01)
    assert alone["rho"] < 1.0 and alone["gain_margin"] > 2.0  # what the old check looked at
    assert attitude_margin(Jx, k, d, 0.07, 0.01, k_rho=2.0, K_nu=4.0)["rho"] > 1.0
    warn = check(fast)["warnings"]
    assert any("axis x" in w and "is unstable" in w and "gains.K_nu[1,1] = 4" in w for w in warn), warn
    assert all("agent 'uav1'" in w and "motor_time_constant = 0.07" in w for w in warn)
    assert not check(slow)["warnings"]
    grew = {}
    for name, sc in (("fast", fast), ("slow", slow)):
        r = run(sc)
        e = r.att_err[:, 0]
        grew[name] = e[r.t >= 5.0].max() / e[r.t <= 1.0].max()
    assert grew["fast"] > 2.0 and grew["slow"] < 0.1, grew


@pytest.mark.parametrize(("wn", "k_rho", "K_nu"), [(14.0, 2.0, 4.0), (14.0, 2.0, 0.5), (3.0, 20.0, 9.0)])
def test_exact_feed_forward_separates_the_loops_without_lag(wn, k_rho, K_nu):
    """Without motor lag and for a short hold the exact feed-forward makes the tilt error obey
    J ë + d ė + k e = 0 and the position error ë = u: the slowest rate of the sampled loop is that of
    s² + K_ν s + k_ρ or of J s² + d s + k, whichever is slower (a check of the 4-state model)."""
    J = 2.237568e-3
    k, d, T = J * wn**2, 2 * 0.7 * wn * J, 1e-5
    rho = attitude_margin(J, k, d, 0.0, T, k_rho=k_rho, K_nu=K_nu)["rho"]
    slowest = max(np.roots([1.0, K_nu, k_rho]).real.max(), np.roots([J, d, k]).real.max())
    assert np.log(rho) / T == pytest.approx(slowest, rel=1e-4)


def test_a_measured_run_is_checked_at_its_own_control_period():
    """With [sensing] the controller is held for 1/control_rate_hz (sim/measured.py), not for
    integration.dt · hold: the hardware check linearises at that period. The saturation study's
    vehicle is stable at the 1.25 ms of its plain run and unstable at 20 Hz."""
    from fleetform.scenarios.appendix_a import appendix_a_pair

    sc = appendix_a_saturation("clip")
    assert not check(sc)["warnings"]
    slow = dataclasses.replace(appendix_a_pair("observer").sensing, control_rate_hz=20.0)
    warn = check(dataclasses.replace(sc, sensing=slow))["warnings"]
    assert warn and all("the control period 0.05 s" in w for w in warn), warn
