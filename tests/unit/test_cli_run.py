"""The front door: the scenario registry and --set overrides, the result dataset and its netCDF
file, the figures, and the commands scenarios, check, run and demo (exit codes, files, report)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import xarray as xr

from fleetform import __version__, cli
from fleetform.scenarios import registry
from fleetform.scenarios.thesis import thesis_shape, thesis_single
from fleetform.sim.dataset import (
    DERIVED,
    VARIABLES,
    load_netcdf,
    save_netcdf,
    scenario_sha256,
    shape_error,
    to_dataset,
)
from fleetform.sim.model import InitialState
from fleetform.sim.result import SimResult
from fleetform.sim.run import run
from fleetform.vehicles.params import ParameterError

NAME = "thesis-4.3-single"
SHORT = ["--set", "integration.duration=2.0"]
#: what a run writes: the figures as PNG (with --pdf also as PDF, test_run_pdf)
FILES = {"result.nc", "errors.png", "paths.png", "report.html"}
VECTORS = ["rho", "nu", "omega", "tau", "rho_r", "omega_r", "rho_e", "nu_e", "u", "omega_e", "omega_d", "f_d"]
SCALARS = ["f", "f_r", "att_err", "V_att", "shape_err"]
MATRICES = ["R", "R_r"]


def _array(result, name):
    return shape_error(result.rho, result.rho_r) if name == "shape_err" else getattr(result, name)


def _stored(result, name):
    """What the file holds of ``name``: the value itself, or for a variable computed from the packed
    arrays (DERIVED) its float32 rounding (the reload computes it again, _check_reload)."""
    v = _array(result, name)
    return np.asarray(v, dtype=np.float32) if name in DERIVED else v


def _check_reload(path, result):
    """The lossless reload: every variable, the derived ones included, bit for bit."""
    back = SimResult.from_netcdf(path)
    for name in VARIABLES:
        np.testing.assert_array_equal(_array(back, name), _array(result, name), err_msg=name)


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and "Traceback" not in err
    return lines[0]


def _fleet(n: int, duration: float, name: str, **integration):
    """n thesis quadrotors on the (4.87c) circle with scattered initial positions."""
    base = thesis_single(duration=duration, **integration)
    a0 = base.agents[0]
    rng = np.random.default_rng(7)
    agents = tuple(
        dataclasses.replace(a0, name=f"uav{i}", shape=thesis_shape(i, n),
                            initial=InitialState(rho=tuple(rng.normal(0.0, 0.4, 3))))
        for i in range(1, n + 1)
    )  # fmt: skip
    return dataclasses.replace(base, agents=agents, name=name, description=f"{n} agents, test fleet")


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "tmp"
    rc = cli.main(["run", NAME, "--out", str(out), "--quiet", *SHORT])
    return rc, out


@pytest.fixture(scope="module")
def short_result():
    return run(registry.override(registry.get(NAME), ["integration.duration=2.0"]))


# --- registry and overrides ---------------------------------------------------------------------


def test_registry():
    assert NAME in registry.SCENARIOS and NAME in registry.names()
    builder, desc = registry.SCENARIOS[NAME]
    assert builder is thesis_single and desc and "\n" not in desc
    sc = registry.get(NAME)
    assert sc.name == NAME and len(sc.agents) == 1
    with pytest.raises(ParameterError, match=r"scenario: unknown name 'x'; known: thesis-4\.3-single"):
        registry.get("x")


def test_override_nested_fields():
    sc = registry.get(NAME)
    new = registry.override(sc, [
        "integration.duration=2.0", "integration.control=continuous", "integration.record_every=5",
        "integration.allow_thrust_margin=true", "agents.uav1.params.mass=1.5", "agents.0.initial.rho=(0.1, 0, 0)",
        "agents.*.gains.K_nu=0.8", "seed=3",
    ])  # fmt: skip
    assert new.integration.duration == 2.0 and isinstance(new.integration.duration, float)
    assert new.integration.control == "continuous" and new.integration.record_every == 5
    assert new.integration.allow_thrust_margin is True and new.seed == 3
    a = new.agents[0]
    assert a.params.mass == 1.5 and a.initial.rho == (0.1, 0, 0)
    np.testing.assert_array_equal(a.gains.K_nu, 0.8 * np.eye(3))
    assert sc.integration.duration == 20.0 and sc.agents[0].params.mass == 1.0  # the original is untouched


def test_override_builds_an_optional_group_that_is_not_set():
    """--set "agents.0.robust={...}" builds the group (its defaults for the fields not given); it
    raised a bare AttributeError on the run's first use of the dict."""
    sc = registry.get(NAME)
    assert sc.agents[0].robust is None
    new = registry.override(sc, ["agents.0.robust={'thrust_alignment': 2.0}"])
    r = new.agents[0].robust
    assert r is not None and r.thrust_alignment == 2.0 and r.k_i == type(r)().k_i
    again = registry.override(
        new, ["agents.0.robust={'thrust_alignment': 2.0}", "agents.0.robust={'k_i': 0.5}"]
    )
    assert again.agents[0].robust == dataclasses.replace(r, k_i=0.5)  # an existing group: those fields only
    res = run(registry.override(new, ["integration.duration=0.2"]))
    assert res.ok


@pytest.mark.parametrize(
    "item, match",
    [
        ("integration.nope=1", r"integration\.nope: unknown key 'nope'"),
        ("nope=1", r"nope: unknown key 'nope'"),
        ("agents.uav9.params.mass=1", r"agents\.uav9\.params\.mass: unknown key 'uav9'"),
        ("agents.0.disturbance.force=(1,0,0)", r"agents\.0\.disturbance\.force: unknown key"),
        ("integration=1", r"integration: is a group"),
        ("integration.hold=1.5", r"integration\.hold: expected an integer"),
        ("integration.dt=fast", r"integration\.dt: expected a number"),
        ("agents.0.params.mass=-1", r"agents\.0\.params\.mass: agent 'uav1': mass: must be > 0"),
        ("integration.duration", r"expected KEY=VALUE"),
        # an optional group that is not set: built from a dict, or refused naming the key
        ("agents.0.robust=3", r"agents\.0\.robust: is a group that is not set; give its fields as a dict"),
        ("agents.0.robust={'thrust_alignmen': 2.0}", r"agents\.0\.robust: unknown key 'thrust_alignmen'"),
        ("agents.0.robust={'thrust_alignment': -1.0}", r"agents\.0\.robust: robust\.thrust_alignment: must be"),
        ("agents.0.initial.R={'a': 1}", r"agents\.0\.initial\.R: 'R' is not a group"),
    ],
)  # fmt: skip
def test_override_errors_name_the_key(item, match):
    with pytest.raises(ParameterError, match=match):
        registry.override(registry.get(NAME), [item])


def test_override_reads_a_number_or_its_word():
    """The unicycle gains' p is a number or "linear" (docs/scenario-files.md), as in a file: --set
    takes either, quoted or not, and back (it answered "expected a number": an audit finding)."""
    sc = registry.get("thesis-3.4-unicycles")
    lin = registry.override(sc, ['agents.*.gains.p="linear"'])
    assert all(a.gains.p is None for a in lin.agents)
    assert all(a.gains.p is None for a in registry.override(sc, ["agents.*.gains.p=linear"]).agents)
    assert all(a.gains.p == 2.0 for a in registry.override(lin, ["agents.*.gains.p=2"]).agents)
    with pytest.raises(ParameterError, match=r"agents\.\*\.gains\.p: expected a number, got 'lin'"):
        registry.override(sc, ["agents.*.gains.p=lin"])


# --- dataset ------------------------------------------------------------------------------------


def test_shape_error():
    rng = np.random.default_rng(0)
    rho, rho_r = rng.normal(size=(6, 4, 3)), rng.normal(size=(6, 4, 3))
    e = shape_error(rho, rho_r)
    assert e.shape == (6, 4) and np.all(e > 0)
    # independent of where the fleet is, zero for the reference shape anywhere
    np.testing.assert_allclose(shape_error(rho + [3.0, -1.0, 2.0], rho_r), e)
    np.testing.assert_allclose(shape_error(rho_r + [5.0, 1.0, -2.0], rho_r), 0.0, atol=1e-12)
    i = 2  # the definition, literally
    ref = np.mean([(rho[:, i] - rho[:, j]) - (rho_r[:, i] - rho_r[:, j]) for j in range(4) if j != i], axis=0)
    np.testing.assert_allclose(e[:, i], np.linalg.norm(ref, axis=-1))
    np.testing.assert_array_equal(shape_error(rho[:, :1], rho_r[:, :1]), np.zeros((6, 1)))


def test_dataset_round_trip_fleet_and_fault(tmp_path):
    """n = 3 agents, a run that faults part-way and the attrs, written and read back."""
    sc = _fleet(3, 1.0, "fleet-3", e_max=1.4)
    result = run(sc)
    assert result.fault is not None  # the position error passes e_max
    ds = to_dataset(result)
    assert list(ds.agent.values) == ["uav1", "uav2", "uav3"]
    assert ds.attrs["complete"] == 0 and '"what"' in ds.attrs["fault"]
    path = save_netcdf(result, tmp_path / "sub" / "r.nc")
    assert sorted(p.name for p in path.parent.iterdir()) == ["r.nc"]  # no temporary file left behind
    back = load_netcdf(path)
    for name in VARIABLES:
        np.testing.assert_array_equal(back[name].values, _stored(result, name), err_msg=name)
    _check_reload(path, result)
    np.testing.assert_array_equal(back.time.values, result.t)
    assert back.attrs["fault"] == ds.attrs["fault"] and back.attrs["n_agents"] == 3
    assert 0 < back.sizes["time"] < 101 and np.all(back.shape_err.values > 0)


def test_scenario_hash_sees_hidden_fields():
    a, b = thesis_single(), thesis_single()
    assert scenario_sha256(a) == scenario_sha256(b)
    nearly = registry.override(a, ["integration.duration=19.999999999999996"])
    assert scenario_sha256(nearly) != scenario_sha256(a)
    # the default repr hides a signal's parameters; the hash does not
    params = np.array(a.formation.rho_f.params)
    params[0, 0] += 1e-9
    c = dataclasses.replace(a, formation=dataclasses.replace(a.formation, rho_f=type(a.formation.rho_f)(
        params, a.formation.rho_f.description)))  # fmt: skip
    assert repr(c) == repr(a) and scenario_sha256(c) != scenario_sha256(a)


# --- run ----------------------------------------------------------------------------------------


def test_run_writes_files(cli_run):
    rc, out = cli_run
    assert rc == 0
    assert {p.name for p in out.iterdir()} == FILES  # and no temporary files
    for stem in ("errors", "paths"):
        png = (out / f"{stem}.png").read_bytes()
        assert len(png) > 1000 and png.startswith(b"\x89PNG\r\n\x1a\n")


def test_run_pdf(tmp_path, capsys):
    """--pdf adds a vector PDF of every figure (written by the figure process, atomically)."""
    out = tmp_path / "p"
    assert cli.main(["run", NAME, "--out", str(out), "--quiet", "--pdf", *SHORT]) == 0
    assert {p.name for p in out.iterdir()} == FILES | {"errors.pdf", "paths.pdf"}
    for stem in ("errors", "paths"):
        pdf = (out / f"{stem}.pdf").read_bytes()
        assert pdf.startswith(b"%PDF") and pdf.rstrip().endswith(b"%%EOF") and len(pdf) > 5000
    assert capsys.readouterr().err == ""


def test_run_dataset_layout(cli_run):
    _, out = cli_run
    ds = xr.open_dataset(out / "result.nc", engine="h5netcdf")
    try:
        assert list(ds.component.values) == ["x", "y", "z"] and list(ds.agent.values) == ["uav1"]
        assert ds.sizes["time"] == 201 and ds.time.values[-1] == pytest.approx(2.0)
        for name in VECTORS:
            assert ds[name].dims == ("time", "agent", "component"), name
        for name in SCALARS:
            assert ds[name].dims == ("time", "agent"), name
        for name in MATRICES:
            assert ds[name].dims == ("time", "agent", "row", "col"), name
        for name in [*VECTORS, *SCALARS, *MATRICES]:
            assert ds[name].attrs["units"] and ds[name].attrs["description"], name
            assert ds[name].dtype == (np.float32 if name in DERIVED else np.float64), name
            assert ("stored_as" in ds[name].attrs) == (name in DERIVED), name
        assert (
            ds.rho.attrs["units"] == "m"
            and ds.omega.attrs["units"] == "rad s-1"
            and ds.f.attrs["units"] == "N"
        )
        a = ds.attrs
        assert a["scenario"] == NAME and a["fleetform_version"] == __version__ and a["seed"] == 0
        assert len(a["scenario_sha256"]) == 64 and a["fault"] == "none" and a["created"]
        assert a["duration"] == 2.0 and a["dt"] == 1e-3
        np.testing.assert_array_equal(ds.shape_err.values, 0.0)
    finally:
        ds.close()


def test_run_round_trips_losslessly(cli_run, short_result):
    _, out = cli_run
    ds = load_netcdf(out / "result.nc")
    np.testing.assert_array_equal(ds.time.values, short_result.t)
    for name in VARIABLES:
        np.testing.assert_array_equal(ds[name].values, _stored(short_result, name), err_msg=name)
    _check_reload(out / "result.nc", short_result)
    assert ds.attrs["scenario_sha256"] == scenario_sha256(short_result.scenario)


def test_run_summary_and_default_out(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", NAME, "--set", "integration.duration=0.5"]) == 0
    assert {p.name for p in (tmp_path / "out" / NAME).iterdir()} == FILES
    text = capsys.readouterr().out
    assert NAME in text and "‖ρ_e‖" in text and "without fault" in text and "result.nc" in text


@pytest.mark.parametrize(
    "e_max, samples", [(0.6, (1, 200)), (0.1, (1, 1))]
)  # part-way; at t = 0 (the faulted sample is kept)
def test_run_fault_writes_partial_result_and_exits_1(e_max, samples, tmp_path, capsys):
    out = tmp_path / "f"
    assert cli.main(["run", NAME, "--out", str(out), "--quiet", "--set", f"integration.e_max={e_max}"]) == 1
    line = _one_error_line(capsys.readouterr().err)
    assert "faulted" in line and "position error beyond the divergence limit" in line
    assert {p.name for p in out.iterdir()} == FILES
    ds = load_netcdf(out / "result.nc")
    assert ds.attrs["complete"] == 0 and "divergence" in ds.attrs["fault"]
    assert samples[0] <= ds.sizes["time"] <= samples[1]


@pytest.mark.parametrize("command", ["run", "check"])
def test_unknown_scenario_exits_2(command, tmp_path, capsys):
    argv = [command, "no-such-scenario"] + (["--out", str(tmp_path / "x")] if command == "run" else [])
    assert cli.main(argv) == 2
    cap = capsys.readouterr()
    line = _one_error_line(cap.err)
    assert "unknown name 'no-such-scenario'" in line and NAME in line and cap.out == ""
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize(
    "item, key", [("integration.dt=-1", "integration.dt"), ("integration.bogus=1", "integration.bogus")]
)
def test_bad_set_exits_2_naming_the_key(item, key, tmp_path, capsys):
    assert cli.main(["run", NAME, "--out", str(tmp_path / "x"), "--set", item]) == 2
    assert key in _one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "x").exists()  # nothing is written for bad input


# --- scenarios and check ------------------------------------------------------------------------


def test_scenarios_lists_names(capsys):
    assert cli.main(["scenarios"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == len(registry.SCENARIOS)
    assert lines[0].split()[0] == NAME and registry.describe(NAME) in lines[0]


def test_check(capsys):
    assert cli.main(["check", NAME]) == 0
    out = capsys.readouterr().out
    assert "valid" in out and "uav1" in out and "f_r_min" in out and "8.87" in out


def test_check_invalid_exits_2(capsys):
    assert cli.main(["check", NAME, "--set", "agents.uav1.gains.k_rho=9"]) == 2
    assert "f > 0 and f_d3 > 0 are not guaranteed" in _one_error_line(capsys.readouterr().err)


# --- demo ---------------------------------------------------------------------------------------


@pytest.fixture
def short_registry(monkeypatch):
    """The shipped scenario at 1 s, a 3-agent fleet and one that faults."""
    desc = registry.SCENARIOS[NAME][1]
    scenarios = {
        NAME: (lambda: thesis_single(duration=1.0), desc),
        "fleet-3": (lambda: _fleet(3, 1.0, "fleet-3"), "three agents"),
        "faulty": (lambda: _fleet(2, 1.0, "faulty", e_max=1.6), "a run that faults"),
    }
    monkeypatch.setattr(registry, "SCENARIOS", scenarios)
    return scenarios


def test_demo(short_registry, tmp_path, capsys):
    out = tmp_path / "tmp"
    assert cli.main(["demo", "--out", str(out)]) == 1  # "faulty" faults
    cap = capsys.readouterr()
    assert "faulty" in cap.err and "faulted" in cap.err
    fleet = {f"fleet-{k}.png" for k in ("error-magnitudes", "paths", "tracking-coupling")}
    for name in short_registry:
        want = FILES | (fleet if name != NAME else set())  # Figures 4.3–4.7 for fleets
        assert {p.name for p in (out / name).iterdir()} == want, name
    report = (out / "report.md").read_text(encoding="utf-8")
    for name, (_, desc) in short_registry.items():
        assert f"## {name}" in report and desc in report
        assert f"]({name}/errors.png)" in report and f"]({name}/paths.png)" in report
        assert f"]({name}/result.nc)" in report
    assert "FAULT" in report and "position error beyond the divergence limit" in report
    assert "| uav3 |" in report
    assert {p.name for p in out.iterdir()} == {*short_registry, "report.md", "report.html"}
    page = (out / "report.html").read_text(encoding="utf-8")
    # figures are linked from the study folders, not embedded (the page stays small)
    assert "data:image" not in page and page.count('src="fleet-3/') >= 2 and len(page) < 100_000
    assert (
        page.count("<table>") == len(short_registry) + 1 and "fleet-3/report.html" in page
    )  # summary + each


def test_demo_ok_and_bad_set(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(registry, "SCENARIOS", {NAME: (lambda: thesis_single(duration=0.5), "short")})
    assert cli.main(["demo", "--out", str(tmp_path / "d"), "--quiet"]) == 0
    assert capsys.readouterr().out == ""
    assert (tmp_path / "d" / "report.md").exists()
    assert cli.main(["demo", "--out", str(tmp_path / "e"), "--set", "integration.dt=-1"]) == 2
    assert "integration.dt" in _one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "e").exists()


def test_demo_records_at_its_interval_unless_told(short_registry, tmp_path, capsys, monkeypatch):
    """The demo records every RECORD_DT = 0.1 s (record_every 100 at dt = 1 ms) instead of the scenario's 10;
    --record-dt 0 and an explicit --set integration.record_every keep what they say; the files
    still reload bit for bit (what is stored is stored whole)."""
    from fleetform.cli import demo

    monkeypatch.setattr(demo, "MIN_SAMPLES", 10)  # the 1 s runs: 0.1 s gives 10 samples
    demo_record_every = demo.demo_record_every
    sc = short_registry[NAME][0]()
    assert demo.RECORD_DT == 0.1
    assert sc.integration.record_every == 10 and demo_record_every(sc, 0.1) == 100
    out = tmp_path / "d"
    assert cli.main(["demo", "--out", str(out), "--quiet"]) == 1  # "faulty" faults
    ds = load_netcdf(out / NAME / "result.nc")
    assert ds.attrs["record_every"] == 100 and ds.sizes["time"] == 11  # 1 s every 0.1 s
    back = SimResult.from_netcdf(out / NAME / "result.nc")
    again = run(dataclasses.replace(sc, integration=dataclasses.replace(sc.integration, record_every=100)))
    for key in ("t", "X", "U", "A", "S", "P"):
        np.testing.assert_array_equal(getattr(back, key), getattr(again, key), err_msg=key)
    page = (out / "report.html").read_text(encoding="utf-8")
    for name in short_registry:  # the top-level page links every study's own page
        assert f'href="{name}/report.html"' in page, name
    # the other two settings on the one study alone (its figures are what take the time)
    monkeypatch.setattr(registry, "SCENARIOS", {NAME: short_registry[NAME]})
    assert cli.main(["demo", "--out", str(tmp_path / "own"), "--quiet", "--record-dt", "0"]) == 0
    assert load_netcdf(tmp_path / "own" / NAME / "result.nc").attrs["record_every"] == 10
    argv = ["demo", "--out", str(tmp_path / "set"), "--quiet", "--set", "integration.record_every=20"]
    assert cli.main(argv) == 0
    assert load_netcdf(tmp_path / "set" / NAME / "result.nc").attrs["record_every"] == 20
    capsys.readouterr()
    assert cli.main(["demo", "--out", str(tmp_path / "bad"), "--record-dt", "-1"]) == 2
    assert "--record-dt" in _one_error_line(capsys.readouterr().err) and not (tmp_path / "bad").exists()


def test_demo_interval_never_lowers_and_bounds_a_large_fleet():
    from fleetform.cli.demo import AGENT_SAMPLES, MIN_SAMPLES, RECORD_DT, demo_record_every

    for name in registry.names():
        sc = registry.get(name)
        k, integ = demo_record_every(sc, RECORD_DT), sc.integration
        samples = integ.duration / (k * integ.dt)
        assert k >= integ.record_every, name
        assert samples * len(sc.agents) <= 1.05 * AGENT_SAMPLES or k == integ.record_every, name
        short = samples < 0.95 * MIN_SAMPLES  # only where the fleet's budget asks for it
        assert not short or k == integ.record_every or samples * len(sc.agents) >= 0.95 * AGENT_SAMPLES, name
        assert demo_record_every(sc, 0.0) == integ.record_every


def test_report_budget_leaves_small_fleets_alone_and_bounds_large_ones():
    from fleetform.viz.report_data import AGENT_FRAMES, AGENT_POINTS, MAX_PLOT_POINTS, MIN_FRAMES, budget

    for n in (1, 2, 5, 20):
        assert budget(n, 600) == (600, MAX_PLOT_POINTS) and budget(n, 50) == (50, MAX_PLOT_POINTS)
    assert budget(5, 5000) == (5000, 5000)  # what is asked, for a small fleet
    for n in (21, 200, 10_000):
        frames, points = budget(n, 600)
        assert frames <= 600 and points <= MAX_PLOT_POINTS
        assert frames * n <= AGENT_FRAMES or frames == MIN_FRAMES
        assert points * n <= AGENT_POINTS or points == max(frames, 200)
    assert budget(200, 600) == (60, 200)


def test_check_does_not_import_what_it_does_not_use():
    """Issue 11: `fleetform check` of a plain scenario loads neither scipy.stats (the measured runs'
    χ² gates) nor scipy.spatial (robust-inverted's attitudes), nor matplotlib or xarray: each costs
    a second or more of a first minute (docs/design.md); nor scipy.linalg, which numba's BLAS
    probe imported (≈ 0.2–0.3 s of a warm check; fleetform._jit defers it)."""
    import subprocess
    import sys

    code = (
        "import sys\nfrom fleetform.cli import main\nrc = main(['check', 'thesis-4.3-single'])\n"
        "heavy = [m for m in ('scipy.linalg', 'scipy.stats', 'scipy.spatial', 'matplotlib', 'xarray') if m in sys.modules]\n"
        "print('HEAVY', heavy)\nsys.exit(rc)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "HEAVY []" in out.stdout, out.stdout


def test_run_does_not_import_matplotlib_in_its_own_process(tmp_path):
    """Issue 11: `fleetform run` draws its figures in the process it forks at the start; its own
    process writes result.nc and the report, whose agent colours (up to 10 agents) come from
    fleetform.viz.palette, so it never imports matplotlib (≈ 0.23 s), and every file is there."""
    import subprocess
    import sys

    out = tmp_path / "out"
    code = (
        "import sys\nfrom fleetform import cli\ncli.without_dask()\n"
        "rc = cli.main(['run', 'thesis-4.3-pair-k1', '--set', 'integration.duration=0.5', '--out', sys.argv[1], '-q'])\n"
        "print('MPL', 'matplotlib' in sys.modules)\nsys.exit(rc)\n"
    )
    p = subprocess.run([sys.executable, "-c", code, str(out)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert "MPL False" in p.stdout, p.stdout
    want = {"result.nc", "errors.png", "paths.png", "report.html"} | {
        f"fleet-{k}.png" for k in ("error-magnitudes", "paths", "tracking-coupling")
    }
    assert {f.name for f in out.iterdir()} == want
