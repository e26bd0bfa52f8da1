"""The force diagram: vertices and convex polyhedral cells, and its validation.

A force diagram Γ† is a complex of convex cells. Faces are lists of vertex indices,
counter-clockwise seen from outside their cell. Every tolerance here is relative to the
diagram's size (bounding-box diagonal), never an absolute number.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from sfs_base.errors import InputError

from .cell_checks import check_overlaps, check_shared_faces
from .coplanar import merge_coplanar_faces

__all__ = ["ForceDiagram", "build_force_diagram", "cell_volume", "cell_volumes", "face_areas", "face_normal_area", "LENGTH_UNITS",
           "MM_PER_UNIT"]

#: the length units a force diagram may give ("units"); the form keeps them unless --size sets mm
LENGTH_UNITS = ("mm", "cm", "m", "in", "ft")
#: millimetres in each of them
MM_PER_UNIT = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4, "ft": 304.8}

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
    normal, area = _newell(points[None])
    return normal[0], float(area[0])


def cell_volume(vertices: np.ndarray, cell: Cell) -> float:
    """Signed volume of a closed polyhedron (positive when faces point outward)."""
    vol = 0.0
    origin = vertices[cell[0][0]]
    for f in cell:
        p = vertices[list(f)] - origin
        for i in range(1, len(f) - 1):
            vol += float(np.dot(p[0], np.cross(p[i], p[i + 1])))
    return vol / 6.0


def cell_volumes(vertices: np.ndarray, cells: Sequence[Cell]) -> np.ndarray:
    """Signed volumes of all cells at once (positive when faces point outward).

    returns : (c,) float
    """
    ff = _flatten(cells)
    origin = np.array([vertices[c[0][0]] for c in cells])
    rel = vertices[ff.idx] - origin[ff.cell][:, None]
    # fan every face from its first vertex; padded corners give zero-volume triangles
    tri = np.einsum("fj,fkj->fk", rel[:, 0], np.cross(rel[:, 1:-1], rel[:, 2:]))
    return np.bincount(ff.cell, weights=tri.sum(axis=1) / 6.0, minlength=len(cells))


def face_areas(vertices: np.ndarray, faces: Sequence[Face]) -> np.ndarray:
    """Areas of planar polygons. returns : (f,) float"""
    ff = _flatten([list(faces)])
    return _newell(vertices[ff.idx])[1]


def _merge_vertices(vertices: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices closer than ``tol``; return (unique vertices, old → new map)."""
    from scipy.spatial import cKDTree  # here: scipy.spatial costs 0.2 s of every command's start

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
    if units not in ("", *LENGTH_UNITS):
        raise InputError(f'"units": {units!r} is not a length unit this tool knows ({", ".join(LENGTH_UNITS)})',
                         source=source)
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

    raw_cells: list[list[Face]] = []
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
        raw_cells.append(faces)
    out_cells = _check_cells(merged, raw_cells, diag, names, source, repairs, orient)
    joined = 0
    seen: dict[tuple[int, ...], int] = {}
    for cell in out_cells:
        for f in cell:
            seen[tuple(sorted(f))] = seen.get(tuple(sorted(f)), 0) + 1
    shared = frozenset(k for k, n in seen.items() if n > 1)
    for ci, cell in enumerate(out_cells):
        faces, n = merge_coplanar_faces(merged, list(cell), PLANAR_TOL * diag, shared)
        out_cells[ci], joined = tuple(faces), joined + n
    if joined:
        repairs.append(f"merged {joined} coplanar faces into their neighbours")

    check_shared_faces(out_cells, names, source)
    check_overlaps(merged, out_cells, names, diag, source)
    # keep only vertices some cell uses, in their original order
    used = np.zeros(len(merged), dtype=bool)
    used[[v for c in out_cells for f in c for v in f]] = True
    if not used.all():
        repairs.append(f"dropped {int((~used).sum())} vertices no cell uses")
    compact = np.cumsum(used) - 1
    out_cells = [tuple(tuple(int(compact[v]) for v in f) for f in c) for c in out_cells]

    def faces_of(raw: Sequence[Sequence[int]], what: str) -> tuple[Face, ...]:
        """Loaded or supported faces, each given by its vertex indices: boundary faces only."""
        if isinstance(raw, (str, bytes, dict)) or not isinstance(raw, Sequence):
            raise InputError(f'"{what}" must be a list of faces, each a list of vertex indices', source=source)
        out = []
        for k, f in enumerate(raw):
            try:
                if isinstance(f, (str, bytes, dict)):
                    raise TypeError
                idx = [int(v) for v in f]
            except (TypeError, ValueError):
                raise InputError("a face must be a list of vertex indices", source=source,
                                 obj=f"{what} {k}") from None
            if len(idx) < 3 or any(v < 0 or v >= len(verts) for v in idx):
                raise InputError(f"a face needs at least 3 vertex indices in 0..{len(verts) - 1}, got {idx}",
                                 source=source, obj=f"{what} {k}")
            key = tuple(sorted({int(remap[v]) for v in idx}))
            if seen.get(key) != 1:
                raise InputError(f"{idx} is {'a face between two cells' if key in seen else 'no face of any cell'}; "
                                 "loads and supports go on the boundary faces", source=source, obj=f"{what} {k}")
            out.append(tuple(sorted(int(compact[v]) for v in key)))
        return tuple(out)

    return ForceDiagram(merged[used], tuple(out_cells), faces_of(loads, "loads"), faces_of(supports, "supports"),
                        units, tuple(repairs))


@dataclass(frozen=True)
class _FlatFaces:
    """All faces of all cells, padded with their first vertex to a common width."""

    cell: np.ndarray  # (f,) cell of each face
    local: np.ndarray  # (f,) index of the face within its cell
    size: np.ndarray  # (f,)
    idx: np.ndarray  # (f, kmax) vertex ids, padded


def _flatten(cells: Sequence[Sequence[Face]]) -> _FlatFaces:
    flat = [f for c in cells for f in c]
    size = np.fromiter((len(f) for f in flat), dtype=np.int64, count=len(flat))
    kmax = int(size.max())
    idx = np.empty((len(flat), kmax), dtype=np.int64)
    for k in range(3, kmax + 1):  # fill rows face size by face size
        rows = np.flatnonzero(size == k)
        if len(rows):
            arr = np.array([flat[r] for r in rows], dtype=np.int64)
            idx[rows, :k] = arr
            idx[rows, k:] = arr[:, :1]
    counts = np.fromiter((len(c) for c in cells), dtype=np.int64, count=len(cells))
    cell = np.repeat(np.arange(len(cells)), counts)
    local = np.arange(len(flat)) - np.repeat(np.cumsum(counts) - counts, counts)
    return _FlatFaces(cell, local, size, idx)


def _newell(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals and areas of padded polygons. p : (f, k, 3)"""
    vec = 0.5 * np.cross(p, np.roll(p, -1, axis=1)).sum(axis=1)
    area = np.linalg.norm(vec, axis=1)
    return vec / np.where(area > 0, area, 1.0)[:, None], area


def _check_cells(verts: np.ndarray, cells: list[list[Face]], diag: float, names: list[str],
                 source: str | None, repairs: list[str], orient: bool) -> list[Cell]:
    """Vectorised cell checks; the first failing cell (in input order) is reported."""
    ff = _flatten(cells)
    nc = len(cells)
    p = verts[ff.idx]  # (f, k, 3)
    real = np.arange(ff.idx.shape[1])[None, :] < ff.size[:, None]
    fcen = (p * real[..., None]).sum(axis=1) / ff.size[:, None]
    normal, area = _newell(p)
    # cell vertices: (cell, vertex) pairs, unique
    n = len(verts)
    pairs = np.unique(ff.cell[:, None] * n + ff.idx, axis=None)
    pc, pv = pairs // n, pairs % n
    cnt = np.bincount(pc, minlength=nc)
    ccen = np.zeros((nc, 3))
    np.add.at(ccen, pc, verts[pv])
    ccen /= cnt[:, None]
    if orient:  # formats without orientation: turn every face away from its cell centre
        flip = np.einsum("ij,ij->i", normal, fcen - ccen[ff.cell]) < 0
        for row in np.flatnonzero(flip).tolist():
            ci, fk = int(ff.cell[row]), int(ff.local[row])
            cells[ci][fk] = tuple(reversed(cells[ci][fk]))
        ff = _flatten(cells)
        p = verts[ff.idx]
        normal, area = _newell(p)
    # closed and consistently oriented: every directed edge once, its reverse once
    nxt = np.roll(ff.idx, -1, axis=1)
    emask = real & (ff.idx != nxt)
    u, v = ff.idx[emask], nxt[emask]
    ecell = np.broadcast_to(ff.cell[:, None], ff.idx.shape)[emask]
    eface = np.broadcast_to(np.arange(len(ff.cell))[:, None], ff.idx.shape)[emask]
    key = (ecell * n + u) * n + v
    rkey = (ecell * n + v) * n + u
    order = np.argsort(key, kind="stable")
    sk = key[order]
    dup = np.zeros(len(key), dtype=bool)
    dup[order[1:][sk[1:] == sk[:-1]]] = True
    pos = np.minimum(np.searchsorted(sk, rkey), len(sk) - 1)
    missing = sk[pos] != rkey
    # sizes for tolerances
    lo = np.full((nc, 3), np.inf)
    hi = np.full((nc, 3), -np.inf)
    np.minimum.at(lo, pc, verts[pv])
    np.maximum.at(hi, pc, verts[pv])
    csize = np.linalg.norm(hi - lo, axis=1)
    zero_area = area <= AREA_TOL * diag * diag
    dev = np.abs(np.einsum("fkj,fj->fk", p - fcen[:, None], normal)).max(axis=1)
    nonplanar = dev > PLANAR_TOL * csize[ff.cell]
    # signed volume: faces fanned from their first vertex, against the cell centre
    rel = p - ccen[ff.cell][:, None]
    tri = np.einsum("fkj,fkj->fk", np.broadcast_to(rel[:, :1], rel[:, 1:-1].shape), np.cross(rel[:, 1:-1], rel[:, 2:]))
    vol = np.bincount(ff.cell, weights=np.sum(tri, axis=1) / 6.0, minlength=nc)
    inward = vol < 0
    vsign = np.where(inward, -1.0, 1.0)
    # convexity: every cell vertex on the inner side of every face plane of its cell
    vstart = np.concatenate(([0], np.cumsum(cnt)))
    # (face, cell-vertex) pairs
    reps = cnt[ff.cell]
    fi = np.repeat(np.arange(len(ff.cell)), reps)
    vi = pv[np.repeat(vstart[ff.cell], reps) + (np.arange(reps.sum()) - np.repeat(np.cumsum(reps) - reps, reps))]
    height = np.einsum("ij,ij->i", verts[vi] - fcen[fi], normal[fi]) * vsign[ff.cell[fi]]
    hmax = np.full(len(ff.cell), -np.inf)
    np.maximum.at(hmax, fi, height)
    nonconvex = hmax > CONVEX_TOL * csize[ff.cell]

    bad_cells = set()
    for arr in (ff.cell[zero_area], ff.cell[nonplanar], ff.cell[nonconvex], ecell[dup], ecell[missing]):
        bad_cells.update(arr.tolist())
    tiny = np.flatnonzero(np.abs(vol) <= AREA_TOL * diag ** 3)
    bad_cells.update(tiny.tolist())
    if bad_cells:
        c = min(bad_cells)
        name = names[c]

        def first(mask: np.ndarray, of: np.ndarray) -> int:
            return int(np.flatnonzero(mask & (of == c))[0])

        if np.any(dup & (ecell == c)):
            k = first(dup, ecell)
            fa = int(ff.local[eface[k]])
            same = np.flatnonzero((key == key[k]) & ~dup)
            fb = int(ff.local[eface[same[0]]]) if len(same) else fa
            raise InputError(f"inconsistent orientation: edge {u[k]}-{v[k]} runs the same way in faces "
                             f"{min(fa, fb)} and {max(fa, fb)}", source=source, obj=f"{name} face {max(fa, fb)}")
        if np.any(missing & (ecell == c)):
            k = first(missing, ecell)
            fa = int(ff.local[eface[k]])
            raise InputError(f"open cell: edge {u[k]}-{v[k]} of face {fa} has no neighbouring face",
                             source=source, obj=f"{name} face {fa}")
        if np.any(zero_area & (ff.cell == c)):
            r = first(zero_area, ff.cell)
            raise InputError("zero-area face", source=source, obj=f"{name} face {ff.local[r]}")
        if np.any(nonplanar & (ff.cell == c)):
            r = first(nonplanar, ff.cell)
            raise InputError(f"non-planar face: a vertex is {dev[r]:.3g} off its plane "
                             f"({dev[r] / csize[c]:.2e} of the cell size)", source=source,
                             obj=f"{name} face {ff.local[r]}")
        if c in set(tiny.tolist()):
            raise InputError("cell has zero volume", source=source, obj=name)
        r = first(nonconvex, ff.cell)
        sel = np.flatnonzero(fi == r)
        worst = int(vi[sel[np.argmax(height[sel])]])
        raise InputError(f"non-convex cell: vertex {worst} lies {hmax[r]:.3g} outside the plane of face "
                         f"{ff.local[r]}", source=source, obj=f"{name} face {ff.local[r]}")
    out: list[Cell] = []
    for ci, faces in enumerate(cells):
        if inward[ci]:
            faces = [tuple(reversed(f)) for f in faces]
            repairs.append(f"{names[ci]}: faces pointed inward; flipped")
        out.append(tuple(faces))
    return out
