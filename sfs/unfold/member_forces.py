"""ETM widths from the forces: the paper's outlook ("ETMs with different widths …
proportional to the force distribution … constant stress distribution").

The shellular surface's vertices start with the form diagram's nodes, then the ends of its
external force edges (as ``sfs-cam design`` writes them); a surface edge between two nodes
is a member and carries its force, one from a node to an end carries that external force,
the others (along the boundary) carry none. Each ETM is made as wide as the hardware needs
times the member's force over the least member force, so the tucks' section grows with
the force they carry and none is narrower than the bolts need.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sfs_base.errors import InputError

from ..surface import Surface
from .options import UnfoldOptions
from .polymesh import PolyTopology, poly_topology

__all__ = ["edge_forces", "force_widths", "with_force_widths"]


def edge_forces(s: Surface, topo: PolyTopology, form: dict[str, Any], source: str = "form.json") -> np.ndarray:
    """|force| (e,) of every surface edge in ``topo``'s order, NaN where it carries none.

    form : the form diagram as ``sfs-cam design`` writes it (form.json). Raises
    :class:`InputError` when its nodes and external ends are not the surface's vertices.
    """
    try:
        nodes = np.asarray(form["nodes"], float).reshape(-1, 3)
        members = [(int(e["nodes"][0]), int(e["nodes"][1]), abs(float(e["force"]))) for e in form["edges"]]
        external = [(int(x["node"]), abs(float(x["force"]))) for x in form.get("external", [])]
    except (KeyError, TypeError, ValueError, IndexError):
        raise InputError("not a form diagram as 'sfs-cam design' writes it (nodes, edges with forces)",
                         source=source) from None
    n, b = len(nodes), len(external)
    scale = float(np.ptp(s.vertices, axis=0).max()) or 1.0
    if len(s.vertices) < n + b or not np.allclose(s.vertices[:n], nodes, atol=1e-6 * scale):
        raise InputError(f"its {n} nodes are not the surface's first vertices: give the form.json written with "
                         "this surface by 'sfs-cam design'", source=source)
    force = {}
    for u, v, f in members:
        force[(min(u, v), max(u, v))] = f
    for i, (node, f) in enumerate(external):
        force[(min(node, n + i), max(node, n + i))] = f
    return np.array([force.get((int(a), int(c)), np.nan) for a, c in np.sort(topo.edges, axis=1)])


def force_widths(forces: np.ndarray, least: float) -> np.ndarray:
    """Least ETM width (e,) per edge: ``least`` times its force over the smallest force
    carried, ``least`` where it carries none."""
    carried = forces[np.isfinite(forces) & (forces > 0)]
    if not len(carried):
        return np.full(len(forces), least)
    return np.where(np.isfinite(forces) & (forces > 0), least * forces / carried.min(), least)


def with_force_widths(s: Surface, form: dict[str, Any], opts: UnfoldOptions, source: str = "form.json"
                      ) -> UnfoldOptions:
    """``opts`` whose ETMs take their least widths from the member forces of ``form``."""
    from dataclasses import replace

    widths = force_widths(edge_forces(s, poly_topology(s), form, source), opts.min_width)
    return replace(opts, edge_widths=tuple(float(w) for w in widths))
