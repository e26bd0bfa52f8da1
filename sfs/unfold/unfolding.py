"""From a planar-faced surface to flat, bolted parts (the paper's tuck-folding route).

``unfold`` cuts the surface into disk patterns of balanced area, flattens each with
tucking molecules (:mod:`sfs.unfold.tuck`, cutting where it must: :mod:`.layout`), checks
the size limit, and splits every pattern into parts along face edges (:mod:`.parts`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Callable

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.ops import unary_union

from sfs_base.errors import GeometryError, InputError, NeedsScale
from sfs_base.record import Record
from sfs_base.tol import EDGE_MM

from ..surface import Surface
from .boxes import largest_scale
from .collisions import Collision
from .corner_cuts import cut_crossing_corners, cut_vertex_corners
from .flaps import flap_planes
from .foldback import FoldBackReport
from .folding_files import FoldingSummary
from .layout import LaidOut, fit, laid_out_patterns
from .options import FACES_PER_PART, FACES_PER_PATTERN, UnfoldOptions, fitted_counts
from .parts import Part, PartReport, build_parts
from .patterns import partition_faces
from .polymesh import PolyTopology, check_fabricable, poly_topology
from .tuck import PatternLayout
from .tuck_angles import tuck_angle_residuals
from .tuck_planes import Planes

__all__ = ["PatternReport", "UnfoldReport", "Unfolding", "unfold"]


@dataclass(frozen=True)
class PatternReport(Record):
    pattern: int
    faces: int
    tucks: int
    slits: int
    cut_rounds: int
    interior_vertices: int
    size_mm: list[float]
    fits: bool
    face_area_mm2: float
    max_turn_deg: float
    closure_residual: float
    width_range_mm: list[float] | None
    halved: str = ""  # why the region it came from was halved: "", "size", "curvature" (or both)
    fill: float = 0.0  # its parts' area over the max_size rectangle's


@dataclass(frozen=True)
class UnfoldReport(Record):
    faces: int
    patterns: list[PatternReport]
    parts: list[PartReport]
    tuck_width_mm: float
    hole_mm: float
    thickness_mm: float
    material_overhead: float
    sheet_area_mm2: float
    face_area_mm2: float
    closure_residual_max: float
    patterns_requested: int
    parts_requested: int
    max_size_mm: list[float]
    fastener: str = "M3"
    tuck_widths: str = "uniform"  # or "force": every ETM as wide as its member's force asks (member_forces)
    uniform_overhead: float | None = None  # with --tuck-width force: the overhead the uniform widths give
    partitions_tried: int = 1  # partitions seeded from other faces when a region had to be halved
    bolts: int = 0  # screw holes cut, two per bolt
    bolt_spacing_mm: float = 0.0
    hardware_mm: float = 0.0  # the widest hardware round a hole (washer, nut or head)
    unbolted: list[str] = field(default_factory=list)  # tucks and seams too short for a bolt (first 100)
    unbolted_count: int = 0
    seam_tabs: int = 0  # seams too short for flanges (or whose flange would lie on steel) closed by a tab
    unplaced_marks: list[str] = field(default_factory=list)  # engraved marks that found no room (first 100)
    unplaced_mark_count: int = 0
    tuck_angles: str = "compact"  # the objective the turns were chosen by (options.UnfoldOptions)
    flap_planes: str = "chosen"  # where the folded tucks and flanges go (options.UnfoldOptions)
    reslit_edges: list[int] = field(default_factory=list)  # tucks slit into seams because no plane cleared them
    crossing_tucks: int = 0  # tucks still running into other steel after the re-slits
    cut_corners: int = 0  # tuck corners cut back at a vertex so that tucks folded halfway clear (corner_cuts)
    tuck_angle_residual_median_deg: float = 0.0  # Tachi's condition, measured at every VTM
    tuck_angle_residual_max_deg: float = 0.0
    tuck_angle_worst_vertex: int = -1
    fold_back: FoldBackReport | None = None  # measured on the written parts.json (see files.write_unfolding)
    counts_fitted: str = ""  # how the patterns and parts asked for were fitted to a small surface
    folding: FoldingSummary | None = None  # every part folded from flat in the simulation (see folding_files)
    #: the fewest patterns the parts' area allows: all of it over max_size filled as the best pattern fills it
    pattern_area_bound: int = 0


@dataclass(frozen=True)
class Unfolding:
    surface: Surface
    patterns: tuple[PatternLayout, ...]
    parts: tuple[Part, ...]
    report: UnfoldReport


def _check_surface(s: Surface, opts: UnfoldOptions, source: str | None) -> PolyTopology:
    """The surface's topology, or one clear error for what cannot be unfolded."""
    if opts.patterns < 1 or opts.parts < 1:
        raise InputError("patterns and parts must be at least 1")
    if opts.patterns > s.n_faces:
        raise InputError(f"the surface has {s.n_faces} face{'s' * (s.n_faces != 1)}, fewer than the "
                         f"{opts.patterns} patterns asked for (--patterns)", source=source)
    try:
        topo = poly_topology(s)
    except InputError as exc:
        raise InputError(exc.reason, source=source, obj=exc.obj) from None
    check_fabricable(s, topo, source=source)
    too_big = None
    sizes = np.diff(s.face_offsets)
    with_tucks = shapely.buffer(shapely.polygons(shapely.linearrings(
        topo.local, indices=np.repeat(np.arange(s.n_faces), sizes))), opts.min_width / 2)
    x0, y0, x1, y1 = shapely.bounds(with_tucks).T
    # a face that fits unturned fits (fit tries that turn too); the others are turned
    unturned = (x1 - x0 <= max(opts.max_size) + EDGE_MM) & (y1 - y0 <= min(opts.max_size) + EDGE_MM)
    for f in np.flatnonzero(~unturned).tolist():
        w, h, ok = fit(with_tucks[f], opts.max_size)
        if not ok:
            too_big = (f"face {f} needs {w:.0f} x {h:.0f} mm with its tucks, more than the "
                       f"{opts.max_size[0]:g} x {opts.max_size[1]:g} mm limit")
            break
    edge_len = np.linalg.norm(s.vertices[topo.edges[:, 1]] - s.vertices[topo.edges[:, 0]], axis=1)
    median = float(np.median(edge_len))
    too_small = None
    if median < opts.min_width:
        too_small = (f"the median edge is {median:.3g} mm long but the tucks that hold the bolts are "
                     f"{opts.min_width:.3g} mm wide")
    if too_big or too_small:
        raise _scale_advice(s, topo, opts, median, str(too_big or too_small), source)
    return topo


def _scale_advice(s: Surface, topo: PolyTopology, opts: UnfoldOptions, median: float, problem: str,
                  source: str | None) -> NeedsScale:
    """The error for a surface at a scale that cannot be built, with the scales that can
    (the median edge as wide as the tucks, every face within the size limit), if any."""
    lo = opts.min_width / median
    hi = min(largest_scale(Polygon(topo.local[s.face_offsets[f]:s.face_offsets[f + 1]]), opts.max_size,
                           opts.min_width) for f in range(s.n_faces))
    if lo <= hi:
        unit = " (is the surface in millimetres?)" if lo > 5 else ""
        return NeedsScale(f"{problem}: scaled by {lo:.3g} to {hi:.3g} it would build{unit}", (lo, hi), source=source)
    return NeedsScale(f"{problem}, and no scale builds it: for its median edge ({median:.3g} mm) to reach the "
                      f"{opts.min_width:.3g} mm tucks it must grow {lo:.3g}x, and at more than {hi:.3g}x its largest "
                      f"face no longer fits {opts.max_size[0]:g} x {opts.max_size[1]:g} mm: take smaller hardware "
                      "(--washer, --hole) or narrower tucks (--tuck-width), larger patterns (--max-size), or a design "
                      "with fewer, larger faces (fewer cells, or --patch)", None, source=source)


def _split_into_parts(topo: PolyTopology, s: Surface, pieces: list[LaidOut], parts: int
                      ) -> tuple[np.ndarray, list[str]]:
    """(f,) part index of every face and the part names ``P<pattern>-<part>``."""
    part_of = np.full(s.n_faces, -1)
    names: list[str] = []
    for k, (layout, tucked, *_) in enumerate(pieces):
        allowed = np.zeros(len(topo.edges), dtype=bool)
        allowed[tucked] = True
        sub = partition_faces(topo, min(parts, len(layout.faces)), faces=layout.faces, allowed_edges=allowed)
        for j in range(sub.max() + 1):
            part_of[sub == j] = len(names)
            names.append(f"P{k + 1}-{j + 1}")
    return part_of, names


def _pattern_report(k: int, piece: LaidOut, parts: list[Part], topo: PolyTopology,
                    opts: UnfoldOptions) -> PatternReport:
    layout, _, slits, rounds, halved = piece
    mine = unary_union([p.polygon for p in parts if p.pattern == k + 1])
    w, h, ok = fit(mine, opts.max_size)
    if not ok:
        raise GeometryError(
            f"pattern {k + 1} needs {w:.0f} x {h:.0f} mm, more than the {opts.max_size[0]:g} x "
            f"{opts.max_size[1]:g} mm limit (faces {layout.faces[:12].tolist()} ...); use more --patterns")
    return PatternReport(
        pattern=k + 1, faces=int(len(layout.faces)), tucks=int(len(layout.tucks)), slits=int(len(slits)),
        cut_rounds=rounds, halved=halved, interior_vertices=len(layout.vtms), size_mm=[round(w, 1), round(h, 1)], fits=ok,
        fill=float(mine.area / (opts.max_size[0] * opts.max_size[1])),
        face_area_mm2=float(topo.areas[layout.faces].sum()),
        max_turn_deg=float(np.degrees(np.abs(layout.theta)).max(initial=0.0)),
        closure_residual=float(max((abs(a - b) for a, b in layout.vertex_defect.values()), default=0.0)),
        width_range_mm=[float(layout.widths.min()), float(layout.widths.max())] if len(layout.tucks) else None)


def _tuck_angle_summary(s: Surface, layouts: list[PatternLayout]) -> dict[str, Any]:
    res = tuck_angle_residuals(s, layouts)
    if not res:
        return {}
    worst = max(res, key=res.__getitem__)
    return {"tuck_angle_residual_median_deg": float(np.median(list(res.values()))),
            "tuck_angle_residual_max_deg": res[worst], "tuck_angle_worst_vertex": int(worst)}


#: the largest share of a surface's tucks that unfold slits because no plane clears them,
#: and how many it may slit whatever the share (a coarse surface has few tucks to spare)
RESLIT_AT_MOST = 0.05
RESLIT_ANYWAY = 4


def _tucks_to_slit(planes: Planes, tucked: set[int]) -> set[int]:
    """The tucks to slit so that every collision the planes left loses one side: a tuck
    that meets a face, and of two flaps that meet, the tuck that overlaps more (a flange
    cannot be slit). Slit, a tuck's two faces meet at a bolted seam whose flanges reach only
    half a tuck width behind the faces."""
    cost = planes.crossing
    paired = {e for pair in planes.pairs for e in pair}
    cut = {e for e in cost if e in tucked and e not in paired}  # it runs into a face
    for a, b in sorted(planes.pairs, key=lambda p: -max(cost.get(p[0], 0.0), cost.get(p[1], 0.0))):
        if a in cut or b in cut:
            continue
        options = [e for e in (a, b) if e in tucked]
        if options:
            cut.add(max(options, key=lambda e: cost.get(e, 0.0)))
    return cut


def _with_halfway(planes: Planes, by_eye: list[Collision], tucked: set[int]) -> Planes:
    """``planes`` with the collisions of the flaps folded halfway added to what crosses: a
    tuck by its depth, a tuck pair as a pair (flanges and faces cannot be slit)."""
    crossing = dict(planes.crossing)
    pairs = list(planes.pairs)
    for c in by_eye:
        ends = [int(k[1:]) for k in (c.a, c.b) if k[0] in "ts"]
        for e in ends:
            crossing[e] = max(crossing.get(e, 0.0), c.depth_mm)
        if len(ends) == 2:
            pairs.append((ends[0], ends[1]))
    return Planes(planes.fractions, crossing, pairs)


def _unjoined_seams(s: Surface, parts: list[Part], least: float) -> list[str]:
    """The seams at least ``least`` mm long that nothing joins, one line each, by id."""
    out: dict[str, str] = {}
    for p in parts:
        for sm in p.seams:
            length = float(np.linalg.norm(s.vertices[sm.edge[0]] - s.vertices[sm.edge[1]]))
            if sm.join == "none" and length >= least and sm.id not in out:
                out[sm.id] = f"{sm.id} on edge {sm.edge} of {p.id} / {sm.other}, {length:.1f} mm"
    return list(out.values())


def unfold(s: Surface, opts: UnfoldOptions = UnfoldOptions(), source: str | None = None,
           progress: Callable[[str], None] | None = None) -> Unfolding:
    """Cut, flatten and split a planar-faced surface into parts (see module docstring)."""
    fitted = ""
    if opts.fit_counts:
        k, m = fitted_counts(s.n_faces, opts.patterns, opts.parts)
        if (k, m) != (opts.patterns, opts.parts):
            fitted = (f"{opts.patterns} patterns x {opts.parts} parts fitted to the {s.n_faces}-face surface: {k} x {m} "
                      f"(at least {FACES_PER_PATTERN} faces a pattern, {FACES_PER_PART} a part)")
        opts = replace(opts, patterns=k, parts=m, fit_counts=False)
    topo = _check_surface(s, opts, source)
    asked = set(opts.slit_edges)
    cache: dict = {}  # regions no re-slit touches are laid out once
    planes: Planes | None = None  # each round's flaps start where the last round put them
    best: tuple | None = None
    for round_ in range(opts.reslit_rounds + 1):
        if progress:
            progress("patterns" if not round_ else f"patterns (re-slit {len(opts.slit_edges) - len(asked)} tucks)")
        pieces, tried = laid_out_patterns(s, topo, opts, progress, cache)
        if progress:
            progress("planes")
        part_of, names = _split_into_parts(topo, s, pieces, opts.parts)
        layouts, corners = cut_vertex_corners(s, topo, [piece[0] for piece in pieces], opts)
        layouts, more, by_eye = cut_crossing_corners(s, topo, layouts, part_of, opts)
        corners += more
        planes = flap_planes(s, topo, layouts, part_of, opts, planes.fractions if planes else None)
        tucked = set().union(*(lay.tucks.tolist() for lay in layouts))
        crossing = [e for e in planes.crossing if e in tucked]
        # what still crosses in the chosen planes, or folded halfway (a folder's guess)
        either = _with_halfway(planes, by_eye, tucked)
        worst = [e for e in either.crossing if e in tucked]
        if best is not None and (len(crossing), len(worst)) >= (len(best[8]), len(best[-1])):
            # slitting moved the collisions rather than removed them: keep the round before
            # (what crosses in the chosen planes, an error, counts before the halfway guess)
            break
        if best is not None and not best[8] and len(pieces) > len(best[1]):
            break  # slit for the halfway guess alone, it costs a pattern: the chosen planes do without
        best = (opts, pieces, tried, part_of, names, layouts, corners, planes, crossing, worst)
        # a local repair: where more than a few tucks cross, the surface is too curved for
        # its tucks (more patterns or parts, or a larger design, make them shallower)
        if not worst or round_ == opts.reslit_rounds:
            break
        # the last round slits every crossing tuck, not one of each pair: no round is left to
        # see whether the other cleared
        cut = set(worst) if round_ == opts.reslit_rounds - 1 else _tucks_to_slit(either, tucked)
        if len(cut) > max(RESLIT_AT_MOST * len(tucked), RESLIT_ANYWAY):
            break
        opts = replace(opts, slit_edges=tuple(sorted({*opts.slit_edges, *cut})))
    assert best is not None
    opts, pieces, tried, part_of, names, layouts, corners, planes, crossing, _ = best
    # the corners cut again where the planes chosen stack two tucks (cuts only take steel off)
    layouts, more = cut_vertex_corners(s, topo, layouts, opts, planes.fractions)
    corners += more
    if progress:
        progress("parts")
    parts, hole_problems, marks_missing, unbolted = build_parts(s, topo, layouts, part_of, names, opts, planes)
    if hole_problems:
        raise GeometryError(
            f"{len(hole_problems)} screw holes leave their hardware no room (first: {hole_problems[0]}): "
            f"a {opts.washer:g} mm washer needs {opts.bolt_clearance:.2f} mm round its hole's centre; widen the "
            "tucks (--tuck-width) or take smaller hardware (the profile's [fastener], --washer)")
    unjoined = _unjoined_seams(s, parts, 2.0 * opts.bolt_clearance)
    if unjoined and not opts.allow_unjoined:
        raise GeometryError(
            f"{len(unjoined)} seams are joined by nothing (first: {unjoined[0]}): no flange there carries a bolt "
            f"clear of other steel and neither face takes a {2.0 * opts.bolt_clearance:g} mm tab; cut the "
            "surface into other patterns or parts (--patterns, --parts), or write the kit anyway and join them "
            "by hand (--allow-unjoined)")
    patterns = [_pattern_report(k, piece, parts, topo, opts) for k, piece in enumerate(pieces)]
    face_area = float(topo.areas.sum())
    part_area = float(sum(p.polygon.area for p in parts))
    report = UnfoldReport(
        faces=int(s.n_faces), patterns=patterns,
        parts=[PartReport(p.id, p.pattern, int(len(p.faces)), [round(v, 1) for v in fit(p.polygon, opts.max_size)[:2]],
                          int(len(p.screws)), len(p.cutouts), p.neighbours) for p in parts],
        tuck_width_mm=opts.min_width, hole_mm=opts.hole, thickness_mm=opts.thickness,
        material_overhead=(part_area - face_area) / face_area, sheet_area_mm2=part_area, face_area_mm2=face_area,
        closure_residual_max=max((r.closure_residual for r in patterns), default=0.0),
        patterns_requested=opts.patterns, parts_requested=opts.parts, max_size_mm=list(opts.max_size),
        fastener=opts.fastener, partitions_tried=tried,
        tuck_widths="uniform" if opts.edge_widths is None else "force", bolts=sum(len(p.screws) for p in parts), bolt_spacing_mm=opts.bolt_spacing, hardware_mm=opts.washer,
        unbolted=unbolted[:100], unbolted_count=len(unbolted),
        seam_tabs=len({sm.id for p in parts for sm in p.seams if sm.join == "tab"}), tuck_angles=opts.tuck_angles, flap_planes=opts.flap_planes,
        reslit_edges=sorted(set(opts.slit_edges) - asked), crossing_tucks=len(crossing), cut_corners=corners,
        unplaced_marks=marks_missing[:100], unplaced_mark_count=len(marks_missing), counts_fitted=fitted,
        pattern_area_bound=math.ceil(part_area / (opts.max_size[0] * opts.max_size[1] * max(r.fill for r in patterns))
                                     - EDGE_MM),
        **_tuck_angle_summary(s, layouts))
    if opts.edge_widths is not None:  # what the force widths cost against the uniform ones
        report = replace(report, uniform_overhead=unfold(s, replace(opts, edge_widths=None), source).report.material_overhead)
    return Unfolding(s, tuple(layouts), tuple(parts), report)
