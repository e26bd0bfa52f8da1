"""Calibration coupons: small test plates a shop cuts to set a material profile's numbers
from measurement instead of from the profile's starting points.

- ``power``: a grid of squares, one (power, speed) pair each (columns of power, rows of
  speed round the profile's ``[cut]``), each engraved with its own values, in a plate cut
  last at the profile's setting. Read it as: the fastest speed and lowest power whose
  square drops free (plus a margin) is the ``[cut]`` setting.
- ``kerf``: a comb of ``n`` strips cut on nominal lines (no kerf compensation) and a row of
  screw-fit holes at the fastener's diameter and ±0.1/0.2 mm (compensated with the
  profile's kerf). Push the strips together and measure their total width L: the kerf is
  (W − L) / n, every strip having lost half a kerf on each side.
- ``perforation``: strips with one perforated fold across the middle, valley and mountain
  rows, densities round the profile's. Fold each to 90° by hand: the lowest density that
  folds cleanly, on the crease, without tearing, is the profile's ``density``.

Every cell's values are engraved on it and written to the coupon's JSON, so the piece in
the hand and the file agree. The engraving runs first (nothing has moved yet), each cell is
finished before the plate round it is cut, and on a machine whose power is set on its
panel the power grid is cut column by column (one panel setting per column).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from shapely.geometry import box

from drivers.gcode_lines import read_program
from profiles import MachineProfile, MaterialProfile, Operation
from sfs_base.errors import InputError
from sfs_base.record import Record

from .gcode import gcode_lines, motion_time
from .job import SheetJob
from .nesting import NestedSheet
from .parts import CamFold, CamLabel, CamPart
from .placement import Placement
from .prepare import Contour, hole_contour, prepare_part
from .toolpath import Toolpath, order_cuts, power_passes, travel_length, travel_lower_bound

__all__ = ["COUPON_KINDS", "CouponCell", "Coupon", "power_steps", "speed_steps", "density_steps", "power_coupon",
           "kerf_coupon", "perforation_coupon", "make_coupon", "coupon_sheet"]

COUPON_KINDS = ("power", "kerf", "perforation")
SQUARE = 12.0  # mm: a power cell, room for two engraved lines
BORDER = 6.0  # mm of plate round the cells
TITLE = 7.0  # mm: the band the coupon's title is engraved in
TEXT = 2.2  # mm: engraved cell values
COMB_WIDTH, COMB_STRIPS, COMB_HEIGHT = 50.0, 10, 20.0  # mm, strips, mm: the kerf comb
FIT_STEPS = (-0.2, -0.1, 0.0, 0.1, 0.2)  # mm on the fastener's hole: the screw-fit row
STRIP = (20.0, 60.0)  # mm: a perforation strip, its fold across the middle


@dataclass(frozen=True)
class CouponCell(Record):
    """One test piece of a coupon: its id (also engraved), what it tests, its values and
    its centre on the coupon's sheet (mm)."""

    id: str
    test: str  # "cut" | "kerf comb" | "screw fit" | "valley" | "mountain"
    values: dict[str, float]
    centre: list[float]


@dataclass(frozen=True)
class Coupon:
    """A coupon's contours in cutting order, on a sheet of ``size`` mm, with its cells and
    how to read it."""

    kind: str
    title: str
    size: tuple[float, float]
    contours: tuple[Contour, ...]
    cells: tuple[CouponCell, ...]
    reading: str
    #: contour groups per part and which part sits inside which, when the cut order is
    #: left to :func:`cam.toolpath.order_cuts` (empty: ``contours`` is the order)
    groups: tuple[tuple[Contour, ...], ...] = ()


def _steps(value: float, factors: tuple[float, ...], lo: float, hi: float, nd: int) -> list[float]:
    return sorted({round(min(max(value * f, lo), hi), nd) for f in factors})


def power_steps(material: MaterialProfile) -> list[float]:
    """Cut powers (%) round the profile's: 60 to 140 % of it, within 1–100 %."""
    return _steps(material.cut.power, (0.6, 0.8, 1.0, 1.2, 1.4), 1.0, 100.0, 0)


def speed_steps(material: MaterialProfile, machine: MachineProfile) -> list[float]:
    """Cut speeds (mm/min) round the profile's: half to twice it, within the machine's feeds."""
    lo = max(machine.min_feed, 1.0)
    return _steps(material.cut.speed, (0.5, 0.7, 1.0, 1.4, 2.0), lo, machine.max_feed, 0)


def density_steps(material: MaterialProfile, fold: str) -> list[float]:
    """Perforation densities round the profile's (±0.1, ±0.2) that leave bridges and slots
    the kerf can make."""
    perf = getattr(material, fold)
    out = []
    for d in sorted({round(perf.density + s, 2) for s in (-0.2, -0.1, 0.0, 0.1, 0.2)}):
        p = replace(perf, density=d)
        if 0.05 <= d <= 0.95 and p.bridge >= material.kerf and p.slot > material.kerf:
            out.append(d)
    return out


def _label(text: str, x: float, y: float, height: float = TEXT) -> CamLabel:
    return CamLabel(text, np.array([x, y]), height)


def _prepared(part: CamPart, material: MaterialProfile) -> tuple[Contour, ...]:
    try:
        return prepare_part(part, material).contours
    except InputError as exc:
        raise InputError(exc.reason, obj=f"coupon piece {part.id}") from None


def _coupon_material(material: MaterialProfile) -> MaterialProfile:
    # no tabs (a cell must drop free to be judged), no lead-ins
    return replace(material, tabs=0, lead_in=0.0)


def power_coupon(material: MaterialProfile, machine: MachineProfile, powers: list[float] | None = None,
                 speeds: list[float] | None = None, origin: tuple[float, float] = (0.0, 0.0)) -> Coupon:
    """The power/speed grid (see the module docstring); ``origin`` is the plate's corner."""
    m = _coupon_material(material)
    powers = sorted(powers or power_steps(m))
    speeds = sorted(speeds or speed_steps(m, machine))
    for s in speeds:
        if not max(machine.min_feed, 1.0) <= s <= machine.max_feed:
            raise InputError(f"speed {s:g} mm/min is outside the {machine.min_feed:g}–{machine.max_feed:g} mm/min "
                             f"{machine.name} runs", obj="power coupon")
    for p in powers:
        if not 0 < p <= 100:
            raise InputError(f"power {p:g} % is outside (0, 100]", obj="power coupon")
    pitch = SQUARE + max(3.0, material.sheet.gap)
    ox, oy = origin
    w = 2 * BORDER + len(powers) * pitch - (pitch - SQUARE)
    h = 2 * BORDER + TITLE + len(speeds) * pitch - (pitch - SQUARE)
    title = f"CUT P% F mm/min x{m.cut.passes} {m.name}"[:48]
    plate_poly = box(ox, oy, ox + w, oy + h)
    cells: list[CouponCell] = []
    engraved: list[Contour] = []
    cuts: list[Contour] = []
    for i, p in enumerate(powers):
        for s in (speeds if i % 2 == 0 else speeds[::-1]):  # snake: less travel
            x0 = ox + BORDER + i * pitch
            y0 = oy + BORDER + speeds.index(s) * pitch
            cid = f"P{p:g}F{s:g}"
            piece = CamPart(cid, box(x0, y0, x0 + SQUARE, y0 + SQUARE), (), np.zeros((0, 2)),
                            (_label(f"{p:g}%", x0 + SQUARE / 2, y0 + 0.68 * SQUARE),
                             _label(f"F{s:g}", x0 + SQUARE / 2, y0 + 0.3 * SQUARE)))
            setting = Operation(p, s, m.cut.passes, m.cut.air)
            for c in _prepared(piece, m):
                if c.kind == "engrave":
                    engraved.append(c)
                else:
                    cuts.append(replace(c, setting=setting))
            cells.append(CouponCell(cid, "cut", {"power": p, "speed": s, "passes": m.cut.passes},
                                    [x0 + SQUARE / 2, y0 + SQUARE / 2]))
    head = CamPart("plate", plate_poly, (), np.zeros((0, 2)), (_label(title, ox + w / 2, oy + h - TITLE / 2 - 1, 2.5),))
    plate = _prepared(head, m)
    engraved += [c for c in plate if c.kind == "engrave"]
    cuts += [c for c in plate if c.kind != "engrave"]
    reading = ("For each speed, find the lowest power whose square dropped free without a push; take the fastest "
               "clean pair with about 10 % more power as the profile's [cut] power and speed.")
    return Coupon("power", title, (w + 2 * ox, h + 2 * oy), tuple(engraved + cuts), tuple(cells), reading)


def kerf_coupon(material: MaterialProfile, machine: MachineProfile, origin: tuple[float, float] = (0.0, 0.0)) -> Coupon:
    """The kerf comb and the screw-fit row (see the module docstring)."""
    m = _coupon_material(material)
    ox, oy = origin
    pitch = COMB_WIDTH / COMB_STRIPS
    # the comb: nominal lines, the beam centred on them (kerf 0 here on purpose)
    nominal = replace(m, kerf=0.0)
    comb_poly = box(ox, oy, ox + COMB_WIDTH, oy + COMB_HEIGHT)
    labels = tuple(_label(str(k + 1), ox + (k + 0.5) * pitch, oy + COMB_HEIGHT / 2, min(TEXT, 0.5 * pitch))
                   for k in range(COMB_STRIPS))
    comb = [c for c in _prepared(CamPart("comb", comb_poly, (), np.zeros((0, 2)), labels), nominal)]
    comb += [Contour("cutout", np.array([[ox + k * pitch, oy], [ox + k * pitch, oy + COMB_HEIGHT]]), False, "comb")
             for k in range(1, COMB_STRIPS)]
    cells = [CouponCell("comb", "kerf comb", {"width_mm": COMB_WIDTH, "strips": COMB_STRIPS},
                        [ox + COMB_WIDTH / 2, oy + COMB_HEIGHT / 2])]
    # the fit plate above it, cut as the parts are: holes and outline kerf-compensated
    d0 = m.fastener.hole
    step = max(d0 + 5.0, 9.0)
    fy = oy + COMB_HEIGHT + max(3.0, m.sheet.gap)
    fw, fh = max(COMB_WIDTH, len(FIT_STEPS) * step + 2), 2 * step + TITLE
    fx = ox + (fw - len(FIT_STEPS) * step) / 2  # the row centred on the plate
    plate = CamPart("fit", box(ox, fy, ox + fw, fy + fh), (), np.zeros((0, 2)),
                    tuple(_label(f"{d0 + s:.1f}", fx + (k + 0.5) * step, fy + 0.45 * step)
                          for k, s in enumerate(FIT_STEPS))
                    + (_label(f"kerf=({COMB_WIDTH:g}-L)/{COMB_STRIPS}", ox + fw / 2, fy + fh - TITLE / 2 - 1, 2.5),))
    fit = list(_prepared(plate, m))
    for k, s in enumerate(FIT_STEPS):
        centre = np.array([fx + (k + 0.5) * step, fy + 1.2 * step])
        fit.append(hole_contour(centre, d0 + s, m.kerf, "fit", m.overcut))
        cells.append(CouponCell(f"fit{k + 1}", "screw fit", {"diameter_mm": round(d0 + s, 3), "kerf_mm": m.kerf},
                                centre.tolist()))
    reading = (f"Push the {COMB_STRIPS} comb strips together and measure their width L (mm): the kerf is "
               f"({COMB_WIDTH:g} - L) / {COMB_STRIPS}. With that kerf in the profile, the {m.fastener.name} screw "
               f"should pass the {d0:g} mm hole of the fit row and not the smaller ones.")
    size = (max(COMB_WIDTH, fw) + 2 * ox, fy + fh + oy)
    return Coupon("kerf", "kerf", size, (), tuple(cells), reading, groups=(tuple(comb), tuple(fit)))


def perforation_coupon(material: MaterialProfile, machine: MachineProfile, densities: list[float] | None = None,
                       origin: tuple[float, float] = (0.0, 0.0)) -> Coupon:
    """Valley and mountain strips with densities round the profile's (see the module docstring)."""
    m = _coupon_material(material)
    ox, oy = origin
    sw, sl = STRIP
    gap = max(3.0, m.sheet.gap)
    groups, cells = [], []
    for row, fold in enumerate(("valley", "mountain")):
        perf = getattr(m, fold)
        ds = sorted(densities) if densities else density_steps(m, fold)
        if not ds:
            raise InputError(f"no density gives bridges and slots the {m.kerf:g} mm kerf can make", obj=f"{fold} folds")
        for k, d in enumerate(ds):
            variant = replace(m, **{fold: replace(perf, density=d)})
            x0, y0 = ox + k * (sw + gap), oy + row * (sl + gap)
            cid = f"{fold[0].upper()}{round(100 * d):d}"
            fold_line = CamFold(fold, np.array([[x0 - 1.0, y0 + sl / 2], [x0 + sw + 1.0, y0 + sl / 2]]))
            piece = CamPart(cid, box(x0, y0, x0 + sw, y0 + sl), (fold_line,), np.zeros((0, 2)),
                            (_label(f"{fold[0].upper()} {round(100 * d):d}%", x0 + sw / 2, y0 + 0.75 * sl),
                             _label(f"p{perf.period:g}", x0 + sw / 2, y0 + 0.25 * sl)))
            try:
                groups.append(prepare_part(piece, variant).contours)
            except InputError as exc:
                raise InputError(exc.reason, obj=f"perforation strip {cid}") from None
            cells.append(CouponCell(cid, fold, {"density": d, "period": perf.period, "dash_width": perf.dash_width},
                                    [x0 + sw / 2, y0 + sl / 2]))
    n = max(sum(c.test == f for c in cells) for f in ("valley", "mountain"))
    size = (n * (sw + gap) - gap + 2 * ox, 2 * sl + gap + 2 * oy)
    reading = ("Fold each strip to 90 degrees along its line (valley strips away from the engraving, mountain strips "
               "towards it): the lowest density that folds on the line, without tearing or springing open, is the "
               "profile's [perforation.valley] / [perforation.mountain] density.")
    return Coupon("perforation", "perforation", size, (), tuple(cells), reading, groups=tuple(map(tuple, groups)))


def make_coupon(kind: str, material: MaterialProfile, machine: MachineProfile, **values: Any) -> Coupon:
    """The coupon ``kind`` (one of :data:`COUPON_KINDS`) at the sheet's margin from the origin."""
    at = (material.sheet.margin, material.sheet.margin)
    if kind == "power":
        return power_coupon(material, machine, values.get("powers"), values.get("speeds"), origin=at)
    if kind == "kerf":
        return kerf_coupon(material, machine, origin=at)
    if kind == "perforation":
        return perforation_coupon(material, machine, values.get("densities"), origin=at)
    raise InputError(f"unknown coupon {kind!r}: choose {', '.join(COUPON_KINDS)}")


def coupon_sheet(coupon: Coupon, material: MaterialProfile, machine: MachineProfile) -> SheetJob:
    """The coupon as a sheet job: cut order, G-code, its program and estimate."""
    w, h = coupon.size
    if coupon.groups:
        tp = order_cuts([list(g) for g in coupon.groups])
        if not machine.power_control:
            tp = power_passes(tp, {op: getattr(material, op).power for op in ("cut", "perforate", "engrave")})
    else:
        seq = list(coupon.contours)
        tp = Toolpath(tuple(seq), travel_length(seq), sum(c.length() for c in seq))
    sheet = NestedSheet(0, w, h, tuple(Placement(pid, 0.0, (0.0, 0.0)) for pid in
                                       dict.fromkeys(c.part for c in tp.contours)), w)
    lines = gcode_lines(tp, material, machine, (w, h), title=f"coupon {coupon.kind}")
    program = read_program(lines, machine.line_length, machine.rx_buffer, f"{coupon.kind} coupon")
    seconds = motion_time(list(program.moves), machine.acceleration, machine.rapid)
    # utilisation 0: a coupon is cut from scrap, nothing of it is a part
    return SheetJob(sheet, tp, lines, seconds, 0.0, travel_length(list(tp.contours)),
                    travel_lower_bound(list(tp.contours)), program)
