"""Batches: runs packed as the agents of one compiled call give the summaries of the runs alone
(reduced from their full records), a fault stops only its run, and convergence is what the
thesis claims for the thesis start."""

from __future__ import annotations

import numpy as np
import pytest

from fleetform.analysis.metrics import shape_error_rms
from fleetform.scenarios.registry import override
from fleetform.sim.run import run
from fleetform.sweep.engine import run_sweep
from fleetform.sweep.spec import SPECS_DIR
from fleetform.vehicles import layout as L

PAIR = str(SPECS_DIR / "bases" / "thesis-pair.toml")


def alone(plan, r):
    """Run r of a plan as a normal scenario, recorded at the summaries' sampling."""
    sc = override(
        plan.base,
        [*plan.runs[r][len(plan.spec.fixed) :], f"integration.record_every={plan.spec.summary.every}"],
    )
    return run(sc)


def flat(ds, name):
    return np.asarray(ds[name].values).ravel()


def one_batch(spec: dict, nruns: int):
    """(plan, dataset) of a sweep that must be one batch of ``nruns`` runs, in this process."""
    plan, ds, info = run_sweep(spec, None, workers=0)
    assert info["batches"] == 1 and plan.nruns == nruns
    return plan, ds


def test_uncoupled_batch_is_bitwise_the_runs_alone_and_a_fault_stops_only_its_run():
    # twelve single-agent runs in one batch: random starts, two gains; integration.e_max = 0.72 m
    # makes the runs that stray farther than 0.72 m from the reference stop on a divergence fault
    spec = {
        "name": "b", "base": "thesis-4.3-single", "set": ["integration.duration=0.3"], "seed": 1, "batch_runs": 12,
        "summary": {"epsilon": {"tracking": 2.0}, "window": 0.1, "every": 7},
        "axis": [
            {"field": "agents.0.initial.R", "draw": "so3", "num": 3, "dim": "s"},
            {"field": "agents.0.initial.rho", "draw": "ball", "radius": 0.5, "dim": "s"},
            {"field": "agents.0.gains.k_rho", "values": [0.8, 1.3]},
            {"field": "integration.e_max", "values": [1000.0, 0.72]},
        ],
    }  # fmt: skip
    plan, ds = one_batch(spec, 12)
    faulted = 0
    for r in range(plan.nruns):
        res = alone(plan, r)
        e = np.linalg.norm(res.rho_e, axis=-1)[:, 0]
        if res.fault is not None:
            faulted += 1
            assert flat(ds, "fault_code")[r] == res.fault["code"] == L.FAULT_DIVERGED
            assert flat(ds, "fault_time")[r] == res.fault["time"]
            assert np.isnan(flat(ds, "time_to_eps")[r]) and not flat(ds, "converged")[r]
            if res.t[-1] < 0.3 - 0.1:  # stopped before the window: no sample to take the RMS of
                assert np.isnan(flat(ds, "rms_tracking_error")[r])
            continue
        assert flat(ds, "fault_code")[r] == 0 and np.isnan(flat(ds, "fault_time")[r])
        # bitwise: the batch's arithmetic per agent is that of the run alone
        assert flat(ds, "peak_tracking_error")[r] == e.max()
        assert flat(ds, "final_tracking_error")[r] == e[-1]
        assert flat(ds, "final_attitude_error")[r] == res.att_err[-1, 0]
        assert flat(ds, "peak_attitude_error")[r] == res.att_err[:, 0].max()
        assert flat(ds, "min_thrust")[r] == res.f.min()
        w = res.t >= 0.3 - 0.1 - 1e-12  # the samples of the last window
        assert flat(ds, "rms_tracking_error")[r] == pytest.approx(np.sqrt(np.mean(e[w] ** 2)), rel=1e-12)
        assert flat(ds, "rms_attitude_error")[r] == pytest.approx(
            np.sqrt(np.mean(res.att_err[w, 0] ** 2)), rel=1e-12
        )
        above = np.flatnonzero(e > 2.0)
        t_eps = 0.0 if above.size == 0 else res.t[above[-1] + 1] if above[-1] + 1 < res.t.size else np.nan
        assert flat(ds, "time_to_eps")[r] == pytest.approx(t_eps, abs=1e-12, nan_ok=True)
        assert flat(ds, "converged")[r] == (np.isfinite(t_eps) and t_eps <= 0.3 - 0.1 + 1e-12)
    assert 0 < faulted < 6  # the fault of some runs did not stop the others


def test_coupled_pairs_batch_as_components():
    # four pairs of two laws: each batch holds the pairs of one law as the components of one graph
    spec = {
        "name": "p", "base": PAIR, "set": ["integration.duration=0.4", "integration.allow_thrust_margin=true"],
        "batch_runs": 4, "summary": {"every": 5, "window": 0.4},
        "axis": [
            {"field": "coupling.edges.0.k_rho", "values": [0.0, 2.0, 6.0], "dim": "k"},
            {"field": "coupling.edges.0.k_nu", "values": [0.0, 2.0, 6.0], "dim": "k"},
            {"field": "coupling.law", "values": ["thesis", "consensus"]},
        ],
    }  # fmt: skip
    plan, ds, info = run_sweep(spec, None, workers=0)
    assert info["batches"] == 2 and plan.nruns == 6
    for r in range(plan.nruns):
        res = alone(plan, r)
        e = np.linalg.norm(res.rho_e, axis=-1).max(axis=1)
        sep = np.linalg.norm(res.rho[:, 0] - res.rho[:, 1], axis=-1)
        shape = shape_error_rms(res.rho, res.rho_r)
        # the block-diagonal K̃ of the batch is factored with the other pairs: the motion is still
        # bitwise that of the pair alone (docs/sweeps.md); the shape error is computed otherwise
        assert flat(ds, "peak_tracking_error")[r] == e.max()
        assert flat(ds, "final_tracking_error")[r] == e[-1]
        assert flat(ds, "min_separation")[r] == sep.min()
        assert flat(ds, "peak_shape_error")[r] == pytest.approx(shape.max(), rel=1e-9)
        assert flat(ds, "final_shape_error")[r] == pytest.approx(shape[-1], rel=1e-9)
        w = res.t >= 0.4 - 0.4  # the window covers the whole 0.4 s run
        assert flat(ds, "rms_shape_error")[r] == pytest.approx(np.sqrt(np.mean(shape[w] ** 2)), rel=1e-9)
    # k̃ = 0: both laws are the uncoupled law, bitwise the same motion
    k0 = ds.sel(k=0.0)
    assert k0["final_shape_error"].values[0] == k0["final_shape_error"].values[1]


def test_thesis_start_converges_and_a_short_horizon_does_not(tmp_path):
    spec = {
        "name": "c", "base": "thesis-4.3-single", "batch_runs": 2,
        "summary": {"epsilon": {"tracking": 0.01, "attitude": 0.01}, "window": 2.0, "every": 50, "worst": 2},
        "axis": [{"field": "integration.duration", "values": [2.0, 20.0]}],  # (a window ≤ every duration)
    }  # fmt: skip
    plan, ds, info = run_sweep(spec, tmp_path, workers=0)
    short, long = ds.sel({"integration.duration": 2.0}), ds.sel({"integration.duration": 20.0})
    assert not bool(short["converged"]) and np.isnan(float(short["time_to_eps"]))
    assert bool(long["converged"]) and 0.0 < float(long["time_to_eps"]) <= 18.0
    assert float(long["final_tracking_error"]) < 0.01 < float(long["peak_tracking_error"])
    report = (tmp_path / "report.md").read_text()
    assert "converged (attitude ≤ 0.01, tracking ≤ 0.01 over the last 2 s): 1 of 2" in report
    assert "fleetform run thesis-4.3-single --set integration.duration=2.0" in report
    assert (tmp_path / "time_to_eps.png").stat().st_size > 0


def test_uncoupled_pairs_keep_their_own_pairs_when_other_runs_fault():
    # pairs without coupling: a run that faults is dropped from the batch, and the agent pairs of
    # the runs after it move down; their separations must still be their own (bitwise: without
    # coupling a run's arithmetic is that of the run alone)
    spec = {
        "name": "u", "base": PAIR,
        "set": ["integration.duration=0.4", "integration.allow_thrust_margin=true", "coupling.law=none"],
        "seed": 3, "batch_runs": 8, "summary": {"every": 5, "window": 0.4},
        "axis": [{"field": "agents.0.initial.rho", "draw": "ball", "radius": 0.6, "num": 4, "dim": "s"},
                 {"field": "integration.e_max", "values": [0.45, 1000.0]}],
    }  # fmt: skip
    plan, ds = one_batch(spec, 8)
    faulted = 0
    for r in range(plan.nruns):
        res = alone(plan, r)
        if res.fault is not None:
            faulted += 1
            assert flat(ds, "fault_code")[r] == res.fault["code"]
            continue
        sep = np.linalg.norm(res.rho[:, 0] - res.rho[:, 1], axis=-1)
        assert flat(ds, "fault_code")[r] == 0
        assert flat(ds, "min_separation")[r] == sep.min()
        assert flat(ds, "final_shape_error")[r] == pytest.approx(
            shape_error_rms(res.rho, res.rho_r)[-1], rel=1e-12
        )
    assert 0 < faulted < plan.nruns  # some runs faulted and the pairs after them moved


def test_a_continuous_batch_takes_the_simd_path_with_the_general_loops_summaries(monkeypatch):
    """Sixteen single-agent runs in the continuous mode, every agent the same parameters (the SIMD
    path's condition), some stopped by the divergence check at the start and one mid-batch: the
    batch takes the continuous mode's SIMD path between its records and gives the summaries of the
    general loop bit for bit, the faults included."""
    from types import SimpleNamespace

    from fleetform.sim import simd_continuous
    from fleetform.sim.integrate import simulate
    from fleetform.sweep import batch

    spec = {
        "name": "c", "seed": 3, "batch_runs": 16, "base": "thesis-4.3-single",
        "set": ["integration.duration=0.3", "integration.control='continuous'", "integration.e_max=0.8"],
        "summary": {"epsilon": {"tracking": 2.0}, "window": 0.1, "every": 7},
        "axis": [
            {"field": "agents.0.initial.R", "draw": "so3", "num": 16, "dim": "s"},
            {"field": "agents.0.initial.rho", "draw": "ball", "radius": 0.5, "dim": "s"},
        ],
    }  # fmt: skip
    calls = []
    advance = simd_continuous.advance
    monkeypatch.setattr(simd_continuous, "advance", lambda *a: calls.append(a[8] - a[7]) or advance(*a))
    _, fast = one_batch(spec, 16)
    assert sum(calls) > 0.9 * 300 * 6 / 7  # the unrecorded steps
    monkeypatch.setattr(batch, "simd_continuous", SimpleNamespace(simulate=simulate))  # the general loop
    _, general = one_batch(spec, 16)
    faulted = np.flatnonzero(flat(general, "fault_code"))
    assert 0 < faulted.size < 8 and np.any(flat(general, "fault_time")[faulted] > 0.0)
    assert set(fast.data_vars) == set(general.data_vars)
    for name in general.data_vars:
        np.testing.assert_array_equal(flat(fast, name), flat(general, name), err_msg=name)


@pytest.mark.parametrize("base", ["thesis-4.3-single", "thesis-4.3-line5-path"])
def test_summaries_do_not_depend_on_the_batch_size(base):
    # the runs are the same whatever batch they are in (uncoupled, or a coupled line of five whose
    # K̃ is factored with the other runs'); so must be every summary, the RMS over the window too
    # (its sum of squares used to be numpy's sum over the chunk's samples, pairwise for a batch of
    # one run and one by one for more: 1 ulp apart)
    def sweep(batch):
        spec = {
            "name": "b", "base": base, "set": ["integration.duration=2.0"], "batch_runs": batch,
            "summary": {"window": 2.0, "every": 10, "epsilon": {"tracking": 0.01}},
            "axis": [{"field": "agents.0.gains.k_rho", "grid": [0.6, 1.4, 8]}],
        }  # fmt: skip
        return run_sweep(spec, None, workers=0, quiet=True)[1]

    one, eight = sweep(1), sweep(8)
    for v in one.data_vars:
        assert np.array_equal(one[v].values, eight[v].values, equal_nan=True), v
