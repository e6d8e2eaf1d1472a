"""``python -m fleetform.cli``: the command line."""

from . import entry

entry()
