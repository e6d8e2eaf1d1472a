"""A saved result loads back losslessly, and the plot, report and export commands work from it,
for quadrotor and for unicycle runs."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io

from fleetform import cli
from fleetform.errors import ParameterError
from fleetform.scenarios import registry
from fleetform.scenarios.files import difference
from fleetform.sim.dataset import save_netcdf
from fleetform.sim.result import SimResult, load_result
from fleetform.sim.run import run
from fleetform.unicycle.result import load_unicycle_result
from fleetform.viz.demo_report import report_section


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
            [
                "plot",
                str(out),
                "--out",
                str(tmp_path / "figs"),
                "--animate",
                str(tmp_path / "a.gif"),
                "--frames",
                "12",  # of the 201 samples (a frame of the 3D scene takes ≈ 0.1 s)
                "-q",
                "--pdf",
            ]
        )
        == 0
    )
    names = {p.name for p in (tmp_path / "figs").iterdir()}
    assert {"errors.png", "paths.pdf", "fleet-error-magnitudes.png", "fleet-tracking-coupling.pdf"} <= names
    assert res.t.size == 201 and _frames(tmp_path / "a.gif") == 12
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


@pytest.mark.parametrize(
    "extra, message",
    [(["a.avi"], "unknown suffix '.avi'"), (["a.gif", "--frames", "0"], "--frames: must be")],
)
def test_bad_animation_arguments_fail_before_work(saved, tmp_path, capsys, extra, message):
    _, out = saved
    argv = ["plot", str(out), "--out", str(tmp_path / "f"), "--animate", str(tmp_path / extra[0]), *extra[1:]]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "f").exists() and not (tmp_path / extra[0]).exists()


# --- saved unicycle runs ------------------------------------------------------------------------

UNICYCLE_FIGURES = {f"{s}.png" for s in ("errors", "paths", "wheels")}


@pytest.fixture(scope="module")
def saved_unicycles(tmp_path_factory):
    """``fleetform run thesis-3.4-unicycles`` (1 s): result.nc, the figures and report.html."""
    out = tmp_path_factory.mktemp("urun") / "thesis-3.4-unicycles"
    argv = ["run", "thesis-3.4-unicycles", "--out", str(out), "-q", "--set", "integration.duration=1"]
    assert cli.main(argv) == 0
    assert {p.name for p in out.iterdir()} == {"result.nc", "report.html"} | UNICYCLE_FIGURES
    return out


def _frames(path) -> int:
    from PIL import Image, ImageSequence

    with Image.open(path) as im:
        return sum(1 for _ in ImageSequence.Iterator(im))


def test_plot_a_saved_unicycle_run(saved_unicycles, tmp_path, capsys):
    argv = [
        "plot",
        str(saved_unicycles),
        "--out",
        str(tmp_path / "figs"),
        "--animate",
        str(tmp_path / "a.gif"),
    ]
    assert cli.main(argv) == 0
    assert "wrote 4 files" in capsys.readouterr().out  # 3 PNG figures and the animation
    assert {p.name for p in (tmp_path / "figs").iterdir()} == UNICYCLE_FIGURES
    assert all((tmp_path / "figs" / n).stat().st_size > 1000 for n in UNICYCLE_FIGURES)
    res = load_unicycle_result(saved_unicycles / "result.nc")
    assert _frames(tmp_path / "a.gif") == min(300, res.t.size) > 1


def test_report_of_a_saved_unicycle_run_equals_the_one_of_the_run(saved_unicycles, tmp_path, capsys):
    """The reloaded result is the run: its report is the same file byte for byte."""
    assert cli.main(["report", str(saved_unicycles / "result.nc"), "--out", str(tmp_path / "r.html")]) == 0
    assert "self-contained" in capsys.readouterr().out
    text = (tmp_path / "r.html").read_text(encoding="utf-8")
    assert '"vehicle":"unicycle"' in text and "thesis-3.4-unicycles" in text and 'id="table-wheels"' in text
    assert (tmp_path / "r.html").read_bytes() == (saved_unicycles / "report.html").read_bytes()


def test_export_a_saved_unicycle_run(saved_unicycles, tmp_path):
    argv = [
        "export",
        str(saved_unicycles),
        "--mat",
        str(tmp_path / "r.mat"),
        "--csv",
        str(tmp_path / "r.csv"),
        "-q",
    ]
    assert cli.main(argv) == 0
    res = load_unicycle_result(saved_unicycles / "result.nc")
    m = scipy.io.loadmat(tmp_path / "r.mat")
    np.testing.assert_array_equal(m["rho_e"], res.rho_e)
    np.testing.assert_array_equal(m["F_L"], res.F_L)
    assert "raw_X" not in m and not any(k.startswith("raw_") for k in m)
    import pandas as pd

    df = pd.read_csv(tmp_path / "r.csv")
    assert list(df.columns) == ["time", "agent", "variable", "component", "value", "units"]
    phi_e = df[(df.variable == "phi_e") & (df.agent == "r2")]
    np.testing.assert_array_equal(phi_e["value"].to_numpy(), res.phi_e[:, 1])  # exact round trip
    assert set(phi_e.component) == {"scalar"} and set(phi_e.units) == {"rad"}


def test_a_unicycle_file_without_its_trace(saved_unicycles, tmp_path, capsys):
    """A unicycle file of an older fleetform (no packed trace): export still works from its data;
    plot and report say why they cannot."""
    from fleetform.sim.dataset import load_netcdf

    ds = load_netcdf(saved_unicycles / "result.nc")
    old = ds.drop_vars([k for k in ds.data_vars if str(k).startswith("raw_")])
    old.to_netcdf(tmp_path / "old.nc", engine="h5netcdf")
    assert cli.main(["export", str(tmp_path / "old.nc"), "--mat", str(tmp_path / "o.mat"), "-q"]) == 0
    np.testing.assert_array_equal(scipy.io.loadmat(tmp_path / "o.mat")["rho"], ds["rho"].values)
    for cmd in ("plot", "report"):
        assert cli.main([cmd, str(tmp_path / "old.nc"), "-q"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "without its packed trace" in err[0], err


def test_demo_report_links_the_unicycle_report(saved_unicycles):
    res = load_unicycle_result(saved_unicycles / "result.nc")
    name = res.scenario.name
    text = "\n".join(report_section(name, "desc", {"scenario": res.scenario, "result": res}))
    assert f"Interactive view of the robots in the plane: [{name}/report.html]({name}/report.html)" in text
    assert f"]({name}/wheels.png)" in text and "Interactive 3D view" not in text
