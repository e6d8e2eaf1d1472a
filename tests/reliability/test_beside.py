"""The forked figure process (fleetform._beside): its value and its errors come back, and a
process stopped half-way leaves no temporary file and no process behind."""

from __future__ import annotations

import os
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
