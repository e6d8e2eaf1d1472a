"""Signed MAVLink 2 over UDP: packing with pymavlink, and a receiver that checks every frame itself.

pymavlink (common dialect, ``pymavlink.dialects.v20.common``) packs and signs outgoing messages
and unpacks payloads, but its receive-side signing has traps (its ``MAVLink.decode`` and
``check_signature``, read in pymavlink 2.4):

1. a stream it has not seen is accepted up to 60 s in the past, so a restarted receiver takes a
   replay of the last minute; here a time stamp at or above the last accepted one of every
   stream ``(link id, system, component)`` is persisted before the frame is accepted
   (:class:`StreamStore`, written ahead: a SIGKILL loses nothing) and a restarted receiver
   starts each stored stream from ``max(stored, clock at start − window)``, an unknown stream from
   ``clock − window``;
2. it stores a stream's time stamp *before* checking the signature, so one forged packet dated an
   hour ahead locks the stream out for an hour; here the time stamp is stored only after the
   signature verified;
3. its ``allow_unsigned_callback`` is also asked about packets whose signature *failed*; here the
   optional unsigned policy sees only frames without a signature, never failed ones;
4. the wire version is chosen when the dialect module is imported (``mavutil`` switches with the
   ``MAVLINK20`` environment variable, and a link switched to 2 later can lose its signing state);
   here the v20 module is imported directly and every frame is packed as MAVLink 2;
5. frames with an unknown message id skip the CRC and the signature check, and MAVLink 1 frames
   carry no signature; here both are dropped (``unknown_id``, ``unsigned``);
6. its parser is a byte stream: a truncated datagram leaves its bytes in the buffer and eats the
   start of the next one; here each datagram is parsed on its own, so a truncated one never
   costs the next good one.

Each refused frame is counted under one reason of :data:`REASONS`. Signing time stamps are
10 µs ticks since 2015-01-01 00:00 UTC (the MAVLink signing specification), from the wall clock.
"""

from __future__ import annotations

import errno
import hashlib
import hmac
import json
import os
import select
import socket
import struct
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink2
from pymavlink.generator.mavcrc import x25crc

from .._atomic import write_text
from ..errors import ParameterError

__all__ = [
    "REASONS",
    "LinkKey",
    "Receiver",
    "Sender",
    "StreamStore",
    "UdpEndpoint",
    "bind_udp",
    "signing_time",
]

if mavlink2.WIRE_PROTOCOL_VERSION != "2.0":  # pragma: no cover - a broken install
    raise ImportError("pymavlink's v20 dialect is not MAVLink 2")

#: Refusal reasons, each counted on its own.
REASONS = (
    "unsigned",
    "bad_signature",
    "old_timestamp",
    "bad_crc",
    "unknown_id",
    "truncated",
    "malformed",
)

_EPOCH_2015 = 1420070400.0
_MAGIC_V1 = mavlink2.PROTOCOL_MARKER_V1
_MAGIC_V2 = mavlink2.PROTOCOL_MARKER_V2
_HEADER = mavlink2.HEADER_LEN_V2
_SIG_LEN = mavlink2.MAVLINK_SIGNATURE_BLOCK_LEN
_SIGNED = mavlink2.MAVLINK_IFLAG_SIGNED


def signing_time(wall: float | None = None) -> int:
    """The MAVLink signing time stamp of ``wall`` (default now): 10 µs ticks since 2015-01-01 UTC."""
    return int(((time.time() if wall is None else wall) - _EPOCH_2015) * 1e5)


@dataclass(frozen=True)
class LinkKey:
    """The secret and the signing link id of one link (see :mod:`fleetform.station.keys`)."""

    secret: bytes = field(repr=False)
    link_id: int


class Sender:
    """Packs and signs messages of one link as MAVLink 2 (never MAVLink 1).

    ``system``/``component`` are this process's ids. The signing time stamp is the larger of the
    clock and the last one used plus one tick, so it increases strictly across messages and
    restarts (the wall clock moves on)."""

    def __init__(self, key: LinkKey, system: int, component: int):
        self._mav = mavlink2.MAVLink(None, srcSystem=system, srcComponent=component)
        self._mav.signing.secret_key = key.secret
        self._mav.signing.link_id = key.link_id
        self._mav.signing.sign_outgoing = True
        self._mav.signing.timestamp = signing_time()
        self.sent = 0

    @property
    def mav(self) -> mavlink2.MAVLink:
        """The pymavlink object, for its ``*_encode`` message constructors."""
        return self._mav

    def pack(self, msg) -> bytes:
        """One signed MAVLink 2 frame of ``msg`` (a pymavlink message object)."""
        sig = self._mav.signing
        sig.timestamp = max(sig.timestamp, signing_time())
        buf = msg.pack(self._mav, force_mavlink1=False)
        self._mav.seq = (self._mav.seq + 1) % 256
        self.sent += 1
        return buf


class StreamStore:
    """Per stream ``(link id, system, component)`` a signing time stamp at or above every one the
    receiver accepted, kept in a JSON file so that a restarted receiver refuses what it accepted
    before (trap 1). While the receiver runs the file holds reservations written *before* the
    frames they cover are accepted (:class:`Receiver`), so it holds after a SIGKILL too; a clean
    close writes the last accepted time stamps themselves.

    ``path=None`` keeps nothing across restarts (tests use it as the negative control)."""

    def __init__(self, path: str | os.PathLike | None):
        self.path = None if path is None else Path(path)
        self.stored: dict[tuple[int, int, int], int] = {}
        if self.path is not None and self.path.exists():
            self.stored = self._read(self.path)

    @staticmethod
    def _read(path: Path) -> dict[tuple[int, int, int], int]:
        def bad(what) -> ParameterError:
            return ParameterError(
                f"network: stream store {path} is unreadable ({what}); delete it to start afresh"
            )

        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (ValueError, OSError) as exc:
            raise bad(exc) from None
        if not isinstance(data, dict):
            raise bad(f"expected an object of streams, got {type(data).__name__}")
        out = {}
        for k, v in data.items():
            parts = k.split(":")
            if len(parts) != 3 or not all(x.isdigit() for x in parts):
                raise bad(f"stream {k!r} is not LINK:SYSTEM:COMPONENT")
            if type(v) is not int or v < 0:
                raise bad(f"stream {k!r} has time stamp {v!r}, not an integer ≥ 0")
            out[tuple(int(x) for x in parts)] = v
        return out

    def save(self, stamps: Mapping[tuple[int, int, int], int]) -> None:
        """Write ``stamps`` (every stream, replacing what was stored) atomically."""
        self.stored = dict(stamps)
        if self.path is None:
            return
        text = json.dumps({":".join(map(str, k)): v for k, v in sorted(self.stored.items())})
        write_text(self.path, text + "\n")


class Receiver:
    """Checks signed MAVLink 2 datagrams and returns the accepted messages.

    ``keys`` maps a source system id to its link key: a frame from system ``s`` must be signed with
    ``keys[s]`` and carry its link id. ``window_s`` is the clock skew allowed on a stream's first
    frame. ``allow_unsigned(msgid) -> bool``, if given, may accept frames that carry no signature
    at all (never frames whose signature failed, trap 3); the default accepts none.
    ``counts`` holds ``accepted`` and one counter per reason of :data:`REASONS`.
    ``persist_every_s``: the reservation written ahead of each stream (s of signing time; see
    ``__init__``): after an abrupt stop, a stream's valid traffic is refused for at most that
    long after the restart.
    """

    def __init__(
        self,
        keys: Mapping[int, LinkKey],
        store: StreamStore | None = None,
        *,
        window_s: float = 2.0,
        allow_unsigned: Callable[[int], bool] | None = None,
        persist_every_s: float = 0.5,
    ):
        self._keys = dict(keys)
        self._store = store if store is not None else StreamStore(None)
        self._window = int(window_s * 1e5)
        self._allow_unsigned = allow_unsigned
        start = signing_time() - self._window
        # Trap 1: a stored stream starts from max(stored, clock at start − window).
        self._last: dict[tuple[int, int, int], int] = {
            k: max(v, start) for k, v in self._store.stored.items()
        }
        # Write-ahead: the store holds a reservation per stream at or above every accepted time
        # stamp; a frame past its stream's reservation is accepted only after a new one (its
        # time stamp + persist_every_s) is written, every stream near its own renewed in the same
        # write (about one write per persist_every_s / 2 in steady traffic). A receiver killed at
        # any point thus leaves a store that refuses every frame it accepted.
        self._lease = max(1, int(persist_every_s * 1e5))
        self._reserved: dict[tuple[int, int, int], int] = dict(self._store.stored)
        self._decoder = mavlink2.MAVLink(None)  # no secret: decodes payloads only
        self.counts = {"accepted": 0, **{r: 0 for r in REASONS}}

    def refused(self) -> int:
        """Frames refused so far, all reasons together."""
        return sum(self.counts[r] for r in REASONS)

    def _refuse(self, reason: str) -> None:
        self.counts[reason] += 1

    def accept(self, datagram: bytes) -> list:
        """The messages of one datagram that pass every check (trap 6: the datagram is parsed on
        its own; a framing error drops the rest of it, never bytes of the next datagram)."""
        out = []
        d = memoryview(datagram)
        i, n = 0, len(d)
        if n == 0:
            self._refuse("truncated")
        while i < n:
            magic = d[i]
            if magic == _MAGIC_V1:
                self._refuse("unsigned")  # trap 5: MAVLink 1 frames carry no signature
                break
            if magic != _MAGIC_V2:
                self._refuse("malformed")
                break
            if n - i < _HEADER + 2:
                self._refuse("truncated")
                break
            plen, flags = d[i + 1], d[i + 2]
            if flags & ~_SIGNED:
                self._refuse("malformed")
                break
            flen = _HEADER + plen + 2 + (_SIG_LEN if flags & _SIGNED else 0)
            if n - i < flen:
                self._refuse("truncated")
                break
            frame = bytes(d[i : i + flen])
            i += flen
            msg, framing_ok = self._frame(frame, plen, flags)
            if msg is not None:
                out.append(msg)
            if not framing_ok:
                break
        return out

    def _frame(self, frame: bytes, plen: int, flags: int):
        """Check one complete frame; returns (message or None, whether the framing can be trusted)."""
        system, component = frame[5], frame[6]
        msgid = frame[7] | (frame[8] << 8) | (frame[9] << 16)
        msgtype = mavlink2.mavlink_map.get(msgid)
        if msgtype is None:
            self._refuse("unknown_id")  # trap 5: no CRC extra, so nothing can be checked
            return None, True
        crc = x25crc(frame[1 : _HEADER + plen])
        crc.accumulate(struct.pack("B", msgtype.crc_extra))
        if struct.unpack_from("<H", frame, _HEADER + plen)[0] != crc.crc:
            self._refuse("bad_crc")
            return None, False
        if not flags & _SIGNED:
            if self._allow_unsigned is not None and self._allow_unsigned(msgid):
                return self._decode(frame)
            self._refuse("unsigned")
            return None, True
        key = self._keys.get(system)
        link_id = frame[-13]
        if key is None or link_id != key.link_id:
            self._refuse("bad_signature")
            return None, True
        digest = hashlib.sha256(key.secret + frame[:-6]).digest()[:6]
        if not hmac.compare_digest(digest, frame[-6:]):
            self._refuse("bad_signature")  # trap 2: the stream's time stamp is left alone
            return None, True
        stamp = int.from_bytes(frame[-12:-6], "little")
        stream = (link_id, system, component)
        floor = self._last.get(stream)
        if floor is None:
            floor = signing_time() - self._window
        if stamp <= floor:
            self._refuse("old_timestamp")
            return None, True
        if stamp > self._reserved.get(stream, -1):
            self._reserve(stream, stamp)
        self._last[stream] = stamp
        return self._decode(frame)

    def _reserve(self, stream: tuple[int, int, int], stamp: int) -> None:
        """Write the reservations before ``stamp`` of ``stream`` is accepted (see ``__init__``)."""
        lease = self._lease
        self._reserved[stream] = stamp + lease
        for s, last in self._last.items():
            if s != stream and self._reserved.get(s, -1) - last < lease // 2:
                self._reserved[s] = last + lease
        self._store.save(self._reserved)

    def _decode(self, frame: bytes):
        try:
            msg = self._decoder.decode(bytearray(frame))
        except mavlink2.MAVError:
            self._refuse("malformed")
            return None, True
        self.counts["accepted"] += 1
        return msg, True

    def persist(self) -> None:
        """At a clean close: write the streams' last accepted time stamps themselves (below their
        reservations), so that a receiver restarted after a clean stop refuses nothing new."""
        self._reserved = dict(self._last)
        self._store.save(self._reserved)


def bind_udp(port: int, host: str = "127.0.0.1") -> socket.socket:
    """A non-blocking UDP socket bound to ``host:port`` (loopback by default); a port in use is
    one :class:`ParameterError` line."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)  # bursts of a fleet's reports
    try:
        sock.bind((host, int(port)))
    except OSError as exc:
        sock.close()
        if exc.errno == errno.EADDRINUSE:
            raise ParameterError(f"network: UDP port {port} on {host} is in use") from None
        raise ParameterError(f"network: cannot bind UDP {host}:{port} ({exc.strerror})") from None
    sock.setblocking(False)
    return sock


class UdpEndpoint:
    """One process's socket: sends signed frames to peers and returns the accepted messages."""

    def __init__(self, sock: socket.socket, receiver: Receiver):
        self.sock = sock
        self.receiver = receiver
        self.datagrams = 0

    def send(self, sender: Sender, msg, addr) -> None:
        try:
            self.sock.sendto(sender.pack(msg), addr)
        except (BlockingIOError, ConnectionRefusedError):
            pass  # UDP: a full buffer or an absent peer is a lost packet

    def poll(self, timeout: float = 0.0) -> list:
        """Every accepted message waiting (waits up to ``timeout`` s for the first datagram)."""
        out = []
        if timeout > 0:
            ready, _, _ = select.select([self.sock], [], [], timeout)
            if not ready:
                return out
        while True:
            try:
                data = self.sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                return out
            except ConnectionRefusedError:
                continue
            self.datagrams += 1
            out += self.receiver.accept(data)

    def close(self) -> None:
        self.receiver.persist()
        self.sock.close()
