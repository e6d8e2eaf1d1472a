"""The ``fleetform`` command line.

Every subcommand is a pair of functions, one that adds its options to an
:class:`argparse.ArgumentParser` and one that runs it from the parsed namespace and returns an
exit code, registered once in :data:`COMMANDS`. Exit codes: 0 ok, 2 bad input (usage errors and
:class:`~fleetform.vehicles.params.ParameterError`, reported as one ``error: <message>`` line on
stderr), 1 any other failure (``--traceback`` shows the traceback).
"""

from __future__ import annotations

import argparse
import json
import sys
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass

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
    p.add_argument("--law", default="none", help="coupling law (default: %(default)s; only 'none' so far)")
    p.add_argument(
        "--json", action="store_true", help="print the records as one JSON document and nothing else"
    )


def _bench_table(records: list[dict]) -> str:
    r0 = records[0]
    m = r0["machine"]
    lines = [
        f"fleetform bench: law {r0['law']}, dt = {r0['dt']:g} s, controller (ZOH) + one RK4 step per step, "
        f"no recording, best of {r0['repeats']}",
        f"machine: {m.get('cpu_model') or m['processor']} ({m['machine']}, {m['cpu_count']} CPUs), Python {m['python']}, "
        f"numba {m['numba']}, numpy {m['numpy']}",
        "",
        f"{'n':>6}  {'steps':>10}  {'seconds':>8}  {'agent-steps/s':>14}  {'real-time x':>12}  {'warm-up s':>9}",
    ]
    for r in records:
        lines.append(
            f"{r['n']:>6}  {r['steps']:>10,}  {r['seconds']:>8.3f}  {r['agent_steps_per_s']:>14,.0f}  "
            f"{r['real_time_factor']:>12,.1f}  {r['warmup_s']:>9.2f}"
        )
    return "\n".join(lines)


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import bench

    records = bench(ns=args.n, dt=args.dt, steps=args.steps, repeats=args.repeats, law=args.law)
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


# --- registry: the one place where subcommands are listed --------------------------------------

COMMANDS: tuple[Command, ...] = (
    Command(
        "bench",
        "measure closed-loop agent-steps per second",
        _bench_arguments,
        cmd_bench,
        description="Closed-loop throughput (controller + one RK4 step per step) of n independent agents "
        "tracking the thesis path (4.87a); compilation is excluded and reported as warm-up.",
    ),
    Command("version", "print the fleetform version", _version_arguments, cmd_version),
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
