"""One GRBL controller on an open port: bytes out, lines in, status reports, commands.

The streamer (:mod:`drivers.grbl.streamer`) and the machine commands build on this. Lines GRBL
sends that are not answers — status reports, ``[MSG:…]``, the welcome, ``$N=value`` —
never free a line of the receive buffer; they are parsed or kept in ``messages``.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from typing import Callable

import serial
from serial.serialutil import SerialException

from drivers.grbl.codes import alarm_text, error_text
from sfs_base.errors import ConnectionFailed, ControllerError

__all__ = ["Status", "parse_status", "GrblLink", "MOVING", "STOPPED"]

_STATUS = re.compile(r"<([^|>]+)((?:\|[^|>]*)*)>")
#: states in which the machine may be moving (a reset then loses position)
MOVING = ("Run", "Jog", "Home", "Hold:1", "Door:2", "Door:3")
#: states in which motion has come to rest and a reset keeps the position
STOPPED = ("Idle", "Hold:0", "Door:0", "Door:1", "Check", "Sleep")


@dataclass(frozen=True)
class Status:
    """One ``<…>`` status report.

    state : Idle, Run, Hold:0/1, Jog, Alarm, Door:0-3, Check, Home, Sleep (or Unknown)
    pos : machine position (x, y) mm, or work position when only WPos is reported
    planner_free, rx_free : the ``Bf:`` field (blocks, bytes), when reported
    feed, power : the ``FS:`` field
    pins : the ``Pn:`` letters (limits, probe, door, …); wco : work offset (x, y)
    overrides : feed, rapid, spindle override in % (``Ov:``)
    """

    state: str = "Unknown"
    pos: tuple[float, float] = (0.0, 0.0)
    planner_free: int | None = None
    rx_free: int | None = None
    feed: float | None = None
    power: float | None = None
    pins: str = ""
    wco: tuple[float, float] | None = None
    overrides: tuple[int, int, int] | None = None

    @property
    def moving(self) -> bool:
        return self.state in MOVING

    @property
    def stopped(self) -> bool:
        return self.state in STOPPED


def parse_status(line: str) -> Status | None:
    """A status report, or None if ``line`` is not one."""
    m = _STATUS.fullmatch(line.strip())
    if not m:
        return None
    fields: dict[str, list[str]] = {}
    for part in m.group(2).split("|")[1:]:
        key, _, value = part.partition(":")
        fields[key] = value.split(",") if value else []

    def nums(key: str) -> list[float] | None:
        try:
            return [float(v) for v in fields[key]] if key in fields else None
        except ValueError:
            return None

    pos = nums("MPos") or nums("WPos") or [0.0, 0.0]
    bf, fs, wco, ov = nums("Bf"), nums("FS") or nums("F"), nums("WCO"), nums("Ov")
    return Status(m.group(1), (pos[0], pos[1] if len(pos) > 1 else 0.0),
                  int(bf[0]) if bf else None, int(bf[1]) if bf and len(bf) > 1 else None,
                  fs[0] if fs else None, fs[1] if fs and len(fs) > 1 else None,
                  "".join(fields.get("Pn", [])), (wco[0], wco[1]) if wco and len(wco) > 1 else None,
                  (int(ov[0]), int(ov[1]), int(ov[2])) if ov and len(ov) > 2 else None)


class GrblLink:
    """Lines to and from a controller on an open pyserial ``port``."""

    def __init__(self, port: serial.SerialBase, on_status: Callable[[Status], None] | None = None,
                 interrupted: Callable[[], bool] | None = None):
        """``on_status``: called with every status report read; ``interrupted``: asked while
        waiting for an answer (an operator's STOP): then :class:`ControllerError` is raised."""
        self.port = port
        self.on_status = on_status
        self.interrupted = interrupted
        self.status = Status()
        self.messages: list[str] = []
        self.alarms: list[int] = []  # ALARM:N seen, oldest first
        self.last_status = time.monotonic()
        self._buf = b""

    def write(self, data: bytes) -> None:
        try:
            self.port.write(data)
        except (SerialException, OSError) as exc:
            raise ConnectionFailed(f"write failed: {exc}") from None

    def readline(self, wait: float) -> str | None:
        """The next non-empty line within ``wait`` seconds, or None."""
        end = time.monotonic() + wait
        while True:
            if b"\n" in self._buf:
                line, self._buf = self._buf.split(b"\n", 1)
                text = line.decode("ascii", "replace").strip()
                if text:
                    return text
                continue
            try:
                chunk = self.port.read(max(1, getattr(self.port, "in_waiting", 0) or 1))
            except (SerialException, OSError) as exc:
                raise ConnectionFailed(f"read failed: {exc}") from None
            if chunk:
                self._buf += chunk
                continue
            if time.monotonic() >= end:
                return None

    def take_async(self, line: str) -> bool:
        """Status reports, alarms and messages; True if ``line`` was one of those."""
        st = parse_status(line)
        if st is not None:
            self.status = st
            self.last_status = time.monotonic()
            if self.on_status is not None:
                self.on_status(st)
            return True
        if line.startswith("ALARM:"):
            self.alarms.append(int(line[6:]) if line[6:].isdigit() else 0)
            return True
        if line.startswith(("[", "Grbl", "GrblHAL", ">")) or re.match(r"\$\d+=", line):
            self.messages.append(line)
            return True
        return False

    def drain(self, wait: float = 0.05) -> None:
        """Read and file away everything that arrives within ``wait`` of the last line."""
        while True:
            ln = self.readline(wait)
            if ln is None:
                return
            self.take_async(ln)

    def command(self, text: str, wait: float = 3.0) -> list[str]:
        """Send-response: one line; the lines that came before its ``ok``.
        Raises :class:`ControllerError` on ``error:N`` or ``ALARM:N``."""
        self.write(text.encode("ascii") + b"\n")
        lines: list[str] = []
        end = time.monotonic() + wait
        while time.monotonic() < end:
            ln = self.readline(0.05)
            if ln is None:
                self._check_interrupted(text)
                continue
            if ln == "ok":
                return lines
            if ln.startswith("error:"):
                raise ControllerError(f"{text}: {error_text(int(ln[6:]))}")
            if ln.startswith("ALARM:"):
                self.take_async(ln)
                raise ControllerError(f"{text}: {alarm_text(self.alarms[-1])}")
            if parse_status(ln) is not None:
                self.take_async(ln)
                continue
            lines.append(ln)
        raise ConnectionFailed(f"no answer to {text!r} within {wait:g} s")

    def _check_interrupted(self, what: str) -> None:
        if self.interrupted is not None and self.interrupted():
            raise ControllerError(f"{what}: interrupted by STOP")

    def wait_welcome(self, seconds: float) -> str | None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ln = self.readline(0.1)
            if ln is None:
                continue
            if ln.startswith("Grbl"):
                return ln
            self.take_async(ln)
        return None

    def query_status(self, wait: float = 1.0) -> Status:
        """Ask ``?`` and return the report. Raises ConnectionError if none comes."""
        self.write(b"?")
        end = time.monotonic() + wait
        while time.monotonic() < end:
            ln = self.readline(0.05)
            if ln is None:
                continue
            if parse_status(ln) is not None:
                self.take_async(ln)
                return self.status
            self.take_async(ln)
        raise ConnectionFailed("no status report")
