"""The ``fleetform`` command line.

Every subcommand is a pair of functions, one that adds its options to an
:class:`argparse.ArgumentParser` and one that runs it from the parsed namespace and returns an
exit code, registered once in :data:`COMMANDS`. Exit codes: 0 ok, 2 bad input (usage errors and
:class:`~fleetform.vehicles.params.ParameterError`, reported as one ``error: <message>`` line on
stderr), 1 any other failure (``--traceback`` shows the traceback), including a run that faults
(its partial result is still written).

Commands: ``scenarios`` (the shipped scenarios, :mod:`fleetform.scenarios.registry`), ``check NAME``
(validation and thrust margins), ``run NAME [--out DIR] [--quiet] [--set KEY=VALUE]…`` (result.nc and
figures), ``demo [--out DIR]`` (every scenario and a report.md), ``bench`` and ``version``.
``check`` and ``run`` also take the path of a scenario file (TOML, :mod:`fleetform.scenarios.files`,
docs/scenario-files.md); ``scenarios --export DIR`` writes the shipped scenarios as such files.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import __version__

__all__ = ["COMMANDS", "Command", "build_parser", "main"]

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2


@dataclass(frozen=True)
class Command:
    """A subcommand: its name, one-line help, an option builder and a handler returning an exit code."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    handler: Callable[[argparse.Namespace], int]
    description: str | None = None


# --- bench ------------------------------------------------------------------------------------


def _bench_arguments(p: argparse.ArgumentParser) -> None:
    from .bench import DEFAULT_NS

    p.add_argument(
        "--n", type=int, nargs="+", default=list(DEFAULT_NS), metavar="N",
        help="fleet sizes to measure (default: %(default)s)",
    )  # fmt: skip
    p.add_argument(
        "--repeats", type=int, default=3, help="timed runs per size, best kept (default: %(default)s)"
    )
    p.add_argument(
        "--steps", type=int, default=None,
        help="steps per timed run (default: sized so that one run takes about 0.5 s)",
    )  # fmt: skip
    p.add_argument("--dt", type=float, default=1e-3, help="RK4 step in seconds (default: %(default)s)")
    p.add_argument(
        "--law", nargs="+", default=["none"], metavar="LAW",
        help="coupling laws to measure: none, thesis, consensus (default: none)",
    )  # fmt: skip
    p.add_argument(
        "--graph",
        default="ring",
        help="coupling graph for coupled laws: ring, grid, path, complete (default: ring)",
    )
    p.add_argument(
        "--json", action="store_true", help="print the records as one JSON document and nothing else"
    )


def _bench_table(records: list[dict]) -> str:
    r0 = records[0]
    m = r0["machine"]
    lines = [
        f"fleetform bench: dt = {r0['dt']:g} s, controller (ZOH) + one RK4 step per step, "
        f"no recording, best of {r0['repeats']}",
        f"machine: {m.get('cpu_model') or m['processor']} ({m['machine']}, {m['cpu_count']} CPUs), Python {m['python']}, "
        f"numba {m['numba']}, numpy {m['numpy']}",
        "",
        f"{'law':>9}  {'graph':>8}  {'n':>6}  {'steps':>10}  {'seconds':>8}  {'agent-steps/s':>14}  "
        f"{'real-time x':>12}  {'warm-up s':>9}",
    ]
    for r in records:
        lines.append(
            f"{r['law']:>9}  {r['graph'] or '-':>8}  {r['n']:>6}  {r['steps']:>10,}  {r['seconds']:>8.3f}  {r['agent_steps_per_s']:>14,.0f}  "
            f"{r['real_time_factor']:>12,.1f}  {r['warmup_s']:>9.2f}"
        )
    return "\n".join(lines)


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import bench

    records = []
    for law in args.law:
        records += bench(
            ns=args.n, dt=args.dt, steps=args.steps, repeats=args.repeats, law=law, graph=args.graph
        )
    print(json.dumps(records, indent=2) if args.json else _bench_table(records))
    return EXIT_OK


# --- version ----------------------------------------------------------------------------------


def _version_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-v", "--verbose", action="store_true", help="also print Python and dependency versions")


def cmd_version(args: argparse.Namespace) -> int:
    print(f"fleetform {__version__}")
    if args.verbose:
        import platform
        from importlib import metadata

        print(f"python {platform.python_version()}")
        for dist in ("numpy", "scipy", "numba"):
            try:
                print(f"{dist} {metadata.version(dist)}")
            except metadata.PackageNotFoundError:
                print(f"{dist} not installed")
    return EXIT_OK


# --- shared by scenarios, check, run and demo -------------------------------------------------


def _set_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="override a scenario field by its dotted key, e.g. integration.duration=2.0, "
        "agents.uav1.params.mass=1.2 or agents.*.gains.k_rho=0.8 (repeatable)",
    )  # fmt: skip


def _load_scenario(name: str, assignments: Sequence[str]):
    """A shipped scenario by name, or a scenario file (a path, ``.toml``), with --set applied."""
    from .api import load

    return load(name, assignments)


@contextlib.contextmanager
def _naming_file(name: str):
    """Bad input found by the checks of a scenario file is reported as ``FILE: …``."""
    from .errors import ParameterError
    from .scenarios.files import scenario_path

    path = scenario_path(name)
    try:
        yield
    except ParameterError as exc:
        if path is None:
            raise
        raise ParameterError(f"{path}: {_one_line(exc)}") from None


_SCENARIO_HELP = (
    "a shipped scenario (see 'fleetform scenarios') or a scenario file (.toml, docs/scenario-files.md)"
)


def _fmt(x: float) -> str:
    return "nan" if not np.isfinite(x) else f"{x:.3g}"


def _final(result) -> dict[str, np.ndarray]:
    """Per agent, the last recorded ‖ρ_e‖, ‖ν_e‖, ∠R_e (|φ_e| for a unicycle), ‖ω_e‖ and shape
    error, under the keys of ERROR_LABELS and ``shape_err``."""
    n = len(result.scenario.agents)
    if result.t.shape[0] == 0:
        return {k: np.full(n, np.nan) for k in (*ERROR_LABELS, "shape_err")}
    norms = result.error_norms()
    if "phi_e" in norms:  # a unicycle: the heading error stands where the attitude error does
        norms["att_err"] = norms.pop("phi_e")
    out = {k: np.asarray(v[-1], dtype=float) for k, v in norms.items() if k in ERROR_LABELS}
    out["shape_err"] = np.asarray(result.shape_err[-1], dtype=float)
    return out


def _is_unicycle(sc) -> bool:
    from .api import is_unicycle

    return is_unicycle(sc)


def _check_any(sc) -> dict:
    """The checks of the scenario's vehicle kind (quadrotor or unicycle); returns the analysis."""
    from .api import check

    return check(sc)


#: error name → (label, units) in summaries
ERROR_LABELS = {
    "rho_e": ("‖ρ_e‖", "m"),
    "nu_e": ("‖ν_e‖", "m/s"),
    "att_err": ("∠R_e", "rad"),
    "omega_e": ("‖ω_e‖", "rad/s"),
}


#: the same for unicycles (heading error φ_e on SO(2), scalar ω_e; ERROR_LABELS keys)
UNICYCLE_LABELS = {
    "rho_e": ("‖ρ_e‖", "m"),
    "nu_e": ("‖ν_e‖", "m/s"),
    "att_err": ("‖φ_e‖", "rad"),
    "omega_e": ("‖ω_e‖", "rad/s"),
}


def _labels(result) -> dict[str, tuple[str, str]]:
    return UNICYCLE_LABELS if _is_unicycle(result.scenario) else ERROR_LABELS


def _agent_names(result) -> list[str]:
    return [a.name for a in result.scenario.agents]


def _fault_text(fault: dict) -> str:
    who = f", agent '{fault['agent']}'" if fault.get("agent") else ""
    return f"{fault['what']} at t = {fault['time']:.6g} s (step {fault['step']}{who})"


def _setup_text(sc, result) -> str:
    cfg = sc.integration
    n = len(sc.agents)
    if _is_unicycle(sc):
        return (
            f"{n} unicycle{'s' if n != 1 else ''}, law {sc.coupling.law}, {sc.controller.realisation}, "
            f"{cfg.duration:g} s (RK4, dt = {cfg.dt:g} s, continuous), {result.t.shape[0]} samples"
        )
    return (
        f"{n} agent{'s' if n != 1 else ''}, law {sc.law}, {cfg.duration:g} s (RK4, dt = {cfg.dt:g} s, "
        f"{cfg.control}{f' hold {cfg.hold}' if cfg.control == 'zoh' and cfg.hold > 1 else ''}), "
        f"{result.t.shape[0]} samples"
    )


def _errors_text(result) -> str:
    final = _final(result)
    names = _agent_names(result)
    many = len(names) > 1
    parts = []
    for key, (label, unit) in _labels(result).items():
        v = final[key]
        if many and np.isfinite(v).any():
            i = int(np.nanargmax(v))
            parts.append(f"{label} = {_fmt(v[i])} {unit} ({names[i]})")
        else:
            parts.append(f"{label} = {_fmt(np.nanmax(v) if np.isfinite(v).any() else np.nan)} {unit}")
    if many:
        v = final["shape_err"]
        parts.append(f"shape error = {_fmt(np.nanmax(v) if np.isfinite(v).any() else np.nan)} m")
    return ("final errors (worst agent): " if many else "final errors: ") + ", ".join(parts)


class _Progress:
    """A tqdm bar over simulated steps, on stderr, shown only when stderr is a terminal."""

    def __init__(self, label: str, quiet: bool):
        self.label = label
        self.quiet = quiet
        self.bar = None

    def __call__(self, done: int, total: int) -> None:
        if self.quiet:
            return
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=self.label, unit="step", unit_scale=True, leave=False,
                            disable=None, file=sys.stderr)  # fmt: skip
        self.bar.update(done - self.bar.n)
        if done >= total:
            self.close()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _run_and_write(sc, out: Path, quiet: bool = False):
    """Run ``sc`` and write result.nc and the figures into ``out``; returns (result, files).

    A faulted run is written as well (the partial result up to the fault). Unless ``quiet``, a
    progress bar is shown on a terminal."""
    from .sim.dataset import save_netcdf
    from .sim.run import run
    from .viz.html import write_html_report

    if _is_unicycle(sc):
        from .unicycle.plots import plot_unicycle
        from .unicycle.run import run as run_unicycle

        result = run_unicycle(sc)
        out.mkdir(parents=True, exist_ok=True)
        files = [result.to_netcdf(out / "result.nc"), *plot_unicycle(result, out)]
        return result, [*files, write_html_report(result, out / "report.html")]
    bar = _Progress(sc.name, quiet)
    try:
        result = run(sc, progress=bar)
    finally:
        bar.close()
    out.mkdir(parents=True, exist_ok=True)
    files = [save_netcdf(result, out / "result.nc")]
    files += result.plot(out)
    files.append(write_html_report(result, out / "report.html"))
    return result, files


def _summary(sc, result, files: list[Path]) -> str:
    import textwrap

    head = f"{sc.name}: {sc.description}. " if sc.description else f"{sc.name}: "
    status = (
        f"FAULT: {_fault_text(result.fault)}; the files hold the partial result up to the fault. "
        if result.fault is not None
        else "Completed without fault. "
    )
    where = f"Wrote {files[0].parent}/: {', '.join(f.name for f in files)}." if files else ""
    text = f"{head}{_setup_text(sc, result)}; {_errors_text(result)}. {status}{where}"
    return textwrap.fill(text, width=100, break_on_hyphens=False, break_long_words=False)


# --- scenarios ----------------------------------------------------------------------------------


def _scenarios_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print {name: description} as one JSON document")
    p.add_argument(
        "--export", metavar="DIR", default=None,
        help="write the shipped scenarios as scenario files DIR/NAME.toml (to copy and edit)",
    )  # fmt: skip


def cmd_scenarios(args: argparse.Namespace) -> int:
    from .scenarios import registry

    if args.export is not None:
        from .scenarios.files import export

        for path in export(args.export):
            print(f"wrote {path}")
        return EXIT_OK
    entries = {name: desc for name, (_, desc) in registry.SCENARIOS.items()}
    if args.json:
        print(json.dumps(entries, indent=2, ensure_ascii=False))
        return EXIT_OK
    width = max((len(n) for n in entries), default=0)
    for name, desc in entries.items():
        print(f"{name:<{width}}  {desc}")
    return EXIT_OK


# --- check --------------------------------------------------------------------------------------


def _check_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", metavar="NAME", help=_SCENARIO_HELP)
    _set_argument(p)
    p.add_argument("--json", action="store_true", help="print the analysis as one JSON document")


def cmd_check(args: argparse.Namespace) -> int:
    from .sim.run import THRUST_FORMULA

    sc = _load_scenario(args.name, args.set)
    with _naming_file(args.name):
        analysis = _check_any(sc)  # ParameterError: invalid, exit 2
    if args.json:
        doc = {"scenario": sc.name, "valid": True, **analysis}
        print(json.dumps(doc, indent=2, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))
        return EXIT_OK
    if _is_unicycle(sc):
        return _print_unicycle_check(sc, analysis)
    cfg = sc.integration
    n = len(sc.agents)
    print(
        f"{sc.name}: valid; {n} agent{'s' if n != 1 else ''}, law {sc.law}, {cfg.duration:g} s, "
        f"dt = {cfg.dt:g} s, control {cfg.control}"
    )
    names = analysis["agents"]
    width = max(5, *(len(a) for a in names))
    print(f"  {'agent':<{width}}  {'f_r_min (N)':>12}  {'thrust bound (N)':>17}  {'margin (N)':>11}")
    for a, fmin, need in zip(names, analysis["f_r_min"], analysis["thrust_bound"], strict=True):
        print(f"  {a:<{width}}  {fmin:>12.6g}  {need:>17.6g}  {fmin - need:>11.6g}")
    print(
        f"  f_r_min: least reference thrust over the run; thrust bound: {THRUST_FORMULA[sc.law]}; f > 0 is "
        "guaranteed where bound <= f_r_min ((4.19), ERRATA.md)"
    )
    for line in _coupling_lines(analysis):
        print(f"  {line}")
    return EXIT_OK


def _print_unicycle_check(sc, analysis: dict) -> int:
    cfg = sc.integration
    n = len(sc.agents)
    print(
        f"{sc.name}: valid; {n} unicycle{'s' if n != 1 else ''}, law {sc.coupling.law}, realisation "
        f"{analysis['realisation']}, {cfg.duration:g} s, dt = {cfg.dt:g} s"
    )
    names = analysis["agents"]
    width = max(5, *(len(a) for a in names))
    print(f"  {'agent':<{width}}  {'v_r min (m/s)':>13}  {'v_r max (m/s)':>13}  {'force bound (N)':>15}  "
          f"{'wheel limit (N)':>15}")  # fmt: skip
    bounds = analysis["force_bound"]  # None for offaxle: no a-priori bound
    for i, a in enumerate(names):
        bound = f"{bounds[i]:>15.6g}" if bounds is not None else f"{'-':>15}"
        print(
            f"  {a:<{width}}  {analysis['v_r_min'][i]:>13.6g}  {analysis['v_r_max'][i]:>13.6g}  "
            f"{bound}  {analysis['wheel_force_limit'][i]:>15.6g}"
        )
    print(
        "  v_r: reference speed over the run (must stay > 0, (3.13)); force bound: the largest force the law can ask"
    )
    for line in _coupling_lines(analysis):
        print(f"  {line}")
    return EXIT_OK


def _values_text(values: Sequence[float], most: int = 8) -> str:
    v = [float(x) for x in values]
    if len(v) <= most:
        return "[" + ", ".join(f"{x:.6g}" for x in v) + "]"
    return f"[{min(v):.6g} … {max(v):.6g}] ({len(v)} values)"


def _coupling_lines(analysis: dict, most: int = 8) -> list[str]:
    """The coupling part of the analysis of ``check``: law, edges, components, K̃ spectra."""
    edges = analysis.get("edges", [])
    shown = ", ".join(f"{a}-{b} (k_rho {kr:g}, k_nu {kn:g})" for a, b, kr, kn in edges[:most])
    more = f", … {len(edges) - most} more" if len(edges) > most else ""
    comps = analysis.get("components", [])
    lines = [
        f"law {analysis.get('law')}; {len(edges)} edge{'s' if len(edges) != 1 else ''}"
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
            else f"K_tilde_rho != K_tilde_nu: {eq} does not hold (ERRATA.md (4.63a))"
        )
    return lines


# --- run ----------------------------------------------------------------------------------------


def _run_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", metavar="NAME", help=_SCENARIO_HELP)
    p.add_argument(
        "--out", metavar="DIR", default=None, help="output directory (default: out/NAME, for a file out/STEM)"
    )
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    _set_argument(p)


def cmd_run(args: argparse.Namespace) -> int:
    from .scenarios.files import scenario_path

    sc = _load_scenario(args.name, args.set)
    path = scenario_path(args.name)
    out = Path(args.out) if args.out else Path("out") / (path.stem if path is not None else args.name)
    with _naming_file(args.name):  # validation fails before anything is written
        result, files = _run_and_write(sc, out, args.quiet)
    if not args.quiet:
        print(_summary(sc, result, files))
    if result.fault is not None:
        print(f"error: {sc.name}: run faulted: {_fault_text(result.fault)}; partial result in {out}",
              file=sys.stderr)  # fmt: skip
        return EXIT_FAILURE
    return EXIT_OK


# --- plot, report, export: from a saved result ---------------------------------------------------

_RESULT_HELP = "a result file written by 'fleetform run' (result.nc), or the directory holding it"


def _result_path(source: str) -> Path:
    from .errors import ParameterError

    path = Path(source)
    if path.is_dir():
        path = path / "result.nc"
    if not path.is_file():
        raise ParameterError(
            f"result: no such file {str(path)!r} (expected a result.nc written by 'fleetform run')"
        )
    return path


def _load_result(source: str, dataset_ok: bool = False):
    """(path, result) of a saved run: a SimResult, or a UnicycleResult for a unicycle file. With
    ``dataset_ok`` a unicycle file of an older fleetform (without the packed trace it is rebuilt
    from) comes back as its xarray Dataset (all that export needs)."""
    from .errors import ParameterError
    from .sim.dataset import load_netcdf, load_result

    path = _result_path(source)
    try:
        ds = load_netcdf(path)
        if ds.attrs.get("vehicle") == "unicycle":
            from .unicycle.result import unicycle_result_from_dataset

            if dataset_ok and "raw_X" not in ds:
                return path, ds
            return path, unicycle_result_from_dataset(ds, f"result: {str(path)!r}")
        return path, load_result(path)
    except ParameterError:
        raise
    except (OSError, ValueError, KeyError) as exc:
        raise ParameterError(f"result: cannot read {str(path)!r}: {_one_line(exc)}") from None


def _plot_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("result", metavar="RESULT", help=_RESULT_HELP)
    p.add_argument(
        "--out", metavar="DIR", default=None, help="where to write the figures (default: beside RESULT)"
    )
    p.add_argument(
        "--animate", metavar="FILE", default=None,
        help="also write an animation of the run (3D; unicycles in the plane): FILE.gif, or FILE.mp4 where ffmpeg is available",
    )  # fmt: skip
    p.add_argument(
        "--fps", type=float, default=20.0, help="animation frames per second (default: %(default)s)"
    )
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")


def cmd_plot(args: argparse.Namespace) -> int:
    path, result = _load_result(args.result)
    out = Path(args.out) if args.out else path.parent
    if args.animate:
        from .viz.animate import _check

        _check(Path(args.animate), args.fps, 300)  # a bad suffix or a missing ffmpeg fails before any work
    files = result.plot(out)
    if args.animate:
        files.append(result.animate(args.animate, fps=args.fps))
    if not args.quiet:
        print(f"wrote {len(files)} files: " + ", ".join(str(f) for f in files))
    return EXIT_OK


def _report_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("result", metavar="RESULT", help=_RESULT_HELP)
    p.add_argument(
        "--out",
        metavar="FILE",
        default=None,
        help="the HTML file to write (default: report.html beside RESULT)",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")


def cmd_report(args: argparse.Namespace) -> int:
    from .viz.html import write_html_report

    path, result = _load_result(args.result)
    target = Path(args.out) if args.out else path.parent / "report.html"
    written = write_html_report(result, target)
    if not args.quiet:
        print(f"wrote {written} (self-contained, works offline)")
    return EXIT_OK


def _export_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("result", metavar="RESULT", help=_RESULT_HELP)
    p.add_argument(
        "--csv", metavar="FILE", default=None, help="write one long CSV table (time, agent, variable, …)"
    )
    p.add_argument("--mat", metavar="FILE", default=None, help="write a MATLAB .mat file")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")


def cmd_export(args: argparse.Namespace) -> int:
    from .errors import ParameterError

    if not (args.csv or args.mat):
        raise ParameterError("export: give --csv FILE and/or --mat FILE")
    from .sim.export import to_csv, to_mat

    path, result = _load_result(args.result, dataset_ok=True)
    if _is_unicycle(getattr(result, "scenario", None)):
        result = result.to_dataset()
    files = ([to_csv(result, args.csv)] if args.csv else []) + (
        [to_mat(result, args.mat)] if args.mat else []
    )
    if not args.quiet:
        print("wrote " + ", ".join(str(f) for f in files))
    return EXIT_OK


# --- demo ---------------------------------------------------------------------------------------


def _demo_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out", metavar="DIR", default="demo-output", help="output directory (default: %(default)s)"
    )
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    _set_argument(p)


def _md_anchor(heading: str) -> str:
    """The anchor that GitHub-style renderers give a heading: lower case, punctuation dropped."""
    import re

    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _md_link(path: str) -> str:
    from urllib.parse import quote

    return quote(path, safe="/")


def _report_section(name: str, desc: str, entry: dict) -> list[str]:
    lines = [f"## {name}", "", desc, ""]
    if entry.get("error"):
        lines += [f"**Not run:** {entry['error']}", ""]
        return lines
    sc, result = entry["scenario"], entry["result"]
    lines.append(f"- setup: {_setup_text(sc, result)}")
    lines.append(
        f"- status: **FAULT**: {_fault_text(result.fault)}; the files hold the partial result up to the fault"
        if result.fault is not None
        else "- status: completed without fault"
    )
    final = _final(result)
    names = _agent_names(result)
    head = " | ".join(f"{label} ({unit})" for label, unit in _labels(result).values())
    lines += ["", f"| agent | {head} | shape error (m) |", "|---|" + "---|" * (len(ERROR_LABELS) + 1)]
    rows = range(len(names))
    if len(names) > 12:  # the worst agents by final position error
        order = np.argsort(-np.nan_to_num(final["rho_e"], nan=np.inf))
        rows = order[:12]
    for i in rows:
        vals = " | ".join(_fmt(final[k][i]) for k in ERROR_LABELS)
        lines.append(f"| {names[i]} | {vals} | {_fmt(final['shape_err'][i])} |")
    if len(names) > 12:
        lines.append(f"| ({len(names) - 12} more agents with smaller final ‖ρ_e‖) | | | | | |")
    d = _md_link(name)
    lines += [
        "",
        f'Data: [{name}/result.nc]({d}/result.nc) (netCDF4; `xarray.open_dataset(path, engine="h5netcdf")`)',
        "",
        f"![error magnitudes of {name}]({d}/errors.png)",
        "",
        f"Error magnitudes ([PNG]({d}/errors.png), [PDF]({d}/errors.pdf))",
        "",
        f"![spatial paths of {name}]({d}/paths.png)",
        "",
        f"Spatial paths ([PNG]({d}/paths.png), [PDF]({d}/paths.pdf))",
        "",
    ]
    if _is_unicycle(sc):
        what = "Wheel forces of the differential drive (3.10)–(3.11) against their limits"
        lines += [
            f"![{what}]({d}/wheels.png)",
            "",
            f"{what} ([PNG]({d}/wheels.png), [PDF]({d}/wheels.pdf))",
            "",
        ]
    elif len(sc.agents) > 1:
        for stem, what in (
            ("fleet-error-magnitudes", "Generalized coordinates and tracking errors (cf. thesis Fig. 4.3)"),
            ("fleet-paths", "Formation, references and vehicles (cf. thesis Figs 4.4, 4.6, 4.7)"),
            (
                "fleet-tracking-coupling",
                "Tracking vs coupling errors and the shape error (cf. thesis Fig. 4.5)",
            ),
        ):
            lines += [
                f"![{what}]({d}/{stem}.png)",
                "",
                f"{what} ([PNG]({d}/{stem}.png), [PDF]({d}/{stem}.pdf))",
                "",
            ]
    view = "Interactive view of the robots in the plane" if _is_unicycle(sc) else "Interactive 3D view"
    lines += [f"{view}: [{name}/report.html]({d}/report.html)", ""]
    return lines


def _report(entries: dict[str, dict], descs: dict[str, str]) -> str:
    import datetime as dt

    now = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
    lines = [
        "# fleetform demo",
        "",
        f"Generated by fleetform {__version__} on {now}: every shipped scenario, run and written to its own "
        "directory (`result.nc`, figures as PNG and PDF, `report.html`). Errors are the last recorded values: "
        "‖ρ_e‖, ‖ν_e‖ position and velocity errors in F (4.7), ∠R_e the attitude error angle (4.29a), "
        "‖ω_e‖ the angular velocity error (4.29b).",
        "",
        "| scenario | agents | status | "
        + " | ".join(
            f"{lb} ({u})" if lb == UNICYCLE_LABELS[k][0] else f"{lb} or {UNICYCLE_LABELS[k][0]} ({u})"
            for k, (lb, u) in ERROR_LABELS.items()
        )
        + " |",
        "|---|---|---|" + "---|" * len(ERROR_LABELS),
    ]
    for name, entry in entries.items():
        if entry.get("error"):
            lines.append(
                f"| [{name}](#{_md_anchor(name)}) | | not run | "
                + " | ".join("" for _ in ERROR_LABELS)
                + " |"
            )
            continue
        result = entry["result"]
        final = _final(result)
        status = "FAULT" if result.fault is not None else "ok"
        worst = " | ".join(
            _fmt(np.nanmax(final[k]) if np.isfinite(final[k]).any() else np.nan) for k in ERROR_LABELS
        )
        lines.append(
            f"| [{name}](#{_md_anchor(name)}) | {len(result.scenario.agents)} | {status} | {worst} |"
        )
    if len(entries) == 0:
        lines.append("| (no shipped scenarios) | | | | | | |")
    lines.append("")
    for name, entry in entries.items():
        lines += _report_section(name, descs[name], entry)
    return "\n".join(lines).rstrip() + "\n"


def _prepare_demo(names: list[str], assignments: Sequence[str]) -> dict[str, dict]:
    """Build, override and check every scenario before anything runs.

    A bad ``--set`` (unknown key, or a value that makes a valid scenario invalid) raises
    ParameterError: bad input, exit 2, nothing written. A shipped scenario that is broken by
    itself is recorded as an error and the others still run."""
    from .scenarios import registry
    from .vehicles.params import ParameterError

    plan: dict[str, dict] = {}
    for name in names:
        try:
            base = registry.get(name)
        except Exception as exc:
            plan[name] = {"error": f"cannot build: {type(exc).__name__}: {_one_line(exc)}"}
            continue
        sc = registry.override(base, assignments)  # ParameterError: a bad key or value, exit 2
        try:
            _check_any(sc)
        except ParameterError as exc:
            if assignments and _valid(base):
                raise ParameterError(f"scenario '{name}' with --set: {_one_line(exc)}") from None
            plan[name] = {"error": f"invalid scenario: {_one_line(exc)}"}
            continue
        plan[name] = {"scenario": sc}
    return plan


def _valid(sc) -> bool:
    from .vehicles.params import ParameterError

    try:
        _check_any(sc)
    except ParameterError:
        return False
    return True


def cmd_demo(args: argparse.Namespace) -> int:
    from .scenarios import registry

    out = Path(args.out)
    names = registry.names()
    descs = {name: registry.describe(name) for name in names}
    entries = _prepare_demo(names, args.set)
    failed = False
    for k, name in enumerate(names, 1):
        entry = entries[name]
        if "error" not in entry:
            try:
                entry["result"], entry["files"] = _run_and_write(entry["scenario"], out / name, args.quiet)
            except Exception as exc:  # keep going: one broken scenario should not hide the others
                if args.traceback:
                    traceback.print_exc()
                entry["error"] = f"{type(exc).__name__}: {_one_line(exc)}"
        if "error" in entry:
            failed = True
            print(f"error: {name}: {entry['error']}", file=sys.stderr)
            continue
        result = entry["result"]
        if result.fault is not None:
            failed = True
            print(f"error: {name}: run faulted: {_fault_text(result.fault)}; partial result in {out / name}",
                  file=sys.stderr)  # fmt: skip
        if not args.quiet:
            status = "FAULT" if result.fault is not None else "ok"
            print(f"[{k}/{len(names)}] {name}: {status}; {_errors_text(result)} -> {out / name}/")
    from .viz.demo import write_demo_html

    report = out / "report.md"
    text = _report(entries, descs)
    from ._atomic import write_text

    write_text(report, text)
    page = write_demo_html(text, out, out / "report.html")
    if not args.quiet:
        print(f"wrote {report} and {page} (self-contained)")
    return EXIT_FAILURE if failed else EXIT_OK


# --- registry: the one place where subcommands are listed --------------------------------------
def _station(name: str):
    """The (arguments, handler) pair of a station command (fleetform.station.commands)."""
    from .station import commands

    return getattr(commands, f"{name}_arguments"), getattr(commands, f"{name}_handler")


COMMANDS: tuple[Command, ...] = (
    Command(
        "scenarios",
        "list the shipped scenarios",
        _scenarios_arguments,
        cmd_scenarios,
        description="List the shipped scenarios by name, each with a one-line description; with --export DIR, "
        "write them as scenario files DIR/NAME.toml.",
    ),
    Command(
        "check",
        "validate a scenario (shipped or a file) and print its analysis",
        _check_arguments,
        cmd_check,
        description="Validate a shipped scenario or a scenario file without running it: fields, reference "
        "feasibility, the coupling (graph, components, K_tilde spectra) and the thrust margin bound <= f_r_min "
        "((4.19), ERRATA.md). Exit 0 valid, 2 invalid.",
    ),
    Command(
        "run",
        "run a scenario (shipped or a file) and write its data and figures",
        _run_arguments,
        cmd_run,
        description="Run a shipped scenario or a scenario file; write DIR/result.nc (netCDF, time x agent x component), "
        "the figures (PNG and PDF; for a fleet also Figures 4.3-4.7) and DIR/report.html (interactive, offline), "
        "and print a summary. A run that faults still writes its partial result and exits 1.",
    ),
    Command(
        "plot",
        "write the figures (and an animation) of a saved result",
        _plot_arguments,
        cmd_plot,
        description="Write the figures of a saved result (PNG and PDF): error norms and paths, and for a fleet "
        "the thesis's Figures 4.3-4.7 (for unicycles errors, paths and wheel forces); with --animate FILE.gif "
        "(or .mp4 with ffmpeg) an animation (3D, or in the plane for unicycles).",
    ),
    Command(
        "report",
        "write the interactive HTML report of a saved result",
        _report_arguments,
        cmd_report,
        description="Write one self-contained HTML file (works offline) with a 3D view of the fleet "
        "(unicycles: in their plane; play/pause, time slider), error plots and the scenario's analysis.",
    ),
    Command(
        "export",
        "export a saved result to CSV and/or MATLAB .mat",
        _export_arguments,
        cmd_export,
        description="Export a saved result: --csv FILE (one long table: time, agent, variable, component, value, "
        "units) and/or --mat FILE (MATLAB: every variable as time x agent x component).",
    ),
    Command(
        "demo",
        "run every shipped scenario and write a report",
        _demo_arguments,
        cmd_demo,
        description="Run every shipped scenario into DIR/<name>/ and write DIR/report.md with each "
        "scenario's description, final errors, fault and figures. Exit 1 if any run faulted.",
    ),
    Command(
        "bench",
        "measure closed-loop agent-steps per second",
        _bench_arguments,
        cmd_bench,
        description="Closed-loop throughput (controller + one RK4 step per step) of n independent agents "
        "tracking the thesis path (4.87a); compilation is excluded and reported as warm-up.",
    ),
    Command("version", "print the fleetform version", _version_arguments, cmd_version),
    Command("keys", "make the signing keys of the station's links", *_station("keys")),
    Command("vehicle", "one simulated vehicle in real time over signed MAVLink 2", *_station("vehicle")),
    Command("station", "the ground station: the controller of all agents in real time", *_station("station")),
    Command("fly", "fly a scenario with the station and its vehicles as processes", *_station("fly")),
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fleetform",
        description="Formation tracking with mutually coupled quadrotors: simulation, checks and benchmarks.",
    )
    parser.add_argument("-V", "--version", action="version", version=f"fleetform {__version__}")
    parser.add_argument("--traceback", action="store_true", help="show the full traceback of a failure")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for c in COMMANDS:
        p = sub.add_parser(c.name, help=c.help, description=c.description or c.help)
        c.add_arguments(p)
        p.set_defaults(_handler=c.handler)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``); returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage errors (2), --help and --version (0)
        return exc.code if isinstance(exc.code, int) else (EXIT_OK if exc.code is None else EXIT_USAGE)
    from .vehicles.params import ParameterError

    try:
        return int(args._handler(args))
    except ParameterError as exc:
        if args.traceback:
            traceback.print_exc()
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if args.traceback:
            traceback.print_exc()
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_FAILURE


def _one_line(exc: BaseException) -> str:
    msg = " ".join(str(exc).split())
    return msg or type(exc).__name__


if __name__ == "__main__":
    raise SystemExit(main())
