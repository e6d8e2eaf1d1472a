"""``fleetform version``: the package version (and, verbose, Python's and the dependencies')."""

from __future__ import annotations

import argparse

from .._version import __version__
from .common import EXIT_OK

HELP = "print the fleetform version"
DESCRIPTION = None


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-v", "--verbose", action="store_true", help="also print Python and dependency versions")


def handler(args: argparse.Namespace) -> int:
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
