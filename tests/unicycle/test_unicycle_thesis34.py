"""The simulation study of thesis Section 3.4 as assertions: the two shipped scenarios, the claims of
the text (all errors converge; with coupling the robots take the formation shape before they reach
their references, unlike without), the heading Lyapunov function (2.58) along the runs, the wheel
forces against their limits, and what the thesis coupling law does instead (docs/thesis-errata.md Findings)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fleetform.coupling.graph import Coupling, Edge
from fleetform.scenarios import registry
from fleetform.scenarios.unicycle import thesis_34
from fleetform.unicycle.model import UnicycleScenario
from fleetform.unicycle.run import check, run


@pytest.fixture(scope="module")
def runs():
    """The two shipped scenarios, run once (15 s each)."""
    out = {}
    for name in ("thesis-3.4-unicycles", "thesis-3.4-unicycles-uncoupled"):
        builder, _ = registry.SCENARIOS[name]
        sc = builder()
        assert isinstance(sc, UnicycleScenario) and sc.name == name
        out[name] = run(sc)
    return out["thesis-3.4-unicycles"], out["thesis-3.4-unicycles-uncoupled"]


def _first(mask: np.ndarray) -> int:
    assert mask.any()
    return int(np.argmax(mask))


def test_shipped_scenarios_are_the_thesis_study(runs):
    coupled, uncoupled = runs
    for r in runs:
        assert r.ok, r.fault
        sc = r.scenario
        assert [a.gains.k_rho for a in sc.agents] == [5.0, 5.0]  # (3.89)
        assert all(np.allclose(a.gains.K_nu, 5.0 * np.eye(2)) for a in sc.agents)
        assert r.t[-1] == pytest.approx(15.0)
        # (3.88) holds at t = 0 in the recorded errors (F frame), both runs from the same state
        assert np.allclose(r.rho_e[0], [[-5.0, 0.2], [-5.0, -2.0]], atol=1e-12)
        assert np.allclose(r.nu_e[0], [[0.01, 0.1], [0.3, 0.1]], atol=1e-12)
        assert np.allclose(r.phi_e[0], [-np.pi / 6, np.pi / 6], atol=1e-12)
        assert np.allclose(r.omega_e[0], [0.2, 0.3], atol=1e-12)
        # (3.87) with n = 2, r = 0.2: the references 0.4 m apart, radially, at 0.8 and 1.2 m/s
        assert np.allclose(np.linalg.norm(r.rho_r[:, 0] - r.rho_r[:, 1], axis=-1), 0.4, atol=1e-12)
        assert np.allclose(r.v_r, [0.8, 1.2], atol=1e-12)
    assert np.array_equal(coupled.rho[0], uncoupled.rho[0])
    assert coupled.scenario.law == "consensus" and uncoupled.scenario.law == "none"


def test_all_errors_converge(runs):
    """Section 3.4: "the error coordinates of the position tracking subsystem converge to the
    absolute origin" — and so do the heading errors and the shape error."""
    for r in runs:
        n = r.error_norms()
        late = r.t >= 10.0
        for key, v in n.items():
            assert np.max(v[-1]) < 1e-3, key
            assert np.max(v[late]) < 1e-2, key
            assert np.max(v[-1]) < 1e-3 * np.max(v[0]) or key in ("phi_e", "omega_e"), key
        t_all = r.t[_first(np.all([np.all(v < 1e-2, axis=1) for v in n.values()], axis=0))]
        assert t_all < 10.0


def test_coupling_gives_the_shape_before_the_references(runs):
    """Section 3.4: with coupling "the robots start to drive in the virtual formation shape even
    before they reach the actual formation". When the coupled shape error has fallen to 1/3 of its
    start, both robots are still more than 40 % of their initial distance (over 2 m, five times
    the formation's size) from their references; without coupling the shape error is then still
    above 60 % of its start, and it reaches 1/3 only when the robots are nearly on their references."""
    coupled, uncoupled = runs
    nc, nu = coupled.error_norms(), uncoupled.error_norms()
    s_c, s_u = nc["shape_err"][:, 0], nu["shape_err"][:, 0]
    assert s_c[0] == pytest.approx(2.2) and s_u[0] == pytest.approx(2.2)
    i = _first(s_c <= s_c[0] / 3)
    track = nc["rho_e"][i] / nc["rho_e"][0]
    assert np.all(track > 0.4) and np.all(nc["rho_e"][i] > 2.0), track
    assert s_u[i] > 0.6 * s_u[0]
    j = _first(s_u <= s_u[0] / 3)
    assert uncoupled.t[j] - coupled.t[i] > 0.8
    assert np.all(nu["rho_e"][j] / nu["rho_e"][0] < 0.2)
    # after 1 s the coupled shape error has decayed by more than the tracking errors, the uncoupled one by less
    k = _first(coupled.t >= 1.0)
    assert s_c[k] / s_c[0] < 0.85 * np.min(nc["rho_e"][k] / nc["rho_e"][0])
    assert s_u[k] / s_u[0] > np.max(nu["rho_e"][k] / nu["rho_e"][0])


def test_heading_lyapunov_never_increases(runs):
    """(2.58) V = ½c_R Tr(I − R_e) + ½Jω_e² along both shipped runs (backstepping, no wheel
    saturation: the design says V̇ = −c_ω ω_e² ≤ 0): never increases, and the energy balance
    V(t) − V(0) + ∫c_ω ω_e² dt = 0 holds to the integrator's error."""
    for r in runs:
        assert not r.analysis["wheel_saturated"]
        V, W = r.V_heading, r.dissipated
        assert np.max(np.diff(V, axis=0)) <= 1e-12
        assert np.max(np.abs(V - V[0] + W)) < 1e-6
        assert np.all(V[-1] < 1e-3 * V[0])


def test_heading_loop_is_the_same_cascade_in_both_runs(runs):
    """The heading error subsystem (2.57) is autonomous (Theorem 2.2.2, the cascade (3.83)): the
    coupling changes the position loop only, so φ_e(t), ω_e(t) coincide in both runs."""
    coupled, uncoupled = runs
    assert np.max(np.abs(coupled.phi_e - uncoupled.phi_e)) < 1e-7
    assert np.max(np.abs(coupled.omega_e - uncoupled.omega_e)) < 1e-7
    assert np.max(np.abs(coupled.rho - uncoupled.rho)) > 0.3


def test_wheel_forces_within_limits(runs):
    """Differential drive (3.11): the demanded wheel forces of the shipped study stay within the
    limit (the thesis assumes actuators that do not limit; the peak is r1's start, where its desired
    heading turns at 9 rad/s at 0.7 m/s and J ω̇_d asks 223 N m)."""
    for r in runs:
        for a in r.scenario.agents:
            w = r.analysis["wheel"][a.name]
            assert w["saturated_steps"] == 0 and w["first_saturation"] is None
            assert w["peak_demand"] < w["limit"] == a.params.wheel_force_max
        lim = np.array([a.params.wheel_force_max for a in r.scenario.agents])
        assert np.all(np.abs(r.F_L_cmd) < lim) and np.all(np.abs(r.F_R_cmd) < lim)
        assert np.allclose(r.F_L + r.F_R, r.f) and np.allclose(
            r.scenario.agents[0].params.wheel_base * (r.F_R - r.F_L), r.tau
        )  # (3.10)
    assert runs[0].analysis["wheel"]["r1"]["peak_demand"] > 100.0


def test_realistic_wheel_limit_is_reported():
    """With a 25 N wheel limit the same study saturates at the start: the run reports it, the
    realised forces respect the limit, the heading function (2.58) is no longer monotone (the design
    no longer says it must be), and the errors still converge."""
    r = run(thesis_34(coupled=True, wheel_force_max=25.0))
    assert r.ok and r.analysis["wheel_saturated"]
    w = r.analysis["wheel"]
    assert w["r1"]["first_saturation"] == 0.0 and w["r1"]["saturated_time"] > 0.05
    assert w["r1"]["peak_demand"] > 25.0
    assert np.max(np.abs(r.F_L)) <= 25.0 and np.max(np.abs(r.F_R)) <= 25.0
    assert np.any(r.wheel_saturated > 0)
    assert np.max(np.diff(r.V_heading, axis=0)) > 1e-3
    assert np.max(r.error_norms()["rho_e"][-1]) < 0.02


def test_offaxle_realisation_on_the_study():
    """R2 (off-axle point) on the same study: no singularity, modest wheel forces, convergence, and
    the coupled shape again comes first."""
    res = {}
    for coupled in (True, False):
        sc = thesis_34(coupled=coupled, realisation="offaxle", duration=8.0)
        res[coupled] = r = run(sc)
        assert r.ok and not r.analysis["wheel_saturated"]
        assert max(w["peak_demand"] for w in r.analysis["wheel"].values()) < 40.0
        assert np.max(r.error_norms()["rho_e"][-1]) < 1e-3
    s = {c: r.error_norms()["shape_err"][:, 0] for c, r in res.items()}
    i = _first(s[True] <= s[True][0] / 3)
    j = _first(s[False] <= s[False][0] / 3)
    assert res[False].t[j] - res[True].t[i] > 0.5
    assert np.all(res[True].error_norms()["rho_e"][i] > 2.0)


def test_thesis_coupling_law_does_not_show_the_claim():
    """docs/thesis-errata.md Findings, on the study itself: the thesis law (3.68)/(3.72) with the linear (3.25)
    gives exactly the uncoupled run; saturated, it reaches the shape *later* than the uncoupled run
    (K̃ = [[−4, 5], [5, −4]] pushes the shape error into the saturation and K̃⁻¹ divides it by 9)."""
    base = thesis_34(coupled=True, law="thesis", duration=3.0)
    linear = dataclasses.replace(base, agents=tuple(
        dataclasses.replace(a, gains=dataclasses.replace(a.gains, p=None)) for a in base.agents))  # fmt: skip
    a = run(linear)
    b = run(dataclasses.replace(linear, coupling=Coupling()))
    assert np.max(np.abs(a.rho - b.rho)) < 1e-9
    res = {}
    for law in ("thesis", "none"):
        sc = thesis_34(coupled=law != "none", law=law, realisation="offaxle", duration=5.0)
        res[law] = run(sc)
        assert res[law].ok
    s = {k: r.error_norms()["shape_err"][:, 0] for k, r in res.items()}
    t_thesis = res["thesis"].t[_first(s["thesis"] <= s["thesis"][0] / 3)]
    t_none = res["none"].t[_first(s["none"] <= s["none"][0] / 3)]
    assert t_thesis > t_none + 1.0


def test_velocity_coupling_overdamps_the_shape():
    """Finding (docs/unicycle.md): the velocity coupling k̃_ν = 5 of (3.89) overdamps the shape mode
    (linearised: s² + (K_ν + 2k̃_ν)s + (k_ρ + 2k̃_ρ) = s² + 15s + 15, slowest pole 1.08/s, slower
    than the mean mode s² + 5s + 5, 1.38/s). With position coupling only the shape error is at 10 %
    of its start within 1 s, while both robots are still more than 70 % of their distance away."""
    sc = dataclasses.replace(
        thesis_34(duration=1.5), coupling=Coupling("consensus", (Edge("r1", "r2", 5.0, 0.0),))
    )
    r = run(sc)
    n = r.error_norms()
    s = n["shape_err"][:, 0]
    i = _first(s <= 0.1 * s[0])
    assert r.t[i] < 1.0
    assert np.all(n["rho_e"][i] / n["rho_e"][0] > 0.7)
    assert np.roots([1, 15, 15]).real.max() > np.roots([1, 5, 5]).real.max()  # slowest poles −1.08 vs −1.38


def test_check_reports_the_study(runs):
    a = check(thesis_34())
    assert a["law"] == "consensus" and a["realisation"] == "backstepping"
    assert a["K_tilde_nu_spectrum"] == pytest.approx([-9.0, 1.0])
    assert np.allclose(a["v_r_min"], [0.8, 1.2]) and np.allclose(a["omega_r_max"], [1.0, 1.0])
    assert np.max(a["f_r_abs_max"]) < 1e-12  # docs/thesis-errata.md (3.12): f_r = 0 on the circle
    assert a["input_bound"] == pytest.approx([20.0, 20.0])  # k + ‖K‖ + k̃_ρ + k̃_ν
