"""Runs with loops of their own in a sweep: a measured run (``[sensing]``: camera, IMU, observer)
is a batch of its own; its summaries are those of the same run done alone (the same samples,
reduced the same way), and a bad sensing value on an axis is refused for the whole sweep before
any work, naming the axis, the index and the field."""

from __future__ import annotations

import numpy as np
import pytest

from fleetform.errors import ParameterError
from fleetform.scenarios.registry import override
from fleetform.sim.loop import run
from fleetform.sweep.engine import run_sweep
from fleetform.sweep.plan import make_plan
from fleetform.sweep.spec import load

SPEC = {
    "name": "m", "base": "appendix-a-pair-observer", "seed": 0, "batch_runs": 4,
    "set": ["integration.duration=0.6"],
    "summary": {"epsilon": {"tracking": 0.5}, "window": 0.2, "every": 10},
    "axis": [
        {"field": "sensing.localization.rate_hz", "values": [5.0, 20.0], "dim": "rate"},
        {"field": "sensing.estimator", "values": ["observer", "latest"], "dim": "estimator"},
    ],
}  # fmt: skip


def test_measured_runs_are_batches_of_their_own_with_the_summaries_of_the_run_alone():
    plan = make_plan(load(SPEC))
    assert plan.nruns == 4 and [b.tolist() for b in plan.batches] == [[0], [1], [2], [3]]
    _, ds, _ = run_sweep(SPEC, None, workers=0, quiet=True)
    final = np.asarray(ds["final_tracking_error"].values).ravel()
    peak = np.asarray(ds["peak_tracking_error"].values).ravel()
    for r in range(plan.nruns):
        res = run(override(plan.base, [*plan.runs[r][len(plan.spec.fixed) :], "integration.record_every=10"]))
        err = np.linalg.norm(res.rho_e, axis=-1).max(axis=1)  # the fleet's worst agent per sample
        assert final[r] == err[-1] and peak[r] == err.max(), r
    # the axes reach the runs: the four runs differ
    assert np.unique(final).size == 4


def test_a_bad_sensing_value_is_refused_before_any_work():
    bad = {**SPEC, "axis": [{"field": "sensing.localization.rate_hz", "values": [5.0, -1.0], "dim": "rate"}]}
    with pytest.raises(ParameterError, match=r"axis rate index 1 .*sensing.localization.rate_hz"):
        make_plan(load(bad))
