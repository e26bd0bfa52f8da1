"""Running jobs: one G-code job over one port, and the queue worker for a port."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

from .connection import open_port
from .grbl import GrblStreamer, Progress, StreamError, prepare_lines
from .jobqueue import JobQueue, QueueError

__all__ = ["JobResult", "run_gcode", "run_queue"]


@dataclass(frozen=True)
class JobResult:
    progress: Progress
    seconds: float
    connect: dict


def run_gcode(port_url: str, text_lines: list[str], *, check: bool = False, start_line: int = 0,
              on_progress: Callable[[Progress], None] | None = None, baud: int = 115200, source: str = "job",
              should_stop: Callable[[], bool] | None = None) -> JobResult:
    """Stream a whole job (from ``start_line`` of the prepared lines, re-sending the modal
    state first when resuming). Bad lines are refused before the port is even opened."""
    lines, contour = prepare_lines(text_lines, source=source)
    port = open_port(port_url, baud=baud)
    pre: list[str] = []

    def absolute(p: Progress) -> Progress:
        """Indices of the streamed list (preamble + rest) back into the whole job."""
        def conv(i: int) -> int:
            return start_line + max(0, i - len(pre))
        return Progress(total=len(lines), sent=conv(p.sent), acked=conv(p.acked), executing=conv(p.executing),
                        resume_line=conv(p.resume_line), resume_contour=p.resume_contour, state=p.state, pos=p.pos,
                        started=p.started)

    try:
        st = GrblStreamer(port)
        info = st.connect()
        if check:
            st.check_mode(True)
        t0 = time.monotonic()
        send, marks = lines, contour
        if start_line > 0:
            pre = st.modal_preamble(lines, start_line)
            send = pre + lines[start_line:]
            marks = [contour[start_line]] * len(pre) + contour[start_line:]
        try:
            prog = st.stream(send, marks, on_progress=(lambda p: on_progress(absolute(p))) if on_progress else None,
                             should_stop=should_stop)
        except StreamError as exc:
            raise StreamError(str(exc), absolute(exc.progress), exc.kind) from None
        if check:
            st.check_mode(False)
        return JobResult(absolute(prog), time.monotonic() - t0, info)
    finally:
        port.close()


def run_queue(q: JobQueue, port_url: str, once: bool = False, on_event: Callable[[str], None] | None = None,
              baud: int = 115200) -> int:
    """Stream the port's queued jobs in order; returns how many ran. Holds the port lock."""
    ran = 0
    with q.port_lock(port_url):
        for jid in q.recover():
            if on_event:
                on_event(f"job {jid} was left running by a stopped worker: marked interrupted")
        while True:
            rec = q.next_for(port_url)
            if rec is None:
                return ran
            try:
                rec = q.claim(rec.id)
            except QueueError:
                continue
            if on_event:
                on_event(f"job {rec.id} {rec.name}: running")
            text = q.gcode(rec.id).splitlines()
            last = [0.0]
            asked: list[str] = []

            def progress(p: Progress, jid: int = rec.id) -> None:
                now = time.monotonic()
                if now - last[0] >= 0.2:
                    q.progress(jid, p.acked, p.resume_line, p.resume_contour)
                    last[0] = now

            def should_stop(jid: int = rec.id, seen: list[float] = [0.0]) -> bool:
                now = time.monotonic()
                if now - seen[0] >= 0.2:  # the operator may pause or cancel from another shell
                    seen[0] = now
                    state = q.get(jid).state
                    if state in ("paused", "cancelled"):
                        asked.append(state)
                return bool(asked)

            try:
                res = run_gcode(port_url, text, start_line=rec.resume_line, on_progress=progress, baud=baud,
                                source=rec.name, should_stop=should_stop)
            except StreamError as exc:
                p = exc.progress
                q.progress(rec.id, p.acked, p.resume_line, p.resume_contour)
                if asked:
                    q.set_state(rec.id, asked[0], f"{asked[0]} while running: laser off, resume from line "
                                                  f"{p.resume_line + 1}")
                else:
                    q.set_state(rec.id, "interrupted" if exc.kind in ("disconnect", "aborted", "timeout")
                                else "failed", str(exc))
                if on_event:
                    on_event(f"job {rec.id} {rec.name}: {exc}")
            except Exception as exc:  # noqa: BLE001 - recorded, then re-raised
                q.set_state(rec.id, "failed", f"{type(exc).__name__}: {exc}")
                raise
            else:
                q.progress(rec.id, rec.lines, rec.lines, None)
                q.set_state(rec.id, "done", f"done in {res.seconds:.1f} s")
                if on_event:
                    on_event(f"job {rec.id} {rec.name}: done in {res.seconds:.1f} s")
            ran += 1
            if once:
                return ran
