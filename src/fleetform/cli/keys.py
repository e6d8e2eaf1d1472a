"""``fleetform keys``: make the signing keys of the station's links (docs/station.md)."""

from __future__ import annotations

import argparse

HELP = "make the signing keys of the station's links"
DESCRIPTION = "Write one 32-byte key per link (vehicle-N.key for each agent, locate.key) into DIR, files mode 0600 in a directory of mode 0700 (docs/station.md)."


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "dir",
        metavar="DIR",
        help="directory for the key files (created mode 0700; an existing one must be owner-only)",
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--scenario", metavar="SCENARIO", help="make one key per agent of this scenario (and locate)"
    )
    g.add_argument(
        "--vehicles", type=int, default=None, metavar="N",
        help="make keys for vehicles 1..N (and locate); default 2",
    )  # fmt: skip
    p.add_argument("--force", action="store_true", help="replace existing key files")


def handler(args: argparse.Namespace) -> int:
    from ..errors import ParameterError
    from ..station.keys import make_keys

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
