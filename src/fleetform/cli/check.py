"""``fleetform check NAME``: validate a scenario (shipped or a file) and print its analysis."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from .common import EXIT_OK, SCENARIO_HELP, check_any, load_scenario, naming_file, set_argument

HELP = "validate a scenario (shipped or a file) and print its analysis"
DESCRIPTION = (
    "Validate a shipped scenario or a scenario file without running it: fields, reference "
    "feasibility, the coupling (graph, components, K_tilde spectra) and the thrust margin bound <= f_r_min "
    "((4.19), docs/thesis-errata.md). Exit 0 valid, 2 invalid."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", metavar="NAME", help=SCENARIO_HELP)
    set_argument(p)
    p.add_argument("--json", action="store_true", help="print the analysis as one JSON document")


def handler(args: argparse.Namespace) -> int:
    from ..vehicles.kind import kind_of

    sc = load_scenario(args.name, args.set)
    with naming_file(args.name):
        analysis = check_any(sc)  # ParameterError: invalid, exit 2
    if args.json:
        doc = {"scenario": sc.name, "valid": True, **analysis}
        from ..sim.dataset import json_text  # strict JSON: a non-finite number is "inf", "-inf" or "nan"

        print(json_text(doc, indent=2))
        return EXIT_OK
    for line in kind_of(sc).check_text(sc, analysis):
        print(line)
    for line in coupling_lines(analysis):
        print(f"  {line}")
    return EXIT_OK


def _values_text(values: Sequence[float], most: int = 8) -> str:
    v = [float(x) for x in values]
    if len(v) <= most:
        return "[" + ", ".join(f"{x:.6g}" for x in v) + "]"
    return f"[{min(v):.6g} … {max(v):.6g}] ({len(v)} values)"


def coupling_lines(analysis: dict, most: int = 8) -> list[str]:
    """The coupling part of the analysis of ``check``: law, edges, components, K̃ spectra. Under
    law ``none`` the edges (a file's, or a coupled study's with ``--set coupling.law=none``) are
    accepted and said to be unused, and every agent is its own component."""
    edges = analysis.get("edges", [])
    shown = ", ".join(f"{a}-{b} (k_rho {kr:g}, k_nu {kn:g})" for a, b, kr, kn in edges[:most])
    more = f", … {len(edges) - most} more" if len(edges) > most else ""
    comps = analysis.get("components", [])
    unused = analysis.get("law") == "none" and edges
    if unused:  # law none couples nobody: the graph is kept (e.g. --set coupling.law=none) but unused
        comps = [[a] for a in analysis.get("agents", [])] or comps
    lines = [
        f"law {analysis.get('law')}; {len(edges)} edge{'s' if len(edges) != 1 else ''}"
        + (", unused: law none couples no agents" if unused else "")
        + (f": {shown}{more}" if edges else ""),
        f"{len(comps)} component{'s' if len(comps) != 1 else ''}: "
        + "; ".join("{" + ", ".join(c[:most]) + (", …" if len(c) > most else "") + "}" for c in comps[:most])
        + (f"; … {len(comps) - most} more" if len(comps) > most else ""),
    ]
    for key in ("rho", "nu"):
        if f"K_tilde_{key}_spectrum" in analysis:
            lines.append(
                f"K_tilde_{key} = I - L_{key}: eigenvalues {_values_text(analysis[f'K_tilde_{key}_spectrum'], most)}, "
                f"condition number {analysis[f'K_tilde_{key}_condition']:.6g}"
            )
    if "equal_position_velocity_gains" in analysis:
        same = analysis["equal_position_velocity_gains"]
        eq = (
            "(3.69a)" if analysis.get("realisation") else "(4.63a)"
        )  # unicycle analyses name their realisation
        lines.append(
            f"K_tilde_rho = K_tilde_nu: {eq} holds (rho~' = -S(omega_f) rho~ + nu~)"
            if same
            else f"K_tilde_rho != K_tilde_nu: {eq} does not hold (docs/thesis-errata.md (4.63a))"
        )
    return lines
