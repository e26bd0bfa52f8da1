"""Streaming G-code to a GRBL-family controller, safely.

Character counting: the streamer keeps the byte count of every line sent and not yet
answered and sends the next line only if it fits the controller's receive buffer; every
``ok`` or ``error:N`` frees the oldest line. Comments are stripped and every line is
checked (ASCII, no real-time characters, not longer than the controller allows) before
anything is sent. Status is polled at no more than 5 Hz. On ``error:N``, ``ALARM:N``, a
door, a lost connection or a timeout the laser is stopped (feed hold, and ``M5``/``M9``
once the controller takes commands again), progress is recorded — lines acknowledged,
the line being executed, the position, the contour marker to resume from — and a
:class:`StreamError` with GRBL's meaning of the code is raised.
"""

from __future__ import annotations

import re
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable

import serial
from serial.serialutil import SerialException

from sfs.errors import InputError, SfsCamError

from .codes import alarm_text, error_text

__all__ = ["StreamError", "Progress", "Status", "GrblStreamer", "prepare_lines", "contour_markers", "describe_stop"]

MARKER = re.compile(r";\s*contour\s+(\d+)\b")
STATUS = re.compile(r"<([^|>]+)\|(?:MPos|WPos):(-?[\d.]+),(-?[\d.]+)(?:,(-?[\d.]+))?(.*)>")


class StreamError(SfsCamError, RuntimeError):
    """Streaming stopped: the message says why; ``progress`` says how far it got."""

    def __init__(self, message: str, progress: "Progress", kind: str):
        super().__init__(message)
        self.progress = progress
        self.kind = kind


@dataclass
class Status:
    state: str = "Unknown"
    pos: tuple[float, float] = (0.0, 0.0)
    planner_free: int | None = None
    rx_free: int | None = None


@dataclass
class Progress:
    total: int = 0  # lines to send
    sent: int = 0
    acked: int = 0
    executing: int = 0  # best estimate of the line being executed (index into the job)
    resume_line: int = 0  # first line of the contour to resume from
    resume_contour: int | None = None
    state: str = ""
    pos: tuple[float, float] = (0.0, 0.0)
    started: float = field(default_factory=time.monotonic)


def describe_stop(exc: "StreamError", job: str = "") -> str:
    """One line for the operator: what stopped, how far it got, where to resume."""
    p = exc.progress
    where = f" of {job}" if job else ""
    text = (f"{exc} — laser off; {p.acked} of {p.total} lines{where} acknowledged, last position "
            f"X{p.pos[0]:.1f} Y{p.pos[1]:.1f}; resume with --resume-line {p.resume_line}")
    return text + (f" (contour {p.resume_contour})" if p.resume_contour is not None else "")


def prepare_lines(text_lines: list[str], line_length: int = 79, source: str = "job") -> tuple[list[str], list[int | None]]:
    """Strip comments and blank lines; check every line; keep the contour markers.

    returns : (lines to send, contour number in force at each line)
    Raises :class:`InputError` naming the line number for non-ASCII text, real-time
    characters inside a line, over-long lines or an unknown command.
    """
    out: list[str] = []
    contour: list[int | None] = []
    current: int | None = None
    for n, raw in enumerate(text_lines, 1):
        m = MARKER.search(raw)
        if m and raw.lstrip().startswith(";"):
            current = int(m.group(1))
        if not raw.isascii():
            raise InputError("non-ASCII character (GRBL would take it as a real-time command)",
                             source=source, obj=f"line {n}")
        line = re.sub(r"\(.*?\)", "", raw.split(";", 1)[0]).strip()
        if not line:
            continue
        if any(c in line for c in "?!~") or any(ord(c) < 32 for c in line):
            raise InputError(f"real-time or control character inside {line!r}", source=source, obj=f"line {n}")
        compact = line.replace(" ", "")
        if len(compact) > line_length:
            raise InputError(f"{len(compact)} characters; the controller takes at most {line_length}",
                             source=source, obj=f"line {n}")
        if not re.fullmatch(r"(\$.*|([GMFSXYZIJKPTN]-?(\d+\.?\d*|\.\d+))+)", compact.upper()):
            raise InputError(f"not a command GRBL knows: {line!r}", source=source, obj=f"line {n}")
        out.append(line)
        contour.append(current)
    return out, contour


def contour_markers(contour_of: list[int | None]) -> dict[int, int]:
    """Contour number → index of its first line."""
    first: dict[int, int] = {}
    for i, c in enumerate(contour_of):
        if c is not None and c not in first:
            first[c] = i
    return first


class GrblStreamer:
    """A connection to one controller. ``port`` is an open pyserial port."""

    def __init__(self, port: serial.SerialBase, poll_hz: float = 5.0, timeout: float = 10.0):
        self.port = port
        self.poll = 1.0 / min(poll_hz, 5.0)
        self.timeout = timeout
        self.rx_size = 128
        self.planner_size = 15
        self.line_length = 79
        self.settings: dict[int, float] = {}
        self.status = Status()
        self.messages: list[str] = []
        self._buf = b""
        self._last_poll = 0.0
        self._last_status = time.monotonic()

    # -- low level --------------------------------------------------------------------
    def _write(self, data: bytes) -> None:
        try:
            self.port.write(data)
        except (SerialException, OSError) as exc:
            raise ConnectionError(f"write failed: {exc}") from None

    def _readline(self, wait: float) -> str | None:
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
                raise ConnectionError(f"read failed: {exc}") from None
            if chunk:
                self._buf += chunk
                continue
            if time.monotonic() >= end:
                return None

    def _handle_async(self, line: str) -> bool:
        """Status reports and messages; True if the line was one of those."""
        m = STATUS.match(line)
        if m:
            bf = re.search(r"Bf:(\d+),(\d+)", m.group(5) or "")
            self.status = Status(m.group(1), (float(m.group(2)), float(m.group(3))),
                                 int(bf.group(1)) if bf else None, int(bf.group(2)) if bf else None)
            self._last_status = time.monotonic()
            return True
        if line.startswith("[") or line.startswith("Grbl") or line.startswith("GrblHAL") or re.match(r"\$\d+=", line):
            self.messages.append(line)
            return True
        return False

    def command(self, text: str, wait: float = 3.0) -> list[str]:
        """Send-response: one line, collect everything until its ``ok`` (or error)."""
        self._write(text.encode("ascii") + b"\n")
        lines: list[str] = []
        end = time.monotonic() + wait
        while time.monotonic() < end:
            ln = self._readline(0.05)
            if ln is None:
                continue
            if ln == "ok":
                return lines
            if ln.startswith("error:"):
                raise SfsCamError(f"{text}: {error_text(int(ln[6:]))}")
            if ln.startswith("ALARM:"):
                raise SfsCamError(f"{text}: {alarm_text(int(ln[6:]))}")
            if STATUS.match(ln):
                self._handle_async(ln)
                continue
            lines.append(ln)
        raise ConnectionError(f"no answer to {text!r} within {wait:g} s")

    def _wait_welcome(self, seconds: float) -> str | None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ln = self._readline(0.1)
            if ln and ln.startswith("Grbl"):
                return ln
        return None

    def query_status(self, wait: float = 1.0) -> Status:
        self._write(b"?")
        end = time.monotonic() + wait
        while time.monotonic() < end:
            ln = self._readline(0.05)
            if ln and STATUS.match(ln):
                self._handle_async(ln)
                return self.status
            if ln:
                self._handle_async(ln)
        raise ConnectionError("no status report")

    # -- session ----------------------------------------------------------------------
    def connect(self) -> dict:
        """Handshake: welcome (soft reset if none), ``$$``, ``$I``; refuse in Alarm."""
        welcome = self._wait_welcome(2.5)
        if welcome is None:
            self._write(b"\x18")
            welcome = self._wait_welcome(3.0)
        if welcome is None:
            raise ConnectionError("no GRBL welcome message, even after a soft reset")
        time.sleep(0.05)
        while self._readline(0.05):
            pass
        st = self.query_status()
        warnings = []
        if st.state.startswith("Alarm"):
            raise SfsCamError("the controller is in Alarm: home it ($H) or unlock it ($X) and check the machine first")
        for ln in self.command("$$"):
            m = re.match(r"\$(\d+)=(-?[\d.]+)", ln)
            if m:
                self.settings[int(m.group(1))] = float(m.group(2))
        for ln in self.command("$I"):
            m = re.match(r"\[OPT:[^,]*,(\d+),(\d+)", ln)
            if m:
                self.planner_size, self.rx_size = int(m.group(1)), int(m.group(2))
        if self.rx_size >= 1024:
            self.line_length = 255
        if self.settings.get(32, 1) != 1:
            warnings.append("laser mode is off ($32=0): the laser will stay on at every stop; set $32=1")
        return {"welcome": welcome, "rx_size": self.rx_size, "planner": self.planner_size,
                "max_s": self.settings.get(30), "laser_mode": self.settings.get(32) == 1, "warnings": warnings}

    def stream(self, lines: list[str], contour_of: list[int | None] | None = None, start: int = 0,
               on_progress: Callable[[Progress], None] | None = None, should_stop: Callable[[], bool] | None = None
               ) -> Progress:
        """Stream ``lines[start:]`` with character counting; return when the machine is Idle."""
        contour_of = contour_of or [None] * len(lines)
        markers = contour_markers(contour_of)
        prog = Progress(total=len(lines), sent=start, acked=start, executing=start, resume_line=start)
        pending: deque[tuple[int, int]] = deque()  # (line index, bytes)
        in_flight = 0
        motion_acked: list[int] = []  # indices of acknowledged motion lines, for the executing estimate
        is_motion = [bool(re.match(r"G[01](?!\d)", ln.replace(" ", "").upper())) or
                     bool(re.match(r"[XY]", ln.replace(" ", "").upper())) for ln in lines]
        i = start
        self._last_status = time.monotonic()

        def update_estimate() -> None:
            queued = None
            if self.status.planner_free is not None:
                queued = self.planner_size - self.status.planner_free
            elif motion_acked:
                queued = self.planner_size  # without Bf: assume a full planner (conservative)
            k = max(0, len(motion_acked) - (queued or 0))
            prog.executing = motion_acked[k] if k < len(motion_acked) else prog.acked
            c = contour_of[prog.executing] if prog.executing < len(contour_of) else None
            if c is not None:
                prog.resume_contour, prog.resume_line = c, markers[c]
            prog.state, prog.pos = self.status.state, self.status.pos

        def fail(kind: str, message: str) -> None:
            update_estimate()
            note = self.stop_laser()
            raise StreamError(f"{message}; {note}" if note else message, prog, kind)

        try:
            while True:
                if should_stop is not None and should_stop():
                    fail("aborted", "stopped by the operator")
                # send while the next line fits the receive buffer
                while i < len(lines):
                    data = lines[i].encode("ascii") + b"\n"
                    if in_flight + len(data) > self.rx_size:
                        break
                    self._write(data)
                    pending.append((i, len(data)))
                    in_flight += len(data)
                    i += 1
                    prog.sent = i
                now = time.monotonic()
                if now - self._last_poll >= self.poll:
                    self._write(b"?")
                    self._last_poll = now
                ln = self._readline(0.02)
                if ln is None:
                    if time.monotonic() - self._last_status > self.timeout:
                        fail("timeout", f"no status report for {self.timeout:g} s: connection lost?")
                    continue
                if ln == "ok" or ln.startswith("error:"):
                    if not pending:
                        continue
                    idx, n = pending.popleft()
                    in_flight -= n
                    if ln.startswith("error:"):
                        prog.acked = idx
                        fail("error", f"line {idx + 1} ({lines[idx]!r}): {error_text(int(ln[6:]))}")
                    prog.acked = idx + 1
                    if is_motion[idx]:
                        motion_acked.append(idx)
                    if on_progress:
                        update_estimate()
                        on_progress(prog)
                    continue
                if ln.startswith("ALARM:"):
                    fail("alarm", alarm_text(int(ln[6:])))
                self._handle_async(ln)
                st = self.status.state
                if st.startswith("Door"):
                    fail("door", "the safety door opened")
                if st.startswith("Alarm"):
                    fail("alarm", "the controller went into Alarm")
                if i >= len(lines) and not pending and st in ("Idle", "Check") and STATUS.match(ln):
                    update_estimate()
                    prog.executing = len(lines)
                    prog.state = "Idle"
                    if on_progress:
                        on_progress(prog)
                    return prog
        except ConnectionError as exc:
            update_estimate()
            prog.state = "Disconnected"
            raise StreamError(f"connection lost: {exc}", prog, "disconnect") from None
        except KeyboardInterrupt:
            try:
                self.abort()
            finally:
                update_estimate()
            raise StreamError("interrupted (Ctrl-C): aborted safely", prog, "aborted") from None

    def stop_laser(self) -> str:
        """Feed hold (the laser goes off with the motion), then M5/M9 when commands are taken.

        returns : "" when the controller confirmed it, else why it could not (the caller
        puts that in its message: on a dead link nothing more can be done from here)
        """
        try:
            self._write(b"!")
            end = time.monotonic() + 3
            while time.monotonic() < end:
                st = self.query_status(0.5).state
                if st in ("Hold:0", "Hold:1", "Idle", "Alarm") or st.startswith("Door"):
                    break
            self.abort(hold_first=False)
            return ""
        except (ConnectionError, SfsCamError) as exc:
            return f"could not confirm the laser is off ({exc}): check the machine"

    def abort(self, hold_first: bool = True) -> None:
        """``!``, wait for the hold, soft reset, unlock the reset alarm, then ``M5``/``M9``."""
        if hold_first:
            self._write(b"!")
            end = time.monotonic() + 3
            while time.monotonic() < end:
                try:
                    if self.query_status(0.5).state.startswith("Hold"):
                        break
                except ConnectionError:
                    break
        self._write(b"\x18")
        self._wait_welcome(3.0)
        time.sleep(0.05)
        while self._readline(0.05):
            pass
        st = self.query_status()
        if st.state == "Alarm":
            self.command("$X")
        self.command("M5")
        self.command("M9")

    def check_mode(self, on: bool) -> None:
        st = self.query_status()
        if (st.state == "Check") != on:
            self.command("$C")

    def modal_preamble(self, lines: list[str], upto: int) -> list[str]:
        """The modal state in force before line ``upto``: units, mode, laser, air, feed."""
        units, mode, laser, air, feed = "G21", "G90", "M5", "M9", None
        for ln in lines[:upto]:
            u = ln.replace(" ", "").upper()
            for g in re.findall(r"G(\d+)", u):
                if g in ("20", "21"):
                    units = f"G{g}"
                elif g in ("90", "91"):
                    mode = f"G{g}"
            for m in re.findall(r"M(\d+)", u):
                if m in ("3", "4", "5"):
                    laser = f"M{m}"
                elif m in ("8", "9"):
                    air = f"M{m}"
            f = re.search(r"F(-?[\d.]+)", u)
            if f:
                feed = f.group(1)
        out = [f"{units} {mode}", f"{laser} S0", air]
        if feed:
            out.append(f"G1 F{feed}")
        return out
