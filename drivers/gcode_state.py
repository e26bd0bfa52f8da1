"""G-code blocks read as GRBL 1.1 executes them (``gc_execute_line``): the one model of what a
line does that the bed check, the console's rules and the job readers share.

A block is executed in GRBL's order — feed, power, laser, air, dwell, plane, units,
coordinate system, distance mode, then the non-modal command (``G10``, ``G28``/``G30``,
``G92``) or the motion — and every position is kept in *machine* millimetres: ``G20``
inch words are scaled, axis words go through the work offset in force (``G54``–``G59``
plus ``G92``), ``G53`` moves in machine coordinates, ``G92`` and ``G10 L2/L20`` set
offsets and move nothing, ``G28``/``G30`` go through an optional intermediate point to
the stored position. What the laser's toolchain never writes and a bed check cannot
follow (probing, other planes, inverse time, tool offsets) is refused by name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from sfs_base.tol import ZERO

__all__ = ["ARC_TOLERANCE", "arc_points", "MM_PER_INCH", "Offsets", "ParserState", "Motion", "BlockRefused", "execute_block", "motion_points"]

ARC_TOLERANCE = 0.002


def arc_points(start: tuple[float, float], end: tuple[float, float], centre: tuple[float, float],
               clockwise: bool) -> list[tuple[float, float]]:
    """Points along the arc from ``start`` to ``end`` about ``centre`` (G2 clockwise, G3 not),
    ``end`` last, chords within :data:`ARC_TOLERANCE`; a full circle when end is start."""
    cx, cy = centre
    r = math.hypot(start[0] - cx, start[1] - cy)
    a0 = math.atan2(start[1] - cy, start[0] - cx)
    a1 = math.atan2(end[1] - cy, end[0] - cx)
    sweep = (a0 - a1) if clockwise else (a1 - a0)
    sweep %= 2 * math.pi
    if sweep < ZERO:  # GRBL: an arc that ends where it starts is a full circle
        sweep = 2 * math.pi
    step = 2 * math.acos(max(-1.0, 1 - ARC_TOLERANCE / r)) if r > ARC_TOLERANCE else math.pi / 2
    n = max(1, math.ceil(sweep / step))
    sign = -1.0 if clockwise else 1.0
    pts = [(cx + r * math.cos(a0 + sign * sweep * k / n), cy + r * math.sin(a0 + sign * sweep * k / n))
           for k in range(1, n)]
    return pts + [end]


MM_PER_INCH = 25.4
XY = tuple[float, float]


class BlockRefused(ValueError):
    """A block GRBL would refuse, or one this model will not follow (the reason says which)."""


@dataclass(frozen=True)
class Offsets:
    """GRBL's stored coordinate data (what ``$#`` reports), machine mm.

    wcs : the six work offsets G54..G59; g92 : the G92 offset; g28, g30 : stored positions
    """

    wcs: tuple[XY, ...] = ((0.0, 0.0),) * 6
    g92: XY = (0.0, 0.0)
    g28: XY = (0.0, 0.0)
    g30: XY = (0.0, 0.0)


@dataclass(frozen=True)
class ParserState:
    """GRBL's parser state (``gc_state``) as far as an XY laser uses it.

    pos : the parser's position, machine mm (where the last block ends)
    wcs : 0..5 for G54..G59; units : 20 | 21; motion : 0 1 2 3 or 80; laser : 3 4 5
    """

    pos: XY = (0.0, 0.0)
    units: int = 21
    absolute: bool = True
    motion: int = 0
    laser: int = 5
    coolant: int = 9
    feed: float = 0.0  # mm/min
    s: float = 0.0
    wcs: int = 0
    offsets: Offsets = Offsets()

    @property
    def work_offset(self) -> XY:
        """Machine position of the work origin: the work offset in force plus G92's."""
        o, g = self.offsets.wcs[self.wcs], self.offsets.g92
        return (o[0] + g[0], o[1] + g[1])

    @property
    def work_pos(self) -> XY:
        o = self.work_offset
        return (self.pos[0] - o[0], self.pos[1] - o[1])

    @property
    def firing(self) -> bool:
        """Whether a feed move now would fire the beam (M3/M4 with power)."""
        return self.laser in (3, 4) and self.s > 0


@dataclass(frozen=True)
class Motion:
    """One move a block makes, machine mm. kind : "rapid", "feed" or "arc" (``centre`` and
    ``clockwise`` set); power : the S it fires at (0: dark); feed : mm/min"""

    kind: str
    start: XY
    end: XY
    power: float = 0.0
    feed: float = 0.0
    centre: XY | None = None
    clockwise: bool = False


_MODAL_G = {0: "motion", 1: "motion", 2: "motion", 3: "motion", 80: "motion", 17: "plane", 90: "distance",
            91: "distance", 94: "feed mode", 20: "units", 21: "units", 40: "cutter", 49: "tool length",
            54: "wcs", 55: "wcs", 56: "wcs", 57: "wcs", 58: "wcs", 59: "wcs", 61: "path", 91.1: "arc distance"}
_NONMODAL_G = {4: "dwell", 10: "offsets", 28: "G28", 28.1: "G28.1", 30: "G30", 30.1: "G30.1", 53: "G53",
               92: "G92", 92.1: "G92.1"}
_REFUSED_G = {38.2: "probing (G38.x): a laser has no probe", 38.3: "probing (G38.x): a laser has no probe",
              38.4: "probing (G38.x): a laser has no probe", 38.5: "probing (G38.x): a laser has no probe",
              18: "arcs in the XZ plane (G18)", 19: "arcs in the YZ plane (G19)",
              93: "inverse time feed (G93)", 43.1: "tool length offsets (G43.1)"}
_M = {3: "laser", 4: "laser", 5: "laser", 7: "coolant", 8: "coolant", 9: "coolant", 0: "stop", 1: "stop", 2: "stop",
      30: "stop"}


def _evolved(st: ParserState, **changes: Any) -> ParserState:
    """``dataclasses.replace`` without its per-field ``__init__``: a job is ~100,000 blocks
    and replace was a third of the time of reading one (the fields are plain values)."""
    new = object.__new__(ParserState)
    new.__dict__.update(st.__dict__, **changes)
    return new


def _g_value(v: float) -> float:
    return round(v, 1)


def execute_block(state: ParserState, ws: list[tuple[str, float]]) -> tuple[ParserState, list[Motion]]:
    """The state after one block of words (from :func:`~drivers.gcode_lines.words`) and
    the moves it makes. Raises :class:`BlockRefused` for what GRBL refuses (two words of
    one modal group, an unknown command, an arc with no centre) and for what this model
    does not follow (see the module docstring)."""
    gs: list[float] = []
    ms: list[int] = []
    vals: dict[str, float] = {}
    nonmodal = motion_g = None
    wcs: int | None = None
    for letter, v in ws:
        if letter == "G":
            g = _g_value(v)
            kind = _MODAL_G.get(g)
            if kind is None:
                if g in _REFUSED_G:
                    raise BlockRefused(f"G{g:g} is {_REFUSED_G[g]}: not something the laser's checks can follow")
                if g not in _NONMODAL_G:
                    raise BlockRefused(f"G{g:g} is not a command GRBL knows (error:20)")
                nonmodal = g if nonmodal is None else nonmodal
            elif kind == "motion":
                motion_g = g if motion_g is None else motion_g
            elif kind == "wcs":
                wcs = int(g) - 54 if wcs is None else wcs
            gs.append(g)
        elif letter == "M":
            if v not in _M:
                raise BlockRefused(f"M{v:g} is not a command GRBL knows (error:20)")
            ms.append(int(v))
        elif letter == "N":
            continue
        else:
            if letter in vals:
                raise BlockRefused(f"{letter} given twice in one block (error:25)")
            vals[letter] = v
    if len(gs) + len(ms) > 1:
        groups = [_MODAL_G.get(g) or "non-modal" for g in gs] + [_M[m] for m in ms]
        for grp in set(groups):
            if groups.count(grp) > 1:
                raise BlockRefused(f"two commands of the {grp} group in one block (error:21)")

    # the modal changes, gathered and applied at once: a job is ~100,000 blocks, and a
    # dataclasses.replace per word was half the time of reading one
    ch: dict[str, Any] = {}
    units = 20 if 20 in gs else 21 if 21 in gs else state.units
    if units != state.units:
        ch["units"] = units
    scale = MM_PER_INCH if units == 20 else 1.0
    if "F" in vals:
        ch["feed"] = vals["F"] * scale
    if "S" in vals:
        ch["s"] = vals["S"]
    for m in ms:
        if m in (3, 4, 5):
            ch["laser"] = m
        elif m in (7, 8, 9):
            ch["coolant"] = m
        elif m in (0, 1):
            raise BlockRefused(f"M{m} pauses the program until a cycle start: a queued job would wait unattended")
        else:  # M2/M30, program end: GRBL's reset of the modal state
            ch.update(motion=1, absolute=True, wcs=0, laser=5, coolant=9)
    if wcs is not None:
        ch["wcs"] = wcs
    if 90 in gs or 91 in gs:
        ch["absolute"] = 90 in gs
    if motion_g is not None:
        ch["motion"] = int(motion_g)
    st = _evolved(state, **ch) if ch else state

    axes = {k: v * scale for k, v in vals.items() if k == "X" or k == "Y"}
    aimed = st  # GRBL works out an axis target before the non-modal command runs (G92.1 X5: the old offset)
    if nonmodal in (10, 92, 28.1, 30.1, 92.1):
        st = _set_offsets(st, nonmodal, vals, axes)
        if nonmodal in (10, 92):  # they take the axis words; with G28.1, G30.1, G92.1 the words are a move
            return st, []
    if nonmodal in (28, 30):
        stored = st.offsets.g28 if nonmodal == 28 else st.offsets.g30
        moves = []
        at = st.pos
        if axes:
            mid = _target(st, axes, machine=False)
            moves.append(Motion("rapid", at, mid))
            at = mid
        moves.append(Motion("rapid", at, stored))
        return replace(st, pos=stored), [m for m in moves if m.start != m.end]
    if not axes:  # GRBL checks a motion command given in the block even with nothing to move
        if motion_g in (1, 2, 3) and st.feed <= 0:
            raise BlockRefused(f"G{motion_g:g} with no feed rate set (error:22)")
        if motion_g in (2, 3) or (st.motion in (2, 3) and any(k in vals for k in "IJR")):
            raise BlockRefused("an arc needs an X or Y word (error:26)")
        return st, []
    if st.motion == 80:
        raise BlockRefused("axis words with the motion cancelled (G80): error:31")
    if nonmodal == 53 and st.motion not in (0, 1):
        raise BlockRefused("G53 moves only with G0 or G1 (error:34)")
    end = _target(aimed, axes, machine=nonmodal == 53)
    power = st.s if st.motion != 0 and st.laser in (3, 4) else 0.0
    if st.motion in (0, 1):
        out = [] if end == st.pos else [Motion("rapid" if st.motion == 0 else "feed", st.pos, end, power, st.feed)]
        return _evolved(st, pos=end), out
    centre = _arc_centre(st, end, vals, scale)
    return _evolved(st, pos=end), [Motion("arc", st.pos, end, power, st.feed, centre, st.motion == 2)]


def _target(st: ParserState, axes: dict[str, float], machine: bool) -> XY:
    """Where axis words (mm) send the head, machine mm."""
    out = list(st.pos)
    off = (0.0, 0.0) if machine else st.work_offset
    for i, k in enumerate("XY"):
        if k in axes:
            out[i] = axes[k] + off[i] if (st.absolute or machine) else st.pos[i] + axes[k]
    return (out[0], out[1])


def _set_offsets(st: ParserState, g: float, vals: dict[str, float], axes: dict[str, float]) -> ParserState:
    o = st.offsets
    if g == 92.1:
        return replace(st, offsets=replace(o, g92=(0.0, 0.0)))
    if g in (28.1, 30.1):
        return replace(st, offsets=replace(o, g28=st.pos) if g == 28.1 else replace(o, g30=st.pos))
    if g == 92:
        if not axes:
            raise BlockRefused("G92 with no axis words (error:26)")
        g92 = list(o.g92)
        wo = o.wcs[st.wcs]
        for i, k in enumerate("XY"):
            if k in axes:
                g92[i] = st.pos[i] - wo[i] - axes[k]  # the head is now at the given work position
        return replace(st, offsets=replace(o, g92=(g92[0], g92[1])))
    lval, p = vals.get("L"), vals.get("P", 0.0)
    if lval not in (2, 20) or p != int(p) or not 0 <= p <= 6:
        raise BlockRefused("G10 needs L2 or L20 and P0..P6 (error:35, 29)")
    idx = st.wcs if p == 0 else int(p) - 1
    cur = list(o.wcs[idx])
    for i, k in enumerate("XY"):
        if k in axes:
            cur[i] = axes[k] if lval == 2 else st.pos[i] - o.g92[i] - axes[k]
    wcs = list(o.wcs)
    wcs[idx] = (cur[0], cur[1])
    return replace(st, offsets=replace(o, wcs=tuple(wcs)))


def _arc_centre(st: ParserState, end: XY, vals: dict[str, float], scale: float) -> XY:
    start = st.pos
    if "R" in vals:
        r = vals["R"] * scale
        dx, dy = end[0] - start[0], end[1] - start[1]
        d2 = dx * dx + dy * dy
        if d2 == 0:
            raise BlockRefused("an R-form arc cannot be a full circle (error:33)")
        h2 = 4 * r * r - d2
        if h2 < -1e-6 * max(1.0, r * r):
            raise BlockRefused(f"arc radius R{vals['R']:g} is shorter than half the chord (error:33)")
        h = -math.sqrt(max(h2, 0.0)) / math.sqrt(d2)
        if st.motion == 3:
            h = -h
        if r < 0:
            h = -h
        return (start[0] + 0.5 * (dx - dy * h), start[1] + 0.5 * (dy + dx * h))
    if "I" not in vals and "J" not in vals:
        raise BlockRefused("an arc needs I/J or R (error:26)")
    return (start[0] + vals.get("I", 0.0) * scale, start[1] + vals.get("J", 0.0) * scale)


def motion_points(m: Motion) -> list[XY]:
    """Points along a move, its end last (arcs as chords within GRBL's arc tolerance)."""
    if m.kind != "arc" or m.centre is None:
        return [m.end]
    return arc_points(m.start, m.end, m.centre, m.clockwise)
