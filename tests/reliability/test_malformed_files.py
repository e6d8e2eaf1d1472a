"""Malformed scenario files: each file of tests/data/malformed/ breaks one thing of a valid file,
tests/data/scenarios/pair.toml (quadrotors) or, for the files named ``unicycle_*.toml``,
tests/data/scenarios/unicycles.toml (``vehicle = "unicycle"``), and says on its first line what
the one-line error must contain (``# expect: FIELD | VALUE | …``, written by hand). Both
``fleetform check FILE`` and ``fleetform run FILE --out DIR`` must exit 2 with exactly that one
stderr line, no traceback, nothing on stdout and no files in DIR."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from fleetform import cli
from fleetform.errors import ParameterError
from fleetform.scenarios import files

DATA = Path(__file__).resolve().parents[1] / "data"
MALFORMED = sorted((DATA / "malformed").glob("*.toml"))
VALID = DATA / "scenarios" / "pair.toml"
VALID_UNICYCLES = DATA / "scenarios" / "unicycles.toml"
UNICYCLE_MALFORMED = [p for p in MALFORMED if p.stem.startswith("unicycle_")]


def _expected(path: Path) -> list[str]:
    first = path.read_text(encoding="utf-8").splitlines()[0]
    assert first.startswith("# expect: "), f"{path.name}: first line must be '# expect: …'"
    return [part.strip() for part in first.removeprefix("# expect: ").split("|")]


def _one_error_line(err: str, path: Path) -> str:
    lines = err.strip("\n").splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert lines[0].startswith(f"error: {path}: "), lines[0]
    return lines[0]


def test_there_are_enough_malformed_files():
    assert len(MALFORMED) >= 20
    assert len(UNICYCLE_MALFORMED) >= 8
    for path in MALFORMED:
        assert len(_expected(path)) >= 2, path.name  # the field and the value (or position)


def _base(path: Path) -> Path:
    return VALID_UNICYCLES if path in UNICYCLE_MALFORMED else VALID


@pytest.mark.parametrize("valid, name", [(VALID, "pair"), (VALID_UNICYCLES, "unicycles")])
def test_the_base_file_is_valid(valid, name, capsys):
    """Each malformed file differs from its valid one by its defect, so the defect is what fails."""
    assert cli.main(["check", str(valid)]) == 0
    assert f"{name}: valid" in capsys.readouterr().out


@pytest.mark.parametrize("path", MALFORMED, ids=[p.stem for p in MALFORMED])
def test_the_defect_is_the_only_difference(path):
    """Past its two comment lines, a malformed file is its base with the defect: a few lines
    changed or added (or lines removed), so what fails is the defect and not a stray difference."""
    import difflib

    base = _base(path).read_text(encoding="utf-8").splitlines()[1:]
    body = path.read_text(encoding="utf-8").splitlines()[2:]
    changed = [ln for ln in difflib.ndiff(base, body) if ln[:1] in "+-"]
    assert changed, "identical to its base"
    assert sum(ln.startswith("+") and ln[2:].strip() != "" for ln in changed) <= 5, "\n".join(changed)


@pytest.mark.parametrize("path", MALFORMED, ids=[p.stem for p in MALFORMED])
def test_check_rejects_with_one_line(path, capsys):
    assert cli.main(["check", str(path)]) == 2
    cap = capsys.readouterr()
    line = _one_error_line(cap.err, path)
    for fragment in _expected(path):
        assert fragment in line, f"{fragment!r} not in {line!r}"
    assert cap.out == ""


@pytest.mark.parametrize("path", MALFORMED, ids=[p.stem for p in MALFORMED])
def test_run_rejects_and_writes_nothing(path, tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["run", str(path), "--out", str(out)]) == 2
    cap = capsys.readouterr()
    line = _one_error_line(cap.err, path)
    for fragment in _expected(path):
        assert fragment in line, f"{fragment!r} not in {line!r}"
    assert cap.out == ""
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("path", MALFORMED, ids=[p.stem for p in MALFORMED])
def test_library_raises_parameter_error(path):
    """load() or the check of its vehicle kind raises ParameterError (never another exception)."""
    with pytest.raises(ParameterError):
        cli.common.check_any(files.load(path))


def test_entry_point_subprocess(tmp_path):
    """The installed console script, in a fresh process: exit 2, one line, no traceback."""
    script = Path(sys.executable).with_name("fleetform")
    assert script.exists(), script
    path = DATA / "malformed" / "negative_mass.toml"
    out = tmp_path / "o"
    for argv in (["check", str(path)], ["run", str(path), "--out", str(out)]):
        proc = subprocess.run([str(script), *argv], capture_output=True, text=True, timeout=300)
        assert proc.returncode == 2, proc.stderr
        line = _one_error_line(proc.stderr, path)
        assert "agents[uav2].params.mass" in line and "-1.0" in line
        assert proc.stdout == ""
    assert not out.exists()


def test_missing_and_unreadable_files(tmp_path, capsys):
    cases = {
        tmp_path / "nope.toml": "no such scenario file",
        tmp_path: "is a directory",
    }
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(b'name = "caf\xe9"\n')
    cases[bad] = "not UTF-8 text: byte 0xe9 at offset 11"
    for path, fragment in cases.items():
        for argv in (["check", str(path)], ["run", str(path), "--out", str(tmp_path / "o")]):
            assert cli.main(argv) == 2
            line = _one_error_line(capsys.readouterr().err, path)
            assert fragment in line
    assert not (tmp_path / "o").exists()


def test_unknown_name_that_is_not_a_file(capsys):
    assert cli.main(["check", "no-such-thing"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown name 'no-such-thing'" in err and ".toml" in err
