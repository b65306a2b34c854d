"""UDP on 127.0.0.1 with link faults, applied to datagrams so they hit any client alike.

`FaultyQueue` is the pure part: datagrams in with a timestamp, datagrams out when due, after
seeded loss, duplication, latency with jitter, and reordering (a reordered datagram is held
back long enough for later ones to overtake it). `UdpPort` binds one socket and runs a queue
in each direction; it replies to the address that last sent to it, as ArduPilot SITL and
MAVProxy's `udpin` do, so a ground station connects with `udpout:127.0.0.1:PORT`.
A link drop (`drop(seconds)`) discards everything both ways until it ends.
"""

from __future__ import annotations

import heapq
import random
import socket
from dataclasses import dataclass

from convoy_mav.errors import ConvoyMavError


@dataclass(frozen=True, kw_only=True)
class LinkFaults:
    """Probabilities per datagram and per direction; times in wall seconds."""

    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    latency_s: float = 0.0
    jitter_s: float = 0.0
    reorder_hold_s: float = 0.05      # extra delay of a reordered datagram

    def __post_init__(self):
        for name in ("loss", "duplicate", "reorder"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ConvoyMavError(f"{name}: {v} is not a probability; expected 0..1")
        for name in ("latency_s", "jitter_s", "reorder_hold_s"):
            v = getattr(self, name)
            if not 0.0 <= v < 60.0:
                raise ConvoyMavError(f"{name}: {v} s; expected 0 <= value < 60")

    @property
    def clean(self) -> bool:
        return not (self.loss or self.duplicate or self.reorder or self.latency_s or self.jitter_s)


class FaultyQueue:
    """Datagrams through one direction of a faulty link (pure: time is passed in)."""

    def __init__(self, faults: LinkFaults, rng: random.Random):
        self.faults = faults
        self.rng = rng
        self._heap: list[tuple[float, int, bytes, object]] = []
        self._n = 0
        self.lost = self.duplicated = self.reordered = 0

    def push(self, data: bytes, addr, now_s: float) -> None:
        f = self.faults
        if f.clean:
            self._schedule(now_s, data, addr)
            return
        if f.loss and self.rng.random() < f.loss:
            self.lost += 1
            return
        copies = 1
        if f.duplicate and self.rng.random() < f.duplicate:
            copies = 2
            self.duplicated += 1
        for _ in range(copies):
            delay = f.latency_s + (self.rng.uniform(0.0, f.jitter_s) if f.jitter_s else 0.0)
            if f.reorder and self.rng.random() < f.reorder:
                delay += f.reorder_hold_s
                self.reordered += 1
            self._schedule(now_s + delay, data, addr)

    def _schedule(self, due_s: float, data: bytes, addr) -> None:
        self._n += 1
        heapq.heappush(self._heap, (due_s, self._n, data, addr))

    def pop_due(self, now_s: float) -> list[tuple[bytes, object]]:
        out = []
        heap = self._heap
        while heap and heap[0][0] <= now_s:
            _, _, data, addr = heapq.heappop(heap)
            out.append((data, addr))
        return out

    @property
    def next_due_s(self) -> float | None:
        return self._heap[0][0] if self._heap else None

    def clear(self) -> None:
        self._heap.clear()


class UdpPort:
    """One UDP socket on 127.0.0.1 that a ground station talks to, with faults both ways."""

    def __init__(self, port: int = 0, *, faults: LinkFaults | None = None, seed: int = 0,
                 host: str = "127.0.0.1"):
        self.faults = faults or LinkFaults()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise ConvoyMavError(f"port: cannot bind UDP {host}:{port} ({exc.strerror}); "
                                 "expected a free port") from None
        self.sock.setblocking(False)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.port = self.sock.getsockname()[1]
        self.peer: tuple[str, int] | None = None
        self.inbound = FaultyQueue(self.faults, random.Random(seed * 2 + 1))
        self.outbound = FaultyQueue(self.faults, random.Random(seed * 2 + 2))
        self.down_until_s: float | None = None
        self.received = self.sent = 0

    def fileno(self) -> int:
        return self.sock.fileno()

    def link_up(self, now_s: float) -> bool:
        if self.down_until_s is not None and now_s >= self.down_until_s:
            self.down_until_s = None
        return self.down_until_s is None

    def drop(self, seconds: float, now_s: float) -> None:
        """Lose everything in both directions for `seconds` (then the link comes back)."""
        self.down_until_s = now_s + seconds
        self.inbound.clear()
        self.outbound.clear()

    def read(self, now_s: float) -> list[bytes]:
        """Drain the socket into the inbound queue; return the datagrams due now."""
        up = self.link_up(now_s)
        while True:
            try:
                data, addr = self.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:               # e.g. ICMP port unreachable reported on Linux
                continue
            self.received += 1
            if up:
                self.inbound.push(data, addr, now_s)
        out = []
        for data, addr in self.inbound.pop_due(now_s):
            self.peer = addr              # reply to whoever spoke last (SITL / udpin habit)
            out.append(data)
        return out

    def send(self, datagrams: list[bytes], now_s: float) -> None:
        if not datagrams or self.peer is None or not self.link_up(now_s):
            return
        for d in datagrams:
            self.outbound.push(d, self.peer, now_s)

    def flush(self, now_s: float) -> None:
        for data, addr in self.outbound.pop_due(now_s):
            try:
                self.sock.sendto(data, addr)
                self.sent += 1
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                pass
            except OSError:
                pass

    @property
    def next_due_s(self) -> float | None:
        dues = [d for d in (self.inbound.next_due_s, self.outbound.next_due_s) if d is not None]
        return min(dues) if dues else None

    def close(self) -> None:
        self.sock.close()
