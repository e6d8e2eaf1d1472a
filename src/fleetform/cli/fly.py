"""``fleetform fly``: fly a scenario with the station and its vehicles as processes (docs/station.md)."""

from __future__ import annotations

import argparse
import sys

HELP = "fly a scenario with the station and its vehicles as processes"
DESCRIPTION = "Start the station and every vehicle on loopback (relays for impaired links), fly the scenario, stop them, and write DIR/result.nc (the format of run) and DIR/flight.json (docs/station.md)."


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", metavar="SCENARIO", help="a shipped scenario or a scenario file")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (result.nc, flight.json)")
    p.add_argument(
        "--keys", default=None, metavar="DIR", help="key directory (default: DIR/keys, made if absent)"
    )
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario field"
    )
    p.add_argument(
        "--kill", action="append", default=[], metavar="WHO@T",
        help="testing aid: SIGKILL 'station' or an agent at flight time T (s)",
    )  # fmt: skip


def handler(args: argparse.Namespace) -> int:
    from ..api import load
    from ..errors import ParameterError
    from ..station.fly import fly

    sc = load(args.scenario, args.set)
    kills = []
    for k in args.kill:
        who, _, t = k.partition("@")
        try:
            kills.append((who, float(t)))
        except ValueError:
            raise ParameterError(f"fly --kill: expected WHO@SECONDS, got {k!r}") from None
    code = fly(sc, args.out, keys=args.keys, kills=kills, announce=True)
    # code 1: fly printed one "error:" line per failed child, saying what was written (nothing,
    # when a child failed at its start); no "wrote" line, as for a good flight
    if code == 0:
        print(f"wrote {args.out}/result.nc and {args.out}/flight.json")
    elif code == 130:
        print(f"error: interrupted; the vehicles landed; wrote {args.out}/result.nc and {args.out}/flight.json",
              file=sys.stderr)  # fmt: skip
    return code
