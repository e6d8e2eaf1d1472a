"""Bad input is rejected before any work with a one-line ParameterError that names the field, the
agent and the value: references that stop (v_r ≤ 0), heading singularities, wheel geometry and
limits, gains, the coupling graph (the same checks as for quadrotors), signals, settings."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fleetform.coupling.graph import Coupling, Edge
from fleetform.errors import ParameterError
from fleetform.reference import signals as sig
from fleetform.scenarios.unicycle import thesis_34
from fleetform.unicycle.model import (
    InitialErrors,
    InitialState,
    PlanarFormation,
    UnicycleController,
    UnicycleGains,
    UnicycleIntegration,
    UnicycleParams,
)
from fleetform.unicycle.run import check, run


def _rejects(sc, *needles):
    with pytest.raises(ParameterError) as exc:
        check(sc)
    msg = str(exc.value)
    assert "\n" not in msg
    for n in needles:
        assert n in msg, msg
    return msg


def _agent(sc, k=0, **changes):
    agents = list(sc.agents)
    agents[k] = dataclasses.replace(agents[k], **changes)
    return dataclasses.replace(sc, agents=tuple(agents))


def test_reference_that_stops_is_rejected():
    """v_r ≤ 0 somewhere on the horizon: a back-and-forth formation (ρ_f = [sin t, 0], R_f = I)
    stops at t = π/2; flatness (3.13)–(3.15) needs v_r > 0."""
    sc = thesis_34(duration=3.0)
    f = PlanarFormation(rho_f=sig.sinusoid([1.0, 0.0], [1.0, 0.0], [0.0, 0.0]), psi=sig.scalar_constant(0.0))
    msg = _rejects(
        dataclasses.replace(sc, formation=f), "agent 'r1'", "reference", "v_r", "formation.v_min", "t = 1.57"
    )
    assert "heading singularity" in msg


def test_reference_at_rest_is_rejected():
    """A rest-to-rest move (v_r = 0 at both ends) and a constant formation are rejected."""
    sc = thesis_34(duration=3.0)
    seg = PlanarFormation(rho_f=sig.segment([0.0, 0.0], [2.0, 1.0], 0.0, 3.0), psi=sig.scalar_constant(0.0))
    _rejects(dataclasses.replace(sc, formation=seg), "v_r = 0", "t = 0 s")
    still = PlanarFormation(rho_f=sig.constant([1.0, 2.0]), psi=sig.scalar_constant(0.3))
    _rejects(dataclasses.replace(sc, formation=still), "v_r = 0")


def test_reference_slower_than_v_min_is_rejected():
    sc = thesis_34(duration=3.0)
    f = dataclasses.replace(sc.formation, v_min=1.0)  # r1's reference runs at 0.8 m/s
    _rejects(dataclasses.replace(sc, formation=f), "agent 'r1'", "v_r = 0.8", "formation.v_min = 1")


def test_heading_singularity_of_the_initial_state():
    """An initial velocity error that cancels the reference velocity leaves the heading undefined
    (no side slip (3.4)); the backstepping realisation is singular at v = 0; offaxle is not."""
    sc = thesis_34(duration=2.0)
    from fleetform.unicycle.control import plan, reference

    _, _, R_f, ref = reference(plan(sc), 0.0)
    nu = np.conj(R_f[0]) * ref.rho[1][1]  # ν_e = R_fᵀ ρ̇_r: ρ̇ = 0
    bad = InitialErrors(rho_e=(-5.0, -2.0), nu_e=(nu.real, nu.imag))
    _rejects(_agent(sc, 1, initial=bad), "agent 'r2'", "initial.nu_e", "heading singularity")
    at_rest = InitialState(rho=(6.0, 2.0), phi=0.3, v=0.0, omega=0.0)
    _rejects(_agent(sc, 0, initial=at_rest), "agent 'r1'", "initial.v", "|v| = 0", "singular")
    ok = dataclasses.replace(_agent(sc, 0, initial=at_rest), controller=UnicycleController("offaxle"))
    assert check(ok)["realisation"] == "offaxle"


@pytest.mark.parametrize("field", ["wheel_base", "mass", "inertia", "wheel_radius", "wheel_force_max"])
@pytest.mark.parametrize("value", [0.0, -0.5, math.nan, math.inf])
def test_bad_physical_parameters(field, value):
    with pytest.raises(ParameterError) as exc:
        UnicycleParams(**{field: value}, agent="r7")
    msg = str(exc.value)
    assert f"agent 'r7': params.{field}" in msg and "\n" not in msg
    assert ("> 0" in msg or "finite" in msg) and (repr(value) in msg or str(value) in msg)


def test_wheel_base_through_the_scenario():
    """dataclasses.replace (as ``--set`` does) revalidates; check() names the agent even when the
    parameters were built without one."""
    sc = thesis_34()
    with pytest.raises(ParameterError, match=r"agent 'r1': params\.wheel_base: must be > 0, got -0\.1"):
        dataclasses.replace(sc.agents[0].params, wheel_base=-0.1)
    anon = object.__new__(UnicycleParams)  # bypass __post_init__, as a deserializer might
    for k, v in dict(
        mass=1.0, inertia=1.0, wheel_base=0.0, wheel_radius=0.1, wheel_force_max=10.0, agent=None
    ).items():
        object.__setattr__(anon, k, v)
    _rejects(_agent(sc, 1, params=anon), "agent 'r2': params.wheel_base", "got 0.0")


@pytest.mark.parametrize(
    ("changes", "needle"),
    [
        (dict(k_rho=0.0), "gains.k_rho: must be > 0"),
        (dict(k_rho=np.eye(2)), "gains.k_rho: must be one number"),
        (dict(K_nu=np.array([[1.0, 2.0], [2.0, 1.0]])), "gains.K_nu: must be positive definite"),
        (dict(K_nu=np.array([[1.0, 0.5], [0.0, 1.0]])), "gains.K_nu: must be symmetric"),
        (dict(K_nu=np.eye(3)), "gains.K_nu: must be a scalar, 2 values or 2×2"),
        (dict(c_R=-1.0), "gains.c_R: must be > 0"),
        (dict(c_omega=0.0), "gains.c_omega: must be > 0"),
        (dict(p=0.5), "gains.p: saturation order must be ≥ 1"),
    ],
)
def test_bad_gains(changes, needle):
    with pytest.raises(ParameterError) as exc:
        UnicycleGains(agent="r1", **changes)
    assert "agent 'r1'" in str(exc.value) and needle in str(exc.value)


@pytest.mark.parametrize(
    ("coupling", "needle"),
    [
        (Coupling("consensus", (Edge("r1", "r9", 1.0),)), "unknown agent 'r9'"),
        (Coupling("consensus", (Edge("r1", "r1", 1.0),)), "self loop on agent 'r1'"),
        (Coupling("consensus", (Edge("r1", "r2", -1.0),)), "k_rho: must be ≥ 0"),
        (Coupling("consensus", (Edge("r1", "r2", 1.0), Edge("r2", "r1", 2.0))), "asymmetric weights"),
        (Coupling("consensus", (Edge("r1", "r2", 1.0), Edge("r2", "r1", 1.0))), "duplicate"),
        (Coupling("magic", ()), "coupling.law: unknown law 'magic'"),
        (
            Coupling("thesis", (Edge("r1", "r2", 0.5),)),
            "K̃_rho = I − L is singular",
        ),  # λ(L) = 1 (both K̃; K̃_rho named first)
        (Coupling("thesis", (Edge("r1", "r2", 0.5 + 1e-9),)), "ill-conditioned"),
        (Coupling("thesis", (Edge("r1", "r2", math.nan),)), "must be finite"),
    ],
)
def test_bad_graph_same_checks_as_quadrotors(coupling, needle):
    _rejects(dataclasses.replace(thesis_34(duration=1.0), coupling=coupling), needle)


def test_consensus_needs_equal_saturation_orders_on_an_edge():
    sc = thesis_34(duration=1.0)
    sc = _agent(sc, 1, gains=dataclasses.replace(sc.agents[1].gains, p=2.0))
    _rejects(sc, "coupling.edges", "edge (r1, r2)", "gains.p", "1.0 and 2.0")


def test_bad_signals_and_shapes():
    sc = thesis_34(duration=1.0)
    _rejects(
        _agent(sc, 0, shape=sig.constant((0.0, 0.1, 0.0))), "agent 'r1': shape: must have 2 components, got 3"
    )
    rough = sig.segment([0.0, 0.0], [0.1, 0.0], 0.2, 0.8, k=2)
    _rejects(_agent(sc, 1, shape=rough), "agent 'r2': shape", "only C^2, C^4 is required")
    f = dataclasses.replace(sc.formation, psi=sig.constant((0.0, 1.0)))
    _rejects(dataclasses.replace(sc, formation=f), "formation.psi: must have 1 component, got 2")
    f = dataclasses.replace(sc.formation, rho_f=sig.thesis_487a())
    _rejects(dataclasses.replace(sc, formation=f), "formation.rho_f: must have 2 components, got 3")
    f = dataclasses.replace(sc.formation, min_separation=-1.0)
    _rejects(dataclasses.replace(sc, formation=f), "formation.min_separation", "got -1.0")
    f = dataclasses.replace(sc.formation, min_separation=0.5)  # the references are 0.4 m apart
    _rejects(dataclasses.replace(sc, formation=f), "within 0.4 m", "formation.min_separation = 0.5")


def test_infeasible_reference_for_the_wheels():
    """A reference whose own f_r = m v̇_r needs more than the wheels can give is rejected."""
    sc = thesis_34(duration=4.0, wheel_force_max=0.2)
    f = PlanarFormation(
        rho_f=sig.polynomial([[1.0, 0.0], [1.0, 0.5], [0.3, 0.0]]), psi=sig.scalar_constant(0.0)
    )
    _rejects(
        dataclasses.replace(sc, formation=f),
        "agent 'r1': reference: needs a wheel force",
        "params.wheel_force_max = 0.2",
    )


def test_bad_settings():
    sc = thesis_34(duration=1.0)
    for changes, needle in (
        (dict(dt=0.0), "integration.dt: must be finite and > 0, got 0.0"),
        (dict(duration=1e-4), "integration.duration: must be ≥ dt"),
        (dict(record_every=0), "integration.record_every: must be an integer ≥ 1, got 0"),
        (dict(on_wheel_saturation="ignore"), "integration.on_wheel_saturation"),
        (dict(v_eps=-1.0), "integration.v_eps"),
    ):
        _rejects(dataclasses.replace(sc, integration=UnicycleIntegration(**changes)), needle)
    with pytest.raises(ParameterError, match="controller.realisation: unknown 'magic'"):
        UnicycleController("magic")
    with pytest.raises(
        ParameterError, match=r"controller.offaxle_distance: must be a finite number > 0 \(m\), got 0"
    ):
        UnicycleController("offaxle", 0)
    _rejects(dataclasses.replace(sc, agents=()), "agents: at least one robot")
    _rejects(dataclasses.replace(sc, agents=(sc.agents[0], sc.agents[0])), "duplicate agent names ['r1']")
    _rejects(
        _agent(sc, 0, initial=InitialErrors(rho_e=(1.0, 2.0, 3.0))),
        "agent 'r1': initial.rho_e: must be 2 values",
    )
    _rejects(_agent(sc, 0, initial=InitialState(phi=math.nan)), "agent 'r1': initial.phi: must be finite")


def test_nothing_runs_on_bad_input(monkeypatch):
    """run() checks first: the integrator is never reached."""
    import fleetform.unicycle.run as R

    called = []
    monkeypatch.setattr(R, "integrate", lambda *a, **k: called.append(1))
    with pytest.raises(ParameterError):
        run(
            dataclasses.replace(
                thesis_34(duration=1.0), coupling=Coupling("thesis", (Edge("r1", "r2", 0.5),))
            )
        )
    assert not called


def test_set_overrides_are_validated():
    """The registry's KEY=VALUE overrides (``--set``) apply to unicycle scenarios and revalidate."""
    from fleetform.scenarios import registry

    sc = registry.override(thesis_34(), ["integration.duration=2.0", "controller.realisation=offaxle",
                                         "agents.r2.gains.k_rho=3"])  # fmt: skip
    assert (
        sc.integration.duration == 2.0
        and sc.controller.realisation == "offaxle"
        and sc.agents[1].gains.k_rho == 3.0
    )
    check(sc)
    with pytest.raises(
        ParameterError,
        match=r"--set agents.r1.params.wheel_base: agent 'r1': params.wheel_base: must be > 0, got 0.0",
    ):
        registry.override(thesis_34(), ["agents.r1.params.wheel_base=0"])
    bad = registry.override(thesis_34(), ["formation.v_min=2.0"])
    _rejects(bad, "formation.v_min = 2")
