"""A saved result loads back losslessly, and the plot, report and export commands work from it."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io

from fleetform import cli
from fleetform.errors import ParameterError
from fleetform.scenarios import registry
from fleetform.scenarios.files import difference
from fleetform.sim.dataset import load_result, save_netcdf
from fleetform.sim.result import SimResult
from fleetform.sim.run import run


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    sc = registry.override(registry.get("thesis-4.3-line5-complete-consensus"), ["integration.duration=2"])
    res = run(sc)
    res.to_netcdf(out / "result.nc")
    return res, out


def test_result_round_trip_is_lossless(saved):
    res, out = saved
    back = SimResult.from_netcdf(out / "result.nc")
    for key in ("t", "X", "U", "A", "S", "P"):
        np.testing.assert_array_equal(getattr(back, key), getattr(res, key), err_msg=key)
    assert difference(back.scenario, res.scenario) is None
    assert back.fault is None and back.analysis == res.analysis
    np.testing.assert_array_equal(back.rho_tilde, res.rho_tilde)  # derived quantities follow


def test_faulted_result_round_trip_keeps_nans_and_the_fault(tmp_path):
    sc = registry.override(
        registry.get("thesis-4.3-pair-k1"), ["integration.duration=2", "integration.e_max=1.2"]
    )
    res = run(sc)
    assert not res.ok
    back = load_result(save_netcdf(res, tmp_path / "f.nc"))
    assert back.fault == res.fault
    np.testing.assert_array_equal(back.X, res.X)


def test_plot_report_export_from_a_saved_result(saved, tmp_path, capsys):
    res, out = saved
    assert (
        cli.main(
            ["plot", str(out), "--out", str(tmp_path / "figs"), "--animate", str(tmp_path / "a.gif"), "-q"]
        )
        == 0
    )
    names = {p.name for p in (tmp_path / "figs").iterdir()}
    assert {"errors.png", "paths.pdf", "fleet-error-magnitudes.png", "fleet-tracking-coupling.pdf"} <= names
    assert (tmp_path / "a.gif").stat().st_size > 1000
    assert cli.main(["report", str(out / "result.nc"), "--out", str(tmp_path / "r.html"), "-q"]) == 0
    html = (tmp_path / "r.html").read_text(encoding="utf-8")
    assert "fleetformReport" in html and "thesis-4.3-line5-complete-consensus" in html
    assert (
        cli.main(["export", str(out), "--mat", str(tmp_path / "r.mat"), "--csv", str(tmp_path / "r.csv")])
        == 0
    )
    m = scipy.io.loadmat(tmp_path / "r.mat")
    np.testing.assert_array_equal(m["rho_e"], res.rho_e)
    assert "raw_X" not in m
    assert (
        (tmp_path / "r.csv")
        .read_text(encoding="utf-8")
        .startswith("time,agent,variable,component,value,units")
    )


@pytest.mark.parametrize(
    "argv, message",
    [
        (["plot", "no/such/dir"], "result: no such file"),
        (["report", "no-file.nc"], "result: no such file"),
        (["export", "x.nc"], "export: give --csv FILE and/or --mat FILE"),
    ],
)
def test_bad_result_arguments_exit_2(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_not_a_result_file_is_rejected(tmp_path, capsys):
    import xarray as xr

    xr.Dataset({"a": ("x", [1.0, 2.0])}).to_netcdf(tmp_path / "other.nc", engine="h5netcdf")
    with pytest.raises(ParameterError, match="not a fleetform result file"):
        load_result(tmp_path / "other.nc")
    assert cli.main(["report", str(tmp_path / "other.nc")]) == 2
    assert "not a fleetform result file" in capsys.readouterr().err


def test_animation_with_unknown_suffix_fails_before_work(saved, tmp_path, capsys):
    _, out = saved
    assert (
        cli.main(["plot", str(out), "--out", str(tmp_path / "f"), "--animate", str(tmp_path / "a.avi")]) == 2
    )
    assert not (tmp_path / "f").exists()
