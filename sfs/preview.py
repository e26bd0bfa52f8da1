"""PNG preview of designed surfaces with their labyrinths drawn through them.

A force vertex is a cell of the form diagram; it is drawn at the centroid of the form
nodes of its tets, so each labyrinth graph runs through the tunnels on its side of the
surface (A red, B blue). Several solutions are drawn side by side, like the paper's
figure 9.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sfs_base.files import atomic_write
from sfs_base.tol import REL

from .design import Design, Solution
from .labyrinth import labyrinth_edges

__all__ = ["write_preview", "write_views", "frame_view", "save_figure", "VIEWS"]

#: (elevation, azimuth) of the report's views
VIEWS = ((24, -58), (12, 30), (75, -90))

MAX_FACES = 8000  # beyond this the preview draws a subsample: matplotlib is not a renderer


def _labyrinth_points(sol: Solution) -> np.ndarray:
    cx = sol.complex
    nodes = sol.form.nodes
    n = len(cx.vertices)
    acc = np.zeros((n, 3))
    cnt = np.zeros(n)
    for k in range(4):
        np.add.at(acc, cx.tets[:, k], nodes)
        np.add.at(cnt, cx.tets[:, k], 1)
    return acc / np.maximum(cnt, 1)[:, None]


def _draw(ax: Any, sol: Solution, title: str, elev: float = 24, azim: float = -58) -> None:
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    s = sol.smooth if sol.smooth is not None and sol.smooth.n_faces <= MAX_FACES else sol.surface
    faces = s.faces()
    step = max(1, len(faces) // MAX_FACES)
    polys = [s.vertices[f] for f in faces[::step]]
    pc = Poly3DCollection(polys, facecolor=(0.85, 0.85, 0.8, 0.55), edgecolor=(0.3, 0.3, 0.3, 0.35),
                          linewidth=0.2)
    ax.add_collection3d(pc)
    pts = _labyrinth_points(sol)
    la, lb = labyrinth_edges(sol.complex.tets, sol.colours)
    for edges, colour in ((la, "#c0392b"), (lb, "#2471a3")):
        if len(edges):
            ax.add_collection3d(Line3DCollection(pts[edges], colors=colour, linewidths=1.2))
    lo, hi = s.vertices.min(axis=0), s.vertices.max(axis=0)
    frame_view(ax, lo, hi, elev, azim, title)


def save_figure(fig: object, path: str | Path) -> Path:
    """Write a matplotlib figure as PNG, atomically, and close it."""
    import matplotlib.pyplot as plt

    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png")  # type: ignore[attr-defined]
    plt.close(fig)  # type: ignore[arg-type]
    return Path(path)


def frame_view(ax: object, lo: np.ndarray, hi: np.ndarray, elev: float, azim: float, title: str,
               zoom: float = 1.25) -> None:
    """A 3D axes fitted to the box lo..hi (3,) with equal scale on every axis, no axes drawn."""
    ext = np.maximum(hi - lo, REL * float((hi - lo).max() or 1.0))
    ax.set_xlim(lo[0], hi[0])  # type: ignore[attr-defined]
    ax.set_ylim(lo[1], hi[1])  # type: ignore[attr-defined]
    ax.set_zlim(lo[2], hi[2])  # type: ignore[attr-defined]
    ax.set_box_aspect(tuple(ext / ext.max()), zoom=zoom)  # type: ignore[attr-defined]
    ax.set_axis_off()  # type: ignore[attr-defined]
    ax.view_init(elev=elev, azim=azim)  # type: ignore[attr-defined]
    ax.set_title(title, fontsize=9)  # type: ignore[attr-defined]


def write_preview(path: str | Path, d: Design) -> None:
    """Render ``d``'s solutions into one PNG (written atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    k = len(d.solutions)
    fig = plt.figure(figsize=(5 * k, 5), dpi=110)
    for i, sol in enumerate(d.solutions):
        ax = fig.add_subplot(1, k, i + 1, projection="3d")
        r = sol.report
        title = (f"labyrinth solution {sol.split}: {r.surface.F} faces, χ = {r.surface.chi}\n"
                 f"A {r.labyrinths.A_edges} (red) / B {r.labyrinths.B_edges} (blue) labyrinth edges")
        _draw(ax, sol, title)
    fig.subplots_adjust(left=0, right=1, bottom=0, top=0.9, wspace=0)
    save_figure(fig, path)


def write_views(folder: str | Path, d: Design, size: float = 4.5) -> list[Path]:
    """The first solution from each of :data:`VIEWS`, as ``view-K.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    out = []
    sol = d.solutions[0]
    for k, (elev, azim) in enumerate(VIEWS):
        fig = plt.figure(figsize=(size, size), dpi=100)
        ax = fig.add_subplot(1, 1, 1, projection="3d")
        _draw(ax, sol, f"view {k + 1}", elev, azim)
        fig.subplots_adjust(left=0, right=1, bottom=0, top=0.93)
        out.append(save_figure(fig, Path(folder) / f"view-{k}.png"))
    return out
