"""``sfs-cam design``: force diagram → labyrinths → reciprocal → shellular surface."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from sfs.examples import EXAMPLES

from .options import add_design_options, design_options, labyrinth_choice
from .output import progress_printer, staged_folder


def register(sub: argparse._SubParsersAction) -> None:
    examples = "; ".join(f"{k}: {v[0]}" for k, v in EXAMPLES.items())
    p = sub.add_parser(
        "design", help="turn a force diagram into a shellular funicular surface",
        description="Tetrahedralise a force diagram, find its labyrinths (resolving singular cells), build the "
                    "exact reciprocal form diagram and the shellular surface, and smooth it.",
        epilog=f"Examples: {examples}.")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("force_file", nargs="?", metavar="FORCE_FILE",
                     help="force diagram: .json (ours or COMPAS VolMesh/CellNetwork) or .obj with one object (o) or group (g) per cell")
    src.add_argument("--example", metavar="NAME[:AxBxC]", help="a built-in force diagram instead of a file")
    p.add_argument("--seed", type=int, default=0, help="random seed of the voronoi example (default 0)")
    p.add_argument("--labyrinth", type=labyrinth_choice, default=(0,), metavar="0|1|2|all",
                   help="which of the seed tet's three 2+2 splits to march from; all writes the three "
                        "solutions side by side (default 0)")
    add_design_options(p)
    p.add_argument("--no-preview", action="store_true", help="skip the PNG preview")
    p.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="folder for the outputs")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from sfs.design import design, solution_problem
    from sfs.design_files import write_design
    from sfs.examples import example, example_design
    from sfs.io import read_force_diagram
    from sfs_base.errors import InputError

    t0 = time.perf_counter()
    force = example(args.example, seed=args.seed) if args.example else read_force_diagram(args.force_file)
    read_s = round(time.perf_counter() - t0, 4)
    if args.example:  # the example's own size and subdivision, as 'run' designs it
        size, sub = example_design(args.example)
        args.size = args.size or size
        args.subdivide = args.subdivide or sub
    opts = design_options(args, args.labyrinth)
    step, close = progress_printer("design")
    try:  # closed on an error too: a live progress line must not be drawn over it
        d = design(force, opts, progress=step)
    finally:
        close()
    for rep in d.report.solutions:  # a folded form is not a result: nothing is written
        why = solution_problem(rep)
        if why:
            raise InputError(why, source=args.force_file or f"--example {args.example}")
    # the report's timings cover the whole command but the start-up and the writing
    stages = d.report.timings_s
    stages.update({"read force diagram": read_s, **{k: stages.pop(k) for k in list(stages)}})
    step("writing")
    try:
        with staged_folder(args.output) as tmp:
            write_design(d, tmp, preview=not args.no_preview)
    finally:
        close()
    out = Path(args.output)
    r = d.report
    print(f"force diagram: {r.force_diagram.C} cells, {r.force_diagram.V} vertices; "
          f"{r.tets.count} tets ({r.tets.method}" + (f": the fan did not do, {r.tets.why}" if r.tets.why else "") + ")")
    units = "mm" if r.options.get("size") else r.force_diagram.units or "(the force diagram's units)"
    for s, solved in zip(r.solutions, d.solutions):
        lab, rec, srf = s.labyrinths, s.reciprocal, s.surface
        sing = (f"{lab.singular_tets} singular tets in {len(lab.singular_cells)} cells resolved "
                f"(+{lab.resolution_added_vertices} vertices)") if lab.singular_tets else "no singular cell"
        print(f"labyrinth {s.split}: A {lab.A_edges} / B {lab.B_edges} edges, {sing}")
        print(f"  reciprocal: margin {rec.margin:.4f}, max angle {rec.max_angle_deg:.2e} deg, "
              f"{rec.negative_members} of {rec.members} members of the other sign")
        print(f"  surface: V {srf.V}, E {srf.E}, F {srf.F}, chi {srf.chi}, genus {srf.genus}, "
              f"{srf.boundary_loops} boundary loops, {'2-manifold' if srf.manifold else 'NOT manifold'}, "
              f"planarity {srf.max_planarity:.1e}, {' x '.join(f'{v:.4g}' for v in np.ptp(solved.surface.vertices, axis=0))} "
              f"{units}")
    print(f"wrote {out}/")
    return 0
