"""The queue worker for a port: the port's queued jobs run in order on its device, each one's
progress, stop, hold and end recorded in the queue."""

from __future__ import annotations

import logging
import time
from typing import Callable

import serial

from drivers.device import JobNeeds, Progress, StreamOptions
from drivers.gcode_lines import Program, read_program, split_program
from drivers.registry import open_device
from drivers.shop.queue import JobQueue, JobRecord
from sfs_base.errors import ControllerError, InputError, QueueError, StreamError

__all__ = ["run_queue"]

log = logging.getLogger(__name__)


def run_queue(q: JobQueue, port_url: str, once: bool = False, on_event: Callable[[str], None] | None = None,
              baud: int = 115200, read_job: Callable[[JobRecord, list[str]], tuple[Program, JobNeeds | None]] | None = None,
              port: serial.SerialBase | None = None, stop_now: Callable[[], bool] | None = None,
              on_progress: Callable[[int, Progress], None] | None = None) -> int:
    """Stream the port's queued jobs in order; returns how many ran. Holds the device lock.

    read_job : (the job's record, its lines) → the program they hold (read once, perhaps
    already when the job was added) and what it asks of the controller (checked before it
    moves) or None; without it the lines are read for plain GRBL, with nothing to check; port : the port already open (kept open); stop_now : the
    operator's STOP (checked with the queue's pause and cancel): the job stops at once and
    is marked interrupted with its resume line; on_progress : (job id, progress), live.
    A held job (``queue pause``) waits in place until resumed (GRBL: a feed hold; a USB
    board: its pause); a port whose queue is held (STOP) starts no job."""
    ran = 0

    def event(text: str, level: int = logging.INFO) -> None:
        log.log(level, "%s: %s", port_url, text)
        if on_event:
            on_event(text)

    with q.port_lock(port_url):
        for jid in q.recover():
            event(f"job {jid} was left running by a stopped worker: marked interrupted", logging.WARNING)
        while True:
            rec = None if q.held(port_url) else q.next_for(port_url)
            if rec is None:
                return ran
            after_crash = rec.after_crash  # the controller may have run on after the last record
            try:
                rec = q.claim(rec.id)
            except QueueError:
                continue
            event(f"job {rec.id} {rec.name}: running")
            text = split_program(q.gcode(rec.id))
            last = [0.0]
            seen = [0.0]
            asked: list[str] = []
            holding = [False]

            placed_at = [rec.work_origin]

            def progress(p: Progress, jid: int = rec.id) -> None:
                if on_progress is not None:
                    on_progress(jid, p)
                if p.origin is not None and placed_at[0] is None:  # where a resume must cut the rest
                    q.set_origin(jid, p.origin)
                    placed_at[0] = p.origin
                now = time.monotonic()
                if now - last[0] >= 0.2:
                    q.progress(jid, p.acked, p.resume_line, p.resume_contour)
                    last[0] = now

            def should_stop(jid: int = rec.id) -> bool:
                if stop_now is not None and stop_now() and not asked:
                    asked.append("interrupted")
                now = time.monotonic()
                if now - seen[0] >= 0.2:  # the operator may hold, resume or cancel from another shell
                    seen[0] = now
                    state = q.get(jid).state
                    holding[0] = state == "held"
                    if state == "cancelled":
                        asked.append(state)
                return bool(asked)

            def should_hold() -> bool:
                return holding[0]

            try:
                program, needs = read_job(rec, text) if read_job else (read_program(text, source=rec.name), None)
                device = open_device(port_url, needs, baud=baud, port=port,
                                     rx_buffer=needs.machine.rx_buffer if needs is not None else 128)
                res = device.run(text, program=program, options=StreamOptions(
                    start_line=rec.resume_line, source=rec.name, after_restart=rec.acked if after_crash else None,
                    origin=rec.work_origin if rec.resume_line > 1 else None,
                    wait_busy=600.0, on_progress=progress, should_stop=should_stop, should_hold=should_hold))
                if res.note:
                    q.note(rec.id, res.note)
                    event(f"job {rec.id} {rec.name}: {res.note}")
            except StreamError as exc:
                p = exc.progress
                q.progress(rec.id, p.acked, p.resume_line, p.resume_contour)
                if p.origin is not None:
                    q.set_origin(rec.id, p.origin)
                if asked:
                    why = "stopped by the operator (STOP)" if asked[0] == "interrupted" else f"{asked[0]} while running"
                    # the streamer's own words begin with the same news: keep only what it adds
                    detail = str(exc).removeprefix("stopped by the operator").lstrip("; ")
                    q.set_state(rec.id, asked[0], f"{why}{'; ' + detail if detail else ''}; resume from line "
                                                  f"{p.resume_line}")
                else:
                    lost = exc.kind in ("disconnect", "timeout")  # no stop could run: it may have gone on
                    q.set_state(rec.id, "interrupted" if lost or exc.kind in ("aborted", "stalled") else "failed",
                                str(exc), after_crash=int(lost))
                event(f"job {rec.id} {rec.name}: {exc}", logging.WARNING)
            except (ControllerError, InputError) as exc:  # refused before anything moved: the job keeps its resume point
                q.set_state(rec.id, "interrupted" if rec.resume_line > 1 else "failed", f"refused: {exc}")
                event(f"job {rec.id} {rec.name}: refused: {exc}", logging.WARNING)
            except Exception as exc:  # noqa: BLE001 - recorded, then re-raised
                q.set_state(rec.id, "failed", f"{type(exc).__name__}: {exc}")
                log.exception("%s: job %s %s failed", port_url, rec.id, rec.name)
                raise
            else:
                q.progress(rec.id, rec.lines, len(text) + 1, None)
                q.set_state(rec.id, "done", f"done in {res.seconds:.1f} s")
                event(f"job {rec.id} {rec.name}: done in {res.seconds:.1f} s")
            ran += 1
            if once:
                return ran
