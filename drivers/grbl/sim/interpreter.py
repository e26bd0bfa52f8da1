"""What the simulated GRBL does with one line: G-code blocks with GRBL 1.1h's modal
groups, checks and error codes (``gcode.c``), turned into planner segments for the engine
in :mod:`drivers.grbl.sim.controller`; ``$`` lines go to :mod:`drivers.grbl.sim.system`. Lines arrive stripped
as GRBL strips them (``gcode_lines.strip``).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Protocol

from drivers.gcode_lines import words
from drivers.grbl.sim.config import SimConfig
from drivers.grbl.sim.motion import Block, Segment
from sfs_base.tol import FLOOR

__all__ = ["Modal", "SimController", "gcode_block"]

MM_PER_INCH = 25.4


@dataclass
class Modal:
    """The simulated parser state (GRBL's ``gc_state``), positions in mm."""

    motion: int = 0  # 0 1 2 3, or 80
    inches: bool = False
    absolute: bool = True
    inverse_time: bool = False
    feed: float = 0.0
    s: float = 0.0
    laser: int = 5
    coolant: int = 9
    wcs: int = 0  # G54 + wcs
    offsets: list[list[float]] = field(default_factory=lambda: [[0.0, 0.0] for _ in range(6)])
    g92: list[float] = field(default_factory=lambda: [0.0, 0.0])
    g28: list[float] = field(default_factory=lambda: [0.0, 0.0])
    g30: list[float] = field(default_factory=lambda: [0.0, 0.0])
    tool: int = 0

    def wco(self) -> tuple[float, float]:
        o = self.offsets[self.wcs]
        return o[0] + self.g92[0], o[1] + self.g92[1]


class SimController(Protocol):
    """What a line's interpreter (here and in :mod:`drivers.grbl.sim.system`) uses of the
    simulated controller, :class:`drivers.grbl.sim.controller.GrblSim`."""

    cfg: SimConfig
    settings: dict[int, float]
    overrides: dict[str, int]
    modal: Modal
    state: str
    alarm: int
    planner: deque[Block]
    rx: bytearray
    reports: int
    reset_after_reply: bool
    stalled: bool
    homing_left: float

    def emit(self, text: str) -> None: ...

    def planned_end(self) -> tuple[float, float]: ...

    def position(self) -> tuple[float, float]: ...

    def queue(self, segs: list[Segment]) -> None: ...

    def home(self) -> None: ...

    def restore_defaults(self, what: str) -> None: ...


_GROUPS = {0: "motion", 1: "motion", 2: "motion", 3: "motion", 38: "motion", 80: "motion", 17: "plane", 18: "plane",
           19: "plane", 90: "distance", 91: "distance", 93: "feedmode", 94: "feedmode", 20: "units", 21: "units",
           40: "cutter", 43: "tlo", 49: "tlo", 54: "wcs", 55: "wcs", 56: "wcs", 57: "wcs", 58: "wcs", 59: "wcs",
           61: "path", 4: "nonmodal", 10: "nonmodal", 28: "nonmodal", 30: "nonmodal", 53: "nonmodal",
           92: "nonmodal"}
_M_GROUPS = {0: "stop", 1: "stop", 2: "stop", 30: "stop", 3: "spindle", 4: "spindle", 5: "spindle", 8: "coolant",
             9: "coolant"}


def gcode_block(sim: SimController, line: str, jog: bool = False) -> tuple[str, list[Segment]]:
    ws = words(line)
    if ws is None:
        return ("error:1" if line and not line[0].isalpha() else "error:2"), []
    md = sim.modal
    if jog:  # the distance mode, units and feed of a jog apply to the jog only
        saved = (md.absolute, md.inches, md.feed)
        md.feed = 0.0
        try:
            return _block(sim, md, ws, jog=True)
        finally:
            md.absolute, md.inches, md.feed = saved
    return _block(sim, md, ws, jog=False)


def _block(sim: SimController, md: Modal, ws: list[tuple[str, float]], jog: bool) -> tuple[str, list[Segment]]:
    groups: set[str] = set()
    vals: dict[str, float] = {}
    motion, nonmodal = None, None
    g53 = False
    for letter, v in ws:
        if letter == "G":
            code, frac = int(v), round((v - int(v)) * 10)
            if frac and not (code in (28, 30, 92) and frac == 1) and not (code == 91 and frac == 1) and code != 38:
                return "error:23" if code not in (43, 61, 59) else "error:20", []
            if code not in _GROUPS:
                return "error:20", []
            grp = _GROUPS[code]
            if grp in groups:
                return "error:21", []
            groups.add(grp)
            if jog and code not in (20, 21, 90, 91, 53):
                return "error:16", []
            if grp == "motion":
                motion = code
            elif grp == "nonmodal":  # G28.1, G30.1 and G92.1 are their own commands
                nonmodal, g53 = (code + frac / 10, g53) if code != 53 else (nonmodal, True)
            elif code == 38:
                return "error:20", []
            else:
                _set_modal(md, code)
        elif letter == "M":
            code = int(v)
            if v != code:
                return "error:23", []
            if code not in _M_GROUPS or jog:
                return ("error:16" if jog else "error:20"), []
            if _M_GROUPS[code] in groups:
                return "error:21", []
            groups.add(_M_GROUPS[code])
            if code in (3, 4, 5):
                md.laser = code
            elif code in (8, 9):
                md.coolant = code
        else:
            if letter not in "FIJKLNPRSTXYZ":
                return "error:20", []
            if letter in vals:
                return "error:25", []
            if letter in "FNPST" and v < 0:
                return "error:4", []
            if letter == "T" and v > 255:
                return "error:38", []
            vals[letter] = v
    if "N" in vals and not (1 <= vals.pop("N") <= 9999999):
        return "error:27", []
    if "F" in vals:
        f = vals.pop("F")
        md.feed = f * (MM_PER_INCH if md.inches and not md.inverse_time else 1.0)
    if "S" in vals:
        md.s = vals.pop("S")
    if "T" in vals:
        md.tool = int(vals.pop("T"))
    axes = {k: vals.pop(k) * (MM_PER_INCH if md.inches else 1.0) for k in "XYZ" if k in vals}
    if nonmodal == 4:
        if "P" not in vals:
            return "error:28", []
        dwell = Segment(sim.planned_end(), 0.0, True, 0.0, dwell=vals.pop("P"))
        return ("error:36", []) if vals else ("ok", [dwell])
    if nonmodal == 10:
        if "L" not in vals or "P" not in vals or not axes:
            return ("error:26" if not axes else "error:28"), []
        lval, p = int(vals.pop("L")), int(vals.pop("P"))
        if lval not in (2, 20) or "R" in vals:
            return "error:20", []
        if not 0 <= p <= 6:
            return "error:29", []
        idx = (p or md.wcs + 1) - 1
        cur = sim.planned_end()
        for i, a in enumerate("XY"):
            if a in axes:
                # L20: WCS = MPos - G92 - the value (grbl's gcode.c): the G92 offset stays as it is
                md.offsets[idx][i] = axes[a] if lval == 2 else cur[i] - md.g92[i] - axes[a]
        return ("error:36", []) if vals else ("ok", [])
    clear_g92 = False
    if nonmodal in (28.1, 30.1, 92.1):  # store the position, or clear G92's offset; axis words are a move
        if nonmodal == 92.1:
            clear_g92 = True  # once the move is aimed: GRBL works out the target first
        else:
            (md.g28 if nonmodal == 28.1 else md.g30)[:] = list(sim.planned_end())
        if not axes:
            md.g92 = [0.0, 0.0] if clear_g92 else md.g92
            return "ok", []
        nonmodal = None
    if nonmodal == 92:
        if not axes:
            return "error:26", []
        cur = sim.planned_end()
        o = md.offsets[md.wcs]
        for i, a in enumerate("XY"):
            if a in axes:
                md.g92[i] = cur[i] - o[i] - axes[a]
        return ("error:36", []) if vals else ("ok", [])
    if motion is not None:
        md.motion = motion
    if nonmodal in (28, 30):
        stored = md.g28 if nonmodal == 28 else md.g30
        segs = []
        if axes:
            segs.append(Segment(_target(sim, md, axes, g53), 0.0, True, 0.0))
        segs.append(Segment((stored[0], stored[1]), 0.0, True, 0.0))
        return "ok", segs
    if jog and (not axes or md.feed <= 0):
        return ("error:22" if axes else "error:26"), []
    if not axes:
        if motion in (1, 2, 3) and md.feed <= 0:
            return "error:22", []
        if motion in (2, 3):
            return "error:26", []
        return ("error:36", []) if vals else ("ok", [])
    if g53 and md.motion not in (0, 1):
        return "error:30", []
    if md.motion == 80:
        return "error:31", []
    end = _target(sim, md, axes, g53)
    if clear_g92:
        md.g92 = [0.0, 0.0]
    if md.motion == 0 and not jog:
        # laser mode ($32=1): G0 never fires; spindle mode: the beam stays at S while M3/M4 is on
        rapid_power = 0.0 if sim.settings[32] or md.laser == 5 else min(md.s, float(sim.settings[30]))
        return (("error:36", []) if vals else
                ("ok", [Segment(end, 0.0, True, rapid_power)]))
    if md.feed <= 0 or (md.inverse_time and motion is not None and "F" not in dict(ws)):
        return "error:22", []
    power = 0.0 if md.laser == 5 else min(md.s, float(sim.settings[30]))
    if md.motion in (0, 1) or jog:
        if vals:
            return "error:36", []
        start = sim.planned_end()
        feed = md.feed * math.dist(start, end) if md.inverse_time and not jog else md.feed
        return "ok", [Segment(end, feed, False, 0.0 if jog else power, jog=jog)]
    start = sim.planned_end()
    pts = _arc(start, end, vals, md, sim.settings[12])
    if isinstance(pts, str):
        return pts, []
    return "ok", [Segment(p, md.feed, False, power) for p in pts]


def _set_modal(md: Modal, code: int) -> None:
    if code in (20, 21):
        md.inches = code == 20
    elif code in (90, 91):
        md.absolute = code == 90
    elif code in (93, 94):
        md.inverse_time = code == 93
    elif 54 <= code <= 59:
        md.wcs = code - 54


def _target(sim: SimController, md: Modal, axes: dict[str, float], g53: bool) -> tuple[float, float]:
    cur = sim.planned_end()
    wco = (0.0, 0.0) if g53 else md.wco()
    out = list(cur)
    for i, a in enumerate("XY"):
        if a in axes:
            out[i] = axes[a] + wco[i] if (md.absolute or g53) else cur[i] + axes[a]
    return out[0], out[1]


def _arc(start: tuple[float, float], end: tuple[float, float], vals: dict[str, float], md: Modal,
         tolerance: float) -> list[tuple[float, float]] | str:
    """GRBL's arc in the XY plane as chord end points (``mc_arc``), or an error."""
    scale = MM_PER_INCH if md.inches else 1.0
    cw = md.motion == 2
    dx, dy = end[0] - start[0], end[1] - start[1]
    if "R" in vals:
        r = vals.pop("R") * scale
        if {"I", "J"} & set(vals):
            return "error:36"
        if dx == 0 and dy == 0:
            return "error:33"
        h2 = 4 * r * r - dx * dx - dy * dy
        if h2 < 0:
            return "error:34"
        h = -math.sqrt(h2) / math.hypot(dx, dy)
        if not cw:
            h = -h
        if r < 0:
            h, r = -h, -r
        ci, cj = 0.5 * (dx - dy * h), 0.5 * (dy + dx * h)
    else:
        if not {"I", "J"} & set(vals):
            return "error:35"
        ci, cj = vals.pop("I", 0.0) * scale, vals.pop("J", 0.0) * scale
        r = math.hypot(ci, cj)
        r_end = math.hypot(dx - ci, dy - cj)
        if abs(r_end - r) > 0.005 and (abs(r_end - r) > 0.5 or abs(r_end - r) > 0.001 * r):
            return "error:33"
    if vals:
        return "error:36"
    cx, cy = start[0] + ci, start[1] + cj
    a0 = math.atan2(start[1] - cy, start[0] - cx)
    a1 = math.atan2(end[1] - cy, end[0] - cx)
    sweep = a1 - a0
    if cw and sweep >= -1e-7:
        sweep -= 2 * math.pi
    elif not cw and sweep <= 1e-7:
        sweep += 2 * math.pi
    n = max(1, int(abs(0.5 * sweep * r) / math.sqrt(max(tolerance * (2 * r - tolerance), FLOOR))))
    pts = [(cx + r * math.cos(a0 + sweep * k / n), cy + r * math.sin(a0 + sweep * k / n)) for k in range(1, n)]
    return pts + [end]
