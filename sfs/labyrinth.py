"""Labyrinths as a 2-colouring of the force vertices, singular cells and their resolution.

Colour every vertex A (0) or B (1) so that every tet has two of each: the AA and BB edge
of a tet are its labyrinth edges, all AA edges form labyrinth A, all BB edges labyrinth
B, every other edge is *mixed*. A tet next to a coloured tet already has three coloured
vertices, so its fourth takes the minority colour: a breadth-first march from a seed tet
colours the complex in O(tets), once for each of the seed's three 2+2 splits.

A march can reach a vertex that already has the other colour: the tet there is the
paper's *singular cell*. Its cause is an interior edge with an odd number of tets that the
march forces to be mixed. A tet is 2+2 exactly when none of its triangles is monochrome,
so the resolution splits every monochrome triangle at its centroid with a vertex of the
opposite colour, and re-tetrahedralises the tets on it: a 3+1 tet is coned from its
fourth vertex (the new edge to it is a labyrinth edge, as in the paper's figure 8), a
4+0 tet from a new interior vertex. Both sides of a split triangle see the same split,
so the complex stays conforming, volumes are kept, and every tet ends 2+2.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from sfs_base.errors import InputError, TopologyError

from .complex import LOCAL_EDGES, TetAdjacency, tet_adjacency
from .tets import KIND_REFINE, TetComplex, orient_tets

__all__ = ["Labyrinths", "Singularity", "SEED_SPLITS", "labyrinth_colouring", "resolve_singular",
           "labyrinth_edges", "labyrinths", "reduce_monochrome"]

#: the three 2+2 splits of a seed tet's local vertices: (colour of local 0..3)
SEED_SPLITS = ((0, 0, 1, 1), (0, 1, 0, 1), (0, 1, 1, 0))


@dataclass(frozen=True)
class Singularity:
    """A tet the march could not colour 2+2.

    tet, cell : the tet and its source cell
    monochrome : its monochrome triangles (force vertex triples)
    odd_edges : interior edges with an odd number of tets around them that end mixed in
        this tet (the cause), as vertex pairs with their tet count
    """

    tet: int
    cell: int
    monochrome: tuple[tuple[int, int, int], ...]
    odd_edges: tuple[tuple[int, int, int], ...]


@dataclass(frozen=True)
class Labyrinths:
    """A labyrinth solution on a (possibly refined) tet complex.

    complex : the tet complex the colouring is valid on (refined if singular cells
        were resolved)
    colours : (n,) int8 — 0 for labyrinth A, 1 for labyrinth B
    seed_tet, split : where the march started and which of :data:`SEED_SPLITS`
    singular : the singular tets found on the unrefined complex
    added_vertices : how many vertices the resolution added
    """

    complex: TetComplex
    colours: np.ndarray
    seed_tet: int
    split: int
    singular: tuple[Singularity, ...] = field(default=())
    added_vertices: int = 0

    @property
    def singular_cells(self) -> list[int]:
        return sorted({s.cell for s in self.singular})


def labyrinth_colouring(tets: np.ndarray, n_vertices: int, seed_tet: int = 0, split: int = 0,
                        adj: TetAdjacency | None = None) -> np.ndarray:
    """March the 2+2 colouring breadth-first from ``seed_tet``.

    tets : (t, 4) int
    returns : (n,) int8 colours in {0, 1}; -1 for vertices of tets not reached (other
        components). Where two paths disagree the first colour stays; the tets left
        not 2+2 are the singular ones.
    """
    if not 0 <= split < 3:
        raise InputError("split must be 0, 1 or 2")
    if not 0 <= seed_tet < len(tets):
        raise InputError(f"seed tet {seed_tet} out of range 0..{len(tets) - 1}")
    if adj is None:
        adj = tet_adjacency(tets)
    colour = np.full(n_vertices, -1, dtype=np.int8)
    tl = tets.tolist()
    nb = adj.neighbours.tolist()
    seed = tl[seed_tet]
    order = sorted(range(4), key=lambda k: seed[k])
    for k, c in zip(order, SEED_SPLITS[split]):
        colour[seed[k]] = c
    col = colour.tolist()
    seen = bytearray(len(tl))
    seen[seed_tet] = 1
    q = deque([seed_tet])
    while q:
        t = q.popleft()
        for n in nb[t]:
            if n < 0 or seen[n]:
                continue
            seen[n] = 1
            vs = tl[n]
            cs = [col[v] for v in vs]
            if -1 in cs:
                k = cs.index(-1)
                rest = sum(cs) + 1  # number of B among the three coloured
                col[vs[k]] = 1 if rest == 1 else 0
            q.append(n)
    return np.array(col, dtype=np.int8)


def reduce_monochrome(faces: np.ndarray, colours: np.ndarray, fixed: np.ndarray | None = None,
                      max_rounds: int = 100) -> np.ndarray:
    """Flip vertex colours while that lowers the number of monochrome triangles.

    After a march that met singular cells, fewer monochrome triangles mean fewer splits in
    the resolution. Each round flips an independent set of vertices with positive gain
    (no two on one triangle), so the count strictly drops and the loop ends.

    faces : (f, 3) int — all triangles of the complex
    fixed : vertex ids never flipped (the seed tet keeps its split)
    """
    col = colours.copy()
    n = len(col)
    lock = np.zeros(n, dtype=bool)
    if fixed is not None:
        lock[fixed] = True
    rng = np.random.default_rng(0)
    prio = rng.permutation(n)  # deterministic tie-break
    for _ in range(max_rounds):
        c = col[faces]
        mono_now = (c[:, 0] == c[:, 1]) & (c[:, 1] == c[:, 2])
        gain = np.zeros(n)
        for k in range(3):
            o1, o2 = c[:, (k + 1) % 3], c[:, (k + 2) % 3]
            after = (o1 == o2) & (o1 != c[:, k])
            np.add.at(gain, faces[:, k], mono_now.astype(float) - after)
        gain[lock] = 0
        cand = gain > 0
        if not cand.any():
            break
        # keep a vertex only if it beats every candidate sharing a triangle with it
        key = gain * (n + 1) + prio
        best = np.full(n, -np.inf)
        for a in range(3):
            for b in range(3):
                if a != b:
                    np.maximum.at(best, faces[:, a], np.where(cand[faces[:, b]], key[faces[:, b]], -np.inf))
        pick = cand & (key > best)
        col[pick] = 1 - col[pick]
    return col


def _singularities(tc: TetComplex, colours: np.ndarray, adj: TetAdjacency) -> list[Singularity]:
    tets = tc.tets
    bad = np.flatnonzero(colours[tets].sum(axis=1) != 2)
    if len(bad) == 0:
        return []
    fc = colours[adj.faces].sum(axis=1)
    mono = (fc == 0) | (fc == 3)
    ec = colours[adj.edges]
    odd_mixed = (adj.edge_valence % 2 == 1) & ~adj.edge_boundary & (ec[:, 0] != ec[:, 1])
    out = []
    for t in bad.tolist():
        fids = adj.tet_faces[t]
        monos = tuple((int(adj.faces[f, 0]), int(adj.faces[f, 1]), int(adj.faces[f, 2])) for f in fids if mono[f])
        eids = adj.tet_edges[t]
        odd = tuple((int(adj.edges[e, 0]), int(adj.edges[e, 1]), int(adj.edge_valence[e]))
                    for e in eids if odd_mixed[e])
        out.append(Singularity(t, int(tc.tet_cell[t]), monos, odd))
    return out


def resolve_singular(tc: TetComplex, colours: np.ndarray,
                     adj: TetAdjacency | None = None) -> tuple[TetComplex, np.ndarray]:
    """Split every monochrome triangle so that every tet becomes 2+2.

    Returns the refined complex and the extended colours. Conforming and volume
    preserving; added vertices are marked ``KIND_REFINE``.
    """
    if adj is None:
        adj = tet_adjacency(tc.tets)
    tets = tc.tets
    fc = colours[adj.faces].sum(axis=1)
    mono = np.flatnonzero((fc == 0) | (fc == 3))
    if len(mono) == 0:
        return tc, colours
    if tc.periodic:
        raise TopologyError("singular cells on a periodic complex cannot be resolved geometrically")
    n0 = len(tc.vertices)
    face_new = np.full(len(adj.faces), -1, dtype=np.int64)
    face_new[mono] = n0 + np.arange(len(mono))
    new_pts = [tc.vertices[adj.faces[mono]].mean(axis=1)]
    new_col = [(1 - colours[adj.faces[mono, 0]]).astype(np.int8)]
    is_mono = face_new[adj.tet_faces] >= 0  # (t, 4)
    count = is_mono.sum(axis=1)
    keep = count == 0
    out_tets = [tets[keep]]
    out_cell = [tc.tet_cell[keep]]
    opp = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])
    # 3+1 tets: one monochrome face, coned from the opposite vertex
    one = np.flatnonzero(count == 1)
    if len(one):
        k = np.argmax(is_mono[one], axis=1)
        apex = tets[one, k]
        tri = tets[one[:, None], opp[k]]
        n = face_new[adj.tet_faces[one, k]]
        for a, b in ((0, 1), (1, 2), (2, 0)):
            out_tets.append(np.stack([apex, n, tri[:, a], tri[:, b]], axis=1))
            out_cell.append(tc.tet_cell[one])
    # 4+0 tets: all faces split, coned from a new centre vertex
    four = np.flatnonzero(count == 4)
    if len(four):
        centre = n0 + len(mono) + np.arange(len(four))
        new_pts.append(tc.vertices[tets[four]].mean(axis=1))
        new_col.append((1 - colours[tets[four, 0]]).astype(np.int8))
        for k in range(4):
            tri = tets[four[:, None], opp[k]]
            n = face_new[adj.tet_faces[four, k]]
            for a, b in ((0, 1), (1, 2), (2, 0)):
                out_tets.append(np.stack([centre, n, tri[:, a], tri[:, b]], axis=1))
                out_cell.append(tc.tet_cell[four])
    if np.any((count == 2) | (count == 3)):  # cannot happen: two mono faces force 4+0
        raise TopologyError("a tet has two or three monochrome faces; colouring is inconsistent")
    verts = np.vstack([tc.vertices] + new_pts)
    cols = np.concatenate([colours] + new_col)
    kind = np.concatenate([tc.vertex_kind, np.full(len(verts) - n0, KIND_REFINE, dtype=np.int8)])
    allt = np.vstack(out_tets)
    allt = orient_tets(verts, allt)
    cells = np.concatenate(out_cell)
    order = np.argsort(cells, kind="stable")
    return TetComplex(verts, allt[order], cells[order], kind, False, tc.method + "+resolved"), cols


def labyrinths(tc: TetComplex, split: int = 0, seed_tet: int = 0, resolve: bool = True) -> Labyrinths:
    """One labyrinth solution: march, report singular tets, and (by default) resolve them.

    With ``resolve=False`` singular tets are only reported and the colouring is returned
    on the unrefined complex. Disconnected complexes are marched component by component.
    """
    adj = tet_adjacency(tc.tets)
    colours = labyrinth_colouring(tc.tets, len(tc.vertices), seed_tet, split, adj)
    if np.any(colours[np.unique(tc.tets)] < 0):
        # other components: march each from its lowest tet with the same split
        while np.any(colours[tc.tets].min(axis=1) < 0):
            t0 = int(np.flatnonzero(colours[tc.tets].min(axis=1) < 0)[0])
            sub = labyrinth_colouring(tc.tets, len(tc.vertices), t0, split, adj)
            colours = np.where(colours < 0, sub, colours)
    if np.any(colours[tc.tets].sum(axis=1) != 2):
        seed = tc.tets[seed_tet]
        colours = reduce_monochrome(adj.faces, colours, fixed=seed)
    sing = _singularities(tc, colours, adj)
    refined, cols, added = tc, colours, 0
    if sing and resolve:
        refined, cols = resolve_singular(tc, colours, adj)
        added = len(refined.vertices) - len(tc.vertices)
        if np.any(cols[refined.tets].sum(axis=1) != 2):
            raise TopologyError("resolution left a tet that is not 2+2")
    return Labyrinths(refined, cols, seed_tet, split, tuple(sing), added)


def labyrinth_edges(tets: np.ndarray, colours: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique labyrinth edges of each colour.

    returns : (edges_A (a, 2) int, edges_B (b, 2) int), sorted vertex pairs
    """
    e = np.sort(tets[:, LOCAL_EDGES[:, :2]].reshape(-1, 2), axis=1)
    e = np.unique(e, axis=0)
    c = colours[e]
    same = c[:, 0] == c[:, 1]
    return e[same & (c[:, 0] == 0)], e[same & (c[:, 0] == 1)]
