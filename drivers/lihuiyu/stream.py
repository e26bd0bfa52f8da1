"""Streaming a job to a Lihuiyu M2-Nano, and stopping it safely.

Status bytes are read as meerk40t reads them, and every wait is bounded:

=================  =======================================  ======================================
status             before a send                            after a send
=================  =======================================  ======================================
ok (0xCE)          send                                     taken
CRC error (0xCF)   send (the resend)                        resend (5 times at most)
busy (0xEE)        wait                                     wait: not yet confirmed
finished (0xEC),   send                                     not a confirmation (it may be stale);
M3 ok (0xCC)                                                taken once it has held for ``settle`` s
power low (0xEF)   wait, and say so if it lasts             wait, and say so if it lasts
=================  =======================================  ======================================

A wait lasts at most the motion the board holds plus ``stall`` s (then the job stops as
stalled, with its resume point); no answer at all for ``timeout`` s loses the link. Waiting
for the end, a board is finished when its PEMP bit (0x02) is clear (0xEC, or 0xCC on
M3-Nano boards). The board reports no position, so the resume point is the contour of
the first command that may not have run: everything but the last ``buffer`` bytes it took
(an upper bound of what it holds) is surely done.

Stopping (the operator, the queue, an error): nothing more is sent but an abort packet
— ``I`` (out of the cutting mode), ``U`` (beam off), ``FNSE`` (finish) — which the board
runs after what it holds; the stop waits for its finish and then confirms the beam off.
Where the powers change, the board finishes, the beam is off, and ``on_panel`` asks the
operator to set the panel before the job goes on.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

from drivers.device import Progress, panel_text
from drivers.gcode_lines import Program
from drivers.lihuiyu.codes import CRC_ERROR, FINISHED, M3_FINISHED, OK, PACKET, PAD, PAUSE, is_finished, status_name
from drivers.lihuiyu.encode import LhyJob, PanelStep
from drivers.lihuiyu.usb import LhyLink
from sfs_base.errors import ConnectionFailed, ControllerError, StreamError

__all__ = ["ABORT", "StopResult", "BoardStreamer"]

ABORT = (b"IUFNSE" + bytes([PAD]) * PACKET)[:PACKET]


@dataclass(frozen=True)
class StopResult:
    """What a stop could do: the abort packet taken, the board finished with the beam off."""

    sent: bool
    laser_off: bool
    note: str = ""

    def text(self) -> str:
        if self.laser_off:
            return "board stopped, beam off confirmed"
        return "the beam is NOT confirmed off: check the machine" + (f" ({self.note})" if self.note else "")


class BoardStreamer:
    """Streams encoded jobs over one open :class:`LhyLink`.

    buffer : bytes the board may hold (an upper bound), for the resume point
    timeout : s without a status answer before the link counts as lost
    stall : s of ``busy`` beyond the motion the board holds before the job counts as stalled
    """

    def __init__(self, link: LhyLink, buffer: int = 512, timeout: float = 5.0, stall: float = 30.0,
                 poll: float = 0.002, settle: float = 0.1):
        self.link, self.buffer, self.timeout, self.stall, self.poll = link, buffer, timeout, stall, poll
        self.settle = settle
        self.crc_resends = 0
        self.busy_polls = 0
        self._ok = False  # the board said ok after the last packet: it takes the next one

    def _status(self) -> int:
        """A status byte; only ``timeout`` s of silence raises."""
        end = time.monotonic() + self.timeout
        while True:
            st = self.link.status()
            if st:
                return st
            if time.monotonic() > end:
                raise ConnectionFailed(f"{self.link.url}: the board has not answered for {self.timeout:g} s")

    def _too_long(self, waited: float, what: str, last: int) -> TimeoutError:
        return TimeoutError(f"{what} for {waited:.0f} s (the board reports {status_name(last)})")

    def _ready(self, hold_s: float) -> None:
        """Wait until the board takes data, for at most ``hold_s`` + stall seconds."""
        end = time.monotonic() + hold_s + self.stall
        while True:
            st = self._status()
            if st in (OK, FINISHED, M3_FINISHED, CRC_ERROR):
                return
            self.busy_polls += 1
            if time.monotonic() > end:
                raise self._too_long(hold_s + self.stall, "the board has not taken data", st)
            time.sleep(self.poll)

    def _confirmed(self, hold_s: float) -> int:
        """After a send: OK (taken) or CRC_ERROR (resend), polling for at most ``hold_s`` +
        stall seconds. A finished status is taken to mean the packet was run only once it
        has held for ``settle`` s: read at once, it may be the board's answer from before."""
        t0 = time.monotonic()
        end = t0 + hold_s + self.stall
        since = None
        while True:
            st = self._status()
            now = time.monotonic()
            if st in (OK, CRC_ERROR):
                return st
            if st in (FINISHED, M3_FINISHED):
                since = now if since is None else since
                if now - since >= self.settle:
                    return OK
            else:
                since = None
            self.busy_polls += 1
            if now > end:
                raise self._too_long(now - t0, "the board has not confirmed a packet", st)
            time.sleep(self.poll)

    def send_packet(self, payload: bytes, hold_s: float = 0.0) -> None:
        """One packet, resent on a CRC error; returns once the board took it."""
        for _attempt in range(6):
            if not self._ok:
                self._ready(hold_s)
            self._ok = False
            self.link.send(payload)
            st = self._confirmed(hold_s)
            if st != CRC_ERROR:
                self._ok = True
                return
            self.crc_resends += 1
        raise ConnectionFailed(f"{self.link.url}: the board refused a packet's CRC 6 times: check the USB cable")

    def wait_finished(self, hold_s: float) -> None:
        end = time.monotonic() + hold_s + self.stall
        while True:
            st = self._status()
            if is_finished(st):
                return
            if time.monotonic() > end:
                raise self._too_long(hold_s + self.stall, "the board has not finished after the last packet", st)
            time.sleep(max(self.poll, 0.01))

    def stop(self, hold_s: float) -> StopResult:
        """Abort: beam off and out of the cutting mode once the board has run what it holds."""
        try:
            self.send_packet(ABORT, hold_s)
        except (ConnectionFailed, TimeoutError) as exc:
            return StopResult(False, False, f"the abort could not be sent: {exc}")
        try:
            self.wait_finished(hold_s)
        except (ConnectionFailed, TimeoutError) as exc:
            return StopResult(True, False, str(exc))
        return StopResult(True, True)

    def _pause(self, p: Progress, on_progress: Callable[[Progress], None] | None, should_hold: Callable[[], bool],
               should_stop: Callable[[], bool] | None) -> None:
        """Pause the board, wait while ``should_hold`` (or until a stop is asked), go on."""
        self.send_packet(PAUSE)
        p.state = "Hold"
        if on_progress is not None:
            on_progress(p)
        while should_hold() and not (should_stop is not None and should_stop()):
            self._status()  # the link is watched while it waits: a board gone is found now
            time.sleep(0.05)
        self.send_packet(PAUSE)  # on again (a stop's abort must run: the board only runs what it is not paused on)
        p.state = "Run"
        if on_progress is not None:
            on_progress(p)

    def stream(self, job: LhyJob, program: Program, *, on_progress: Callable[[Progress], None] | None = None,
               should_stop: Callable[[], bool] | None = None,
               on_panel: Callable[[PanelStep], bool] | None = None,
               should_hold: Callable[[], bool] | None = None) -> Progress:
        """Send ``job`` (encoded from ``program``); raise :class:`StreamError` when it stops early.
        ``should_hold``: while it says so the board is paused (``PN``: the head stops where it
        is, nothing more is sent), then the pause packet again lets it go on in place."""
        if len(job.panel) > 1 and on_panel is None:
            raise ControllerError(f"the job needs the panel at {panel_text(job.panel)}: the M2-Nano cannot set its "
                                  "power itself; send it from a terminal to be asked at each change, or give "
                                  "every operation one power")
        n = len(program)
        p = Progress(total=n, resume_line=program.resume_line(job.start) if n else 1,
                     resume_contour=program.contour[job.start] if job.start < n else None, state="Run")
        breaks = {s.offset: s for s in job.panel[1:]}
        cum = job.seconds.cumsum()

        def held(sent: int) -> float:
            """Motion time of what the board may still hold after ``sent`` bytes."""
            a, b = job.acked_through(max(0, sent - self.buffer)), job.acked_through(sent)
            return float(cum[b - 1] - (cum[a - 1] if a else 0.0)) if b else 0.0

        def fail(message: str, kind: str, sent: int, stop: bool = True) -> StreamError:
            note = ""
            if stop:
                res = self.stop(held(sent))
                note = f"; {res.text()}"
            p.state = "Stopped"
            return StreamError(message + note, p, kind)

        sent = 0
        try:
            for off in range(0, len(job.data), PACKET):
                if off in breaks:
                    self.wait_finished(held(sent))
                    if not on_panel(breaks[off]):  # type: ignore[misc]
                        raise fail("stopped: the panel power was not set", "aborted", sent, stop=False)
                if should_stop is not None and should_stop():
                    raise fail("stopped on request", "aborted", sent)
                if should_hold is not None and should_hold():
                    self._pause(p, on_progress, should_hold, should_stop)
                    if should_stop is not None and should_stop():
                        raise fail("stopped on request while paused", "aborted", sent)
                self.send_packet(job.data[off:off + PACKET], held(sent))
                sent = off + PACKET
                p.acked = p.sent = job.acked_through(sent)
                done = job.acked_through(max(0, sent - self.buffer))
                p.executing = done
                if done:
                    p.pos = (float(job.at[done - 1, 0]), float(job.at[done - 1, 1]))
                if done < n:
                    p.resume_line, p.resume_contour = program.resume_line(done), program.contour[done]
                if on_progress is not None:
                    on_progress(p)
            self.wait_finished(held(sent))
        except KeyboardInterrupt:
            raise fail("stopped by the operator (Ctrl-C)", "aborted", sent) from None
        except TimeoutError as exc:  # the board's hold time is spent: the stop waits the stall alone
            raise fail(str(exc), "stalled", 0) from None
        except ConnectionFailed as exc:
            gone = "gone from USB" in str(exc)
            msg = (f"{exc}: the board runs what it holds (about {held(sent):.0f} s of motion) and stops; check that "
                   "the beam is off" if gone else str(exc))
            raise fail(msg, "disconnect" if gone else "timeout", sent, stop=not gone) from None
        p.acked = p.sent = p.executing = n
        if n:
            p.pos = (float(job.at[-1, 0]), float(job.at[-1, 1]))
        p.resume_line, p.resume_contour, p.state = program.resume_line(n), None, "Idle"
        if on_progress is not None:
            on_progress(p)
        return p
