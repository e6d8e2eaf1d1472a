"""The package's architecture: no import cycle among fleetform's modules (counting imports inside
functions, relative imports and ``from package import module``), and no source file over 800 lines.

The import graph is read from the source with :mod:`ast` (nothing is imported), so a lazy import
inside a function counts like one at the top: it hides a cycle, it does not remove it."""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

import fleetform

ROOT = Path(fleetform.__file__).resolve().parent
MAX_LINES = 800


def module_name(path: Path) -> str:
    parts = ["fleetform", *path.relative_to(ROOT).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def imported(name: str, path: Path, known: set[str]) -> set[str]:
    """fleetform modules that the module ``name`` (file ``path``) imports anywhere in its body."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join([*base, node.module] if node.module else base)
            else:
                mod = node.module or ""
            # ``from pkg import sub`` imports the submodule pkg.sub where one exists
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in known:  # ``import fleetform.a.b`` of a module: its own name
                t = t.rpartition(".")[0]
            if t and t != name:
                out.add(t)
    return out


def import_graph() -> nx.DiGraph:
    mods = modules()
    known = set(mods)
    g = nx.DiGraph()
    g.add_nodes_from(known)
    for name, path in mods.items():
        for t in imported(name, path, known):
            # a package's __init__ importing its own submodules (re-exports) is not a dependency of
            # those submodules on the package: keep the edge, it is a real import
            g.add_edge(name, t)
    return g


def package_cycles(g: nx.DiGraph) -> list[list[str]]:
    """Strongly connected components with more than one module (each holds at least one cycle);
    an edge from a package to its own submodule, or from a submodule to its parent package's
    ``__init__`` when that only re-exports, is still an edge."""
    return sorted(sorted(c) for c in nx.strongly_connected_components(g) if len(c) > 1)


def test_graph_sees_lazy_and_relative_imports():
    # negative control: the reader must see an import inside a function and a relative import
    src = (
        "def f():\n    from ..sim import result\n    from . import dataset\n    import fleetform.viz.plots\n"
    )
    tmp = ROOT / "sim" / "__arch_probe__.py"
    known = {"fleetform.sim.result", "fleetform.sim.dataset", "fleetform.viz.plots", "fleetform.sim"}
    try:
        tmp.write_text(src, encoding="utf-8")
        got = imported("fleetform.sim.__arch_probe__", tmp, known)
    finally:
        tmp.unlink()
    assert got == {"fleetform.sim.result", "fleetform.sim.dataset", "fleetform.viz.plots"}
    g = nx.DiGraph([("a", "b"), ("b", "c"), ("c", "a"), ("c", "d")])
    assert package_cycles(g) == [["a", "b", "c"]]


def test_no_import_cycles():
    cycles = package_cycles(import_graph())
    shown = []
    for comp in cycles:
        sub = import_graph().subgraph(comp)
        shown.append(" → ".join([*nx.find_cycle(sub)[0][:1], *(e[1] for e in nx.find_cycle(sub))]))
    assert not cycles, "import cycles (counting imports inside functions):\n" + "\n".join(shown)


def test_no_file_over_800_lines():
    long = {
        str(p.relative_to(ROOT)): n
        for p in ROOT.rglob("*.py")
        if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_LINES
    }
    assert not long, f"files over {MAX_LINES} lines: {long}"
