"""``fleetform vehicle``: one simulated vehicle in real time over signed MAVLink 2 (docs/station.md)."""

from __future__ import annotations

import argparse

from .common import load_scenario, station_process_arguments

HELP = "one simulated vehicle in real time over signed MAVLink 2"
DESCRIPTION = "One software-in-the-loop vehicle: the plant of run in real time, its state reported to the station, commands taken, watchdog hold and landing (docs/station.md)."


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--id", type=int, required=True, metavar="N", help="vehicle id: the N-th agent (1-based)")
    station_process_arguments(p, to_port=True)


def handler(args: argparse.Namespace) -> int:
    from ..station.runtime import die_with_parent, stop_on_sigterm
    from ..station.vehicle import Vehicle

    die_with_parent()
    stop_on_sigterm()  # fly stops its children with SIGTERM: records and stream stores written
    sc = load_scenario(args.scenario, [])
    return Vehicle(sc, args.id, args.keys, args.state, args.to_port).fly(args.now, args.record)
