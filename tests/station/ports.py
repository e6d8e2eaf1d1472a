"""Free loopback ports for the station tests: a whole block of a fleet's ports (station, vehicles,
relays, the localization source) checked free, so that tests on two xdist workers, or two suites
on one machine, never meet on a port."""

from __future__ import annotations

import socket

from fleetform.station.runtime import Ports


def free_base(n: int, tries: int = 50) -> int:
    """A port base B (network.port) whose station, vehicle and relay ports are all free: B from a
    port the kernel hands out (bind port 0), every port of the block checked by binding it."""
    for _ in range(tries):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            base = s.getsockname()[1] // 10 * 10
        p = Ports(base, n)
        if not (1024 <= base <= 60000 and p.locate <= 65535):
            continue
        want = [p.station, p.localization_relay, p.locate]
        want += [f(v) for v in range(1, n + 1) for f in (p.vehicle, p.uplink_relay, p.downlink_relay)]
        socks = []
        try:
            for port in want:
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", port))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no free block of ports on 127.0.0.1")
