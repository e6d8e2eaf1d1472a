"""``fleetform sweep NAME-or-SPEC.toml --out DIR [--workers N | --scheduler tcp://HOST:PORT] [--resume]``
and ``fleetform sweeps`` (the shipped sweeps), :mod:`fleetform.sweep`. Bad input (the spec, a run that fails validation, an unreachable scheduler, a
different spec on ``--resume``) exits 2 with one ``error:`` line before any work."""

from __future__ import annotations

import argparse
import sys

from .common import EXIT_OK

HELP = "run a sweep or Monte Carlo study (shipped or a spec file) on Dask, results in a zarr store"
DESCRIPTION = (
    "Run a sweep: a base scenario plus axes over any --set key (grids, lists, seeded random draws), "
    "batched into compiled calls and run on a LocalCluster of N worker processes (--workers, default: the "
    "cores; 0: in this process) or on an existing cluster (--scheduler tcp://HOST:PORT). Writes DIR/runs.zarr "
    "(appended per batch), DIR/results.zarr (indexed by the sweep axes), the figures and DIR/report.md (the "
    "worst runs, each with the command that re-runs it). --resume continues a killed sweep without "
    "recomputing a stored batch. See docs/sweeps.md."
)
SWEEPS_HELP = "list the shipped sweeps"
SWEEPS_DESCRIPTION = (
    "List the shipped sweeps (fleetform/sweep/specs/*.toml) by name, each with a one-line description."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "sweep", metavar="NAME-or-SPEC.toml", help="a shipped sweep (see `fleetform sweeps`) or a spec file"
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (store, figures, report)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="N",
                       help="worker processes of the local cluster (default: the cores; 0: no cluster)")  # fmt: skip
    where.add_argument(
        "--scheduler", default=None, metavar="tcp://HOST:PORT", help="an existing Dask scheduler"
    )
    p.add_argument("--resume", action="store_true", help="continue the sweep stored in DIR")
    p.add_argument("--num", type=int, default=None, metavar="K", help="override num of every random axis")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def handler(args: argparse.Namespace) -> int:
    from ..sweep.engine import run_sweep

    overrides = {} if args.num is None else {"num": args.num}
    plan, ds, info = run_sweep(args.sweep, args.out, workers=args.workers, scheduler=args.scheduler,
                               resume=args.resume, quiet=args.quiet, overrides=overrides)  # fmt: skip
    print(f"sweep {plan.spec.name}: {info['runs']} runs in {info['batches']} batches; computed {info['computed']}, "
          f"already stored {info['stored_before']}")  # fmt: skip
    if info["computed"]:
        print(f"throughput: {info['runs_per_second']:.4g} runs/s, {info['agent_steps_per_second']:.4g} agent-steps/s "
              f"({info['simulate_seconds']:.1f} s computing, {info['seconds']:.1f} s in all)")  # fmt: skip
    report = next((f for f in info["files"] if f.name == "report.md"), None)
    if report is not None:
        text = report.read_text(encoding="utf-8").split("\n## ")[0]
        print("\n".join(line for line in text.splitlines() if line.startswith("- ")))
    for f in info["files"]:
        print(f"wrote {f}")
    return EXIT_OK


def sweeps_arguments(p: argparse.ArgumentParser) -> None:
    del p


def sweeps_handler(args: argparse.Namespace) -> int:
    from ..sweep.spec import shipped

    for name, text in shipped().items():
        print(f"{name:24s} {text}")
    sys.stdout.flush()
    return EXIT_OK
