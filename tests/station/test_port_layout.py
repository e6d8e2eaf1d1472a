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


def test_the_largest_fleet_fits_at_the_highest_base():
    """With at most 253 vehicles (system ids) and network.port ≤ 60000 the last port is at most
    60000 + 3 · 300 = 60900: the port check (B + 3S ≤ 65535) no longer decides; a 2000-vehicle
    fleet, which it used to refuse, is refused by its count."""
    names = [f"uav{i}" for i in range(1, 2001)]
    NetworkConfig(port=60000).validate(names[:253])
    assert Ports(60000, 253).locate == 60900
    with pytest.raises(ParameterError, match=r"^network: 2000 vehicles, at most 253"):
        NetworkConfig(port=60000).validate(names)


def test_more_than_253_vehicles_refused_in_one_line():
    """Vehicle N is MAVLink system N; 254 and 255 are the localization source and the station,
    and system ids end at 255: a 254th vehicle collided with locate, a 256th crashed in struct."""
    NetworkConfig(port=1024).validate([f"a{i}" for i in range(253)])
    for n in (254, 256):
        with pytest.raises(ParameterError, match=rf"^network: {n} vehicles, at most 253 \(MAVLink"):
            NetworkConfig(port=1024).validate([f"a{i}" for i in range(n)])


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("seed", -1, r"^network.seed: must be an integer ≥ 0, got -1$"),
        ("signing_window", float("inf"), r"^network.signing_window: must be a finite time ≥ 0, got inf$"),
        ("signing_window", float("nan"), r"^network.signing_window: must be a finite time ≥ 0, got nan$"),
    ],
)
def test_bad_seed_and_signing_window_refused_at_validation(field, value, match):
    with pytest.raises(ParameterError, match=match):
        NetworkConfig(**{field: value}).validate(["uav1", "uav2"])


def test_bad_to_port_and_down_port_one_line(tmp_path):
    """--to-port 70000 failed only at the first sendto ('port must be 0-65535'); now one line
    naming the option and the value, exit 2, before any work."""
    import subprocess
    import sys

    from fleetform.station import fly as fly_mod

    def cli(*argv):
        p = subprocess.run(
            [sys.executable, "-c", fly_mod._MAIN, *argv], capture_output=True, text=True, timeout=120
        )
        return p.returncode, p.stderr.strip().splitlines()

    keys = ["--keys", str(tmp_path / "nokeys"), "--now"]
    assert cli("vehicle", "--id", "1", "thesis-4.3-pair-k1", *keys, "--to-port", "70000") == (
        2, ["error: vehicle --to-port: a UDP port is 1..65535, got 70000"],
    )  # fmt: skip
    assert cli("station", "thesis-4.3-pair-k1", *keys, "--down-port", "1=0") == (
        2, ["error: station --down-port 1: a UDP port is 1..65535, got 0"],
    )  # fmt: skip
