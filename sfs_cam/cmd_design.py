"""``sfs-cam design``: force diagram → labyrinths → reciprocal → shellular surface."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from sfs.design import DesignOptions, design, write_design
from sfs.errors import InputError
from sfs.examples import EXAMPLES, example
from sfs.io import read_force_diagram
from sfs.tets import APEX_RULES, METHODS

from .argtypes import positive, unit
from .output import progress_printer, staged_folder


def _split(text: str) -> tuple[int, int]:
    parts = text.lower().split("x")
    try:
        vals = [int(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected N or NxM, got {text!r}") from None
    if len(vals) == 1:
        vals = vals * 2
    if len(vals) != 2 or min(vals) < 1:
        raise argparse.ArgumentTypeError(f"expected N or NxM with N, M >= 1, got {text!r}")
    return vals[0], vals[1]


def _labyrinth(text: str) -> tuple[int, ...]:
    if text == "all":
        return (0, 1, 2)
    if text in ("0", "1", "2"):
        return (int(text),)
    raise argparse.ArgumentTypeError("choose 0, 1, 2 or all")


def register(sub: argparse._SubParsersAction) -> None:
    examples = "; ".join(f"{k}: {v[0]}" for k, v in EXAMPLES.items())
    p = sub.add_parser(
        "design", help="turn a force diagram into a shellular funicular surface",
        description="Tetrahedralise a force diagram, find its labyrinths (resolving singular cells), build the "
                    "exact reciprocal form diagram and the shellular surface, and smooth it.",
        epilog=f"Examples: {examples}.")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("force_file", nargs="?", metavar="FORCE_FILE",
                     help="force diagram: .json (ours or COMPAS VolMesh/CellNetwork) or .obj with one group per cell")
    src.add_argument("--example", metavar="NAME[:AxBxC]", help="a built-in force diagram instead of a file")
    p.add_argument("--seed", type=int, default=0, help="random seed of the voronoi example (default 0)")
    p.add_argument("--labyrinth", type=_labyrinth, default=(0,), metavar="0|1|2|all",
                   help="which of the seed tet's three 2+2 splits to march from; all writes the three "
                        "solutions side by side (default 0)")
    add_design_options(p)
    p.add_argument("--no-preview", action="store_true", help="skip the PNG preview")
    p.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="folder for the outputs")
    p.set_defaults(run=run)


def add_design_options(p: argparse.ArgumentParser | argparse._ArgumentGroup, size: float | None = None) -> None:
    """The design options shared by ``design`` and ``run`` (read back by ``design_options``)."""
    p.add_argument("--seed-tet", type=int, default=0, help="tet the labyrinth march starts from (default 0)")
    p.add_argument("--tets", choices=METHODS, default="fan",
                   help="tetrahedralisation: fan from an apex per cell (the paper's), five tets per hexahedron, "
                        "or barycentric (never singular); default fan")
    p.add_argument("--apex", default="lowest", metavar="RULE|FILE",
                   help=f"apex of the fan per cell: a rule ({' or '.join(APEX_RULES)}: lowest vertex index, always "
                        "conforming, or highest valence) or a JSON file mapping cell index to apex vertex")
    p.add_argument("--subdivide", type=_split, metavar="N[xM]",
                   help="anticlastic subdivision: split every A labyrinth edge in N and B edge in M parts, then "
                        "recompute the exact reciprocal")
    p.add_argument("--smooth", type=int, default=1, metavar="K", help="Catmull-Clark levels of the smoothed surface "
                   "(0 for none; default 1)")
    p.add_argument("--patch", type=unit, default=1.0, metavar="P",
                   help="patch size in (0, 1]: target length of members inside a force cell relative to members "
                        "between cells; smaller pulls each anticlastic patch toward its CFS node (default 1)")
    p.add_argument("--weights", choices=("even", "lp"), default="even",
                   help="reciprocal weights: even (least squares toward even members, LP fallback) or lp (maximise "
                        "the smallest member); both are exact (default even)")
    p.add_argument("--boundary-length", type=positive, metavar="L",
                   help="drawn length of the external force edges closing boundary faces (default: mean member)")
    p.add_argument("--size", type=positive, metavar="D", default=size,
                   help="bounding-box diagonal of the form diagram" +
                        (f" in mm (default {size:g})" if size else " (default: the force diagram's)"))


def design_options(args: argparse.Namespace, splits: tuple[int, ...]) -> DesignOptions:
    if args.smooth < 0:
        raise InputError("--smooth must be 0 or more")
    return DesignOptions(method=args.tets, apex=_apex(args.apex), splits=splits, seed_tet=args.seed_tet,
                         patch=args.patch, weights=args.weights, subdivide=args.subdivide, smooth=args.smooth,
                         boundary_length=args.boundary_length, size=args.size)


def _apex(text: str) -> str | dict[int, int]:
    if text in APEX_RULES:
        return text
    path = Path(text)
    if not path.is_file():
        raise InputError(f"--apex must be {' or '.join(APEX_RULES)} or a JSON file of cell -> vertex", source=text)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return {int(k): int(v) for k, v in data.items()}
    except (ValueError, AttributeError, TypeError):
        raise InputError('expected a JSON object {"cell": vertex, ...}', source=text) from None


def run(args: argparse.Namespace) -> int:
    force = example(args.example, seed=args.seed) if args.example else read_force_diagram(args.force_file)
    opts = design_options(args, args.labyrinth)
    step, close = progress_printer("design")
    d = design(force, opts, progress=step)
    step("writing")
    with staged_folder(args.output) as tmp:
        write_design(d, tmp, preview=not args.no_preview)
    close()
    out = Path(args.output)
    r = d.report
    print(f"force diagram: {r['force_diagram']['C']} cells, {r['force_diagram']['V']} vertices; "
          f"{r['tets']['count']} tets ({r['tets']['method']})")
    for s in r["solutions"]:
        lab, rec, srf = s["labyrinths"], s["reciprocal"], s["surface"]
        sing = (f"{lab['singular_tets']} singular tets in {len(lab['singular_cells'])} cells resolved "
                f"(+{lab['resolution_added_vertices']} vertices)") if lab["singular_tets"] else "no singular cell"
        print(f"labyrinth {s['split']}: A {lab['A_edges']} / B {lab['B_edges']} edges, {sing}")
        print(f"  reciprocal: margin {rec['margin']:.4f}, max angle {rec['max_angle_deg']:.2e} deg, "
              f"{rec['negative_members']} of {rec['members']} members of the other sign")
        print(f"  surface: V {srf['V']}, E {srf['E']}, F {srf['F']}, chi {srf['chi']}, genus {srf['genus']}, "
              f"{srf['boundary_loops']} boundary loops, {'2-manifold' if srf['manifold'] else 'NOT manifold'}, "
              f"planarity {srf['max_planarity']:.1e}")
    print(f"wrote {out}/")
    return 0
