"""``fleetform scenarios``: list the shipped scenarios, or export them as scenario files."""

from __future__ import annotations

import argparse
import json

from .common import EXIT_OK

HELP = "list the shipped scenarios"
DESCRIPTION = (
    "List the shipped scenarios by name, each with a one-line description; with --export DIR, "
    "write them as scenario files DIR/NAME.toml."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print {name: description} as one JSON document")
    p.add_argument(
        "--export", metavar="DIR", default=None,
        help="write the shipped scenarios as scenario files DIR/NAME.toml (to copy and edit)",
    )  # fmt: skip


def handler(args: argparse.Namespace) -> int:
    from ..scenarios import registry

    if args.export is not None:
        from ..scenarios.catalog import export

        for path in export(args.export):
            print(f"wrote {path}")
        return EXIT_OK
    entries = {name: desc for name, (_, desc) in registry.SCENARIOS.items()}
    if args.json:
        print(json.dumps(entries, indent=2, ensure_ascii=False))
        return EXIT_OK
    width = max((len(n) for n in entries), default=0)
    for name, desc in entries.items():
        print(f"{name:<{width}}  {desc}")
    return EXIT_OK
