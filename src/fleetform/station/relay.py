"""A UDP impairment relay per link: loss, delay with jitter, reordering, duplication and blackout
windows, seeded, in user space (no root, no kernel queueing discipline).

Each :class:`Relay` listens on one loopback port and forwards every datagram to one target after
:class:`Impairment` decided its fate; :class:`RelayHub` runs any number of them in one thread
(one ``select`` loop and one heap of due datagrams). Flight time ``t`` (for blackout windows) is
``time.monotonic() - t0`` with the ``t0`` the hub is given.
"""

from __future__ import annotations

import heapq
import select
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from .network import LinkImpairment
from .protocol import bind_udp

__all__ = ["Impairment", "LinkStats", "Relay", "RelayHub"]


@dataclass
class LinkStats:
    """Datagram counts of one relay; ``delay_sum`` adds the delays given to forwarded copies."""

    received: int = 0
    forwarded: int = 0
    lost: int = 0
    blackout: int = 0
    reordered: int = 0
    duplicated: int = 0
    delay_sum: float = 0.0

    def as_dict(self) -> dict:
        return dict(self.__dict__)


class Impairment:
    """The fate of each datagram of one link: :meth:`deliveries` returns the delays (s) of the copies
    to deliver, empty when it is dropped. Five random numbers are drawn per datagram whatever
    happens, so a seed gives the same fates for the same datagram sequence."""

    def __init__(self, config: LinkImpairment, rng: np.random.Generator):
        self.config = config
        self.rng = rng
        self.stats = LinkStats()

    def deliveries(self, t: float) -> list[float]:
        c, s = self.config, self.stats
        u = self.rng.random(4)
        z = self.rng.standard_normal()
        s.received += 1
        if any(on <= t < off for on, off in c.blackouts):
            s.blackout += 1
            return []
        if u[0] < c.loss:
            s.lost += 1
            return []
        d = max(0.0, c.delay + c.jitter * z)
        if u[1] < c.reorder:
            d += c.reorder_delay
            s.reordered += 1
        out = [d]
        if u[2] < c.duplicate:
            out.append(d + 1e-4 * u[3])
            s.duplicated += 1
        s.forwarded += len(out)
        s.delay_sum += sum(out)
        return out


@dataclass
class Relay:
    """One direction of one link: datagrams arriving on ``listen_port`` go to ``target``."""

    name: str
    listen_port: int
    target: tuple[str, int]
    impairment: Impairment
    sock: object = field(default=None, repr=False)


class RelayHub:
    """Runs relays in a background thread; :meth:`start` binds every port first (a port in use is
    one ParameterError line before anything runs) and :meth:`stop` joins the thread."""

    def __init__(self, relays: list[Relay], t0: float | None = None):
        self.relays = relays
        self.t0 = time.monotonic() if t0 is None else t0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> RelayHub:
        try:
            for r in self.relays:
                r.sock = bind_udp(r.listen_port)
        except BaseException:
            self.close()
            raise
        self._thread = threading.Thread(target=self._loop, name="fleetform-relays", daemon=True)
        self._thread.start()
        return self

    def _loop(self) -> None:
        by_sock = {r.sock: r for r in self.relays}
        due: list = []
        seq = 0
        while not self._stop.is_set():
            now = time.monotonic()
            while due and due[0][0] <= now:
                _, _, r, data = heapq.heappop(due)
                try:
                    r.sock.sendto(data, r.target)
                except OSError:
                    pass  # absent peer or full buffer: a lost datagram
            timeout = 0.05 if not due else max(0.0, min(0.05, due[0][0] - now))
            ready, _, _ = select.select(list(by_sock), [], [], timeout)
            now = time.monotonic()
            for sock in ready:
                r = by_sock[sock]
                while True:
                    try:
                        data = sock.recv(65536)
                    except (BlockingIOError, InterruptedError):
                        break
                    except OSError:
                        break
                    for d in r.impairment.deliveries(now - self.t0):
                        seq += 1
                        heapq.heappush(due, (now + d, seq, r, data))

    def stats(self) -> dict[str, dict]:
        return {r.name: r.impairment.stats.as_dict() for r in self.relays}

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for r in self.relays:
            if r.sock is not None:
                r.sock.close()
                r.sock = None
