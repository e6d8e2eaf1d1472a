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


# --- the vehicle interface and the one-way results ---------------------------------------------


def test_every_vehicle_kind_implements_the_protocol():
    from fleetform.sim.base import Result
    from fleetform.vehicles.kind import VEHICLES, VehicleKind, kind, kind_of

    assert set(VEHICLES) == {"quadrotor", "unicycle"}
    for name, k in VEHICLES.items():
        assert isinstance(k, VehicleKind), name
        assert k.name == name and issubclass(k.result_type, Result) and k.result_type.vehicle == name
        assert len(k.state_names) == len(set(k.state_names)) > 0
        assert set(k.error_labels) == {"rho_e", "nu_e", "att_err", "omega_e"}
    assert kind_of(fleetform.load("thesis-3.4-unicycles")) is VEHICLES["unicycle"]
    assert kind_of(fleetform.load("thesis-4.3-single")) is VEHICLES["quadrotor"]
    import pytest

    from fleetform.errors import ParameterError

    with pytest.raises(ParameterError, match="unknown vehicle kind 'boat'"):
        kind("boat")
    with pytest.raises(ParameterError, match="got str"):
        kind_of("not a scenario")


def test_results_find_their_outputs_by_name(tmp_path):
    from fleetform import outputs

    res = fleetform.run("thesis-4.3-single", ["integration.duration=0.05"])
    calls = []
    outputs.register("plot", lambda result, outdir, **kw: calls.append((result, outdir)) or ["x"])
    try:
        assert res.plot(tmp_path) == ["x"] and calls == [(res, tmp_path)]
    finally:
        outputs._REGISTERED.pop("plot")
    files = res.plot(tmp_path / "figs")  # the package's default: fleetform.viz.figures.plot_result
    assert {p.name for p in files} == {"errors.png", "paths.png"}
    files = res.plot(tmp_path / "both", formats=("png", "pdf"))
    assert [p.name for p in files] == ["errors.png", "errors.pdf", "paths.png", "paths.pdf"]


def test_a_variable_group_is_a_one_place_change(tmp_path):
    """A feature's variable, added by one VariableGroup, reaches the dataset, the file, the export
    and attribute access; absent where its feature is off."""
    import numpy as np

    from fleetform.sim import dataset
    from fleetform.sim.export import mat_dict

    group = dataset.VariableGroup(
        {"speed": (("time", "agent"), "m s-1", "speed |nu|")},
        when=lambda r: r.X.shape[1] > 0,
        value=lambda r, name: np.linalg.norm(r.nu, axis=-1),
    )
    res = fleetform.run("thesis-4.3-single", ["integration.duration=0.05"])
    dataset.VARIABLE_GROUPS.append(group)
    try:
        np.testing.assert_array_equal(res.speed, np.linalg.norm(res.nu, axis=-1))
        back = dataset.load_netcdf(res.to_netcdf(tmp_path / "r.nc"))
        assert back["speed"].attrs["units"] == "m s-1"
        assert back["speed"].values.tobytes() == res.speed.tobytes()
        assert "speed" in mat_dict(res)
    finally:
        dataset.VARIABLE_GROUPS.remove(group)
    assert "speed" not in res.to_dataset()
