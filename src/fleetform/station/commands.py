"""The station's commands (``keys``, ``vehicle``, ``station``, ``locate``, ``fly``): option
builders and handlers, registered in the CLI with one entry each (exit codes as the CLI's)."""

from __future__ import annotations

import argparse

__all__ = ["fly_handler", "keys_handler", "station_handler", "vehicle_handler"]


def keys_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dir", metavar="DIR", help="directory for the key files (created, mode 0700)")
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--scenario", metavar="SCENARIO", help="make one key per agent of this scenario (and locate)"
    )
    g.add_argument(
        "--vehicles", type=int, default=None, metavar="N",
        help="make keys for vehicles 1..N (and locate); default 2",
    )  # fmt: skip
    p.add_argument("--force", action="store_true", help="replace existing key files")


def keys_handler(args: argparse.Namespace) -> int:
    from ..errors import ParameterError
    from .keys import make_keys

    if args.scenario is not None:
        from ..api import load

        n = len(load(args.scenario).agents)
    else:
        n = 2 if args.vehicles is None else args.vehicles
        if n < 1:
            raise ParameterError(f"keys: --vehicles must be at least 1, got {n}")
    for path in make_keys(args.dir, range(1, n + 1), force=args.force):
        print(f"wrote {path} (mode 0600)")
    return 0


def _scenario(name: str):
    from ..api import load

    return load(name)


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


def vehicle_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--id", type=int, required=True, metavar="N", help="vehicle id: the N-th agent (1-based)")
    _common(p)
    p.add_argument(
        "--to-port", type=int, default=None, help="station (or relay) UDP port (default: network.port)"
    )


def vehicle_handler(args: argparse.Namespace) -> int:
    from .runtime import die_with_parent
    from .vehicle import Vehicle

    die_with_parent()
    sc = _scenario(args.scenario)
    return Vehicle(sc, args.id, args.keys, args.state, args.to_port).fly(args.now, args.record)


def station_arguments(p: argparse.ArgumentParser) -> None:
    _common(p)
    p.add_argument(
        "--down-port", action="append", default=[], metavar="N=PORT",
        help="send vehicle N's commands to PORT (a relay) instead of network.port + N",
    )  # fmt: skip
    p.add_argument(
        "--status", action="store_true", help="print the live status line (default: on a terminal)"
    )


def station_handler(args: argparse.Namespace) -> int:
    import sys

    from ..errors import ParameterError
    from .runtime import die_with_parent
    from .station import Station

    die_with_parent()
    sc = _scenario(args.scenario)
    down = None
    if args.down_port:
        try:
            down = {int(a): int(b) for a, b in (x.split("=") for x in args.down_port)}
        except ValueError:
            raise ParameterError(f"station --down-port: expected N=PORT, got {args.down_port!r}") from None
        down = {
            v: down.get(v, (sc.network.port if sc.network else 14600) + v)
            for v in range(1, len(sc.agents) + 1)
        }
    st = Station(sc, args.keys, args.state, down)
    return st.fly(args.now, args.record, args.status or sys.stderr.isatty())


def fly_arguments(p: argparse.ArgumentParser) -> None:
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


def fly_handler(args: argparse.Namespace) -> int:
    from ..api import load
    from ..errors import ParameterError
    from .fly import fly

    sc = load(args.scenario, args.set)
    kills = []
    for k in args.kill:
        who, _, t = k.partition("@")
        try:
            kills.append((who, float(t)))
        except ValueError:
            raise ParameterError(f"fly --kill: expected WHO@SECONDS, got {k!r}") from None
    code = fly(sc, args.out, keys=args.keys, kills=kills)
    if code in (0, 1):
        print(f"wrote {args.out}/result.nc and {args.out}/flight.json")
    return code
