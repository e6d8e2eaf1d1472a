"""``fleetform run NAME``: run a scenario (shipped or a file) and write its data and figures."""

from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path

from .common import (
    EXIT_FAILURE,
    EXIT_OK,
    SCENARIO_HELP,
    figure_process,
    load_scenario,
    naming_file,
    pdf_argument,
    run_and_write,
    set_argument,
)

HELP = "run a scenario (shipped or a file) and write its data and figures"
DESCRIPTION = (
    "Run a shipped scenario or a scenario file; write DIR/result.nc (netCDF, time x agent x component), "
    "the figures (PNG, with --pdf also PDF; for a fleet also Figures 4.3-4.7) and DIR/report.html (interactive, offline), "
    "and print a summary. A run that faults still writes its partial result and exits 1."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", metavar="NAME", help=SCENARIO_HELP)
    p.add_argument(
        "--out", metavar="DIR", default=None, help="output directory (default: out/NAME, for a file out/STEM)"
    )
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    pdf_argument(p)
    set_argument(p)


def summary(sc, result, files: list[Path], stale: list[str] = ()) -> str:
    """The paragraph printed after a run: setup, final errors, fault, files written, and the
    figures of an earlier run removed from the folder."""
    from ..viz.summary import errors_text, fault_text, setup_text

    head = f"{sc.name}: {sc.description}. " if sc.description else f"{sc.name}: "
    status = (
        f"FAULT: {fault_text(result.fault)}; the files hold the partial result up to the fault. "
        if result.fault is not None
        else "Completed without fault. "
    )
    where = f"Wrote {files[0].parent}/: {', '.join(f.name for f in files)}." if files else ""
    if stale:
        where += f" Removed the earlier run's figures this one does not make: {', '.join(stale)}."
    text = f"{head}{setup_text(sc, result)}; {errors_text(result)}. {status}{where}"
    return textwrap.fill(text, width=100, break_on_hyphens=False, break_long_words=False)


def handler(args: argparse.Namespace) -> int:
    from ..scenarios.catalog import scenario_path
    from ..viz.summary import fault_text

    # forked first, before this process imports the simulator: it is warm by the time the run ends
    figures = figure_process(args.pdf)
    try:
        sc = load_scenario(args.name, args.set)
        path = scenario_path(args.name)
        out = Path(args.out) if args.out else Path("out") / (path.stem if path is not None else args.name)
        with naming_file(args.name):  # validation fails before anything is written
            stale: list[str] = []
            result, files = run_and_write(sc, out, args.quiet, pdf=args.pdf, figures=figures, stale=stale)
    finally:
        figures.stop()  # a bad scenario: the waiting process ends
    try:
        if not args.quiet:
            print(summary(sc, result, files, stale))
    except KeyboardInterrupt:
        from ..errors import Interrupted

        raise Interrupted(
            f"interrupted; all files were written to {out}/: {', '.join(f.name for f in files)}"
        ) from None
    if result.fault is not None:
        print(f"error: {sc.name}: run faulted: {fault_text(result.fault)}; partial result in {out}",
              file=sys.stderr)  # fmt: skip
        return EXIT_FAILURE
    return EXIT_OK
