"""A UDP relay between the simulator's MAVSDK and the ground station that loses, delays and cuts.

MAVSDK owns the MAVLink transport, so faults are injected where a real radio link would cause
them: on the datagrams. The simulator's MAVSDK sends to the relay's inner socket; the relay
forwards to the ground station's address (udpout) or to whoever last talked to its listening
socket (udpin), and back. Each datagram is dropped with the plan's probability (seeded dice),
held back by the added latency, or dropped while an outage or a reboot is in progress. What the
simulator sends can be rewritten on its way out (`outgoing`: the heartbeat, see `heartbeat`).
"""

from __future__ import annotations

import heapq
import random
import select
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from urllib.parse import urlsplit

from gcs.sim.faults import FaultPlan
from pipeline.errors import ConfigError

_MAX_DATAGRAM = 65535


@dataclass(frozen=True)
class UdpEndpoint:
    """A MAVSDK UDP URL: udpout sends to (host, port); udpin listens on it."""

    mode: str  # "udpin" or "udpout"
    host: str
    port: int

    @classmethod
    def parse(cls, url: str) -> UdpEndpoint:
        try:
            parts = urlsplit(url)
            port = parts.port
        except ValueError:
            parts, port = urlsplit(""), None
        scheme = {"udp": "udpin"}.get(parts.scheme, parts.scheme)
        if scheme not in ("udpin", "udpout"):
            raise ConfigError(
                "the simulator speaks MAVLink over UDP: expected udpin://HOST:PORT or "
                f"udpout://HOST:PORT, got {url!r}"
            )
        if not port:
            raise ConfigError(f"the URL {url!r} needs a port, e.g. udpout://127.0.0.1:14540")
        return cls(scheme, parts.hostname or "0.0.0.0", port)


@dataclass
class RelayStats:
    forwarded: int = 0
    dropped: int = 0


class FaultyRelay:
    """Forward datagrams both ways in a thread.

    `fault_origin` (monotonic s) is when the fault plan's clock starts (the first arming); until
    it is set only packet loss and latency apply. `silent_until` (monotonic s) mutes the relay,
    as a rebooting autopilot is silent. `outgoing`, when set, rewrites each datagram the simulator
    sends before it is forwarded.
    """

    def __init__(self, outer: UdpEndpoint, faults: FaultPlan) -> None:
        self.faults = faults
        self.stats = RelayStats()
        self.fault_origin: float | None = None
        self._rng = random.Random(faults.seed)
        self._inner = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._inner.bind(("127.0.0.1", 0))
        self._outer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        if outer.mode == "udpin":
            self._outer.bind((outer.host, outer.port))
            self._gcs: tuple[str, int] | None = None
        else:
            loopback = outer.host in ("127.0.0.1", "localhost")
            self._outer.bind(("127.0.0.1" if loopback else "0.0.0.0", 0))
            self._gcs = (socket.gethostbyname(outer.host), outer.port)
        self._sim: tuple[str, int] | None = None
        self._queue: list[tuple[float, int, socket.socket, bytes, tuple[str, int]]] = []
        self._seq = 0
        self._stop = threading.Event()
        self.silent_until = -1.0
        self.outgoing: Callable[[bytes], bytes] | None = None
        self._thread = threading.Thread(target=self._run, name="sim-relay", daemon=True)

    @property
    def inner_url(self) -> str:
        """Where the simulator's MAVSDK should send (a udpout URL)."""
        return f"udpout://127.0.0.1:{self._inner.getsockname()[1]}"

    def start(self) -> None:
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self._inner.close()
        self._outer.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            timeout = 0.05
            if self._queue:
                timeout = max(0.0, min(timeout, self._queue[0][0] - time.monotonic()))
            try:
                ready, _, _ = select.select([self._inner, self._outer], [], [], timeout)
            except (OSError, ValueError):
                return
            for sock in ready:
                self._receive(sock)
            self._flush()

    def _receive(self, sock: socket.socket) -> None:
        try:
            data, addr = sock.recvfrom(_MAX_DATAGRAM)
        except OSError:
            return
        if sock is self._inner:
            self._sim = addr
            if self.outgoing is not None:
                data = self.outgoing(data)
            dest, out = self._gcs, self._outer
        else:
            self._gcs = addr
            dest, out = self._sim, self._inner
        if dest is None or self._lost():
            self.stats.dropped += 1
            return
        if self.faults.latency_s > 0:
            self._seq += 1
            due = time.monotonic() + self.faults.latency_s
            heapq.heappush(self._queue, (due, self._seq, out, data, dest))
        else:
            self._send(out, data, dest)

    def _lost(self) -> bool:
        now = time.monotonic()
        if now < self.silent_until:
            return True
        if self.fault_origin is not None and self.faults.in_outage(now - self.fault_origin):
            return True
        return self.faults.packet_loss > 0 and self._rng.random() < self.faults.packet_loss

    def _flush(self) -> None:
        now = time.monotonic()
        while self._queue and self._queue[0][0] <= now:
            _, _, out, data, dest = heapq.heappop(self._queue)
            self._send(out, data, dest)

    def _send(self, out: socket.socket, data: bytes, dest: tuple[str, int]) -> None:
        try:
            out.sendto(data, dest)
            self.stats.forwarded += 1
        except OSError:
            self.stats.dropped += 1
