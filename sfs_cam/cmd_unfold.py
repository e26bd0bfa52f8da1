"""``sfs-cam unfold``: planar-faced surface → disk patterns → tuck-folded, bolted parts."""

from __future__ import annotations

import argparse
from pathlib import Path

from sfs.errors import InputError
from sfs.fabrication import UnfoldOptions, default_tuck_width, unfold
from sfs.io import read_obj_surface
from sfs.part_files import write_unfolding

from .argtypes import positive, size
from .output import progress_printer, staged_folder


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "unfold", help="cut a surface into tuck-folding patterns and bolted parts",
        description="Cut a planar-faced surface (the SFS from 'sfs-cam design', or any OBJ) into disk patterns, "
                    "flatten them with edge- and vertex-tucking molecules, add M3 screw-hole pairs, and split "
                    "every pattern into parts with bolted seams. Coordinates are millimetres.")
    p.add_argument("surface", metavar="SURFACE.obj", help="polygon surface in millimetres (see --scale)")
    add_unfold_options(p)
    p.add_argument("--scale", type=positive, default=1.0, help="multiply the surface coordinates first (default 1)")
    p.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="folder for the outputs")
    p.set_defaults(run=run)


def add_unfold_options(p: argparse.ArgumentParser | argparse._ArgumentGroup, material: bool = False) -> None:
    """The unfold options shared by ``unfold`` and ``run``; with ``material`` the thickness and the
    hole default to the material profile's."""
    p.add_argument("--patterns", type=int, default=4, help="number of patterns (default 4, as in the paper)")
    p.add_argument("--parts", type=int, default=7, help="parts per pattern (default 7, as in the paper)")
    p.add_argument("--max-size", type=size, default=(760.0, 700.0), metavar="WxH",
                   help="every pattern must fit this rectangle, in mm (default 760x700)")
    p.add_argument("--thickness", type=positive, default=None if material else 0.5,
                   help="sheet thickness in mm (default " + ("the material's)" if material else "0.5)"))
    p.add_argument("--tuck-width", type=positive, metavar="MM",
                   help="smallest tuck width in mm (default: room for an M3 pair with margins of two "
                        f"thicknesses, {default_tuck_width(0.5):.1f} mm at 0.5 mm)")
    p.add_argument("--hole", type=positive, default=None if material else 3.4, metavar="MM",
                   help="screw clearance hole diameter for previews and the margin checks (default " +
                        ("the material's)" if material else "3.4, M3)"))


def unfold_options(args: argparse.Namespace, thickness: float | None = None,
                   hole: float | None = None) -> UnfoldOptions:
    if args.patterns < 1 or args.parts < 1:
        raise InputError("--patterns and --parts must be at least 1")
    return UnfoldOptions(patterns=args.patterns, parts=args.parts, max_size=args.max_size,
                         thickness=args.thickness or thickness or 0.5, tuck_width=args.tuck_width,
                         hole=args.hole or hole or 3.4)


def run(args: argparse.Namespace) -> int:
    src = Path(args.surface)
    if not src.is_file():
        raise InputError("no such file", source=str(src))
    surface = read_obj_surface(src)
    if args.scale != 1.0:
        from sfs.surface import Surface

        surface = Surface(surface.vertices * args.scale, surface.face_vertices, surface.face_offsets,
                          surface.face_source, surface.n_nodes)
    opts = unfold_options(args)
    step, close = progress_printer("unfold")
    u = unfold(surface, opts, source=str(src), progress=step)
    step("writing")
    with staged_folder(args.output) as tmp:
        write_unfolding(u, tmp, opts.hole)
    close()
    r = u.report
    extra = len(r["patterns"]) - r["patterns_requested"]
    note = f" ({extra} split off where a pattern could not lie flat in one piece)" if extra > 0 else ""
    print(f"{r['faces']} faces -> {len(r['patterns'])} patterns{note}, {len(r['parts'])} parts; "
          f"tuck width {r['tuck_width_mm']:.1f} mm")
    for problem in r["hole_problems"][:10]:
        print(f"  warning: {problem}")
    for pat in r["patterns"]:
        print(f"  pattern {pat['pattern']}: {pat['faces']} faces, {pat['tucks']} tucks, {pat['slits']} slits, "
              f"{pat['interior_vertices']} VTMs, {pat['size_mm'][0]:.0f} x {pat['size_mm'][1]:.0f} mm")
    print(f"material overhead (tucks / faces): {r['material_overhead']:.1%}; "
          f"fold-back deviation {r['fold_back_max_deviation_mm']:.1e} mm; "
          f"closure residual {r['closure_residual_max']:.1e} rad")
    print(f"wrote {args.output}/")
    return 0
