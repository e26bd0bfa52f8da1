"""A program on a controller: its moves from the state the controller is really in, the
state before any of its commands, and the lines that bring a controller back to that state.

GRBL reads a job from the parser state it is in: the work origin an operator set (``G10
L20``, ``G92``) moves every cut, and a controller left in ``G20`` reads a job that never
says ``G21`` in inches. :func:`placed` works the moves out again from that state (a plain
shift when the program allows it); :func:`restore_lines` is what a resume sends first, so
that command ``k`` runs as it would have in one pass.
"""

from __future__ import annotations

import math
from dataclasses import replace

from drivers.gcode_lines import Move, Program, fmt, words
from drivers.gcode_state import BlockRefused, ParserState, execute_block, motion_points
from sfs_base.errors import InputError
from sfs_base.tol import EDGE_MM

__all__ = ["placed", "state_before", "restore_lines", "check_resume", "executed_through", "origin_text", "off_bed"]

XY = tuple[float, float]


#: the parser state's modal fields that can change a program's moves (the coordinate system
#: in force only moves the origin, which a shift follows)
_MODAL = ("units", "absolute", "motion", "laser", "feed", "s")


def placed(program: Program, state: ParserState, source: str = "job") -> Program:
    """``program`` as a controller in ``state`` runs it: its moves in machine mm from there.
    Raises :class:`InputError` (naming the line) for a block that state makes GRBL refuse."""
    init = program.initial
    if state == init:
        return program
    if program.shifts and all(getattr(state, f) == getattr(init, f) for f in _MODAL if f not in program.sets):
        # the commands up to the first axis word are run again (their moves start where the
        # head is); every move after them is the program's own, shifted with the work origin
        head = _moves_from(program, state, 0, program.first_axis + 1, source)[1]
        a, b = state.work_offset, init.work_offset
        dx, dy = a[0] - b[0], a[1] - b[1]
        rest = [Move((m.start[0] + dx, m.start[1] + dy), (m.end[0] + dx, m.end[1] + dy), m.rapid, m.feed, m.power,
                     m.command) for m in program.moves if m.command > program.first_axis]
        return replace(program, moves=tuple(head + rest), initial=state)
    return replace(program, moves=tuple(_moves_from(program, state, 0, len(program), source)[1]), initial=state)


def _moves_from(program: Program, state: ParserState, lo: int, hi: int, source: str) -> tuple[ParserState, list[Move]]:
    """The state after commands ``lo:hi`` run from ``state``, and their moves."""
    st = state
    found: list[Move] = []
    for k in range(lo, hi):
        cmd = program.commands[k]
        try:
            st, motions = execute_block(st, words(cmd) or [])
        except BlockRefused as exc:
            raise InputError(f"{cmd[:40]!r}: {exc}, read from the controller's state "
                             f"({origin_text(state)})", source=source, obj=f"line {program.file_line[k]}") from None
        for m in motions:
            at = m.start
            for p in motion_points(m):
                found.append(Move(at, p, m.kind == "rapid", m.feed, m.power, k))
                at = p
    return st, found


def state_before(program: Program, index: int) -> ParserState:
    """The parser state in force before command ``index``, from the program's initial state."""
    st = program.initial
    for cmd in program.commands[:index]:
        st, _ = execute_block(st, words(cmd) or [])
    return st


def _near(a: XY, b: XY, tol: float = EDGE_MM) -> bool:
    return abs(a[0] - b[0]) <= tol and abs(a[1] - b[1]) <= tol


#: mm: how far a resumed move may start from the program's own (restore lines write 3 decimals)
RESTORED = 1e-3


def restore_lines(target: ParserState, current: ParserState) -> list[str]:
    """Lines that bring a controller in ``current`` (at rest, the beam off) to ``target``:
    the work offsets the job set, its coordinate system and G92 offset, a dark travel in
    machine coordinates to its position, then its feed, motion mode, laser and air, distance
    mode, units and power. Every number is written in mm (``G21``), the units last."""
    out = ["G21G90"]
    for k, (want, have) in enumerate(zip(target.offsets.wcs, current.offsets.wcs)):
        if not _near(want, have):
            out.append(f"G10L2P{k + 1}X{fmt(want[0])}Y{fmt(want[1])}")
    out.append(f"G{54 + target.wcs}")
    if not _near(current.offsets.g92, (0.0, 0.0)):
        out.append("G92.1")
    out += ["M5S0", f"M{target.coolant}", f"G53G0X{fmt(target.pos[0])}Y{fmt(target.pos[1])}"]
    if not _near(target.offsets.g92, (0.0, 0.0)):
        wx, wy = target.work_pos  # G92 makes the head's work position this: the offset comes back
        out.append(f"G92X{fmt(wx)}Y{fmt(wy)}")
    if target.feed > 0:
        out.append(f"G1F{fmt(target.feed)}")
    # a lone G2/G3 is error:26 and a lone G1 with no feed error:22 (GRBL checks the motion word
    # of a block that moves nothing): an arc's mode comes back as G1, which check_resume checks
    motion = target.motion if target.motion in (0, 80) else 1 if target.feed > 0 else 0
    out.append(f"G{motion}")
    out.append(f"M{target.laser}S0")
    if not target.absolute:
        out.append("G91")
    if target.units == 20:
        out.append("G20")
    out.append(f"S{fmt(target.s)}")
    return out


def check_resume(program: Program, index: int, lines: list[str], current: ParserState) -> int | None:
    """Whether ``lines`` (a resume's restore lines) then commands ``index``… make the moves
    the program makes from command ``index`` on: None if they do, else the first command
    that would move differently (a modal arc continued from an earlier line, say)."""
    st = current
    for cmd in lines:
        st, _ = execute_block(st, words(cmd) or [])
    want = [m for m in program.moves if m.command >= index]
    got: list[Move] = []
    for k in range(index, len(program)):
        try:
            st, motions = execute_block(st, words(program.commands[k]) or [])
        except BlockRefused:
            return k
        for m in motions:
            at = m.start
            for p in motion_points(m):
                got.append(Move(at, p, m.kind == "rapid", m.feed, m.power, k))
                at = p
    for a, b in zip(got, want):
        if a.command != b.command or not (_near(a.start, b.start, RESTORED) and _near(a.end, b.end, RESTORED)) or \
                (a.rapid, a.power) != (b.rapid, b.power) or abs(a.feed - b.feed) > RESTORED:
            return min(a.command, b.command)
    if len(got) != len(want):
        return (got[len(want)] if len(got) > len(want) else want[len(got)]).command
    return None


def executed_through(program: Program, pos: XY, lower: int, tol: float = 0.01) -> int | None:
    """The last command a controller now resting at ``pos`` (machine mm) ran: the first
    command at or after ``lower`` whose last move ends there (the first, so that nothing
    uncut is skipped). None when no command ends there."""
    lower = max(0, lower)
    ms = program.moves
    for i, m in enumerate(ms):
        if m.command < lower or (i + 1 < len(ms) and ms[i + 1].command == m.command):
            continue
        if math.dist(m.end, pos) <= tol:
            return m.command
    return None


def origin_text(state: ParserState) -> str:
    """Where the work origin is, for messages: ``G54 + G92 at X… Y… (machine mm)``."""
    x, y = state.work_offset
    g92 = "" if _near(state.offsets.g92, (0.0, 0.0)) else " + G92"
    return f"work origin G{54 + state.wcs}{g92} at X{x:.3f} Y{y:.3f} machine mm"


def off_bed(program: Program, bed: XY) -> tuple[Move, XY] | None:
    """The first move that leaves a ``bed`` (width, height) mm from machine zero, with the
    point outside; None when every move stays on it."""
    w, h = bed
    for m in program.moves:
        for p in (m.start, m.end):
            if p[0] < -EDGE_MM or p[1] < -EDGE_MM or p[0] > w + EDGE_MM or p[1] > h + EDGE_MM:
                return m, p
    return None
