"""A loopback UDP proxy that drops, duplicates and reorders datagrams (for tests and bench/).

``LossyUdpProxy(target_port)`` listens on 127.0.0.1 (an ephemeral port, :attr:`port`); the
first sender becomes the client, and datagrams flow client -> 127.0.0.1:target_port and back.
Each datagram, independently in each direction and from a seeded ``random.Random``, is

- dropped with probability ``drop``;
- otherwise held back with probability ``reorder`` and released after the next datagram in
  the same direction (or after ``hold_s``), so the two arrive swapped;
- and sent twice with probability ``duplicate``.

With ``blackout_after`` = N, every datagram after the first N client -> vehicle ones is dropped
(the link dies mid-transfer).

Bounded: impairments stop after ``max_impaired`` impaired datagrams, and the proxy thread exits
after ``lifetime_s`` seconds even if nobody calls :meth:`close`. Only 127.0.0.1 is used.
"""

from __future__ import annotations

import random
import select
import socket
import threading
import time
from dataclasses import dataclass
from planner.errors import InputError

__all__ = ["LossyUdpProxy", "ProxyStats"]

_STOP_POLL_S = 0.05
"""Longest wait in select() [s]: how soon the thread notices :meth:`LossyUdpProxy.close`."""


@dataclass
class ProxyStats:
    """Datagrams seen and what was done to them (both directions together)."""

    forwarded: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0


class LossyUdpProxy:
    """See the module docstring. Use as a context manager or call :meth:`close`."""

    def __init__(self, target_port: int, *, drop: float = 0.0, duplicate: float = 0.0, reorder: float = 0.0,
                 seed: int = 0, hold_s: float = 0.02, max_impaired: int = 100_000, lifetime_s: float = 120.0,
                 blackout_after: int | None = None):
        for name, p in (("drop", drop), ("duplicate", duplicate), ("reorder", reorder)):
            if not 0.0 <= p < 1.0:
                raise InputError(f"LossyUdpProxy: {name} = {p}, expected a probability in [0, 1)")
        self.target = ("127.0.0.1", int(target_port))
        self.drop, self.duplicate, self.reorder = drop, duplicate, reorder
        self.hold_s, self.max_impaired, self.lifetime_s = hold_s, max_impaired, lifetime_s
        self.rng = random.Random(seed)
        self.blackout_after = blackout_after
        self._up_seen = 0
        self.stats = ProxyStats()
        self.client_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.client_sock.bind(("127.0.0.1", 0))
        self.vehicle_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.vehicle_sock.bind(("127.0.0.1", 0))
        self.client_addr: tuple[str, int] | None = None
        self._held: dict[str, tuple[bytes, float] | None] = {"up": None, "down": None}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="lossy-udp-proxy", daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        """The port clients send to (``udpout:127.0.0.1:PORT``)."""
        return self.client_sock.getsockname()[1]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self.client_sock.close()
        self.vehicle_sock.close()

    def __enter__(self) -> "LossyUdpProxy":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _impaired(self) -> int:
        s = self.stats
        return s.dropped + s.duplicated + s.reordered

    def _out(self, direction: str, data: bytes) -> None:
        if direction == "up":
            self.vehicle_sock.sendto(data, self.target)
        elif self.client_addr is not None:
            self.client_sock.sendto(data, self.client_addr)

    def _forward(self, direction: str, data: bytes, now: float) -> None:
        if direction == "up":
            self._up_seen += 1
        if self.blackout_after is not None and self._up_seen > self.blackout_after:
            self.stats.dropped += 1
            return
        held = self._held[direction]
        budget = self._impaired() < self.max_impaired
        r = self.rng.random()
        if budget and r < self.drop:
            self.stats.dropped += 1
        elif budget and held is None and r < self.drop + self.reorder:
            self._held[direction] = (data, now + self.hold_s)
            self.stats.reordered += 1
            return
        else:
            self._out(direction, data)
            self.stats.forwarded += 1
            if budget and self.rng.random() < self.duplicate:
                self._out(direction, data)
                self.stats.duplicated += 1
        if held is not None:              # release the held datagram after this one
            self._held[direction] = None
            self._out(direction, held[0])
            self.stats.forwarded += 1

    def _run(self) -> None:
        end = time.monotonic() + self.lifetime_s
        socks = [self.client_sock, self.vehicle_sock]
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= end:
                break
            for direction, held in list(self._held.items()):
                if held is not None and now >= held[1]:
                    self._held[direction] = None
                    self._out(direction, held[0])
                    self.stats.forwarded += 1
            # wait for a datagram, the next held one's release, the end of life or the stop poll
            wake = min([end, now + _STOP_POLL_S] + [h[1] for h in self._held.values() if h is not None])
            try:
                ready, _, _ = select.select(socks, [], [], max(0.0, wake - now))
            except (OSError, ValueError):
                break
            for sock in ready:
                try:
                    data, addr = sock.recvfrom(65535)
                except OSError:
                    continue
                if sock is self.client_sock:
                    if self.client_addr is None:
                        self.client_addr = addr
                    if addr == self.client_addr:
                        self._forward("up", data, time.monotonic())
                else:
                    self._forward("down", data, time.monotonic())
