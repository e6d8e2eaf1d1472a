"""Integral action in the position loop (issue 13, docs/robust.md): zero steady offset under a
constant force and under a mass error, a bounded integrator under saturation, exact ω_d/ω̇_d and a
non-increasing attitude Lyapunov function with the integrator on, and bit-identical runs when off."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from conftest import (
    assert_attitude_energy_balance,
    defects_away_from,
    omega_d_defects,
    random_agents,
    scenario,
)
from fleetform.analysis.mass import mass_from_estimate
from fleetform.control.robust import RobustOptions
from fleetform.errors import ParameterError
from fleetform.scenarios.robust import WIND_T_ON, robust_mass_error, robust_wind
from fleetform.scenarios.thesis import thesis_single
from fleetform.sim.model import InitialState
from fleetform.sim.run import controller_snapshot, run
from fleetform.vehicles import layout as L


def offset_and_drift(res, last=10.0):
    """(largest ‖ρ − ρ_r‖ over the last ``last`` s, its mean rate over that window in m/s)."""
    e = np.linalg.norm(res.rho_e[:, 0], axis=1)
    k = res.t >= res.t[-1] - last
    return float(e[k].max()), float((e[k][-1] - e[k][0]) / last)


@pytest.mark.parametrize("build", [robust_wind, robust_mass_error], ids=["wind", "mass-error"])
def test_integral_action_removes_the_steady_offset(build):
    """With integral action the offset settles below 1 cm and does not drift; without it (k_i = 0,
    the thesis controller) the same run keeps a large offset or drifts away."""
    res = run(build())
    assert res.ok, res.fault
    offset, drift = offset_and_drift(res)
    print(f"\n{build.__name__}: integral on: offset {offset * 100:.3g} cm, drift {drift * 1e3:.3g} mm/s")
    assert offset < 0.01
    assert abs(drift) < 1e-4
    base = run(build(k_i=0.0))
    b_off, b_drift = offset_and_drift(base) if base.ok else (np.inf, np.inf)
    print(f"{build.__name__}: thesis: offset {b_off:.3g} m, drift {b_drift:.3g} m/s, fault {base.fault}")
    assert b_off > 0.3


def test_wind_estimate_equals_the_push():
    """In steady state the estimated disturbance force m D̂ equals the 0.6 N push (the controller's
    model is then the plant)."""
    sc = robust_wind()
    res = run(sc)
    _, _, S, code = controller_snapshot(sc, res.X[-1], float(res.t[-1]))
    assert code == 0
    F_hat = sc.agents[0].params.mass * S[0, L.S_DHAT : L.S_DHAT + 3]
    np.testing.assert_allclose(F_hat, (0.0, 0.6, 0.0), atol=2e-3)


def test_integrator_stays_bounded_under_saturation():
    """Started 40 m from its reference (σ saturated for seconds), the integrator never leaves
    ‖ξ‖ ≤ ξ_max + band (anti-windup), and the agent still converges."""
    sc = robust_wind(duration=120.0)
    a = sc.agents[0]
    opts = dataclasses.replace(a.robust, xi_max=2.0, xi_band=0.5)
    far = InitialState(rho=(0.0, 40.0, -1.0), nu=(0.5, 0.0, 0.0))
    sc = dataclasses.replace(sc, agents=(dataclasses.replace(a, robust=opts, initial=far),))
    res = run(sc)
    assert res.ok, res.fault
    xi = np.linalg.norm(res.X[:, 0, L.X_XI : L.X_XI + 3], axis=1)
    print(f"\nmax ‖ξ‖ = {xi.max():.4g} (bound {opts.xi_max + opts.xi_band})")
    assert xi.max() > opts.xi_max  # the anti-windup band was reached: the check is not vacuous
    assert xi.max() <= opts.xi_max + opts.xi_band + 1e-6
    assert offset_and_drift(res)[0] < 0.01


def _integrating(agents, k_i=0.3, xi_max=0.3):
    """Integrating agents whose plant is the controller's model (it feels the estimate m D̂)."""
    opts = dict(k_i=k_i, gamma=1.0, xi_max=xi_max, xi_band=0.2, plant_feels_estimate=True)
    return [dataclasses.replace(a, robust=RobustOptions(**opts, agent=a.name)) for a in agents]


def test_omega_d_exact_with_integral_action():
    """ω_d and ω̇_d match 4th-order finite differences of the recorded f_d and ω_d along a closed
    loop whose integrator moves and enters its anti-windup band. ψ is C¹, so ξ⃛ and the third
    derivative of f_d jump where ‖ξ‖ crosses ξ_max: the 4th-order stencil is O(dt²) there, and
    the few samples next to a crossing are left out."""
    rng = np.random.default_rng(4)
    agents = _integrating(random_agents(rng, 3, inertia=(0.5, 1.5)))
    dt = 1e-3
    res = run(scenario(agents, duration=1.0, dt=dt, control="continuous", record_every=1))
    assert res.ok, res.fault
    xi = np.linalg.norm(res.X[:, :, L.X_XI : L.X_XI + 3], axis=2)
    assert xi.max() > 0.3  # the anti-windup branch is exercised
    inside = xi > 0.3
    cross = sorted(set(np.nonzero(np.any(np.diff(inside, axis=0), axis=1))[0].tolist()))
    assert len(cross) < 10
    d_om, d_omd = defects_away_from(res, dt, cross)
    omdd = res.A[:, :, L.A_OMDD : L.A_OMDD + 3]
    assert d_om / (1.0 + np.abs(res.omega_d).max()) < 1e-7
    assert d_omd / (1.0 + np.abs(omdd).max()) < 1e-7
    # negative control: a plant without the estimated force is not the model, and the check sees it
    plain = [
        dataclasses.replace(a, robust=dataclasses.replace(a.robust, plant_feels_estimate=False))
        for a in agents
    ]
    res = run(scenario(plain, duration=1.0, dt=dt, control="continuous", record_every=1))
    assert omega_d_defects(res, dt)[0] > 1e-4


def test_no_steady_attitude_error_under_wind():
    """With the estimate in the model, the steady attitude error under the push vanishes (the
    thesis controller keeps one: issue 3 measured 0.044 rad at 0.3 N)."""
    res = run(robust_wind())
    k = res.t >= res.t[-1] - 10.0
    assert float(res.att_err[k].max()) < 1e-5
    thesis = run(robust_wind(k_i=0.0, duration=30.0))
    assert float(thesis.att_err[-1].max()) > 1e-2


def test_attitude_lyapunov_non_increasing_with_integral_action():
    rng = np.random.default_rng(7)
    agents = _integrating(random_agents(rng, 4, inertia=(0.5, 1.5)))
    res = run(scenario(agents, duration=3.0, control="continuous", record_every=1))
    assert_attitude_energy_balance(res)


def test_off_is_bit_identical():
    """Options present but off keep NX = 19 and the arrays of the thesis run bit for bit; an agent
    without integral action beside one with it runs exactly as alone."""
    base = run(thesis_single(duration=3.0))
    sc = thesis_single(duration=3.0)
    off = dataclasses.replace(
        sc, agents=(dataclasses.replace(sc.agents[0], robust=RobustOptions(agent="uav1")),)
    )
    res = run(off)
    assert res.X.shape[2] == L.NX
    for name in ("X", "U", "A", "S"):
        assert np.array_equal(getattr(base, name), getattr(res, name)), name
    a = sc.agents[0]
    b = dataclasses.replace(a, name="uav2", robust=RobustOptions(k_i=0.5, agent="uav2"))
    pair = run(
        dataclasses.replace(
            sc, agents=(a, b), formation=dataclasses.replace(sc.formation, min_separation=0.0)
        )
    )
    assert pair.X.shape[2] == L.NX_ROBUST
    assert np.array_equal(pair.X[:, 0, : L.NX], base.X[:, 0])
    assert np.array_equal(pair.X[:, 0, L.NX :], np.zeros_like(pair.X[:, 0, L.NX :]))
    assert np.array_equal(pair.U[:, 0], base.U[:, 0])
    assert not np.array_equal(pair.X[:, 1, : L.NX], base.X[:, 0])  # the integrating agent differs


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("xi_max", 0.0, r"agent 'q': robust.xi_max: integrator bound must be > 0, got 0.0"),
        ("xi_band", -1.0, r"agent 'q': robust.xi_band: integrator bound must be > 0, got -1.0"),
        ("k_i", -0.1, r"agent 'q': robust.k_i: must be ≥ 0"),
        ("thrust_alignment", 0.5, r"agent 'q': robust.thrust_alignment: must be 0 \(off\) or ≥ 1"),
        ("plant_mass", 0.0, r"agent 'q': robust.plant_mass: must be > 0"),
        ("xi_max", float("nan"), r"agent 'q': robust.xi_max: must be finite"),
    ],
)
def test_bad_options_are_rejected(field, value, match):
    with pytest.raises(ParameterError, match=match):
        RobustOptions(**{field: value}, agent="q")


def test_thrust_bound_counts_the_estimate():
    """The sufficient thrust condition grows by m k_i (‖D̂‖ < k_i): too large a k_i is refused."""
    sc = robust_wind()
    a = sc.agents[0]
    big = dataclasses.replace(a, robust=dataclasses.replace(a.robust, k_i=9.0))
    with pytest.raises(ParameterError, match="agent 'uav1': gains:"):
        run(dataclasses.replace(sc, agents=(big,)))


def test_wind_starts_when_the_scenario_says():
    res = run(robust_wind(duration=6.0))
    e = np.linalg.norm(res.rho_e[:, 0], axis=1)
    assert e[res.t < WIND_T_ON].max() < 1e-9 < e[-1]


@pytest.mark.parametrize("build", [robust_mass_error, robust_wind], ids=["mass-error", "wind"])
def test_mass_estimate_from_the_integrator(build):
    """At the end of robust-mass-error the integrator's estimate gives the plant's 1 kg (the
    controller believes 0.8 kg); under the horizontal 0.6 N push of robust-wind (no mass error) it
    is biased by the square of the push ratio, m̂ = m (1 + (F/(m g))²), as derived in
    fleetform.analysis.mass."""
    sc = build()
    res = run(sc)
    assert res.ok, res.fault
    U, _, S, code = controller_snapshot(sc, res.X[-1], float(res.t[-1]))
    assert code == 0
    b = res.R[-1, :, :, 2]
    m_hat = mass_from_estimate(sc.agents[0].params.mass, S[:, L.S_DHAT : L.S_DHAT + 3], b, U[:, L.U_F])
    if build is robust_mass_error:
        assert sc.agents[0].params.mass == 0.8
        np.testing.assert_allclose(m_hat, 1.0, rtol=1e-5)
    else:
        m, g = sc.agents[0].params.mass, sc.agents[0].params.g
        np.testing.assert_allclose(m_hat, m * (1.0 + (0.6 / (m * g)) ** 2), rtol=1e-5)
