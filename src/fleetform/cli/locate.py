"""``fleetform locate``: the external localization source, the simulated overhead camera (docs/station.md)."""

from __future__ import annotations

import argparse

from .common import load_scenario, station_process_arguments

HELP = "the external localization: the simulated overhead camera over signed MAVLink 2"
DESCRIPTION = "The localization source: the scenario's simulated camera (rate, delays, noise, misses) on the vehicles' truth link, each detection sent to the station as a signed ATT_POS_MOCAP with its capture time (docs/station.md)."


def add_arguments(p: argparse.ArgumentParser) -> None:
    station_process_arguments(p, to_port=True)


def handler(args: argparse.Namespace) -> int:
    from ..station.locate import Locate
    from ..station.runtime import die_with_parent, stop_on_sigterm

    die_with_parent()
    stop_on_sigterm()  # fly stops its children with SIGTERM: records and stream stores written
    sc = load_scenario(args.scenario, [])
    return Locate(sc, args.keys, args.state, args.to_port).fly(args.now, args.record)
