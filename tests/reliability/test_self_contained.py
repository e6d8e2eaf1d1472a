"""The repository stands on its own: no tracked file points outside it (to a sibling ``shared``
folder or to an errata file that only the developers had), and the project's own errata page
names tests that exist."""

from __future__ import annotations

import ast
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ERRATA_PAGE = ROOT / "docs" / "thesis-errata.md"

# spelled in pieces so that this file does not match itself
FORBIDDEN = ("../" + "shared", "/work/" + "shared", "ERRATA" + ".md")


def _tracked() -> list[Path]:
    out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True)
    return [ROOT / p for p in out.stdout.decode().split("\0") if p]


def test_no_tracked_file_points_outside_the_repository():
    hits = []
    for path in _tracked():
        if not path.is_file():
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:  # a binary file
            continue
        for lineno, line in enumerate(text.splitlines(), 1):
            for word in FORBIDDEN:
                if word in line:
                    hits.append(f"{path.relative_to(ROOT)}:{lineno}: {word}")
    assert not hits, "files pointing outside the repository:\n" + "\n".join(hits)


def test_errata_page_is_tracked_and_its_tests_exist():
    assert ERRATA_PAGE in _tracked()
    text = ERRATA_PAGE.read_text(encoding="utf-8")
    names: list[tuple[str, str]] = []
    for cell in re.findall(r"`([^`]*::[^`]*)`", text):  # `file::test` or `::test` (the previous file)
        file, _, func = cell.partition("::")
        file = file or names[-1][0]
        names.append((file, func))
    assert len(names) > 50
    missing = []
    for file, func in names:
        path = ROOT / "tests" / file
        assert path.is_file(), f"docs/thesis-errata.md names {file}, which does not exist"
        defined = {
            n.name for n in ast.parse(path.read_text(encoding="utf-8")).body if isinstance(n, ast.FunctionDef)
        }
        if func not in defined:
            missing.append(f"{file}::{func}")
    assert not missing, "docs/thesis-errata.md names tests that do not exist: " + ", ".join(missing)


def test_errata_page_covers_every_equation_cited_by_the_code():
    """Every equation number cited next to the errata page in src/ is a row of the page or named in it."""
    page = ERRATA_PAGE.read_text(encoding="utf-8")
    cited = set()
    for path in (ROOT / "src").rglob("*.py"):
        for m in re.finditer(
            r"\((\d\.\d{1,2}[a-e]?)\)[^\n]{0,40}docs/thesis-errata\.md", path.read_text(encoding="utf-8")
        ):
            cited.add(m.group(1))
    assert cited
    absent = sorted(eq for eq in cited if eq not in page)
    assert not absent, f"cited with docs/thesis-errata.md but not on the page: {absent}"


def _imports(path: Path) -> set[str]:
    """Modules imported anywhere in ``path`` (top level and inside functions), relative ones
    resolved against the package ``fleetform.scenarios``."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level == 1:
                base = "fleetform.scenarios" + (f".{base}" if base else "")
                out |= {base} | {f"{base}.{a.name}" for a in node.names}
            elif node.level == 2:
                out.add("fleetform." + base)
            else:
                out.add(base)
    return out


def test_the_schema_does_not_import_the_file_reader():
    """scenarios/reader imports scenarios/schema; the schema (and its base) must not import
    files back, not even inside a function (the reference page lives in scenarios/schema_docs)."""
    pkg = ROOT / "src" / "fleetform" / "scenarios"
    assert "fleetform.scenarios.schema" in _imports(pkg / "reader.py")
    reader_side = {f"fleetform.scenarios.{m}" for m in ("files", "reader", "writer", "registry", "catalog")}
    for schema_module in ("schema.py", "schema_base.py"):
        back = _imports(pkg / schema_module) & reader_side
        assert back == set(), (schema_module, back)


def test_no_signing_key_or_stray_scenario_is_tracked():
    """Keys are made per installation by ``fleetform keys`` (owner-only files) and never committed; the
    repository root holds only the project's own folders and files (a scenario written there by a
    test or a session is a leftover)."""
    tracked = [p.relative_to(ROOT) for p in _tracked()]
    keys = [str(p) for p in tracked if p.suffix == ".key"]
    assert not keys, f"signing keys tracked: {keys}"
    loose = [str(p) for p in tracked if len(p.parts) == 1 and p.suffix in (".toml", ".nc", ".json")]
    assert loose == ["pyproject.toml"], f"loose files at the repository root: {loose}"
