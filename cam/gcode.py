"""GRBL laser G-code from a toolpath, and its run-time estimate.

Laser mode: ``G21 G90``, ``M4`` (dynamic power: off whenever the head is not moving)
with ``S`` scaled to the machine's ``$30``; ``G0`` for travel, always with ``S0`` so the
beam is off in travel even on a controller left in spindle mode (``$32=0``); ``S0``
through perforation bridges so the head keeps moving; ``M8``/``M9`` for air assist;
``M5`` at the end. ASCII only, every line within the machine's ``line_length``; a comment
line ``; contour N kind part`` before every contour lets a streamer resume there (comments
are stripped before sending). Lines are read back with :mod:`drivers.gcode_lines`.

The estimate follows GRBL's planner: trapezoidal blocks with the machine's acceleration,
junction speeds from the junction deviation, forward and backward passes.
"""

from __future__ import annotations

import numpy as np

from drivers.gcode_lines import Move, bad_character, fmt
from profiles import MachineProfile, MaterialProfile
from sfs_base.errors import InputError
from sfs_base.tol import EDGE_MM, FLOOR

from .prepare import Contour
from .toolpath import Toolpath

__all__ = ["gcode_lines", "motion_time"]

JUNCTION_DEVIATION = 0.01  # mm, GRBL's $11 default


def gcode_lines(tp: Toolpath, material: MaterialProfile, machine: MachineProfile, sheet_size: tuple[float, float],
                title: str = "") -> list[str]:
    """G-code for one sheet. Raises :class:`InputError` when anything leaves the bed."""
    bw, bh = machine.bed_width, machine.bed_height
    if sheet_size[0] > bw + EDGE_MM or sheet_size[1] > bh + EDGE_MM:
        raise InputError(f"a {sheet_size[0]:g} x {sheet_size[1]:g} mm sheet does not fit the "
                         f"{bw:g} x {bh:g} mm bed of {machine.name}")
    for c in tp.contours:
        xy = c.path()[0]
        if xy.min() < -EDGE_MM or xy[:, 0].max() > bw + EDGE_MM or xy[:, 1].max() > bh + EDGE_MM:
            raise InputError(f"a contour of part {c.part} leaves the {bw:g} x {bh:g} mm bed")
    ops = {"cut": material.cut, "perforate": material.perforate, "engrave": material.engrave}
    width = machine.line_length
    out = [f"; sfs-cam job {title}".rstrip()[:width], f"; material {material.name}, machine {machine.name}"[:width],
           "G21 G90 G17", "M5 S0", "G0 X0 Y0", "M4 S0"]
    air = False
    feed_now = None
    for n, c in enumerate(tp.contours):
        op = c.setting or ops[c.op]
        s_val = int(round(op.power / 100.0 * machine.max_s))
        feed = min(op.speed, machine.max_feed)
        want_air = op.air and machine.air_assist
        if want_air != air:
            out.append("M8" if want_air else "M9")
            air = want_air
        out.append(f"; contour {n} {c.kind} {c.part}"[:width])
        if machine.arcs and c.circle is not None and c.segments_off is None:
            for _ in range(op.passes):
                feed_now = _circle_lines(out, c, s_val, feed, feed_now)
            continue
        pts, off = c.path()
        for _ in range(op.passes):
            out.append(f"G0 X{fmt(pts[0, 0])} Y{fmt(pts[0, 1])} S0")
            for k in range(1, len(pts)):
                s_k = 0 if off[k - 1] else s_val
                line = f"G1 X{fmt(pts[k, 0])} Y{fmt(pts[k, 1])} S{s_k}"
                if feed_now != feed:
                    line += f" F{fmt(feed)}"
                    feed_now = feed
                out.append(line)
    if air:
        out.append("M9")
    out += ["M5 S0", "G0 X0 Y0", "M2"]
    for ln in out:
        why = bad_character(ln) or (f"{len(ln)} characters, more than {width}" if len(ln) > width else None)
        if why:
            raise InputError(f"G-code line {ln[:40]!r}: {why}")
    return out


def _circle_lines(out: list[str], c: Contour, s_val: int, feed: float, feed_now: float | None) -> float:
    """A hole as GRBL arcs: to its pierce point with the beam off, the lead-in, the full circle
    (G2 if the ring runs clockwise) back to where it started, then the overcut along it.
    Returns the feed in force."""
    cx, cy, r = c.circle  # type: ignore[misc]
    (x0, y0), a0, clockwise = c.circle_entry()
    g = "G2" if clockwise else "G3"

    def cut(text: str) -> None:
        nonlocal feed_now
        if feed_now != feed:
            text += f" F{fmt(feed)}"
            feed_now = feed
        out.append(text)

    start = c.lead_in if c.lead_in is not None else (x0, y0)
    out.append(f"G0 X{fmt(start[0])} Y{fmt(start[1])} S0")
    if c.lead_in is not None:
        cut(f"G1 X{fmt(x0)} Y{fmt(y0)} S{s_val}")
    cut(f"{g} X{fmt(x0)} Y{fmt(y0)} I{fmt(cx - x0)} J{fmt(cy - y0)} S{s_val}")
    if c.overcut > 0:
        a = a0 + (-1 if clockwise else 1) * min(c.overcut / r, np.pi)
        cut(f"{g} X{fmt(cx + r * np.cos(a))} Y{fmt(cy + r * np.sin(a))} I{fmt(cx - x0)} J{fmt(cy - y0)} S{s_val}")
    return feed_now  # type: ignore[return-value]


def motion_time(moves: list[Move], accel: float, rapid_feed: float,
                junction_deviation: float = JUNCTION_DEVIATION) -> float:
    """Seconds to run ``moves`` under GRBL's planner (accel in mm/s², the same for X and Y,
    as is the rapid rate in mm/min): as planner.c does, each block's rapid rate and
    acceleration are the largest along it that keep both axes within their own (a diagonal
    goes up to √2 faster), a junction's acceleration is limited along the change of
    direction, and rapids join cuts at junction speed (laser mode with M4 does not stop
    between G0 and G1). Full look-ahead; the first block starts and the last ends at rest."""
    if not moves:
        return 0.0
    p0 = np.array([m.start for m in moves])
    p1 = np.array([m.end for m in moves])
    d = p1 - p0
    L = np.linalg.norm(d, axis=1)
    u = d / np.maximum(L, FLOOR)[:, None]
    along = 1.0 / np.maximum(np.abs(u).max(axis=1), FLOOR)  # the axis limits' reach along each block
    a = accel * along
    rapid = np.array([m.rapid for m in moves])
    feed = np.array([max(m.feed, 1.0) for m in moves]) / 60.0
    v = np.where(rapid, rapid_feed / 60.0 * along, feed)
    # junction speed limits between consecutive moves
    cos_t = np.clip(-np.einsum("ij,ij->i", u[:-1], u[1:]), -1.0, 1.0)  # reversed incoming against outgoing
    sin_half = np.sqrt(np.maximum(0.0, 0.5 * (1.0 - cos_t)))
    turn = u[1:] - u[:-1]
    turn_n = np.linalg.norm(turn, axis=1)
    a_j = accel * turn_n / np.maximum(np.abs(turn).max(axis=1), FLOOR)
    with np.errstate(divide="ignore", invalid="ignore"):
        vj = np.sqrt(a_j * junction_deviation * sin_half / np.maximum(1.0 - sin_half, FLOOR))
    vj = np.where(turn_n < FLOOR, np.inf, vj)  # straight on
    vj = np.minimum(vj, np.minimum(v[:-1], v[1:]))
    vj[(L[:-1] <= FLOOR) | (L[1:] <= FLOOR)] = 0.0
    entry = np.concatenate([[0.0], vj, [0.0]])  # speed at each block boundary
    n = len(moves)
    # backward pass: decelerate into every boundary
    for i in range(n - 1, -1, -1):
        entry[i] = min(entry[i], np.sqrt(entry[i + 1] ** 2 + 2 * a[i] * L[i]))
    # forward pass
    for i in range(n):
        entry[i + 1] = min(entry[i + 1], np.sqrt(entry[i] ** 2 + 2 * a[i] * L[i]))
    vi, vo = entry[:-1], entry[1:]
    # trapezoid (or triangle) per block
    acc_d = (v ** 2 - vi ** 2) / (2 * a)
    dec_d = (v ** 2 - vo ** 2) / (2 * a)
    cruise = L - acc_d - dec_d
    t = np.where(cruise >= 0, (v - vi) / a + (v - vo) / a + cruise / np.maximum(v, FLOOR), 0.0)
    tri = cruise < 0
    if tri.any():
        vp = np.sqrt(np.maximum((2 * a[tri] * L[tri] + vi[tri] ** 2 + vo[tri] ** 2) / 2, 0.0))
        t[tri] = (vp - vi[tri]) / a[tri] + (vp - vo[tri]) / a[tri]
    return float(t.sum())
