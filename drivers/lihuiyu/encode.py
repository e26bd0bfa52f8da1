"""A G-code job as Lihuiyu M2-Nano commands: the same moves, in the board's own language.

The job's commands are followed exactly (the cut order, perforation dashes and holes
the G-code has), in board steps: each feed move becomes runs of straight and diagonal
steps within half a step of the line (the board steps one axis or both at once); ``G1``
with power fires the beam (``D``), ``G1 S0`` moves at the cutting speed with it off
(``U``, perforation bridges), ``G0`` leaves the cutting mode for the board's own rapid
move. Every job starts by homing (the board knows no position but its home) and ends
with the board's finish. The board has no power control: the distinct powers the job
asks for are handed to the operator to set on the panel (:class:`PanelStep`), each one
at a packet boundary so that the sender can stop there and ask.

Board frame: X as the job's, Y from the top edge of the bed down (home is top left).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from drivers.device import PanelStep
from drivers.gcode_lines import Program
from drivers.lihuiyu.codes import M_MEASURED, PACKET, PAD, STEP_MM, M, distance, speed_code, speed_of_code
from sfs_base.errors import InputError
from sfs_base.tol import ZERO

__all__ = ["LhyJob", "encode_job", "step_runs", "board_point", "job_point"]

_KIND = re.compile(r";\s*contour\s+\d+\s+(\S+)")


@dataclass(frozen=True)
class LhyJob:
    """A job encoded for the board.

    data : the command bytes, a whole number of 30-byte packets
    command_end : (n,) byte offset at which each command's bytes end (commands before
        ``start`` end at 0)
    seconds : (n,) the board's motion time of each command, s
    panel : the panel powers in order (the first before the job starts)
    start : the first command encoded
    at : (n, 2) where the head is (job frame, mm) once each command has run
    """

    data: bytes
    command_end: np.ndarray
    seconds: np.ndarray
    panel: tuple[PanelStep, ...]
    start: int
    at: np.ndarray

    @property
    def packets(self) -> int:
        return len(self.data) // PACKET

    def acked_through(self, sent_bytes: int) -> int:
        """How many commands are wholly in the first ``sent_bytes`` bytes."""
        return int(np.searchsorted(self.command_end, sent_bytes, side="right"))


def board_point(x: float, y: float, bed_height: float) -> tuple[int, int]:
    """Board steps of a job point (mm)."""
    return int(round(x / STEP_MM)), int(round((bed_height - y) / STEP_MM))


def job_point(bx: float, by: float, bed_height: float) -> tuple[float, float]:
    """A job point (mm) of board steps."""
    return bx * STEP_MM, bed_height - by * STEP_MM


def step_runs(dx: int, dy: int, start: tuple[float, float] = (0.0, 0.0),
              end: tuple[float, float] | None = None) -> list[tuple[bool, int]]:
    """The board's steps from (0, 0) to (dx, dy): runs of (diagonal?, count), along the major
    axis when not diagonal. ``start``, ``end`` : the ends of the true line relative to the
    first step point (default: the step points); every step point is the one nearest the
    true line (within half a step of it across the major axis) where the step grid allows."""
    major, minor = max(abs(dx), abs(dy)), min(abs(dx), abs(dy))
    if major == 0:
        return []
    if minor == 0 or minor == major:
        return [(minor == major, major)]
    end = (float(dx), float(dy)) if end is None else end
    x_major = abs(dx) >= abs(dy)
    su, sv = (1 if dx >= 0 else -1, 1 if dy >= 0 else -1) if x_major else (1 if dy >= 0 else -1, 1 if dx >= 0 else -1)
    a, b = (0, 1) if x_major else (1, 0)
    u0, v0, u1, v1 = start[a] * su, start[b] * sv, end[a] * su, end[b] * sv
    if major < 48:  # short moves, most of a job: plain Python beats numpy's call overhead
        return _short_runs(major, minor, u0, v0, u1, v1)
    k = np.arange(major + 1, dtype=np.int64)
    m = None
    if abs(u1 - u0) > ZERO:
        near = np.floor(v0 + (k - u0) * (v1 - v0) / (u1 - u0) + 0.5).astype(np.int64)
        m = np.clip(near, np.maximum(0, minor - major + k), np.minimum(k, minor))
        if np.any(np.diff(m) < 0) or np.any(np.diff(m) > 1):
            m = None
    if m is None:  # the line between the step points, rounded
        m = (k * minor + major // 2) // major
    diag = np.diff(m) == 1
    cut = np.flatnonzero(diag[1:] != diag[:-1]) + 1
    starts = np.concatenate(([0], cut))
    lengths = np.diff(np.concatenate((starts, [major])))
    return [(bool(d), int(n)) for d, n in zip(diag[starts], lengths)]


def _short_runs(major: int, minor: int, u0: float, v0: float, u1: float, v1: float) -> list[tuple[bool, int]]:
    """:func:`step_runs` for a short move, step by step (the same choice of points)."""
    m = None
    if abs(u1 - u0) > ZERO:
        slope = (v1 - v0) / (u1 - u0)
        m = [min(max(math.floor(v0 + (k - u0) * slope + 0.5), max(0, minor - major + k)), min(k, minor))
             for k in range(major + 1)]
        if any(not 0 <= b - a <= 1 for a, b in zip(m, m[1:])):
            m = None
    if m is None:
        m = [(k * minor + major // 2) // major for k in range(major + 1)]
    runs: list[tuple[bool, int]] = []
    for a, b in zip(m, m[1:]):
        d = b - a == 1
        if runs and runs[-1][0] == d:
            runs[-1] = (d, runs[-1][1] + 1)
        else:
            runs.append((d, 1))
    return runs


class _Writer:
    """The board's mode and the bytes written so far."""

    def __init__(self) -> None:
        self.out = bytearray()
        self.speed: str | None = None  # the speed code of the cutting mode, None in the default mode
        self.left = False
        self.top = False
        self.x_engaged = self.y_engaged = False  # the axes the last direction letter (or M) set stepping
        self.laser = False
        self.pos = (0, 0)
        self.true = (0.0, 0.0)  # the job's point the head stands for, in steps

    def flush(self) -> None:
        """Pad to a packet boundary (only ever in the default mode, where F does nothing)."""
        self.out += bytes([PAD]) * (-len(self.out) % PACKET)

    def default_mode(self) -> None:
        if self.speed is not None:
            self.out += b"@NSE"
            self.speed = None
            self.laser = False

    def home(self) -> None:
        self.default_mode()
        self.flush()  # both P in one packet: that is what makes it a home
        self.out += b"IPP"
        self.flush()
        self.pos, self.true = (0, 0), (0.0, 0.0)

    def x_letter(self, left: bool) -> None:
        self.out += b"T" if left else b"B"
        self.left, self.x_engaged, self.y_engaged = left, True, False

    def y_letter(self, top: bool) -> None:
        self.out += b"L" if top else b"R"
        self.top, self.x_engaged, self.y_engaged = top, False, True

    def rapid(self, true: tuple[float, float]) -> None:
        to = (int(round(true[0])), int(round(true[1])))
        self.true = true
        dx, dy = to[0] - self.pos[0], to[1] - self.pos[1]
        if dx == 0 and dy == 0:
            return
        if self.speed is not None:
            self.jog(dx, dy)
        else:
            self.default_move(dx, dy)
        self.pos = to

    def jog(self, dx: int, dy: int) -> None:
        """A travel inside the cutting mode, as meerk40t jogs by default: ``N``, the move at the
        board's own speed, ``SE`` back into the cutting mode, the directions declared again. The
        cutting mode is horizontal-major here (``S1E`` after an X letter), so ``E`` reverses the X
        direction: meerk40t sets it against the move first, and so do we."""
        self.beam(False)
        x_only = self.x_engaged and not self.y_engaged
        if not (x_only and self.left) and dx >= 0:  # letters only: the directions are declared after
            self.out += b"T"
        if not (x_only and not self.left) and dx <= 0:
            self.out += b"B"
        self.out += b"N"
        if dx:
            self.x_letter(dx < 0)
            self.out += distance(abs(dx))
        if dy:
            self.y_letter(dy < 0)
            self.out += distance(abs(dy))
        self.out += b"SE"
        top, left = self.top, self.left  # what the E flipped, said again: Y then X (X major)
        self.y_letter(top)
        self.x_letter(left)

    def default_move(self, dx: int, dy: int) -> None:
        """A travel in the default mode: ``I``, the move, ``S1P``, and the packet ends."""
        self.default_mode()
        self.out += b"I"
        if dx:
            self.out += (b"T" if dx < 0 else b"B") + distance(abs(dx))
        if dy:
            self.out += (b"L" if dy < 0 else b"R") + distance(abs(dy))
        self.out += b"S1P"
        self.flush()  # as meerk40t does: the packet ends after a default-mode move, never two P in one

    def cutting_mode(self, code: str) -> None:
        if self.speed == code:
            return
        self.default_mode()
        self.out += b"I" + code.encode() + b"N"
        top, left = self.top, self.left
        self.y_letter(top)
        self.x_letter(left)  # X last: the cutting mode is horizontal-major
        self.out += b"S1E"
        self.speed = code
        self.laser = False

    def beam(self, on: bool) -> None:
        if on != self.laser:
            self.out += b"D" if on else b"U"
            self.laser = on

    def line(self, true: tuple[float, float]) -> None:
        to = (int(round(true[0])), int(round(true[1])))
        dx, dy = to[0] - self.pos[0], to[1] - self.pos[1]
        want_left, want_top = dx < 0, dy < 0
        x_major = abs(dx) >= abs(dy)
        rel = ((self.true[0] - self.pos[0], self.true[1] - self.pos[1]),
               (true[0] - self.pos[0], true[1] - self.pos[1]))
        self.true = true
        for diag, n in step_runs(dx, dy, *rel):
            if diag:
                if self.left != want_left:
                    self.x_letter(want_left)
                if self.top != want_top:
                    self.y_letter(want_top)
                self.out += b"M"
                self.x_engaged = self.y_engaged = True
            elif x_major:
                self.x_letter(want_left)
            else:
                self.y_letter(want_top)
            self.out += distance(n)
        self.pos = to

    def finish(self) -> None:
        self.default_mode()
        self.out += b"FNSE"
        self.flush()


def encode_job(program: Program, lines: list[str], bed_height: float, max_s: float, rapid: float,
               start: int = 0, source: str = "job", *, twitchless: bool = False,
               board_speed: str = "measured") -> LhyJob:
    """The board's bytes for ``program`` from command ``start`` (homing first, then a travel
    to where the job is at ``start``, beam off: the board's home is the job's (0, bed height)). ``lines`` are the job file's lines (the
    contour kinds for the panel steps); ``rapid`` mm/min is the board's travel speed, for
    the time per command. ``twitchless``: speed codes in the C form at every speed;
    ``board_speed``: what the times credit a speed code with, "measured" (the board's real
    ≈ 92 % of nominal, meerk40t's measurement) or "nominal". Refuses feeds the board cannot
    run and points off the bed's near edges."""
    if board_speed not in ("measured", "nominal"):
        raise ValueError(f"board_speed is 'measured' or 'nominal', not {board_speed!r}")
    slope = M_MEASURED if board_speed == "measured" else M
    real_feed: dict[str, float] = {}
    kinds: dict[int, str] = {}
    for c, ln in program.marker_line.items():
        found = _KIND.match(lines[ln - 1]) if 0 < ln <= len(lines) else None
        kinds[c] = found.group(1) if found else "contour"
    w = _Writer()
    w.home()
    n = len(program)
    ends = np.zeros(n, dtype=np.int64)
    secs = np.zeros(n, dtype=np.float64)
    at = np.zeros((n, 2), dtype=np.float64)
    panel: list[PanelStep] = []
    panel_kinds: list[set[str]] = []
    moves, k, pos = program.moves, 0, (0.0, 0.0)  # the moves as the file was read (inches, offsets, G92 applied)
    for i in range(n):
        obj = f"line {program.file_line[i]}"
        first = k
        while k < len(moves) and moves[k].command == i:
            k += 1
        before, pos = pos, (moves[k - 1].end if k > first else pos)
        if i < start:
            at[i] = pos
            continue
        here = _steps(before[0], before[1], bed_height, source, obj)
        if w.true != here:  # the head is elsewhere (at home, at the start, on resuming): travel there
            secs[i] += 60.0 * STEP_MM * math.dist(w.true, here) / rapid
            w.rapid(here)
        for m in moves[first:k]:
            fire = not m.rapid and m.power > 0
            if fire:
                power = 100.0 * m.power / max_s
                if not panel or abs(panel[-1].power - power) > ZERO:
                    if panel:  # the operator changes the panel here: the board finishes, the beam off
                        w.finish()
                    panel.append(PanelStep(i, power, (), len(w.out)))
                    panel_kinds.append(set())
                contour = program.contour[i]
                panel_kinds[-1].add(kinds.get(contour, "contour") if contour is not None else "contour")
            end = _steps(m.end[0], m.end[1], bed_height, source, obj)
            length = math.dist(m.start, m.end)
            if m.rapid:
                w.rapid(end)
                secs[i] += 60.0 * length / rapid
            else:
                if m.feed <= 0:
                    raise InputError("a feed move before any F word", source=source, obj=obj)
                code = speed_code(m.feed, source, twitchless)
                if code not in real_feed:
                    real_feed[code] = speed_of_code(code, slope)
                w.cutting_mode(code)
                w.beam(fire)
                w.line(end)
                secs[i] += 60.0 * length / real_feed[code]
        ends[i] = len(w.out)
        at[i] = pos
    w.finish()
    if len(ends):
        ends[-1] = len(w.out)  # the last command is done when the board has finished
    steps = tuple(PanelStep(p.command, p.power, tuple(sorted(k)), p.offset) for p, k in zip(panel, panel_kinds))
    return LhyJob(bytes(w.out), ends, secs, steps, start, at)


def _steps(x: float, y: float, bed_height: float, source: str, obj: str) -> tuple[float, float]:
    """The job point in board steps, unrounded (the writer rounds to the step it goes to)."""
    bx, by = x / STEP_MM, (bed_height - y) / STEP_MM
    if bx < -0.5 or by < -0.5:
        raise InputError(f"X{x:g} Y{y:g} is off the bed (left of its home edge or above its top)", source=source,
                         obj=obj)
    return bx, by
