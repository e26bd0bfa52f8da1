"""The assembly sheet: one printable HTML document (A3 landscape pages) a shop builds from.

Page 1: the bill of materials and the order the patterns are joined in. Per pattern: a page
with the pattern folded in 3D, its parts coloured and named, the parts list (faces, bolts,
seams) and the building order; then its parts drawn flat, four to a page, every crease with
its kind and fold angle (V valley, M mountain, as seen from the engraved side), every hole
and every seam id where it is engraved. Everything is read from the written parts.json and
inlined (no scripts, no network): print it from any browser.
"""

from __future__ import annotations

import base64
import io
from html import escape
from pathlib import Path
from typing import Any

import numpy as np

from sfs_base.files import atomic_write
from sfs_base.text import counted
from sfs_base.tol import ZERO

from ..preview import frame_view
from .assembly import Assembly, UnboltedSeam
from .foldback import folded_polygons
from .folded_files import part_colour

__all__ = ["write_assembly_sheet"]

_CSS = """
@page{size:A3 landscape;margin:10mm}
body{font-family:system-ui,Helvetica,Arial,sans-serif;color:#222;margin:0}
.page{page-break-after:always;break-after:page;padding:4mm}
.page:last-child{page-break-after:auto;break-after:auto}
h1{font-size:20pt;margin:0 0 4mm}h2{font-size:16pt;margin:0 0 3mm}
table{border-collapse:collapse;font-size:10pt;margin:2mm 0}td,th{border:1px solid #bbb;padding:1mm 2.5mm;text-align:left}
th{background:#eee}.cols{display:flex;gap:6mm;align-items:flex-start}.cols>*{flex:1}
.grid{display:grid;grid-template-columns:1fr 1fr;gap:4mm}.grid figure{margin:0;border:1px solid #ccc;padding:2mm}
figcaption{font-size:10pt;font-weight:bold}svg{width:100%;height:108mm;display:block}
.grid figure{break-inside:avoid}img.view{width:100%;max-height:250mm;object-fit:contain}
ol{font-size:10pt;margin:1mm 0;padding-left:6mm}
"""


def _folded_view(parts: list[dict[str, Any]], vertices: np.ndarray, pattern: int) -> str:
    """A PNG (base64) of the pattern's parts folded, coloured by part, each named at its centre."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    polys = folded_polygons(parts, vertices)
    allp = np.vstack([P for ps in polys.values() for _, P in ps])
    fig = plt.figure(figsize=(9, 8), dpi=110)
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    for k, (pid, ps) in enumerate(polys.items()):
        base = part_colour(k)
        faces = [P for kind, P in ps if kind == "face"]
        ax.add_collection3d(Poly3DCollection(faces, facecolor=(*base, 0.8), edgecolor=(0.2, 0.2, 0.2, 0.5),
                                             linewidth=0.3))
        ax.add_collection3d(Poly3DCollection([P for kind, P in ps if kind != "face"],
                                             facecolor=(*(0.55 * base), 0.9), edgecolor="none"))
        c = np.vstack(faces).mean(axis=0)
        ax.text(*c, pid, fontsize=11, weight="bold", ha="center", va="center", zorder=10,
                bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.8})
    frame_view(ax, allp.min(axis=0), allp.max(axis=0), 38, -58, f"pattern {pattern}, folded", zoom=1.3)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _part_svg(part: dict[str, Any], hole: float) -> str:
    """The part flat, in its own millimetres: outline, cut-outs, creases with their fold
    angles, holes and engraved seam ids."""
    outline = np.asarray(part["outline"], float)
    lo, hi = outline.min(axis=0), outline.max(axis=0)
    pad = 6.0
    w, h = hi - lo + 2 * pad
    text_h = float(np.clip(0.022 * max(w, h), 3.0, 6.0))

    def pts(ring: Any) -> str:  # y up in the part, down in SVG
        r = np.asarray(ring, float)
        return " ".join(f"{x - lo[0] + pad:.2f},{hi[1] - y + pad:.2f}" for x, y in r)

    out = [f'<svg viewBox="0 0 {w:.1f} {h:.1f}" xmlns="http://www.w3.org/2000/svg" '
           f'font-family="Helvetica,Arial,sans-serif">']
    rings = [part["outline"], *part.get("cutouts", [])]
    d = " ".join(f"M {pts(r)} Z" for r in rings)
    out.append(f'<path d="{d}" fill="#f3f3f3" fill-rule="evenodd" stroke="#d00" stroke-width="0.5"/>')
    for f in part.get("folds", []):
        p = np.asarray(f["points"], float)
        colour = "#0050ff" if f["kind"] == "valley" else "#00a000"
        out.append(f'<polyline points="{pts(p)}" fill="none" stroke="{colour}" stroke-width="0.45" '
                   f'stroke-dasharray="2,1"/>')
    centre = outline.mean(axis=0)
    for f in part.get("folds", []):
        p = np.asarray(f["points"], float)
        a, b = p[0], p[-1]
        n = np.array([a[1] - b[1], b[0] - a[0]]) / max(float(np.linalg.norm(b - a)), ZERO)
        n = n if np.dot((a + b) / 2 - centre, n) >= 0 else -n
        m = (a + b) / 2 + 0.75 * text_h * n  # beside the crease, away from the part's middle
        ang = np.degrees(np.arctan2(-(b[1] - a[1]), b[0] - a[0]))
        ang = ang - 180 if ang > 90 else ang + 180 if ang < -90 else ang
        text = f'{"V" if f["kind"] == "valley" else "M"} {abs(float(f.get("angle", 0.0))):.0f}°'
        out.append(f'<text x="{m[0] - lo[0] + pad:.2f}" y="{hi[1] - m[1] + pad:.2f}" font-size="{text_h:.2f}" '
                   f'text-anchor="middle" dominant-baseline="central" transform="rotate({ang:.1f} '
                   f'{m[0] - lo[0] + pad:.2f} {hi[1] - m[1] + pad:.2f})" fill="#000">{escape(text)}</text>')
    for x, y in np.asarray(part.get("screws", []), float).reshape(-1, 2):
        out.append(f'<circle cx="{x - lo[0] + pad:.2f}" cy="{hi[1] - y + pad:.2f}" r="{hole / 2:.2f}" '
                   f'fill="#fff" stroke="#b000b0" stroke-width="0.4"/>')
    for lb in part.get("labels", []):
        if lb["text"].startswith("S"):
            x, y = lb["at"]
            out.append(f'<text x="{x - lo[0] + pad:.2f}" y="{hi[1] - y + pad:.2f}" font-size="{text_h:.2f}" '
                       f'text-anchor="middle" dominant-baseline="central" fill="#a05000" '
                       f'transform="rotate({-float(lb.get("angle", 0.0)):.1f} {x - lo[0] + pad:.2f} '
                       f'{hi[1] - y + pad:.2f})">{escape(lb["text"])}</text>')
    out.append("</svg>")
    return "".join(out)


def _table(head: list[str], rows: list[list[Any]]) -> str:
    th = "".join(f"<th>{escape(h)}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{escape(str(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{th}</tr>{body}</table>"


def _steps(steps: list[Any]) -> str:
    items = []
    for st in steps:
        if not st.joins:
            items.append(f"<li>Start with <b>{escape(st.part)}</b>.</li>")
        else:
            items.append(f"<li>Add <b>{escape(st.part)}</b> to {escape(', '.join(st.joins))}: bolt "
                         f"{escape(', '.join(st.seams))} ({counted(st.bolts, 'bolt')}).</li>")
    return "<ol>" + "".join(items) + "</ol>"


def _unbolted(seams: list[UnboltedSeam], vertices: np.ndarray) -> str:
    """The seams no bolt closes, by id, with their parts and length, and what to do instead."""
    if not seams:
        return ""
    rows = [[u.seam, " / ".join(u.parts), f"{np.linalg.norm(vertices[u.edge[0]] - vertices[u.edge[1]]):.0f}"]
            for u in seams]
    return ("<h2>Seams with no bolts</h2><p>These edges just meet: too short for a bolt, or a flange there "
            "would lie on other steel. Join them another way (a strap, a pop rivet, tape or a weld "
            "bead) once both parts are in place.</p>" + _table(["seam", "parts", "length (mm)"], rows))


def write_assembly_sheet(path: str | Path, parts: list[dict[str, Any]], vertices: np.ndarray, plan: Assembly,
                         hole: float, title: str = "assembly") -> None:
    """The document (see module docstring) for the part records of parts.json, folded onto
    the surface ``vertices`` (n, 3), following ``plan``."""
    b = plan.bill
    pages = [
        f'<section class="page"><h1>{escape(title)}: assembly sheet</h1>'
        + _table(["item", "count"], [["parts", b.parts], [f"{b.fastener} x {b.bolt_length_mm} screws", b.bolts],
                                     [f"{b.fastener} nuts", b.nuts], [f"{b.fastener} washers", b.washers],
                                     ["seams with no bolts (listed below)" if b.unbolted else "seams with no bolts",
                                      b.unbolted_seams]])
        + _unbolted(b.unbolted, vertices)
        + "<h2>Joining the patterns</h2>" + _steps(plan.joining)
        + "<p>Fold every part first: each crease to the angle written on it in the drawings "
          "(V valley, M mountain, seen from the engraved side, the side marked UP). Then build each "
          "pattern in the order given on its page, and join the patterns last.</p></section>"]
    by_id = {p["id"]: p for p in parts}
    for pa in plan.patterns:
        mine = [by_id[i] for i in pa.parts]
        rows = [[p["id"], len(p.get("faces", [])), len(p.get("screws", [])),
                 ", ".join(f'{sm["id"]}→{sm["with"]}' for sm in p.get("seams", []))] for p in mine]
        img = _folded_view(mine, vertices, pa.pattern)
        pages.append(
            f'<section class="page"><h2>Pattern {pa.pattern}: {counted(len(mine), "part")}, {counted(pa.bolts, "bolt")}</h2>'
            f'<div class="cols"><img class="view" alt="pattern {pa.pattern} folded" src="data:image/png;base64,{img}">'
            f'<div>{_table(["part", "faces", "holes", "seams (id → part)"], rows)}'
            f'<h2>Building order</h2>{_steps(pa.steps)}</div></div></section>')
        for i in range(0, len(mine), 4):
            figs = "".join(f"<figure><figcaption>{escape(p['id'])} (pattern {pa.pattern}), "
                           f"{len(p.get('folds', []))} creases</figcaption>{_part_svg(p, hole)}</figure>"
                           for p in mine[i:i + 4])
            pages.append(f'<section class="page"><h2>Pattern {pa.pattern}, parts flat: fold angles</h2>'
                         f'<div class="grid">{figs}</div></section>')
    doc = (f'<!DOCTYPE html><html><head><meta charset="utf-8"><title>{escape(title)}: assembly sheet</title>'
           f"<style>{_CSS}</style></head><body>{''.join(pages)}</body></html>")
    with atomic_write(path, "w") as fh:
        fh.write(doc)
