"""``python -m fleetform.cli``: the command line."""

from . import main

raise SystemExit(main())
