"""The hot path runs compiled (numba nopython) and as plain Python (NUMBA_DISABLE_JIT=1) with the
same results on a small case."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

SCRIPT = """
import json, numpy as np
from fleetform.scenarios.thesis import thesis_line5, thesis_single
from fleetform.sim.run import run
out = {}
for key, sc in [("single", thesis_single(duration=0.05, record_every=5, check_samples=11)),
                ("thesis", thesis_line5("complete", duration=0.05, record_every=5, check_samples=11)),
                ("consensus", thesis_line5("path", law="consensus", duration=0.05, record_every=5,
                                           check_samples=11))]:
    r = run(sc)
    out[key] = {"X": r.X.tolist(), "U": r.U.tolist(), "ok": r.ok}
print(json.dumps(out))
"""


def _run(disable_jit: bool):
    env = dict(os.environ)
    env["NUMBA_DISABLE_JIT"] = "1" if disable_jit else "0"
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_compiled_and_python_paths_agree():
    a = _run(False)
    b = _run(True)
    assert set(a) == {"single", "thesis", "consensus"}
    for key in a:
        assert a[key]["ok"] and b[key]["ok"]
        np.testing.assert_allclose(np.array(a[key]["X"]), np.array(b[key]["X"]), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(np.array(a[key]["U"]), np.array(b[key]["U"]), rtol=1e-12, atol=1e-12)


def test_chunked_run_with_progress_equals_one_call():
    """run(progress=…) integrates in chunks between progress reports; the result is identical."""
    import fleetform.sim.run as R
    from fleetform.scenarios.thesis import thesis_line5

    sc = thesis_line5("complete", law="consensus", duration=1.0, record_every=7, hold=2)
    whole = R.run(sc)
    calls = []
    old = R.PROGRESS_CHUNK
    R.PROGRESS_CHUNK = 5 * 64  # 64 steps per chunk for 5 agents
    try:
        parts = R.run(sc, progress=lambda done, total: calls.append((done, total)))
    finally:
        R.PROGRESS_CHUNK = old
    assert calls[0] == (0, 1000) and calls[-1] == (1000, 1000) and len(calls) == 17
    assert all(b[0] > a[0] for a, b in zip(calls, calls[1:], strict=False))
    np.testing.assert_array_equal(parts.t, whole.t)
    np.testing.assert_array_equal(parts.X, whole.X)
    np.testing.assert_array_equal(parts.S, whole.S)
