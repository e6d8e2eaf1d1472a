"""fleetform.cli.quick_exit: the console script ends without the interpreter's teardown, but with
everything an exit owes — the exit code, threads that are not daemons (and thread pools, which a
first version waited for forever: a LocalCluster sweep hung after its report), atexit functions,
the buffered standard streams."""

from __future__ import annotations

import subprocess
import sys

CODE = r"""
import atexit, sys, threading, time
from pathlib import Path
out = Path(sys.argv[1])
atexit.register(lambda: (out / "atexit").write_text("ran"))
def late():
    time.sleep(0.3)
    (out / "thread").write_text("joined")
threading.Thread(target=late).start()
from concurrent.futures import ThreadPoolExecutor
pool = ThreadPoolExecutor(2)  # never shut down: its workers end by threading's exit hook only
pool.submit(lambda: (out / "pool").write_text("done")).result()
sys.stdout.write("buffered line, not flushed\n")  # a pipe: block-buffered
sys.stderr.write("a warning\n")
from fleetform.cli import quick_exit
quick_exit(3)
raise SystemExit("not reached")
"""


def test_quick_exit_keeps_code_threads_atexit_and_streams(tmp_path):
    out = subprocess.run([sys.executable, "-c", CODE, str(tmp_path)], capture_output=True, text=True,
                         timeout=60)  # fmt: skip
    assert out.returncode == 3, out
    assert out.stdout == "buffered line, not flushed\n" and "a warning" in out.stderr
    assert (tmp_path / "thread").read_text() == "joined" and (tmp_path / "pool").read_text() == "done"
    assert (tmp_path / "atexit").read_text() == "ran"


def test_a_reader_that_went_away_is_not_an_error():
    """fleetform scenarios | head -1: the pipe closes early; the command still exits cleanly."""
    p = subprocess.Popen([sys.executable, "-m", "fleetform.cli", "scenarios"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)  # fmt: skip
    first = p.stdout.readline()
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) in (0, 1) and first, err  # 1: the write itself met the closed pipe
    assert "Traceback" not in err, err


WRITE = r"""
import sys
from fleetform.cli import without_dask
if sys.argv[2] == "blocked":
    without_dask()
import fleetform
res = fleetform.run(fleetform.load("thesis-4.3-single", ["integration.duration=0.5"]))
res.to_netcdf(sys.argv[1])
print("dask" in sys.modules and sys.modules["dask"] is not None, "distributed" in sys.modules)
"""


def test_without_dask_writes_the_same_result_and_loads_neither_dask_nor_distributed(tmp_path):
    """The console commands other than sweep run with dask unimportable (fleetform.cli.without_dask):
    xarray then writes the same result.nc, and neither dask nor dask.distributed is loaded."""
    import xarray as xr

    files = {}
    for mode in ("blocked", "plain"):
        files[mode] = tmp_path / f"{mode}.nc"
        out = subprocess.run([sys.executable, "-c", WRITE, str(files[mode]), mode], capture_output=True,
                             text=True, timeout=300)  # fmt: skip
        assert out.returncode == 0, out.stderr
        loaded = out.stdout.split()
        assert loaded == (["False", "False"] if mode == "blocked" else ["True", "True"]), (mode, loaded)
    with (
        xr.open_dataset(files["blocked"], engine="h5netcdf") as a,
        xr.open_dataset(files["plain"], engine="h5netcdf") as b,
    ):
        a, b = a.load(), b.load()
    assert set(a.variables) == set(b.variables) and a.sizes == b.sizes
    for name in a.variables:
        assert a[name].equals(b[name]), name  # identical values, dims and coordinates
    differing = {
        k for k in a.attrs if k not in ("created", "created_utc") and str(a.attrs[k]) != str(b.attrs.get(k))
    }
    assert not differing, differing
