"""Laying a region of faces flat, cutting where it cannot lie flat in one piece.

A vertex whose fan of faces cannot close is slit to the boundary; a region that fails
only at boundary vertices is halved (balanced, compact); a region too large for the size
limit is halved too. Every piece must lie flat without overlap (checked exactly).
"""

from __future__ import annotations

from collections import deque
from dataclasses import replace
from typing import Callable, NamedTuple

import numpy as np
from shapely.ops import unary_union

from sfs_base.errors import GeometryError, NeedsCut

from ..surface import Surface, face_corners
from .balance import fitted_partition
from .boxes import fit
from .options import UnfoldOptions
from .overlap import overlapping_vertices, pattern_polygons
from .patterns import disk_cut, partition_faces
from .polymesh import PolyTopology
from .tuck import PatternLayout, flatten_pattern

__all__ = ["LaidOut", "laid_out_patterns", "layout_with_cuts", "fit"]


class LaidOut(NamedTuple):
    """A flattened piece: its layout, tucked and slit edge ids, the cutting rounds it took,
    and why the region it came from was halved ("" not halved, "size", "curvature")."""

    layout: PatternLayout
    tucked: np.ndarray
    slits: np.ndarray
    rounds: int
    halved: str = ""


def _pattern_boundary_distance(topo: PolyTopology, s: Surface, faces: np.ndarray, tucked: np.ndarray
                               ) -> tuple[dict[int, int], dict[int, list[tuple[int, int]]]]:
    """BFS distance of every vertex of a pattern to its boundary over tucked edges."""
    nv = len(s.vertices)
    face, _, _ = face_corners(s.face_offsets)
    fv = s.face_vertices
    in_pat = np.zeros(len(topo.areas), dtype=bool)
    in_pat[faces] = True
    tk = np.zeros(len(topo.edges), dtype=bool)
    tk[tucked] = True
    corners_at = np.bincount(fv, minlength=nv)
    pat = np.bincount(fv, weights=in_pat[face], minlength=nv)
    side = np.bincount(fv, weights=tk[topo.corner_edge] & in_pat[face], minlength=nv)
    bnd = np.zeros(nv, dtype=bool)
    bnd[topo.edges[topo.edge_faces[:, 1] < 0].ravel()] = True
    interior = (pat == corners_at) & (side == corners_at) & ~bnd
    adj: dict[int, list[tuple[int, int]]] = {}
    for e in tucked.tolist():
        a, b = topo.edges[e].tolist()
        adj.setdefault(a, []).append((b, e))
        adj.setdefault(b, []).append((a, e))
    dist = {int(v): 0 for v in np.unique(fv[in_pat[face]]) if not interior[v]}
    q = deque(dist)
    while q:
        a = q.popleft()
        for b, _ in adj.get(a, []):
            if b not in dist:
                dist[b] = dist[a] + 1
                q.append(b)
    return dist, adj


def _components(topo: PolyTopology, faces: np.ndarray, tucked: np.ndarray) -> list[np.ndarray]:
    """Faces of a region grouped by connection through tucked edges."""
    where = {int(f): i for i, f in enumerate(faces.tolist())}
    parent = list(range(len(faces)))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for e in tucked.tolist():
        a, b = (where[int(x)] for x in topo.edge_faces[e])
        parent[find(a)] = find(b)
    roots = np.array([find(i) for i in range(len(faces))])
    return [faces[roots == r] for r in np.unique(roots)]


def laid_out_patterns(s: Surface, topo: PolyTopology, opts: UnfoldOptions,
                      progress: Callable[[str], None] | None = None, cache: dict | None = None
                      ) -> tuple[list[LaidOut], int]:
    """The surface partitioned into ``opts.patterns`` regions, each laid out flat; where
    that gives more patterns (regions halved), the fewest patterns that lie flat.

    Faces first move between regions until each lies flat within ``max_size``
    (:func:`.balance.fitted_partition`). When a region still has to be halved (too large or
    too curved to lie flat), up to ``opts.partition_tries`` partitions seeded from other
    faces are tried: where the region borders fall decides both. If every one still gives
    more patterns than asked for, partitions into one region more, two more, ... are laid
    out while they may give fewer patterns than the best so far (halving every oversized
    region leaves more, smaller patterns than a partition into that many regions that
    fit). A first partition that needs more than twice the patterns asked for is kept as it
    is (the count is beyond what reseeding mends). Returns (pieces, partitions tried).

    ``cache`` keeps partitions and laid-out regions between calls that differ only in
    ``opts.slit_edges``: a region no new slit touches is not laid out again.
    """
    cache = {} if cache is None else cache
    best, tried, error = _best_partition(s, topo, opts, opts.patterns, progress, cache)
    k = opts.patterns + 1
    while best is not None and k < len(best) <= 2 * opts.patterns:
        more, n, more_error = _best_partition(s, topo, opts, k, progress, cache, best)
        tried += n
        error = error or more_error
        if more is not None and len(more) < len(best):
            best = more
        k += 1
    if best is None:
        assert error is not None
        raise error
    return best, tried


def _best_partition(s: Surface, topo: PolyTopology, opts: UnfoldOptions, regions: int,
                    progress: Callable[[str], None] | None, cache: dict, beat: list[LaidOut] | None = None
                    ) -> tuple[list[LaidOut] | None, int, GeometryError | None]:
    """The partition into ``regions`` regions (seeded from up to ``opts.partition_tries``
    faces) whose laid-out pieces are fewest, if fewer than ``beat``'s; the partitions tried,
    the first error met."""
    rng = np.random.default_rng(0)
    best: list[LaidOut] | None = None
    error: GeometryError | None = None
    tried = 0
    named = "" if regions == opts.patterns else f" into {regions}"
    for trial in range(max(1, opts.partition_tries)):
        tried += 1
        first = None if trial == 0 else int(rng.integers(len(topo.areas)))
        if ("labels", regions, trial) not in cache:
            labels = partition_faces(topo, regions, first=first)
            if regions > 1:
                if progress:
                    progress("fit patterns" + named + (f" (partition {trial + 1})" if trial else ""))
                labels = fitted_partition(s, topo, labels, replace(opts, patterns=regions))
            cache["labels", regions, trial] = labels
        labels = cache["labels", regions, trial]
        pieces: list[LaidOut] = []
        bar = min(len(x) for x in (best, beat) if x is not None) if (best or beat) else None
        try:
            for k in range(regions):
                if progress:
                    progress(f"flatten pattern {k + 1}" + named + (f" (partition {trial + 1})" if trial else ""))
                pieces += layout_with_cuts(s, topo, np.flatnonzero(labels == k), opts, cache=cache)
                if bar is not None and len(pieces) >= bar:
                    break  # this partition cannot beat the best one
        except GeometryError as exc:
            error = error or exc
            continue
        if (best is None or len(pieces) < len(best)) and (beat is None or len(pieces) < len(beat)):
            best = pieces
        if (best is not None and len(best) <= regions) or (trial == 0 and len(pieces) > 2 * regions):
            break
    return best, tried, error


def layout_with_cuts(s: Surface, topo: PolyTopology, faces: np.ndarray, opts: UnfoldOptions,
                      tucked: np.ndarray | None = None, slits: np.ndarray | None = None,
                      cache: dict | None = None) -> list[LaidOut]:
    """Flatten one region, cutting where it cannot lie flat, until every piece lies flat
    without overlap. A vertex whose fan of faces cannot close is slit to the boundary; a
    boundary vertex whose fan spans too much gets one of its tucks cut. Cuts that split
    the region give separate patterns. A whole region (no ``tucked`` given) is looked up in
    ``cache`` by its faces and the ``opts.slit_edges`` inside it."""
    if (tucked is None or slits is None) and cache is not None:
        inside: list[bool] = []
        if opts.slit_edges:
            inside = np.isin(topo.edge_faces[list(opts.slit_edges)], faces).all(axis=1).astype(bool).tolist()
        key = (faces.tobytes(), tuple(e for e, i in zip(opts.slit_edges, inside) if i))
        if key not in cache:
            try:
                cache[key] = _laid_out(s, topo, faces, opts, cache)
            except GeometryError as exc:
                cache[key] = exc
        if isinstance(cache[key], GeometryError):
            raise cache[key]
        return cache[key]
    return _laid_out(s, topo, faces, opts, cache, tucked, slits)


def _laid_out(s: Surface, topo: PolyTopology, faces: np.ndarray, opts: UnfoldOptions, cache: dict | None,
              tucked: np.ndarray | None = None, slits: np.ndarray | None = None) -> list[LaidOut]:
    if tucked is None or slits is None:
        tucked, slits = disk_cut(topo, faces)
        if opts.slit_edges:
            cut = _slits_to_boundary(topo, s, faces, tucked, opts.slit_edges)
            if cut:
                return _cut_and_lay_out(s, topo, faces, tucked, slits, cut, opts, cache)
    rounds = 0
    joint = True
    while True:
        try:
            layout = flatten_pattern(s, topo, faces, tucked, opts.min_width, max_turn=opts.max_turn_rad,
                                     tuck_angles=opts.tuck_angles, widths=opts.widths, joint_axes=joint)
            bad = overlapping_vertices(s, topo, layout)
            if not bad:
                if len(faces) > 1 and not _layout_fits(s, layout, opts):
                    if joint and opts.tuck_angles == "paper":
                        # the condition met more closely can curl the pattern wider: before
                        # halving, the turns of the axes refitted in turn
                        joint = False
                        continue
                    return _halves(s, topo, faces, tucked, opts, "size", cache)
                return [LaidOut(layout, tucked, slits, rounds)]
            raise NeedsCut("the flattened pattern overlaps itself", bad)
        except NeedsCut as exc:
            if joint and opts.tuck_angles == "paper":
                joint = False  # the joint turns may open a VTM the refitted ones keep convex
                continue
            rounds += 1
            if rounds > opts.max_cut_rounds or not exc.vertices:
                raise GeometryError(f"{exc} (faces {faces[:12].tolist()}{' ...' if len(faces) > 12 else ''})") from None
            dist, _ = _pattern_boundary_distance(topo, s, faces, tucked)
            if len(faces) > 1 and not any(dist.get(int(w), 0) > 0 for w in exc.vertices):
                # only boundary vertices fail: the region is too curved to lie flat in one
                # piece, so halve it (balanced, compact) rather than peel faces off
                return _halves(s, topo, faces, tucked, opts, "curvature", cache)
            cut = _cuts_for(topo, s, faces, tucked, exc.vertices)
            if not cut:
                raise GeometryError(f"{exc}; no tucked edge left to cut (faces {faces[:12].tolist()})") from None
            keep = ~np.isin(tucked, list(cut))
            slits = np.union1d(slits, tucked[~keep])
            tucked = tucked[keep]
            if len(_components(topo, faces, tucked)) > 1:
                return _cut_and_lay_out(s, topo, faces, tucked, slits, set(), opts, cache)


def _cut_and_lay_out(s: Surface, topo: PolyTopology, faces: np.ndarray, tucked: np.ndarray, slits: np.ndarray,
                     cut: set[int], opts: UnfoldOptions, cache: dict | None) -> list[LaidOut]:
    """Slit the ``cut`` edges out of ``tucked`` and lay out each piece the region falls into."""
    keep = ~np.isin(tucked, list(cut))
    slits = np.union1d(slits, tucked[~keep])
    tucked = tucked[keep]
    out = []
    for piece in _components(topo, faces, tucked):
        inside = np.isin(topo.edge_faces[tucked], piece).all(axis=1)
        out += layout_with_cuts(s, topo, piece, opts, tucked[inside],
                                slits[np.isin(topo.edge_faces[slits], piece).any(axis=1)], cache)
    return out


def _slits_to_boundary(topo: PolyTopology, s: Surface, faces: np.ndarray, tucked: np.ndarray,
                       edges: tuple[int, ...]) -> set[int]:
    """The tucked ``edges`` to slit, each with a path of tucks from its end nearer the
    boundary down to it: a slit that ends inside the pattern would leave a hole whose rim
    the layout cannot close."""
    wanted = set(edges) & set(tucked.tolist())
    if not wanted:
        return set()
    dist, adj = _pattern_boundary_distance(topo, s, faces, tucked)
    cut = set(wanted)
    for e in sorted(wanted):
        cur = min((int(w) for w in topo.edges[e]), key=lambda w: dist.get(w, 0))
        while dist.get(cur, 0) > 0:
            cur, step = min(adj[cur], key=lambda be: dist.get(be[0], 1 << 30))
            cut.add(step)
    return cut


def _halves(s: Surface, topo: PolyTopology, faces: np.ndarray, tucked: np.ndarray, opts: UnfoldOptions,
            why: str, cache: dict | None = None) -> list[LaidOut]:
    """Split a region into two balanced, compact halves along its tucked edges and lay out
    each; every piece records ``why`` (and what halved it further)."""
    allowed = np.zeros(len(topo.edges), dtype=bool)
    allowed[tucked] = True
    halves = partition_faces(topo, 2, faces=faces, allowed_edges=allowed)
    out = []
    for h in range(2):
        for piece in layout_with_cuts(s, topo, np.flatnonzero(halves == h), opts, cache=cache):
            reasons = [why] + [r for r in piece.halved.split(", ") if r and r != why]
            out.append(piece._replace(halved=", ".join(reasons)))
    return out


def _layout_fits(s: Surface, layout: PatternLayout, opts: UnfoldOptions) -> bool:
    """Whether the laid-out faces and tucks, with room for seam flanges, fit ``max_size``."""
    faces, etms = pattern_polygons(s, layout)
    polys = faces + etms
    return fit(unary_union(polys).buffer(opts.min_width / 2), opts.max_size)[2]


def _cuts_for(topo: PolyTopology, s: Surface, faces: np.ndarray, tucked: np.ndarray, vertices: list[int]) -> set[int]:
    """Edges to cut so the given vertices stop failing: a path to the boundary from each
    interior one; one tuck (preferably toward an interior vertex) at each boundary one."""
    dist, adj = _pattern_boundary_distance(topo, s, faces, tucked)
    cut: set[int] = set()
    inner = [w for w in vertices if dist.get(int(w), 0) > 0]
    for w in inner or vertices:  # slits from interior vertices first: they keep the pattern whole
        cur = int(w)
        if cur not in adj:
            continue
        if dist.get(cur, 0) > 0:
            while dist.get(cur, 0) > 0:  # walk down to the boundary, cutting as we go
                nxt_v, e = min(adj[cur], key=lambda be: dist.get(be[0], 1 << 30))
                cut.add(e)
                cur = nxt_v
        else:
            options = [be for be in adj[cur] if be[1] not in cut]
            if options:
                # a tuck toward an interior vertex only slits; toward the boundary it splits
                _, e = max(options, key=lambda be: (dist.get(be[0], 0), -be[1]))
                cut.add(e)
    return cut


