"""Tetrahedralisation of a force diagram into a conforming tet complex.

Methods:

``fan``
    the paper's: every cell is split into tets joining an apex to the triangles of the
    faces that do not contain it. A shared polygon is triangulated identically from
    both sides: a face containing a cell's apex is fanned from that apex, any other face
    from its lowest vertex index. The ``lowest`` apex rule is always conforming; other
    rules fall back to the next candidate apex of a cell when a neighbour already fixed
    a shared face differently.
``five``
    hexahedral cells into one central tet and four corner tets (the class of four
    pairwise non-adjacent corners is chosen to agree with neighbours); other cells fan.
``barycentric``
    one tet per flag vertex ⊂ edge ⊂ face ⊂ cell (new vertices at edge midpoints, face
    centroids and cell centroids). Every interior edge has an even number of tets, so the
    labyrinth colouring never meets a singular cell.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Callable, Literal, Mapping

import numpy as np

from sfs_base.errors import GeometryError, InputError
from sfs_base.tol import REL

from .complex import tet_volumes
from .force import Cell, Face, ForceDiagram, face_normal_area
from .tet_checks import check_tet_complex

__all__ = ["TetMethod", "TetComplex", "tetrahedralise", "orient_tets", "METHODS", "APEX_RULES"]

METHODS = ("fan", "five", "barycentric")
APEX_RULES = ("lowest", "valence")

#: vertex kinds (for barycentric complexes and refinements)
KIND_VERTEX, KIND_EDGE, KIND_FACE, KIND_CELL, KIND_REFINE = 0, 1, 2, 3, 4


@dataclass(frozen=True)
class TetComplex:
    """A conforming complex of positively oriented tetrahedra.

    vertices : (n, 3) float
    tets : (t, 4) int — positive volume
    tet_cell : (t,) int — source cell of each tet in the force diagram
    vertex_kind : (n,) int8 — 0 force vertex, 1 edge midpoint, 2 face centroid,
        3 cell centroid (barycentric), 4 added by a later refinement
    periodic : topology wraps around (vertex positions are one unwrapped copy only)
    method : how it was made
    """

    vertices: np.ndarray
    tets: np.ndarray
    tet_cell: np.ndarray
    vertex_kind: np.ndarray
    periodic: bool = False
    method: str = "fan"

    @property
    def n_tets(self) -> int:
        return len(self.tets)

    def volumes(self) -> np.ndarray:
        """(t,) float signed volumes (meaningless for periodic complexes)."""
        return tet_volumes(self.vertices, self.tets)

#: how much thinner (volume over longest edge cubed) the labyrinths' resolution can make a
#: tet: a 4+0 tet is coned from its centre into 12 tets of 1/12 its volume, no edge longer;
#: a fan whose tets would then be degenerate is not taken
REFINE_SHRINK = 12.0


def _fan(face: Face, pivot: int) -> frozenset[tuple[int, int, int]]:
    k = face.index(pivot)
    f = face[k:] + face[:k]
    out: set[tuple[int, int, int]] = set()
    for i in range(1, len(f) - 1):
        a, b, c = sorted((f[0], f[i], f[i + 1]))
        out.add((a, b, c))
    return frozenset(out)


def _cell_order(cells: tuple[Cell, ...]) -> list[int]:
    """Cells in breadth-first order over shared faces, so constraints propagate."""
    owners: dict[tuple[int, ...], list[int]] = {}
    for ci, c in enumerate(cells):
        for f in c:
            owners.setdefault(tuple(sorted(f)), []).append(ci)
    nbrs: list[list[int]] = [[] for _ in cells]
    for cs in owners.values():
        if len(cs) == 2:
            nbrs[cs[0]].append(cs[1])
            nbrs[cs[1]].append(cs[0])
    seen = [False] * len(cells)
    order: list[int] = []
    for root in range(len(cells)):
        if seen[root]:
            continue
        seen[root] = True
        q = deque([root])
        while q:
            at = q.popleft()
            order.append(at)
            for d in nbrs[at]:
                if not seen[d]:
                    seen[d] = True
                    q.append(d)
    return order


def _hex_classes(cell: Cell) -> tuple[list[int], list[int]] | None:
    """The two classes of pairwise non-adjacent corners of a combinatorial cube."""
    if len(cell) != 6 or any(len(f) != 4 for f in cell):
        return None
    adj: dict[int, set[int]] = {}
    for f in cell:
        for k in range(4):
            u, v = f[k], f[(k + 1) % 4]
            adj.setdefault(u, set()).add(v)
            adj.setdefault(v, set()).add(u)
    if len(adj) != 8 or any(len(n) != 3 for n in adj.values()):
        return None
    colour = {min(adj): 0}
    q = deque([min(adj)])
    while q:
        u = q.popleft()
        for v in adj[u]:
            if v not in colour:
                colour[v] = 1 - colour[u]
                q.append(v)
            elif colour[v] == colour[u]:
                return None
    a = sorted(v for v, c in colour.items() if c == 0)
    b = sorted(v for v, c in colour.items() if c == 1)
    return a, b


TetMethod = Literal["fan", "five", "barycentric"]


def tetrahedralise(
    force: ForceDiagram,
    method: TetMethod = "fan",
    apex: str | Mapping[int, int] = "lowest",
) -> TetComplex:
    """Split every cell of ``force`` into tets, conforming across shared faces.

    apex : ``"lowest"`` (always conforming), ``"valence"`` (highest vertex valence in the
        complex), or a mapping cell index → apex vertex (cells not listed use lowest).
    Raises :class:`InputError` for an unknown method or an impossible explicit apex, and
    :class:`GeometryError` if the result fails :func:`check_tet_complex`.
    """
    if method not in METHODS:
        raise InputError(f"unknown tetrahedralisation {method!r}; choose one of {', '.join(METHODS)}")
    if method == "barycentric":
        tc = _barycentric(force)
    elif method == "fan" and apex == "lowest":
        tc = _fan_lowest(force) or _fan_or_five(force, method, apex)
    else:
        tc = _fan_or_five(force, method, apex)
    checks = check_tet_complex(tc, force)
    if checks.min_tet_quality <= REFINE_SHRINK * REL and method != "barycentric":
        worst = int(np.argmin(tc.volumes() / _longest_edges(tc) ** 3))
        raise GeometryError(f"the {method} tetrahedralisation of cell {tc.tet_cell[worst]} has a tet too thin to "
                            f"be refined (volume / longest edge³ {checks.min_tet_quality:.2g}): the labyrinths' "
                            "resolution would make it degenerate; use --tets barycentric")
    return tc


def _longest_edges(tc: TetComplex) -> np.ndarray:
    """(t,) the longest edge of each tet."""
    p = tc.vertices[tc.tets]
    return np.linalg.norm(p[:, [1, 2, 3, 2, 3, 3]] - p[:, [0, 0, 0, 1, 1, 2]], axis=2).max(axis=1)


def _apex_candidates(force: ForceDiagram, apex: str | Mapping[int, int]) -> Callable[[int], list[int]]:
    cells = force.cells
    if isinstance(apex, Mapping):
        explicit = dict(apex)
        for c, v in explicit.items():
            if not 0 <= c < len(cells):
                raise InputError(f"apex given for cell {c}, but there are {len(cells)} cells")
            if v not in {u for f in cells[c] for u in f}:
                raise InputError(f"apex vertex {v} is not a vertex of cell {c}")

        def cand(ci: int) -> list[int]:
            vs = sorted({u for f in cells[ci] for u in f})
            return [explicit[ci]] if ci in explicit else vs
        return cand
    if apex == "lowest":
        return lambda ci: sorted({u for f in cells[ci] for u in f})
    if apex == "valence":
        nbr: dict[int, set[int]] = {}
        for cell in cells:
            for f in cell:
                for k in range(len(f)):
                    u, v = f[k], f[(k + 1) % len(f)]
                    nbr.setdefault(u, set()).add(v)
                    nbr.setdefault(v, set()).add(u)
        return lambda ci: sorted({u for f in cells[ci] for u in f}, key=lambda u: (-len(nbr[u]), u))
    raise InputError(f"unknown apex rule {apex!r}; choose one of {', '.join(APEX_RULES)} or give one per cell")


def _fan_lowest(force: ForceDiagram) -> TetComplex | None:
    """Vectorised fan from every cell's lowest vertex, faces fanned from their lowest.

    Always conforming: a face containing its cell's apex contains no lower vertex, so
    both rules agree on it. Returns None when an apex is coplanar with a face it is not
    on (degenerate tets); the general path then picks another apex for that cell.
    """
    from .force import _flatten

    ff = _flatten(force.cells)
    nc = len(force.cells)
    big = np.iinfo(np.int64).max
    apex = np.full(nc, big)
    np.minimum.at(apex, ff.cell, ff.idx.min(axis=1))
    k = ff.idx.shape[1]
    real = np.arange(k)[None, :] < ff.size[:, None]
    has_apex = np.any((ff.idx == apex[ff.cell][:, None]) & real, axis=1)
    rows = np.flatnonzero(~has_apex)
    idx, size = ff.idx[rows], ff.size[rows]
    start = np.argmin(np.where(real[rows], idx, big), axis=1)
    j = (start[:, None] + np.arange(k)[None, :]) % size[:, None]
    rot = np.take_along_axis(idx, j, axis=1)
    tets, owner = [], []
    for i in range(1, k - 1):
        ok = i + 1 < size
        r = np.flatnonzero(ok)
        tets.append(np.stack([apex[ff.cell[rows[r]]], rot[r, 0], rot[r, i], rot[r, i + 1]], axis=1))
        owner.append(ff.cell[rows[r]])
    arr = np.vstack(tets)
    own = np.concatenate(owner)
    order = np.argsort(own, kind="stable")
    arr, own = arr[order], own[order]
    verts = force.vertices
    vol = tet_volumes(verts, arr)
    p = verts[arr]
    longest = np.linalg.norm(p[:, [1, 2, 3, 2, 3, 3]] - p[:, [0, 0, 0, 1, 1, 2]], axis=2).max(axis=1)
    if np.any(np.abs(vol) <= REFINE_SHRINK * REL * longest ** 3):  # thin enough to turn degenerate when resolved
        return None
    return TetComplex(verts, orient_tets(verts, arr), own, np.zeros(len(verts), dtype=np.int8), False, "fan")


def _fan_or_five(force: ForceDiagram, method: str, apex: str | Mapping[int, int]) -> TetComplex:
    verts = force.vertices
    cells = force.cells
    candidates = _apex_candidates(force, apex)
    fixed: dict[tuple[int, ...], frozenset[tuple[int, int, int]]] = {}
    tets: list[tuple[int, int, int, int]] = []
    owner: list[int] = []
    diag = force.diagonal

    def coplanar(v: int, f: Face) -> bool:
        p = verts[list(f)]
        n, _ = face_normal_area(p)
        return abs(float(np.dot(verts[v] - p.mean(axis=0), n))) <= REL * diag

    for ci in _cell_order(cells):
        cell = cells[ci]
        keys = [tuple(sorted(f)) for f in cell]
        done = False
        if method == "five":
            classes = _hex_classes(cell)
            for cls in (classes or ()):
                kset = set(cls)
                tris = []
                for f in cell:
                    piv = next(v for v in f if v in kset)
                    tris.append(_fan(f, piv))
                if all(fixed.get(k, t) == t for k, t in zip(keys, tris)):
                    for k, t in zip(keys, tris):
                        fixed[k] = t
                    central = tuple(cls)
                    tets.append(central)  # type: ignore[arg-type]
                    owner.append(ci)
                    adj: dict[int, set[int]] = {}
                    for f in cell:
                        for j in range(4):
                            adj.setdefault(f[j], set()).update((f[j - 1], f[(j + 1) % 4]))
                    for u in sorted(set(adj) - kset):
                        tets.append((u, *sorted(adj[u])))  # type: ignore[arg-type]
                        owner.append(ci)
                    done = True
                    break
        if done:
            continue
        for a in candidates(ci):
            ok = True
            for f, k in zip(cell, keys):
                if a in f:
                    if k in fixed and fixed[k] != _fan(f, a):
                        ok = False
                        break
                elif coplanar(a, f):
                    ok = False
                    break
            if not ok:
                continue
            for f, k in zip(cell, keys):
                if a in f:
                    fixed[k] = _fan(f, a)
                elif k not in fixed:
                    fixed[k] = _fan(f, min(f))
                if a not in f:
                    for tri in fixed[k]:
                        tets.append((a, *tri))
                        owner.append(ci)
            done = True
            break
        if not done:
            raise InputError("no apex gives a tetrahedralisation that conforms with the neighbouring cells "
                             "(try --apex lowest)", obj=f"cell {ci}")
    arr = np.array(tets, dtype=np.int64)
    own = np.array(owner, dtype=np.int64)
    order = np.argsort(own, kind="stable")
    arr, own = arr[order], own[order]
    arr = orient_tets(verts, arr)
    return TetComplex(verts, arr, own, np.zeros(len(verts), dtype=np.int8), False, method)


def orient_tets(verts: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """Swap the last two vertices of negatively oriented tets. tets : (t, 4) int"""
    vol = tet_volumes(verts, tets)
    neg = vol < 0
    tets = tets.copy()
    tets[neg, 2], tets[neg, 3] = tets[neg, 3].copy(), tets[neg, 2].copy()
    return tets


def _barycentric(force: ForceDiagram) -> TetComplex:
    verts = force.vertices
    n0 = len(verts)
    edge_id: dict[tuple[int, int], int] = {}
    face_id: dict[tuple[int, ...], int] = {}
    new_pts: list[np.ndarray] = []
    kinds: list[int] = []
    tets: list[tuple[int, int, int, int]] = []
    owner: list[int] = []
    for ci, cell in enumerate(force.cells):
        cv = sorted({v for f in cell for v in f})
        c_idx = n0 + len(new_pts)
        new_pts.append(verts[cv].mean(axis=0))
        kinds.append(KIND_CELL)
        for f in cell:
            fk = tuple(sorted(f))
            if fk not in face_id:
                face_id[fk] = n0 + len(new_pts)
                new_pts.append(verts[list(f)].mean(axis=0))
                kinds.append(KIND_FACE)
            f_idx = face_id[fk]
            for k in range(len(f)):
                u, v = f[k], f[(k + 1) % len(f)]
                ek = (min(u, v), max(u, v))
                if ek not in edge_id:
                    edge_id[ek] = n0 + len(new_pts)
                    new_pts.append(0.5 * (verts[u] + verts[v]))
                    kinds.append(KIND_EDGE)
                e_idx = edge_id[ek]
                tets.append((u, e_idx, f_idx, c_idx))
                tets.append((v, e_idx, f_idx, c_idx))
                owner.extend((ci, ci))
    allv = np.vstack([verts, np.array(new_pts)])
    kind = np.concatenate([np.zeros(n0, dtype=np.int8), np.array(kinds, dtype=np.int8)])
    arr = orient_tets(allv, np.array(tets, dtype=np.int64))
    return TetComplex(allv, arr, np.array(owner, dtype=np.int64), kind, False, "barycentric")
