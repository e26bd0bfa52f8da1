"""The lasers a shop server drives: each one's port kept open, its queue worker, its live state.

The queue (SQLite) stays the one source of truth: a job the page adds is a queue job, and
the worker thread of each laser runs that laser's queued jobs in order as ``sfs-cam queue
run`` does. Between jobs the thread polls the controller's status on the same open port
(reopening a serial port resets many GRBL boards). The operator's commands (home, unlock,
jog, frame, console) go through :mod:`drivers.machine` on that port, only while no job
runs; STOP is honoured at any time: the job's streamer holds, waits for rest, resets and
confirms the beam off, and the job is left interrupted with its resume line. A ``sim://``
laser is a simulator on its own pseudo-terminal, alive as long as the server.
"""

from __future__ import annotations

import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

if TYPE_CHECKING:
    from drivers.grbl import Progress

__all__ = ["LaserState", "Laser", "queue_key"]


def queue_key(name: str, url: str) -> str:
    """The port under which a laser's jobs are queued (a simulator's URL names no device)."""
    return f"sim://{name}" if url.startswith("sim://") else url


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
        from cam.profiles import load_machine
        from drivers.connection import open_port

        self.name, self.url, self.db = name, url, db
        self.profile = load_machine(machine)
        self.key = queue_key(name, url)
        self.sim = None
        device = url
        if url.startswith("sim://"):
            from drivers.pty_sim import PtySim
            from drivers.sim_config import config_from_url

            cfg = config_from_url(url)
            cfg.max_s, cfg.max_feed, cfg.rapid = self.profile.max_s, self.profile.max_feed, self.profile.rapid
            cfg.accel = self.profile.acceleration
            self.sim = PtySim(cfg)
            device = self.sim.device
        self.usb = url.startswith("usb://")  # a Lihuiyu board: opened per job by its streamer, no console
        self.port = None if self.usb else open_port(device, baud=self.profile.baud)
        self.lock = threading.Lock()  # the port: one user at a time
        self.stop_requested = threading.Event()
        self.running = False
        self.view = LaserState(name, url, self.profile.name, bed=(self.profile.bed_width, self.profile.bed_height))
        self._live = _Live()
        self._closing = threading.Event()
        self.thread = threading.Thread(target=self._loop, name=f"laser {name}", daemon=True)
        self.thread.start()

    # the worker -------------------------------------------------------------------------------------
    def _needs(self, machine: str, lines: list[str]) -> object:
        """What a queued job asks of the controller: its own machine profile's, else this laser's."""
        from cam.profiles import load_machine
        from drivers.gcode_lines import read_program

        from .jobfile import needs_of

        p = self.profile if machine in ("", self.profile.name) else load_machine(machine)
        return needs_of(read_program(lines, p.line_length, p.rx_buffer), p)

    def _loop(self) -> None:
        from drivers.jobqueue import JobQueue
        from drivers.worker import run_queue

        q = JobQueue(self.db)
        try:
            while not self._closing.is_set():
                rec = q.next_for(self.key)
                if rec is None:
                    self._poll()
                    self._closing.wait(0.25)
                    continue
                with self.lock:
                    self.running = True
                    self.stop_requested.clear()
                    self._start(rec.id, q.gcode(rec.id))
                    try:
                        run_queue(q, self.key, once=True, port=self.port, needs_for=self._needs,
                                  stop_now=self.stop_requested.is_set, on_progress=self._progress)
                    except Exception as exc:  # noqa: BLE001 - the job is marked failed; the laser goes on
                        self.view.error = f"{type(exc).__name__}: {exc}"
                    finally:
                        self.running = False
                        self.view.job = None
        finally:
            q.close()

    def _start(self, jid: int, text: str) -> None:
        from cam.gcode import estimate_gcode_time
        from drivers.gcode_lines import contour_marker, split_program

        lines = split_program(text)
        contours = sum(1 for ln in lines if contour_marker(ln) is not None)
        try:
            est = estimate_gcode_time(lines, self.profile)
        except Exception:  # noqa: BLE001 - an estimate only
            est = 0.0
        self._live = _Live(time.monotonic(), est, lines)
        v = self.view
        v.job, v.acked, v.executing, v.total, v.elapsed, v.left, v.error = jid, 0, 0, 0, 0.0, est, ""
        v.contour, v.contours = None, contours

    def _progress(self, jid: int, p: Progress) -> None:
        v = self.view
        v.job, v.acked, v.executing, v.total = jid, p.acked, p.executing, p.total
        v.contour = p.resume_contour
        v.state, v.pos = p.state or v.state, p.pos
        v.feed, v.planner_free = p.feed, p.planner_free
        v.elapsed = time.monotonic() - self._live.started
        if p.total:
            v.left = max(0.0, self._live.estimate * (1 - p.acked / p.total))

    def _poll(self) -> None:
        from drivers.grbl_link import GrblLink

        if not self.lock.acquire(blocking=False):
            return
        try:
            if self.usb:
                self._poll_board()
                return
            st = GrblLink(self.port).query_status(0.5)
            v = self.view
            v.state, v.pos, v.feed, v.planner_free, v.error = st.state, st.pos, st.feed, st.planner_free, ""
        except ConnectionError as exc:
            self.view.state, self.view.error = "Disconnected", str(exc)
        finally:
            self.lock.release()

    def _poll_board(self) -> None:
        """A USB board between jobs: open, ask its status, release (it keeps no state to lose)."""
        from drivers.lhy_codes import BUSY, FINISHED, OK, status_name
        from drivers.usb_link import LhyLink
        from sfs.errors import ConnectionFailed

        try:
            with LhyLink.open(self.url) as link:
                code = link.status()
            self.view.state = "Idle" if code in (OK, FINISHED) else "Run" if code == BUSY else status_name(code)
            self.view.error = ""
        except ConnectionFailed as exc:
            self.view.state, self.view.error = "Disconnected", str(exc)

    # the operator -----------------------------------------------------------------------------------
    def stop(self) -> str:
        """STOP: a running job stops at once (GRBL: hold, rest, reset, beam off confirmed; the
        M2-Nano: its abort, beam off once it has finished); an idle machine gets the same stop."""
        if self.running:
            self.stop_requested.set()
            return "stopping the job: feed hold, then a reset once at rest" if not self.usb else \
                "stopping the job: the board's abort, beam off"
        if self.usb:
            return "no job running on the board"
        return self.command(lambda m: m.realtime("\x18"))

    def command(self, fn: Callable[[Any], Any]) -> Any:
        """Run ``fn(machine)`` with the port, refused while a job runs."""
        from drivers.machine import Bed, Machine
        from sfs.errors import ControllerError

        if self.usb:
            raise ControllerError(f"{self.name} is a Lihuiyu M2-Nano: it takes jobs and STOP, no console commands")
        if self.running or not self.lock.acquire(timeout=2.0):
            raise ControllerError(f"{self.name} is running a job: STOP it first")
        try:
            bed = Bed(self.profile.name, self.profile.bed_width, self.profile.bed_height)
            m = Machine(self.url, bed=bed, port=self.port)
            return fn(m)
        finally:
            self.lock.release()

    def close(self) -> None:
        self._closing.set()
        self.stop_requested.set()
        self.thread.join(10)
        if self.port is not None:
            self.port.close()
        if self.sim is not None:
            self.sim.close()
