"""The assembly sheet: one printable HTML document (A3 landscape pages) a shop builds from.

Page 1: the bill of materials, the seams no bolt closes, the order the patterns are joined
in, and how a fold angle is read (in words and a picture). Per pattern: a page with the
pattern folded, its parts in their overview colours and named, the parts list and the
building order; then the building steps, one folded view each, the part added in its
colour and the parts built grey; then its parts drawn flat, four to a page, every crease
with its kind and fold angle placed clear of every label and hole; then each part at 1:1,
tiled over pages where it is larger than one, with a scale bar to check the print.
Everything is read from the written parts.json and inlined (no scripts, no network): print
it from any browser at 100 %.
"""

from __future__ import annotations

import base64
import math
from html import escape
from pathlib import Path
from typing import Any

import numpy as np

from sfs_base.files import atomic_write
from sfs_base.text import counted

from .assembly import Assembly, AssemblyStep, UnboltedSeam
from .assembly_views import folded_view_svg
from .foldback import folded_polygons
from .folded_files import PART_SHADES
from .folding import FoldingPath
from .part_drawing import FONT_FAMILY, PartDrawing, part_drawing

__all__ = ["write_assembly_sheet", "PAGE_MM"]

PAGE_MM = (400.0, 250.0)  # A3 landscape less 10 mm margins and a heading: what one 1:1 page holds
STEPS_PER_PAGE = 6

_CSS = """
@page{size:A3 landscape;margin:10mm}
body{font-family:system-ui,Helvetica,Arial,sans-serif;color:#222;margin:0}
.page{page-break-after:always;break-after:page;padding:0}
.page:last-child{page-break-after:auto;break-after:auto}
h1{font-size:20pt;margin:0 0 4mm}h2{font-size:16pt;margin:0 0 3mm}
table{border-collapse:collapse;font-size:10pt;margin:2mm 0}td,th{border:1px solid #bbb;padding:1mm 2.5mm;text-align:left}
th{background:#eee}.cols{display:flex;gap:6mm;align-items:flex-start}.cols>*{flex:1}
.grid{display:grid;grid-template-columns:1fr 1fr;gap:4mm}.grid figure{margin:0;border:1px solid #ccc;padding:2mm}
.steps{display:grid;grid-template-columns:1fr 1fr 1fr;gap:3mm}.steps figure{margin:0;border:1px solid #ccc;padding:1mm}
figcaption{font-size:10pt;font-weight:bold}.grid svg{width:100%;height:108mm;display:block}
.steps svg{width:100%;height:100mm;display:block}svg.view{width:100%;height:240mm;display:block}
figure{break-inside:avoid}.convention svg{width:120mm;height:60mm}
ol{font-size:10pt;margin:1mm 0;padding-left:6mm}svg.full{display:block}img.strip{width:100%;display:block}
"""

_CONVENTION = (
    '<div class="convention"><h2>Reading a fold angle</h2><p>Every crease is marked with its kind and its fold '
    "angle: how far it turns from flat. 0° is flat, 90° a right angle, 180° folded flat back onto itself. "
    "<b>V</b> (valley, blue): seen from the engraved side (the side marked UP), the two sides rise towards "
    "you. <b>M</b> (mountain, green): they fall away from you. Fold by the angle between the sheet carried "
    "straight on and the side you turn, as the picture shows.</p>"
    '<svg viewBox="0 0 120 60" xmlns="http://www.w3.org/2000/svg" font-family="Helvetica,Arial,sans-serif">'
    '<line x1="8" y1="45" x2="58" y2="45" stroke="#222" stroke-width="1.6"/>'
    '<line x1="58" y1="45" x2="93" y2="10" stroke="#222" stroke-width="1.6"/>'
    '<line x1="58" y1="45" x2="108" y2="45" stroke="#888" stroke-width="0.6" stroke-dasharray="2,1.5"/>'
    '<path d="M 83 45 A 25 25 0 0 0 75.68 27.32" fill="none" stroke="#0050ff" stroke-width="0.8"/>'
    '<text x="86" y="36" font-size="6" fill="#0050ff">45°</text>'
    '<circle cx="58" cy="45" r="1.6" fill="#0050ff"/>'
    '<text x="10" y="40" font-size="4.5" fill="#222">engraved side (UP) on top</text>'
    '<text x="40" y="55" font-size="5" fill="#0050ff">V 45°: a valley folded 45° from flat</text></svg></div>')


def _colours(parts: list[dict[str, Any]]) -> dict[str, str]:
    """Each part's overview colour: its place among its pattern's parts, as the overviews count."""
    seen: dict[int, int] = {}
    out = {}
    for p in parts:
        k = seen.get(p["pattern"], 0)
        seen[p["pattern"]] = k + 1
        out[p["id"]] = PART_SHADES[k % len(PART_SHADES)]
    return out


def _svg(d: PartDrawing, cls: str = "", window: tuple[float, float, float, float] | None = None) -> str:
    """The drawing as an ``<svg>``: fitted to its box, or (``window`` x, y, w, h in mm) that
    part of it at 1:1."""
    if window is None:
        return (f'<svg class="{cls}" viewBox="0 0 {d.width:.2f} {d.height:.2f}" xmlns="http://www.w3.org/2000/svg" '
                f'font-family="{FONT_FAMILY}">{d.body}</svg>')
    x, y, w, h = window
    return (f'<svg class="full" width="{w:.2f}mm" height="{h:.2f}mm" viewBox="{x:.2f} {y:.2f} {w:.2f} {h:.2f}" '
            f'xmlns="http://www.w3.org/2000/svg" font-family="{FONT_FAMILY}">{d.body}</svg>')


_SCALE_BAR = ('<svg class="scale" width="62mm" height="9mm" viewBox="0 0 62 9" xmlns="http://www.w3.org/2000/svg" '
              'font-family="Helvetica,Arial,sans-serif"><rect x="1" y="1" width="50" height="2.5" fill="#000"/>'
              '<rect x="11" y="1" width="10" height="2.5" fill="#fff"/><rect x="31" y="1" width="10" height="2.5" '
              'fill="#fff"/><rect x="1" y="1" width="50" height="2.5" fill="none" stroke="#000" stroke-width="0.3"/>'
              '<text x="26" y="8" font-size="3.5" text-anchor="middle">50 mm: measure it on the print</text></svg>')


def _full_size_pages(pid: str, pattern: int, d: PartDrawing) -> list[str]:
    """The part at 1:1, over as many pages as it needs (row, column), each with the scale bar."""
    nx, ny = math.ceil(d.width / PAGE_MM[0]), math.ceil(d.height / PAGE_MM[1])
    tw, th = d.width / nx, d.height / ny
    pages = []
    for r in range(ny):
        for c in range(nx):
            tile = f", tile {r * nx + c + 1} of {nx * ny} (row {r + 1}, column {c + 1})" if nx * ny > 1 else ""
            pages.append(f'<section class="page"><h2>{escape(pid)} (pattern {pattern}) at 1:1{tile}</h2>'
                         f"{_SCALE_BAR}{_svg(d, window=(c * tw, r * th, tw, th))}</section>")
    return pages


def _table(head: list[str], rows: list[list[Any]]) -> str:
    th = "".join(f"<th>{escape(h)}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{escape(str(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{th}</tr>{body}</table>"


def _step_text(st: AssemblyStep, tabs: frozenset[str] = frozenset()) -> str:
    within = []
    if st.tuck_bolts:
        within.append(f"its tucks ({counted(st.tuck_bolts, 'bolt')})")
    if st.closes:
        within.append(f"its own seam{'s' if len(st.closes) > 1 else ''} {escape(', '.join(st.closes))} "
                      f"({counted(st.closing_bolts, 'bolt')})")
    fold = f"Fold <b>{escape(st.part)}</b> and bolt {' and '.join(within)}. " if within else ""
    if not st.joins:
        return fold + (f"Start with <b>{escape(st.part)}</b>." if not fold else "Start with it.")
    lapped = [sm for sm in st.seams if sm in tabs]
    lap = (f" Fold the tab{'s' if len(lapped) > 1 else ''} of {escape(', '.join(lapped))} flat onto the face "
           "across the seam and bolt through both." if lapped else "")
    return fold + (f"Add <b>{escape(st.part)}</b> to {escape(', '.join(st.joins))}: bolt "
                   f"{escape(', '.join(st.seams))} ({counted(st.bolts, 'bolt')}).{lap}")


def _steps(steps: list[Any], tabs: frozenset[str] = frozenset()) -> str:
    return "<ol>" + "".join(f"<li>{_step_text(st, tabs)}</li>" for st in steps) + "</ol>"


def _unbolted(seams: list[UnboltedSeam], vertices: np.ndarray) -> str:
    """The seams no bolt closes, by id, with their parts and length, and what to do instead."""
    if not seams:
        return ""
    rows = [[u.seam, " / ".join(u.parts), f"{np.linalg.norm(vertices[u.edge[0]] - vertices[u.edge[1]]):.0f}"]
            for u in seams]
    return ("<h2>Seams with no bolts</h2><p>These edges just meet: no flange there carries a bolt or stays off "
            "other steel, and neither face takes a tab. Join them another way (a strap riveted across, or a weld "
            "bead) once both parts are in place.</p>" + _table(["seam", "parts", "length (mm)"], rows))


def _folding(mine: list[dict[str, Any]], folding: dict[str, FoldingPath], strip: Path | None) -> str:
    """How each part of a pattern folds (the simulation's order, and where panels meet),
    under the pattern's folding strip."""
    rows = []
    for p in mine:
        f = folding.get(p["id"])
        if f is None:
            continue
        met = (f"does not reach its folded form in the simulation ({f.end_mm:.0f} mm off: a loop of creases "
               "locks on the way); fold it by hand against the 3D views" if not f.end_mm <= 0.1 else
               "clear" if f.contact_at is None else
               f"{f.contact[0]} meets {f.contact[1]} at {f.contact_at:.0%} of the way ({f.contact_mm:.1f} mm deep): "
               "ease them past each other by hand")
        rows.append([p["id"], "; then ".join(f.order), met])
    if not rows:
        return ""
    img = ""
    if strip is not None and strip.is_file():
        data = base64.b64encode(strip.read_bytes()).decode("ascii")
        img = f'<img class="strip" alt="pattern folding from flat" src="data:image/png;base64,{data}">'
    return (img + "<p>Simulated with every crease of a part folding together from flat (the order says "
            "where a tuck is to be closed ahead of the others).</p>" + _table(["part", "order (fold these creases)", "on the way"], rows))


def write_assembly_sheet(path: str | Path, parts: list[dict[str, Any]], vertices: np.ndarray, plan: Assembly,
                         hole: float, title: str = "assembly", folding: dict[str, FoldingPath] | None = None) -> None:
    """The document (see module docstring) for the part records of parts.json, folded onto
    the surface ``vertices`` (n, 3), following ``plan``; ``folding`` the simulated folding
    of each part (its strip per pattern, folding-K.png, next to ``path``)."""
    b = plan.bill
    tabs = frozenset(b.tab_seams)
    pages = [
        f'<section class="page"><h1>{escape(title)}: assembly sheet</h1>'
        + _table(["item", "count"], [["parts", b.parts], [f"{b.fastener} x {b.bolt_length_mm} screws", b.bolts],
                                     [f"{b.fastener} nuts", b.nuts], [f"{b.fastener} washers", b.washers],
                                     ["seams closed by a tab", len(b.tab_seams)],
                                     ["seams with no bolts (listed below)" if b.unbolted else "seams with no bolts",
                                      b.unbolted_seams]])
        + _unbolted(b.unbolted, vertices)
        + "<h2>Joining the patterns</h2>" + _steps(plan.joining, tabs)
        + "<p>Fold every part first: each crease to the angle written on it in the drawings. Then build each "
          "pattern in the order given on its pages, and join the patterns last.</p>" + _CONVENTION + "</section>"]
    by_id = {p["id"]: p for p in parts}
    colours = _colours(parts)
    for pa in plan.patterns:
        mine = [by_id[i] for i in pa.parts]
        ids = [p["id"] for p in mine]
        polys = folded_polygons(mine, vertices)
        names = {i: i for i in ids}
        rows = [[p["id"], len(p.get("faces", [])), len(p.get("screws", [])),
                 ", ".join(f'{sm["id"]}→{sm["with"]}' for sm in p.get("seams", []))] for p in mine]
        view = folded_view_svg(polys, colours, names, caption=f"pattern {pa.pattern} folded").replace(
            'class="folded"', 'class="folded view"', 1)
        pages.append(
            f'<section class="page"><h2>Pattern {pa.pattern}: {counted(len(mine), "part")}, {counted(pa.bolts, "bolt")}</h2>'
            f'<div class="cols">{view}'
            f'<div>{_table(["part", "faces", "holes", "seams (id → part)"], rows)}'
            f'<h2>Building order</h2>{_steps(pa.steps, tabs)}</div></div></section>')
        how = _folding(mine, folding or {}, Path(path).with_name(f"folding-{pa.pattern}.png"))
        if how:
            pages.append(f'<section class="page"><h2>Pattern {pa.pattern}: folding each part</h2>{how}</section>')
        built: list[str] = []
        figs = []
        for n, st in enumerate(pa.steps, 1):
            built.append(st.part)
            svg = folded_view_svg(polys, colours, names, shown=list(built), highlight=st.part, frame=ids,
                                  caption=f"step {n}", name_size=0.06)
            figs.append(f"<figure><figcaption>Step {n}: {_step_text(st, tabs)}</figcaption>{svg}</figure>")
        for i in range(0, len(figs), STEPS_PER_PAGE):
            pages.append(f'<section class="page"><h2>Pattern {pa.pattern}, building steps</h2>'
                         f'<div class="steps">{"".join(figs[i:i + STEPS_PER_PAGE])}</div></section>')
        drawings = {p["id"]: part_drawing(p, hole) for p in mine}
        for i in range(0, len(mine), 4):
            figs = [f"<figure><figcaption>{escape(p['id'])} (pattern {pa.pattern}), "
                    f"{counted(len(p.get('folds', [])), 'crease')}</figcaption>{_svg(drawings[p['id']], 'part')}</figure>"
                    for p in mine[i:i + 4]]
            pages.append(f'<section class="page"><h2>Pattern {pa.pattern}, parts flat: fold angles</h2>'
                         f'<div class="grid">{"".join(figs)}</div></section>')
        for p in mine:
            pages += _full_size_pages(p["id"], pa.pattern, drawings[p["id"]])
    doc = (f'<!DOCTYPE html><html><head><meta charset="utf-8"><title>{escape(title)}: assembly sheet</title>'
           f"<style>{_CSS}</style></head><body>{''.join(pages)}</body></html>")
    with atomic_write(path, "w") as fh:
        fh.write(doc)
