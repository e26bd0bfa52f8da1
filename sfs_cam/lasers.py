"""The lasers a shop server drives: each one's port kept open, its queue worker, its live state.

The queue (SQLite) stays the one source of truth: a job the page adds is a queue job, and
the worker thread of each laser runs that laser's queued jobs in order as ``sfs-cam queue
run`` does. Between jobs the thread polls the controller's status on the same open port
(reopening a serial port resets many GRBL boards); while an operator command holds the
port it only asks (``?``) and the command reads the answers, so the card stays live.

STOP is never refused and never waits for the port: it writes the feed hold itself at
once, holds the laser's queue (kept in the database: no queued job starts until the
operator releases it on the card), and the port's holder — the job's streamer, or the
command, which gives the port up at once — lets the stop run to its end: at rest, reset,
beam off confirmed. What the stop found stays on the card until dismissed. Pausing a job
is a feed hold that ``resume`` ends where it stopped. A ``sim://`` laser is a simulator on
its own pseudo-terminal, alive as long as the server.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

if TYPE_CHECKING:
    from drivers.device import JobNeeds, Progress
    from drivers.gcode_lines import Program
    from drivers.shop.queue import JobQueue, JobRecord

__all__ = ["LaserState", "Laser", "queue_key"]

log = logging.getLogger(__name__)

#: uploads' programs kept for the worker at once (the oldest is read again when it runs)
KEPT_PROGRAMS = 4


def queue_key(name: str, url: str) -> str:
    """The port under which a laser's jobs are queued (a simulator's URL names no device)."""
    from drivers.registry import is_simulated

    return f"sim://{name}" if is_simulated(url) else url


@dataclass
class LaserState:
    """What the page shows of one laser."""

    name: str
    url: str
    machine: str
    state: str = "Unknown"
    pos: tuple[float, float] = (0.0, 0.0)
    feed: float | None = None
    planner_free: int | None = None
    job: int | None = None
    acked: int = 0
    executing: int = 0  # commands the controller has run, from its planner (what the drawing shows cut)
    total: int = 0
    contour: int | None = None  # the contour in progress (its resume point)
    contours: int = 0  # in the job
    elapsed: float = 0.0
    left: float | None = None  # s, from the planner estimate
    error: str = ""
    bed: tuple[float, float] = (0.0, 0.0)
    held: str = ""  # why the queue is held (STOP), until the operator releases it
    notice: str = ""  # what the last STOP or job ending found, until dismissed
    notice_id: int = 0  # counts notices, so the page tells a new one from the same one
    origin: tuple[float, float] = (0.0, 0.0)  # the work origin (machine mm): jobs are cut from there

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class _Live:
    started: float = 0.0
    estimate: float = 0.0
    lines: list[str] = field(default_factory=list)


class Laser:
    """One configured laser: ``NAME=URL`` with its machine profile."""

    def __init__(self, name: str, url: str, db: Path, machine: str = "grbl-1.1-laser"):
        from drivers.grbl.connection import open_port
        from drivers.registry import is_simulated, url_family
        from drivers.shop.queue import JobQueue
        from profiles import load_machine

        self.name, self.url, self.db = name, url, db
        self.profile = load_machine(machine)
        self.key = queue_key(name, url)
        self.sim = None
        device = url
        if is_simulated(url):
            from drivers.grbl.sim.config import config_from_url
            from drivers.grbl.sim.pty import PtySim

            cfg = config_from_url(url)
            cfg.max_s, cfg.max_feed, cfg.rapid = self.profile.max_s, self.profile.max_feed, self.profile.rapid
            cfg.accel = self.profile.acceleration
            self.sim = PtySim(cfg)
            device = self.sim.device
        self.usb = not url_family(url).console  # a Lihuiyu board: opened per job by its streamer, no console
        self.port = None if self.usb else open_port(device, baud=self.profile.baud)
        self.lock = threading.Lock()  # who reads the port: the worker's job, one command, or the stop
        self.halt = threading.Event()  # STOP: the job in progress stops; set until the queue is released
        self._stops = 0  # counts STOPs: a command started before the latest one gives the port up
        self._commanding = False
        self._last_ask = 0.0
        self.running = False
        self.view = LaserState(name, url, self.profile.name, bed=(self.profile.bed_width, self.profile.bed_height))
        q = JobQueue(db)
        try:
            self.view.held = q.held(self.key) or ""
        finally:
            q.close()
        if self.view.held:
            self.halt.set()
        self._live = _Live()
        self._programs: dict[int, Program] = {}  # job id → its upload's reading, until it runs
        self._programs_lock = threading.Lock()
        self._closing = threading.Event()
        self.thread = threading.Thread(target=self._loop, name=f"laser {name}", daemon=True)
        self.thread.start()

    # the worker -------------------------------------------------------------------------------------
    def keep_program(self, job: int, program: Program) -> None:
        """Keep the program an upload was read into, for the worker: a job is read once."""
        with self._programs_lock:
            self._programs[job] = program
            while len(self._programs) > KEPT_PROGRAMS:  # a large sheet's moves are tens of MB
                self._programs.pop(next(iter(self._programs)))

    def _read(self, rec: JobRecord, lines: list[str]) -> tuple[Program, JobNeeds | None]:
        """A queued job's program (kept from its upload, else read now) for its own machine
        profile, else this laser's, and what it asks of the controller."""
        from drivers.gcode_lines import read_program
        from profiles import load_machine

        from .jobfile import needs_of

        p = self.profile if rec.machine in ("", self.profile.name) else load_machine(rec.machine)
        with self._programs_lock:
            program = self._programs.pop(rec.id, None) if p is self.profile else None
        if program is None:
            program = read_program(lines, p.line_length, p.rx_buffer, rec.name)
        return program, needs_of(program, p)

    def _loop(self) -> None:
        from drivers.shop.queue import JobQueue
        from drivers.shop.worker import run_queue

        q = JobQueue(self.db)
        try:
            while not self._closing.is_set():
                held = q.held(self.key)
                self.view.held = held or ""
                rec = None if held else q.next_for(self.key)
                if rec is None:
                    self._poll()
                    self._closing.wait(0.25)
                    continue
                with self.lock:
                    if self.halt.is_set():  # a STOP came in between: its hold is in the database too
                        continue
                    self.running = True
                    self._start(q, rec.id)
                    try:
                        run_queue(q, self.key, once=True, port=self.port, read_job=self._read,
                                  stop_now=self.halt.is_set, on_progress=self._progress)
                    except Exception as exc:  # noqa: BLE001 - the job is marked failed; the laser goes on
                        self.view.error = f"{type(exc).__name__}: {exc}"
                    finally:
                        self.running = False
                        self.view.job = None
                    end = q.get(rec.id)
                    if end.state != "queued":  # (queued: the hold came first and it never started)
                        self.notify(f"job {end.id} {end.name}: {end.state}" + (f": {end.message}" if end.message
                                                                                 else ""))
        finally:
            q.close()

    def notify(self, text: str) -> None:
        """A notice on the laser's card, and in the shop's log."""
        log.info("%s: %s", self.name, text)
        v = self.view
        v.notice, v.notice_id = text, v.notice_id + 1

    def _start(self, q: JobQueue, jid: int) -> None:
        from .job_details import stored_details

        try:
            d = json.loads(stored_details(q, jid, self.profile))
        except Exception:  # noqa: BLE001 - the drawing and estimate only: the worker checks the job itself
            d = {"estimate": 0.0, "contours": 0}
        self._live = _Live(time.monotonic(), d["estimate"], [])
        v = self.view
        v.job, v.acked, v.executing, v.total, v.elapsed, v.left, v.error = jid, 0, 0, 0, 0.0, d["estimate"], ""
        v.contour, v.contours = None, d["contours"]

    def _progress(self, jid: int, p: Progress) -> None:
        v = self.view
        v.job, v.acked, v.executing, v.total = jid, p.acked, p.executing, p.total
        v.contour = p.resume_contour
        v.state, v.pos = p.state or v.state, p.pos
        v.feed, v.planner_free = p.feed, p.planner_free
        v.origin = p.origin if p.origin is not None else v.origin
        v.elapsed = time.monotonic() - self._live.started
        if p.total:
            v.left = max(0.0, self._live.estimate * (1 - p.acked / p.total))

    def _show_status(self, st: Any) -> None:
        v = self.view
        v.state, v.pos, v.feed, v.planner_free = st.state, st.pos, st.feed, st.planner_free
        if st.wco is not None:  # GRBL reports the work offset every few reports and when it changes
            v.origin = st.wco

    def _poll(self) -> None:
        from drivers.grbl.link import GrblLink

        if not self.lock.acquire(blocking=False):
            if self._commanding and time.monotonic() - self._last_ask >= 0.2:
                self._write_now(b"?")  # the command holding the port reads the report (on_status)
                self._last_ask = time.monotonic()
            return
        try:
            if self.port is None:  # a USB board: no console port, its streamer reports
                self._poll_board()
                return
            st = GrblLink(self.port, on_status=self._show_status).query_status(0.5)
            self.view.error = "" if st else self.view.error
        except ConnectionError as exc:
            self.view.state, self.view.error = "Disconnected", str(exc)
        finally:
            self.lock.release()

    def _poll_board(self) -> None:
        """A USB board between jobs: open, ask its status, release (it keeps no state to lose)."""
        from drivers.lihuiyu.codes import BUSY, FINISHED, OK, status_name
        from drivers.lihuiyu.usb import LhyLink
        from sfs_base.errors import ConnectionFailed

        try:
            with LhyLink.open(self.url) as link:
                code = link.status()
            self.view.state = "Idle" if code in (OK, FINISHED) else "Run" if code == BUSY else status_name(code)
            self.view.error = ""
        except ConnectionFailed as exc:
            self.view.state, self.view.error = "Disconnected", str(exc)

    def _write_now(self, data: bytes) -> bool:
        """Real-time bytes straight to the port, whoever holds it (GRBL takes them off the
        wire anywhere, even inside a line)."""
        if self.port is None:
            return False
        try:
            self.port.write(data)
            return True
        except Exception:  # noqa: BLE001 - the stop goes on; its report says what it could not do
            return False

    # the operator -----------------------------------------------------------------------------------
    def stop(self) -> str:
        """STOP, at once, in any state: the queue is held, the feed hold written, and the
        port's holder gives way to the stop (see the module docstring). Returns at once;
        what the stop found comes on the card (``view.notice``)."""
        from drivers.shop.queue import JobQueue

        reason = f"STOP at {time.strftime('%H:%M:%S')}: release the queue to run the next job"
        q = JobQueue(self.db)
        try:
            q.hold(self.key, reason)
        finally:
            q.close()
        self.view.held = reason
        self._stops += 1
        self.halt.set()
        if self.usb:
            return ("stopping the job: the board's abort, beam off" if self.running else "no job running on the "
                    "board") + f"; the queue of {self.name} is held"
        sent = self._write_now(b"!")
        if not self.running:
            threading.Thread(target=self._stop_idle, name=f"stop {self.name}", daemon=True).start()
        return ("feed hold sent" if sent else "the feed hold could not be written: check the machine") + \
            f"; then a reset once at rest, beam off; the queue of {self.name} is held until released"

    def _stop_idle(self) -> None:
        """The rest of a STOP with no job running: once the command in progress (if any) has
        given the port up, hold, rest, reset, beam off confirmed."""
        from drivers.grbl.streamer import GrblStreamer

        if not self.lock.acquire(timeout=15.0):
            if not self.running:  # a job that started anyway stops itself (halt is set)
                self.notify("STOP: feed hold sent, but the port stayed busy: check the machine")
            return
        try:
            assert self.port is not None  # a USB board stops through its streamer (above)
            self.notify(f"STOP: {GrblStreamer(self.port).stop().text()}")
        except Exception as exc:  # noqa: BLE001 - said on the card
            self.notify(f"STOP: the stop could not be completed ({exc}): check the machine")
        finally:
            self.lock.release()

    def release(self) -> bool:
        """The operator releases the queue held by STOP; whether it was held."""
        from drivers.shop.queue import JobQueue

        q = JobQueue(self.db)
        try:
            was = q.release(self.key)
        finally:
            q.close()
        self.halt.clear()
        self.view.held = ""
        return was

    def dismiss(self, notice_id: int) -> None:
        if notice_id == self.view.notice_id:
            self.view.notice = ""

    def command(self, fn: Callable[[Any], Any]) -> Any:
        """Run ``fn(machine)`` with the port, refused while a job runs; a STOP ends it."""
        from drivers.grbl.session import Bed, Machine
        from sfs_base.errors import ControllerError

        if self.usb:
            raise ControllerError(f"{self.name} is a Lihuiyu M2-Nano: it takes jobs and STOP, no console commands")
        if self.running:
            raise ControllerError(f"{self.name} is running a job: STOP it first")
        if not self.lock.acquire(timeout=2.0):
            raise ControllerError(f"{self.name} is busy (a job starting, another command, or a stop): try again")
        stops = self._stops
        self._commanding = True
        try:
            bed = Bed(self.profile.name, self.profile.bed_width, self.profile.bed_height)
            m = Machine(self.url, bed=bed, port=self.port, on_status=self._show_status,
                        interrupted=lambda: self._stops != stops)
            return fn(m)
        finally:
            self._commanding = False
            self.lock.release()

    def close(self) -> None:
        self._closing.set()
        self.halt.set()
        self.thread.join(10)
        if self.port is not None:
            self.port.close()
        if self.sim is not None:
            self.sim.close()
