"""Per-sheet outputs: DXF and SVG with one layer per operation, a PNG preview with the
cut order and travel drawn, the ``.gcode`` with its JSON sidecar, and ``summary.json``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sfs.io import atomic_write, write_json

from .job import Job, SheetJob

__all__ = ["SHEET_LAYERS", "layer_of", "write_sheet_dxf", "write_sheet_svg", "write_sheet_png", "write_job"]

#: layer → (DXF colour index, SVG colour)
SHEET_LAYERS = {"CUT": (1, "#ff0000"), "PERFORATE": (5, "#0000ff"), "HOLES": (6, "#ff00ff"),
                "ENGRAVE": (3, "#00a000")}


def layer_of(kind: str) -> str:
    return {"outline": "CUT", "cutout": "CUT", "hole": "HOLES", "perforate": "PERFORATE", "engrave": "ENGRAVE"}[kind]


def _lit_runs(c) -> list[np.ndarray]:
    """The polylines a contour actually cuts (perforations split at their bridges)."""
    pts, offs = c.path()  # lead-in and overcut included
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


def write_sheet_dxf(path: Path, sj: SheetJob) -> None:
    import ezdxf

    doc = ezdxf.new("R2010", setup=False)
    doc.header["$INSUNITS"] = 4
    for name, (colour, _) in SHEET_LAYERS.items():
        doc.layers.add(name, color=colour)
    msp = doc.modelspace()
    w, h = sj.sheet.width, sj.sheet.height
    for c in sj.toolpath.contours:
        layer = layer_of(c.kind)
        if c.closed and c.segments_off is None:
            msp.add_lwpolyline(c.points.tolist(), close=True, dxfattribs={"layer": layer})
            if c.lead_in is not None:
                msp.add_line(tuple(c.lead_in), tuple(c.points[0]), dxfattribs={"layer": layer})
        else:
            for run in _lit_runs(c):
                msp.add_lwpolyline(run.tolist(), dxfattribs={"layer": layer})
    msp.add_lwpolyline([(0, 0), (w, 0), (w, h), (0, h)], close=True, dxfattribs={"layer": "0"})
    with atomic_write(path) as fh:
        doc.write(fh)


def write_sheet_svg(path: Path, sj: SheetJob) -> None:
    w, h = sj.sheet.width, sj.sheet.height
    groups: dict[str, list[str]] = {k: [] for k in SHEET_LAYERS}
    for c in sj.toolpath.contours:
        for run in _lit_runs(c):
            pts = " ".join(f"{x:.3f},{h - y:.3f}" for x, y in run)
            groups[layer_of(c.kind)].append(f'<polyline points="{pts}"/>')
    body = []
    for name, items in groups.items():
        body.append(f'<g id="{name}" fill="none" stroke="{SHEET_LAYERS[name][1]}" stroke-width="0.2">')
        body += ["  " + it for it in items]
        body.append("</g>")
    svg = (f'<?xml version="1.0" encoding="UTF-8"?>\n<svg xmlns="http://www.w3.org/2000/svg" '
           f'width="{w:g}mm" height="{h:g}mm" viewBox="0 0 {w:g} {h:g}">\n'
           f'<rect x="0" y="0" width="{w:g}" height="{h:g}" fill="none" stroke="#888888" stroke-width="0.5"/>\n'
           + "\n".join(body) + "\n</svg>\n")
    with atomic_write(path) as fh:
        fh.write(svg)


def write_sheet_png(path: Path, sj: SheetJob, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    w, h = sj.sheet.width, sj.sheet.height
    fig, ax = plt.subplots(figsize=(12, 12 * h / w + 0.6), dpi=100)
    ax.add_patch(plt.Rectangle((0, 0), w, h, fill=False, ec="#888", lw=1))
    segs: dict[str, list[np.ndarray]] = {k: [] for k in SHEET_LAYERS}
    for c in sj.toolpath.contours:
        segs[layer_of(c.kind)] += _lit_runs(c)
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
    ax.set_xlim(-10, w + 10)
    ax.set_ylim(-10, h + 10)
    ax.set_aspect("equal")
    ax.set_title(title or f"sheet {sj.sheet.index + 1}: cut order (numbers), travel dashed", fontsize=9)
    fig.tight_layout()
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png")
    plt.close(fig)


def write_job(job: Job, outdir: Path) -> list[Path]:
    """Every sheet's DXF, SVG, PNG, G-code and sidecar, and ``summary.json``."""
    out: list[Path] = []
    n = len(job.sheets)
    for sj in job.sheets:
        stem = outdir / f"sheet-{sj.sheet.index + 1:02d}"
        write_sheet_dxf(stem.with_suffix(".dxf"), sj)
        write_sheet_svg(stem.with_suffix(".svg"), sj)
        write_sheet_png(stem.with_suffix(".png"), sj,
                        f"sheet {sj.sheet.index + 1} of {n}: {len(sj.sheet.placements)} parts, "
                        f"{sj.utilisation:.0%} used, cut order numbered, travel dashed")
        with atomic_write(stem.with_suffix(".gcode")) as fh:
            fh.write("\n".join(sj.gcode) + "\n")
        xs = np.vstack([c.points for c in sj.toolpath.contours]) if sj.toolpath.contours else np.zeros((1, 2))
        write_json(stem.with_suffix(".json"), {
            "gcode": stem.with_suffix(".gcode").name, "sheet": sj.sheet.index + 1, "of": n,
            "sheet_mm": [sj.sheet.width, sj.sheet.height], "material": job.material.name,
            "machine": job.machine.name, "estimated_seconds": sj.seconds,
            "bounds_mm": [xs.min(axis=0).tolist(), xs.max(axis=0).tolist()],
            "parts": [{"id": p.part, "rotation": p.rotation, "translation": list(p.translation)}
                      for p in sj.sheet.placements],
            "cut_length_mm": sj.toolpath.cut_length, "travel_mm": sj.toolpath.travel,
            "lines": len(sj.gcode)})
        out += [stem.with_suffix(s) for s in (".dxf", ".svg", ".png", ".gcode", ".json")]
    write_json(outdir / "summary.json", job.summary.to_json())
    out.append(outdir / "summary.json")
    return out
