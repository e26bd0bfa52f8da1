"""Cutting a surface into disk patterns, and a pattern into parts.

Regions are grown over the face-adjacency graph from farthest-point seeds, the smallest
region always growing next, so areas balance and shapes stay compact; a few Lloyd steps
re-centre the seeds. A region is made a topological disk by the classic cut graph: the
edges not crossed by a breadth-first dual spanning tree, with dangling branches pruned.
What is left of it (besides the boundary) is cut; every other edge inside the region is
kept and becomes a tuck.
"""

from __future__ import annotations

import heapq
from collections import deque

import numpy as np

from sfs_base.errors import TopologyError

from .polymesh import PolyTopology

__all__ = ["face_neighbours", "partition_faces", "disk_cut"]


def face_neighbours(topo: PolyTopology, allowed: np.ndarray | None = None,
                    member: np.ndarray | None = None) -> list[list[tuple[int, int]]]:
    """(f,) lists of (neighbour face, shared edge) across the ``allowed`` edges (default:
    every interior edge), between ``member`` faces only when given ((f,) bool): a small
    region's neighbours cost its own size, not the surface's."""
    nf = len(topo.areas)
    nb: list[list[tuple[int, int]]] = [[] for _ in range(nf)]
    adj = topo.face_adjacency()
    keep = np.ones(len(adj), dtype=bool) if allowed is None else allowed[adj[:, 2]]
    if member is not None:
        keep &= member[adj[:, 0]] & member[adj[:, 1]]
    for a, b, e in adj[keep].tolist():
        nb[a].append((b, e))
        nb[b].append((a, e))
    return nb


def partition_faces(topo: PolyTopology, k: int, faces: np.ndarray | None = None,
                    allowed_edges: np.ndarray | None = None, lloyd: int = 4, first: int | None = None) -> np.ndarray:
    """Split ``faces`` (default: all) into ``k`` connected, area-balanced regions.

    allowed_edges : (e,) bool — regions may only grow across these edges
    first : the face the farthest-point seeding starts from (default: each piece's largest)
    returns : (f,) int region label, -1 for faces not in ``faces``
    Raises :class:`TopologyError` when the faces fall into more than ``k`` pieces.
    """
    nf = len(topo.areas)
    member = np.zeros(nf, dtype=bool)
    member[np.arange(nf) if faces is None else faces] = True
    nb = face_neighbours(topo, allowed_edges, member)
    ids = np.flatnonzero(member)
    if k >= len(ids):
        labels = np.full(nf, -1)
        labels[ids] = np.arange(len(ids))
        return labels
    cen = topo.centroids
    # farthest-point seeds, one per connected piece first
    comp = np.full(nf, -1)
    pieces: list[list[int]] = []
    for f in ids.tolist():
        if comp[f] >= 0:
            continue
        comp[f] = len(pieces)
        q = deque([f])
        piece = [f]
        while q:
            a = q.popleft()
            for b, _ in nb[a]:
                if member[b] and comp[b] < 0:
                    comp[b] = comp[f]
                    piece.append(b)
                    q.append(b)
        pieces.append(piece)
    if len(pieces) > k:
        raise TopologyError(f"the faces form {len(pieces)} separate pieces, more than the {k} patterns asked for")
    seeds = [max(p, key=lambda f: float(topo.areas[f])) for p in pieces]
    if first is not None and len(pieces) == 1 and member[first]:
        seeds = [int(first)]
    while len(seeds) < k:
        d = np.min(np.linalg.norm(cen[ids][:, None] - cen[seeds][None], axis=2), axis=1)
        seeds.append(int(ids[int(np.argmax(d))]))
    labels = np.full(nf, -1)
    for _ in range(max(lloyd, 0) + 1):
        labels = _grow(topo, nb, member, seeds)
        new = []
        for r in range(k):
            fr = np.flatnonzero(labels == r)
            c = (cen[fr] * topo.areas[fr, None]).sum(axis=0) / topo.areas[fr].sum()
            new.append(int(fr[np.argmin(np.linalg.norm(cen[fr] - c, axis=1))]))
        if new == seeds:
            break
        seeds = new
    return labels


def _grow(topo: PolyTopology, nb: list[list[tuple[int, int]]], member: np.ndarray, seeds: list[int]) -> np.ndarray:
    nf = len(topo.areas)
    labels = np.full(nf, -1)
    area = np.zeros(len(seeds))
    cen = topo.centroids
    fronts: list[list[tuple[float, int]]] = [[] for _ in seeds]
    for r, s in enumerate(seeds):
        labels[s] = r
        area[r] += topo.areas[s]
        for b, _ in nb[s]:
            if member[b]:
                heapq.heappush(fronts[r], (float(np.linalg.norm(cen[b] - cen[s])), b))
    remaining = int(member.sum()) - len(seeds)
    while remaining > 0:
        order = np.argsort(area)
        progressed = False
        for r in order:
            fr = fronts[r]
            while fr and labels[fr[0][1]] >= 0:
                heapq.heappop(fr)
            if not fr:
                continue
            _, f = heapq.heappop(fr)
            labels[f] = r
            area[r] += topo.areas[f]
            remaining -= 1
            for b, _ in nb[f]:
                if member[b] and labels[b] < 0:
                    heapq.heappush(fr, (float(np.linalg.norm(cen[b] - cen[seeds[r]])), b))
            progressed = True
            break
        if not progressed:  # pragma: no cover - pieces are seeded, so every face is reachable
            raise TopologyError("faces unreachable from every seed")
    return labels


def disk_cut(topo: PolyTopology, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which interior edges of a region to keep (tucks) so that the region is a disk.

    returns : (tucked edge ids, slit edge ids) — slits are edges inside the region that
        must be cut to open handles and holes
    """
    inside = np.zeros(len(topo.areas), dtype=bool)
    inside[faces] = True
    ef = topo.edge_faces
    inner = (ef[:, 1] >= 0) & inside[ef[:, 0]] & inside[np.maximum(ef[:, 1], 0)]
    inner_ids = np.flatnonzero(inner)
    nb: dict[int, list[tuple[int, int]]] = {int(f): [] for f in faces}
    for e in inner_ids.tolist():
        a, b = int(ef[e, 0]), int(ef[e, 1])
        nb[a].append((b, e))
        nb[b].append((a, e))
    # breadth-first dual spanning tree from the face nearest the region's centre
    cen = topo.centroids[faces]
    root = int(faces[np.argmin(np.linalg.norm(cen - cen.mean(axis=0), axis=1))])
    seen = {root}
    tree: set[int] = set()
    q = deque([root])
    while q:
        a = q.popleft()
        for b, e in nb[a]:
            if b not in seen:
                seen.add(b)
                tree.add(e)
                q.append(b)
    if len(seen) != len(faces):
        raise TopologyError("a region is not connected")
    # cut graph: region edges not crossed by the tree (boundary edges included), pruned
    region_edges = np.unique(np.concatenate([np.flatnonzero(inside[ef[:, 0]]),
                                             np.flatnonzero((ef[:, 1] >= 0) & inside[np.maximum(ef[:, 1], 0)])]))
    cut = [int(e) for e in region_edges.tolist() if e not in tree]
    deg: dict[int, int] = {}
    at: dict[int, list[int]] = {}
    for e in cut:
        for v in topo.edges[e].tolist():
            deg[v] = deg.get(v, 0) + 1
            at.setdefault(v, []).append(e)
    alive = set(cut)
    stack = [v for v, d in deg.items() if d == 1]
    while stack:
        v = stack.pop()
        if deg.get(v, 0) != 1:
            continue
        e = next(x for x in at[v] if x in alive)
        alive.discard(e)
        for w in topo.edges[e].tolist():
            deg[w] -= 1
            if deg[w] == 1:
                stack.append(w)
    slits = np.array(sorted(e for e in alive if inner[e]), dtype=np.int64)
    tucked = np.setdiff1d(inner_ids, slits)
    return tucked, slits
