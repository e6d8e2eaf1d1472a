"""Numerical trouble during a run stops it with a diagnosis (time, agent, quantity) and keeps the
partial result."""

from __future__ import annotations

import dataclasses

import numpy as np

from conftest import scenario
from fleetform.sim.model import Agent, Disturbance, InitialState
from fleetform.sim.run import reference_state, run
from fleetform.vehicles import layout as L
from fleetform.vehicles.params import QuadrotorGains, QuadrotorParams


def _hover_agent(name, disturbance, gains=None, f_min=1e-6):
    """An agent hovering on a constant reference, with a disturbance."""
    return Agent(name, gains=gains or QuadrotorGains(agent=name), params=QuadrotorParams(f_min=f_min, agent=name),
                 disturbance=disturbance)  # fmt: skip


def _start_on_reference(sc):
    X = reference_state(sc)
    agents = tuple(
        dataclasses.replace(
            a,
            initial=InitialState(
                rho=tuple(x[0:3]), nu=tuple(x[3:6]), R=x[6:15].reshape(3, 3), omega=tuple(x[15:18])
            ),
        )  # fmt: skip
        for a, x in zip(sc.agents, X, strict=True)
    )
    return dataclasses.replace(sc, agents=agents)


def _run(agents, duration=5.0, **integ):
    from fleetform.sim.model import Formation

    sc = scenario(
        agents, duration=duration, formation=Formation(), record_every=10, allow_thrust_margin=True, **integ
    )
    return run(_start_on_reference(sc))


def _assert_partial(res, code, agent, after):
    assert not res.ok
    assert res.fault["code"] == code, res.fault
    assert res.fault["agent"] == agent
    assert res.fault["time"] > after
    assert len(res.t) > 10 and res.t[-1] <= res.fault["time"] + 1e-12
    assert np.all(np.isfinite(res.X[:-1]))


def test_divergence_stops_the_run():
    push = Disturbance(force=(20.0, 0.0, 0.0), t_on=0.2)
    res = _run([_hover_agent("calm", None), _hover_agent("pushed", push)], e_max=5.0)
    _assert_partial(res, L.FAULT_DIVERGED, "pushed", 0.2)


def test_low_thrust_stops_the_run():
    lift = Disturbance(force=(0.0, 0.0, -15.0), t_on=0.5)
    res = _run([_hover_agent("q", lift, gains=QuadrotorGains(k_rho=3.0), f_min=9.0)])
    _assert_partial(res, L.FAULT_THRUST, "q", 0.5)
    assert "thrust" in res.fault["what"]


def test_desired_thrust_pointing_up_stops_the_run():
    """f_d3 → −1: strong gains demand a downward thrust vector, where R_d (4.26) is singular."""
    lift = Disturbance(force=(0.0, 0.0, -40.0), t_on=0.5)
    res = _run([_hover_agent("q", lift, gains=QuadrotorGains(k_rho=30.0, K_nu=1.0), f_min=0.0)])
    assert res.fault["code"] in (L.FAULT_FD3, L.FAULT_THRUST), res.fault
    _assert_partial(res, res.fault["code"], "q", 0.5)


def test_non_finite_state_stops_the_run():
    kick = Disturbance(torque=(1e300, 0.0, 0.0), t_on=0.3)
    res = _run([_hover_agent("a", None), _hover_agent("b", kick)], e_max=1e300)
    assert res.fault["code"] in (L.FAULT_NAN, L.FAULT_THRUST, L.FAULT_FD3), res.fault
    _assert_partial(res, res.fault["code"], "b", 0.3)


def test_divergence_is_noticed_at_the_step_it_happens_with_a_held_controller():
    """With a controller period of 50 steps the state is still checked after every step: the run
    stops at the first step whose position error exceeds e_max, not at the next controller step."""
    push = Disturbance(force=(20.0, 0.0, 0.0), t_on=0.2)
    res = _run([_hover_agent("calm", None), _hover_agent("pushed", push)], e_max=5.0, hold=50)
    _assert_partial(res, L.FAULT_DIVERGED, "pushed", 0.2)
    rho_r = reference_state(res.scenario, 0.0)[1, L.RHO : L.RHO + 3]  # constant reference (hover)
    err = np.linalg.norm(res.X[:, 1, L.RHO : L.RHO + 3] - rho_r, axis=1)
    # records every 10 steps plus the faulted sample: the last regular record is below the limit, the
    # faulted sample is beyond it, and the fault is less than 10 steps after that record
    assert err[-1] >= 5.0 > err[-2]
    dt = res.scenario.integration.dt
    assert res.fault["time"] - res.t[-2] < 10 * dt + 1e-12
    step = res.fault["step"]
    # the error one step before the fault was still below the limit: rerun up to that step
    short = _run(
        [_hover_agent("calm", None), _hover_agent("pushed", push)],
        duration=(step - 1) * dt, e_max=5.0, hold=50,
    )  # fmt: skip
    assert short.ok
    assert np.linalg.norm(short.X[-1, 1, L.RHO : L.RHO + 3] - rho_r) < 5.0
