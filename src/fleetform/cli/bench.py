"""``fleetform bench``: closed-loop agent-steps per second (:mod:`fleetform.bench`)."""

from __future__ import annotations

import argparse
import json

from .common import EXIT_OK

HELP = "measure closed-loop agent-steps per second"
DESCRIPTION = (
    "Closed-loop throughput (controller + one RK4 step per step) of n independent agents "
    "tracking the thesis path (4.87a); compilation is excluded and reported as warm-up."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    # no import of fleetform.bench here: it loads numba, and --help (and every command's parser) must stay fast
    p.add_argument(
        "--n", type=int, nargs="+", default=None, metavar="N",
        help="fleet sizes to measure (default: fleetform.bench.DEFAULT_NS, 1 10 100 1000)",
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
        "--control", nargs="+", default=["zoh"], metavar="MODE",
        help="controller modes: zoh (held over each step), continuous (every RK4 stage) (default: zoh)",
    )  # fmt: skip
    p.add_argument(
        "--attitude", action="store_true",
        help="instead: compare a rotation-matrix and a unit-quaternion attitude over 10^6 RK4 steps",
    )  # fmt: skip
    p.add_argument(
        "--json", action="store_true", help="print the records as one JSON document and nothing else"
    )


def table(records: list[dict]) -> str:
    """The records of :func:`fleetform.bench.bench` as a fixed-width table."""
    r0 = records[0]
    m = r0["machine"]
    lines = [
        f"fleetform bench: dt = {r0['dt']:g} s, controller + one RK4 step per step, "
        f"no recording, best of {r0['repeats']}",
        f"machine: {m.get('cpu_model') or m['processor']} ({m['machine']}, {m['cpu_count']} CPUs, "
        f"{m.get('numba_threads')} numba threads), Python {m['python']}, numba {m['numba']}, numpy {m['numpy']}",
        "",
        f"{'law':>9}  {'control':>10}  {'graph':>8}  {'n':>6}  {'steps':>10}  {'seconds':>8}  {'agent-steps/s':>14}  "
        f"{'real-time x':>12}  {'warm-up s':>9}",
    ]
    for r in records:
        lines.append(
            f"{r['law']:>9}  {r.get('control', 'zoh'):>10}  {r['graph'] or '-':>8}  {r['n']:>6}  {r['steps']:>10,}  {r['seconds']:>8.3f}  {r['agent_steps_per_s']:>14,.0f}  "
            f"{r['real_time_factor']:>12,.1f}  {r['warmup_s']:>9.2f}"
        )
    return "\n".join(lines)


def handler(args: argparse.Namespace) -> int:
    from ..bench import DEFAULT_NS, bench

    if args.attitude:
        from ..bench_attitude import compare

        print(json.dumps(compare(), indent=2))
        return EXIT_OK

    records = []
    for control in args.control:
        for law in args.law:
            records += bench(
                ns=args.n or list(DEFAULT_NS), dt=args.dt, steps=args.steps, repeats=args.repeats, law=law, graph=args.graph,
                control=control,
            )  # fmt: skip
    print(json.dumps(records, indent=2) if args.json else table(records))
    return EXIT_OK
