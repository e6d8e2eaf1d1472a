"""The impairment relay: its statistics match the configured probabilities and delays, it is
reproducible from its seed, and real datagrams through it are lost, duplicated and reordered;
the [network] table round-trips through scenario files and bad values are one line."""

from __future__ import annotations

import select
import socket
import struct
import time

import numpy as np
import pytest

from fleetform.errors import ParameterError
from fleetform.scenarios import catalog, files
from fleetform.station.network import LinkImpairment
from fleetform.station.protocol import bind_udp
from fleetform.station.relay import Impairment, Relay, RelayHub

M = 20_000


def _within(count: int, n: int, p: float) -> bool:
    """``count`` of ``n`` Bernoulli(p) draws within 5 standard deviations."""
    return abs(count - n * p) <= 5 * np.sqrt(n * p * (1 - p)) + 1


def test_impairment_statistics():
    cfg = LinkImpairment(loss=0.3, delay=0.05, jitter=0.01, reorder=0.1, reorder_delay=0.02, duplicate=0.05)
    imp = Impairment(cfg, np.random.default_rng(1))
    fates = [imp.deliveries(1.0) for _ in range(M)]
    s = imp.stats
    assert s.received == M and _within(s.lost, M, 0.3)
    kept = [f for f in fates if f]
    assert _within(s.duplicated, len(kept), 0.05) and _within(s.reordered, len(kept), 0.1)
    first = np.array([f[0] for f in kept])
    # delay + N(0, jitter) + reorder_delay · Bernoulli(0.1): mean and variance of the mixture
    mean = 0.05 + 0.1 * 0.02
    var = 0.01**2 + 0.02**2 * 0.1 * 0.9
    assert abs(first.mean() - mean) < 5 * np.sqrt(var / len(first))
    assert abs(first.var() - var) < 0.1 * var
    assert s.forwarded == len(kept) + s.duplicated


def test_blackout_drops_everything_inside_and_nothing_outside():
    imp = Impairment(LinkImpairment(blackouts=((1.0, 2.0), (5.0, 6.0))), np.random.default_rng(0))
    t = np.linspace(0, 8, 801)
    kept = np.array([bool(imp.deliveries(x)) for x in t])
    inside = ((t >= 1) & (t < 2)) | ((t >= 5) & (t < 6))
    assert not kept[inside].any() and kept[~inside].all()
    assert imp.stats.blackout == inside.sum()


def test_same_seed_same_fates():
    cfg = LinkImpairment(loss=0.5, jitter=0.01, duplicate=0.2)
    fa = Impairment(cfg, np.random.default_rng(7))
    fb = Impairment(cfg, np.random.default_rng(7))
    assert [fa.deliveries(0.0) for _ in range(500)] == [fb.deliveries(0.0) for _ in range(500)]


def _through_relay(cfg: LinkImpairment, n: int = 1000) -> tuple[list[int], dict]:
    rx = bind_udp(0)
    relay_port = bind_udp(0)  # find a free port, then hand it to the hub
    port = relay_port.getsockname()[1]
    relay_port.close()
    relay = Relay("test", port, rx.getsockname(), Impairment(cfg, np.random.default_rng(3)))
    hub = RelayHub([relay]).start()
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    got: list[int] = []

    def drain(wait: float) -> bool:
        if not select.select([rx], [], [], wait)[0]:
            return False
        while True:
            try:
                got.append(struct.unpack("<I", rx.recv(64))[0])
            except BlockingIOError:
                return True

    try:
        for i in range(n):
            tx.sendto(struct.pack("<I", i), ("127.0.0.1", port))
            if i % 20 == 0:
                time.sleep(0.001)
                drain(0.0)
        quiet_since = time.monotonic()
        while time.monotonic() - quiet_since < 0.3:
            if drain(0.05):
                quiet_since = time.monotonic()
    finally:
        hub.close()
        tx.close()
        rx.close()
    return got, hub.stats()["test"]


def test_real_datagrams_lost_duplicated_and_reordered():
    got, st = _through_relay(LinkImpairment(loss=0.25, duplicate=0.1, reorder=0.2, reorder_delay=0.01))
    assert st["received"] == 1000 and len(got) == st["forwarded"]
    assert _within(1000 - len(set(got)), 1000, 0.25)
    assert len(got) - len(set(got)) == st["duplicated"] > 0
    inversions = sum(1 for a, b in zip(got, got[1:], strict=False) if b < a)
    assert inversions > 0
    # Negative control: an ideal relay keeps every datagram, once, in order.
    got, st = _through_relay(LinkImpairment())
    assert got == list(range(1000))


def test_relay_port_in_use_refused():
    sock = bind_udp(0)
    port = sock.getsockname()[1]
    hub = RelayHub(
        [Relay("x", port, ("127.0.0.1", 9), Impairment(LinkImpairment(), np.random.default_rng(0)))]
    )
    with pytest.raises(ParameterError, match=f"UDP port {port}"):
        hub.start()
    sock.close()


def _with_network(text: str) -> str:
    base = files.dumps(catalog.resolve("thesis-4.3-pair-k1"))
    return base + "\n[network]\n" + text


def test_network_table_round_trips():
    sc = files.loads(
        _with_network('mode = "split"\n[network.agents.uav2.downlink]\nblackouts = [[2.0, 30.0]]\n')
    )
    assert sc.network.mode == "split"
    assert sc.network.link("uav2", "downlink").blackouts == ((2.0, 30.0),)
    assert sc.network.link("uav1", "downlink").blackouts == ()
    assert files.loads(files.dumps(sc)).network == sc.network


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('mode = "hybrid"', "network.mode: must be one of central, split"),
        ("[network.uplink]\nloss = 1.5", "network.uplink.loss: must be a probability"),
        ("control_rate = 0.0", "network.control_rate: must be a finite number > 0"),
        ("[network.agents.uav9.uplink]\nloss = 0.1", "network.agents.uav9: no agent of that name"),
        ("hold_after = 3.0", "network.hold_after: must be in"),
        ("lossy = 1", "network.lossy: extra inputs are not permitted"),
    ],
)
def test_bad_network_values_one_line(text, match):
    with pytest.raises(ParameterError, match=match):
        files.loads(_with_network(text))
