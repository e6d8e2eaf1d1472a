"""A new user's first minutes: a misspelt scenario name gets "did you mean", an unknown option
gets the command's own usage, and the fleet figures read as a paper's would (snapshot labels off
the curves, identical curves visible and said to be identical, no subscript touching an axis)."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest

from fleetform import cli
from fleetform.scenarios import registry
from fleetform.sim.run import run
from fleetform.viz.fleet import fleet_paths_figure, tracking_vs_coupling_figure

matplotlib.use("Agg")


def test_misspelt_scenario_name_gets_the_closest(capsys):
    assert cli.main(["check", "thesis-4.3-pair-k6"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "did you mean 'thesis-4.3-pair-k" in err[0], err
    assert "thesis-3.4-unicycles" not in err[0]  # not the whole list
    assert cli.main(["check", "zzzz"]) == 2  # nothing close: the list of names
    assert "known: thesis-4.3-single" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["run", "check", "demo"])
def test_unknown_option_prints_the_commands_usage(command, capsys):
    argv = [command, *(["thesis-4.3-single"] if command != "demo" else []), "--bogus"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"usage: fleetform {command} ") and "unrecognized arguments: --bogus" in err, err


@pytest.fixture(scope="module")
def pair():
    sc = registry.override(registry.get("thesis-4.3-pair-k1"), ["integration.duration=3"])
    return run(sc)


def test_identical_curves_are_drawn_distinct_and_said_to_be_identical(pair):
    fig = tracking_vs_coupling_figure(pair)
    ax = fig.axes[1]
    lines = {ln.get_gid(): ln for ln in ax.get_lines()}
    a, b = lines["rho_eps:uav1"], lines["rho_eps:uav2"]
    np.testing.assert_allclose(a.get_ydata(), b.get_ydata(), rtol=0, atol=1e-12)  # the pair's symmetry
    assert a.get_linestyle() == "-" and b.get_linestyle() != "-"
    notes = [t.get_text() for t in ax.texts if t.get_gid() == "identical"]
    assert notes == ["identical curves (dashed on top): uav2 = uav1"]
    other = {ln.get_gid(): ln for ln in fig.axes[0].get_lines()}  # different curves stay solid
    assert other["rho_e:uav2"].get_linestyle() == "-"
    assert "\\sum" not in ax.get_title()  # Σ with its subscript beside it, not under it


def test_snapshot_labels_sit_beside_the_formation_on_a_box(pair):
    fig = fleet_paths_figure(pair)
    ax = fig.axes[0]
    labels = [t for t in ax.texts if str(t.get_gid()).startswith("t_label:")]
    assert len(labels) >= 3
    rho = np.asarray(pair.rho, dtype=float)
    for lab in labels:
        k = int(lab.get_gid().split(":")[1])
        east = lab.get_position()[0]
        assert east > np.max(rho[k, :, 1])  # past the easternmost agent: not on the curves
        assert lab.get_bbox_patch() is not None and lab.get_ha() == "left"
