"""The ``fleetform`` command line (entry point ``fleetform.cli:main``).

Exit codes: 0 ok, 2 bad input (usage errors and :class:`~fleetform.errors.ParameterError`,
reported as one ``error: <message>`` line on stderr), 1 any other failure (``--traceback`` shows
the traceback), including a run that faults (its partial result is still written), 130
interrupted (Ctrl-C).

Commands: ``scenarios`` (the shipped scenarios, :mod:`fleetform.scenarios.registry`), ``check NAME``
(validation and thrust margins), ``run NAME [--out DIR] [--quiet] [--set KEY=VALUE]…`` (result.nc and
figures), ``plot``/``report``/``export RESULT`` (from a saved result), ``demo [--out DIR]`` (every
scenario and a report), ``bench`` and ``version``. ``check`` and ``run`` also take the path of a
scenario file (TOML, :mod:`fleetform.scenarios.files`, docs/scenario-files.md); ``scenarios
--export DIR`` writes the shipped scenarios as such files.

Adding a command
----------------
One module per command, ``fleetform/cli/<command>.py``, defining

- ``HELP``: the one-line help shown by ``fleetform --help``;
- ``DESCRIPTION``: the paragraph shown by ``fleetform <command> --help`` (or ``None``);
- ``add_arguments(p: argparse.ArgumentParser) -> None``: the command's options;
- ``handler(args: argparse.Namespace) -> int``: runs it and returns the exit code. Raise
  :class:`~fleetform.errors.ParameterError` for bad input (exit 2, one line); any other exception
  is a failure (exit 1).

Keep the module's top-level imports light (standard library, ``.common``): import the package's
heavy parts (numba, matplotlib, xarray) inside ``handler`` so that ``--help`` stays fast. Shared
helpers (loading a scenario or a result, ``--set``, the progress bar) live in
:mod:`fleetform.cli.common`. Then add ONE line to :data:`COMMANDS` below, e.g.::

    from . import mycommand
    ...
    Command("mycommand", mycommand.HELP, mycommand.add_arguments, mycommand.handler, mycommand.DESCRIPTION),

The order of :data:`COMMANDS` is the order of ``fleetform --help``.
"""

from __future__ import annotations

import argparse
import sys
import traceback
from collections.abc import Sequence

from .. import __version__
from . import bench, check, demo, export, plot, report, run, scenarios, sweep, version
from .common import EXIT_FAILURE, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, Command, one_line

__all__ = ["COMMANDS", "Command", "build_parser", "main"]

# --- registry: the one place where subcommands are listed (one line per command) ---------------

COMMANDS: tuple[Command, ...] = (
    Command("scenarios", scenarios.HELP, scenarios.add_arguments, scenarios.handler, scenarios.DESCRIPTION),
    Command("check", check.HELP, check.add_arguments, check.handler, check.DESCRIPTION),
    Command("run", run.HELP, run.add_arguments, run.handler, run.DESCRIPTION),
    Command("plot", plot.HELP, plot.add_arguments, plot.handler, plot.DESCRIPTION),
    Command("report", report.HELP, report.add_arguments, report.handler, report.DESCRIPTION),
    Command("export", export.HELP, export.add_arguments, export.handler, export.DESCRIPTION),
    Command("demo", demo.HELP, demo.add_arguments, demo.handler, demo.DESCRIPTION),
    Command("bench", bench.HELP, bench.add_arguments, bench.handler, bench.DESCRIPTION),
    Command("sweep", sweep.HELP, sweep.add_arguments, sweep.handler, sweep.DESCRIPTION),
    Command(
        "sweeps", sweep.SWEEPS_HELP, sweep.sweeps_arguments, sweep.sweeps_handler, sweep.SWEEPS_DESCRIPTION
    ),
    Command("version", version.HELP, version.add_arguments, version.handler, version.DESCRIPTION),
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
    from ..errors import ParameterError

    try:
        return int(args._handler(args))
    except ParameterError as exc:
        if args.traceback:
            traceback.print_exc()
        print(f"error: {one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:
        if args.traceback:
            traceback.print_exc()
        print(f"error: {one_line(exc)}", file=sys.stderr)
        return EXIT_FAILURE
