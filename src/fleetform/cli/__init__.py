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

import os
import signal
import sys


def _interrupted_while_importing(signum, frame):  # Ctrl-C before main() runs: one line, exit 130
    sys.stderr.write("error: interrupted\n")
    os._exit(130)


# only while this package imports (the console script imports it before calling main); restored below
_previous_sigint = signal.getsignal(signal.SIGINT)
if _previous_sigint is signal.default_int_handler:
    signal.signal(signal.SIGINT, _interrupted_while_importing)

import argparse  # noqa: E402
import traceback  # noqa: E402
from collections.abc import Sequence  # noqa: E402

from .._version import __version__  # noqa: E402
from . import (  # noqa: E402
    bench,
    check,
    compile,
    demo,
    export,
    fly,
    keys,
    locate,
    plot,
    report,
    run,
    scenarios,
    station,
    sweep,
    vehicle,
    version,
)
from .common import EXIT_FAILURE, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, Command, one_line  # noqa: E402

if signal.getsignal(signal.SIGINT) is _interrupted_while_importing:
    signal.signal(signal.SIGINT, _previous_sigint)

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
    Command("compile", compile.HELP, compile.add_arguments, compile.handler, compile.DESCRIPTION),
    Command("sweep", sweep.HELP, sweep.add_arguments, sweep.handler, sweep.DESCRIPTION),
    Command(
        "sweeps", sweep.SWEEPS_HELP, sweep.sweeps_arguments, sweep.sweeps_handler, sweep.SWEEPS_DESCRIPTION
    ),
    Command("keys", keys.HELP, keys.add_arguments, keys.handler, keys.DESCRIPTION),
    Command("vehicle", vehicle.HELP, vehicle.add_arguments, vehicle.handler, vehicle.DESCRIPTION),
    Command("locate", locate.HELP, locate.add_arguments, locate.handler, locate.DESCRIPTION),
    Command("station", station.HELP, station.add_arguments, station.handler, station.DESCRIPTION),
    Command("fly", fly.HELP, fly.add_arguments, fly.handler, fly.DESCRIPTION),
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
        p.set_defaults(_handler=c.handler, _parser=p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``); returns the exit code.

    Ctrl-C (SIGINT) at any point prints one ``error: interrupted…`` line (saying what was written,
    see :func:`fleetform.cli.common.output_folder`) and returns 130."""
    from .._interrupt import checkpoint, watching

    try:
        with watching():
            code = _main(argv)
            checkpoint()  # a Ctrl-C that a library swallowed on its way (see fleetform._interrupt)
            return code
    except KeyboardInterrupt as exc:
        print(f"error: {one_line(exc) if str(exc) else 'interrupted'}", file=sys.stderr)
        return EXIT_INTERRUPTED


def entry() -> None:
    """The ``fleetform`` console script (and ``python -m fleetform.cli``): :func:`main`, then Ctrl-C
    ignored while the interpreter exits. The work is done and reported by then; without this, a
    SIGINT during the interpreter's teardown (after Python has put back the default handler) kills
    the process silently with the signal instead of the exit code main returned."""
    if not set(sys.argv[1:]) & DASK_COMMANDS:
        without_dask()
    try:
        code = main()
    except KeyboardInterrupt:  # in the instant between main's own handler and the line below
        print("error: interrupted", file=sys.stderr)
        code = EXIT_INTERRUPTED
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    quick_exit(code)


#: the commands that compute with dask (a LocalCluster or a scheduler); the others run without it
DASK_COMMANDS = {"sweep"}


def without_dask() -> None:
    """Make dask unimportable in this process (``sys.modules["dask"] = None``): for a console
    command that computes nothing with dask (all but :data:`DASK_COMMANDS`).

    xarray looks dask up whenever it builds a variable (a dask array is one of its duck arrays)
    and asks dask for the active scheduler before every write, and dask's answer imports
    dask.distributed to look for a client: 0.73 s of a 20 s ``fleetform run``, for arrays that are
    numpy. Without dask xarray takes both answers from the ImportError (no dask arrays, no
    scheduler) and writes the same file (tests/unit/test_quick_exit.py). Not done by :func:`main`,
    which tests and other programs call in processes that may use dask."""
    sys.modules.setdefault("dask", None)  # type: ignore[arg-type]


def quick_exit(code: int) -> None:
    """End the process with ``code`` without the interpreter's teardown.

    What an exit must do is done here, in the order Python does it: ``threading._shutdown`` (the
    threading exit hooks, such as concurrent.futures' that ends a thread pool's workers, then the
    join of every thread that is not a daemon: a dask LocalCluster leaves such pools), the
    ``atexit`` functions (multiprocessing's, dask's, ``weakref.finalize``), the flush of the
    standard streams. What is skipped is the destruction of every module and object,
    which took 0.3 s after a run (numba's LLVM state) and 1.0 s after a run had written netCDF
    (h5py), a third of ``fleetform run``'s time (docs/design.md). Every file fleetform writes is
    closed before its command returns (atomic writes), so nothing is left to flush at teardown."""
    import atexit
    import threading

    shutdown = getattr(threading, "_shutdown", None)  # CPython's own first step of an exit
    if shutdown is not None and threading.current_thread() is threading.main_thread():
        shutdown()
    else:
        current = threading.current_thread()
        for thread in threading.enumerate():
            if thread is not current and not thread.daemon:
                thread.join()
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a reader that went away (fleetform … | head): nothing to do
            pass
    os._exit(code)


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    try:
        args, extra = parser.parse_known_args(argv)
        if extra:  # reported with the command's own usage, not the top-level one
            args._parser.error(f"unrecognized arguments: {' '.join(extra)}")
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
    except Exception as exc:
        from .._interrupt import received

        if _interrupted(exc) or received():  # Ctrl-C inside an import or a library that wrapped it
            print("error: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED
        if args.traceback:
            traceback.print_exc()
        print(f"error: {_failure_text(exc)}", file=sys.stderr)
        return EXIT_FAILURE


def _interrupted(exc: BaseException) -> bool:
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _failure_text(exc: Exception) -> str:
    """One line; an OSError as ``FILE: no space left on device`` (its strerror, lower case)."""
    if isinstance(exc, OSError) and exc.strerror:
        what = exc.strerror[:1].lower() + exc.strerror[1:]
        return f"{exc.filename}: {what}" if exc.filename else what
    return one_line(exc)
