"""Sweep specs: seeded draws (reproducible, distributed as documented) and bad input rejected
for the whole sweep before any work, naming the axis, the index and the field."""

from __future__ import annotations

import numpy as np
import pytest

from fleetform.cli import main
from fleetform.errors import ParameterError
from fleetform.sweep.engine import run_sweep
from fleetform.sweep.plan import make_plan
from fleetform.sweep.spec import SPECS_DIR, axis_values, load, parse, shipped
from fleetform.sweep.store import Store

PAIR = str(SPECS_DIR / "bases" / "thesis-pair.toml")  # the thesis pair with real-valued coupling gains


def spec_dict(**kw) -> dict:
    d = {
        "name": "t",
        "base": "thesis-4.3-single",
        "set": ["integration.duration=0.05"],
        "seed": 7,
        "batch_runs": 2,
        "summary": {"window": 0.05},  # at most the duration (the default, 1 s, is longer)
        "axis": [{"field": "agents.0.gains.k_rho", "values": [0.5, 1.0, 1.5]}],
    }
    d.update(kw)
    return d


def test_so3_draws_are_rotations_uniform_and_reproducible():
    spec = load(spec_dict(axis=[{"field": "agents.0.initial.R", "draw": "so3", "num": 4000}]))
    R = np.asarray(axis_values(spec, 0))
    assert R.shape == (4000, 3, 3)
    assert np.allclose(np.einsum("kji,kjl->kil", R, R), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0)
    # Haar measure: E[R] = 0 (each entry's std of the mean is 1/sqrt(3·4000) ≈ 0.009), and the
    # rotation angle has density (1 − cos θ)/π, so E[cos θ] = −1/2 ... E[tr R] = 0
    assert np.abs(R.mean(axis=0)).max() < 0.05
    # the same spec draws the same values; a longer axis keeps the earlier draws
    again = load(spec_dict(axis=[{"field": "agents.0.initial.R", "draw": "so3", "num": 4100}]))
    assert np.array_equal(np.asarray(axis_values(again, 0))[:4000], R)
    other = load(spec_dict(seed=8, axis=[{"field": "agents.0.initial.R", "draw": "so3", "num": 4000}]))
    assert not np.array_equal(np.asarray(axis_values(other, 0)), R)


def test_ball_and_uniform_draws():
    spec = load(spec_dict(axis=[
        {"field": "agents.0.initial.rho", "draw": "ball", "radius": 2.0, "num": 4000, "dim": "s"},
        {"field": "agents.0.initial.nu", "draw": "uniform", "low": [-1, 0, 2], "high": [1, 0.5, 3], "dim": "s"},
    ]))  # fmt: skip
    centre = np.array([1.0, -2.0, 0.5])
    off = np.asarray(axis_values(spec, 0, centre)) - centre
    r = np.linalg.norm(off, axis=1)
    assert r.max() <= 2.0
    assert abs((r < 1.0).mean() - 1 / 8) < 0.02  # uniform in the ball: P(r < R/2) = 1/8
    assert np.abs(off.mean(axis=0)).max() < 0.06
    u = np.asarray(axis_values(spec, 1))
    assert np.all(u >= [-1, 0, 2]) and np.all(u <= [1, 0.5, 3])


@pytest.mark.parametrize(
    "change, words",
    [
        ({"axis": [{"field": "agents.0.gains.k_rhoo", "values": [1.0]}]}, ["axis[0]", "k_rhoo", "index 0"]),
        ({"axis": [{"field": "agents.0.gains.k_rho", "values": [1.0, -1.0]}]}, ["index 1", "agents.0.gains.k_rho", "uav1", "-1.0"]),
        ({"axis": [{"field": "agents.0.gains.k_rho", "grid": [0, 1]}]}, ["axis[0]", "grid"]),
        ({"axis": [{"field": "agents.0.initial.R", "draw": "sphere", "num": 2}]}, ["axis[0]", "draw"]),
        ({"axis": [{"field": "agents.0.gains.k_rho", "values": [1.0], "dim": "a"},
                   {"field": "agents.0.gains.kappa", "values": [1.0, 2.0], "dim": "a"}]},
         ["axis[1]", "agents.0.gains.kappa", "zipped"]),
        ({"set": ["integration.dt=-1"]}, ["sweep.set", "integration.dt", "-1"]),
        ({"set": ["integration.dtt=1"]}, ["sweep.set[0]", "integration.dtt"]),
        ({"batch_runs": 0}, ["batch_runs"]),
        ({"summary": {"keep": ["converged", "fastest"]}}, ["summary.keep", "fastest"]),
        ({"summary": {"epsilon": {"tracking": 0.0}}}, ["epsilon.tracking"]),
        # initial states only: after the first run's full check the runs' initial states are
        # built alone (plan._initial_run); a bad one in a later run is still named the same way
        ({"axis": [{"field": "agents.0.initial.R", "values": [[[1, 0, 0], [0, 1, 0], [0, 0, 1]]] * 2
                    + [[[1, 0, 0], [0, 1, 0], [0, 0, 2]]]}]},
         ["run 2", "index 2", "agents.0.initial.R", "not a rotation matrix"]),
        ({"axis": [{"field": "agents.uav1.initial.rho", "values": [[0, 0, -1], [0, 0, -1.5], [0, 0]]}]},
         ["index 2", "agents.uav1.initial.rho", "3 values"]),
        ({"axis": [{"field": "agents.*.initial.nu", "values": [[0, 0, 0], [1, 0, 0]], "dim": "a"},
                   {"field": "agents.0.initial.omega", "values": [[0, 0, 0], [0, 1]], "dim": "b"}]},
         ["run 1", "axis b index 1", "agents.0.initial.omega", "3 values"]),
    ],
)  # fmt: skip
def test_bad_spec_rejected_naming_axis_index_and_field(change, words):
    with pytest.raises(ParameterError) as exc:
        make_plan(load(spec_dict(**change)))
    msg = str(exc.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


@pytest.mark.parametrize(
    "axis, words",
    [
        ({"field": "agents.0.initial.rho", "draw": "uniform", "low": [0, 0], "high": [1, 1]},
         ["axis[0] (agents.0.initial.rho)", "uniform", "low has shape (2,)", "high shape (2,)", "(3,)"]),
        ({"field": "agents.0.initial.rho", "draw": "uniform", "low": [0, 0, 0], "high": [1, 1]},
         ["axis[0] (agents.0.initial.rho)", "low has shape (3,)", "high shape (2,)"]),
        ({"field": "agents.0.initial.nu", "draw": "normal", "mean": 0.0, "std": [1, 1, 1, 1]},
         ["axis[0] (agents.0.initial.nu)", "normal", "mean has shape ()", "std shape (4,)", "(3,)"]),
        # broadcastable, but to a bigger shape than the field's: (3, 1) with (3,) makes 3 x 3 values
        ({"field": "agents.0.initial.nu", "draw": "normal", "mean": [[0], [0], [0]], "std": 1.0},
         ["axis[0] (agents.0.initial.nu)", "mean has shape (3, 1)", "(3,)"]),
        ({"field": "agents.0.gains.k_rho", "draw": "uniform", "low": [0.5, 0.5], "high": [1, 1]},
         ["axis[0] (agents.0.gains.k_rho)", "low has shape (2,)", "shape ()"]),
        ({"field": "agents.0.gains.k_rho", "draw": "ball", "radius": 1.0},
         ["axis[0] (agents.0.gains.k_rho)", "ball", "3-vector", "shape ()"]),
    ],
)  # fmt: skip
def test_draw_parameters_of_the_wrong_shape_are_refused_naming_the_axis(axis, words):
    with pytest.raises(ParameterError) as exc:
        make_plan(load(spec_dict(axis=[{**axis, "num": 3}])))
    msg = str(exc.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_draw_parameters_that_fit_the_field_are_drawn_in_its_shape():
    plan = make_plan(load(spec_dict(axis=[
        {"field": "agents.0.initial.rho", "draw": "uniform", "low": -1.0, "high": [1, 2, 3], "num": 3, "dim": "s"},
        {"field": "agents.0.initial.nu", "draw": "normal", "mean": [0, 0, 1], "std": 0.5, "dim": "s"},
        {"field": "agents.0.gains.k_rho", "draw": "uniform", "low": 0.5, "high": 1.5, "dim": "s"},
    ])))  # fmt: skip
    rho, nu, k = (np.asarray(v, dtype=float) for v in plan.values)
    assert rho.shape == (3, 3) and nu.shape == (3, 3) and k.shape == (3,)
    assert np.all(rho >= -1.0) and np.all(rho <= [1, 2, 3])
    assert np.all((k >= 0.5) & (k <= 1.5))


def test_cli_draw_bounds_of_the_wrong_shape_exit_2_with_one_line(tmp_path, capsys):
    spec = tmp_path / "s3.toml"
    spec.write_text('base = "thesis-4.3-single"\nset = ["integration.duration=0.05"]\n[summary]\nwindow = 0.05\n'
                    '[[axis]]\nfield = "agents.0.initial.rho"\ndraw = "uniform"\nlow = [0, 0]\nhigh = [1, 1]\n'
                    'num = 3\n')  # fmt: skip
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "0", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:"), err
    assert "agents.0.initial.rho" in err[0] and "(2,)" in err[0] and "(3,)" in err[0], err
    assert not (tmp_path / "o").exists()


def test_a_window_longer_than_the_runs_is_refused_before_any_work(tmp_path):
    # with window > T no run can have time_to_eps ≤ T − window: every run would read "not converged"
    with pytest.raises(ParameterError) as exc:
        run_sweep(spec_dict(summary={"window": 0.5}), tmp_path / "out", workers=0)
    msg = str(exc.value)
    assert "\n" not in msg and "sweep.summary.window" in msg and "0.5 s" in msg, msg
    assert "integration.duration = 0.05 s" in msg, msg
    assert not (tmp_path / "out").exists()
    with pytest.raises(ParameterError, match=r"sweep.summary.window: 1 s .*0.05 s"):
        make_plan(load(spec_dict(summary={})))  # the default window, 1 s
    # a duration set by an axis: the run that is too short is named
    d = spec_dict(
        summary={"window": 0.1}, axis=[{"field": "integration.duration", "values": [0.2, 0.05, 0.1]}]
    )
    with pytest.raises(ParameterError) as exc:
        make_plan(load(d))
    msg = str(exc.value)
    assert "run 1" in msg and "integration.duration=0.05" in msg and "sweep.summary.window: 0.1 s" in msg, msg
    # so is one whose horizon, its whole steps of dt, is shorter than the window
    d = spec_dict(set=["integration.duration=0.05", "integration.dt=0.02"], summary={"window": 0.05})
    with pytest.raises(ParameterError, match=r"0.04 s in steps of dt"):
        make_plan(load(d))


def test_a_window_as_long_as_the_run_counts_runs_within_eps_throughout():
    d = spec_dict(
        summary={"window": 0.05, "epsilon": {"tracking": 100.0}, "keep": ["converged", "time_to_eps"]}
    )
    _, ds, _ = run_sweep(d, None, workers=0)
    assert ds["converged"].values.all() and np.all(ds["time_to_eps"].values == 0.0)


def test_whole_sweep_validated_before_any_work(tmp_path):
    # k̃ = 0.5 makes the thesis law's K̃_ν = I − L singular for the pair: run 2 of the grid is
    # invalid, and nothing is simulated or written
    d = spec_dict(base=PAIR, axis=[
        {"field": "coupling.edges.0.k_rho", "values": [5.0, 2.0, 0.5, 3.0], "dim": "k"},
        {"field": "coupling.edges.0.k_nu", "values": [5.0, 2.0, 0.5, 3.0], "dim": "k"},
    ])  # fmt: skip
    with pytest.raises(ParameterError) as exc:
        run_sweep(d, tmp_path / "out", workers=0)
    msg = str(exc.value)
    assert "run 2" in msg and "axis k index 2" in msg and "coupling.edges.0.k_rho=0.5" in msg
    assert "singular" in msg
    assert not (tmp_path / "out").exists()


def test_cli_bad_input_exit_2(tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text('base = "thesis-4.3-single"\n[[axis]]\nfield = "agents.9.gains.k_rho"\nvalues = [1.0]\n')
    window = tmp_path / "window.toml"
    window.write_text('base = "thesis-4.3-single"\nset = ["integration.duration=0.5"]\n[summary]\nwindow = 2.0\n'
                      '[[axis]]\nfield = "agents.0.gains.k_rho"\nvalues = [1.0, 2.0]\n')  # fmt: skip
    assert main(["sweep", str(window), "--out", str(tmp_path / "w"), "--workers", "0", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "sweep.summary.window: 2 s" in err[0] and "0.5 s" in err[0], err
    assert not (tmp_path / "w").exists()
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "0", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert (
        len(err) == 1
        and err[0].startswith("error:")
        and "agents.9.gains.k_rho" in err[0]
        and "index 0" in err[0]
    )
    assert main(["sweep", "no-such-sweep", "--out", str(tmp_path / "o")]) == 2


def test_unreachable_scheduler_is_a_clear_error(tmp_path):
    with pytest.raises(ParameterError) as exc:
        run_sweep(spec_dict(), None, scheduler="tcp://127.0.0.1:9")
    assert "--scheduler tcp://127.0.0.1:9" in str(exc.value) and "no Dask scheduler reachable" in str(
        exc.value
    )


def test_resume_refuses_a_store_of_another_spec(tmp_path):
    plan = make_plan(load(spec_dict()))
    Store.open(tmp_path, plan, resume=False)
    with pytest.raises(ParameterError, match="holds a sweep already"):
        Store.open(tmp_path, plan, resume=False)
    other = make_plan(
        load(spec_dict(seed=8, axis=[{"field": "agents.0.gains.k_rho", "values": [0.5, 1.0, 2.0]}]))
    )
    with pytest.raises(ParameterError) as exc:
        Store.open(tmp_path, other, resume=True)
    msg = str(exc.value)
    assert "different sweep" in msg and "axes[0].values[2] is 1.5 in the store, 2.0 here" in msg
    Store.open(tmp_path, plan, resume=True)  # the same spec resumes


def test_shipped_sweeps_listed_and_valid(capsys):
    names = shipped()
    assert {"basin-so3", "pair-coupling-gain"} <= set(names)
    assert main(["sweeps"]) == 0
    out = capsys.readouterr().out
    assert "basin-so3" in out and "pair-coupling-gain" in out
    basin = load("basin-so3")
    assert basin.dims() == [("start", 100_000)]
    assert list(basin.fixed) == ["integration.duration=150.0", "integration.dt=0.001"]
    plan = make_plan(load("basin-so3", {"num": 5}))
    assert plan.nruns == 5 and len(plan.batches) == 1
    aware = make_plan(load("basin-so3-aware", {"num": 5}))  # the same starts, the thrust law apart
    assert [r[3:] for r in aware.runs] == [r[2:] for r in plan.runs]  # the draws, after the fixed sets
    assert aware.runs[0][:2] == plan.runs[0][:2] and aware.base.agents[0].robust.thrust_alignment == 2.0
    assert plan.base.agents[0].robust is None or plan.base.agents[0].robust.thrust_alignment == 0.0
    pair = make_plan(load("pair-coupling-gain"))
    assert pair.dims == (("k", 26), ("law", 2))
    laws = {plan_law for plan_law in (r[-1] for r in pair.runs)}
    assert laws == {"coupling.law=thesis", "coupling.law=consensus"}
    # the laws are batched apart (the law is part of the batch key)
    for b in pair.batches:
        assert len({pair.runs[r][-1] for r in b}) == 1


def test_parse_rejects_unknown_keys():
    with pytest.raises(ParameterError, match="unknown key 'axes'"):
        parse({"base": "thesis-4.3-single", "axes": []}, root=None)


def test_time_to_eps_histogram_holds_every_settled_run_not_only_the_converged(tmp_path, monkeypatch):
    # as report.py and docs/sweeps.md say: a run that settled inside the last window (finite
    # time_to_eps, not converged) is in the histogram; a NaN (unsettled or faulted) is not
    import matplotlib.axes
    import xarray as xr

    from fleetform.sweep.report import figures

    plan = make_plan(load(spec_dict()))
    dim = plan.dims[0][0]
    ds = xr.Dataset(
        {"converged": (dim, [True, False, False]), "time_to_eps": (dim, [0.0, 0.04, np.nan])},
        coords={dim: list(plan.values[0])},
    )
    seen = []
    hist = matplotlib.axes.Axes.hist
    monkeypatch.setattr(
        matplotlib.axes.Axes,
        "hist",
        lambda ax, x, *a, **k: seen.append(np.asarray(x)) or hist(ax, x, *a, **k),
    )
    files = figures(plan, ds, tmp_path)
    assert tmp_path / "time_to_eps.png" in files
    assert len(seen) == 1 and sorted(seen[0].tolist()) == [0.0, 0.04]
