"""The fleet's loopback ports (station/runtime.py `Ports`): every port of a fleet distinct, for
fleets below, at and above the size where the blocks of 100 ran out (vehicle 99 used to take the
localization relay's port, vehicle 100 the first uplink relay's); the historical layout kept up
to 98 vehicles; a base whose last port passes 65535 refused naming network.port."""

from __future__ import annotations

import pytest

from fleetform.errors import ParameterError
from fleetform.station.network import NetworkConfig
from fleetform.station.runtime import Ports


def _all_ports(p: Ports, n: int) -> list[int]:
    out = [p.station, p.localization_relay, p.locate]
    for v in range(1, n + 1):
        out += [p.vehicle(v), p.uplink_relay(v), p.downlink_relay(v)]
    return out


@pytest.mark.parametrize("n", [1, 2, 97, 98, 99, 100, 101, 198, 199, 250, 1000])
def test_every_port_of_a_fleet_is_distinct(n):
    p = Ports(14600, n)
    ports = _all_ports(p, n)
    assert len(set(ports)) == len(ports)
    assert max(ports) == p.locate


def test_up_to_98_vehicles_the_layout_is_unchanged():
    p = Ports(20000, 98)
    assert (p.vehicle(98), p.localization_relay, p.uplink_relay(1), p.downlink_relay(98), p.locate) == (
        20098, 20099, 20101, 20298, 20300,
    )  # fmt: skip


def test_a_base_too_high_for_the_fleet_is_refused():
    names = [f"uav{i}" for i in range(1, 2001)]  # 2000 vehicles: blocks of 2100, last port B + 6300
    NetworkConfig(port=60000).validate(names[:10])  # 10 vehicles: last port 60300
    with pytest.raises(ParameterError, match=r"network\.port: .*2000 vehicles.*66300.*65535.*got 60000"):
        NetworkConfig(port=60000).validate(names)
