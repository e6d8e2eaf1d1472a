"""``fleetform station``: the ground station: the controller of all agents in real time (docs/station.md)."""

from __future__ import annotations

import argparse

from .common import load_scenario, station_process_arguments

HELP = "the ground station: the controller of all agents in real time"
DESCRIPTION = "The ground unit: the scenario's controller for all agents at the control rate from the vehicles' signed reports; lost vehicles are dropped from the graph (docs/station.md)."


def add_arguments(p: argparse.ArgumentParser) -> None:
    station_process_arguments(p)
    p.add_argument(
        "--down-port", action="append", default=[], metavar="N=PORT",
        help="send vehicle N's commands to PORT (a relay) instead of network.port + N",
    )  # fmt: skip
    p.add_argument(
        "--status", action="store_true", help="print the live status line (default: on a terminal)"
    )


def handler(args: argparse.Namespace) -> int:
    import sys

    from ..errors import ParameterError
    from ..station.network import check_port
    from ..station.runtime import die_with_parent, stop_on_sigterm
    from ..station.station import Station

    die_with_parent()
    stop_on_sigterm()  # fly stops its children with SIGTERM: records and stream stores written
    sc = load_scenario(args.scenario, [])
    down = None
    if args.down_port:
        try:
            down = {int(a): int(b) for a, b in (x.split("=") for x in args.down_port)}
        except ValueError:
            raise ParameterError(f"station --down-port: expected N=PORT, got {args.down_port!r}") from None
        for v, port in down.items():
            if not 1 <= v <= len(sc.agents):
                raise ParameterError(
                    f"station --down-port: no vehicle {v} in the scenario (1..{len(sc.agents)})"
                )
            check_port(f"station --down-port {v}", port)
        down = {
            v: down.get(v, (sc.network.port if sc.network else 14600) + v)
            for v in range(1, len(sc.agents) + 1)
        }
    st = Station(sc, args.keys, args.state, down)
    return st.fly(args.now, args.record, args.status or sys.stderr.isatty())
