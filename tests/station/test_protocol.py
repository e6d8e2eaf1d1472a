"""Signed MAVLink 2 links over real UDP sockets on 127.0.0.1: every attack of the issue is refused
and counted under its reason; the pymavlink traps are shown on pymavlink itself (negative
controls) and avoided by fleetform's receiver."""

from __future__ import annotations

import os
import select
import socket
import stat
import time

import pytest
from mavlink_attack import raw_mav
from pymavlink.dialects.v20 import common as mavlink2

from fleetform.errors import ParameterError
from fleetform.station.keys import make_keys, read_key
from fleetform.station.protocol import (
    REASONS,
    LinkKey,
    Receiver,
    Sender,
    StreamStore,
    UdpEndpoint,
    bind_udp,
    signing_time,
)

N = 1000
KEY = LinkKey(bytes(range(32)), link_id=3)
WRONG = LinkKey(bytes(range(1, 33)), link_id=3)
VEHICLE = 3


def _message(mav, i: int):
    return mav.attitude_quaternion_encode(i, 1.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3)


def _valid(count: int, sender: Sender | None = None) -> list[bytes]:
    sender = sender or Sender(KEY, VEHICLE, 1)
    return [sender.pack(_message(sender.mav, i)) for i in range(count)]


def _raw_mav(key: LinkKey | None, stamp: int | None = None):
    return raw_mav(key, VEHICLE, 1, stamp)


def _pack(mav, i: int, v1: bool = False) -> bytes:
    return _message(mav, i).pack(mav, force_mavlink1=v1)


class Rig:
    """A receiving endpoint on an ephemeral loopback port and a plain sending socket."""

    def __init__(self, store_path=None, **kw):
        self.sock = bind_udp(0)
        self.addr = self.sock.getsockname()
        self.end = UdpEndpoint(self.sock, Receiver({VEHICLE: KEY}, StreamStore(store_path), **kw))
        self.tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def throw(self, packets) -> list:
        """Send each datagram and read it back before the next (no buffer overflow)."""
        got = []
        for p in packets:
            seen = self.end.datagrams
            self.tx.sendto(p, self.addr)
            while self.end.datagrams == seen:
                select.select([self.sock], [], [], 1.0)
                got += self.end.poll()
        return got

    def close(self):
        self.end.close()
        self.tx.close()

    @property
    def counts(self):
        return self.end.receiver.counts


def _others_zero(counts, reason):
    return {r: counts[r] for r in REASONS if r != reason and counts[r]}


def test_valid_traffic_is_mavlink2_signed_and_accepted():
    rig = Rig()
    packets = _valid(50)
    assert all(p[0] == 0xFD and p[2] & 0x01 for p in packets)
    got = rig.throw(packets)
    assert [m.time_boot_ms for m in got] == list(range(50))
    assert rig.counts["accepted"] == 50 and rig.end.receiver.refused() == 0
    rig.close()


@pytest.mark.parametrize("attack", ["forged", "replayed", "stale", "unsigned", "garbled"])
def test_thousand_attack_packets_zero_accepted(attack):
    rig = Rig()
    if attack == "forged":
        packets, reason = [_pack(_raw_mav(WRONG), i) for i in range(N)], "bad_signature"
    elif attack == "replayed":
        valid = _valid(N)
        assert len(rig.throw(valid)) == N
        rig.counts["accepted"] = 0
        packets, reason = valid, "old_timestamp"
    elif attack == "stale":
        old = signing_time() - 60 * 100_000  # one minute old on a stream never seen
        mav = _raw_mav(KEY, old)
        packets, reason = [_pack(mav, i) for i in range(N)], "old_timestamp"
    elif attack == "unsigned":
        mav = _raw_mav(None)
        packets = [_pack(mav, i, v1=bool(i % 2)) for i in range(N)]  # MAVLink 2 and 1 frames
        reason = "unsigned"
    else:
        packets = []
        for i, p in enumerate(_valid(N)):
            b = bytearray(p)
            b[10 + i % 20] ^= 1 << (i % 8)  # one flipped bit in the payload
            packets.append(bytes(b))
        reason = "bad_crc"
    got = rig.throw(packets)
    assert got == [] and rig.counts["accepted"] == 0
    assert rig.counts[reason] == N
    assert not _others_zero(rig.counts, reason)
    rig.close()


def test_replay_after_restart_refused(tmp_path):
    store = tmp_path / "streams.json"
    valid = _valid(N)
    rig = Rig(store)
    assert len(rig.throw(valid)) == N
    rig.close()  # persists the streams
    rig = Rig(store, window_s=60.0)  # even with pymavlink's lenient minute
    assert rig.throw(valid) == []
    assert rig.counts["old_timestamp"] == N
    rig.close()
    # Negative control: without the store, a restarted receiver with pymavlink's 60 s window
    # takes the whole replay (trap 1).
    rig = Rig(None, window_s=60.0)
    assert len(rig.throw(valid)) == N
    rig.close()


def test_replay_after_an_abrupt_restart_refused(tmp_path):
    """A receiver killed (no persist at exit) and rebuilt from its store within the signing
    window: every frame it accepted before is refused, those accepted just after a write of the
    store included (the old store, written every 0.5 s and at a clean close, let such a tail
    through: the audit replayed 40 frames, all accepted); the live sender is accepted again
    once past the reservation."""
    store = tmp_path / "streams.json"
    rig = Rig(store)
    sender = Sender(KEY, VEHICLE, 1)
    first = [sender.pack(_message(sender.mav, i)) for i in range(100)]
    assert len(rig.throw(first)) == 100
    time.sleep(0.6)  # past persist_every_s: the next frame wrote the store in the old code
    tail = [sender.pack(_message(sender.mav, i)) for i in range(50)]
    assert len(rig.throw(tail)) == 50
    rig.sock.close()  # killed: no persist at exit
    rig.tx.close()
    rig = Rig(store)
    assert rig.throw(first + tail) == []
    assert rig.counts["old_timestamp"] == 150
    time.sleep(0.6)  # one reservation (persist_every_s) later the link works again
    assert len(rig.throw([sender.pack(_message(sender.mav, i)) for i in range(5)])) == 5
    rig.close()


def test_unreadable_stream_store_is_one_line_naming_the_file(tmp_path):
    path = tmp_path / "s.streams.json"
    for text, what in [
        ('{"1:255:190": null}', "has time stamp None"),
        ('{"1:255": 5}', "is not LINK:SYSTEM:COMPONENT"),
        ("[1, 2]", "expected an object of streams"),
        ("{", "Expecting"),
    ]:
        path.write_text(text)
        with pytest.raises(ParameterError, match="stream store .*s.streams.json is unreadable") as e:
            StreamStore(path)
        assert what in str(e.value) and "\n" not in str(e.value)


def test_forged_future_packet_does_not_lock_out_valid_traffic():
    hour = 3600 * 100_000
    forged = _pack(_raw_mav(WRONG, signing_time() + hour), 0)
    valid = _valid(100)
    rig = Rig()
    got = rig.throw([forged] + valid)
    assert len(got) == 100 and rig.counts["bad_signature"] == 1
    rig.close()
    # Negative control: pymavlink's own receiver stores the forged time stamp and then refuses
    # every valid packet (trap 2).
    mav = mavlink2.MAVLink(None)
    mav.signing.secret_key = KEY.secret
    accepted = 0
    for p in [forged] + valid:
        try:
            mav.decode(bytearray(p))
            accepted += 1
        except mavlink2.MAVError:
            pass
    assert accepted == 0


def test_unsigned_policy_never_accepts_failed_signatures():
    heartbeat = mavlink2.MAVLINK_MSG_ID_HEARTBEAT
    rig = Rig(allow_unsigned=lambda msgid: msgid == heartbeat)
    plain = _raw_mav(None)
    forged = _raw_mav(WRONG)
    hb = plain.heartbeat_encode(6, 8, 0, 0, 4)
    got = rig.throw([hb.pack(plain), forged.heartbeat_encode(6, 8, 0, 0, 4).pack(forged)])
    assert len(got) == 1 and not got[0]._signed and rig.counts["bad_signature"] == 1
    rig.close()
    # Negative control: pymavlink asks the same callback about the forged packet and takes it.
    mav = mavlink2.MAVLink(None)
    mav.signing.secret_key = KEY.secret
    mav.signing.allow_unsigned_callback = lambda m, msgid: msgid == heartbeat
    msg = mav.decode(bytearray(forged.heartbeat_encode(6, 8, 0, 0, 4).pack(forged)))
    assert msg.get_type() == "HEARTBEAT"


def test_unknown_id_truncated_and_malformed_counted_and_next_good_kept():
    sender = Sender(KEY, VEHICLE, 1)
    good = [sender.pack(_message(sender.mav, i)) for i in range(3)]
    unknown = bytearray(good[0])
    unknown[7:10] = (0xABCDE).to_bytes(3, "little")
    rig = Rig()
    got = rig.throw([good[0][:-7], good[1], bytes(unknown), b"\x00garbage", b"", good[0][:5], good[2]])
    assert [m.time_boot_ms for m in got] == [1, 2]
    c = rig.counts
    assert (c["truncated"], c["unknown_id"], c["malformed"]) == (3, 1, 1)
    rig.close()
    # Negative control: pymavlink's byte-stream parser loses the good packet after a truncated one.
    mav = mavlink2.MAVLink(None)
    out = []
    for p in (good[0][:-7], good[1]):
        try:
            out += mav.parse_buffer(p) or []
        except mavlink2.MAVError:
            pass
    assert not any(getattr(m, "time_boot_ms", None) == 1 for m in out)


def test_port_in_use_is_one_line():
    sock = bind_udp(0)
    port = sock.getsockname()[1]
    with pytest.raises(ParameterError, match=f"UDP port {port} on 127.0.0.1 is in use"):
        bind_udp(port)
    sock.close()


def test_keys_owner_only_and_refusals(tmp_path):
    d = tmp_path / "keys"
    paths = make_keys(d, [1, 2])
    assert sorted(p.name for p in paths) == ["locate.key", "vehicle-1.key", "vehicle-2.key"]
    assert stat.S_IMODE(d.stat().st_mode) == 0o700
    assert all(stat.S_IMODE(p.stat().st_mode) == 0o600 for p in paths)
    assert read_key(d, "vehicle-1") != read_key(d, "vehicle-2")
    assert len(read_key(d, "locate")) == 32
    with pytest.raises(ParameterError, match="exists"):
        make_keys(d, [1])
    with pytest.raises(ParameterError, match="vehicle-3.key is missing"):
        read_key(d, "vehicle-3")
    os.chmod(d / "vehicle-1.key", 0o644)
    with pytest.raises(ParameterError, match="mode 0644, readable or writable by others"):
        read_key(d, "vehicle-1")
    (d / "vehicle-2.key").write_text("abc\n")
    with pytest.raises(ParameterError, match="64 hex digits"):
        read_key(d, "vehicle-2")


def test_keys_refuse_an_open_directory_and_write_nothing_when_one_key_exists(tmp_path):
    """An existing directory open to others is refused, not chmodded (``fleetform keys /tmp``
    made /tmp 0700); with one target present nothing is written (vehicle-1.key used to be
    written before vehicle-2.key failed)."""
    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, 0o1777)
    with pytest.raises(ParameterError, match=r"directory .*shared has mode 1777, open to others"):
        make_keys(shared, [1, 2])
    assert stat.S_IMODE(shared.stat().st_mode) == 0o1777 and list(shared.iterdir()) == []
    d = tmp_path / "keys"
    make_keys(d, [2])
    before = (d / "vehicle-2.key").read_text()
    (d / "locate.key").unlink()
    with pytest.raises(
        ParameterError, match=r"vehicle-2.key exists \(pass --force to replace; nothing written\)$"
    ):
        make_keys(d, [1, 2])
    assert sorted(p.name for p in d.iterdir()) == ["vehicle-2.key"]
    assert (d / "vehicle-2.key").read_text() == before
