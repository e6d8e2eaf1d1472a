"""CSV and .mat export: read back with the csv module, numpy, pandas and scipy.io.loadmat, values
equal to the SimResult's arrays; NaN and ∞ survive; an interrupted write leaves no file."""

from __future__ import annotations

import csv
import math

import numpy as np
import pandas as pd
import pytest
import scipy.io

from fleetform.scenarios import registry
from fleetform.sim import export
from fleetform.sim.dataset import DERIVED, load_netcdf, save_netcdf, to_dataset
from fleetform.sim.result import SimResult
from fleetform.sim.run import run


@pytest.fixture(scope="module")
def result():
    return run(registry.override(registry.get("thesis-4.3-line5-complete"), ["integration.duration=0.5"]))


def _read_csv(path) -> tuple[list[str], dict]:
    """{(variable, component): array (time, agent)} with float() on every value, and the header."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    out: dict = {}
    for t, agent, var, comp, value, units in body:
        out.setdefault((var, comp), []).append((float(t), agent, float(value), units))
    return header, out


def _grid(rows, times, agents) -> np.ndarray:
    a = np.array([v for _, _, v, _ in rows]).reshape(len(times), len(agents))
    np.testing.assert_array_equal(np.array([t for t, *_ in rows]).reshape(a.shape)[:, 0], times)
    assert [ag for _, ag, _, _ in rows[: len(agents)]] == agents
    return a


def test_csv_round_trip_equals_the_result(result, tmp_path):
    r = result
    out = export.to_csv(r, tmp_path / "d" / "run.csv")
    assert out == tmp_path / "d" / "run.csv"
    header, cols = _read_csv(out)
    assert header == ["time", "agent", "variable", "component", "value", "units"]
    agents = [a.name for a in r.scenario.agents]
    for c, comp in enumerate("xyz"):
        np.testing.assert_array_equal(_grid(cols[("rho", comp)], r.t, agents), r.rho[:, :, c])
        np.testing.assert_array_equal(_grid(cols[("rho_e", comp)], r.t, agents), r.rho_e[:, :, c])
        np.testing.assert_array_equal(_grid(cols[("rho_eps", comp)], r.t, agents), r.rho_eps[:, :, c])
        for d, comp2 in enumerate("xyz"):
            np.testing.assert_array_equal(_grid(cols[("R", comp + comp2)], r.t, agents), r.R[:, :, c, d])
    np.testing.assert_array_equal(_grid(cols[("f", "scalar")], r.t, agents), r.f)
    np.testing.assert_array_equal(_grid(cols[("att_err", "scalar")], r.t, agents), r.att_err)
    assert {u for *_, u in cols[("nu", "x")]} == {"m s-1"}
    assert {u for *_, u in cols[("f", "scalar")]} == {"N"}
    # every value of every dataset variable, nothing more
    ds = export.dataset_of(to_dataset(r))  # the exported variables (the packed raw_* arrays stay in netCDF)
    assert sorted({v for v, _ in cols}) == sorted(ds.data_vars)
    for name in ds.data_vars:
        n_rows = sum(len(rows) for (v, _), rows in cols.items() if v == name)
        assert n_rows == ds[name].size, name


def test_csv_reads_into_pandas(result, tmp_path):
    r = result
    df = pd.read_csv(export.to_csv(r, tmp_path / "run.csv"))
    rho = df[df.variable == "rho"].pivot_table(index=["time", "agent"], columns="component", values="value")
    assert list(rho.columns) == ["x", "y", "z"]
    np.testing.assert_allclose(rho.to_numpy().reshape(r.rho.shape), r.rho, rtol=1e-15, atol=0)
    f = df[df.variable == "f"]
    assert set(f.component) == {"scalar"}
    np.testing.assert_allclose(f.value.to_numpy().reshape(r.f.shape), r.f, rtol=1e-15, atol=0)


def test_csv_from_a_dataset_with_nan_and_inf(result, tmp_path):
    ds = to_dataset(result)
    ds["rho"].values[-1, 4, 2] = np.nan
    ds["f"].values[0, 1] = np.inf
    ds["tau"].values[1, 0, 0] = -np.inf
    _, cols = _read_csv(export.to_csv(ds, tmp_path / "run.csv"))
    rho_z = np.array([v for _, _, v, _ in cols[("rho", "z")]]).reshape(ds["rho"].shape[:2])
    assert math.isnan(rho_z[-1, 4]) and np.isfinite(np.delete(rho_z.ravel(), rho_z.size - 1)).all()
    f = np.array([v for _, _, v, _ in cols[("f", "scalar")]]).reshape(ds["f"].shape)
    assert f[0, 1] == np.inf
    tau = np.array([v for _, _, v, _ in cols[("tau", "x")]]).reshape(ds["f"].shape)
    assert tau[1, 0] == -np.inf
    df = pd.read_csv(tmp_path / "run.csv")
    assert (
        df.value.isna().sum() == 1 and np.isposinf(df.value).sum() == 1 and np.isneginf(df.value).sum() == 1
    )


def test_csv_of_a_loaded_netcdf_equals_csv_of_the_result(result, tmp_path):
    """The reloaded result exports the same bytes (its derived variables computed again); the
    file's own dataset holds those as float32 and exports them so, everything else the same."""
    nc = save_netcdf(result, tmp_path / "run.nc")
    a = export.to_csv(result, tmp_path / "a.csv").read_bytes()
    b = export.to_csv(SimResult.from_netcdf(nc), tmp_path / "b.csv").read_bytes()
    assert a == b
    ds = load_netcdf(nc)
    derived = {n for n in ds.data_vars if ds[n].attrs.get("stored_as")}
    assert derived and derived <= DERIVED
    c = export.dataset_of(ds)
    full = export.dataset_of(result)
    for name in full.data_vars:
        if name in derived:
            np.testing.assert_array_equal(c[name].values, full[name].values.astype(np.float32), err_msg=name)
        else:
            np.testing.assert_array_equal(c[name].values, full[name].values, err_msg=name)


def test_mat_round_trip(result, tmp_path):
    r = result
    out = export.to_mat(r, tmp_path / "run.mat")
    m = scipy.io.loadmat(out)
    ds = export.dataset_of(to_dataset(r))  # the exported variables (the packed raw_* arrays stay in netCDF)
    for name in ds.data_vars:
        np.testing.assert_array_equal(m[name], ds[name].values, err_msg=name)
        assert m[name].dtype == np.float64
    nt, n = len(r.t), r.rho.shape[1]
    assert m["rho"].shape == (nt, n, 3) and m["R"].shape == (nt, n, 3, 3) and m["f"].shape == (nt, n)
    np.testing.assert_array_equal(m["rho"], r.rho)
    np.testing.assert_array_equal(m["R"], r.R)
    np.testing.assert_array_equal(m["nu_tilde"], r.nu_tilde)
    np.testing.assert_array_equal(m["time"], r.t.reshape(-1, 1))
    # cell arrays of char
    assert m["agent"].dtype == object and m["agent"].shape == (n, 1)
    assert [str(a[0]) for a in m["agent"][:, 0]] == [a.name for a in r.scenario.agents]
    assert [str(c[0]) for c in m["component"][:, 0]] == ["x", "y", "z"]
    # structs: units, description, dims, global attributes
    units = m["units"][0, 0]
    assert (
        str(units["time"][0]) == "s" and str(units["rho"][0]) == "m" and str(units["omega"][0]) == "rad s-1"
    )
    assert set(units.dtype.names) == {"time", *ds.data_vars}
    assert "(4.7a)" in str(m["description"][0, 0]["rho_e"][0])
    assert [str(d[0]) for d in m["dims"][0, 0]["R"][0]] == ["time", "agent", "row", "col"]
    attrs = m["attributes"][0, 0]
    assert str(attrs["scenario"][0]) == "thesis-4.3-line5-complete"
    assert str(attrs["scenario_sha256"][0]) == ds.attrs["scenario_sha256"]
    assert float(attrs["dt"][0, 0]) == r.scenario.integration.dt


def test_mat_keeps_nan(result, tmp_path):
    ds = to_dataset(result)
    ds["omega"].values[-1, 2, 1] = np.nan
    m = scipy.io.loadmat(export.to_mat(ds, tmp_path / "x.mat"))
    np.testing.assert_array_equal(m["omega"], ds["omega"].values)
    assert np.isnan(m["omega"][-1, 2, 1]) and np.isnan(m["omega"]).sum() == 1


def test_mat_rejects_names_matlab_cannot_hold(result, tmp_path):
    ds = to_dataset(result).rename({"rho": "_rho"})
    with pytest.raises(ValueError, match="not a valid MATLAB name"):
        export.to_mat(ds, tmp_path / "x.mat")
    assert list(tmp_path.iterdir()) == []


def _half_write(fh, *args, **kwargs):
    fh.write(b"MATLAB 5.0 MAT-file, half" if "b" in getattr(fh, "mode", "b") else "half,")
    raise OSError("disk full")


def test_interrupted_mat_write_leaves_no_file(result, tmp_path, monkeypatch):
    old = export.to_mat(result, tmp_path / "old.mat")
    before = old.read_bytes()
    monkeypatch.setattr(scipy.io, "savemat", _half_write)
    for name in ("new.mat", "old.mat"):
        with pytest.raises(OSError, match="disk full"):
            export.to_mat(result, tmp_path / name)
    assert [p.name for p in tmp_path.iterdir()] == ["old.mat"]
    assert old.read_bytes() == before


def test_interrupted_csv_write_leaves_no_file(result, tmp_path, monkeypatch):
    old = export.to_csv(result, tmp_path / "old.csv")
    before = old.read_bytes()
    frame = export._variable_frame
    calls = []

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) == 4:  # three variables are already written
            raise KeyboardInterrupt
        return frame(*args, **kwargs)

    monkeypatch.setattr(export, "_variable_frame", failing)
    for name in ("new.csv", "old.csv"):
        calls.clear()
        with pytest.raises(KeyboardInterrupt):
            export.to_csv(result, tmp_path / name)
    assert [p.name for p in tmp_path.iterdir()] == ["old.csv"]
    assert old.read_bytes() == before


def test_csv_of_a_measured_run_writes_the_detections_table(tmp_path, capsys):
    """A measured run (dims ``detection``, not ``time``) used to fail: 'the first must be time'."""
    from fleetform import cli

    assert cli.main(["run", "appendix-a-pair-observer", "--set", "integration.duration=1", "--out",
                     str(tmp_path / "r"), "-q"]) == 0  # fmt: skip
    assert cli.main(["export", str(tmp_path / "r" / "result.nc"), "--csv", str(tmp_path / "run.csv")]) == 0
    assert "run-detections.csv" in capsys.readouterr().out
    ds = load_netcdf(tmp_path / "r" / "result.nc")
    long = pd.read_csv(tmp_path / "run.csv")
    assert not long.variable.str.startswith("meas_").any()
    assert {"rho", "rho_hat"} <= set(long.variable)
    det = pd.read_csv(tmp_path / "run-detections.csv")
    n = ds.sizes["detection"]
    assert n > 0 and list(det.detection) == list(range(n))
    np.testing.assert_array_equal(det.meas_t_capture, ds["meas_t_capture"].values)
    np.testing.assert_array_equal(det.meas_position_y, ds["meas_position"].values[:, 1])
    np.testing.assert_array_equal(det.meas_id, ds["meas_id"].values)
    assert export.detections_path(tmp_path / "a.csv") == tmp_path / "a-detections.csv"
