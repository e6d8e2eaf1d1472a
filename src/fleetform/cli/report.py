"""``fleetform report RESULT``: the interactive HTML report of a saved result."""

from __future__ import annotations

import argparse

from .common import EXIT_OK, RESULT_HELP, file_target, load_result

HELP = "write the interactive HTML report of a saved result"
DESCRIPTION = (
    "Write one self-contained HTML file (works offline) with a 3D view of the fleet "
    "(unicycles: in their plane; play/pause, time slider), error plots and the scenario's analysis."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("result", metavar="RESULT", help=RESULT_HELP)
    p.add_argument(
        "--out",
        metavar="FILE",
        default=None,
        help="the HTML file to write (default: report.html beside RESULT)",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")


def handler(args: argparse.Namespace) -> int:
    from ..viz.html import write_html_report

    out = file_target(args.out, "--out", "report.html")
    path, result = load_result(args.result)
    target = out if out is not None else path.parent / "report.html"
    written = write_html_report(result, target)
    if not args.quiet:
        print(f"wrote {written} (self-contained, works offline)")
    return EXIT_OK
