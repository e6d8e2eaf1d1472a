"""Front-door audit findings (CLI, --set, scenario and result files): each test failed on the code
before its fix."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from fleetform import cli
from fleetform.geometry.rotations import matrix_from_rpy
from fleetform.scenarios import registry
from fleetform.scenarios.files import dumps, loads

FILES = Path(registry.__file__).parent / "files"


def test_set_rpy_clears_a_given_R_and_set_R_clears_rpy():
    """--set initial.rpy on an agent given by R was ignored (R won) and made the scenario
    unwritable ('rpy: unused when R is given')."""
    base = registry.get("robust-inverted")
    assert base.agents[0].initial.R is not None
    sc = registry.override(base, ["agents.0.initial.rpy=[0,0,1]"])
    ini = sc.agents[0].initial
    assert ini.R is None and tuple(ini.rpy) == (0, 0, 1)
    np.testing.assert_array_equal(ini.rotation(), matrix_from_rpy(np.array([0.0, 0.0, 1.0])))
    assert loads(dumps(sc)).agents[0].initial.R is None  # writable again
    back = registry.override(sc, ["agents.0.initial.R=[[1,0,0],[0,1,0],[0,0,1]]"])
    assert tuple(back.agents[0].initial.rpy) == (0, 0, 0)
    np.testing.assert_array_equal(back.agents[0].initial.rotation(), np.eye(3))
    dumps(back)


def test_run_refuses_an_unstorable_scenario_before_the_run(tmp_path, capsys):
    """A scenario the writer refuses used to run and be saved with scenario_toml = "" (every
    exception swallowed); plot/report/export of it then failed."""
    out = tmp_path / "o"
    rc = cli.main(["run", "thesis-4.3-single", "--set", "integration.duration=0.1", "--set",
                   "agents.0.printed_forms=1", "--out", str(out), "-q"])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert rc == 2 and not out.exists()
    assert len(err.splitlines()) == 1 and "cannot be stored" in err and "printed_forms" in err


def test_result_records_the_sensing_seed_and_the_schema_says_seed_is_a_label():
    """The result recorded only the top-level seed, which no run reads; a measured run's noise
    comes from sensing.seed."""
    from fleetform.scenarios.schema import ScenarioModel
    from fleetform.sim.dataset import to_dataset
    from fleetform.sim.run import run

    sc = registry.override(registry.get("appendix-a-pair-observer"),
                           ["integration.duration=0.2", "sensing.seed=7", "seed=3"])  # fmt: skip
    ds = to_dataset(run(sc))
    assert ds.attrs["sensing_seed"] == 7 and ds.attrs["seed"] == 3
    plain = to_dataset(
        run(registry.override(registry.get("thesis-4.3-single"), ["integration.duration=0.1"]))
    )
    assert "sensing_seed" not in plain.attrs
    assert "no run reads it" in ScenarioModel.model_fields["seed"].description


@pytest.mark.parametrize("field", ["hold", "record_every"])
def test_hold_and_record_every_above_int64_are_refused(field, tmp_path, capsys):
    """Above 2**63 - 1 they passed check and crashed the run inside numba ('Int value is too large')."""
    big = 2**63
    rc = cli.main(["check", "thesis-4.3-single", "--set", f"integration.{field}={big}"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and f"integration.{field}" in err and str(big) in err and len(err.splitlines()) == 1
    src = (FILES / "thesis-4.3-single.toml").read_text()
    path = tmp_path / "big.toml"
    path.write_text(re.sub(rf"(?m)^{field} = .*$", f"{field} = {big}", src))
    assert cli.main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert f"integration.{field}" in err and str(big) in err and len(err.splitlines()) == 1
    assert cli.main(["check", "thesis-4.3-single", "--set", f"integration.{field}={big - 1}"]) == 0


def _strict(text: str):
    def refuse(token):
        raise ValueError(f"non-standard JSON token {token}")

    return json.loads(text, parse_constant=refuse)


def test_check_json_and_the_analysis_attribute_are_strict_json(tmp_path, capsys):
    """A condition number inf was printed as the token Infinity, which strict parsers refuse."""
    name, k = "thesis-4.3-pair-k1-consensus", "coupling.edges.0.k_rho=0.5"  # K̃_ρ singular: cond inf
    assert cli.main(["check", name, "--set", k, "--json"]) == 0
    doc = _strict(capsys.readouterr().out)
    assert doc["K_tilde_rho_condition"] == "inf"
    from fleetform.sim.dataset import load_netcdf, to_dataset
    from fleetform.sim.result import load_result
    from fleetform.sim.run import run

    res = run(registry.override(registry.get(name), [k, "integration.duration=0.1"]))
    assert res.analysis["K_tilde_rho_condition"] == math.inf
    ds = to_dataset(res)
    assert _strict(ds.attrs["analysis"])["K_tilde_rho_condition"] == "inf"
    res.to_netcdf(tmp_path / "r.nc")
    assert _strict(load_netcdf(tmp_path / "r.nc").attrs["analysis"])["K_tilde_rho_condition"] == "inf"
    back = load_result(tmp_path / "r.nc")
    assert back.analysis["K_tilde_rho_condition"] == math.inf  # read back as a number


def test_check_says_edges_under_law_none_are_unused(capsys):
    """law none with edges printed '1 edge …' and '1 component: {uav1, uav2}' as if coupled."""
    assert cli.main(["check", "thesis-4.3-pair-k5", "--set", "coupling.law=none"]) == 0
    out = capsys.readouterr().out
    assert "1 edge, unused: law none couples no agents" in out
    assert "2 components: {uav1}; {uav2}" in out
    assert cli.main(["check", "thesis-4.3-pair-k5"]) == 0
    out = capsys.readouterr().out
    assert "unused" not in out and "1 component: {uav1, uav2}" in out


@pytest.mark.parametrize(
    "args",
    [["report", "{r}", "--out", "{d}"], ["export", "{r}", "--csv", "{d}"], ["export", "{r}", "--mat", "{d}"]],
)
def test_a_directory_as_the_output_file_is_named_and_exits_2(args, tmp_path, capsys):
    """It exited 1 naming the writer's temporary file ('.single.6diu0dxf.tmp: is a directory')."""
    from fleetform.sim.run import run

    r = tmp_path / "result.nc"
    run(registry.override(registry.get("thesis-4.3-single"), ["integration.duration=0.05"])).to_netcdf(r)
    d = tmp_path / "target"
    d.mkdir()
    assert cli.main([a.format(r=r, d=d) for a in args]) == 2
    err = capsys.readouterr().err.strip()
    assert f"{d}: is a directory" in err and ".tmp" not in err and len(err.splitlines()) == 1
    assert list(d.iterdir()) == []


def test_export_to_a_directory_from_python_names_it(tmp_path):
    from fleetform.sim import export
    from fleetform.sim.run import run

    res = run(registry.override(registry.get("thesis-4.3-single"), ["integration.duration=0.05"]))
    with pytest.raises(IsADirectoryError) as info:
        export.to_csv(res, tmp_path)
    assert info.value.filename == str(tmp_path)


def test_a_reused_out_folder_loses_the_earlier_runs_figures_only(tmp_path, capsys):
    """A fleet's fleet-*.png stayed beside a single agent's new result in a reused --out."""
    out = tmp_path / "o"
    out.mkdir()
    stale = ["fleet-paths.png", "fleet-error-magnitudes.pdf", "estimation.png", "wheels.png"]
    other = ["notes.png", "fleet-paths.txt", "my-errors.png", "x.csv"]
    for name in stale + other:
        (out / name).write_text("old")
    assert cli.main(["run", "thesis-4.3-single", "--set", "integration.duration=0.1", "--out", str(out)]) == 0
    said = " ".join(capsys.readouterr().out.split())
    assert all(not (out / n).exists() for n in stale)
    assert all((out / n).read_text() == "old" for n in other)
    assert {"errors.png", "paths.png", "result.nc", "report.html"} <= {p.name for p in out.iterdir()}
    assert "Removed the earlier run's figures" in said and "fleet-paths.png" in said
    (out / "wheels.pdf").write_text("old")
    assert cli.main(["plot", str(out), "-q"]) == 0
    assert not (out / "wheels.pdf").exists() and (out / "notes.png").exists()


def test_every_set_example_of_demos_help_is_valid_for_every_study():
    """demo --help suggested agents.uav1.params.mass=1.2: unicycles have no uav1 and
    appendix-a-saturation cannot hover a heavier uav1 (the demo exited 2)."""
    from fleetform import api
    from fleetform.cli import build_parser

    parser = build_parser()
    demo = parser._subparsers._group_actions[0].choices["demo"]
    text = next(a.help for a in demo._actions if "--set" in a.option_strings)
    examples = re.findall(r"[\w.*]+=[\w.]+", text)
    assert examples
    for example in examples:
        for name in registry.names():
            api.check(registry.override(registry.get(name), [example]))


def test_the_tutorial_states_each_result_variables_shape():
    """The tutorial said every SimResult variable is time × agent × component."""
    from fleetform.sim.run import run

    text = " ".join((Path(__file__).parents[2] / "docs" / "tutorial.md").read_text().split())
    res = run(registry.override(registry.get("thesis-4.3-pair-k5"), ["integration.duration=0.05"]))
    nt, n = res.t.shape[0], 2
    for head, shape in (("Vectors are arrays of time × agent × 3", (nt, n, 3)),
                        ("scalars per agent are time × agent", (nt, n)),
                        ("rotation matrices are time × agent × 3 × 3", (nt, n, 3, 3))):  # fmt: skip
        assert head in text
        names = re.findall(r"`(\w+)`", text.split(head, 1)[1].split(")", 1)[0])
        assert names and all(getattr(res, name).shape == shape for name in names), (head, names)
    assert "Each is an array of time × agent × component" not in text


def test_the_stale_figure_names_cover_every_figure_the_writer_makes(tmp_path):
    """cli.common.FIGURE_FILES is a literal list (no matplotlib in a run's process): compare it."""
    from fleetform.cli.common import FIGURE_FILES
    from fleetform.sim.run import run
    from fleetform.viz.fleet import FLEET_FIGURES

    assert {f"fleet-{k}.png" for k in FLEET_FIGURES} <= FIGURE_FILES
    sc = registry.override(registry.get("appendix-a-pair-observer"), ["integration.duration=0.2"])
    files = run(sc).plot(tmp_path, formats=("png", "pdf"))
    assert {f.name for f in files} <= FIGURE_FILES


def test_the_python_api_bounds_the_step_counts_too():
    """Integration built in Python: hold, record_every and check_samples above 2**63 − 1 are
    refused naming the field (the file and --set paths already were)."""
    from fleetform.errors import ParameterError
    from fleetform.sim.model import Integration

    for name in ("hold", "record_every", "check_samples"):
        with pytest.raises(
            ParameterError, match=rf"^integration\.{name}: must be an integer in 1 … 2\*\*63 − 1, got {2**64}"
        ):
            Integration(**{name: 2**64}).validate()
        Integration(**{name: 2**63 - 1}).validate()


def test_a_signal_error_names_its_file_and_field_once(tmp_path, capsys):
    """A line whose v has fewer values than p0: one line naming the file and formation.psi.v, each
    once (it read "F: formation.psi: F: formation.psi.v: …", an audit finding)."""
    from fleetform.scenarios.files import SHIPPED_DIR

    text = (SHIPPED_DIR / "thesis-4.3-pair-k5.toml").read_text(encoding="utf-8")
    bad = re.sub(r"(?m)^psi = .*$", 'psi = { kind = "line", p0 = [0.0, 1.0], v = [1.0] }', text)
    f = tmp_path / "psi.toml"
    f.write_text(bad, encoding="utf-8")
    assert cli.main(["check", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"error: {f}: formation.psi.v: must have as many values as p0 (2), got [1.0]", err
