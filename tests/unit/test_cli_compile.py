"""``fleetform compile`` (the README's first command runs it): every part runs, each with a
progress line, and afterwards the compiled loop, the controller, the checks and the continuous
mode's SIMD path (compiled in two processes side by side) are in numba's on-disk cache, so that a
new process starts them without compiling."""

from __future__ import annotations

import subprocess
import sys

PROBE = (
    "from fleetform._jit import cache_is_cold\n"
    "from fleetform.sim.integrate import control, simulate\n"
    "from fleetform.sim.run import reference_scan\n"
    "from fleetform.sim.simd_continuous import advance\n"
    "print(cache_is_cold(simulate, reference_scan, control, advance))\n"
)


def test_compile_fills_the_cache_with_a_line_per_part():
    res = subprocess.run([sys.executable, "-m", "fleetform.cli", "compile"], capture_output=True, text=True,
                         timeout=1800)  # fmt: skip
    assert res.returncode == 0, res.stderr
    lines = res.stderr.splitlines()
    done = [ln for ln in lines if ln.strip().startswith("[") and ln.rstrip().endswith(" s")]
    assert len(done) == 7, lines  # one finished line per part, with its time
    assert any(ln.strip().startswith("checked: every part loads from the cache") for ln in lines), lines
    assert lines[-1].startswith("done in ")
    probe = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=600)
    assert probe.returncode == 0, probe.stderr
    assert probe.stdout.strip() == "False"  # a new process finds both in the cache


def test_compile_without_fork_runs_every_part_in_one_process(monkeypatch, capsys):
    """Where fork does not exist (Windows), --jobs 2 compiles in this process alone: every part
    still runs with its line, and no second process or checking pass is started."""
    import multiprocessing

    from fleetform import cli

    monkeypatch.setattr(multiprocessing, "get_all_start_methods", lambda: ["spawn"])
    assert cli.main(["compile", "--jobs", "2"]) == 0
    lines = capsys.readouterr().err.splitlines()
    done = [ln for ln in lines if ln.strip().startswith("[") and ln.rstrip().endswith(" s")]
    assert [ln.split("]")[0].strip() for ln in done] == [f"[{k}/7" for k in range(1, 8)]  # in order, here
    assert not any("checked:" in ln for ln in lines)
