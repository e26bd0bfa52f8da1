"""Writing a design: force and form JSON (re-checkable from the files alone), OBJ and PLY
surfaces, the report, and the preview.

One solution goes straight into the output folder; several go into ``labyrinth-K``
folders with a combined ``preview.png`` and ``report.json`` at the top.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from sfs_base.files import write_json

from .design import Design, Solution
from .io import write_obj, write_ply
from .labyrinth import labyrinth_edges
from .preview import write_preview

__all__ = ["write_design", "form_json", "force_json"]


def form_json(sol: Solution) -> dict[str, Any]:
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


def force_json(sol: Solution) -> dict[str, Any]:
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
    """Write every output of a design into ``outdir`` (see module docstring); return the
    paths written."""
    out = Path(outdir)
    written: list[Path] = []
    many = len(d.solutions) > 1
    # --size scales the form to millimetres; else it keeps the force diagram's numbers
    force_units = d.report.force_diagram.units or "unspecified"
    form_units = "mm" if d.report.options.get("size") else force_units
    for sol in d.solutions:
        folder = out / f"labyrinth-{sol.split}" if many else out
        # each writer runs in this iteration (below), so it may use this iteration's sol
        files: dict[str, Callable[[Path], object]] = {
            "force.json": lambda p: write_json(p, {"units": force_units, **force_json(sol)}),
            "form.json": lambda p: write_json(p, {"units": form_units, **form_json(sol)}),
            "surface.obj": lambda p: write_obj(p, sol.surface, f"sfs-cam shellular surface, units: {form_units}"),
            "surface.ply": lambda p: write_ply(p, sol.surface, form_units),
        }
        smooth = sol.smooth
        if smooth is not None:
            files["surface_smooth.obj"] = lambda p: write_obj(p, smooth, f"Catmull-Clark smoothed, units: {form_units}")
            files["surface_smooth.ply"] = lambda p: write_ply(p, smooth, form_units)
        for name, fn in files.items():
            fn(folder / name)
            written.append(folder / name)
        if many:
            write_json(folder / "report.json", {**d.report.to_json(), "solutions": [sol.report.to_json()]})
            written.append(folder / "report.json")
    if preview:
        write_preview(out / "preview.png", d)
        written.append(out / "preview.png")
    write_json(out / "report.json", d.report.to_json())
    written.append(out / "report.json")
    return written
