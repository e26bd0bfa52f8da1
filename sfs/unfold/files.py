"""Writing parts: ``parts.json`` (the hand-over to CAM), DXF and SVG per part, an overview.

Coordinates are millimetres with every part moved so its bounding box starts at (0, 0).
DXF is R2010 with ``$INSUNITS = 4`` and layers CUT, FOLD_VALLEY, FOLD_MOUNTAIN, SCREW and
LABEL; SVG has the same layers as groups. All writes are atomic.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape

import numpy as np

from sfs_base.errors import GeometryError
from sfs_base.files import atomic_write, write_json
from sfs_base.text import counted

from .assembly import Assembly, assembly_plan
from .assembly_sheet import write_assembly_sheet
from .fold_files import write_part_folds
from .foldback import TOLERANCE_MM, fold_back
from .folded_files import PART_SHADES, write_folded_glb, write_folded_views
from .folding_files import write_folding
from .parts import Part
from .unfolding import Unfolding, UnfoldReport

__all__ = ["LAYERS", "CREASE_COLOURS", "part_record", "write_parts_json", "write_part_dxf", "write_part_svg", "write_overview",
           "write_assembly", "write_unfolding"]

#: layer → (DXF colour index, SVG colour)
LAYERS = {
    "CUT": (1, "#ff0000"),
    "FOLD_VALLEY": (5, "#0000ff"),
    "FOLD_MOUNTAIN": (3, "#00a000"),
    "SCREW": (6, "#ff00ff"),
    "LABEL": (7, "#000000"),
}


def _origin(p: Part) -> np.ndarray:
    return p.outline.min(axis=0)


def part_record(p: Part, hole: float) -> dict[str, Any]:
    """One entry of ``parts.json``, in part-local millimetres."""
    o = _origin(p)

    def ring(r: np.ndarray) -> list[list[float]]:
        return np.round(r - o, 6).tolist()

    return {
        "id": p.id,
        "pattern": p.pattern,
        "outline": ring(p.outline),
        "cutouts": [ring(c) for c in p.cutouts],
        "placement": {"rotation": 0.0, "translation": np.round(o, 6).tolist()},  # part-local → pattern
        "folds": [{"kind": f.kind, "points": ring(f.points), "between": list(f.between), "angle": round(f.angle, 9),
                   "edge": list(f.edge)} for f in p.folds],
        "regions": [{"id": r.id, "kind": r.kind, "polygon": ring(r.polygon), "face": r.face,
                     "vertices": list(r.vertices)} for r in p.regions],
        "screws": ring(p.screws) if len(p.screws) else [],
        "labels": [{"text": lb.text, "at": np.round(lb.at - o, 6).tolist(), "height": round(lb.height, 6),
                    "angle": round(float(np.degrees(lb.angle)), 6)} for lb in p.labels],
        "faces": p.faces.tolist(),
        "neighbours": p.neighbours,
        "seams": [{"id": sm.id, "with": sm.other, "edge": list(sm.edge), "bolts": sm.bolts, "join": sm.join}
                  for sm in p.seams],
        "hole_diameter_hint": hole,
    }


#: parts.json format: 2 adds placements, regions (faces with their surface vertices, tuck
#: halves, flanges) and, per crease, the regions it joins, its angle and its surface edge;
#: per part its seams (id, the part across, surface edge, bolts, join), and at the top what the
#: parts were made for (sheet thickness, tuck width, fastener and hole) — additions readers
#: of 2 may ignore
PARTS_FORMAT = 2


def write_parts_json(path: str | Path, u: Unfolding, hole: float) -> None:
    r = u.report
    made_for = {"thickness_mm": r.thickness_mm, "tuck_width_mm": r.tuck_width_mm, "fastener": r.fastener, "hole_mm": hole}
    write_json(path, {"format": PARTS_FORMAT, "units": "mm", "made_for": made_for,
                      "parts": [part_record(p, hole) for p in u.parts]})


def write_part_dxf(path: str | Path, p: Part, hole: float) -> None:
    import ezdxf

    doc = ezdxf.new("R2010", setup=False)
    doc.header["$INSUNITS"] = 4
    doc.header["$MEASUREMENT"] = 1
    for name, (colour, _) in LAYERS.items():
        doc.layers.add(name, color=colour)
    msp = doc.modelspace()
    o = _origin(p)
    msp.add_lwpolyline((p.outline - o).tolist(), close=True, dxfattribs={"layer": "CUT"})
    for c in p.cutouts:
        msp.add_lwpolyline((c - o).tolist(), close=True, dxfattribs={"layer": "CUT"})
    for f in p.folds:
        layer = "FOLD_VALLEY" if f.kind == "valley" else "FOLD_MOUNTAIN"
        msp.add_lwpolyline((f.points - o).tolist(), dxfattribs={"layer": layer})
    for h in p.screws:
        msp.add_circle((h - o).tolist(), hole / 2, dxfattribs={"layer": "SCREW"})
    for lb in p.labels:
        t = msp.add_text(lb.text, height=lb.height, rotation=float(np.degrees(lb.angle)), dxfattribs={"layer": "LABEL"})
        t.set_placement((lb.at - o).tolist(), align=ezdxf.enums.TextEntityAlignment.MIDDLE_CENTER)
    with atomic_write(path) as fh:
        doc.write(fh)


def write_part_svg(path: str | Path, p: Part, hole: float) -> None:
    o = _origin(p)
    size = p.outline.max(axis=0) - o
    w, h = float(size[0]), float(size[1])

    def pts(r: np.ndarray) -> str:
        q = r - o
        return " ".join(f"{x:.4f},{h - y:.4f}" for x, y in q)

    groups: dict[str, list[str]] = {k: [] for k in LAYERS}
    for ring in (p.outline, *p.cutouts):
        groups["CUT"].append(f'<polygon points="{pts(ring)}"/>')
    for f in p.folds:
        groups["FOLD_VALLEY" if f.kind == "valley" else "FOLD_MOUNTAIN"].append(f'<polyline points="{pts(f.points)}"/>')
    for c in p.screws:
        x, y = c - o
        groups["SCREW"].append(f'<circle cx="{x:.4f}" cy="{h - y:.4f}" r="{hole / 2:.4f}"/>')
    for lb in p.labels:
        x, y = lb.at - o
        groups["LABEL"].append(f'<text x="{x:.3f}" y="{h - y:.3f}" font-size="{lb.height:.2f}" '
                               f'transform="rotate({-np.degrees(lb.angle):.3f} {x:.3f} {h - y:.3f})" '
                               f'text-anchor="middle" dominant-baseline="middle" stroke="none" '
                               f'fill="{LAYERS["LABEL"][1]}">{escape(lb.text)}</text>')
    body = []
    for name, items in groups.items():
        colour = LAYERS[name][1]
        body.append(f'<g id="{name}" inkscape:groupmode="layer" inkscape:label="{name}" fill="none" '
                    f'stroke="{colour}" stroke-width="0.1">')
        body.extend("  " + it for it in items)
        body.append("</g>")
    svg = (f'<?xml version="1.0" encoding="UTF-8"?>\n'
           f'<svg xmlns="http://www.w3.org/2000/svg" '
           f'xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape" '
           f'width="{w:.3f}mm" height="{h:.3f}mm" viewBox="0 0 {w:.4f} {h:.4f}">\n'
           f'<title>{escape(p.id)}</title>\n' + "\n".join(body) + "\n</svg>\n")
    with atomic_write(path) as fh:
        fh.write(svg)


#: the creases' colours in the overviews (valley blue, mountain green)
CREASE_COLOURS = {"valley": "#1f4fd0", "mountain": "#16a016"}


def _draw_pattern(ax: Any, mine: list[Part], k: int) -> None:
    """One pattern's parts: shaded, creases by kind, holes, each part's name; with a legend.
    The creases of each kind are one collection and the holes one marker set: a kit has
    over a thousand creases, and a line each made this the slowest file of the run."""
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    for i, p in enumerate(mine):
        ax.fill(*p.outline.T, color=PART_SHADES[i % len(PART_SHADES)], alpha=0.55, ec="#d00", lw=0.6)
        for c in p.cutouts:
            ax.fill(*c.T, color="white", ec="#d00", lw=0.4)
        ax.text(*p.labels[0].at, p.id, ha="center", va="center", fontsize=8, weight="bold")
    for kind, colour in (("valley", CREASE_COLOURS["valley"]), ("mountain", CREASE_COLOURS["mountain"])):
        lines = [f.points for p in mine for f in p.folds if f.kind == kind]
        if lines:
            ax.add_collection(LineCollection(lines, colors=colour, linewidths=0.35))
    screws = [p.screws for p in mine if len(p.screws)]
    if screws:
        ax.plot(*np.vstack(screws).T, "o", ms=1.2, color="#b000b0", ls="none")
    ax.set_aspect("equal")
    ax.set_title(f"pattern {k}: {counted(len(mine), 'part')}", fontsize=9)
    ax.tick_params(labelsize=7)
    ax.legend(handles=[Line2D([], [], color="#d00", lw=1, label="cut"),
                       Line2D([], [], color=CREASE_COLOURS["valley"], lw=1, label="valley fold"),
                       Line2D([], [], color=CREASE_COLOURS["mountain"], lw=1, label="mountain fold"),
                       Line2D([], [], color="#b000b0", marker="o", lw=0, ms=3, label="screw hole")],
              fontsize=7, loc="upper right", framealpha=0.8)  # "best" scans every line drawn


def write_overview(path: str | Path, u: Unfolding) -> None:
    """All patterns side by side (``path``), and each alone, larger, in ``overview-K.png`` next
    to it: parts shaded, creases coloured by kind, holes, names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    patterns = sorted({p.pattern for p in u.parts})
    png = {"compress_level": 1}  # pictures for a screen: zlib's fastest level, a few % larger
    fig, axes = plt.subplots(1, len(patterns), figsize=(6 * len(patterns), 6.5), dpi=110, squeeze=False)
    for ax, k in zip(axes[0], patterns):
        _draw_pattern(ax, [p for p in u.parts if p.pattern == k], k)
    fig.subplots_adjust(left=0.04, right=0.99, bottom=0.05, top=0.95, wspace=0.12)  # tight_layout measures text
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png", pil_kwargs=png)
    plt.close(fig)
    for k in patterns:
        fig, ax = plt.subplots(figsize=(9, 8), dpi=110)
        _draw_pattern(ax, [p for p in u.parts if p.pattern == k], k)
        fig.subplots_adjust(left=0.07, right=0.98, bottom=0.06, top=0.95)
        with atomic_write(Path(path).with_name(f"overview-{k}.png"), "wb") as fh:
            fig.savefig(fh, format="png", pil_kwargs=png)
        plt.close(fig)


def write_assembly(path: str | Path, u: Unfolding, plan: Assembly) -> None:
    """Which part joins which (with the number of seam edges), the building order and the
    bill of materials."""
    write_json(path, {"parts": {p.id: {"pattern": p.pattern, "faces": len(p.faces), "joins": p.neighbours}
                                for p in u.parts}, "plan": plan.to_json()})


def write_unfolding(u: Unfolding, folder: str | Path, hole: float, thickness: float = 0.5,
                    allow_collisions: bool = False) -> UnfoldReport:
    """Everything ``sfs-cam unfold`` writes: parts.json, DXF and SVG per part, overview,
    assembly map and report. The parts.json written is read back and folded onto the
    surface (:func:`~sfs.unfold.foldback.fold_back`); returns the report with that fold-back.
    Raises :class:`GeometryError` when the folded parts miss the surface by more than
    :data:`~sfs.unfold.foldback.TOLERANCE_MM`, or — unless ``allow_collisions`` — when
    folded tucks, flanges or faces run through each other deeper than the sheet is thick
    (write into a staged folder: nothing is left)."""
    out = Path(folder)
    write_parts_json(out / "parts.json", u, hole)
    written = json.loads((out / "parts.json").read_text(encoding="utf-8"))
    fb = fold_back(written["parts"], u.surface.vertices, str(out / "parts.json"), thickness)
    if fb.unpaired_holes:
        raise GeometryError(f"{fb.unpaired_holes} screw holes of the written parts meet no hole across their seam "
                            "when folded back")
    if fb.worst_mm > TOLERANCE_MM:
        raise GeometryError(f"the written parts fold back {fb.worst_mm:.3g} mm off the surface (part "
                            f"{fb.worst_part}; at most {TOLERANCE_MM} mm is allowed)")
    if fb.collision_count and not allow_collisions:
        c = fb.collisions[0]
        raise GeometryError(f"folded back, {fb.collision_count} of the {fb.flaps} tucks and flanges run through "
                            f"another tuck, flange or face deeper than the sheet's {thickness:g} mm (deepest "
                            f"{c.depth_mm:.2f} mm: {c.a} and {c.b}): more patterns (--patterns) or parts "
                            "(--parts) make smaller, shallower tucks; --allow-collisions writes the parts anyway "
                            "and lists every collision in report.json")
    write_folded_glb(out / "folded.glb", written["parts"], u.surface.vertices)
    write_folded_views(out, written["parts"], u.surface.vertices)
    docs = write_part_folds(out / "fold", written["parts"], u.surface.vertices)
    folding, paths = write_folding(out, docs, written["parts"], thickness)
    report = replace(u.report, fold_back=fb, folding=folding)
    for part in u.parts:
        write_part_dxf(out / "dxf" / f"{part.id}.dxf", part, hole)
        write_part_svg(out / "svg" / f"{part.id}.svg", part, hole)
    write_overview(out / "overview.png", u)
    plan = assembly_plan(written["parts"], thickness, u.report.fastener)
    write_assembly(out / "assembly.json", u, plan)
    write_assembly_sheet(out / "assembly.html", written["parts"], u.surface.vertices, plan, hole,
                         title=f"{counted(len(u.parts), 'part')} in {counted(len(u.patterns), 'pattern')}",
                         folding={p.part: p for p in paths})
    write_json(out / "report.json", report.to_json())
    return report
