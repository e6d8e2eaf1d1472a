"""fleetform: formation tracking with mutually coupled quadrotors on SE(3) and unicycles on SE(2)."""

__version__ = "0.1.0"
