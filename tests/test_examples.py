"""The runnable examples (examples/*.py) run to completion and write what they say."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parent.parent / "examples").glob("*.py"))
#: smaller studies than the scripts' defaults, so that the suite stays fast
ARGS = {"05_appendix_a_stability_map.py": ["--quick"], "06_appendix_a_crossing.py": ["--runs", "3"]}


def test_there_are_examples():
    assert len(EXAMPLES) >= 3


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.name)
def test_example_runs(script, tmp_path):
    env = dict(os.environ, PYTHONIOENCODING="utf-8", MPLBACKEND="Agg")
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, str(script), str(out), *ARGS.get(script.name, [])], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr
    assert any(out.iterdir())


def test_api_handles_unicycles_too(tmp_path):
    """The top-level API checks, runs and reloads unicycle scenarios like quadrotor ones."""
    import numpy as np

    import fleetform as ff
    from fleetform.unicycle.result import UnicycleResult

    sc = ff.load("thesis-3.4-unicycles", ["integration.duration=1"])
    assert ff.is_unicycle(sc) and not ff.is_unicycle(ff.load("thesis-4.3-single"))
    assert ff.check(sc)["realisation"] == "backstepping"
    res = ff.run(sc)
    assert isinstance(res, UnicycleResult) and res.ok
    res.to_netcdf(tmp_path / "u.nc")
    back = ff.load_result(tmp_path / "u.nc")
    assert isinstance(back, UnicycleResult)
    np.testing.assert_array_equal(back.rho, res.rho)
