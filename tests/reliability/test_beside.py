"""The forked figure process (fleetform._beside): its value and its errors come back, and a
process stopped half-way leaves no temporary file and no process behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from fleetform import _atomic
from fleetform._beside import Beside


def _paths(folder):
    out = []
    for k in range(3):
        target = folder / f"f{k}.txt"
        with _atomic.atomic_path(target) as tmp:
            tmp.write_text(str(os.getpid()), encoding="utf-8")
        out.append(target)
    return out


def _fails():
    raise ValueError("agent 'uav2': no such figure")


def _slow_write(folder):
    with _atomic.atomic_path(folder / "slow.txt") as tmp:
        tmp.write_text("half", encoding="utf-8")
        (folder / "started").write_text("", encoding="utf-8")
        time.sleep(60)


def _started(fn, *args, warm=None):
    b = Beside(warm)
    b.start(fn, *args)
    return b


def test_the_value_comes_back_from_another_process(tmp_path):
    files = _started(_paths, tmp_path, warm="fleetform.viz.warm:warm_up").join()
    assert [f.name for f in files] == ["f0.txt", "f1.txt", "f2.txt"]
    assert {f.read_text(encoding="utf-8") for f in files} != {str(os.getpid())}  # written by the child


def test_an_error_in_the_child_is_raised_in_the_parent():
    with pytest.raises(ValueError, match="agent 'uav2': no such figure"):
        _started(_fails).join()


def test_stop_ends_a_running_child_and_its_temporary_is_removed(tmp_path):
    b = _started(_slow_write, tmp_path)
    deadline = time.monotonic() + 30
    while not (tmp_path / "started").exists():
        assert time.monotonic() < deadline
        time.sleep(0.01)
    t0 = time.monotonic()
    b.stop()
    assert time.monotonic() - t0 < 10  # stopped, not waited out
    assert b._proc.exitcode is not None
    assert not (tmp_path / "slow.txt").exists()
    assert [p.name for p in tmp_path.iterdir() if _atomic.TEMPORARY.match(p.name)] == []


# a parent that forks the figure process and is then killed outright, before or after it handed
# over the work (SIGKILL: no stop() runs); it prints the child's pid first
_KILLED_PARENT = """
import os, signal, sys, time
from fleetform._beside import Beside
b = Beside(sys.argv[1] or None)
if sys.argv[2] == "work":
    b.start(time.sleep, 2.0)
print(b._proc.pid, flush=True)
os.kill(os.getpid(), signal.SIGKILL)
"""


def _running(pid: int) -> bool:
    """True while process pid exists and is not a zombie (an orphan that ended may wait unreaped)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.parametrize("warm, work", [("", "none"), ("fleetform.viz.warm:warm_up", "none"), ("", "work")])
def test_a_parent_killed_outright_leaves_no_child_behind(warm, work):
    """The child ends by itself: waiting for work it sees the end of the pipe, working it ends when
    done. (It held the parent's end of the work pipe until session 13 and waited for ever, keeping
    the parent's stderr open: a SIGKILLed ``fleetform run`` left a process behind.)"""
    # capture_output: run() returns only once every holder of the pipes, the child too, has ended
    p = subprocess.run([sys.executable, "-c", _KILLED_PARENT, warm, work], capture_output=True, text=True,
                       timeout=60)  # fmt: skip
    assert p.returncode == -signal.SIGKILL, p.stderr
    pid = int(p.stdout.split()[0])
    deadline = time.monotonic() + 10
    while _running(pid):
        assert time.monotonic() < deadline, f"the figure process {pid} still runs"
        time.sleep(0.05)


def test_a_child_that_never_gets_work_ends_when_stopped():
    b = Beside("fleetform.viz.warm:warm_up")  # the run failed or was interrupted before its result
    t0 = time.monotonic()
    b.stop()
    assert time.monotonic() - t0 < 10 and b._proc.exitcode is not None


def test_a_thread_writing_to_stderr_at_the_fork_does_not_hang_the_child(tmp_path, monkeypatch):
    """Another thread of the parent holds sys.stderr's lock at the moment of the fork (here one
    that writes all the time): the child inherits it held. Ending through multiprocessing's exit
    path (which flushes sys.stderr) hung every child until stop() killed it; the child ends with
    os._exit instead, so both a stop and a finished piece of work return at once."""
    import sys
    import threading

    from fleetform import _beside

    monkeypatch.setattr(_beside, "STOP_WAIT", 5.0)
    done = threading.Event()
    with open(tmp_path / "stderr.txt", "w", encoding="utf-8", buffering=1 << 16) as err:
        monkeypatch.setattr(sys, "stderr", err)

        def spam():
            while not done.is_set():
                err.write("x" * 1000 + "\n")

        writer = threading.Thread(target=spam, daemon=True)
        writer.start()
        try:
            for k in range(3):
                folder = tmp_path / f"d{k}"
                folder.mkdir()
                b = _started(_slow_write, folder)
                while not (folder / "started").exists():
                    time.sleep(0.01)
                t0 = time.monotonic()
                b.stop()
                assert time.monotonic() - t0 < 2.5, k  # a hung child is killed after STOP_WAIT = 5 s
                assert not (folder / "slow.txt").exists()
                t0 = time.monotonic()
                assert [f.name for f in _started(_paths, folder).join()] == ["f0.txt", "f1.txt", "f2.txt"]
                assert time.monotonic() - t0 < 2.5, k
        finally:
            done.set()
            writer.join()
