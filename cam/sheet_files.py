"""Per-sheet outputs: DXF and SVG with one layer per operation, a PNG preview with the
cut order and travel drawn, the ``.gcode`` with its JSON sidecar, and ``summary.json``."""

from __future__ import annotations

import io
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import numpy as np

from sfs_base.files import atomic_write, write_json
from sfs_base.text import counted

from .dxf_raw import DxfRecords, splice_entities
from .job import Job, SheetJob
from .prepare import Contour

__all__ = ["SHEET_LAYERS", "FOLD_LAYERS", "SHEET_OUTLINE", "KERF_NOTE", "layer_of", "write_sheet_dxf", "write_sheet_svg", "write_sheet_png", "write_sheet",
           "write_job"]

#: layer → (DXF colour index, the same colour as RGB for SVG and the DXF layer): one palette,
#: so a LightBurn user gets the same layers from either file
SHEET_LAYERS = {"CUT": (1, "#ff0000"), "PERFORATE_VALLEY": (5, "#0000ff"), "PERFORATE_MOUNTAIN": (4, "#00ffff"),
                "HOLES": (6, "#ff00ff"), "ENGRAVE": (3, "#00ff00")}
#: with solid fold lines (for a program that perforates a line itself, as LightBurn's
#: perforation mode does): each fold whole, through its bridges, on a layer of its own
FOLD_LAYERS = {"FOLD_VALLEY": (5, "#0000ff"), "FOLD_MOUNTAIN": (4, "#00ffff")}
#: the stock outline: for reference only, never cut (DXF: off and not plotted; SVG: hidden)
SHEET_OUTLINE = ("SHEET", 8, "#808080")
KERF_NOTE = "geometry already kerf-compensated: do not offset it again"


def layer_of(c: Contour, solid_folds: bool = False) -> str:
    """The layer of a contour: valley and mountain perforations apart, so the shop can tell
    them from the files (and give them their own settings in LightBurn)."""
    if c.kind == "perforate":
        kind = "FOLD" if solid_folds else "PERFORATE"
        return f"{kind}_MOUNTAIN" if c.fold == "mountain" else f"{kind}_VALLEY"
    return {"outline": "CUT", "cutout": "CUT", "hole": "HOLES", "engrave": "ENGRAVE"}[c.kind]


def _lit_runs(c, solid_folds: bool = False) -> list[np.ndarray]:
    """The polylines a contour actually cuts (perforations split at their bridges, or whole
    with ``solid_folds``)."""
    pts, offs = c.path()  # lead-in and overcut included
    if solid_folds and c.kind == "perforate":
        return [pts]
    if not offs.any():
        return [pts]
    runs, cur = [], [pts[0]]
    for k, off in enumerate(offs):
        if off:
            if len(cur) > 1:
                runs.append(np.array(cur))
            cur = [pts[k + 1]]
        else:
            cur.append(pts[k + 1])
    if len(cur) > 1:
        runs.append(np.array(cur))
    return runs


@contextmanager
def _fixed_metadata(on: bool) -> Iterator[None]:
    """ezdxf's fixed dates and GUIDs while a reproducible DXF is made (it is a global option)."""
    import ezdxf

    old = ezdxf.options.write_fixed_meta_data_for_testing
    ezdxf.options.write_fixed_meta_data_for_testing = on or old
    try:
        yield
    finally:
        ezdxf.options.write_fixed_meta_data_for_testing = old


def write_sheet_dxf(path: Path, sj: SheetJob, kerf: float = 0.0, reproducible: bool = False,
                    solid_folds: bool = False) -> None:
    """R2010, mm; one layer per operation; the stock outline on a layer that is off; real
    extents; byte-identical across runs when ``reproducible``. Holes cut as circles are
    CIRCLE entities; with ``solid_folds`` each fold line is one polyline on FOLD_VALLEY or
    FOLD_MOUNTAIN instead of its dashes."""
    with _fixed_metadata(reproducible):
        _write_sheet_dxf(path, sj, kerf, solid_folds)


def _layers(solid_folds: bool) -> dict[str, tuple[int, str]]:
    if not solid_folds:
        return SHEET_LAYERS
    return {k: v for k, v in SHEET_LAYERS.items() if not k.startswith("PERFORATE")} | FOLD_LAYERS


def _write_sheet_dxf(path: Path, sj: SheetJob, kerf: float, solid_folds: bool) -> None:
    import ezdxf

    doc = ezdxf.new("R2010", setup=False)
    doc.header["$INSUNITS"] = 4
    w, h = sj.sheet.width, sj.sheet.height
    doc.header.custom_vars.append("sfs-cam kerf", f"{KERF_NOTE} ({kerf:g} mm)")
    for name, (colour, rgb) in _layers(solid_folds).items():
        entry = doc.layers.add(name, color=colour)
        entry.rgb = (int(rgb[1:3], 16), int(rgb[3:5], 16), int(rgb[5:7], 16))
    sheet_layer = doc.layers.add(SHEET_OUTLINE[0], color=SHEET_OUTLINE[1])
    sheet_layer.off()
    sheet_layer.dxf.plot = 0
    msp = doc.modelspace()
    # real extents: everything is on the sheet. ezdxf copies the layout's extents into the
    # header on write unless the layout's minimum is the origin (a falsy vector): set both
    msp.dxf.extmin, msp.dxf.extmax = (0.0, 0.0, 0.0), (float(w), float(h), 0.0)
    doc.header["$EXTMIN"], doc.header["$EXTMAX"] = (0.0, 0.0, 0.0), (float(w), float(h), 0.0)
    msp.dxf.limmin, msp.dxf.limmax = (0.0, 0.0), (float(w), float(h))
    raw = DxfRecords(doc)  # the thousands of polylines and dashes as text: ezdxf objects cost 10x
    for c in sj.toolpath.contours:
        layer = layer_of(c, solid_folds)
        if c.circle is not None and c.segments_off is None:
            msp.add_circle(c.circle[:2], c.circle[2], dxfattribs={"layer": layer})  # exact, one entity
            start, a0, clockwise = c.circle_entry()
            if c.lead_in is not None:
                raw.line(c.lead_in, start, layer)
            if c.overcut > 0:  # cut again past the start: an arc of the circle (DXF arcs run anticlockwise)
                a1 = a0 + (-1 if clockwise else 1) * min(c.overcut / c.circle[2], np.pi)
                lo, hi = sorted((np.degrees(a0), np.degrees(a1)))
                msp.add_arc(c.circle[:2], c.circle[2], lo, hi, dxfattribs={"layer": layer})
        elif c.closed and c.segments_off is None:
            raw.lwpolyline(c.points, layer, closed=True)
            if c.lead_in is not None:
                raw.line(c.lead_in, c.points[0], layer)
        else:
            for run in _lit_runs(c, solid_folds):
                raw.lwpolyline(run, layer)
    msp.add_lwpolyline([(0, 0), (w, 0), (w, h), (0, h)], close=True, dxfattribs={"layer": SHEET_OUTLINE[0]})
    text = io.StringIO()
    doc.write(text)  # after the records took their handles: $HANDSEED is past them
    with atomic_write(path) as fh:
        fh.write(splice_entities(text.getvalue(), raw.text()))


def write_sheet_svg(path: Path, sj: SheetJob, solid_folds: bool = False) -> None:
    """One group per layer (as the DXF's), y up as on the machine; holes cut as circles are
    ``<circle>``; ``solid_folds`` as in :func:`write_sheet_dxf`."""
    w, h = sj.sheet.width, sj.sheet.height
    layers = _layers(solid_folds)
    groups: dict[str, list[str]] = {k: [] for k in layers}
    for c in sj.toolpath.contours:
        if c.circle is not None and c.segments_off is None:
            cx, cy, r = c.circle
            groups[layer_of(c)].append(f'<circle cx="{cx:.3f}" cy="{h - cy:.3f}" r="{r:.4f}"/>')
            start, a0, clockwise = c.circle_entry()
            if c.lead_in is not None:
                groups[layer_of(c)].append(f'<line x1="{c.lead_in[0]:.3f}" y1="{h - c.lead_in[1]:.3f}" '
                                           f'x2="{start[0]:.3f}" y2="{h - start[1]:.3f}"/>')
            if c.overcut > 0:  # y is down in SVG: a falling angle on the machine rises there (sweep 1)
                a1 = a0 + (-1 if clockwise else 1) * min(c.overcut / r, np.pi)
                groups[layer_of(c)].append(
                    f'<path d="M {start[0]:.3f} {h - start[1]:.3f} A {r:.4f} {r:.4f} 0 0 {1 if clockwise else 0} '
                    f'{cx + r * np.cos(a1):.3f} {h - cy - r * np.sin(a1):.3f}"/>')
            continue
        for run in _lit_runs(c, solid_folds):
            pts = " ".join(f"{x:.3f},{h - y:.3f}" for x, y in run)
            groups[layer_of(c, solid_folds)].append(f'<polyline points="{pts}"/>')
    body = []
    for name, items in groups.items():
        body.append(f'<g id="{name}" fill="none" stroke="{layers[name][1]}" stroke-width="0.2">')
        body += ["  " + it for it in items]
        body.append("</g>")
    svg = (f'<?xml version="1.0" encoding="UTF-8"?>\n<svg xmlns="http://www.w3.org/2000/svg" '
           f'width="{w:g}mm" height="{h:g}mm" viewBox="0 0 {w:g} {h:g}">\n'
           f'<desc>{KERF_NOTE}</desc>\n'
           f'<g id="{SHEET_OUTLINE[0]}" style="display:none"><rect x="0" y="0" width="{w:g}" height="{h:g}" '
           f'fill="none" stroke="{SHEET_OUTLINE[2]}" stroke-width="0.5"/></g>\n'
           + "\n".join(body) + "\n</svg>\n")
    with atomic_write(path) as fh:
        fh.write(svg)


def write_sheet_png(path: Path, sj: SheetJob, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    w, h = sj.sheet.width, sj.sheet.height
    fig, ax = plt.subplots(figsize=(12, 12 * h / w + 0.6), dpi=150)  # 1,800 px across: labels stay apart
    ax.add_patch(plt.Rectangle((0, 0), w, h, fill=False, ec="#888", lw=1))
    segs: dict[str, list[np.ndarray]] = {k: [] for k in SHEET_LAYERS}
    for c in sj.toolpath.contours:
        segs[layer_of(c)] += _lit_runs(c)
    for name, runs in segs.items():
        if runs:
            ax.add_collection(LineCollection(runs, colors=SHEET_LAYERS[name][1], linewidths=0.5))
    at = np.zeros(2)
    travel = []
    for c in sj.toolpath.contours:
        travel.append(np.array([at, c.points[0]]))
        at = c.points[0] if c.closed else c.points[-1]
    ax.add_collection(LineCollection(travel, colors="#999999", linewidths=0.3, linestyles="dashed"))
    outlines = [c for c in sj.toolpath.contours if c.kind == "outline"]
    for k, c in enumerate(outlines):
        x, y = c.points.mean(axis=0)
        ax.text(x, y, f"{k + 1}\n{c.part}", ha="center", va="center", fontsize=7)
    from matplotlib.lines import Line2D

    used = [name for name, runs in segs.items() if runs]
    ax.legend(handles=[Line2D([], [], color=SHEET_LAYERS[n][1], lw=1.5, label=n.lower().replace("_", " "))
                       for n in used] + [Line2D([], [], color="#999999", lw=1, ls="dashed", label="travel (beam off)")],
              fontsize=7, loc="upper right", framealpha=0.9)
    ax.set_xlim(-10, w + 10)
    ax.set_ylim(-10, h + 10)
    ax.set_aspect("equal")
    ax.set_title(title or f"sheet {sj.sheet.index + 1}: cut order (numbers), travel dashed", fontsize=9)
    fig.tight_layout()
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png")
    plt.close(fig)


def write_sheet(sj: SheetJob, stem: Path, material: str, machine: str, title: str, of: int = 1, kerf: float = 0.0,
                reproducible: bool = False, solid_folds: bool = False, **sidecar: object) -> list[Path]:
    """One sheet's DXF, SVG, PNG (``title`` over it), G-code and JSON sidecar at ``stem``
    (the sidecar's fields, then ``sidecar``'s)."""
    write_sheet_dxf(stem.with_suffix(".dxf"), sj, kerf, reproducible, solid_folds)
    write_sheet_svg(stem.with_suffix(".svg"), sj, solid_folds)
    write_sheet_png(stem.with_suffix(".png"), sj, title)
    with atomic_write(stem.with_suffix(".gcode")) as fh:
        fh.write("\n".join(sj.gcode) + "\n")
    xs = np.vstack([c.points for c in sj.toolpath.contours]) if sj.toolpath.contours else np.zeros((1, 2))
    write_json(stem.with_suffix(".json"), {
        "gcode": stem.with_suffix(".gcode").name, "sheet": sj.sheet.index + 1, "of": of,
        "sheet_mm": [sj.sheet.width, sj.sheet.height], "material": material,
        "machine": machine, "estimated_seconds": sj.seconds,
        "bounds_mm": [xs.min(axis=0).tolist(), xs.max(axis=0).tolist()],
        "parts": [{"id": p.part, "rotation": p.rotation, "translation": list(p.translation)}
                  for p in sj.sheet.placements],
        "cut_length_mm": sj.toolpath.cut_length, "travel_mm": sj.toolpath.travel,
        "lines": len(sj.gcode), **sidecar})
    return [stem.with_suffix(s) for s in (".dxf", ".svg", ".png", ".gcode", ".json")]


def write_job(job: Job, outdir: Path, solid_folds: bool = False) -> list[Path]:
    """Every sheet's DXF, SVG, PNG, G-code and sidecar, and ``summary.json``;
    ``solid_folds`` draws the fold lines whole in the DXF and SVG (the G-code perforates)."""
    out: list[Path] = []
    n = len(job.sheets)
    for sj in job.sheets:
        title = (f"sheet {sj.sheet.index + 1} of {n}: {counted(len(sj.sheet.placements), 'part')}, "
                 f"{sj.utilisation:.0%} used, cut order numbered, travel dashed")
        out += write_sheet(sj, outdir / f"sheet-{sj.sheet.index + 1:02d}", job.material.name, job.machine.name, title,
                           n, job.material.kerf, job.summary.reproducible, solid_folds)
    write_json(outdir / "summary.json", job.summary.to_json())
    out.append(outdir / "summary.json")
    return out
