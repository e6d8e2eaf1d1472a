"""The eight reproducers of issue 14 (front door, second pass), each as it was reported: every one
failed before the fix (an escaped RecursionError or OverflowError, a huge allocation, minutes of
checking, a refused float, a crash inside the HDF5 write) and must now be bad input with one
line (exit 2) or, for the full disk, a plain failure (exit 1) that leaves nothing behind."""

from __future__ import annotations

import errno
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from fleetform import _atomic, cli
from fleetform.errors import ParameterError
from fleetform.scenarios import files
from fleetform.sim import limits

SHIPPED = Path(files.__file__).parent / "files"
PAIR = SHIPPED / "thesis-4.3-pair-k1.toml"


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.strip("\n").splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_1_deeply_nested_arrays_are_one_line_of_bad_input(tmp_path, capsys):
    path = tmp_path / "deep.toml"
    path.write_text("x = " + "[" * 1000 + "]" * 1000 + "\n", encoding="utf-8")
    assert cli.main(["check", str(path)]) == 2
    line = _one_line(capsys)
    assert line.startswith(f"error: {path}: ") and "nested" in line


def test_1b_nesting_the_parser_can_follow_is_still_limited(tmp_path, capsys):
    """200 levels: tomllib parses them, the schema would recurse; rejected before validation."""
    text = PAIR.read_text(encoding="utf-8").replace("seed = 0", "seed = 0\nextra = " + "[" * 200 + "]" * 200)
    path = tmp_path / "deep200.toml"
    path.write_text(text, encoding="utf-8")
    assert cli.main(["check", str(path)]) == 2
    assert "extra: unknown key" in _one_line(capsys)


def test_2_header_with_400_dotted_parts_is_an_unknown_key(tmp_path, capsys):
    path = tmp_path / "dotted.toml"
    path.write_text("[" + ".".join(f"k{i}" for i in range(400)) + "]\nv = 1\n", encoding="utf-8")
    assert cli.main(["check", str(path)]) == 2
    line = _one_line(capsys)
    assert f"error: {path}: k0: unknown key" in line and len(line) < 400


def test_2b_deep_unknown_key_inside_a_known_table(tmp_path, capsys):
    text = (
        PAIR.read_text(encoding="utf-8")
        + "\n[integration."
        + ".".join(f"k{i}" for i in range(400))
        + "]\nv = 1\n"
    )
    path = tmp_path / "dotted2.toml"
    path.write_text(text, encoding="utf-8")
    assert cli.main(["check", str(path)]) == 2
    assert "integration.k0: unknown key (known keys: dt, " in _one_line(capsys)


def test_3_huge_shape_is_bad_input_naming_the_shape(tmp_path, capsys):
    text = PAIR.read_text(encoding="utf-8")
    text, count = re.subn(r"(?m)^shape = \[[^\]]*\]", "shape = [0.0, 0.0, -1e308]", text, count=1)
    assert count == 1
    path = tmp_path / "big.toml"
    path.write_text(text, encoding="utf-8")
    assert cli.main(["check", str(path)]) == 2
    line = _one_line(capsys)
    assert "agent 'uav1': shape" in line and "-1e+308" in line


@pytest.mark.parametrize(
    "value", ["4611686018427387904", str(2**63 - 1), "1000000000", str(limits.MAX_CHECK_SAMPLES + 1)]
)
def test_4_check_samples_has_a_documented_upper_bound(value, capsys):
    assert cli.main(["check", "thesis-4.3-single", "--set", f"integration.check_samples={value}"]) == 2
    line = _one_line(capsys)
    assert "integration.check_samples" in line and f"{limits.MAX_CHECK_SAMPLES:,}" in line


def test_4b_the_bound_itself_is_accepted():
    from fleetform.scenarios import registry
    from fleetform.sim.run import check

    sc = registry.override(
        registry.get("thesis-4.3-single"),
        ["integration.duration=0.5", f"integration.check_samples={limits.MAX_CHECK_SAMPLES}"],
    )
    check(sc)


@pytest.mark.parametrize(
    "assignment, field",
    [
        ("integration.duration=1e154", "integration.duration"),
        ("integration.dt=1e-300", "integration.duration"),
        ("integration.duration=2e5", "integration.record_every"),
    ],
)
def test_5_check_rejects_what_the_run_could_not_store(assignment, field, capsys):
    assert cli.main(["check", "thesis-4.3-pair-k1", "--set", assignment]) == 2
    line = _one_line(capsys)
    assert line.startswith(f"error: {field}: ")
    if field == "integration.record_every":  # names the size and the record_every that would fit
        m = re.search(r"record_every ≥ ([\d,]+) would fit", line)
        assert m and " GB" in line
        k = int(m.group(1).replace(",", ""))
        argv = ["check", "thesis-4.3-pair-k1", "--set", assignment, "--set", f"integration.record_every={k}"]
        assert cli.main(argv) == 0, capsys.readouterr().err  # the suggestion fits the budget


def test_5b_the_budget_comes_from_the_environment(monkeypatch, capsys):
    monkeypatch.setenv("FLEETFORM_MEMORY_BUDGET", "1e5")
    assert cli.main(["check", "thesis-4.3-pair-k1"]) == 2
    assert "100 kB" in _one_line(capsys)
    monkeypatch.setenv("FLEETFORM_MEMORY_BUDGET", "lots")
    with pytest.raises(ParameterError, match="FLEETFORM_MEMORY_BUDGET"):
        limits.memory_budget()


def test_5c_unicycles_too(capsys):
    assert cli.main(["check", "thesis-3.4-unicycles", "--set", "integration.duration=2e5"]) == 2
    assert "integration.duration" in _one_line(capsys)


def _many_agents_file(path: Path, n: int) -> Path:
    head = PAIR.read_text(encoding="utf-8").split("[[agents]]")[0].replace('law = "thesis"', 'law = "none"')
    head = re.sub(r"(?m)^graph = .*\n|^k = .*\n|^k_nu = .*\n", "", head)
    body = "".join(f'[[agents]]\nname = "a{i}"\nshape = [{i}.0, 0.0, 0.0]\n' for i in range(n))
    path.write_text(head + body, encoding="utf-8")
    return path


def test_6_a_million_agents_get_a_fast_answer(tmp_path, capsys):
    """The limit is checked before parsing (headers counted) and again after it (any TOML form);
    the former quadratic duplicate-name check took 217 s at 10⁵ agents."""
    path = _many_agents_file(tmp_path / "million.toml", 10**6)
    assert cli.main(["check", str(path)]) == 2
    line = _one_line(capsys)
    assert "1,000,000 agents exceed the limit" in line and f"{limits.MAX_AGENTS:,}" in line
    inline = tmp_path / "inline.toml"  # the same fleet as an inline array: counted after parsing
    head = PAIR.read_text(encoding="utf-8").split("[[agents]]")[0]
    names = ", ".join(f'{{ name = "a{i}" }}' for i in range(limits.MAX_AGENTS + 1))
    inline.write_text(f"agents = [{names}]\n" + head, encoding="utf-8")
    with pytest.raises(ParameterError, match="agents exceed the limit"):
        files.load(inline)


def test_6b_duplicate_names_are_found_in_linear_time():
    """A fleet at the limit with one duplicate: found by counting (a quadratic scan would take
    minutes here), reported with the name."""
    from fleetform.scenarios import registry
    from fleetform.sim.run import check

    base = registry.get("thesis-4.3-single")
    agent = base.agents[0]
    import dataclasses

    agents = tuple(dataclasses.replace(agent, name=f"a{i}") for i in range(limits.MAX_AGENTS - 1))
    sc = dataclasses.replace(base, agents=(*agents, dataclasses.replace(agent, name="a7")))
    with pytest.raises(ParameterError, match=r"duplicate agent names \['a7'\]"):
        check(sc)
    with pytest.raises(ParameterError, match="agents exceed the limit"):
        check(dataclasses.replace(base, agents=(*agents, *agents[:2])))


def test_7_a_float_field_takes_a_float_whatever_the_file_wrote(capsys):
    text = PAIR.read_text(encoding="utf-8")
    assert re.search(r"(?m)^k = 1$", text)  # the shipped file writes an integer
    # k̃_ρ = 0.75 (0.5 makes K̃_ρ singular, which the thesis law refuses since session 18)
    assert cli.main(["check", str(PAIR), "--set", "coupling.edges.0.k_rho=0.75"]) == 0, (
        capsys.readouterr().err
    )
    assert "k_rho 0.75" in capsys.readouterr().out
    assert cli.main(["check", "thesis-4.3-pair-k1", "--set", "coupling.edges.0.k_rho=0.75"]) == 0
    assert (
        cli.main(["check", "thesis-4.3-pair-k1", "--set", "integration.hold=1.5"]) == 2
    )  # an int stays an int
    assert "expected an integer" in _one_line(capsys)


def _no_temporaries(folder: Path) -> list[str]:
    return [p.name for p in folder.rglob("*") if _atomic.TEMPORARY.match(p.name)]


def test_8_full_disk_during_the_netcdf_write(tmp_path, monkeypatch, capsys):
    """ENOSPC after part of result.nc is on disk: exit 1, one line "no space left on device", no
    temporary file, no result.nc. The netCDF bytes are built in memory, so the disk error is an
    ordinary write error, never one inside the HDF5 library (the reported segfault)."""
    real = _atomic._write_chunk
    calls = {"n": 0}

    def full_disk(fh, view):
        if fh.name and ".result.nc." in os.path.basename(fh.name):
            calls["n"] += 1
            real(fh, view[: len(view) // 2])  # a partial write, then the disk is full
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fh, view)

    monkeypatch.setattr(_atomic, "_write_chunk", full_disk)
    out = tmp_path / "out"
    assert (
        cli.main(["run", "thesis-4.3-single", "--set", "integration.duration=0.2", "--out", str(out), "-q"])
        == 1
    )
    line = _one_line(capsys)
    assert calls["n"] == 1
    assert line == f"error: {out / 'result.nc'}: no space left on device", line
    assert not (out / "result.nc").exists() and _no_temporaries(tmp_path) == []


_FSIZE_CHILD = """
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # so that a write past the limit fails (EFBIG)
resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))
from fleetform import cli
sys.exit(cli.main(sys.argv[1:]))
"""


def test_8b_a_real_write_error_from_the_kernel(tmp_path):
    """A file size limit (RLIMIT_FSIZE: the kernel refuses the write, like a full disk refuses it)
    while writing result.nc: a plain exit 1 with one line, no crash, no temporary file left."""
    out = tmp_path / "out"
    argv = ["run", "thesis-4.3-single", "--set", "integration.duration=1", "--out", str(out), "-q"]
    p = subprocess.run(
        [sys.executable, "-c", _FSIZE_CHILD, *argv], capture_output=True, text=True, timeout=900
    )
    assert p.returncode == 1, (p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0] == f"error: {out / 'result.nc'}: file too large", p.stderr
    assert _no_temporaries(tmp_path) == [] and not (out / "result.nc").exists()
