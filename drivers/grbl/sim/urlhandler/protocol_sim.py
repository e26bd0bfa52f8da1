"""pyserial URL handler for ``sim://``: a simulated GRBL controller in this process.

``sim://?baud=115200&rx=128&planner=15&time_scale=0.01&error_line=40`` — every
:class:`~drivers.grbl.sim.config.SimConfig` field can be set in the query. The opened port's ``sim``
attribute is the engine (its laser record, counters and state), for tests and for users
trying the tool without a machine.
"""

from __future__ import annotations

import time

from serial.serialutil import PortNotOpenError, SerialBase, SerialException

from drivers.grbl.sim.config import config_from_url
from drivers.grbl.sim.controller import GrblSim

__all__ = ["Serial"]


class Serial(SerialBase):
    """A serial port whose other end is a :class:`~drivers.grbl.sim.controller.GrblSim`."""

    sim: GrblSim | None = None

    def open(self) -> None:
        if self.port is None:
            raise SerialException("port must be set before opening")
        if self.is_open:
            raise SerialException("port already open")
        try:
            cfg = config_from_url(self.port)
        except ValueError as exc:
            raise SerialException(str(exc)) from None
        self.sim = GrblSim(cfg)
        self.is_open = True

    def close(self) -> None:
        if self.is_open and self.sim is not None:
            self.sim.close()
        self.is_open = False

    def from_url(self, url: str) -> str:
        return url

    def _reconfigure_port(self) -> None:
        pass

    @property
    def in_waiting(self) -> int:
        if not self.is_open or self.sim is None:
            raise PortNotOpenError()
        try:
            return self.sim.wire.in_waiting()
        except ConnectionError as exc:
            raise SerialException(str(exc)) from None

    def read(self, size: int = 1) -> bytes:
        if not self.is_open or self.sim is None:
            raise PortNotOpenError()
        out = bytearray()
        deadline = None if self.timeout is None else time.monotonic() + self.timeout
        try:
            while len(out) < size:
                remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
                chunk = self.sim.wire.read(size - len(out), timeout=remaining)
                out += chunk
                if not chunk and (deadline is not None and time.monotonic() >= deadline):
                    break
        except ConnectionError as exc:
            if out:
                return bytes(out)
            raise SerialException(str(exc)) from None
        return bytes(out)

    def write(self, data: bytes) -> int:  # type: ignore[override]  # pyserial takes bytes-like
        if not self.is_open or self.sim is None:
            raise PortNotOpenError()
        try:
            self.sim.wire.send(bytes(data))
        except ConnectionError as exc:
            raise SerialException(str(exc)) from None
        return len(data)

    def reset_input_buffer(self) -> None:
        if self.sim is not None:
            self.sim.wire.discard()

    def reset_output_buffer(self) -> None:
        pass

    @property
    def cts(self) -> bool:
        return True

    @property
    def dsr(self) -> bool:
        return True

    @property
    def ri(self) -> bool:
        return False

    @property
    def cd(self) -> bool:
        return True
