"""Bad input is rejected before any work starts, with a message naming the field, the agent and
the value."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from conftest import scenario
from fleetform.reference import signals as sig
from fleetform.sim.model import Agent, Formation, InitialState, Integration
from fleetform.sim.run import check, run
from fleetform.vehicles.params import ParameterError, QuadrotorGains, QuadrotorParams


@pytest.mark.parametrize(
    ("kwargs", "field", "value"),
    [
        ({"mass": 0.0}, "mass", "0.0"),
        ({"mass": -1.0}, "mass", "-1.0"),
        ({"mass": math.nan}, "mass", "nan"),
        ({"inertia": [[1, 0.2, 0], [0, 1, 0], [0, 0, 1]]}, "inertia", "symmetric"),
        ({"inertia": [1.0, -0.1, 1.0]}, "inertia", "-0.1"),
        ({"inertia": [[1, 0, 0], [0, 1, 0], [0, 0, np.inf]]}, "inertia", "inf"),
        ({"g": 0.0}, "g", "0.0"),
    ],
)
def test_bad_vehicle_parameters(kwargs, field, value):
    with pytest.raises(ParameterError) as e:
        QuadrotorParams(agent="uav3", **kwargs)
    msg = str(e.value)
    assert "uav3" in msg and field in msg and value in msg, msg


@pytest.mark.parametrize(
    ("kwargs", "field", "value"),
    [
        ({"k_s": (1.0, 1.0, 2.0)}, "k_s", "distinct"),
        ({"k_s": (1.0, -2.0, 3.0)}, "k_s", "-2.0"),
        ({"k_s": (1.0, 2.0)}, "k_s", "3 values"),
        ({"kappa": 0.0}, "kappa", "0.0"),
        ({"kappa": -0.5}, "kappa", "-0.5"),
        ({"k_rho": -1.0}, "k_rho", "-1.0"),
        ({"K_omega": [1.0, 0.0, 1.0]}, "K_omega", "positive definite"),
        ({"K_nu": [[1, 2, 0], [2, 1, 0], [0, 0, 1]]}, "K_nu", "positive definite"),
        ({"K_nu": [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]}, "K_nu", "symmetric"),
        ({"p": 0.5}, "p", "0.5"),
        ({"p": math.inf}, "p", "inf"),
    ],
)
def test_bad_gains(kwargs, field, value):
    with pytest.raises(ParameterError) as e:
        QuadrotorGains(agent="uav2", **kwargs)
    msg = str(e.value)
    assert "uav2" in msg and field in msg and value in msg, msg


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"dt": 0.0}, "integration.dt"),
        ({"dt": -1e-3}, "integration.dt"),
        ({"dt": math.nan}, "integration.dt"),
        ({"dt": math.inf}, "integration.dt"),
        ({"duration": -1.0}, "integration.duration"),
        ({"control": "sometimes"}, "integration.control"),
        ({"hold": 0}, "integration.hold"),
    ],
)
def test_bad_integration_settings(kwargs, field):
    sc = scenario([Agent("a")], duration=1.0)
    sc = dataclasses.replace(sc, integration=dataclasses.replace(Integration(duration=1.0), **kwargs))
    with pytest.raises(ParameterError, match=field.replace(".", r"\.")):
        run(sc)


def test_nan_in_initial_state_names_agent_and_field():
    sc = scenario([Agent("a"), Agent("b", initial=InitialState(nu=(0.0, math.nan, 0.0)))])
    with pytest.raises(ParameterError) as e:
        check(sc)
    assert "'b'" in str(e.value) and "initial.nu" in str(e.value) and "nan" in str(e.value)


def test_duplicate_agent_names():
    with pytest.raises(ParameterError, match="duplicate"):
        check(scenario([Agent("a"), Agent("a")]))


def test_free_fall_reference_is_rejected():
    """ρ_f = ½ g t² e3: f_r = m‖g e3 − ρ̈_r‖ = 0 (free fall)."""
    form = Formation(rho_f=sig.polynomial([[0, 0, 0], [0, 0, 0], [0, 0, 9.81 / 2]]))
    with pytest.raises(ParameterError) as e:
        check(scenario([Agent("q1")], formation=form))
    assert "'q1'" in str(e.value) and "f_r" in str(e.value) and "infeasible" in str(e.value)


def test_minimal_tilt_singularity_is_rejected():
    """A reference accelerating downward faster than g needs r = R_r e3 = −e3 (4.49) singular."""
    form = Formation(rho_f=sig.sinusoid((0.0, 0.0, 3.0), (0.0, 0.0, 3.0), (0.0, 0.0, 0.0)))
    with pytest.raises(ParameterError) as e:
        check(scenario([Agent("q1")], formation=form))
    msg = str(e.value)
    assert "'q1'" in msg and ("r3" in msg or "f_r" in msg), msg


def test_rough_trajectory_is_rejected():
    form = Formation(rho_f=sig.segment((0, 0, 0), (3, 0, 0), 0.0, 2.0, k=2))
    with pytest.raises(ParameterError, match=r"formation\.rho_f.*C\^2.*C\^4"):
        check(scenario([Agent("q1")], formation=form))
    shape = sig.segment((0, 0, 0), (0, 1, 0), 0.0, 1.0, k=3)
    with pytest.raises(ParameterError, match=r"'q2'.*shape.*C\^3"):
        check(scenario([Agent("q2", shape=shape)]))


def test_thrust_margin_violation_is_rejected_unless_overridden():
    g = QuadrotorGains(k_rho=8.0, K_nu=4.0, agent="q1")
    sc = scenario([Agent("q1", gains=g)])
    with pytest.raises(ParameterError, match=r"'q1'.*k_rho.*exceeds f_r\^min"):
        check(sc)
    sc = dataclasses.replace(sc, integration=dataclasses.replace(sc.integration, allow_thrust_margin=True))
    assert check(sc)["thrust_bound"][0] == pytest.approx(12.0)
