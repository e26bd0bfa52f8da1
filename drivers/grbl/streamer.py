"""Streaming a job to a GRBL-family controller, and stopping it safely.

Character counting: the byte count of every line sent and not yet answered is kept, and
the next line goes out only if it fits the controller's receive buffer; every ``ok`` or
``error:N`` frees the oldest line. Only what :func:`~drivers.gcode_lines.read_program`
accepted is sent, stripped as GRBL strips it. Status is polled at no more than 5 Hz.

Stopping (an error, an alarm, the door, the operator, a stall, Ctrl-C): feed hold, wait
until the machine has come to rest (``Hold:0``: a reset then keeps the position), soft
reset to drop what is buffered, then ``M5``/``M9`` confirmed. ``$X`` is never sent: an
alarm is the operator's to clear, and the message says when it means re-homing. A second
Ctrl-C during the stop only shortens the wait for rest (to 2 s); the stop always runs.
"""

from __future__ import annotations

import re
import signal
import threading
import time
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Callable, Iterator, Sequence

import serial

from drivers.device import ControllerInfo, Progress
from drivers.gcode_lines import Program
from drivers.grbl.codes import ALARMS_LOSING_POSITION, alarm_text, error_text
from drivers.grbl.link import GrblLink, Status
from sfs_base.errors import ConnectionFailed, ControllerError, StreamError

__all__ = ["StopReport", "GrblStreamer", "describe_stop"]


@dataclass(frozen=True)
class StopReport:
    """What a stop sent and what the controller confirmed."""

    sent: tuple[str, ...]
    at_rest: bool  # the machine reported rest (Hold:0, Idle, Door:0/1) before the reset
    laser_off: bool  # confirmed: M5 answered ok, or GRBL's own alarm stopped the beam
    alarm: int | None  # an alarm in force after the stop
    note: str = ""

    def text(self) -> str:
        did = ", ".join(self.sent) if self.sent else "nothing could be sent"
        out = f"sent {did}"
        if self.laser_off:
            out += "; laser off confirmed"
        else:
            out += "; the laser is NOT confirmed off: check the machine"
        if self.alarm is not None:
            out += f"; {alarm_text(self.alarm)}"
            if self.alarm in ALARMS_LOSING_POSITION:
                out += " Re-home ($H) before the next job"
        if self.note:
            out += f"; {self.note}"
        return out


@contextmanager
def _sigint_hurries(hurry: threading.Event) -> Iterator[None]:
    """While stopping, Ctrl-C only sets ``hurry`` (in the main thread; elsewhere no
    KeyboardInterrupt can arrive anyway)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, lambda *_: hurry.set())
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _is_motion(cmd: str) -> bool:
    """Whether a command has axis words (it takes a planner block). A program's commands are
    stripped words only, so a letter X, Y or Z in one is an axis word."""
    return "X" in cmd or "Y" in cmd or "Z" in cmd


class GrblStreamer:
    """Streams programs to one controller. ``port`` is an open pyserial port.

    timeout : seconds without a status report before the link counts as lost
    stall : seconds with lines outstanding, the position unchanged and no ``ok`` before
        the job is stopped as stalled
    """

    def __init__(self, port: serial.SerialBase, poll_hz: float = 5.0, timeout: float = 10.0, stall: float = 30.0):
        self.link = GrblLink(port)
        self.poll = 1.0 / min(poll_hz, 5.0)
        self.timeout = timeout
        self.stall = stall
        self.rx_size = 128
        self.planner_size = 15
        self.settings: dict[int, float] = {}
        self._last_poll = 0.0

    @property
    def status(self) -> Status:
        return self.link.status

    # -- session ----------------------------------------------------------------------
    def connect(self, require_laser_mode: bool = True, wait_busy: float = 0.0, operator: bool = False) -> ControllerInfo:
        """Handshake. A controller that answers ``?`` is never reset; one that says
        nothing gets a soft reset (boards that reset on open send their welcome anyway).
        Refused: Alarm, motion still running after ``wait_busy`` s, laser mode off — except
        for the ``operator``'s own commands (status, home, unlock, console), which take the
        machine as it is (settings are read when it is not moving)."""
        link = self.link
        welcome = link.wait_welcome(0.6)
        try:
            st = link.query_status(1.0)
        except ConnectionError:
            st = None
        if st is None and welcome is None:
            link.write(b"\x18")
            welcome = link.wait_welcome(3.0)
            if welcome is None:
                raise ConnectionFailed(f"{getattr(link.port, 'port', None) or 'the port'}: nothing answers like GRBL "
                                       "(no welcome message and no status report, even after a soft reset): is "
                                       "it a GRBL controller, switched on, at the right baud rate?")
        time.sleep(0.05)
        link.drain()
        st = link.query_status()
        end = time.monotonic() + wait_busy
        while not st.stopped and not st.state.startswith("Alarm") and time.monotonic() < end:
            time.sleep(self.poll)
            st = link.query_status()
        if operator:
            if st.state in ("Idle", "Check", "Sleep") or st.state.startswith(("Alarm", "Door")):
                self._read_settings()
            return ControllerInfo(welcome or "", self.rx_size, self.planner_size, dict(self.settings))
        if st.state.startswith("Alarm"):
            raise ControllerError("the controller is in Alarm: check the machine, then home it ($H) or, if the "
                                  "position is known to be good, unlock it ($X) at its console")
        if st.state not in ("Idle", "Check"):
            raise ControllerError(f"the controller is busy ({st.state}): wait for it to stop or stop it at the "
                                  "machine")
        self._read_settings()
        if require_laser_mode and self.settings.get(32, 0) != 1:
            raise ControllerError("laser mode is off ($32=0): GRBL would keep the beam on at every stop and "
                                  "fire on travel; set $32=1 at the controller's console first")
        return ControllerInfo(welcome or "", self.rx_size, self.planner_size, dict(self.settings))

    def _read_settings(self) -> None:
        """``$$`` and ``$I``: the settings, the planner's and the receive buffer's sizes."""
        self.settings = {}
        for ln in self.link.command("$$"):
            m = re.match(r"\$(\d+)=(-?[\d.]+)", ln)
            if m:
                self.settings[int(m.group(1))] = float(m.group(2))
        for ln in self.link.command("$I"):
            m = re.match(r"\[OPT:[^,]*,(\d+),(\d+)", ln)
            if m:
                self.planner_size, self.rx_size = int(m.group(1)), int(m.group(2))

    def check_mode(self, on: bool) -> None:
        """Enter or leave GRBL's check mode (``$C``: parse, do not move)."""
        st = self.link.query_status()
        if (st.state == "Check") != on:
            self.link.command("$C")

    # -- streaming --------------------------------------------------------------------
    def stream(self, program: Program, start: int = 0, preamble: Sequence[str] = (),
               on_progress: Callable[[Progress], None] | None = None,
               should_stop: Callable[[], bool] | None = None,
               should_hold: Callable[[], bool] | None = None,
               origin: tuple[float, float] | None = None) -> Progress:
        """Send ``preamble`` then ``program`` from command ``start``; return when the
        machine is Idle after the last ``ok``. Raises :class:`StreamError` (laser stopped).
        ``should_hold``: while it says so the machine is kept in feed hold (``!``: the beam
        goes off, the position is kept, lines go on filling the buffer); once it no longer
        does, ``~`` resumes where it stopped."""
        queue: list[tuple[int | None, str]] = [(None, p) for p in preamble]
        queue += [(k, program.commands[k]) for k in range(start, len(program))]
        prog = Progress(total=len(program), sent=start, acked=start, executing=start,
                        resume_line=program.resume_line(start), origin=origin)
        pending: deque[tuple[int | None, int]] = deque()  # (command index, bytes)
        in_flight = 0
        motion_acked: list[int] = []
        link = self.link
        i = 0
        now = time.monotonic()
        link.last_status = now
        last_move, last_pos = now, link.status.pos

        def estimate(planner_free: int | None = None) -> None:
            """What has executed, from the planner's free blocks (now, or as read before a stop)."""
            free = link.status.planner_free if planner_free is None else planner_free
            queued = None
            if free is not None:
                queued = self.planner_size - free
            elif motion_acked:
                queued = self.planner_size  # without Bf: assume a full planner (conservative)
            k = max(0, len(motion_acked) - (queued or 0))
            prog.executing = motion_acked[k] if k < len(motion_acked) else prog.acked
            prog.resume_line = program.resume_line(prog.executing)
            prog.resume_contour = program.contour[prog.executing] if prog.executing < len(program) else None
            prog.state, prog.pos = link.status.state, link.status.pos
            prog.feed, prog.planner_free = link.status.feed, link.status.planner_free

        def fail(kind: str, message: str) -> None:
            estimate()
            report = self.stop()
            prog.state = link.status.state
            raise StreamError(f"{message}; {report.text()}", prog, kind)

        holding, hold_sent = False, 0.0
        try:
            while True:
                if should_stop is not None and should_stop():
                    fail("aborted", "stopped by the operator")
                if should_hold is not None:
                    want, t, st_now = should_hold(), time.monotonic(), link.status.state
                    if want and (not holding or (st_now in ("Run", "Jog") and t - hold_sent >= self.poll)):
                        link.write(b"!")  # again if it did not take (GRBL's auto cycle start may resume it)
                        holding, hold_sent = True, t
                    elif not want and holding:
                        if st_now == "Hold:0" and t - hold_sent >= self.poll:
                            link.write(b"~")  # GRBL resumes only from a hold at rest
                            hold_sent = t
                        elif st_now in ("Run", "Idle") and t - hold_sent >= 2 * self.poll:
                            holding = False
                while i < len(queue):
                    data = queue[i][1].encode("ascii") + b"\n"
                    if in_flight + len(data) > self.rx_size:
                        break
                    link.write(data)
                    index = queue[i][0]
                    pending.append((index, len(data)))
                    in_flight += len(data)
                    if index is not None:
                        prog.sent = index + 1
                    i += 1
                now = time.monotonic()
                if now - self._last_poll >= self.poll:
                    link.write(b"?")
                    self._last_poll = now
                ln = link.readline(0.02)
                now = time.monotonic()
                if link.status.pos != last_pos:
                    last_move, last_pos = now, link.status.pos
                outstanding = i < len(queue) or pending
                if outstanding and link.status.state in ("Run", "Idle") and now - last_move > self.stall:
                    fail("stalled", f"no progress for {self.stall:g} s with {len(pending)} lines waiting "
                                    f"(state {link.status.state}, position frozen)")
                if ln is None:
                    if now - link.last_status > self.timeout:
                        fail("timeout", f"no status report for {self.timeout:g} s: connection lost?")
                    continue
                if ln == "ok" or ln.startswith("error:"):
                    if not pending:
                        continue
                    idx, n = pending.popleft()
                    in_flight -= n
                    last_move = now  # an answer is progress too
                    if ln.startswith("error:"):
                        where = f"line {program.file_line[idx]}" if idx is not None else "the resume preamble"
                        text = program.commands[idx] if idx is not None else ""
                        fail("error", f"{where} ({text!r}): {error_text(int(ln[6:]))}")
                    if idx is not None:
                        prog.acked = idx + 1
                        if _is_motion(program.commands[idx]):
                            motion_acked.append(idx)
                    if on_progress:
                        estimate()
                        on_progress(prog)
                    continue
                if ln.startswith("ALARM:"):
                    link.take_async(ln)
                    fail("alarm", alarm_text(link.alarms[-1]))
                is_status = link.take_async(ln) and ln.startswith("<")
                st = link.status.state
                if is_status and on_progress:  # the state changes with no ok too (a hold, a door)
                    estimate()
                    on_progress(prog)
                if st.startswith("Door"):
                    fail("door", "the safety door opened")
                if st.startswith("Alarm"):
                    fail("alarm", "the controller went into Alarm")
                if i >= len(queue) and not pending and st in ("Idle", "Check") and is_status:
                    estimate()
                    prog.executing, prog.state = len(program), "Idle"
                    prog.resume_line = program.resume_line(len(program))
                    if on_progress:
                        on_progress(prog)
                    return prog
        except ConnectionError as exc:
            estimate()
            prog.state = "Disconnected"
            raise StreamError(f"connection lost: {exc}; nothing more could be sent: check the machine, it may "
                              "still be moving", prog, "disconnect") from None
        except KeyboardInterrupt:
            free = link.status.planner_free  # as it was while streaming: the stop resets the planner
            report = self.stop()  # at once: a second Ctrl-C is shielded only once the stop has begun
            estimate(free)
            raise StreamError(f"interrupted (Ctrl-C); {report.text()}", prog, "aborted") from None

    # -- stopping ---------------------------------------------------------------------
    def stop(self, rest_wait: float = 10.0) -> StopReport:
        """Feed hold, wait for rest, soft reset, M5/M9 (see module docstring)."""
        link = self.link
        sent: list[str] = []
        hurry = threading.Event()
        at_rest = False
        with _sigint_hurries(hurry):
            try:
                link.write(b"!")  # first, whatever else fails: in Alarm it does no harm
                sent.append("feed hold")
                end = time.monotonic() + rest_wait
                while True:
                    try:
                        st = link.query_status(0.5)
                    except ConnectionError:  # a busy controller may miss one report: keep asking
                        if time.monotonic() > end:
                            raise
                        continue
                    if st.stopped or st.state.startswith("Alarm") or st.state == "Home":
                        break  # a homing cycle takes no hold: only the reset stops it (ALARM:6)
                    if st.state in ("Run", "Jog"):
                        # still moving: the hold did not take, or GRBL's auto cycle start resumed it
                        # while it parsed what was left in its buffer; hold again
                        link.write(b"!")
                    if hurry.is_set():
                        end = min(end, time.monotonic() + 2.0)
                    if time.monotonic() > end:
                        break
                    time.sleep(0.05)
                at_rest = st.stopped
                if st.state.startswith("Alarm"):
                    # GRBL halted on its own; a reset (safe: nothing moves) clears a critical
                    # alarm's lock-up and leaves it in Alarm for the operator to home or unlock
                    alarm: int | None = link.alarms[-1] if link.alarms else 0
                    link.write(b"\x18")
                    sent.append("soft reset")
                    link.wait_welcome(3.0)
                    link.drain(0.1)
                    return StopReport(tuple(sent), False, True, alarm,
                                      "the controller is in Alarm, which stopped the beam")
                n_alarms = len(link.alarms)
                link.write(b"\x18")
                sent.append("soft reset")
                link.wait_welcome(3.0)
                link.drain(0.1)
                alarm = link.alarms[-1] if len(link.alarms) > n_alarms else None
                if alarm is not None:
                    how = "" if at_rest else " (homing aborted)" if st.state == "Home" else \
                        " (the stop was hurried: reset while moving)"
                    return StopReport(tuple(sent), at_rest, True, alarm, "GRBL's alarm stopped the beam" + how)
                link.command("M5")
                sent.append("M5")
                link.command("M9")
                sent.append("M9")
                return StopReport(tuple(sent), at_rest, True, None)
            except (ConnectionError, ControllerError) as exc:
                return StopReport(tuple(sent), at_rest, False, link.alarms[-1] if link.alarms else None,
                                  f"the stop could not be completed: {exc}")


def describe_stop(exc: StreamError, job: str = "") -> str:
    """One line for the operator: what stopped and what the stop did, how far it got,
    where to resume (a file line of the job)."""
    p = exc.progress
    where = f" of {job}" if job else ""
    text = (f"{exc}. {p.acked} of {p.total} commands{where} acknowledged, last position "
            f"X{p.pos[0]:.1f} Y{p.pos[1]:.1f}; resume with --resume-line {p.resume_line}")
    text += f" (contour {p.resume_contour})" if p.resume_contour is not None else ""
    if p.origin is not None and (p.origin[0] or p.origin[1]):  # a reset clears G92: say where to set it back
        text += (f", with the work origin at X{p.origin[0]:.3f} Y{p.origin[1]:.3f} machine mm as it was (a stop "
                 "clears a G92 origin)")
    return text
