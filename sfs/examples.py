"""Built-in force diagrams, for users to start from and for tests to stand on.

``cube``, ``lattice``, ``column``, ``bridge`` and ``voronoi`` return a
:class:`~sfs.force.ForceDiagram`; :func:`periodic_lattice` returns a periodic
:class:`~sfs.tets.TetComplex` (a 3-torus) for the topological checks.
"""

from __future__ import annotations

from itertools import permutations
from typing import Callable

import numpy as np

from sfs_base.errors import InputError

from .force import ForceDiagram, build_force_diagram
from .tets import TetComplex

__all__ = ["cube", "lattice", "column", "bridge", "piece", "voronoi", "periodic_lattice", "example", "example_design",
           "EXAMPLES", "EXAMPLE_SIZE"]

#: mm: the bounding-box diagonal of the form an example is designed at, unless it says otherwise
EXAMPLE_SIZE = 620.0


def _box_lattice(xs: np.ndarray, ys: np.ndarray, zs: np.ndarray,
                 lift: np.ndarray | None = None) -> tuple[np.ndarray, list[list[list[int]]]]:
    """Vertices and hexahedral cells of a tensor grid; ``lift`` (len(xs),) raises columns."""
    nx, ny, nz = len(xs) - 1, len(ys) - 1, len(zs) - 1
    X, Y, Z = np.meshgrid(xs, ys, zs, indexing="ij")
    if lift is not None:
        Z = Z + lift[:, None, None]
    verts = np.stack([X.ravel(order="F"), Y.ravel(order="F"), Z.ravel(order="F")], axis=1)

    def vid(i: int, j: int, k: int) -> int:
        return i + (nx + 1) * (j + (ny + 1) * k)

    cells = []
    for k in range(nz):
        for j in range(ny):
            for i in range(nx):
                c = {(a, b, d): vid(i + a, j + b, k + d) for a in (0, 1) for b in (0, 1) for d in (0, 1)}
                cells.append([
                    [c[0, 0, 0], c[0, 1, 0], c[1, 1, 0], c[1, 0, 0]],
                    [c[0, 0, 1], c[1, 0, 1], c[1, 1, 1], c[0, 1, 1]],
                    [c[0, 0, 0], c[1, 0, 0], c[1, 0, 1], c[0, 0, 1]],
                    [c[0, 1, 0], c[0, 1, 1], c[1, 1, 1], c[1, 1, 0]],
                    [c[0, 0, 0], c[0, 0, 1], c[0, 1, 1], c[0, 1, 0]],
                    [c[1, 0, 0], c[1, 1, 0], c[1, 1, 1], c[1, 0, 1]],
                ])
    return verts, cells


def cube(size: float = 1.0) -> ForceDiagram:
    """A single cube with corners ``x + 2y + 4z`` (index 0 at the origin, 7 opposite)."""
    return lattice(1, 1, 1, size=size)


def lattice(nx: int = 3, ny: int = 3, nz: int = 3, size: float = 1.0) -> ForceDiagram:
    """An ``nx × ny × nz`` block of cubes of edge ``size``."""
    if min(nx, ny, nz) < 1:
        raise InputError("lattice sizes must be at least 1")
    verts, cells = _box_lattice(np.arange(nx + 1) * size, np.arange(ny + 1) * size, np.arange(nz + 1) * size)
    return build_force_diagram(verts, cells, orient=True)


def column(levels: int = 4, sides: int = 6, radius: float = 1.0, height: float = 1.0) -> ForceDiagram:
    """Stacked frustums of a regular ``sides``-gon whose radius swells at mid-height."""
    if levels < 1 or sides < 3:
        raise InputError("a column needs at least 1 level and 3 sides")
    t = np.linspace(0, 1, levels + 1)
    radii = radius * (1.0 + 0.25 * np.sin(np.pi * t))
    ang = 2 * np.pi * np.arange(sides) / sides
    verts = np.array([[r * np.cos(a), r * np.sin(a), z * height] for z, r in zip(range(levels + 1), radii) for a in ang])
    cells = []
    for lv in range(levels):
        lo = [lv * sides + s for s in range(sides)]
        hi = [(lv + 1) * sides + s for s in range(sides)]
        faces = [lo[::-1], hi]
        faces += [[lo[s], lo[(s + 1) % sides], hi[(s + 1) % sides], hi[s]] for s in range(sides)]
        cells.append(faces)
    loads = [list(range(levels * sides, (levels + 1) * sides))]
    supports = [list(range(sides))]
    return build_force_diagram(verts, cells, orient=True, loads=loads, supports=supports)


def bridge(nx: int = 4, ny: int = 1, nz: int = 1, span: float = 6.0, width: float = 2.0,
           depth: float = 2.0, sag: float = 0.5) -> ForceDiagram:
    """A bridge-like slab: columns of sheared boxes whose layers follow a parabola.

    Faces on top carry the loads, the two end faces are the supports. Every face is
    planar because each layer is a piecewise-linear surface z = z_k + h(x).
    """
    if nx < 2 or ny < 1 or nz < 1:
        raise InputError("a bridge needs nx >= 2, ny >= 1, nz >= 1")
    xs = np.linspace(0, span, nx + 1)
    ys = np.linspace(0, width, ny + 1)
    zs = np.linspace(0, depth, nz + 1)
    lift = sag * (1.0 - (2 * xs / span - 1.0) ** 2)
    verts, cells = _box_lattice(xs, ys, zs, lift)

    def vid(i: int, j: int, k: int) -> int:
        return i + (nx + 1) * (j + (ny + 1) * k)

    loads = [[vid(i, j, nz), vid(i + 1, j, nz), vid(i + 1, j + 1, nz), vid(i, j + 1, nz)]
             for i in range(nx) for j in range(ny)]
    supports = [[vid(e, j, k), vid(e, j + 1, k), vid(e, j + 1, k + 1), vid(e, j, k + 1)]
                for e in (0, nx) for j in range(ny) for k in range(nz)]
    return build_force_diagram(verts, cells, orient=True, loads=loads, supports=supports)


def piece(nx: int = 2, ny: int = 2, depth: float = 1.8) -> ForceDiagram:
    """The paper's trial piece: an ``nx × ny`` bay of the bridge slab, one box deep, whose
    cells are ``depth`` times as tall as they are wide, so that its shellular surface (with
    a 2 × 2 anticlastic subdivision) is twice as wide as it is tall: 620 × 620 × 308 mm at
    the diagonal :data:`EXAMPLE_DESIGN` gives it, 126 faces, every interior vertex a saddle.
    """
    return bridge(nx, ny, 1, span=float(nx), width=float(ny), depth=depth, sag=0.0)


def voronoi(cells: int = 20, seed: int = 0, size: float = 1.0, relax: int = 2) -> ForceDiagram:
    """Voronoi cells of ``cells`` seeded random points, clipped to a cube of edge ``size``.

    Clipping mirrors the seeds in the six box faces: the cell of an original seed is then
    exactly its Voronoi cell intersected with the box, and shared faces are identical.
    ``relax`` Lloyd steps (seeds moved to their cell centroids) remove most of the tiny
    faces and slivers that raw random seeds produce; 0 keeps the raw seeds. Where the
    result still has a face too small to check, up to 7 more steps are taken.
    """

    if cells < 2:
        raise InputError("a Voronoi complex needs at least 2 cells")
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0.05, 0.95, size=(cells, 3))
    for step in range(max(relax, 0) + 8):
        verts, faces_of = _clipped_voronoi(pts)
        if step >= max(relax, 0):
            last = step == max(relax, 0) + 7
            try:
                diagram = build_force_diagram(verts * size, faces_of, orient=True)
            except InputError:
                # five seeds nearly on one sphere give a face a millionth across, which the
                # checks rightly refuse: one more Lloyd step moves them off it
                if last:
                    raise
            else:
                # four seeds nearly on one circle give an edge a ten-thousandth of the rest,
                # which the checks pass but which leaves a tet next to it flat: relax on
                if last or _shortest_edge_ratio(verts, faces_of) > SHORTEST_EDGE:
                    return diagram
        pts = np.array([verts[sorted({v for f in fs for v in f})].mean(axis=0) for fs in faces_of])
    raise AssertionError("unreachable")


#: a Voronoi example's shortest edge, at least, as a share of its median edge
SHORTEST_EDGE = 1e-3


def _shortest_edge_ratio(verts: np.ndarray, faces_of: list[list[list[int]]]) -> float:
    """The shortest edge of the cells' faces over their median edge."""
    ends = np.array([(f[k], f[(k + 1) % len(f)]) for fs in faces_of for f in fs for k in range(len(f))])
    length = np.linalg.norm(verts[ends[:, 1]] - verts[ends[:, 0]], axis=1)
    return float(length.min() / np.median(length))


def _clipped_voronoi(pts: np.ndarray) -> tuple[np.ndarray, list[list[list[int]]]]:
    cells = len(pts)
    mirrors = [pts]
    for axis in range(3):
        for side in (0.0, 1.0):
            m = pts.copy()
            m[:, axis] = 2 * side - m[:, axis]
            mirrors.append(m)
    allp = np.vstack(mirrors)
    from scipy.spatial import Voronoi  # here: scipy.spatial costs 0.2 s of every command's start

    vor = Voronoi(allp)
    faces_of: list[list[list[int]]] = [[] for _ in range(cells)]
    for (p, q), rv in zip(vor.ridge_points, vor.ridge_vertices):
        if p >= cells and q >= cells:
            continue
        if -1 in rv or len(rv) < 3:
            continue
        own = [c for c in (p, q) if c < cells]
        # only ridges against another seed or against the seed's own mirror are real faces
        other = q if p in own else p
        for c in own:
            if other >= cells and other % cells != c:
                continue
            faces_of[c].append(_ordered(vor.vertices, list(rv), allp[p] - allp[q]))
    return vor.vertices, faces_of


def _ordered(verts: np.ndarray, ring: list[int], normal: np.ndarray) -> list[int]:
    """Order a convex planar polygon's vertices by angle about its centroid."""
    p = verts[ring]
    c = p.mean(axis=0)
    n = normal / np.linalg.norm(normal)
    u = p[0] - c
    u -= n * np.dot(u, n)
    u /= np.linalg.norm(u)
    w = np.cross(n, u)
    ang = np.arctan2((p - c) @ w, (p - c) @ u)
    return [ring[i] for i in np.argsort(ang)]


def periodic_lattice(n: int = 4, method: str = "six") -> TetComplex:
    """The ``n × n × n`` cube lattice on a 3-torus, split into tets.

    method ``"six"``: every cube into the six Kuhn tets around its (+,+,+) body diagonal;
    ``"five"``: into five tets, the central tet on the corners of even global parity
    (``n`` must be even). Vertex positions are one unwrapped copy; the topology wraps.
    """
    if n < 2:
        raise InputError("a periodic lattice needs n >= 2")
    if method == "five" and n % 2:
        raise InputError("the five-tet periodic lattice needs an even n")
    g = np.arange(n)
    I, J, K = np.meshgrid(g, g, g, indexing="ij")
    base = np.stack([I.ravel(), J.ravel(), K.ravel()], axis=1)  # cube origins

    def vid(c: np.ndarray) -> np.ndarray:
        c = np.mod(c, n)
        return c[..., 0] + n * (c[..., 1] + n * c[..., 2])

    local: list[np.ndarray] = []
    if method == "six":
        for perm in permutations(range(3)):
            path = [np.zeros(3, int)]
            for ax in perm:
                nxt = path[-1].copy()
                nxt[ax] = 1
                path.append(nxt)
            local.append(np.array(path))
        offs = np.array(local)  # (6, 4, 3)
        corners = base[:, None, None, :] + offs[None]
        tets = vid(corners).reshape(-1, 4)
        unwrapped = corners.reshape(-1, 4, 3).astype(float)
    elif method == "five":
        corner = np.array([[a, b, c] for c in (0, 1) for b in (0, 1) for a in (0, 1)])
        even = corner[corner.sum(1) % 2 == 0]
        odd = corner[corner.sum(1) % 2 == 1]

        def split(central: np.ndarray, others: np.ndarray) -> np.ndarray:
            out = [central]
            for u in others:
                nb = central[np.abs(central - u).sum(1) == 1]
                out.append(np.vstack([u, nb]))
            return np.array(out)  # (5, 4, 3)

        parity = base.sum(1) % 2
        # the central tet sits on the corners whose *global* parity is even
        offs = np.where(parity[:, None, None, None] == 0, split(even, odd)[None], split(odd, even)[None])
        corners = base[:, None, None, :] + offs
        tets = vid(corners).reshape(-1, 4)
        unwrapped = corners.reshape(-1, 4, 3).astype(float)
    else:
        raise InputError(f"unknown periodic split {method!r}; choose six or five")
    vol = np.einsum("ij,ij->i", unwrapped[:, 1] - unwrapped[:, 0],
                    np.cross(unwrapped[:, 2] - unwrapped[:, 0], unwrapped[:, 3] - unwrapped[:, 0]))
    neg = vol < 0
    tets[neg, 2], tets[neg, 3] = tets[neg, 3].copy(), tets[neg, 2].copy()
    cell = np.repeat(np.arange(len(base)), 6 if method == "six" else 5)
    verts = np.zeros((n ** 3, 3))
    ids = vid(base)
    verts[ids] = base
    return TetComplex(verts, tets.astype(np.int64), cell, np.zeros(n ** 3, dtype=np.int8), True, method)


def _ints(args: list[str], n: int, defaults: tuple[int, ...], name: str) -> tuple[int, ...]:
    if len(args) > n:
        raise InputError(f"example {name} takes at most {n} numbers")
    try:
        vals = [int(a) for a in args]
    except ValueError:
        raise InputError(f"example {name}: sizes must be whole numbers, got {'x'.join(args)}") from None
    return tuple(vals) + defaults[len(vals):]


EXAMPLES: dict[str, tuple[str, Callable[..., ForceDiagram]]] = {
    "cube": ("a single unit cube", lambda a, seed: cube()),
    "lattice": ("NXxNYxNZ block of cubes (default 3x3x3)",
                lambda a, seed: lattice(*_ints(a, 3, (3, 3, 3), "lattice"))),
    "column": ("LEVELSxSIDES stacked frustums (default 4x6)",
               lambda a, seed: column(*_ints(a, 2, (4, 6), "column"))),
    "bridge": ("NXxNYxNZ arched slab, loads on top, supports at the ends (default 4x1x1: at --size 620 "
               "the paper's piece, 4 patterns x 7 parts)",
               lambda a, seed: bridge(*_ints(a, 3, (4, 1, 1), "bridge"))),
    "piece": ("the paper's trial piece: a 2x2 bay of the bridge, designed with a 2x2 anticlastic subdivision at "
              "620 x 620 x 308 mm, 4 patterns x 7 parts within 760 x 700 mm (the default of 'run')",
              lambda a, seed: piece(*_ints(a, 2, (2, 2), "piece"))),
    "voronoi": ("N random convex cells in a box (default 6, which builds at the default size with M3 "
                "hardware; --seed sets the points)",
                lambda a, seed: voronoi(_ints(a, 1, (6,), "voronoi")[0], seed=seed)),
}

#: design defaults an example brings (the command line wins): the form's diagonal in mm and
#: the anticlastic subdivision. The piece's diagonal makes its surface 620 mm across.
EXAMPLE_DESIGN: dict[str, tuple[float, tuple[int, int] | None]] = {"piece": (772.4, (2, 2))}


def example_design(spec: str) -> tuple[float, tuple[int, int] | None]:
    """(form diagonal in mm, anticlastic subdivision) an example is designed with by default."""
    return EXAMPLE_DESIGN.get(spec.partition(":")[0], (EXAMPLE_SIZE, None))


def example(spec: str, seed: int = 0) -> ForceDiagram:
    """Build a named example: ``NAME`` or ``NAME:AxBxC`` (e.g. ``lattice:4x4x2``)."""
    name, _, args = spec.partition(":")
    if name not in EXAMPLES:
        raise InputError(f"unknown example {name!r}; choose one of {', '.join(EXAMPLES)}")
    return EXAMPLES[name][1]([s for s in args.split("x") if s] if args else [], seed)
