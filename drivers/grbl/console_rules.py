"""What one line typed at a GRBL console does, and what it needs before it is sent.

Every line is read as GRBL reads it (:mod:`drivers.gcode_state`, from the controller's own
``$G``, ``$#`` and position), not by looking for X or Y letters: ``G28`` moves though it has
no axis word, an arc can leave the bed though its ends are on it, ``G92`` moves nothing but
moves every later job, ``M3 S1000`` with laser mode off fires at rest. A line is refused
(with the reason) when it would leave the bed, fire with laser mode off, or is a thing the
checks cannot follow (probing, startup blocks); otherwise it may need the operator's
confirmation, and the verdict says why.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from drivers.gcode_lines import strip, words
from drivers.gcode_state import BlockRefused, ParserState, execute_block, motion_points
from sfs_base.tol import EDGE_MM

__all__ = ["Verdict", "console_verdict", "jog_verdict"]

XY = tuple[float, float]
_READS = ("$", "$$", "$#", "$G", "$I", "$N", "$C")
_SETTING_WHY = {
    32: "laser mode: with $32=0 GRBL keeps the beam on wherever a move stops, and fires M3 at rest",
    30: "the power scale: every job's S values are read against $30",
    20: "soft limits", 21: "hard limits", 22: "homing", 130: "the X travel", 131: "the Y travel",
    110: "the X top speed", 111: "the Y top speed", 120: "the X acceleration", 121: "the Y acceleration",
}


@dataclass(frozen=True)
class Verdict:
    """What a console line does.

    kind : "read", "setting", "motion", "fires", "offsets", "unlock", "home", "realtime";
    confirm : why it needs the operator's confirmation (empty: it does not);
    refused : why it may not be sent at all, or None; points : machine positions (mm) it
    moves through, bed-checked; moves : whether it needs the machine at rest first
    """

    kind: str
    confirm: tuple[str, ...] = ()
    refused: str | None = None
    points: tuple[XY, ...] = ()
    moves: bool = False


def _off_bed(points: list[XY], bed: tuple[float, float] | None) -> XY | None:
    if bed is None:
        return None
    for x, y in points:
        if not (-EDGE_MM <= x <= bed[0] + EDGE_MM and -EDGE_MM <= y <= bed[1] + EDGE_MM):
            return (x, y)
    return None


def _motion_verdict(line: str, before: ParserState, after: ParserState, pts: list[XY], fired: float,
                    z: bool, laser_mode: bool, bed: tuple[float, float] | None, what: str) -> Verdict:
    off = _off_bed(pts, bed)
    if off is not None and bed is not None:
        return Verdict("motion", refused=f"{line}: it would reach X{off[0]:.3f} Y{off[1]:.3f} (machine), off "
                                         f"the {bed[0]:g} x {bed[1]:g} mm bed", points=tuple(pts), moves=True)
    if after.firing and not laser_mode:
        return Verdict("fires", refused=f"{line}: laser mode is off ($32=0): GRBL would keep the beam on where the "
                                        "move stops, and M3 fires at rest; set $32=1 first", moves=bool(pts))
    confirm = []
    if pts:
        end = pts[-1]
        confirm.append(what.format(f"X{end[0]:.2f} Y{end[1]:.2f} (machine)"))
    elif z:
        confirm.append("moves Z")
    if fired > 0:
        confirm.append(f"fires the beam at S{fired:g}")
    elif after.firing and not before.firing:
        confirm.append(f"arms the beam (M{after.laser} S{after.s:g}): the next feed move fires")
    if after.offsets != before.offsets:
        confirm.append("changes the work offsets: where every later job lands on the bed")
    if after.wcs != before.wcs:
        confirm.append(f"selects the G{54 + after.wcs} work coordinates: where later jobs land on the bed")
    kind = "fires" if fired > 0 or (after.firing and not before.firing) else "motion" if pts or z else \
        "offsets" if confirm else "setting"
    return Verdict(kind, tuple(confirm), None, tuple(pts), moves=bool(pts) or z)


def jog_verdict(body: str, state: ParserState, bed: tuple[float, float] | None) -> Verdict:
    """``$J=`` + ``body``: a jog's own distance mode and units apply to the jog only."""
    ws = words(body)
    if ws is None or any(k not in "GXYZF" for k, _ in ws) or any(k == "G" and v not in (20, 21, 53, 90, 91)
                                                                  for k, v in ws):
        return Verdict("motion", refused=f"$J={body}: a jog takes G20/G21, G90/G91, G53, axis words and F only")
    if not any(k == "F" for k, _ in ws):
        return Verdict("motion", refused=f"$J={body}: a jog needs a feed (F)")
    try:
        after, ms = execute_block(ParserState(state.pos, state.units, state.absolute, 1, 5, 9, 0.0, 0.0, state.wcs,
                                              state.offsets), ws)
    except BlockRefused as exc:
        return Verdict("motion", refused=f"$J={body}: {exc}")
    pts = [p for m in ms for p in motion_points(m)]
    return _motion_verdict(f"$J={body}", state, state, pts, 0.0, any(k == "Z" for k, _ in ws), True, bed,
                           "jogs to {}")


def console_verdict(line: str, state: ParserState, settings: dict[int, float],
                    bed: tuple[float, float] | None) -> Verdict:
    """The verdict on one console line, read against the controller's parser ``state``
    (position and offsets from the controller), its ``settings`` and the machine's ``bed``
    (width, height mm; None: unknown)."""
    raw = line.strip()
    if raw in ("?", "!"):
        return Verdict("realtime")
    if raw == "~":
        return Verdict("realtime", ("resumes the motion held (cycle start)",), moves=True)
    s = strip(line)
    if not s:
        return Verdict("read")
    if any(c in s for c in "?!~\x18"):
        return Verdict("read", refused="real-time characters go alone on a line: ?, !, ~ or Ctrl-X")
    laser_mode = settings.get(32) == 1
    if s.startswith("$"):
        if s in _READS:
            return Verdict("read")
        if s == "$X":
            return Verdict("unlock", ("clears the alarm without homing: the position may be wrong",))
        if s == "$H":
            return Verdict("home", ("homes: the head runs to its limit switches",), moves=True)
        if s.startswith("$J="):
            return jog_verdict(s[3:], state, bed)
        if s == "$SLP":
            return Verdict("setting", ("puts the controller to sleep: a reset wakes it",))
        if s.startswith("$RST="):
            return Verdict("setting", (f"{s} restores defaults: laser mode off ($32=0) and the travel limits among "
                                       "them",))
        if re.fullmatch(r"\$N\d=.*", s):
            return Verdict("setting", refused=f"{s}: startup blocks run at every reset with none of these checks; "
                                              "set them at the controller itself")
        m = re.fullmatch(r"\$(\d+)=([-+]?[\d.]+)", s)
        if m:
            key = int(m.group(1))
            why = _SETTING_WHY.get(key, f"setting ${key}")
            extra = ": the beam would stay on at rest" if key == 32 and float(m.group(2)) == 0 else ""
            return Verdict("setting", (f"changes {why}{extra}",))
        return Verdict("read")  # GRBL answers what it does not know with an error
    ws = words(s)
    if ws is None:
        return Verdict("read", refused=f"{line.strip()[:40]!r} is not G-code words")
    try:
        after, ms = execute_block(state, ws)
    except BlockRefused as exc:
        return Verdict("motion", refused=f"{s}: {exc}")
    pts = [state.pos] + [p for m in ms for p in motion_points(m)] if ms else []
    fired = max((m.power for m in ms if m.kind != "rapid"), default=0.0)
    z = any(k == "Z" for k, _ in ws) and not any(k == "G" and v in (10, 92) for k, v in ws)
    what = "goes to the stored position (G28/G30), {}" if any(k == "G" and v in (28, 30) for k, v in ws) else \
        "moves to {}"
    return _motion_verdict(s, state, after, pts, fired, z, laser_mode, bed, what)
