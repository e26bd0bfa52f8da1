"""What the console shows of a queued job, computed once and kept in the queue database.

The drawing (every move, lit or not, with its command), the box around the cuts, the time
estimate and the contour count take seconds on a large sheet. They are computed when the
job is added (or, for a job added from the command line, the first time it is asked for),
one job at a time, and stored: reading a job never recomputes them, so no number of
clients polling can starve the cut.
"""

from __future__ import annotations

import json
import multiprocessing
import threading
from concurrent.futures import ProcessPoolExecutor
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from drivers.gcode_lines import Program
    from drivers.shop.queue import JobQueue
    from profiles import MachineProfile

__all__ = ["job_details", "stored_details", "checked_job", "checker"]

_ONE_AT_A_TIME = threading.Lock()  # the work is CPU-bound: more threads only take the GIL from the streamer
_CHECKER: ProcessPoolExecutor | None = None


def checker() -> ProcessPoolExecutor:
    """One process that checks and draws uploaded jobs: seconds of CPU on a large sheet,
    which in a thread would hold the GIL against the lasers' streaming threads."""
    global _CHECKER
    if _CHECKER is None:
        _CHECKER = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))
    return _CHECKER


def checked_job(name: str, data: bytes, machine: str) -> tuple[str, list[str], Program, str] | tuple[str, str]:
    """An uploaded file read as a job for ``machine`` (a profile name): ("ok", its lines,
    the program they hold, its details as JSON text) or ("refused", why). Runs in :func:`checker`
    (so it returns plain values, never a project exception)."""
    from drivers.gcode_lines import read_program, split_program
    from profiles import load_machine

    from .jobfile import check_bed

    profile = load_machine(machine)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")  # every byte kept: the reader names the bad one
    try:
        lines = split_program(text)
        program = read_program(lines, profile.line_length, profile.rx_buffer, name)
        if not len(program):
            return ("refused", f"{name}: no commands (an empty job)")
        check_bed(program, profile, name)
        details = job_details(lines, program, profile)
    except ValueError as exc:
        return ("refused", str(exc) if name in str(exc) else f"{name}: {exc}")
    return ("ok", lines, program, json.dumps(details))


def job_details(lines: list[str], program: Program, machine: MachineProfile) -> dict[str, Any]:
    """path : [x0, y0, x1, y1, lit, command index] per move (arcs as chords), machine mm;
    cut_box : [[x0, y0], [x1, y1]] around what fires, or None; estimate : s; contours : count"""
    from cam.gcode import motion_time
    from drivers.gcode_lines import contour_marker

    path = [[round(m.start[0], 3), round(m.start[1], 3), round(m.end[0], 3), round(m.end[1], 3),
             int(not m.rapid and m.power > 0), m.command] for m in program.moves]
    lit_pts = [(x, y) for seg in path if seg[4] for x, y in ((seg[0], seg[1]), (seg[2], seg[3]))]
    box = None
    if lit_pts:
        xs, ys = [p[0] for p in lit_pts], [p[1] for p in lit_pts]
        box = [[min(xs), min(ys)], [max(xs), max(ys)]]
    try:
        estimate = motion_time(list(program.moves), machine.acceleration, machine.rapid)
    except ValueError:
        estimate = 0.0
    return {"path": path, "cut_box": box, "estimate": estimate,
            "contours": sum(1 for ln in lines if contour_marker(ln) is not None), "commands": len(program)}


def stored_details(q: JobQueue, jid: int, machine: MachineProfile) -> str:
    """The job's details from the database as JSON text (served as they are); computed and
    stored first if they are not there."""
    from drivers.gcode_lines import read_program, split_program

    found = q.details_text(jid)
    if found is None:
        with _ONE_AT_A_TIME:
            found = q.details_text(jid)
            if found is None:
                lines = split_program(q.gcode(jid))
                found = json.dumps(job_details(lines, read_program(lines, machine.line_length, machine.rx_buffer),
                                               machine))
                q.set_details(jid, found)
    return found
