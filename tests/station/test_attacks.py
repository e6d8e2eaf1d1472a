"""Packets thrown at a running vehicle process and a running station process over loopback.

The test plays the legitimate peer (it holds the link key) and the attacker. Every datagram the
receiver reads is counted exactly once, as accepted or under one refusal reason, and the
legitimate traffic of these runs is never refused; so refusal counts equal to the attack counts
mean that no attack packet was accepted, and valid traffic sent after a forged packet dated an
hour ahead, had it been locked out, would show up as extra old time stamps."""

from __future__ import annotations

import dataclasses
import select
import socket
import subprocess
import sys
import time

import numpy as np
from mavlink_attack import raw_mav
from ports import free_base

from fleetform.api import load
from fleetform.scenarios.files import save
from fleetform.station import fly as fly_mod
from fleetform.station import wire
from fleetform.station.keys import make_keys, read_key
from fleetform.station.network import NetworkConfig
from fleetform.station.protocol import LinkKey, Sender, signing_time

N = 1000
M = 50
HOUR = 3600 * 100_000


def _scenario(tmp_path, port: int, duration: float):
    sc = load("thesis-4.3-pair-k1", [f"integration.duration={duration}", "integration.hold=40"])
    net = NetworkConfig(control_rate=25.0, imu_rate=100.0, port=port)
    return save(dataclasses.replace(sc, network=net), tmp_path / f"s{port}.toml"), sc


def _raw(key: LinkKey | None, system: int, component: int, stamp: int | None = None):
    return raw_mav(key, system, component, stamp)


def _hb(mav):
    return mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav)


def _attack_sets(key: LinkKey, system: int, component: int):
    legit = Sender(key, system, component)
    valid = [legit.pack(legit.mav.heartbeat_encode(6, 8, 0, 0, 4)) for _ in range(N)]
    wrong = LinkKey(bytes(b ^ 0x5A for b in key.secret), key.link_id)
    forged = [_hb(_raw(wrong, system, component)) for _ in range(N)]
    stale_mav = _raw(key, system, component, signing_time() - 60 * 100_000)
    stale = [_hb(stale_mav) for _ in range(N)]
    plain = _raw(None, system, component)
    unsigned = [
        plain.heartbeat_encode(6, 8, 0, 0, 4).pack(plain, force_mavlink1=bool(i % 2)) for i in range(N)
    ]
    garbled = []
    for i, p in enumerate(legit.pack(legit.mav.heartbeat_encode(6, 8, 0, 0, 4)) for _ in range(N)):
        b = bytearray(p)
        b[10 + i % 9] ^= 1 << (i % 8)
        garbled.append(bytes(b))
    future = _hb(_raw(wrong, system, component, signing_time() + HOUR))
    after = [legit.pack(legit.mav.heartbeat_encode(6, 8, 0, 0, 4)) for _ in range(M)]
    return valid, forged, stale, unsigned, garbled, future, after


def _throw(tx, addr, packets) -> None:
    for k, p in enumerate(packets):
        tx.sendto(p, addr)
        if k % 10 == 9:
            time.sleep(0.002)  # paced: the receiver drains its socket at its own tick


def _wait_datagram(sock, timeout: float, ping=None) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if ping is not None:
            ping()
        if select.select([sock], [], [], 0.2)[0]:
            sock.recv(65536)
            return
    raise AssertionError("no datagram from the process under test")


def _counts(record) -> dict:
    r = np.load(record)
    return dict(zip(r["count_names"].tolist(), r["counts"].tolist(), strict=True))


def _start(*argv):
    return subprocess.Popen([sys.executable, "-c", fly_mod._MAIN, *argv], stderr=subprocess.PIPE)


def test_attacks_on_a_vehicle_and_replay_after_its_restart(tmp_path):
    port = free_base(2)
    path, _ = _scenario(tmp_path, port, 5.0)
    keys, state = tmp_path / "keys", tmp_path / "state"
    make_keys(keys, [1, 2])
    state.mkdir()
    key = LinkKey(read_key(keys, "vehicle-1"), 1)
    station = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    station.bind(("127.0.0.1", port))  # the vehicle reports here
    addr = ("127.0.0.1", port + 1)
    args = ["vehicle", "--id", "1", str(path), "--keys", str(keys), "--state", str(state), "--now"]
    proc = _start(*args, "--record", str(tmp_path / "v1.npz"))
    try:
        _wait_datagram(station, 240)
        # made now: signed packets older than the signing window are stale to a fresh receiver
        valid, forged, stale, unsigned, garbled, future, after = _attack_sets(
            key, 255, wire.STATION_COMPONENT
        )
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for batch in (valid, valid, forged, stale, unsigned, garbled, [future], after):
            _throw(tx, addr, batch)
        assert proc.wait(60) == 0, proc.stderr.read().decode()
    finally:
        proc.kill()
    c = _counts(tmp_path / "v1.npz")
    assert c["accepted"] == N + M, c
    assert (c["bad_signature"], c["old_timestamp"], c["unsigned"], c["bad_crc"]) == (N + 1, 2 * N, N, N)
    # restart the vehicle on the same state directory and replay the valid packets: none accepted
    station.setblocking(False)
    while select.select([station], [], [], 0)[0]:
        station.recv(65536)  # the first run's reports
    proc = _start(*args, "--record", str(tmp_path / "v1b.npz"))
    try:
        _wait_datagram(station, 240)
        _throw(tx, addr, valid)
        assert proc.wait(60) == 0, proc.stderr.read().decode()
    finally:
        proc.kill()
        station.close()
    c = _counts(tmp_path / "v1b.npz")
    assert c["accepted"] == 0 and c["old_timestamp"] == N


def test_attacks_on_the_station(tmp_path):
    port = free_base(2)
    path, sc = _scenario(tmp_path, port, 4.0)
    keys = tmp_path / "keys"
    make_keys(keys, [1, 2])
    vkeys = {v: LinkKey(read_key(keys, f"vehicle-{v}"), v) for v in (1, 2)}
    digest = wire.scenario_hash(load(str(path)))
    vsocks = {}
    for v in (1, 2):
        vsocks[v] = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        vsocks[v].bind(("127.0.0.1", port + v))
    addr = ("127.0.0.1", port)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    hs = {v: Sender(vkeys[v], v, wire.VEHICLE_COMPONENT) for v in (1, 2)}

    def handshake():
        for s in hs.values():
            tx.sendto(s.pack(wire.heartbeat(s.mav, True)), addr)
            tx.sendto(s.pack(wire.hash_text(s.mav, digest)), addr)

    proc = _start("station", str(path), "--keys", str(keys), "--now", "--record", str(tmp_path / "st.npz"))
    try:
        _wait_datagram(vsocks[1], 240, ping=handshake)
        # the attack comes on vehicle 1's link, from another component than its handshake
        valid, forged, stale, unsigned, garbled, future, after = _attack_sets(vkeys[1], 1, 42)
        for batch in (valid, valid, forged, stale, unsigned, garbled, [future], after):
            _throw(tx, addr, batch)
        assert proc.wait(60) == 0, proc.stderr.read().decode()
    finally:
        proc.kill()
        for s in vsocks.values():
            s.close()
    c = _counts(tmp_path / "st.npz")
    assert c["accepted"] >= N + M
    assert (c["bad_signature"], c["old_timestamp"], c["unsigned"], c["bad_crc"]) == (N + 1, 2 * N, N, N)
    assert c["truncated"] == c["malformed"] == c["unknown_id"] == 0
