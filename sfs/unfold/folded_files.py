"""The folded assembly, computed from the written parts: a GLB with one node per part
(faces in the part's colour, tucks and flanges darker) and PNGs from three views."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sfs_base.files import atomic_write

from ..preview import frame_view, save_figure
from .foldback import folded_polygons

__all__ = ["write_folded_glb", "write_folded_views", "part_colour", "FOLDED_VIEWS", "PART_SHADES"]

#: a pattern's parts in the overviews and the assembly sheet, in order (hues that are not the
#: creases' blue and green, nor the grey of the parts already built in a step's view)
PART_SHADES = ("#f4c27a", "#e89fa3", "#c9b2d9", "#d9c89b", "#f2a477", "#c49c7a", "#e6d370", "#d7a7c9")

#: (elevation, azimuth) of the folded views
FOLDED_VIEWS = ((24, -58), (12, 30), (-35, -90))  # the last from below: the tucks behind


def part_colour(k: int) -> np.ndarray:
    """The colour of the k-th part in the folded pictures (RGB in [0, 1])."""
    import matplotlib

    return np.array(matplotlib.colormaps["tab20"](k % 20)[:3])


def _fan(poly: np.ndarray, offset: int) -> list[list[int]]:
    return [[offset, offset + i, offset + i + 1] for i in range(1, len(poly) - 1)]


def write_folded_glb(path: str | Path, parts: list[dict[str, Any]], vertices: np.ndarray) -> None:
    """One trimesh node per part: its folded faces, tucks and flanges (fan-triangulated)."""
    import trimesh

    scene = trimesh.Scene()
    for k, (pid, polys) in enumerate(folded_polygons(parts, vertices).items()):
        pts: list[np.ndarray] = []
        tris: list[list[int]] = []
        cols: list[np.ndarray] = []
        base = part_colour(k)
        for kind, P in polys:
            tris += _fan(P, sum(len(p) for p in pts))
            pts.append(P)
            rgb = base if kind == "face" else 0.55 * base
            cols += [np.append(rgb * 255, 255).astype(np.uint8)] * (len(P) - 2)
        mesh = trimesh.Trimesh(np.vstack(pts), np.array(tris), face_colors=np.array(cols), process=False)
        scene.add_geometry(mesh, node_name=pid, geom_name=pid)
    data = scene.export(file_type="glb")
    with atomic_write(path, "wb") as fh:
        fh.write(data)


def write_folded_views(folder: str | Path, parts: list[dict[str, Any]], vertices: np.ndarray,
                       size: float = 4.5) -> list[Path]:
    """``folded-K.png`` for each of :data:`FOLDED_VIEWS`: faces coloured by part, tucks darker."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    polys = folded_polygons(parts, vertices)
    allp = np.vstack([P for ps in polys.values() for _, P in ps])
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    out = []
    for v, (elev, azim) in enumerate(FOLDED_VIEWS):
        fig = plt.figure(figsize=(size, size), dpi=100)
        ax = fig.add_subplot(1, 1, 1, projection="3d")
        for k, ps in enumerate(polys.values()):
            base = part_colour(k)
            faces = [P for kind, P in ps if kind == "face"]
            flaps = [P for kind, P in ps if kind != "face"]
            ax.add_collection3d(Poly3DCollection(faces, facecolor=(*base, 0.75), edgecolor=(0.2, 0.2, 0.2, 0.4),
                                                 linewidth=0.2))
            ax.add_collection3d(Poly3DCollection(flaps, facecolor=(*(0.55 * base), 0.9), edgecolor="none"))
        frame_view(ax, lo, hi, elev, azim, f"folded from parts.json, view {v + 1}", zoom=1.2)
        out.append(save_figure(fig, Path(folder) / f"folded-{v}.png"))
    return out
