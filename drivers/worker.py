"""Running jobs: one G-code job over one port, and the queue worker for a port."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

import serial

from sfs.errors import ControllerError, QueueError, StreamError

from .connection import open_port
from .gcode_lines import GRBL_LINE, Program, modal_at, moves, read_program, split_program, words
from .grbl import ControllerInfo, GrblStreamer, Progress
from .jobqueue import JobQueue
from .lhy_encode import LhyJob, PanelStep, encode_job
from .lhy_stream import BoardStreamer
from .usb_link import LhyLink, is_usb_url

__all__ = ["JobNeeds", "JobResult", "job_needs", "check_controller", "probe_controller", "executed_through",
           "run_gcode", "run_board", "run_queue"]


@dataclass(frozen=True)
class JobNeeds:
    """What a job asks of the controller, from its machine profile and its moves.

    machine : profile name; max_s : the ``$30`` the job's powers are scaled to;
    feed : the fastest feed it asks for (mm/min); bounds : ((x0, y0), (x1, y1)) mm;
    acceleration : the profile's (mm/s²), for the estimate; bed : (width, height) mm of the
    machine's bed and rapid : its travel speed (mm/min), which a USB laser's commands need;
    rx_buffer : the bytes its controller holds (for a USB laser, the bound of the resume point);
    twitchless, board_speed : a USB laser's speed codes (see :func:`.lhy_encode.encode_job`)
    """

    machine: str
    max_s: int
    feed: float
    bounds: tuple[tuple[float, float], tuple[float, float]]
    acceleration: float
    bed: tuple[float, float] | None = None
    rapid: float = 6000.0
    rx_buffer: int = 128
    twitchless: bool = False
    board_speed: str = "measured"


def job_needs(program: Program, machine: str, max_s: int, acceleration: float,
              bed: tuple[float, float] | None = None, rapid: float = 6000.0, rx_buffer: int = 128,
              twitchless: bool = False, board_speed: str = "measured") -> JobNeeds:
    ms = moves(list(program.commands))
    pts = [m.end for m in ms] or [(0.0, 0.0)]
    feed = max((m.feed for m in ms if not m.rapid), default=0.0)
    return JobNeeds(machine, max_s, feed, ((min(p[0] for p in pts), min(p[1] for p in pts)),
                                           (max(p[0] for p in pts), max(p[1] for p in pts))), acceleration,
                    bed, rapid, rx_buffer, twitchless, board_speed)


def check_controller(info: ControllerInfo, needs: JobNeeds) -> list[str]:
    """Refuse (:class:`ControllerError`) what the controller's settings cannot run as the
    job expects; return warnings for what only changes the time estimate."""
    s = info.settings
    refuse, warn = [], []
    if 30 in s and int(s[30]) != needs.max_s:
        refuse.append(f"$30={s[30]:g} but the job's power is scaled to S{needs.max_s} ({needs.machine}): every "
                      "cut would run at the wrong power")
    for k, axis in ((110, "X"), (111, "Y")):
        if k in s and needs.feed > s[k] + 1e-9:
            refuse.append(f"${k}={s[k]:g} mm/min caps the {axis} feed below the job's {needs.feed:g} mm/min: "
                          "cuts would run slower than set and burn")
    (x0, y0), (x1, y1) = needs.bounds
    if s.get(20) == 1:  # soft limits on: the travel settings are enforced
        for k, hi, axis in ((130, x1, "X"), (131, y1, "Y")):
            if k in s and hi > s[k] + 1e-9:
                refuse.append(f"the job reaches {axis}{hi:g} but ${k} allows {s[k]:g} mm of travel")
    for k in (120, 121):
        if k in s and abs(s[k] - needs.acceleration) > 0.2 * needs.acceleration:
            warn.append(f"${k}={s[k]:g} mm/s² differs from the {needs.acceleration:g} of {needs.machine}: the time "
                        "estimate is off")
    if refuse:
        raise ControllerError("; ".join(refuse))
    return warn


def executed_through(program: Program, pos: tuple[float, float], lower: int, tol: float = 0.01) -> int | None:
    """The last command a controller now resting at ``pos`` ran: the first command at or
    after ``lower`` whose move ends there (the first, so that nothing uncut is skipped).
    None when no command ends there: then what ran cannot be known from the controller."""
    cmds = list(program.commands)
    lower = max(0, lower)
    st = modal_at(cmds, lower)
    for k in range(lower, len(cmds)):
        ws = words(cmds[k]) or []
        st = st.apply(ws)
        if any(letter in "XY" for letter, _ in ws) and math.dist((st.x, st.y), pos) <= tol:
            return k
    return None


def probe_controller(port_url: str, baud: int, needs: JobNeeds | None = None) -> ControllerInfo:
    """Open the port, shake hands and check the controller against ``needs``, sending no
    motion; close it again. For a command that works for a while before it streams."""
    port = open_port(port_url, baud=baud)
    try:
        info = GrblStreamer(port).connect()
        if needs is not None:
            check_controller(info, needs)
        return info
    finally:
        port.close()


@dataclass(frozen=True)
class JobResult:
    """How a streamed job ended: progress, seconds, what the handshake learnt, warnings."""

    progress: Progress
    seconds: float
    info: ControllerInfo
    warnings: tuple[str, ...] = ()
    note: str = ""  # how the start point was chosen, when the worker decided it


def run_gcode(port_url: str, text_lines: list[str], *, check: bool = False, start_line: int = 1,
              on_progress: Callable[[Progress], None] | None = None, baud: int = 115200, source: str = "job",
              should_stop: Callable[[], bool] | None = None, needs: JobNeeds | None = None,
              line_length: int = GRBL_LINE, rx_buffer: int = 128, wait_busy: float = 0.0,
              after_restart: int | None = None, stall: float = 30.0,
              on_panel: Callable[[PanelStep], bool] | None = None, backend: object | None = None,
              encoded: LhyJob | None = None, port: serial.SerialBase | None = None,
              should_hold: Callable[[], bool] | None = None) -> JobResult:
    """Stream a job from file line ``start_line`` (1-based; the modal state and a travel to
    the entry, beam off, are sent first when resuming). Bad lines are refused before the
    port is opened; the controller's settings are checked against ``needs`` before any
    motion. ``after_restart``: the acknowledged count a dead worker recorded — the start is
    then taken from where the controller says it is (see :func:`executed_through`).
    A ``usb://`` port is a Lihuiyu board (:func:`run_board`); ``on_panel`` is then asked at
    each change of panel power, and ``backend`` is the pyusb backend (None: the default).
    ``port``: a serial port already open (a server that keeps it open), used and left open.
    ``should_hold``: while true, the job waits where it is (GRBL: a feed hold; a USB board: its pause)."""
    program = read_program(text_lines, line_length, rx_buffer, source)
    if is_usb_url(port_url):
        return run_board(port_url, text_lines, program, start_line=start_line, on_progress=on_progress,
                         should_stop=should_stop, needs=needs, source=source,
                         after_restart=after_restart, stall=stall, on_panel=on_panel, backend=backend,
                         encoded=encoded, should_hold=should_hold)
    own = port is None
    port = open_port(port_url, baud=baud) if port is None else port
    try:
        st = GrblStreamer(port, stall=stall)
        info = st.connect(wait_busy=wait_busy)
        longest = max((len(c) for c in program.commands), default=0)
        if longest + 1 > info.rx_size:
            raise ControllerError(f"the controller's receive buffer is {info.rx_size} bytes; the job has a "
                                  f"{longest + 1}-byte line")
        warnings = check_controller(info, needs) if needs is not None else []
        start = program.index_at_line(start_line) if start_line > 1 else 0
        note = ""
        if after_restart is not None:
            done = executed_through(program, st.status.pos, after_restart - 1)
            if done is None:
                note = (f"could not tell from the controller's position X{st.status.pos[0]:.2f} "
                        f"Y{st.status.pos[1]:.2f} what it finished: resuming at line {start_line}, as recorded")
            else:
                nxt = done + 1
                c = program.contour[nxt] if nxt < len(program) else None
                if nxt < len(program) and c is not None and c == program.contour[done]:
                    nxt = program.index_at_line(program.marker_line[c])  # redo the unfinished contour
                start = nxt
                note = (f"the controller finished line {program.file_line[done]} (it rests at "
                        f"X{st.status.pos[0]:.2f} Y{st.status.pos[1]:.2f}): resuming at line "
                        f"{program.resume_line(start) if start < len(program) else 'end'}")
        if check:
            st.check_mode(True)
        t0 = time.monotonic()
        pre = modal_at(list(program.commands), start).preamble() if start > 0 else []
        prog = st.stream(program, start, pre, on_progress=on_progress, should_stop=should_stop,
                         should_hold=should_hold)
        if check:
            st.check_mode(False)
        return JobResult(prog, time.monotonic() - t0, info, tuple(warnings), note)
    finally:
        if own:
            port.close()


def run_board(port_url: str, text_lines: list[str], program: Program, *, start_line: int = 1,
              on_progress: Callable[[Progress], None] | None = None, should_stop: Callable[[], bool] | None = None,
              needs: JobNeeds | None = None, source: str = "job", after_restart: int | None = None,
              stall: float = 30.0, on_panel: Callable[[PanelStep], bool] | None = None,
              backend: object | None = None, encoded: LhyJob | None = None,
              should_hold: Callable[[], bool] | None = None) -> JobResult:
    """Stream a job to a Lihuiyu board over USB from file line ``start_line`` (the board
    homes first). The job's machine profile (``needs``) gives the bed, the travel speed and
    the bound of what the board holds. A restart after a crash resumes at the
    recorded line: the board cannot say where it stopped. ``encoded``: the job already
    encoded from ``start_line`` (the caller showed its panel powers), not encoded again."""
    if needs is None or needs.bed is None:
        raise ControllerError(f"{port_url} is a USB laser: its machine profile is needed to place the job on its "
                              "bed (pass --machine lihuiyu-m2nano)")
    start = program.index_at_line(start_line) if start_line > 1 else 0
    job = encoded if encoded is not None and encoded.start == start else \
        encode_job(program, text_lines, needs.bed[1], needs.max_s, needs.rapid, start, source,
                   twitchless=needs.twitchless, board_speed=needs.board_speed)
    note = ("the board cannot say where it stopped: resuming at the recorded line " f"{start_line}"
            if after_restart is not None else "")
    with LhyLink.open(port_url, backend) as link:
        st = BoardStreamer(link, buffer=needs.rx_buffer, stall=stall)
        t0 = time.monotonic()
        prog = st.stream(job, program, on_progress=on_progress, should_stop=should_stop, on_panel=on_panel,
                         should_hold=should_hold)
        info = ControllerInfo(f"Lihuiyu M2-Nano on {port_url}", needs.rx_buffer, 0, {})
        warn = (f"{st.crc_resends} packet(s) resent after a CRC error",) if st.crc_resends else ()
        return JobResult(prog, time.monotonic() - t0, info, warn, note)


def run_queue(q: JobQueue, port_url: str, once: bool = False, on_event: Callable[[str], None] | None = None,
              baud: int = 115200, needs_for: Callable[[str, list[str]], JobNeeds | None] | None = None,
              port: serial.SerialBase | None = None, stop_now: Callable[[], bool] | None = None,
              on_progress: Callable[[int, Progress], None] | None = None) -> int:
    """Stream the port's queued jobs in order; returns how many ran. Holds the device lock.

    needs_for : (machine name, job lines) → what the job asks of the controller (checked
    before it moves), or None; port : the port already open (kept open); stop_now : the
    operator's STOP (checked with the queue's pause and cancel): the job stops at once and
    is marked interrupted with its resume line; on_progress : (job id, progress), live.
    A held job (``queue pause``) waits in place until resumed (GRBL: a feed hold; a USB
    board: its pause); a port whose queue is held (STOP) starts no job."""
    ran = 0
    with q.port_lock(port_url):
        for jid in q.recover():
            if on_event:
                on_event(f"job {jid} was left running by a stopped worker: marked interrupted")
        while True:
            rec = None if q.held(port_url) else q.next_for(port_url)
            if rec is None:
                return ran
            after_crash = rec.after_crash  # the controller may have run on after the last record
            try:
                rec = q.claim(rec.id)
            except QueueError:
                continue
            if on_event:
                on_event(f"job {rec.id} {rec.name}: running")
            text = split_program(q.gcode(rec.id))
            last = [0.0]
            seen = [0.0]
            asked: list[str] = []
            holding = [False]

            def progress(p: Progress, jid: int = rec.id) -> None:
                if on_progress is not None:
                    on_progress(jid, p)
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
                needs = needs_for(rec.machine, text) if needs_for else None
                res = run_gcode(port_url, text, start_line=rec.resume_line, on_progress=progress, baud=baud,
                                source=rec.name, should_stop=should_stop, wait_busy=600.0, needs=needs,
                                after_restart=rec.acked if after_crash else None, port=port,
                                should_hold=should_hold)
                if res.note:
                    q.note(rec.id, res.note)
                    if on_event:
                        on_event(f"job {rec.id} {rec.name}: {res.note}")
            except StreamError as exc:
                p = exc.progress
                q.progress(rec.id, p.acked, p.resume_line, p.resume_contour)
                if asked:
                    why = "stopped by the operator (STOP)" if asked[0] == "interrupted" else f"{asked[0]} while running"
                    q.set_state(rec.id, asked[0], f"{why} ({exc}); resume from line {p.resume_line}")
                else:
                    lost = exc.kind in ("disconnect", "timeout")  # no stop could run: it may have gone on
                    q.set_state(rec.id, "interrupted" if lost or exc.kind in ("aborted", "stalled") else "failed",
                                str(exc), after_crash=int(lost))
                if on_event:
                    on_event(f"job {rec.id} {rec.name}: {exc}")
            except Exception as exc:  # noqa: BLE001 - recorded, then re-raised
                q.set_state(rec.id, "failed", f"{type(exc).__name__}: {exc}")
                raise
            else:
                q.progress(rec.id, rec.lines, len(text) + 1, None)
                q.set_state(rec.id, "done", f"done in {res.seconds:.1f} s")
                if on_event:
                    on_event(f"job {rec.id} {rec.name}: done in {res.seconds:.1f} s")
            ran += 1
            if once:
                return ran
