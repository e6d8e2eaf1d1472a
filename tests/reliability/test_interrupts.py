"""Interruptions with real signals on a subprocess: Ctrl-C (SIGINT) at any moment prints one line,
exits 130 and either leaves nothing or says exactly what was written; a run killed outright
(SIGKILL) leaves temporaries that the next run into the folder removes; a second run into a folder
that a run holds is refused at once (exit 1, one line)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fleetform import _atomic, cli

RUN = ["run", "thesis-4.3-single", "--set", "integration.duration=2", "-q"]

# the child says "ready" before it imports fleetform (the interpreter's own start-up is not ours)
_CHILD = """
import sys
sys.stderr.write("ready\\n"); sys.stderr.flush()
from fleetform.cli import entry  # the console script's own entry point
entry()
"""

# SIGINT to itself while a given module is being imported
_CHILD_AT_IMPORT = """
import os, signal, sys
class Trap:
    def find_spec(self, name, path=None, target=None):
        if name == sys.argv[1]:
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(10**6): pass  # the handler runs here
        return None
sys.meta_path.insert(0, Trap())
from fleetform.cli import main
sys.exit(main(sys.argv[2:]))
"""


# Ctrl-C inside an object's __init__ (llvmlite's ObjectRef while numba loads its cache): the
# half-built object's __del__ fails later; that must not print beside the one line
_CHILD_CUT_SHORT = """
import dataclasses, os, signal, sys
from fleetform import cli
class CutShort:
    def __init__(self):
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(10**6): pass  # the handler raises here, before the attribute is set
        self._as_parameter_ = 1
    def __del__(self):
        del self._as_parameter_  # AttributeError for the half-built one
def handler(args):
    CutShort()
    return 0
cli.COMMANDS = tuple(dataclasses.replace(c, handler=handler) if c.name == "version" else c for c in cli.COMMANDS)
sys.argv = ["fleetform", "version"]
cli.entry()
"""


def _start(argv: list[str]) -> subprocess.Popen:
    p = subprocess.Popen([sys.executable, "-c", _CHILD, *argv], stderr=subprocess.PIPE, text=True)
    assert p.stderr.readline() == "ready\n"
    return p


def _temporaries(folder: Path) -> list[str]:
    return [p.name for p in folder.rglob("*") if _atomic.TEMPORARY.match(p.name)] if folder.exists() else []


def test_ctrl_c_while_the_command_line_package_imports():
    p = subprocess.run(
        [sys.executable, "-c", _CHILD_AT_IMPORT, "fleetform.cli.run", "version"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 130 and p.stderr == "error: interrupted\n", (p.returncode, p.stderr)


def test_ctrl_c_while_a_command_imports_the_simulator(tmp_path):
    out = tmp_path / "o"
    argv = ["numba", *RUN, "--out", str(out)]
    p = subprocess.run(
        [sys.executable, "-c", _CHILD_AT_IMPORT, *argv], capture_output=True, text=True, timeout=300
    )
    assert p.returncode == 130 and p.stderr.startswith("error: interrupted"), (p.returncode, p.stderr)
    assert len(p.stderr.splitlines()) == 1 and "Traceback" not in p.stderr
    assert not out.exists() or not any(out.iterdir())


def _check_interrupted(p: subprocess.Popen, out: Path) -> str:
    _, err = p.communicate(timeout=600)
    assert "Traceback" not in err, err
    assert _temporaries(out) == []
    if p.returncode == 0:
        return "finished"
    assert p.returncode == 130, (p.returncode, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    line = lines[0]
    if line == "error: interrupted; nothing was written":
        assert not out.exists(), sorted(os.listdir(out))
        return "nothing"
    m = re.fullmatch(
        r"error: interrupted; wrote (\d+) files into (.+)/ before stopping: (.+) \(an incomplete set\)", line
    )
    if m:
        said = m.group(3).split(", ")
        assert Path(m.group(2)) == out and int(m.group(1)) == len(said)
        assert sorted(said) == sorted(os.listdir(out)), (said, os.listdir(out))
        return "partial"
    m = re.fullmatch(r"error: interrupted; all files were written to (.+)/: (.+)", line)
    if m:
        assert sorted(m.group(2).split(", ")) == sorted(os.listdir(out))
        return "all"
    assert line == "error: interrupted", line  # before the run took its folder
    assert not out.exists() or not any(out.iterdir())
    return "early"


@pytest.fixture(scope="module")
def run_seconds(tmp_path_factory) -> float:
    """The wall time of one whole RUN from the same launcher, counted from its "ready" (it must
    succeed): the span the tests below draw their moments from, so that each lands inside a run
    (start-up, simulation, writing) on a fast machine and a slow one alike."""
    out = tmp_path_factory.mktemp("whole") / "out"
    p = _start([*RUN, "--out", str(out)])
    t = time.perf_counter()
    _, err = p.communicate(timeout=600)
    span = time.perf_counter() - t
    assert p.returncode == 0, err
    assert _temporaries(out) == [] and (out / "result.nc").is_file()
    return span


def test_ctrl_c_at_seeded_random_moments_of_a_run(tmp_path, run_seconds):
    rng = np.random.default_rng(14)
    seen = []
    early, late = rng.uniform(0.0, 0.3, 2), rng.uniform(0.3, 1.0, 3)  # fractions of a whole run
    for k, delay in enumerate(run_seconds * np.concatenate([early, late])):
        out = tmp_path / f"run{k}"
        p = _start([*RUN, "--out", str(out)])
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        seen.append(_check_interrupted(p, out))
    assert set(seen) - {"finished"}, seen  # at least one run was really interrupted


def test_a_killed_run_leaves_temporaries_that_the_next_run_removes(tmp_path, run_seconds):
    out = tmp_path / "out"
    out.mkdir()
    stale = out / ".result.nc.k2x9_q1z.tmp"  # as atomic_path names them
    stale.write_bytes(b"half a file")
    other = out / ".notes.tmp"  # not one of ours: kept
    other.write_text("mine", encoding="utf-8")
    rng = np.random.default_rng(15)
    p = _start([*RUN, "--out", str(out)])
    time.sleep(run_seconds * rng.uniform(0.2, 1.0))
    p.send_signal(signal.SIGKILL)
    p.communicate(timeout=60)
    p = subprocess.run(
        [sys.executable, "-m", "fleetform.cli", *RUN, "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert p.returncode == 0, p.stderr
    assert _temporaries(out) == [] and other.exists()
    assert (out / "result.nc").is_file()


_HOLDER = """
import sys, time
from fleetform._atomic import locked_folder
with locked_folder(sys.argv[1]):
    print("held", flush=True)
    sys.stdin.readline()
"""


def test_a_second_run_into_a_held_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLDER, str(out)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline() == "held\n"
        assert cli.main([*RUN, "--out", str(out)]) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [
            f"error: {out}: another fleetform run is writing into this folder; wait for it or choose another --out"
        ]
        assert list(out.iterdir()) == []
    finally:
        holder.communicate("\n", timeout=60)
    with _atomic.locked_folder(out):  # released when the holder ends
        pass


# SIGINT inside a ctypes callback, as llvmlite's object-cache callback receives it while numba
# compiles: ctypes cannot raise it (it prints "Exception ignored on calling ctypes callback") and
# the interrupt would be lost. The callback is run at the start of the simulation or of the report
# (written by the run's own process after result.nc, while a second process draws the figures).
_CHILD_IN_CALLBACK = """
import ctypes, os, signal, sys
import fleetform.sim.loop as loop
import fleetform.sim.base as base

@ctypes.CFUNCTYPE(None)
def callback():
    os.kill(os.getpid(), signal.SIGINT)
    for _ in range(10**6): pass  # the handler runs here, inside the callback

def interrupted_in_a_callback(f):
    def g(*a, **k):
        callback()
        return f(*a, **k)
    return g

where = sys.argv[1]
if where == "run":
    loop.run = interrupted_in_a_callback(loop.run)
else:
    base.Result.report = interrupted_in_a_callback(base.Result.report)
from fleetform.cli import main
sys.exit(main(sys.argv[2:]))
"""


def test_ctrl_c_that_a_ctypes_callback_swallows_still_stops_the_run(tmp_path):
    for where, expect in [("run", "nothing"), ("report", "partial")]:
        out = tmp_path / where
        p = subprocess.Popen(
            [sys.executable, "-c", _CHILD_IN_CALLBACK, where, *RUN, "--out", str(out)],
            stderr=subprocess.PIPE,
            text=True,
        )
        assert _check_interrupted(p, out) == expect  # one line on stderr, none of it "ignored"


def test_ctrl_c_inside_a_library_object_prints_only_the_one_line():
    p = subprocess.run([sys.executable, "-c", _CHILD_CUT_SHORT], capture_output=True, text=True, timeout=300)
    assert p.returncode == 130 and p.stderr == "error: interrupted\n", (p.returncode, p.stderr)


# SIGINT caught by a library that reports it as an error of its own, not chained: pydantic builds
# its validators lazily and turns a KeyboardInterrupt raised meanwhile into a SchemaError whose text
# only names it (CI, session 18: exit 1 "error: Error building "model" validator: … KeyboardInterrupt")
_CHILD_WRAPPED = """
import os, signal, sys
import fleetform.sim.loop as loop

def wrapped(f):
    def g(*a, **k):
        caught = False
        try:
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(10**6): pass  # the handler runs here
        except KeyboardInterrupt:
            caught = True
        if caught:  # raised outside the handler: no __context__, as from pydantic-core's Rust
            raise RuntimeError("Error building validator: SchemaError: KeyboardInterrupt")
        return f(*a, **k)
    return g

loop.run = wrapped(loop.run)
from fleetform.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_ctrl_c_that_a_library_reports_as_its_own_error_still_stops_the_run(tmp_path):
    out = tmp_path / "wrapped"
    p = subprocess.Popen([sys.executable, "-c", _CHILD_WRAPPED, *RUN, "--out", str(out)], stderr=subprocess.PIPE,
                         text=True)  # fmt: skip
    assert _check_interrupted(p, out) in ("nothing", "early")  # exit 130, one line, nothing written
