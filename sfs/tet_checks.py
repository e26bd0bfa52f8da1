"""Checks of a geometric tet complex against its force diagram: positive, conforming, the
same volume per cell and the same boundary (so shared faces were split alike)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sfs_base.errors import GeometryError
from sfs_base.record import Record
from sfs_base.tol import REL, TINY

from .complex import tet_adjacency
from .force import Face, ForceDiagram, cell_volumes, face_areas

__all__ = ["TetMesh", "TetChecks", "check_tet_complex"]


class TetMesh(Protocol):
    """What the checks read of a tet complex (:class:`sfs.tets.TetComplex`, which imports
    this module to check what it builds)."""

    @property
    def vertices(self) -> np.ndarray: ...  # (n, 3)

    @property
    def tets(self) -> np.ndarray: ...  # (t, 4) vertex indices, positively oriented

    @property
    def tet_cell(self) -> np.ndarray: ...  # (t,) the force diagram's cell of each tet

    def volumes(self) -> np.ndarray: ...  # (t,)


@dataclass(frozen=True)
class TetChecks(Record):
    """Measures of a checked tet complex: worst volume / longest edge³, total volume, and
    the largest relative error of a cell's volume (with a force diagram)."""

    min_tet_quality: float
    volume: float
    volume_error: float | None = None


def check_tet_complex(tc: TetMesh, force: ForceDiagram | None = None) -> TetChecks:
    """Check a geometric tet complex; return its measures.

    Checks: every tet positive and not degenerate, every triangle on at most two tets,
    per-cell volumes equal to the cell volumes and boundary triangles covering exactly
    the force diagram's boundary (so shared faces were triangulated alike on both sides).
    Raises :class:`GeometryError` naming the cell on failure.
    """
    vol = tc.volumes()
    p = tc.vertices[tc.tets]
    edges = p[:, [1, 2, 3, 2, 3, 3]] - p[:, [0, 0, 0, 1, 1, 2]]
    longest = np.linalg.norm(edges, axis=2).max(axis=1)
    quality = vol / np.maximum(longest, TINY) ** 3
    worst = int(np.argmin(quality))
    if quality[worst] <= REL:
        raise GeometryError(f"degenerate tet {worst} in cell {tc.tet_cell[worst]} "
                            f"(volume {vol[worst]:.3g})")
    try:
        adj = tet_adjacency(tc.tets)
    except ValueError as exc:
        raise GeometryError(f"tet complex is not conforming: {exc}") from None
    if force is None:
        return TetChecks(float(quality[worst]), float(vol.sum()))
    per_cell = np.bincount(tc.tet_cell, weights=vol, minlength=len(force.cells))
    expect = cell_volumes(force.vertices, force.cells)
    err = np.abs(per_cell - expect) / np.maximum(expect, TINY)
    bad = int(np.argmax(err))
    if err[bad] > REL:
        raise GeometryError(f"tets of cell {bad} have volume {per_cell[bad]:.12g}, the cell {expect[bad]:.12g}")
    keys: dict[tuple[int, ...], Face] = {}
    count: dict[tuple[int, ...], int] = {}
    for c in force.cells:
        for f in c:
            k = tuple(sorted(f))
            keys[k] = f
            count[k] = count.get(k, 0) + 1
    boundary = [keys[k] for k, n in count.items() if n == 1]
    barea = float(face_areas(force.vertices, boundary).sum()) if boundary else 0.0
    tri = tc.vertices[adj.faces[adj.boundary_faces]]
    tarea = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    if abs(tarea - barea) > REL * max(barea, TINY):
        raise GeometryError("tet complex is not conforming: a shared face was triangulated differently "
                            f"from its two sides (boundary area {tarea:.12g} vs {barea:.12g})")
    return TetChecks(float(quality[worst]), float(vol.sum()), float(err.max()))
