"""One self-contained HTML page for a ``sfs-cam run``: pictures and numbers of every stage.

It is read from the run's folders (``design/``, ``unfold/``, ``nest/``, ``stream/``: the
layout ``sfs-cam run`` writes), so it shows what the user got. Everything is inlined (PNG
as data URIs, no scripts, no fonts, no network), so the file can be mailed or opened from
a USB stick on the shop PC.
"""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass
from html import escape
from pathlib import Path
from typing import Any

from cam.job import JobSummary
from sfs.design import DesignReport
from sfs.unfold.unfolding import UnfoldReport
from sfs_base.errors import InputError
from sfs_base.files import atomic_write
from sfs_base.record import Record

__all__ = ["SheetStream", "StreamResult", "write_run_report"]


@dataclass(frozen=True)
class SheetStream(Record):
    """How one sheet's stream ended: commands acknowledged, wall and machine seconds."""

    sheet: int
    lines: int
    wall_s: float
    estimated_machine_s: float
    ok: bool


@dataclass(frozen=True)
class StreamResult(Record):
    """``stream/result.json``: where the sheets went and how each one ended."""

    port: str
    time_scale: float | None
    sheets: list[SheetStream]


def _read(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"cannot read the run's report ({exc})", source=str(path)) from None

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:2em auto;max-width:1200px;
color:#222;padding:0 1em}
h1{font-size:1.6em}h2{font-size:1.25em;border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ddd;padding:.25em .6em;text-align:left}
th{background:#f4f4f4}img{max-width:100%;border:1px solid #eee;margin:.3em 0}.row{display:flex;gap:.5em;flex-wrap:wrap}
.row img{flex:1 1 30%;min-width:250px}.ok{color:#070}.bad{color:#b00}
"""


def _img(path: Path, alt: str) -> str:
    if not path.is_file():
        return f"<p class=bad>missing picture: {escape(path.name)}</p>"
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{escape(alt)}" src="data:image/png;base64,{data}">'


def _table(rows: list[tuple[str, object]]) -> str:
    body = "".join(f"<tr><th>{escape(k)}</th><td>{escape(str(v))}</td></tr>" for k, v in rows)
    return f"<table>{body}</table>"


def write_run_report(outdir: str | Path, title: str = "sfs-cam run", command: str = "", created: str = "") -> Path:
    """Write ``OUTDIR/report.html`` from the stage folders of a run; return its path.

    command : the command line that made the run; created : when (ISO 8601)
    """
    from sfs import __version__

    out = Path(outdir)
    design = DesignReport.from_json(_read(out / "design" / "report.json"), str(out / "design" / "report.json"))
    unfold = UnfoldReport.from_json(_read(out / "unfold" / "report.json"), str(out / "unfold" / "report.json"))
    nest = JobSummary.from_json(_read(out / "nest" / "summary.json"), str(out / "nest" / "summary.json"))
    stream_path = out / "stream" / "result.json"
    stream = StreamResult.from_json(_read(stream_path), str(stream_path)) if stream_path.is_file() else None
    sol = design.solutions[0]
    srf, rec, lab = sol.surface, sol.reciprocal, sol.labyrinths
    parts = [f"<!doctype html><html lang=en><head><meta charset=utf-8><title>{escape(title)}</title>"
             f"<style>{_CSS}</style></head><body><h1>{escape(title)}</h1>"]
    parts.append(_table([("sfs-cam", __version__), ("made", created or "not recorded"),
                         ("command", command or "not recorded")]))
    parts.append("<h2>1. Design: force diagram → labyrinths → exact reciprocal → shellular surface</h2>")
    parts.append('<div class="row">' + "".join(_img(out / "design" / f"view-{k}.png", f"surface view {k}")
                                               for k in range(3)) + "</div>")
    parts.append("<p>The three labyrinth solutions of the force diagram:</p>")
    parts.append(_img(out / "design" / "labyrinths.png", "three labyrinth solutions"))
    fd = design.force_diagram
    parts.append(_table([
        ("force diagram", f"{fd.C} cells, {fd.V} vertices, {fd.E} edges, {fd.F} faces"),
        ("tets", f"{design.tets.count} ({design.tets.method})"),
        ("labyrinth solution", f"{sol.split}: A {lab.A_edges} / B {lab.B_edges} edges, "
                               f"{lab.singular_tets} singular tets resolved"),
        ("reciprocal", f"margin {rec.margin:.4f}, largest angle to the face normal {rec.max_angle_deg:.2e}°, "
                       f"{rec.negative_members} of {rec.members} members of the other sign"),
        ("surface", f"V {srf.V}, E {srf.E}, F {srf.F}, χ {srf.chi}, genus {srf.genus}, "
                    f"{srf.boundary_loops} boundary loops, {'2-manifold' if srf.manifold else 'NOT manifold'}, "
                    f"planarity {srf.max_planarity:.1e}, {srf.anticlastic_vertices} of "
                    f"{srf.interior_vertices} interior vertices anticlastic"),
    ]))
    parts.append("<h2>2. Patterns and parts (tuck folding)</h2>")
    parts.append('<div class="row">' + "".join(_img(out / "unfold" / f"overview-{p.pattern}.png", f"pattern {p.pattern}")
                                               for p in unfold.patterns) + "</div>")
    plan = _read(out / "unfold" / "assembly.json").get("plan") if (out / "unfold" / "assembly.json").is_file() else None
    if plan:
        b = plan["bill"]
        parts.append("<p>Bill of materials (the building order and every crease's angle are in "
                     "<code>unfold/assembly.html</code>, printable on A3):</p>")
        parts.append(_table([("parts", b["parts"]), (f"{b['fastener']} × {b['bolt_length_mm']} screws", b["bolts"]),
                             (f"{b['fastener']} nuts", b["nuts"]), (f"{b['fastener']} washers", b["washers"]),
                             ("seams with no bolts (join them another way)",
                              f"{b['unbolted_seams']}" + (f": {', '.join(u['seam'] for u in b.get('unbolted', []))}"
                                                           if b.get("unbolted") else ""))]))
    parts.append("<p>The parts folded back from <code>parts.json</code> (faces by part, tucks and flanges darker; "
                 "<code>unfold/folded.glb</code> turns in any viewer):</p>")
    parts.append('<div class="row">' + "".join(_img(out / "unfold" / f"folded-{k}.png", f"folded view {k}")
                                               for k in range(3)) + "</div>")
    fo = unfold.folding
    if fo is not None:
        parts.append("<p>Every part folded from flat with all its creases at once in a bar-and-hinge simulation "
                     "(<code>unfold/folding.json</code>; <code>unfold/folding.glb</code> plays it), each pattern "
                     "at 0, 25, 50, 75 and 100 % of the way:</p>")
        parts += [_img(out / "unfold" / f"folding-{p.pattern}.png", f"pattern {p.pattern} folding")
                  for p in unfold.patterns]
        parts.append(_table([
            ("fold clear with every crease at once", f"{fo.together} of {fo.parts} parts"),
            ("fold clear in an order of their own (assembly sheet)", ", ".join(fo.reordered) or "none"),
            ("panels meeting on the way (deeper than the sheet)",
             f"{len(fo.in_contact)} parts, deepest {fo.deepest_mm:.1f} mm ({' and '.join(fo.deepest[1:])} of "
             f"{fo.deepest[0]})" if fo.in_contact else "none"),
            ("not reaching the folded form (a loop of creases locks)", ", ".join(fo.stuck) or "none"),
            ("largest strain on the way (settled states)", f"{fo.max_strain:.1e} ({fo.max_strain_part})"),
            ("part steps not settled (snapping through)", fo.unsettled),
            ("simulated end from the written folded form", f"{fo.max_end_mm:.1e} mm"),
        ]))
    parts.append(_table([
        ("patterns", len(unfold.patterns)), ("parts", len(unfold.parts)),
        ("tuck width", f"{unfold.tuck_width_mm:.1f} mm"),
        ("material overhead (tucks / faces)", f"{unfold.material_overhead:.1%}"),
        ("folded back from parts.json", f"faces within {unfold.fold_back.max_vertex_deviation_mm:.1e} mm of the "
                                        f"surface, {unfold.fold_back.hole_pairs} hole pairs within "
                                        f"{unfold.fold_back.max_hole_pair_gap_mm:.1e} mm" if unfold.fold_back else "not measured"),
        ("tuck and flange collisions when folded", (f"{unfold.fold_back.collision_count} of {unfold.fold_back.flaps} "
                                                    f"flaps, deepest {unfold.fold_back.collisions[0].depth_mm:.1f} mm"
                                                    if unfold.fold_back and unfold.fold_back.collision_count else
                                                    "none" if unfold.fold_back else "not measured")),
        ("the same, each flap halfway between its faces (folded by eye)",
         (f"{unfold.fold_back.halfway_collision_count} pairs, deepest "
          f"{unfold.fold_back.halfway_collisions[0].depth_mm:.1f} mm"
          if unfold.fold_back and unfold.fold_back.halfway_collision_count else
          "none" if unfold.fold_back else "not measured")),
        ("tuck-angle closure (the layout LP's equality)", f"{unfold.closure_residual_max:.1e} rad"),
        ("Tachi's tuck-angle condition (" + ("imposed" if unfold.tuck_angles == "paper" else "measured") + ")",
         f"residual median {unfold.tuck_angle_residual_median_deg:.1f}°, worst "
         f"{unfold.tuck_angle_residual_max_deg:.1f}° (vertex {unfold.tuck_angle_worst_vertex})"),
    ] + [(f"pattern {p.pattern}", f"{p.faces} faces, {p.tucks} tucks, {p.interior_vertices} VTMs, "
                                     f"{p.size_mm[0]:.0f} × {p.size_mm[1]:.0f} mm")
         for p in unfold.patterns]))
    parts.append("<h2>3. Nested sheets and cut order</h2>")
    for ps in nest.per_sheet:
        parts.append(_img(out / "nest" / f"sheet-{ps.sheet:02d}.png", f"sheet {ps.sheet}"))
    parts.append(_table([
        ("material / machine", f"{nest.material} / {nest.machine}"),
        ("sheets", f"{nest.sheets} of {nest.sheet_mm[0]:g} × {nest.sheet_mm[1]:g} mm "
                   f"(lower bound {nest.sheets_lower_bound})"),
        ("utilisation", f"{nest.utilisation_overall:.1%}"),
        ("part-in-part", ", ".join(f"{r.part} in {r.inside}" for r in nest.part_in_part) or "none"),
        ("cut length", f"{nest.cut_length_mm / 1000:.1f} m"), ("travel", f"{nest.travel_mm / 1000:.1f} m (at least "
                   f"{nest.travel_lower_bound_mm / 1000:.1f} m)"),
        ("estimated cutting time", f"{nest.estimated_seconds / 60:.0f} min"),
    ]))
    parts.append("<h2>4. Streaming</h2>")
    if stream:
        ok = all(s.ok for s in stream.sheets)
        parts.append(f"<p class={'ok' if ok else 'bad'}>{'every line acknowledged' if ok else 'incomplete'} "
                     f"on {escape(str(stream.port))}</p>")
        parts.append(_table([(f"sheet {s.sheet}", f"{s.lines} lines in {s.wall_s:.1f} s wall "
                                                     f"(machine estimate {s.estimated_machine_s / 60:.0f} min)")
                             for s in stream.sheets]))
    else:
        parts.append("<p>not streamed</p>")
    parts.append("</body></html>\n")
    path = out / "report.html"
    with atomic_write(path) as fh:
        fh.write("".join(parts))
    return path
