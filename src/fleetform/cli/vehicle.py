"""``fleetform vehicle``: one simulated vehicle in real time over signed MAVLink 2 (docs/station.md)."""

from __future__ import annotations

import argparse

HELP = "one simulated vehicle in real time over signed MAVLink 2"
DESCRIPTION = "One software-in-the-loop vehicle: the plant of run in real time, its state reported to the station, commands taken, watchdog hold and landing (docs/station.md)."


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--id", type=int, required=True, metavar="N", help="vehicle id: the N-th agent (1-based)")
    _common(p)
    p.add_argument(
        "--to-port", type=int, default=None, help="station (or relay) UDP port (default: network.port)"
    )


def handler(args: argparse.Namespace) -> int:
    from ..station.runtime import die_with_parent
    from ..station.vehicle import Vehicle

    die_with_parent()
    sc = _scenario(args.scenario)
    return Vehicle(sc, args.id, args.keys, args.state, args.to_port).fly(args.now, args.record)


def _common(p: argparse.ArgumentParser, record: bool = True) -> None:
    p.add_argument("scenario", metavar="SCENARIO", help="a shipped scenario or a scenario file")
    p.add_argument("--keys", default="keys", metavar="DIR", help="key directory (default: %(default)s)")
    p.add_argument(
        "--state", default=None, metavar="DIR", help="where the signing stream time stamps persist"
    )
    if record:
        p.add_argument("--record", default=None, metavar="FILE.npz", help="write what this process saw")
    p.add_argument(
        "--now", action="store_true", help="start at once instead of waiting for 'start T' on stdin"
    )


def _scenario(name: str):
    from ..api import load

    return load(name)
