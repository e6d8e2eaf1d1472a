"""Sweeps on a real dask.distributed LocalCluster: bitwise the same summaries in this process,
with one worker and with two; a worker killed mid-sweep loses nothing; a client SIGKILLed and
resumed computes no stored batch again. Small and bounded: every wait has a deadline."""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from fleetform.sweep.engine import run_sweep

pytestmark = pytest.mark.filterwarnings("ignore::ResourceWarning")


def spec(num: int = 12, batch: int = 2, duration: float = 0.3) -> dict:
    return {
        "name": "d", "base": "thesis-4.3-single", "set": [f"integration.duration={duration}"], "seed": 11,
        "batch_runs": batch, "summary": {"epsilon": {"tracking": 1.0}, "window": 0.1, "every": 20},
        "axis": [
            {"field": "agents.0.initial.R", "draw": "so3", "num": num, "dim": "start"},
            {"field": "agents.0.initial.nu", "draw": "normal", "mean": 0.0, "std": 0.5, "dim": "start"},
        ],
    }  # fmt: skip


def identical(a, b) -> bool:
    return all(np.array_equal(a[v].values, b[v].values, equal_nan=True) for v in a.data_vars) and set(
        a.data_vars
    ) == set(b.data_vars)


def test_bitwise_equal_in_process_one_and_two_workers(tmp_path):
    _, ds0, _ = run_sweep(spec(), None, workers=0)
    _, ds1, i1 = run_sweep(spec(), tmp_path / "w1", workers=1)
    _, ds2, i2 = run_sweep(spec(), tmp_path / "w2", workers=2)
    assert identical(ds0, ds1) and identical(ds0, ds2)
    assert i1["computed"] == i2["computed"] == 6
    assert np.isfinite(ds0["final_tracking_error"].values).all()


def _wait(pred, timeout: float, what: str):
    end = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > end:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.02)


def test_worker_killed_mid_sweep_loses_nothing(tmp_path):
    from distributed import Client, LocalCluster

    s = spec(num=150, batch=25, duration=40.0)  # six batches of about 10^6 agent-steps
    _, expected, _ = run_sweep(s, None, workers=0)
    out = tmp_path / "out"
    killed = {}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                      silence_logs=logging.CRITICAL) as cluster, Client(cluster) as client:  # fmt: skip
        pids = client.run(os.getpid)

        def killer():
            _wait(
                lambda: (out / "batches").is_dir() and any((out / "batches").iterdir()), 300, "a stored batch"
            )
            _wait(lambda: any(client.processing().values()), 60, "a busy worker")
            addr = next(a for a, keys in client.processing().items() if keys)
            killed["keys"] = list(client.processing()[addr])
            os.kill(pids[addr], signal.SIGKILL)
            killed["pid"] = pids[addr]

        t = threading.Thread(target=killer, daemon=True)
        t.start()
        _, ds, info = run_sweep(s, out, client=client)
        t.join(timeout=60)
    assert killed.get("pid") and killed["keys"], "no worker was killed while it held a batch"
    assert identical(ds, expected)
    assert info["computed"] == 6 and len(list((out / "batches").glob("*.json"))) == 6


def test_client_sigkilled_then_resumed(tmp_path):
    spec_file = tmp_path / "s.toml"
    s = spec(num=200, batch=20, duration=20.0)  # ten batches
    lines = [f'name = "{s["name"]}"', f'base = "{s["base"]}"', f"set = {json.dumps(s['set'])}", f"seed = {s['seed']}",
             f"batch_runs = {s['batch_runs']}", "[summary]", 'epsilon = { tracking = 1.0 }', "window = 0.1", "every = 20"]  # fmt: skip
    for a in s["axis"]:
        lines.append("[[axis]]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in a.items()]
    spec_file.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    cli = "import sys; from fleetform.cli import main; sys.exit(main(sys.argv[1:]))"
    cmd = [sys.executable, "-c", cli, "sweep", str(spec_file), "--out", str(out), "--quiet"]
    proc = subprocess.Popen([*cmd, "--workers", "1"], start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        _wait(lambda: len(list((out / "batches").glob("*.json"))) >= 2 if (out / "batches").is_dir() else False,
              300, "two stored batches")  # fmt: skip
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the client and its local cluster, at once
        proc.wait(timeout=60)
    before = {p.name: p.read_text() for p in (out / "batches").glob("*.json")}
    assert 2 <= len(before) < 10, "the sweep was not interrupted"
    res = subprocess.run([*cmd, "--resume", "--workers", "0"], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert f"computed {10 - len(before)}, already stored {len(before)}" in res.stdout
    after = {p.name: p.read_text() for p in (out / "batches").glob("*.json")}
    assert len(after) == 10
    assert all(after[k] == v for k, v in before.items())  # no stored batch was computed again
    assert {json.loads(v)["pid"] for v in before.values()} == {proc.pid}
    import xarray as xr

    _, expected, _ = run_sweep(s, None, workers=0)
    got = xr.open_zarr(out / "results.zarr", consolidated=False).load()
    assert identical(got, expected)
    assert Path(out / "report.md").is_file()
