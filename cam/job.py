"""A laser job from parts: prepare, nest, order, G-code, and the job's numbers."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable

from shapely.geometry import Polygon

from drivers.gcode_lines import Program, read_program
from drivers.registry import dialect_family
from profiles import MachineProfile, MaterialProfile
from sfs_base.errors import InputError
from sfs_base.record import Record
from sfs_base.tol import EDGE_MM

from .gcode import gcode_lines, motion_time
from .nesting import NestedSheet, nest_sheets, rotation_angles
from .part_in_part import Inlay, fill_cutouts
from .parts import CamPart
from .placement import compose, place
from .prepare import PreparedPart, prepare_part, with_tabs
from .toolpath import (
    Toolpath,
    file_order,
    order_cuts,
    power_passes,
    sheet_contours,
    travel_length,
    travel_lower_bound,
    with_lead_ins,
)

__all__ = ["SheetJob", "Job", "JobSummary", "SheetSummary", "Inlaid", "check_feeds", "make_job"]


@dataclass(frozen=True)
class SheetSummary(Record):
    """One sheet's numbers in ``summary.json`` (lengths in mm, time in s)."""

    sheet: int
    parts: list[str]
    utilisation: float
    used_length_mm: float
    cut_length_mm: float
    travel_mm: float
    file_order_travel_mm: float
    travel_lower_bound_mm: float
    contours: int
    gcode_lines: int
    estimated_seconds: float


@dataclass(frozen=True)
class Inlaid(Record):
    """A part nested part-in-part: ``part`` sits in a cut-out of ``inside``."""

    part: str
    inside: str


@dataclass(frozen=True)
class JobSummary(Record):
    """A job's numbers, as ``summary.json`` holds them (lengths in mm)."""

    material: str
    machine: str
    sheet_mm: list[float]
    parts: int
    sheets: int
    sheets_lower_bound: int
    utilisation_overall: float
    sheet_length_in_use_mm: float
    cut_length_mm: float
    travel_mm: float
    travel_lower_bound_mm: float
    estimated_seconds: float
    per_sheet: list[SheetSummary]
    part_in_part: list[Inlaid]
    seed: int
    time_budget_s: float | None  # None: a budget that fits the job (cam.nesting.nest_sheets)
    reproducible: bool


@dataclass(frozen=True)
class SheetJob:
    """One nested sheet with its cut order, G-code lines and numbers."""

    sheet: NestedSheet
    toolpath: Toolpath
    gcode: list[str]
    seconds: float
    utilisation: float
    file_order_travel: float
    travel_lower_bound: float
    #: the G-code read back as a sender reads it (checked for the machine, its moves): the
    #: estimate is worked out from it, and a stream of the same lines need not read them again
    program: Program | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Job:
    """A laser job: the profiles, every prepared part by id, the sheets and the summary."""

    material: MaterialProfile
    machine: MachineProfile
    parts: dict[str, PreparedPart]
    sheets: tuple[SheetJob, ...]
    summary: JobSummary


def check_feeds(material: MaterialProfile, machine: MachineProfile) -> None:
    """Refuse an operation's speed the machine's controller cannot run, from the machine
    profile's ``min_feed``/``max_feed`` (the M2-Nano's speed codes span 24–14,400 mm/min;
    GRBL caps a feed at its ``$110`` itself, which ``send`` checks against the controller)."""
    if dialect_family(machine.dialect).console:  # GRBL caps a feed itself (send checks $110)
        return
    for op in ("cut", "perforate", "engrave"):
        speed = getattr(material, op).speed
        if not machine.min_feed <= speed <= machine.max_feed:
            raise InputError(f"[{op}] speed = {speed:g} mm/min, but the board of {machine.name} runs "
                             f"{machine.min_feed:g}–{machine.max_feed:g} mm/min", source=material.source or material.name)


def make_job(parts: list[CamPart], material: MaterialProfile, machine: MachineProfile,
             sheet: tuple[float, float] | None = None, seconds: float | None = None, seed: int = 0,
             rotations: str | None = None, progress: Callable[[str], None] | None = None,
             part_in_part: bool | None = None, reproducible: bool = False) -> Job:
    """Prepare, nest (part-in-part first, unless turned off here or in the profile), order and
    write G-code for every sheet; ``summary`` holds the job's numbers."""
    check_feeds(material, machine)
    size = sheet or (material.sheet.width, material.sheet.height)
    if size[0] > machine.bed_width + EDGE_MM or size[1] > machine.bed_height + EDGE_MM:
        raise InputError(f"a {size[0]:g} x {size[1]:g} mm sheet does not fit the {machine.bed_width:g} x "
                         f"{machine.bed_height:g} mm bed of {machine.name}")
    if progress:
        progress("preparing parts")
    prepared = {}
    for p in parts:
        try:
            prepared[p.id] = prepare_part(p, material)
        except InputError as exc:
            raise InputError(exc.reason, obj=exc.obj or f"part {p.id}") from None
    rot = rotations or material.sheet.rotations
    angles = rotation_angles(rot)
    inlays: list[Inlay] = []
    if material.sheet.part_in_part if part_in_part is None else part_in_part:
        if progress:
            progress("part-in-part")
        inlays = fill_cutouts(prepared, material.sheet.gap, angles)
    guests_of: dict[str, list[Inlay]] = {}
    for inl in inlays:
        guests_of.setdefault(inl.host, []).append(inl)
    hosted = {inl.guest for inl in inlays}
    if material.tabs:
        for host, ins in guests_of.items():
            prepared[host] = _tab_hosting_cutouts(prepared[host], [prepared[i.guest] for i in ins], ins, material)
    shapes = {k: v.nest_shape for k, v in prepared.items() if k not in hosted}
    sheets = [_with_guests(sh, guests_of) for sh in
              nest_sheets(shapes, size, material.sheet.gap, material.sheet.margin, rot, seconds, seed, progress,
                          reproducible)]
    host_of = {inl.guest: inl.host for inl in inlays}
    jobs = []
    for sh in sheets:
        if progress:
            progress(f"cut order, sheet {sh.index + 1}")
        contours = sheet_contours(sh, prepared)
        index = {pl.part: k for k, pl in enumerate(sh.placements)}
        tp = order_cuts(contours, inside={index[g]: index[h] for g, h in host_of.items() if g in index})
        if material.lead_in > 0:
            solid = [place(prepared[pl.part].material, pl) for pl in sh.placements]
            tp = with_lead_ins(tp, material.lead_in, solid, outside=0.4 * material.sheet.gap)
        if not machine.power_control:  # one pass per panel setting
            tp = power_passes(tp, {op: getattr(material, op).power for op in ("cut", "perforate", "engrave")})
        lines = gcode_lines(tp, material, machine, size, title=f"sheet {sh.index + 1} of {len(sheets)}")
        area = sum(prepared[p.part].area for p in sh.placements)
        program = read_program(lines, machine.line_length, machine.rx_buffer, f"sheet {sh.index + 1}")
        jobs.append(SheetJob(sh, tp, lines, motion_time(list(program.moves), machine.acceleration, machine.rapid),
                             area / (size[0] * size[1]), travel_length(file_order(contours)),
                             travel_lower_bound(list(tp.contours)), program))
    total_area = sum(p.area for p in prepared.values())
    sheet_area = size[0] * size[1]
    used = (len(sheets) - 1) * size[0] + sheets[-1].used_length if sheets else 0.0
    summary = JobSummary(
        material=material.name, machine=machine.name, sheet_mm=list(size),
        parts=len(prepared), sheets=len(sheets),
        sheets_lower_bound=math.ceil(total_area / sheet_area),
        utilisation_overall=total_area / (len(sheets) * sheet_area) if sheets else 0.0,
        sheet_length_in_use_mm=used,
        cut_length_mm=sum(j.toolpath.cut_length for j in jobs),
        travel_mm=sum(j.toolpath.travel for j in jobs),
        travel_lower_bound_mm=sum(j.travel_lower_bound for j in jobs),
        estimated_seconds=sum(j.seconds for j in jobs),
        per_sheet=[SheetSummary(
            sheet=j.sheet.index + 1, parts=[p.part for p in j.sheet.placements], utilisation=j.utilisation,
            used_length_mm=j.sheet.used_length, cut_length_mm=j.toolpath.cut_length, travel_mm=j.toolpath.travel,
            file_order_travel_mm=j.file_order_travel, travel_lower_bound_mm=j.travel_lower_bound,
            contours=len(j.toolpath.contours), gcode_lines=len(j.gcode), estimated_seconds=j.seconds)
            for j in jobs],
        part_in_part=[Inlaid(inl.guest, inl.host) for inl in inlays],
        seed=seed, time_budget_s=seconds, reproducible=reproducible)
    return Job(material, machine, prepared, tuple(jobs), summary)


def _with_guests(sheet: NestedSheet, guests_of: dict[str, list[Inlay]]) -> NestedSheet:
    """The sheet with every host's guests placed on it, each just before its host (so the
    file order already cuts guests first)."""
    out = []
    for pl in sheet.placements:
        out += [compose(pl, inl.placement) for inl in guests_of.get(pl.part, [])]
        out.append(pl)
    return replace(sheet, placements=tuple(out))


def _tab_hosting_cutouts(host: PreparedPart, guests: list[PreparedPart], inlays: list[Inlay],
                         material: MaterialProfile) -> PreparedPart:
    """With tabs on, a cut-out that holds guests gets tabs too: its slug, and the guests in
    it, then stay in the sheet like every other part."""
    inside = [place(g.nest_shape, inl.placement).representative_point() for g, inl in zip(guests, inlays)]
    contours = []
    for c in host.contours:
        if c.kind == "cutout" and c.segments_off is None and any(Polygon(c.points).contains(q) for q in inside):
            pts, off = with_tabs(c.points, material.tabs, material.tab_width)
            c = replace(c, points=pts, segments_off=off)
        contours.append(c)
    return replace(host, contours=tuple(contours))
