"""The job queue on the shop PC: SQLite (WAL) in the user's data folder.

A job keeps a copy of its G-code by content hash (a file edited later cannot change a
queued job), its machine, profile, port, state, progress and an event log. States:
``queued → running → done | failed | cancelled``; ``paused`` and ``interrupted`` wait for
``resume``/``retry``; ``held`` is a running job in feed hold, its worker waiting to resume it
where it stopped. A port's queue can itself be held (the operator's STOP): no job of that
port starts until the operator releases it. Every state change is committed before the next line is sent, so a
crash — even ``kill -9`` — leaves a truthful record: a job found ``running`` whose worker
is gone is marked ``interrupted`` with its progress, ready to resume from where the
controller says it stopped. One worker per device, guarded by an exclusive lock keyed by
the device itself (so ``/dev/ttyUSB0`` and its ``/dev/serial/by-id`` link are one device,
for every user of the PC), released by the OS when the worker dies. The database is
readable by its owner only.
"""

from __future__ import annotations

import builtins
import hashlib
import json
import os
import sqlite3
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from sfs_base.errors import QueueError

__all__ = ["QueueError", "JobRecord", "JobQueue", "default_db", "device_key", "lock_dir", "STATES", "WAITING_FOR_START"]

STATES = ("queued", "running", "held", "paused", "interrupted", "done", "failed", "cancelled")
WAITING_FOR_START = "waiting for Start: the operator starts it"


@dataclass(frozen=True)
class JobRecord:
    """One row of the queue. ``acked`` counts commands; ``resume_line`` is the file line
    to resume from (the start of the contour in progress); times are Unix seconds."""

    id: int
    name: str
    hash: str
    port: str
    machine: str
    profile: str
    state: str
    lines: int
    acked: int
    resume_line: int
    resume_contour: int | None
    message: str
    worker_pid: int | None
    created: float
    updated: float
    after_crash: int = 0  # 1: the worker died or lost the link; the controller may have run on
    position: float = 0.0  # the order its port's jobs run in (ascending)
    origin: str = ""  # "x,y": the work origin (machine mm) the job started at, once it has (GRBL)

    @property
    def work_origin(self) -> tuple[float, float] | None:
        """Where the job's first part was cut from (machine mm): a resume must run there."""
        if not self.origin:
            return None
        x, y = self.origin.split(",")
        return (float(x), float(y))


def default_db() -> Path:
    env = os.environ.get("SFS_CAM_DATA")
    if env:
        return Path(env) / "queue.db"
    if sys.platform == "win32":
        base = Path(os.environ.get("LOCALAPPDATA", Path.home() / "AppData" / "Local"))
    elif sys.platform == "darwin":
        base = Path.home() / "Library" / "Application Support"
    else:
        base = Path(os.environ.get("XDG_DATA_HOME", Path.home() / ".local" / "share"))
    return base / "sfs-cam" / "queue.db"


_SCHEMA = """
CREATE TABLE IF NOT EXISTS blobs (hash TEXT PRIMARY KEY, gcode TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS jobs (
    id INTEGER PRIMARY KEY AUTOINCREMENT, name TEXT NOT NULL, hash TEXT NOT NULL REFERENCES blobs(hash),
    port TEXT NOT NULL, machine TEXT NOT NULL, profile TEXT NOT NULL, state TEXT NOT NULL,
    lines INTEGER NOT NULL DEFAULT 0, acked INTEGER NOT NULL DEFAULT 0, resume_line INTEGER NOT NULL DEFAULT 1,
    resume_contour INTEGER, message TEXT NOT NULL DEFAULT '', worker_pid INTEGER,
    created REAL NOT NULL, updated REAL NOT NULL, after_crash INTEGER NOT NULL DEFAULT 0,
    position REAL NOT NULL DEFAULT 0, origin TEXT NOT NULL DEFAULT '');
CREATE TABLE IF NOT EXISTS events (
    id INTEGER PRIMARY KEY AUTOINCREMENT, job INTEGER NOT NULL REFERENCES jobs(id), time REAL NOT NULL,
    kind TEXT NOT NULL, detail TEXT NOT NULL DEFAULT '');
CREATE TABLE IF NOT EXISTS holds (port TEXT PRIMARY KEY, since REAL NOT NULL, reason TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS details (job INTEGER PRIMARY KEY REFERENCES jobs(id), data TEXT NOT NULL);
"""


def _alive(pid: int | None) -> bool:
    if not pid:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def lock_dir() -> Path:
    """Where device locks live: one folder for every user of the machine, or the folder
    ``SFS_CAM_LOCK_DIR`` names (each test its own, so that tests running side by side on one
    emulated device do not take each other's lock)."""
    given = os.environ.get("SFS_CAM_LOCK_DIR")
    if given:
        d = Path(given)
        d.mkdir(parents=True, exist_ok=True)
        return d
    d = Path(tempfile.gettempdir()) / "sfs-cam-locks"
    if not d.is_dir():
        d.mkdir(exist_ok=True)
        try:
            os.chmod(d, 0o1777)  # shared, like /tmp: each user may only remove their own files
        except OSError:
            pass  # another user made it first: it is theirs to set, and already shared
    return d


def device_key(port: str) -> str:
    """What identifies a port's device: the device node itself (device and inode, through
    every symlink) for a path, the URL text for a URL."""
    if "://" not in port:
        try:
            st = os.stat(port)
            return f"dev-{st.st_dev:x}-{st.st_ino:x}"
        except OSError:
            pass  # not there (yet): the path's text is all there is to go by
    return "url-" + hashlib.sha1(port.encode()).hexdigest()[:16]


class JobQueue:
    """The queue database; every method is one transaction."""

    def __init__(self, path: str | Path | None = None):
        self.path = Path(path) if path else default_db()
        if not self.path.parent.is_dir():
            self.path.parent.mkdir(parents=True, mode=0o700)
        if not self.path.exists():
            os.close(os.open(self.path, os.O_CREAT | os.O_WRONLY, 0o600))  # jobs are the owner's only
        self.db = sqlite3.connect(self.path, timeout=30, isolation_level=None)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=FULL")
        self.db.executescript(_SCHEMA)
        cols = {r[1] for r in self.db.execute("PRAGMA table_info(jobs)")}
        if "after_crash" not in cols:  # a database from before this column
            self.db.execute("ALTER TABLE jobs ADD COLUMN after_crash INTEGER NOT NULL DEFAULT 0")
        if "position" not in cols:  # before jobs could be reordered: the order they were added in
            self.db.execute("ALTER TABLE jobs ADD COLUMN position REAL NOT NULL DEFAULT 0")
            self.db.execute("UPDATE jobs SET position = id")
        if "origin" not in cols:  # before jobs were placed on the controller's work origin
            self.db.execute("ALTER TABLE jobs ADD COLUMN origin TEXT NOT NULL DEFAULT ''")
        self.db.row_factory = sqlite3.Row

    def close(self) -> None:
        self.db.close()

    @contextmanager
    def _tx(self) -> Iterator[sqlite3.Connection]:
        self.db.execute("BEGIN IMMEDIATE")
        try:
            yield self.db
            self.db.execute("COMMIT")
        except BaseException:
            self.db.execute("ROLLBACK")
            raise

    def _event(self, job: int, kind: str, detail: str = "") -> None:
        self.db.execute("INSERT INTO events (job, time, kind, detail) VALUES (?, ?, ?, ?)",
                        (job, time.time(), kind, detail))

    # -- operations -----------------------------------------------------------------
    def add(self, gcode_text: str, name: str, port: str, machine: str = "", profile: str = "", lines: int = 0,
            details: str | None = None, wait_for_start: bool = False) -> int:
        """Queue a job; ``details``: what the console shows of it (JSON text), stored with it;
        ``wait_for_start``: it waits, paused, until the operator starts it (:meth:`resume`)."""
        digest = hashlib.sha256(gcode_text.encode("utf-8")).hexdigest()
        now = time.time()
        with self._tx() as db:
            db.execute("INSERT OR IGNORE INTO blobs (hash, gcode) VALUES (?, ?)", (digest, gcode_text))
            cur = db.execute("INSERT INTO jobs (name, hash, port, machine, profile, state, lines, created, updated) "
                             "VALUES (?, ?, ?, ?, ?, 'queued', ?, ?, ?)",
                             (name, digest, port, machine, profile, lines, now, now))
            assert cur.lastrowid is not None  # an INSERT always has one
            job = cur.lastrowid
            db.execute("UPDATE jobs SET position = ? WHERE id = ?", (job, job))
            if details is not None:
                db.execute("INSERT INTO details (job, data) VALUES (?, ?)", (job, details))
            self._event(job, "queued", name)
            if wait_for_start:  # in the same transaction: no worker can claim it in between
                db.execute("UPDATE jobs SET state = 'paused', message = ? WHERE id = ?", (WAITING_FOR_START, job))
                self._event(job, "paused", WAITING_FOR_START)
        return job

    def get(self, job: int) -> JobRecord:
        row = self.db.execute("SELECT * FROM jobs WHERE id = ?", (job,)).fetchone()
        if row is None:
            raise QueueError(f"no job {job}")
        return JobRecord(**dict(row))

    def gcode(self, job: int) -> str:
        rec = self.get(job)
        return self.db.execute("SELECT gcode FROM blobs WHERE hash = ?", (rec.hash,)).fetchone()[0]

    def list(self) -> list[JobRecord]:
        """Every job, in the order each port runs them."""
        return [JobRecord(**dict(r)) for r in self.db.execute("SELECT * FROM jobs ORDER BY position, id")]

    def _move(self, job: int, step: int) -> None:
        """Swap a waiting job with the waiting job of its port before (-1) or after (+1) it."""
        waiting = ("queued", "paused", "interrupted")
        with self._tx() as db:
            rec = self.get(job)
            if rec.state not in waiting:
                raise QueueError(f"job {job} is {rec.state}: only a waiting job moves in the queue")
            rows = db.execute(f"SELECT id, position FROM jobs WHERE port = ? AND state IN {waiting} "
                              "ORDER BY position, id", (rec.port,)).fetchall()
            k = [r[0] for r in rows].index(job)
            if not 0 <= k + step < len(rows):
                return
            other = rows[k + step]
            db.execute("UPDATE jobs SET position = ? WHERE id = ?", (other[1], job))
            db.execute("UPDATE jobs SET position = ? WHERE id = ?", (rows[k][1], other[0]))
            self._event(job, "moved", "earlier" if step < 0 else "later")

    def up(self, job: int) -> None:
        self._move(job, -1)

    def down(self, job: int) -> None:
        self._move(job, +1)

    def events(self, job: int) -> builtins.list[tuple[float, str, str]]:
        return [(r["time"], r["kind"], r["detail"])
                for r in self.db.execute("SELECT * FROM events WHERE job = ? ORDER BY id", (job,))]

    def set_state(self, job: int, state: str, message: str = "", allowed_from: tuple[str, ...] | None = None,
                  **fields) -> None:
        if state not in STATES:
            raise QueueError(f"unknown state {state}")
        with self._tx() as db:
            rec = self.get(job)
            if allowed_from is not None and rec.state not in allowed_from:
                raise QueueError(f"job {job} is {rec.state}; cannot make it {state}")
            sets = ["state = ?", "updated = ?", "message = ?"] + [f"{k} = ?" for k in fields]
            db.execute(f"UPDATE jobs SET {', '.join(sets)} WHERE id = ?",
                       (state, time.time(), message, *fields.values(), job))
            self._event(job, state, message)

    def progress(self, job: int, acked: int, resume_line: int, resume_contour: int | None) -> None:
        with self._tx() as db:
            db.execute("UPDATE jobs SET acked = ?, resume_line = ?, resume_contour = ?, updated = ? WHERE id = ?",
                       (acked, resume_line, resume_contour, time.time(), job))

    def set_origin(self, job: int, origin: tuple[float, float]) -> None:
        """Record the work origin the job started at (kept until it is retried from the start)."""
        with self._tx() as db:
            db.execute("UPDATE jobs SET origin = ? WHERE id = ? AND origin = ''", (f"{origin[0]!r},{origin[1]!r}", job))

    def cancel(self, job: int) -> None:
        """A running job's worker sees this within a fraction of a second and stops safely."""
        self.set_state(job, "cancelled", "cancelled by the operator",
                       allowed_from=("queued", "running", "held", "paused", "interrupted", "failed"))

    def pause(self, job: int) -> None:
        """A running job goes into feed hold where it is (``held``: its worker keeps it and
        resumes it with ``~``); a queued one waits (``paused``) until resumed."""
        if self.get(job).state == "running":
            self.set_state(job, "held", "feed hold by the operator: resume continues where it stopped",
                           allowed_from=("running",))
        else:
            self.set_state(job, "paused", "paused by the operator", allowed_from=("queued",))

    def resume(self, job: int) -> None:
        """A held job runs on from where it stopped; a paused or interrupted one is queued again."""
        if self.get(job).state == "held":
            self.set_state(job, "running", "resumed from the feed hold", allowed_from=("held",))
        else:
            self.set_state(job, "queued", "resumed", allowed_from=("paused", "interrupted"))

    # -- the port's hold (STOP) ------------------------------------------------------
    def hold(self, port: str, reason: str) -> None:
        """No job of ``port`` starts until :meth:`release` (kept across restarts)."""
        with self._tx() as db:
            db.execute("INSERT OR REPLACE INTO holds (port, since, reason) VALUES (?, ?, ?)", (port, time.time(), reason))

    def release(self, port: str) -> bool:
        """Lift the port's hold; whether there was one."""
        with self._tx() as db:
            return db.execute("DELETE FROM holds WHERE port = ?", (port,)).rowcount > 0

    def held(self, port: str) -> str | None:
        """Why the port's queue is held, or None."""
        row = self.db.execute("SELECT reason FROM holds WHERE port = ?", (port,)).fetchone()
        return row[0] if row else None

    # -- what the console shows of a job, computed once ------------------------------
    def set_details(self, job: int, data: str) -> None:
        """Store what the console shows of a job: a JSON object's text."""
        with self._tx() as db:
            db.execute("INSERT OR REPLACE INTO details (job, data) VALUES (?, ?)", (job, data))

    def details_text(self, job: int) -> str | None:
        row = self.db.execute("SELECT data FROM details WHERE job = ?", (job,)).fetchone()
        return row[0] if row else None

    def retry(self, job: int) -> None:
        self.set_state(job, "queued", "retry from the start", allowed_from=("failed", "interrupted", "cancelled"),
                       acked=0, resume_line=1, resume_contour=None, after_crash=0, origin="")

    def note(self, job: int, text: str) -> None:
        """An event for the job's log that changes nothing else."""
        with self._tx():
            self._event(job, "note", text)

    def recover(self) -> builtins.list[int]:
        """Jobs left ``running`` (or ``held``) by a worker that is gone become ``interrupted``."""
        found = []
        for rec in self.list():
            if rec.state in ("running", "held") and not _alive(rec.worker_pid):
                self.set_state(rec.id, "interrupted",
                               f"worker {rec.worker_pid} stopped; {rec.acked} of {rec.lines} commands acknowledged, "
                               f"resume from line {rec.resume_line}", after_crash=1)
                found.append(rec.id)
        return found

    def next_for(self, port: str) -> JobRecord | None:
        row = self.db.execute("SELECT * FROM jobs WHERE state = 'queued' AND port = ? ORDER BY position, id LIMIT 1",
                              (port,)).fetchone()
        return JobRecord(**dict(row)) if row else None

    def claim(self, job: int) -> JobRecord:
        """queued → running for this process, atomically (nothing runs twice)."""
        with self._tx() as db:
            cur = db.execute("UPDATE jobs SET state = 'running', worker_pid = ?, updated = ?, after_crash = 0 "
                             "WHERE id = ? AND state = 'queued'", (os.getpid(), time.time(), job))
            if cur.rowcount != 1:
                raise QueueError(f"job {job} is no longer queued")
            self._event(job, "running", f"worker {os.getpid()}")
        return self.get(job)

    @contextmanager
    def port_lock(self, port: str) -> Iterator[None]:
        """Exclusive worker lock for a port's device; a second worker gets :class:`QueueError`."""
        lock_path = lock_dir() / f"worker-{device_key(port)}.lock"
        try:
            fh = open(lock_path, "a+")
        except PermissionError:
            fh = open(lock_path, "r")  # another user's lock file: a shared flock still works on it
        try:
            if sys.platform == "win32":  # pragma: no cover
                import msvcrt

                try:
                    msvcrt.locking(fh.fileno(), msvcrt.LK_NBLCK, 1)
                except OSError:
                    raise QueueError(f"another worker is already running for {port}") from None
            else:
                import fcntl

                try:
                    fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    raise QueueError(f"another worker is already running for {port}") from None
            if fh.writable():
                fh.seek(0)
                fh.truncate()
                fh.write(json.dumps({"pid": os.getpid(), "port": port}))
                fh.flush()
            yield
        finally:
            fh.close()
