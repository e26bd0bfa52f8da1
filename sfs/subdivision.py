"""Smoothing: Catmull–Clark on the surface, and anticlastic n×m subdivision of the tets.

Catmull–Clark is built as one sparse operator per level (new vertices as combinations of
old ones: vertex points, then edge points, then face points), so re-applying a level to
moved vertices is one sparse product. Textbook rules: interior vertex
``(Q + 2R + (n - 3) P) / n``, boundary and crease vertices ``3/4 P + 1/8 (P_a + P_b)``,
corners (three or more creases) fixed, boundary and crease edges at their midpoints.

Anticlastic subdivision splits every tet between its labyrinth edges ``ab`` (A) and ``cd``
(B): ``ab`` in n and ``cd`` in m equal parts, tets ``(a_i, a_{i+1}, c_j, c_{j+1})``. The
division counts are global so shared labyrinth edges stay conforming; the colouring is
inherited and a new reciprocal keeps the finer surface exactly in equilibrium.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from sfs_base.errors import InputError, TopologyError

from .complex import unique_edges
from .surface import Surface, face_corners
from .tets import KIND_REFINE, TetComplex

__all__ = ["catmull_clark_operator", "catmull_clark", "anticlastic_subdivision"]


def catmull_clark_operator(face_vertices: np.ndarray, face_offsets: np.ndarray, n_vertices: int,
                           creases: np.ndarray | None = None
                           ) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray, np.ndarray]:
    """One Catmull–Clark level as a sparse operator and the new connectivity.

    creases : (c, 2) int — edges to keep sharp (boundary edges always are)
    returns : (S (V + E + F, n_vertices) csr, new face_vertices, new face_offsets,
        new creases) — new vertices are ordered vertex points, edge points, face points;
        each old corner becomes one quad; the parent face of quad q is ``q``'s corner face
    """
    fv, fo = face_vertices, face_offsets
    face, nxt, prv = face_corners(fo)
    nf = len(fo) - 1
    sizes = np.diff(fo)
    edges, ce = unique_edges(fv, fv[nxt])
    ne = len(edges)
    efaces = np.bincount(ce, minlength=ne)
    sharp = efaces != 2
    if creases is not None and len(creases):
        n = max(int(fv.max()) + 1, int(creases.max()) + 1)
        key = edges[:, 0] * n + edges[:, 1]
        ck = np.sort(creases, axis=1)
        ckey = ck[:, 0] * n + ck[:, 1]
        sharp |= np.isin(key, ckey)
    V = n_vertices
    # face points: mean of their vertices
    fp_r = face
    fp_c = fv
    fp_v = 1.0 / sizes[face]
    Fm = sp.csr_matrix((fp_v, (fp_r, fp_c)), shape=(nf, V))
    # edge points
    ef = np.full((ne, 2), -1, dtype=np.int64)  # the (up to) two faces of each edge
    order = np.argsort(ce, kind="stable")
    starts = np.searchsorted(ce[order], np.arange(ne))
    ef[:, 0] = face[order[starts]]
    has2 = efaces >= 2
    ef[has2, 1] = face[order[starts[has2] + 1]]
    smooth_e = ~sharp
    rows_e = np.arange(ne)
    Ev = sp.csr_matrix(
        (np.where(smooth_e, 0.25, 0.5).repeat(2), (rows_e.repeat(2), edges.ravel())), shape=(ne, V))
    se = np.flatnonzero(smooth_e)
    Ef = sp.csr_matrix((np.full(2 * len(se), 0.25), (se.repeat(2), ef[se].ravel())), shape=(ne, nf))
    Em = (Ev + Ef @ Fm).tocsr()
    # vertex points
    val = np.bincount(edges.ravel(), minlength=V).astype(float)
    nsharp = np.bincount(edges[sharp].ravel(), minlength=V)
    vfaces = np.bincount(fv, minlength=V).astype(float)
    interior = (nsharp == 0) & (val > 0)
    crease_v = nsharp == 2
    corner = nsharp > 2
    # interior rule: Q/n + 2R/n + (n-3)P/n with Q = mean face point, R = mean edge midpoint
    n_v = np.maximum(val, 1.0)
    iv = np.flatnonzero(interior)
    # Q/n: sum over incident corners of face point / (vfaces * n)
    ci = np.flatnonzero(interior[fv])
    Q = sp.csr_matrix((1.0 / (vfaces[fv[ci]] * n_v[fv[ci]]), (fv[ci], face[ci])), shape=(V, nf)) @ Fm
    # 2R/n = (2/n)·mean over edges of (P + P_w)/2 = P/n + (1/n²) Σ P_w
    ei = interior[edges]
    r_rows, r_cols, r_vals = [], [], []
    for side in (0, 1):
        m_ = ei[:, side]
        u = edges[m_, side]
        w = edges[m_, 1 - side]
        r_rows.append(u)
        r_cols.append(w)
        r_vals.append(1.0 / n_v[u] ** 2)
    R = sp.csr_matrix((np.concatenate(r_vals), (np.concatenate(r_rows), np.concatenate(r_cols))), shape=(V, V))
    P_int = sp.csr_matrix(((1.0 / n_v[iv]) + (n_v[iv] - 3) / n_v[iv], (iv, iv)), shape=(V, V))
    # crease / boundary rule: 3/4 P + 1/8 neighbours along sharp edges
    sh = edges[sharp]
    cm = crease_v[sh]
    c_rows = np.concatenate([sh[cm[:, 0], 0], sh[cm[:, 1], 1]])
    c_cols = np.concatenate([sh[cm[:, 0], 1], sh[cm[:, 1], 0]])
    cv = np.flatnonzero(crease_v)
    C = sp.csr_matrix((np.concatenate([np.full(len(c_rows), 0.125), np.full(len(cv), 0.75)]),
                       (np.concatenate([c_rows, cv]), np.concatenate([c_cols, cv]))), shape=(V, V))
    # corners, isolated and odd cases (one sharp edge): fixed
    fixed = np.flatnonzero(corner | (nsharp == 1) | (val == 0))
    Fx = sp.csr_matrix((np.ones(len(fixed)), (fixed, fixed)), shape=(V, V))
    Vm = (Q + R + P_int + C + Fx).tocsr()
    S = sp.vstack([Vm, Em, Fm], format="csr")
    # connectivity: each corner c of face f -> quad (v, e(c→next), f, e(prev→c))
    quads = np.stack([fv, V + ce, V + ne + face, V + ce[prv]], axis=1)
    new_fv = quads.ravel()
    new_fo = np.arange(0, 4 * len(fv) + 1, 4)
    # crease edges split into two child creases
    sc = np.flatnonzero(sharp & (efaces == 2)) if creases is not None else np.array([], dtype=np.int64)
    new_creases = np.concatenate([
        np.stack([edges[sc, 0], V + sc], axis=1),
        np.stack([V + sc, edges[sc, 1]], axis=1)]) if len(sc) else np.zeros((0, 2), dtype=np.int64)
    return S, new_fv, new_fo, new_creases


def catmull_clark(surface: Surface, levels: int = 1, creases: np.ndarray | None = None
                  ) -> tuple[Surface, sp.csr_matrix]:
    """Apply ``levels`` of Catmull–Clark.

    returns : the smoothed surface (``face_source[:, 0]`` = original face id) and the
        composed sparse operator mapping the original vertices to the new ones
    """
    if levels < 0:
        raise InputError("levels must be >= 0")
    fv, fo = surface.face_vertices, surface.face_offsets
    verts = surface.vertices
    total = sp.identity(len(verts), format="csr")
    parent = np.arange(surface.n_faces)
    cr = creases
    n = len(verts)
    for _ in range(levels):
        S, fv_new, fo_new, cr = catmull_clark_operator(fv, fo, n, cr)
        face, _, _ = face_corners(fo)
        parent = parent[face]
        fv, fo = fv_new, fo_new
        total = (S @ total).tocsr()
        n = S.shape[0]
    new_verts = total @ verts
    src = np.stack([parent, np.full(len(parent), -1)], axis=1)
    return Surface(np.asarray(new_verts), fv, fo, src, 0), total


def anticlastic_subdivision(tc: TetComplex, colours: np.ndarray, n: int, m: int) -> tuple[TetComplex, np.ndarray]:
    """Split every tet into n·m tets between its two labyrinth edges.

    colours : (v,) int8, every tet 2+2
    returns : the subdivided complex (equal volumes per parent tet) and its colours
    """
    if n < 1 or m < 1:
        raise InputError("division counts must be >= 1")
    tets = tc.tets
    col = colours[tets]
    if np.any(col.sum(axis=1) != 2):
        raise TopologyError("anticlastic subdivision needs every tet 2+2 (resolve singular cells first)")
    order = np.argsort(col, axis=1, kind="stable")
    srt = np.take_along_axis(tets, order, axis=1)
    a = np.sort(srt[:, :2], axis=1)  # A edge, low → high
    b = np.sort(srt[:, 2:], axis=1)  # B edge
    nv = len(tc.vertices)
    verts = [tc.vertices]
    cols = [colours]

    def division(e: np.ndarray, k: int, colour: int, start: int) -> tuple[np.ndarray, int]:
        """(t, k + 1) vertex ids along each tet's edge e, creating interior points."""
        uniq, inv = np.unique(e, axis=0, return_inverse=True)
        inv = inv.ravel()
        ids = np.empty((len(e), k + 1), dtype=np.int64)
        ids[:, 0], ids[:, k] = e[:, 0], e[:, 1]
        if k > 1:
            s = np.arange(1, k) / k
            p0, p1 = tc.vertices[uniq[:, 0]], tc.vertices[uniq[:, 1]]
            pts = p0[:, None] + s[None, :, None] * (p1 - p0)[:, None]
            verts.append(pts.reshape(-1, 3))
            cols.append(np.full(len(uniq) * (k - 1), colour, dtype=np.int8))
            base = start + inv * (k - 1)
            ids[:, 1:k] = base[:, None] + np.arange(k - 1)[None]
            start += len(uniq) * (k - 1)
        return ids, start

    ia, nxt = division(a, n, 0, nv)
    ib, nxt = division(b, m, 1, nxt)
    i = np.arange(n)
    j = np.arange(m)
    sub = np.stack([
        np.broadcast_to(ia[:, i, None], (len(tets), n, m)),
        np.broadcast_to(ia[:, i + 1, None], (len(tets), n, m)),
        np.broadcast_to(ib[:, None, j], (len(tets), n, m)),
        np.broadcast_to(ib[:, None, j + 1], (len(tets), n, m)),
    ], axis=-1).reshape(-1, 4)
    allv = np.vstack(verts)
    allc = np.concatenate(cols)
    kind = np.concatenate([tc.vertex_kind, np.full(len(allv) - nv, KIND_REFINE, dtype=np.int8)])
    # keep each parent's orientation: parity of the permutation parent → (a0, a1, b0, b1)
    abcd = np.concatenate([a, b], axis=1)
    pos = np.argmax(tets[:, None, :] == abcd[:, :, None], axis=2)  # (t, 4)
    inversions = sum((pos[:, i] > pos[:, j]).astype(int) for i in range(4) for j in range(i + 1, 4))
    odd = np.repeat(inversions % 2 == 1, n * m)
    sub[odd, 2], sub[odd, 3] = sub[odd, 3].copy(), sub[odd, 2].copy()
    cell = np.repeat(tc.tet_cell, n * m)
    return TetComplex(allv, sub, cell, kind, tc.periodic, f"{tc.method}+anticlastic{n}x{m}"), allc
