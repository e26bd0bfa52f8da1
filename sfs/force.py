"""The force diagram: vertices and convex polyhedral cells, and its validation.

A force diagram Γ† is a complex of convex cells. Faces are lists of vertex indices,
counter-clockwise seen from outside their cell. Every tolerance here is relative to the
diagram's size (bounding-box diagonal), never an absolute number.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from .errors import InputError

__all__ = ["ForceDiagram", "build_force_diagram", "cell_volume", "face_normal_area"]

Face = tuple[int, ...]
Cell = tuple[Face, ...]

#: relative tolerances (times the bounding-box diagonal)
MERGE_TOL = 1e-9
PLANAR_TOL = 1e-6
CONVEX_TOL = 1e-7
AREA_TOL = 1e-12


@dataclass(frozen=True)
class ForceDiagram:
    """A validated force diagram.

    vertices : (n, 3) float
    cells : tuple of cells, each a tuple of faces, each a tuple of vertex indices
        (counter-clockwise seen from outside the cell)
    loads, supports : boundary faces (as sorted vertex tuples) that carry applied loads
        or reactions; informative, used for reports and previews
    repairs : what loading changed (merged vertices, flipped cells), for the report
    """

    vertices: np.ndarray
    cells: tuple[Cell, ...]
    loads: tuple[Face, ...] = ()
    supports: tuple[Face, ...] = ()
    units: str = ""
    repairs: tuple[str, ...] = field(default=())

    @property
    def diagonal(self) -> float:
        """Length of the bounding-box diagonal."""
        return float(np.linalg.norm(np.ptp(self.vertices, axis=0)))

    def topology_counts(self) -> dict[str, int]:
        """V, E, F, C of the complex (each face and edge counted once)."""
        faces = {tuple(sorted(f)) for c in self.cells for f in c}
        edges = {
            tuple(sorted((f[i], f[(i + 1) % len(f)])))
            for c in self.cells for f in c for i in range(len(f))
        }
        used = {v for c in self.cells for f in c for v in f}
        return {"V": len(used), "E": len(edges), "F": len(faces), "C": len(self.cells)}


def face_normal_area(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Newell normal (unit) and area of a planar polygon.

    points : (k, 3) float, in order
    """
    nxt = np.roll(points, -1, axis=0)
    vec = 0.5 * np.cross(points, nxt).sum(axis=0)
    area = float(np.linalg.norm(vec))
    if area == 0.0:
        return np.zeros(3), 0.0
    return vec / area, area


def cell_volume(vertices: np.ndarray, cell: Cell) -> float:
    """Signed volume of a closed polyhedron (positive when faces point outward)."""
    vol = 0.0
    origin = vertices[cell[0][0]]
    for f in cell:
        p = vertices[list(f)] - origin
        for i in range(1, len(f) - 1):
            vol += float(np.dot(p[0], np.cross(p[i], p[i + 1])))
    return vol / 6.0


def _merge_vertices(vertices: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices closer than ``tol``; return (unique vertices, old → new map)."""
    tree = cKDTree(vertices)
    pairs = tree.query_pairs(tol, output_type="ndarray")
    n = len(vertices)
    parent = np.arange(n)
    if len(pairs):
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        _, parent = connected_components(g, directed=False)
    else:
        parent = np.arange(n)
    # keep the first vertex of every group, in original order
    _, first, remap = np.unique(parent, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return vertices[first[order]], rank[remap]


def build_force_diagram(
    vertices: Sequence[Sequence[float]] | np.ndarray,
    cells: Sequence[Sequence[Sequence[int]]],
    *,
    source: str | None = None,
    loads: Sequence[Sequence[int]] = (),
    supports: Sequence[Sequence[int]] = (),
    units: str = "",
    orient: bool = False,
    cell_names: Sequence[str] | None = None,
) -> ForceDiagram:
    """Validate raw vertices and cells and return a :class:`ForceDiagram`.

    Near-duplicate vertices are merged (tolerance relative to the model size). A cell
    whose faces are consistently oriented but inward is flipped. With ``orient=True``
    (formats that carry no orientation) every face is turned to face away from its
    cell's centroid first.

    Raises :class:`InputError` naming the cell and face for: too few vertices, an index
    out of range, a degenerate face, a non-planar face, an open cell, inconsistent
    orientation, a non-convex cell, or a face on more than two cells.
    """
    verts = np.asarray(vertices, dtype=float)
    if verts.ndim != 2 or verts.shape[1] != 3 or len(verts) < 4:
        raise InputError("needs at least 4 vertices given as [x, y, z]", source=source)
    if not np.all(np.isfinite(verts)):
        bad = int(np.flatnonzero(~np.isfinite(verts).all(axis=1))[0])
        raise InputError("coordinate is not a finite number", source=source, obj=f"vertex {bad}")
    if len(cells) == 0:
        raise InputError("has no cells", source=source)
    names = list(cell_names) if cell_names is not None else [f"cell {i}" for i in range(len(cells))]
    referenced = sorted({int(v) for c in cells for f in c for v in f
                         if isinstance(v, (int, np.integer)) and 0 <= int(v) < len(verts)})
    diag = float(np.linalg.norm(np.ptp(verts[referenced], axis=0))) if referenced else 0.0
    if diag == 0.0:
        raise InputError("the cells' vertices all coincide", source=source)

    repairs: list[str] = []
    merged, remap = _merge_vertices(verts, MERGE_TOL * diag)
    if len(merged) < len(verts):
        repairs.append(f"merged {len(verts) - len(merged)} near-duplicate vertices")

    out_cells: list[Cell] = []
    for ci, cell in enumerate(cells):
        cname = names[ci]
        if len(cell) < 4:
            raise InputError(f"has {len(cell)} faces; a closed cell needs at least 4", source=source, obj=cname)
        faces: list[Face] = []
        for fi, face in enumerate(cell):
            try:
                idx = [int(v) for v in face]
            except (TypeError, ValueError):
                raise InputError("vertex indices must be integers", source=source, obj=f"{cname} face {fi}") from None
            if any(v < 0 or v >= len(verts) for v in idx):
                raise InputError(f"vertex index out of range 0..{len(verts) - 1}", source=source, obj=f"{cname} face {fi}")
            new = [int(remap[v]) for v in idx]
            # drop consecutive duplicates created by merging
            dedup = [v for k, v in enumerate(new) if v != new[k - 1]] if len(new) > 1 else new
            if len(dedup) < 3 or len(set(dedup)) != len(dedup):
                raise InputError("degenerate face (fewer than 3 distinct vertices, or a repeated vertex)",
                                 source=source, obj=f"{cname} face {fi}")
            faces.append(tuple(dedup))
        if orient:
            faces = _orient_outward(merged, faces)
        out_cells.append(_check_cell(merged, faces, diag, cname, source, repairs))

    _check_shared_faces(out_cells, names, source)
    # keep only vertices some cell uses, in their original order
    used = np.zeros(len(merged), dtype=bool)
    used[[v for c in out_cells for f in c for v in f]] = True
    if not used.all():
        repairs.append(f"dropped {int((~used).sum())} vertices no cell uses")
    compact = np.cumsum(used) - 1
    out_cells = [tuple(tuple(int(compact[v]) for v in f) for f in c) for c in out_cells]

    def faces_of(raw: Sequence[Sequence[int]]) -> tuple[Face, ...]:
        return tuple(tuple(sorted(int(compact[remap[int(v)]]) for v in f)) for f in raw)

    return ForceDiagram(merged[used], tuple(out_cells), faces_of(loads), faces_of(supports), units,
                        tuple(repairs))


def _orient_outward(verts: np.ndarray, faces: list[Face]) -> list[Face]:
    centre = verts[sorted({v for f in faces for v in f})].mean(axis=0)
    out = []
    for f in faces:
        p = verts[list(f)]
        n, _ = face_normal_area(p)
        out.append(f if np.dot(n, p.mean(axis=0) - centre) >= 0 else tuple(reversed(f)))
    return out


def _check_cell(verts: np.ndarray, faces: list[Face], diag: float, cname: str,
                source: str | None, repairs: list[str]) -> Cell:
    # closed and consistently oriented: every directed edge once, its reverse once
    directed: dict[tuple[int, int], int] = {}
    for fi, f in enumerate(faces):
        for k in range(len(f)):
            e = (f[k], f[(k + 1) % len(f)])
            if e in directed:
                raise InputError(
                    f"inconsistent orientation: edge {e[0]}-{e[1]} runs the same way in faces "
                    f"{directed[e]} and {fi}", source=source, obj=f"{cname} face {fi}")
            directed[e] = fi
    for (u, v), fi in directed.items():
        if (v, u) not in directed:
            raise InputError(f"open cell: edge {u}-{v} of face {fi} has no neighbouring face",
                             source=source, obj=f"{cname} face {fi}")
    cell_vids = sorted({v for f in faces for v in f})
    cpts = verts[cell_vids]
    size = float(np.linalg.norm(np.ptp(cpts, axis=0)))
    for fi, f in enumerate(faces):
        p = verts[list(f)]
        n, area = face_normal_area(p)
        if area <= AREA_TOL * diag * diag:
            raise InputError("zero-area face", source=source, obj=f"{cname} face {fi}")
        dev = float(np.abs((p - p.mean(axis=0)) @ n).max())
        if dev > PLANAR_TOL * size:
            raise InputError(f"non-planar face: a vertex is {dev:.3g} off its plane "
                             f"({dev / size:.2e} of the cell size)", source=source, obj=f"{cname} face {fi}")
    vol = cell_volume(verts, tuple(faces))
    if vol < 0:
        faces = [tuple(reversed(f)) for f in faces]
        repairs.append(f"{cname}: faces pointed inward; flipped")
        vol = -vol
    if vol <= AREA_TOL * diag ** 3:
        raise InputError("cell has zero volume", source=source, obj=cname)
    for fi, f in enumerate(faces):
        p = verts[list(f)]
        n, _ = face_normal_area(p)
        height = (cpts - p.mean(axis=0)) @ n
        if height.max() > CONVEX_TOL * size:
            worst = cell_vids[int(np.argmax(height))]
            raise InputError(f"non-convex cell: vertex {worst} lies {height.max():.3g} outside "
                             f"the plane of face {fi}", source=source, obj=f"{cname} face {fi}")
    return tuple(faces)


def _check_shared_faces(cells: list[Cell], names: list[str], source: str | None) -> None:
    owners: dict[tuple[int, ...], list[int]] = {}
    for ci, cell in enumerate(cells):
        for f in cell:
            owners.setdefault(tuple(sorted(f)), []).append(ci)
    for key, cs in owners.items():
        if len(cs) > 2:
            raise InputError(f"face {list(key)} is on {len(cs)} cells "
                             f"({', '.join(names[c] for c in cs)}); at most two may share a face",
                             source=source, obj=names[cs[2]])
        if len(cs) == 2 and cs[0] == cs[1]:
            raise InputError(f"face {list(key)} appears twice in the same cell",
                             source=source, obj=names[cs[0]])
