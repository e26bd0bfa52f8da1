"""The controller's own parser state, as GRBL reports it: ``$G`` (the modal words in force)
and ``$#`` (the work offsets G54–G59, G92's offset, the G28/G30 positions), with the
position from a status report, all in machine millimetres.

A job is read from this state (:func:`drivers.program_state.placed`), as GRBL reads it: a
work origin set at the console (``G10 L20``, ``G92``) moves every cut by that much, and a
controller left in ``G20`` or ``G91`` reads a job that does not set its own units or
distance mode in inches or as increments.
"""

from __future__ import annotations

import re
from dataclasses import replace

from drivers.gcode_state import MM_PER_INCH, Offsets, ParserState
from drivers.grbl.link import GrblLink, Status

__all__ = ["controller_state", "parse_modal", "parse_offsets"]

_OFFSET = re.compile(r"\[(G\d+(?:\.\d)?):([-\d.]+),([-\d.]+)[^\]]*\]")


def parse_modal(lines: list[str]) -> dict[str, float]:
    """``$G``'s ``[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]`` as {group: value}:
    motion, wcs, units, dist, laser, coolant, F, S (the groups an XY laser uses)."""
    modal: dict[str, float] = {}
    groups: dict[float, str] = {0: "motion", 1: "motion", 2: "motion", 3: "motion", 80: "motion", 20: "units", 21: "units",
              90: "dist", 91: "dist"}
    for ln in lines:
        if not ln.startswith("[GC:"):
            continue
        for tok in ln[4:].rstrip("]").split():
            try:
                letter, value = tok[0], float(tok[1:])
            except (IndexError, ValueError):
                continue
            if letter == "G":
                key = groups.get(value, "wcs" if 54 <= value <= 59 else "")
            elif letter == "M":
                key = "laser" if value in (3, 4, 5) else "coolant" if value in (7, 8, 9) else ""
            else:
                key = letter
            if key:
                modal[key] = value
    return modal


def parse_offsets(lines: list[str], scale: float = 1.0) -> Offsets:
    """``$#``'s lines as :class:`Offsets` (``scale``: mm per reported unit)."""
    found: dict[str, tuple[float, float]] = {}
    for ln in lines:
        m = _OFFSET.fullmatch(ln.strip())
        if m:
            found[m.group(1)] = (float(m.group(2)) * scale, float(m.group(3)) * scale)
    zero = (0.0, 0.0)
    return Offsets(tuple(found.get(f"G{54 + k}", zero) for k in range(6)), found.get("G92", zero),
                   found.get("G28", zero), found.get("G30", zero))


def controller_state(link: GrblLink, status: Status, settings: dict[int, float]) -> ParserState:
    """The parser state of the controller on ``link`` (at rest), positioned at ``status``:
    ``$13=1`` reports in inches, ``$10`` without bit 0 reports the work position."""
    modal = parse_modal(link.command("$G"))
    inch = MM_PER_INCH if settings.get(13) == 1 else 1.0
    offsets = parse_offsets(link.command("$#"), inch)
    feed = modal.get("F", 0.0) * inch  # report.c: rates in mm/min unless $13=1, whatever G20/G21 says
    state = ParserState((0.0, 0.0), int(modal.get("units", 21)), modal.get("dist", 90) == 90,
                        int(modal.get("motion", 0)), int(modal.get("laser", 5)), int(modal.get("coolant", 9)),
                        feed, modal.get("S", 0.0), int(modal.get("wcs", 54)) - 54, offsets)
    pos = (status.pos[0] * inch, status.pos[1] * inch)
    if int(settings.get(10, 1)) & 1 == 0:  # $10 bit 0 off: the report gives the work position
        wo = state.work_offset
        pos = (pos[0] + wo[0], pos[1] + wo[1])
    return replace(state, pos=pos)
