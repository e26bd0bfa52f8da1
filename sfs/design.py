"""The design step as one pure function: force diagram → shellular surface(s) and a report.

``design`` runs tetrahedralisation, the labyrinth solutions asked for, the exact
reciprocal, the surface, optional anticlastic subdivision and Catmull–Clark smoothing,
and collects every count and check with timings. ``write_design`` puts it on disk.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from .complex import tet_adjacency
from .force import ForceDiagram
from .labyrinth import Labyrinths, labyrinth_edges, labyrinths
from .reciprocal import FormDiagram, form_checks, reciprocal
from .subdivision import anticlastic_subdivision, catmull_clark
from .surface import Surface, shellular_surface, surface_report
from .tets import TetComplex, check_tet_complex, tetrahedralise

__all__ = ["DesignOptions", "Solution", "Design", "design", "write_design"]

Progress = Callable[[str], None]


@dataclass(frozen=True)
class DesignOptions:
    """Options of the design step (see ``sfs-cam design --help``)."""

    method: str = "fan"
    apex: str | Mapping[int, int] = "lowest"
    splits: tuple[int, ...] = (0,)
    seed_tet: int = 0
    patch: float = 1.0
    weights: str = "even"
    subdivide: tuple[int, int] | None = None
    smooth: int = 1
    boundary_length: float | None = None
    size: float | None = None


@dataclass(frozen=True)
class Solution:
    """One labyrinth solution carried through to its surfaces."""

    split: int
    labyrinths: Labyrinths
    complex: TetComplex  # the complex the form diagram is dual to (subdivided if asked)
    colours: np.ndarray
    form: FormDiagram
    surface: Surface
    smooth: Surface | None
    report: dict[str, Any]


@dataclass(frozen=True)
class Design:
    force: ForceDiagram
    tets: TetComplex
    solutions: tuple[Solution, ...]
    report: dict[str, Any] = field(default_factory=dict)


def _timed(progress: Progress | None, timings: dict[str, float], name: str, fn: Callable[[], Any]) -> Any:
    if progress:
        progress(name)
    t0 = time.perf_counter()
    out = fn()
    timings[name] = round(time.perf_counter() - t0, 4)
    return out


def design(force: ForceDiagram, options: DesignOptions = DesignOptions(),
           progress: Progress | None = None) -> Design:
    """Run the design step on a validated force diagram."""
    timings: dict[str, float] = {}
    tc = _timed(progress, timings, "tetrahedralise", lambda: tetrahedralise(force, options.method, options.apex))
    tet_report = check_tet_complex(tc, force)
    solutions = []
    for split in options.splits:
        solutions.append(_solution(force, tc, split, options, progress))
    report = {
        "force_diagram": {**force.topology_counts(), "diagonal": force.diagonal,
                          "repairs": list(force.repairs), "loads": len(force.loads), "supports": len(force.supports)},
        "tets": {"method": tc.method, "count": tc.n_tets, **tet_report},
        "options": {"method": options.method, "apex": options.apex if isinstance(options.apex, str) else "per cell",
                    "splits": list(options.splits), "patch": options.patch, "weights": options.weights,
                    "subdivide": list(options.subdivide) if options.subdivide else None,
                    "smooth": options.smooth, "boundary_length": options.boundary_length, "size": options.size},
        "timings_s": timings,
        "solutions": [s.report for s in solutions],
    }
    return Design(force, tc, tuple(solutions), report)


def _solution(force: ForceDiagram, tc: TetComplex, split: int, o: DesignOptions,
              progress: Progress | None) -> Solution:
    t: dict[str, float] = {}
    lab = _timed(progress, t, f"labyrinths {split}", lambda: labyrinths(tc, split=split, seed_tet=o.seed_tet))
    cx, cols = lab.complex, lab.colours
    if lab.singular:
        check_tet_complex(cx, force)
    if o.subdivide:
        n, m = o.subdivide
        cx, cols = _timed(progress, t, "anticlastic subdivision", lambda: anticlastic_subdivision(cx, cols, n, m))
    adj = tet_adjacency(cx.tets)
    form, rinfo = _timed(progress, t, "reciprocal", lambda: reciprocal(cx, o.patch, o.size, o.weights, adj))
    fchk = form_checks(form, cx)
    surf = _timed(progress, t, "surface", lambda: shellular_surface(cx, cols, form, o.boundary_length, adj))
    srep = surface_report(surf)
    smooth = None
    srep_smooth = None
    if o.smooth > 0:
        smooth, _ = _timed(progress, t, "catmull-clark", lambda: catmull_clark(surf, o.smooth))
        srep_smooth = surface_report(smooth)
    la, lb = labyrinth_edges(lab.complex.tets, lab.colours)
    neg = form.negative_members
    report = {
        "split": split,
        "seed_tet": o.seed_tet,
        "labyrinths": {
            "A_edges": int(len(la)), "B_edges": int(len(lb)),
            "singular_tets": len(lab.singular),
            "singular_cells": lab.singular_cells,
            "singular": [{"tet": s.tet, "cell": s.cell, "monochrome_triangles": [list(f) for f in s.monochrome],
                          "odd_edges": [{"edge": [a, b], "tets": k} for a, b, k in s.odd_edges]}
                         for s in lab.singular[:200]],
            "resolution_added_vertices": lab.added_vertices,
            "tets_after_resolution": lab.complex.n_tets,
            "all_tets_2_2": bool(np.all(cols[cx.tets].sum(axis=1) == 2)),
        },
        "complex": {"tets": cx.n_tets, "vertices": int(len(cx.vertices)), "method": cx.method},
        "reciprocal": {"margin": form.margin, "patch": form.patch, **fchk, **rinfo,
                       "negative_member_faces": form.edge_faces[neg[:200]].tolist()},
        "surface": srep,
        "smooth": srep_smooth,
        "timings_s": t,
    }
    return Solution(split, lab, cx, cols, form, surf, smooth, report)


def _form_json(sol: Solution) -> dict[str, Any]:
    """The form diagram with, per edge, the force triangle it is dual to."""
    f = sol.form
    # external edges end where the surface closes its boundary faces
    ends = sol.surface.vertices[sol.surface.n_nodes:sol.surface.n_nodes + len(f.ext_nodes)]
    return {
        "nodes": f.nodes,
        "edges": [{"nodes": [int(a), int(b)], "force_face": [int(x) for x in tri], "force": float(fo),
                   "length": float(s)} for (a, b), tri, fo, s in zip(f.edges, f.edge_faces, f.force, f.signed_length)],
        "external": [{"node": int(n), "force_face": [int(x) for x in tri], "force": float(fo),
                      "direction": d.tolist(), "end": e.tolist()}
                     for n, tri, fo, d, e in zip(f.ext_nodes, f.ext_faces, f.ext_force, f.ext_dir, ends)],
        "margin": f.margin,
        "patch": f.patch,
        "weights": f.weights,
    }


def _force_json(sol: Solution) -> dict[str, Any]:
    cx = sol.labyrinths.complex
    la, lb = labyrinth_edges(cx.tets, sol.labyrinths.colours)
    return {
        "vertices": cx.vertices,
        "vertex_kind": cx.vertex_kind,
        "tets": cx.tets,
        "tet_cell": cx.tet_cell,
        "colours": sol.labyrinths.colours,
        "labyrinth_edges": {"A": la, "B": lb},
        "seed_tet": sol.labyrinths.seed_tet,
        "split": sol.split,
        "subdivided": {"vertices": sol.complex.vertices, "tets": sol.complex.tets, "colours": sol.colours}
        if sol.complex is not cx else None,
    }


def write_design(d: Design, outdir: str | Path, preview: bool = True) -> list[Path]:
    """Write every output of a design into ``outdir``; return the paths written.

    One solution goes straight into ``outdir``; several go into ``labyrinth-K`` folders
    with a combined ``preview.png`` and ``report.json`` at the top.
    """
    from .io import write_json, write_obj, write_ply

    out = Path(outdir)
    written: list[Path] = []
    many = len(d.solutions) > 1
    for sol in d.solutions:
        folder = out / f"labyrinth-{sol.split}" if many else out
        files = {
            "force.json": lambda p, s=sol: write_json(p, _force_json(s)),
            "form.json": lambda p, s=sol: write_json(p, _form_json(s)),
            "surface.obj": lambda p, s=sol: write_obj(p, s.surface, "sfs-cam shellular surface"),
            "surface.ply": lambda p, s=sol: write_ply(p, s.surface),
        }
        if sol.smooth is not None:
            files["surface_smooth.obj"] = lambda p, s=sol: write_obj(p, s.smooth, "Catmull-Clark smoothed")
            files["surface_smooth.ply"] = lambda p, s=sol: write_ply(p, s.smooth)
        for name, fn in files.items():
            fn(folder / name)
            written.append(folder / name)
        if many:
            write_json(folder / "report.json", {**d.report, "solutions": [sol.report]})
            written.append(folder / "report.json")
    if preview:
        from .preview import write_preview

        write_preview(out / "preview.png", d)
        written.append(out / "preview.png")
    write_json(out / "report.json", d.report)
    written.append(out / "report.json")
    return written
