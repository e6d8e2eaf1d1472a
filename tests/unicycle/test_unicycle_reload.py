"""A saved unicycle result loads back losslessly: run → to_netcdf → load_unicycle_result gives the
same trace bit for bit (dtypes included), an equal scenario, the fault and the analysis; each of
the three ways to the scenario (stored scenario file, stored JSON tree, shipped scenario by name
and sha256) works on its own, and a file that cannot be rebuilt is refused with a clear error."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from fleetform.errors import ParameterError
from fleetform.reference import signals as sig
from fleetform.scenarios import registry
from fleetform.scenarios.files import difference
from fleetform.scenarios.unicycle import thesis_34
from fleetform.sim.dataset import load_netcdf, scenario_sha256
from fleetform.unicycle.model import InitialState, PlanarFormation, UnicycleController, UnicycleScenario
from fleetform.unicycle.result import (
    VARIABLES,
    UnicycleResult,
    load_unicycle_result,
    scenario_from_json,
    scenario_json,
    unicycle_result_from_dataset,
)
from fleetform.unicycle.run import run

TRACE_ARRAYS = ("t", "X", "rho_f", "phi_f", "sat_steps", "sat_first", "peak_cmd", "peak_cmd_time")


def _assert_same(back: UnicycleResult, res: UnicycleResult) -> None:
    for key in TRACE_ARRAYS:
        a, b = getattr(back.trace, key), getattr(res.trace, key)
        assert a.dtype == b.dtype, key
        np.testing.assert_array_equal(a, b, err_msg=key)
    assert set(back.trace.rec) == set(res.trace.rec)
    for key, b in res.trace.rec.items():
        a = back.trace.rec[key]
        assert a.dtype == b.dtype and a.shape == b.shape, key
        assert a.tobytes() == b.tobytes(), key  # bit for bit: -0.0 and NaN payloads included
    assert back.trace.steps == res.trace.steps
    assert difference(back.scenario, res.scenario) is None
    assert scenario_sha256(back.scenario) == scenario_sha256(res.scenario)


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """The coupled Section 3.4 run, shortened, with a wheel limit that clips at the start."""
    res = run(thesis_34(coupled=True, duration=1.0, wheel_force_max=80.0))
    assert res.ok and res.analysis["wheel_saturated"]
    path = res.to_netcdf(tmp_path_factory.mktemp("uni") / "result.nc")
    return res, path


def test_round_trip_is_lossless(saved):
    res, path = saved
    back = load_unicycle_result(path)
    _assert_same(back, res)
    assert back.fault is None and back.analysis == res.analysis
    assert UnicycleResult.from_netcdf(path).trace.X.tobytes() == res.trace.X.tobytes()
    # every derived quantity follows, so the rebuilt result writes the same dataset
    a, b = res.to_dataset(), back.to_dataset()
    assert set(a.data_vars) == set(b.data_vars)
    for name in a.data_vars:
        assert a[name].values.tobytes() == b[name].values.tobytes(), name
    for key in ("scenario_sha256", "scenario_json", "scenario_toml", "analysis", "fault"):
        assert a.attrs[key] == b.attrs[key], key


def test_the_file_holds_the_packed_trace_with_units_and_descriptions(saved):
    _, path = saved
    ds = load_netcdf(path)
    assert set(VARIABLES) <= set(ds.data_vars)
    raw = [str(k) for k in ds.data_vars if str(k).startswith("raw_")]
    assert "raw_X" in raw and "raw_rec_saturated" in raw and "raw_rec_rho_e" in raw
    assert ds["raw_rec_rho_e"].dims == ("time", "agent", "re_im")  # complex as (real, imag)
    assert ds["raw_rec_rho_e"].attrs["dtype"] == "<c16" and ds["raw_rec_saturated"].attrs["dtype"] == "|b1"
    for name, var in ds.data_vars.items():
        assert var.attrs["units"] and var.attrs["description"], name


def test_faulted_run_round_trip_keeps_the_fault(tmp_path):
    """A partial result (the backstepping singularity at v = 0): the fault and its NaN-free arrays."""
    base = thesis_34(coupled=False)
    f = PlanarFormation(rho_f=sig.line([0.0, 0.0], [1.0, 0.0]), psi=sig.scalar_constant(0.0))
    agents = (
        dataclasses.replace(base.agents[0], shape=sig.constant((0.0, 0.0)),
                            initial=InitialState(rho=(0.0, 0.0), phi=math.pi, v=0.1, omega=0.0)),
        dataclasses.replace(base.agents[1], shape=sig.constant((0.0, 1.0))),
    )  # fmt: skip
    sc = dataclasses.replace(base, agents=agents, formation=f, name="reversing")
    res = run(sc)
    assert not res.ok
    back = load_unicycle_result(res.to_netcdf(tmp_path / "f.nc"))
    _assert_same(back, res)
    assert back.fault == res.fault and back.trace.fault == res.trace.fault
    assert load_netcdf(tmp_path / "f.nc").attrs["complete"] == 0


def test_scenario_json_rebuilds_equal_scenarios():
    """The canonical JSON tree of every shipped unicycle scenario and of an offaxle variant with
    signed zeros, a linear gain (p = None) and a 2×2 K_ν rebuilds an equal scenario."""
    scenarios = [registry.get(n) for n in registry.names()]
    scenarios = [s for s in scenarios if isinstance(s, UnicycleScenario)]
    assert len(scenarios) >= 2
    sc = scenarios[0]
    a0 = sc.agents[0]
    gains = dataclasses.replace(a0.gains, K_nu=np.array([[2.0, 0.5], [0.5, 3.0]]), p=None)
    odd = dataclasses.replace(
        sc,
        agents=(dataclasses.replace(a0, gains=gains, shape=sig.constant((-0.0, 0.1))), *sc.agents[1:]),
        controller=UnicycleController("offaxle", 0.3),
        description="edited: ρ, ν and <b>markup</b>",
    )
    for s in [*scenarios, odd]:
        text = scenario_json(s)
        back = scenario_from_json(text)
        assert difference(back, s) is None and scenario_sha256(back) == scenario_sha256(s)
    back = scenario_from_json(scenario_json(odd))
    assert back.agents[0].gains.p is None and isinstance(back.agents[0].initial, type(a0.initial))
    assert math.copysign(1.0, back.agents[0].shape.params[0, 0]) == -1.0  # −0.0 stays −0.0
    assert isinstance(back.agents, tuple) and back.agents[0].gains.K_nu.flags.writeable is False


def test_scenario_json_refuses_other_classes():
    bad = json.dumps({"__dataclass__": "subprocess:Popen", "fields": {"args": "true"}})
    with pytest.raises(ValueError, match="not a fleetform class"):
        scenario_from_json(bad)


def _drop(ds, **attrs):
    ds = ds.copy()
    ds.attrs.update(attrs)
    return ds


def test_each_way_to_the_scenario_works_alone(saved):
    res, path = saved
    ds = load_netcdf(path)
    assert ds.attrs["scenario_toml"] and ds.attrs["scenario_json"]  # both stored
    # the scenario file alone (the JSON tree garbled), the JSON tree alone (no scenario file)
    for attrs in ({"scenario_json": "{garbled"}, {"scenario_toml": ""}):
        _assert_same(unicycle_result_from_dataset(_drop(ds, **attrs)), res)
    # neither: a file of the shipped scenario is rebuilt from the registry (name, seed, integration)
    shipped = registry.override(registry.get("thesis-3.4-unicycles"), ["integration.duration=0.5"])
    sds = run(shipped).to_dataset()
    back = unicycle_result_from_dataset(_drop(sds, scenario_toml="", scenario_json=""))
    assert difference(back.scenario, shipped) is None
    # and a scenario that none of the three can give back is refused
    with pytest.raises(ParameterError, match="cannot rebuild the run's scenario"):
        unicycle_result_from_dataset(_drop(ds, scenario_toml="", scenario_json=""), "x.nc")
    with pytest.raises(ParameterError, match="does not match its sha256"):
        unicycle_result_from_dataset(_drop(ds, scenario_toml="", scenario_sha256="0" * 64))


def test_a_file_without_the_packed_trace_is_refused(saved, tmp_path):
    _, path = saved
    ds = load_netcdf(path)
    old = ds.drop_vars([k for k in ds.data_vars if str(k).startswith("raw_")])
    with pytest.raises(ParameterError, match="without its packed trace"):
        unicycle_result_from_dataset(old, "old.nc")
    quad = _drop(ds, vehicle="quadrotor")
    with pytest.raises(ParameterError, match="not a fleetform unicycle result"):
        unicycle_result_from_dataset(quad)


def test_an_infinite_figure_of_the_analysis_loads_back_as_a_float(tmp_path):
    """The analysis is stored as strict JSON, a non-finite number as the string "inf"
    (sim/dataset.py: json_text); the unicycle reader read it back with plain json.loads, so a
    singular K̃_ρ's condition number came back as the string "inf" (consensus law: K̃ is not
    inverted, so it is accepted)."""
    sc = registry.override(
        thesis_34(coupled=True), ["integration.duration=0.2", "coupling.edges.0.k_rho=0.5"]
    )
    res = run(sc)
    assert res.analysis["K_tilde_rho_condition"] == math.inf
    back = load_unicycle_result(res.to_netcdf(tmp_path / "inf.nc"))
    cond = back.analysis["K_tilde_rho_condition"]
    assert isinstance(cond, float) and cond == math.inf
