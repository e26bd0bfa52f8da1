"""G-code lines as GRBL reads them: the project's one reader (and number writer) of lines.

GRBL (``protocol.c``) ends a line at ``\\n`` or ``\\r``, drops every byte up to and
including the space (whitespace and control characters) and ``/``, skips ``( … )`` and
everything after ``;``, and upper-cases the rest; a line longer than its buffer after that
is ``error:11``. A job file is read more strictly than GRBL reads the wire, because a
file that two readers could split differently must not run at all: lines end at ``\\n``
only (a ``\\r`` before it is dropped) and any other control character is refused.

:func:`read_program` checks a job and executes it once with the one model of GRBL's parser
(:mod:`drivers.gcode_state`), from the state a controller starts it in; :func:`moves`
turns bare lines into straight moves with the laser power each one fires at.
"""

from __future__ import annotations

import bisect
import re
from dataclasses import dataclass

from drivers.gcode_state import ARC_TOLERANCE, BlockRefused, ParserState, arc_points, execute_block, motion_points
from sfs_base.errors import InputError

__all__ = ["other_format", "GRBL_LINE", "GRBL_LETTERS", "ARC_TOLERANCE", "Move", "Program", "arc_points", "split_program",
           "strip", "words",
           "contour_marker", "bad_character", "fmt", "moves", "read_program"]

#: characters GRBL 1.1 takes in a line after stripping (LINE_BUFFER_SIZE 80, minus the end)
GRBL_LINE = 79

_WORD = re.compile(r"([A-Z])([-+]?(?:\d+\.?\d*|\.\d+))")
_MARKER = re.compile(r";\s*contour\s+(\d+)\b")


def split_program(text: str) -> list[str]:
    """The lines of a job file: split at ``\\n`` only, one trailing ``\\r`` dropped (CRLF)."""
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return [ln[:-1] if ln.endswith("\r") else ln for ln in lines]


def bad_character(raw: str) -> str | None:
    """Why GRBL could read ``raw`` differently from a file reader, or None.

    Non-ASCII bytes are real-time commands to GRBL; control characters other than a tab
    end a line for one reader and not for another (``\\r``, ``\\x0b``, ``\\x0c``, ``\\x1c``…).
    """
    if raw.isascii() and raw.isprintable():  # 0x20–0x7E only: nearly every line, at C speed
        return None
    for c in raw:
        if ord(c) > 0x7E:
            return f"non-ASCII or DEL character {c!r} (GRBL takes bytes above 0x7F as real-time commands)"
        if ord(c) < 32 and c != "\t":
            return f"control character {c!r} (a line must end at its newline and nowhere else)"
    return None


def strip(raw: str) -> str:
    """What GRBL keeps of a line: no whitespace, control characters, ``/`` or comments,
    upper case."""
    if raw.isascii() and raw.isprintable() and "(" not in raw and ";" not in raw:
        return raw.replace(" ", "").replace("/", "").upper()  # the same, at C speed, for a plain line
    out = []
    paren = False
    for c in raw:
        if paren:
            paren = c != ")"
        elif c == ";":
            break
        elif c == "(":
            paren = True
        elif c <= " " or c == "/":
            continue
        else:
            out.append(c.upper())
    return "".join(out)


def words(line: str) -> list[tuple[str, float]] | None:
    """Letter-value words of a stripped line, or None if it is not only words."""
    found = _WORD.findall(line)
    if "".join(a + b for a, b in found) != line:
        return None
    return [(a, float(b)) for a, b in found]


def contour_marker(raw: str) -> int | None:
    """The contour number of a ``; contour N kind part`` comment line, else None."""
    if not raw.lstrip().startswith(";"):
        return None
    m = _MARKER.search(raw)
    return int(m.group(1)) if m else None


def fmt(v: float) -> str:
    """A coordinate or feed for G-code: at most 3 decimals, no trailing zeros, no ``-0``."""
    s = f"{v:.3f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


@dataclass(frozen=True)
class Move:
    """One straight move: rapid (G0) or feed (G1) with the power it fires at (0: off).

    start, end : (x, y) mm; feed : mm/min; power : S value; command : the index of the
    program's command it belongs to (-1 where it was read from bare lines)
    """

    start: tuple[float, float]
    end: tuple[float, float]
    rapid: bool
    feed: float
    power: float
    command: int = -1


#: mm: the most an arc's chords stray from it (GRBL's own $12 arc tolerance)
def moves(lines: list[str], start: tuple[float, float] = (0.0, 0.0)) -> list[Move]:
    """The straight moves of a program (raw or stripped lines) as GRBL executes it
    (:func:`~drivers.gcode_state.execute_block`: inches scaled, offsets applied, ``G92``
    moving nothing), machine mm from zero offsets at ``start``; arcs as their chords.
    Raises :class:`~drivers.gcode_state.BlockRefused` for a block it cannot follow."""
    st = ParserState(pos=start)
    out: list[Move] = []
    for raw in lines:
        ws = words(strip(raw))
        if not ws:
            continue
        st, ms = execute_block(st, ws)
        for m in ms:
            at = m.start
            for p in motion_points(m):
                out.append(Move(at, p, m.kind == "rapid", m.feed, m.power))
                at = p
    return out


#: the letters GRBL 1.1 accepts in a block (any other is error:20)
GRBL_LETTERS = frozenset("FGIJKLMNPRSTXYZ")


@dataclass(frozen=True)
class Program:
    """A job file read for streaming: what goes on the wire and where it came from.

    commands : stripped lines, as GRBL keeps them (they are sent as they are)
    file_line : 1-based line in the file of each command
    contour : the contour marker in force at each command (None before the first)
    marker_line : contour → 1-based file line of its ``; contour N`` comment
    moves : the straight moves the commands make as GRBL executes them, machine mm (arcs
        as chords), each with its command: worked out once, when the file is read, for
        every check, drawing and estimate after it
    initial : the parser state the moves were worked out from (GRBL's reset state unless
        the program was placed on a controller's, see :func:`drivers.program_state.placed`)
    shifts : whether the moves after command ``first_axis`` follow the work origin by a
        plain shift: no command sets an offset, selects a coordinate system, moves in
        machine coordinates or incrementally, and command ``first_axis`` (the first with an
        axis word) names both X and Y
    sets : the modal fields (``ParserState`` names) the program sets up to ``first_axis``,
        whose value before it does not change its moves
    """

    commands: tuple[str, ...]
    file_line: tuple[int, ...]
    contour: tuple[int | None, ...]
    marker_line: dict[int, int]
    moves: tuple[Move, ...] = ()
    initial: ParserState = ParserState()
    shifts: bool = False
    sets: frozenset[str] = frozenset()
    first_axis: int = -1

    def __len__(self) -> int:
        return len(self.commands)

    def index_at_line(self, line: int) -> int:
        """The first command at or after file line ``line`` (1-based)."""
        return bisect.bisect_left(self.file_line, line)

    def resume_line(self, index: int) -> int:
        """The file line to resume from so that command ``index`` is redone: the marker line
        of its contour (the whole contour is cut again), else its own line."""
        if index >= len(self.commands):
            return (self.file_line[-1] + 1) if self.file_line else 1
        c = self.contour[index]
        return self.marker_line[c] if c is not None else self.file_line[index]


def other_format(lines: list[str]) -> str | None:
    """The kind of file these lines are when they are plainly not G-code (SVG, DXF, JSON,
    OBJ, PDF, ...), judged by how it starts; None otherwise."""
    head = [ln.strip() for ln in lines[:4] if ln.strip()]
    if not head:
        return None
    first = head[0]
    if first.startswith("<"):
        return "SVG" if any("<svg" in ln for ln in lines[:40]) else "XML or HTML"
    if first == "0" and len(head) > 1 and head[1] == "SECTION":
        return "DXF"
    if first.startswith("%PDF"):
        return "PDF"
    if first.startswith(("{", "[")):
        return "JSON"
    if first.split()[0] in ("v", "vn", "vt", "mtllib", "o", "g") or first.startswith("# OBJ"):
        return "an OBJ mesh"
    if first == "ply":
        return "a PLY mesh"
    return None


def read_program(lines: list[str], line_length: int = GRBL_LINE, rx_buffer: int = 128,
                 source: str = "job", initial: ParserState = ParserState()) -> Program:
    """Read and check a job's lines (from :func:`split_program`) before anything is sent.

    Refused, naming the file line: characters GRBL would read differently (see
    :func:`bad_character`), real-time characters in a command, ``$`` system and setting
    commands (the operator's, never a job's: ``$RST=*`` in a job resets the machine),
    commands longer than ``line_length`` after stripping or than the receive buffer,
    anything that is not G-code words GRBL accepts, and blocks the one model of GRBL's
    execution refuses (:func:`~drivers.gcode_state.execute_block`: probing, two words of a
    modal group, an arc with no centre, program pauses ...), executed from ``initial``.
    """
    kind = other_format(lines)
    if kind:
        raise InputError(f"not G-code: it looks like {kind}; send the .gcode files sfs-cam nest writes", source=source)
    commands: list[str] = []
    where: list[int] = []
    contour: list[int | None] = []
    marker_line: dict[int, int] = {}
    current: int | None = None
    found: list[Move] = []

    state = initial
    first_move: list[tuple[str, float]] | None = None
    sets: set[str] = set()
    first_axis = -1
    for n, raw in enumerate(lines, 1):
        obj = f"line {n}"
        why = bad_character(raw)
        if why:
            raise InputError(why, source=source, obj=obj)
        c = contour_marker(raw)
        if c is not None:
            current = c
            marker_line.setdefault(c, n)
        s = strip(raw)
        if not s:
            continue
        if s.startswith("$"):
            raise InputError(f"{s[:20]!r} is a system or setting command: those are the operator's "
                             "(send them at the console), never part of a job", source=source, obj=obj)
        if any(ch in s for ch in "?!~"):
            raise InputError(f"real-time character inside {s[:40]!r}", source=source, obj=obj)
        if len(s) > line_length:
            raise InputError(f"{len(s)} characters after stripping spaces and comments; the controller takes at "
                             f"most {line_length}", source=source, obj=obj)
        if len(s) + 1 > rx_buffer:
            raise InputError(f"{len(s) + 1} bytes never fit the controller's {rx_buffer}-byte receive buffer",
                             source=source, obj=obj)
        ws = words(s)
        if ws is None or any(letter not in GRBL_LETTERS for letter, _ in ws):
            raise InputError(f"not a command GRBL knows: {raw.strip()[:40]!r}", source=source, obj=obj)
        try:
            state, motions = execute_block(state, ws)
        except BlockRefused as exc:
            raise InputError(f"{s[:40]!r}: {exc}", source=source, obj=obj) from None
        if first_move is None:
            sets.update(_SETS.get((letter, v), letter.lower() if letter in "FS" else "") for letter, v in ws)
            if any(letter in "XY" for letter, _ in ws):
                first_move, first_axis = ws, len(commands)
        for m in motions:
            at = m.start
            for p in motion_points(m):
                found.append(Move(at, p, m.kind == "rapid", m.feed, m.power, len(commands)))
                at = p
        commands.append(s)
        where.append(n)
        contour.append(current)
    shifts = (first_move is not None and {"X", "Y"} <= {letter for letter, _ in first_move}
              and _PLACING.search("\n".join(commands[:found[-1].command + 1] if found else ())) is None)
    sets.discard("")
    sets = {"feed" if k == "f" else k for k in sets}
    return Program(tuple(commands), tuple(where), tuple(contour), marker_line, tuple(found), initial, shifts,
                   frozenset(sets), first_axis)


_SETS = {("G", 20.0): "units", ("G", 21.0): "units", ("G", 90.0): "absolute", ("G", 91.0): "absolute",
         **{("G", float(g)): "motion" for g in (0, 1, 2, 3, 80)}, **{("M", float(m)): "laser" for m in (3, 4, 5)},
         **{("M", float(m)): "coolant" for m in (7, 8, 9)}}

#: commands after which a job's moves are not its moves from zero shifted by the work origin:
#: offsets (G10, G92, G92.1), stored positions (G28, G30 and .1), machine moves (G53), a
#: coordinate system chosen (G54-G59), increments (G91), a program end (M2, M30: G54 again)
_PLACING = re.compile(r"G0*(?:10|28|30|53|92|5[4-9]|91)(?![\d])|M0*(?:2|30)(?![\d.])")
