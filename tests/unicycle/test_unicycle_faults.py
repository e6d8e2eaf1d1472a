"""Run-time trouble stops a unicycle run with a diagnosis (what, agent, time, value) and keeps the
partial result; the result exports itself (xarray / netCDF, figures) in either case."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from fleetform.reference import signals as sig
from fleetform.scenarios.unicycle import thesis_34
from fleetform.unicycle.control import FAULT_DIVERGED, FAULT_SINGULAR_V, FAULT_WHEEL
from fleetform.unicycle.model import (
    InitialErrors,
    InitialState,
    PlanarFormation,
    UnicycleController,
    UnicycleIntegration,
    UnicycleScenario,
)
from fleetform.unicycle.result import VARIABLES
from fleetform.unicycle.run import run
from fleetform.viz.unicycle import plot_unicycle


def _reversing(phi0: float, realisation: str) -> UnicycleScenario:
    """Robot r1 sits on a straight reference moving +x at 1 m/s but faces −x at 0.1 m/s: it has to
    reverse through v = 0 (exactly so for φ = π, where the lateral demand vanishes by symmetry).
    r2 rides on its own reference."""
    base = thesis_34(coupled=False)
    f = PlanarFormation(rho_f=sig.line([0.0, 0.0], [1.0, 0.0]), psi=sig.scalar_constant(0.0))
    agents = (
        dataclasses.replace(base.agents[0], shape=sig.constant((0.0, 0.0)),
                            initial=InitialState(rho=(0.0, 0.0), phi=phi0, v=0.1, omega=0.0)),
        dataclasses.replace(base.agents[1], shape=sig.constant((0.0, 1.0)), initial=InitialErrors()),
    )  # fmt: skip
    return UnicycleScenario(agents=agents, formation=f, controller=UnicycleController(realisation),
                            integration=UnicycleIntegration(duration=6.0, record_every=1))  # fmt: skip


def _assert_partial(res, code, agent, after=0.0):
    assert not res.ok
    f = res.fault
    assert f["code"] == code and f["agent"] == agent and f["time"] > after, f
    assert isinstance(f["what"], str) and f["what"]
    assert len(res.t) >= 2 and res.t[-1] <= f["time"] + 1e-12
    assert np.all(np.isfinite(res.trace.X))


def test_backstepping_singularity_stops_the_run():
    """R1's ω_d = e2ᵀRᵀa_d / v is singular where v crosses 0: the run stops there with the
    diagnosis and the partial result."""
    res = run(_reversing(math.pi, "backstepping"))
    _assert_partial(res, FAULT_SINGULAR_V, "r1")
    assert res.fault["time"] < 0.1 and abs(res.fault["value"]) < 0.02
    assert "v ≠ 0" in res.fault["what"]
    assert res.v[0, 0] == pytest.approx(0.1) and 0 < res.v[-1, 0] < 0.02


def test_offaxle_passes_through_v_zero():
    """R2 has no v = 0 singularity: the same robot (turned 0.1 rad off the exact symmetric start)
    reverses, turns round and converges."""
    res = run(_reversing(math.pi - 0.1, "offaxle"))
    assert res.ok
    assert res.v[:, 0].min() < -0.5 < 0.9 < res.v[-1, 0]
    assert np.abs(res.rho_e[-1, 0]).max() < 1e-3
    assert abs(math.remainder(res.phi[-1, 0], 2 * math.pi)) < 1e-3


def test_divergence_stops_the_run():
    """With 0.3 N per wheel the robots cannot follow: errors pass e_max and the run stops."""
    res = run(thesis_34(coupled=False, duration=8.0, wheel_force_max=0.3, e_max=6.0))
    _assert_partial(res, FAULT_DIVERGED, "r2", 0.5)
    assert res.fault["value"] > 6.0
    assert np.all(np.abs(res.error_norms()["rho_e"]) <= 6.0)


def test_wheel_saturation_can_stop_the_run():
    res = run(thesis_34(coupled=False, duration=2.0, wheel_force_max=55.0, on_wheel_saturation="stop"))
    _assert_partial(res, FAULT_WHEEL, "r1")
    assert res.fault["value"] > 55.0


def test_dataset_and_netcdf_of_a_partial_result(tmp_path: Path):
    """time × agent × component with thesis names, units and descriptions; the netCDF file reads
    back bit for bit and is written atomically (no temporary file left)."""
    import xarray as xr

    res = run(_reversing(math.pi, "backstepping"))
    ds = res.to_dataset()
    assert set(VARIABLES) <= set(ds.data_vars)
    for name, var in ds.data_vars.items():
        assert var.attrs["units"] and var.attrs["description"], name
    assert ds["rho"].dims == ("time", "agent", "component") and list(ds["component"].values) == ["x", "y"]
    assert list(ds["agent"].values) == ["r1", "r2"]
    assert ds.attrs["complete"] == 0 and "singular" in ds.attrs["fault"] and ds.attrs["vehicle"] == "unicycle"
    np.testing.assert_array_equal(ds["rho"].values, res.rho)
    np.testing.assert_array_equal(ds["V_heading"].values, res.V_heading)
    path = res.to_netcdf(tmp_path / "out" / "result.nc")
    back = xr.load_dataset(path, engine="h5netcdf")
    for name in ("rho", "phi", "v", "omega", "rho_e", "nu_e", "u", "F_L", "F_R", "shape_err", "rho_ij_eps"):
        np.testing.assert_array_equal(back[name].values, ds[name].values)
    assert sorted(p.name for p in path.parent.iterdir()) == ["result.nc"]


def test_figures(tmp_path: Path):
    """Figure 3.2-like figures of a (here partial) result: six non-empty files, nothing else left."""
    res = run(_reversing(math.pi, "backstepping"))
    files = plot_unicycle(res, tmp_path / "fig", formats=("png", "pdf"))
    assert sorted(p.name for p in files) == sorted(
        f"{s}.{x}" for s in ("errors", "paths", "wheels") for x in ("png", "pdf")
    )
    assert all(p.stat().st_size > 1000 for p in files)
    assert sorted(p.name for p in (tmp_path / "fig").iterdir()) == sorted(p.name for p in files)


def test_coupling_metrics_in_the_dataset():
    """Shape and coupling errors come from fleetform.analysis.metrics on the planar errors."""
    res = run(thesis_34(coupled=True, duration=0.5))
    ds = res.to_dataset()
    d = res.rho_e[:, 1] - res.rho_e[:, 0]  # ρ_2,e − ρ_1,e on the edge (r1, r2)
    np.testing.assert_allclose(ds["rho_ij_eps"].values[:, 0], d, atol=1e-15)
    np.testing.assert_allclose(ds["rho_eps"].values[:, 0], d, atol=1e-15)
    np.testing.assert_allclose(ds["shape_err"].values[:, 0], np.linalg.norm(d, axis=-1), atol=1e-14)
    # (3.68a): ρ̃_1 = ρ_1,e + k̃(ρ_2,e − ρ_1,e) with k̃ = 5 at t = 0 (3.88)
    np.testing.assert_allclose(
        ds["rho_t"].values[0], [[-5.0, 0.2 + 5 * (-2.2)], [-5.0, -2.0 + 5 * 2.2]], atol=1e-12
    )
