"""The serial link of the simulated GRBL: bytes from the host arrive at baud/10 per second;
lines from the controller wait for the host to read them (after ``latency_ms``, when the
link is slow). Unplugging it makes every further read and write fail."""

from __future__ import annotations

import threading
import time
from collections import deque

__all__ = ["Wire"]


class Wire:
    """Both directions of one link, under the simulator's lock."""

    def __init__(self, baud: int, latency_ms: float, lock: threading.RLock):
        self.baud = baud
        self.latency = latency_ms / 1000.0
        self._lock = lock
        self._cond = threading.Condition(lock)
        self._byte_s = 10.0 / baud  # a start bit, 8 data bits, a stop bit
        # what the host wrote, on its way: (when its first byte started, the bytes, how many arrived)
        self._inbound: deque[tuple[float, bytes, int]] = deque()
        self._free_at = 0.0
        self._out = bytearray()
        self._late: deque[tuple[float, bytes]] = deque()
        self.connected = True
        self.woken = threading.Event()  # set when the host writes: the controller wakes for it
        self.log = bytearray()  # every byte the host sent, for tests of what reached the wire

    # host → controller
    def send(self, data: bytes) -> None:
        with self._lock:
            if not self.connected:
                raise ConnectionError("simulated controller disconnected")
            self.log += data
            t = max(time.monotonic(), self._free_at)
            if data:
                self._inbound.append((t, bytes(data), 0))
            self._free_at = t + len(data) * self._byte_s
            self.woken.set()

    def next_arrival(self) -> float | None:
        """When the next byte on its way reaches the controller, or None."""
        if not self._inbound:
            return None
        t0, _, done = self._inbound[0]
        return t0 + (done + 1) * self._byte_s

    def arrived(self, now: float) -> bytes:
        """The bytes that have reached the controller by ``now`` (byte k of a write, k + 1
        byte times after it began)."""
        out = bytearray()
        while self._inbound:
            t0, data, done = self._inbound[0]
            k = min(len(data), int((now - t0) / self._byte_s + 1e-9))
            if k <= done:
                break
            out += data[done:k]
            if k < len(data):
                self._inbound[0] = (t0, data, k)
                break
            self._inbound.popleft()
        return bytes(out)

    # controller → host
    def emit(self, text: str) -> None:
        data = (text + "\r\n").encode("ascii")
        with self._cond:
            if self.latency:  # the link delivers it later; the controller goes on meanwhile
                self._late.append((time.monotonic() + self.latency, data))
            else:
                self._out += data
            self._cond.notify_all()

    def _release(self) -> None:
        now = time.monotonic()
        while self._late and self._late[0][0] <= now:
            self._out += self._late.popleft()[1]

    def read(self, size: int = 1, timeout: float | None = 0.0) -> bytes:
        with self._cond:
            end = None if timeout is None else time.monotonic() + timeout
            self._release()
            while not self._out and self.connected:
                remaining = None if end is None else end - time.monotonic()
                if remaining is not None and remaining <= 0:
                    break
                wait = 0.05 if remaining is None else remaining
                if self._late:
                    wait = min(wait, max(0.0, self._late[0][0] - time.monotonic()))
                self._cond.wait(wait)
                self._release()
            if not self._out and not self.connected:
                raise ConnectionError("simulated controller disconnected")
            data = bytes(self._out[:size])
            del self._out[:size]
            return data

    def in_waiting(self) -> int:
        with self._lock:
            if not self.connected:
                raise ConnectionError("simulated controller disconnected")
            self._release()
            return len(self._out)

    def discard(self) -> None:
        with self._lock:
            self._out.clear()

    def unplug(self) -> None:
        with self._cond:
            self.connected = False
            self._cond.notify_all()
