"""The ground station and its vehicles as real processes over a signed MAVLink 2 network.

Modules follow the data flow: :mod:`~.keys` (link secrets), :mod:`~.protocol` (signed MAVLink 2
frames and their checks), :mod:`~.relay` (the network impairment relay). See docs/station.md.
"""
