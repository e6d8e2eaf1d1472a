"""The benchmark (record fields, not speed) and the command line (JSON output, help, exit codes)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from fleetform import __version__, cli
from fleetform.bench import bench, bench_scenario, choose_steps
from fleetform.sim.run import check
from fleetform.vehicles.params import ParameterError

MACHINE_KEYS = {"processor", "machine", "python", "numba", "cpu_count"}


def _cli(*args: str, timeout: float = 600.0) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONIOENCODING="utf-8")
    return subprocess.run(
        [sys.executable, "-m", "fleetform.cli", *args],
        capture_output=True, text=True, timeout=timeout, env=env, check=False,
    )  # fmt: skip


def _check_record(
    r: dict, n: int, steps: int | None = None, law: str = "none", graph: str | None = None
) -> None:
    assert r["n"] == n and isinstance(r["n"], int)
    assert r["law"] == law
    assert r["graph"] == graph
    assert isinstance(r["dt"], float) and r["dt"] == pytest.approx(1e-3)
    assert isinstance(r["steps"], int) and r["steps"] >= 1
    if steps is not None:
        assert r["steps"] == steps
    for key in ("seconds", "agent_steps_per_s", "real_time_factor", "warmup_s"):
        assert isinstance(r[key], float), key
    assert r["seconds"] > 0 and r["agent_steps_per_s"] > 0 and r["real_time_factor"] > 0
    assert r["warmup_s"] >= 0
    assert r["agent_steps_per_s"] == pytest.approx(r["n"] * r["steps"] / r["seconds"])
    assert r["real_time_factor"] == pytest.approx(r["steps"] * r["dt"] / r["seconds"])
    assert MACHINE_KEYS <= set(r["machine"])
    assert isinstance(r["machine"]["cpu_count"], int | None)


def test_bench_records():
    records = bench(ns=(1, 3), steps=50, repeats=1)
    assert [r["n"] for r in records] == [1, 3]
    for r, n in zip(records, (1, 3), strict=True):
        _check_record(r, n, steps=50)
        assert r["repeats"] == 1
    json.dumps(records)  # serialisable as it is


@pytest.mark.parametrize("law, graph", [("thesis", "ring"), ("consensus", "grid"), ("thesis", "path")])
def test_bench_records_for_coupled_fleets(law, graph):
    records = bench(ns=(1, 9), steps=20, repeats=1, law=law, graph=graph)
    _check_record(records[0], 1, steps=20, law=law, graph=None)  # one agent: nothing to couple
    _check_record(records[1], 9, steps=20, law=law, graph=graph)


@pytest.mark.parametrize("graph, edges", [("ring", 16), ("grid", 24), ("path", 15), ("complete", 120)])
def test_coupled_bench_scenarios_are_valid(graph, edges):
    """The coupled workloads pass the checks (K̃ invertible, thrust condition holds)."""
    sc = bench_scenario(16, 10, law="consensus", graph=graph)
    assert len(sc.coupling.edges) == edges
    check(sc)
    check(bench_scenario(16, 10, law="thesis", graph=graph))


def test_bench_scenario_is_valid_and_does_work():
    sc = bench_scenario(4, 100)
    check(sc)
    assert len(sc.agents) == 4 and sc.law == "none"
    assert sc.integration.record_every > 100 and sc.integration.hold == 1 and sc.integration.control == "zoh"
    shapes = {tuple(a.shape(0.0)) for a in sc.agents}
    assert len(shapes) == 4  # each agent its own offset
    rho_f0 = sc.formation.rho_f(0.0)
    for a in sc.agents:  # an initial position error relative to ρ_f(0) + p_i
        assert abs(sum((a.initial.rho[k] - rho_f0[k] - a.shape(0.0)[k]) ** 2 for k in range(3))) > 0.01


def test_choose_steps():
    assert choose_steps(1e-6, 0.5) == 500_000
    assert choose_steps(1.0, 0.5) == 200  # at least MIN_STEPS
    assert choose_steps(0.0) == 200
    assert 10_000 <= choose_steps(3.7e-5, 0.5) <= 14_000


@pytest.mark.parametrize(
    "kwargs",
    [dict(ns=(0,)), dict(ns=()), dict(ns=(1,), repeats=0), dict(ns=(1,), steps=0), dict(ns=(1,), dt=-1.0),
     dict(ns=(1,), law="nope")],
)  # fmt: skip
def test_bench_bad_input(kwargs):
    with pytest.raises(ParameterError):
        bench(**kwargs)


def test_cli_bench_json():
    p = _cli("bench", "--n", "1", "2", "--repeats", "1", "--steps", "50", "--json")
    assert p.returncode == 0, p.stderr
    records = json.loads(p.stdout)  # exactly one JSON document, nothing else on stdout
    assert isinstance(records, list) and [r["n"] for r in records] == [1, 2]
    for r, n in zip(records, (1, 2), strict=True):
        _check_record(r, n, steps=50)


def test_cli_bench_table(capsys):
    assert cli.main(["bench", "--n", "2", "--repeats", "1", "--steps", "20"]) == 0
    out = capsys.readouterr().out
    assert "agent-steps/s" in out and "real-time" in out
    assert out.strip().splitlines()[-1].split()[:4] == ["none", "zoh", "-", "2"]


def test_cli_bench_json_coupled_continuous_and_machine():
    """The coupled laws on a ring, the continuous (per-stage) mode and the machine (threads) in one
    JSON document."""
    p = _cli("bench", "--n", "3", "--repeats", "1", "--steps", "20", "--law", "none", "thesis", "consensus",
             "--control", "zoh", "continuous", "--json")  # fmt: skip
    assert p.returncode == 0, p.stderr
    records = json.loads(p.stdout)
    got = [(r["control"], r["law"], r["graph"]) for r in records]
    assert got == [(c, law, None if law == "none" else "ring") for c in ("zoh", "continuous")
                   for law in ("none", "thesis", "consensus")]  # fmt: skip
    for r in records:
        _check_record(r, 3, steps=20, law=r["law"], graph=r["graph"])
        assert r["machine"]["numba_threads"] >= 1 and r["machine"]["cpu_count"] >= 1


def test_bench_rejects_an_unknown_control_mode():
    with pytest.raises(ParameterError, match="bench.control"):
        bench(ns=(1,), control="sometimes")


@pytest.mark.parametrize("command", [None, *(c.name for c in cli.COMMANDS)])
def test_help_exits_0(command, capsys):
    argv = ["--help"] if command is None else [command, "--help"]
    assert cli.main(argv) == 0
    assert "usage:" in capsys.readouterr().out


def test_help_subprocess():
    p = _cli("bench", "--help", timeout=120)
    assert p.returncode == 0 and "--json" in p.stdout


def test_version(capsys):
    assert cli.main(["version"]) == 0
    assert capsys.readouterr().out.strip() == f"fleetform {__version__}"
    assert cli.main(["--version"]) == 0


@pytest.mark.parametrize(
    "argv", [["bench", "--bogus"], ["--bogus"], [], ["nope"], ["bench", "--n", "x"], ["bench", "--n"]]
)
def test_usage_errors_exit_2(argv, capsys):
    assert cli.main(argv) == 2
    assert "error:" in capsys.readouterr().err


def test_unknown_option_subprocess_exits_2():
    p = _cli("bench", "--no-such-option", timeout=120)
    assert p.returncode == 2
    assert p.stdout == ""
    assert "error:" in p.stderr


@pytest.mark.parametrize(
    "argv", [["bench", "--n", "0"], ["bench", "--repeats", "0"], ["bench", "--law", "nope"]]
)
def test_parameter_error_exits_2_one_line(argv, capsys):
    assert cli.main(argv) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in cap.err


def test_other_failure_exits_1(monkeypatch, capsys):
    def boom(args):
        raise RuntimeError("something\nbroke")

    monkeypatch.setattr(cli, "COMMANDS", (cli.Command("boom", "fail", lambda p: None, boom),))
    assert cli.main(["boom"]) == 1
    assert capsys.readouterr().err == "error: something broke\n"
