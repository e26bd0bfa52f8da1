"""``sfs-cam unfold``: planar-faced surface → disk patterns → tuck-folded, bolted parts."""

from __future__ import annotations

import argparse
from pathlib import Path

from sfs_base.errors import InputError
from sfs_base.text import counted

from .argtypes import positive
from .options import add_unfold_options, unfold_options
from .output import halving_note, progress_printer, staged_folder


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "unfold", help="cut a surface into tuck-folding patterns and bolted parts",
        description="Cut a planar-faced surface (the SFS from 'sfs-cam design', or any OBJ) into disk patterns, "
                    "flatten them with edge- and vertex-tucking molecules, add screw-hole pairs for the profile's bolts, and split "
                    "every pattern into parts with bolted seams. Coordinates are millimetres.")
    p.add_argument("surface", metavar="SURFACE.obj",
                   help="polygon surface: in the units its header names (# units: m, as 'sfs-cam design' writes "
                        "it), else millimetres (see --scale)")
    add_unfold_options(p)
    p.add_argument("--scale", type=positive, default=1.0,
                   help="multiply the surface (in mm, after its header's units) by this first (default 1)")
    p.add_argument("--form", metavar="FORM.json",
                   help="the design's form diagram, for --tuck-width force (default: form.json next to the surface)")
    p.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="folder for the outputs")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from sfs.force import MM_PER_UNIT
    from sfs.io import read_obj_surface, surface_units
    from sfs.surface import Surface
    from sfs.unfold.files import write_unfolding
    from sfs.unfold.unfolding import unfold
    from sfs_base.errors import NeedsScale

    src = Path(args.surface)
    if not src.is_file():
        raise InputError("no such file", source=str(src))
    surface = read_obj_surface(src)
    units = surface_units(src) or "mm"
    factor = MM_PER_UNIT[units] * args.scale
    if units != "mm":
        print(f"{src.name} is in {units} (its header): {MM_PER_UNIT[units]:g} mm each")
    if factor != 1.0:
        surface = Surface(surface.vertices * factor, surface.face_vertices, surface.face_offsets,
                          surface.face_source, surface.n_nodes)
    from profiles import load_material

    opts = unfold_options(args, load_material(args.profile))
    if args.tuck_width == "force":
        from sfs.unfold.member_forces import with_force_widths
        from sfs_base.files import read_json

        if factor != 1.0:
            raise InputError("--tuck-width force takes the surface as the design wrote it, in mm: drop --scale "
                             "(or design it with --size)")
        form = Path(args.form) if args.form else src.with_name("form.json")
        opts = with_force_widths(surface, read_json(form), opts, str(form))
    step, close = progress_printer("unfold")
    try:
        u = unfold(surface, opts, source=str(src), progress=step)
    except NeedsScale as exc:
        if exc.scale is None:
            raise
        lo, hi = (args.scale * k for k in exc.scale)
        raise InputError(f"{exc.reason}: --scale {lo:.3g} to {hi:.3g}", source=str(src)) from None
    finally:  # closed on an error too: a live progress line must not be drawn over it
        close()
    step("writing")
    try:
        with staged_folder(args.output) as tmp:
            r = write_unfolding(u, tmp, opts.hole, opts.thickness, args.allow_collisions)
    finally:
        close()
    note = halving_note(r)
    print(f"{r.faces} faces -> {counted(len(r.patterns), 'pattern')}{note}, {counted(len(r.parts), 'part')}; "
          f"tuck width {r.tuck_width_mm:.1f} mm")
    print(f"  {r.bolts // 2} {r.fastener} bolts ({r.hardware_mm:g} mm hardware, at most {r.bolt_spacing_mm:g} mm apart "
          f"along a seam)" + (f"; {counted(r.seam_tabs, 'seam')} no flange fits closed by a tab"
                              if r.seam_tabs else "") + (f"; {r.unbolted_count} short tucks and seams carry none (first: {r.unbolted[0]}; "
                              "see report.json)" if r.unbolted_count else ""))
    if r.reslit_edges:
        print(f"  {len(r.reslit_edges)} tucks slit into bolted seams: no plane behind their faces cleared the "
              f"steel round them (edges {r.reslit_edges[:10]}{' ...' if len(r.reslit_edges) > 10 else ''})")
    if r.unplaced_mark_count:
        print(f"  warning: {r.unplaced_mark_count} engraved marks found no room clear of creases and holes "
              f"(first: {r.unplaced_marks[0]}; all of the first 100 in report.json)")
    for pat in r.patterns:
        print(f"  pattern {pat.pattern}: {pat.faces} faces, {pat.tucks} tucks, {pat.slits} slits, "
              f"{pat.interior_vertices} VTMs, {pat.size_mm[0]:.0f} x {pat.size_mm[1]:.0f} mm, {pat.fill:.0%} of "
              f"{r.max_size_mm[0]:g} x {r.max_size_mm[1]:g}")
    print(f"  at least {r.pattern_area_bound} patterns of {r.max_size_mm[0]:g} x {r.max_size_mm[1]:g} mm: the parts' "
          f"{r.sheet_area_mm2 / 1e6:.2f} m2 filled as the best pattern fills it ({max(p.fill for p in r.patterns):.0%})")
    if r.uniform_overhead is not None:
        print(f"tuck widths from the member forces: overhead {r.material_overhead:.1%} against "
              f"{r.uniform_overhead:.1%} with uniform widths ({r.material_overhead - r.uniform_overhead:+.1%})")
    print(f"material overhead (tucks / faces): {r.material_overhead:.1%}; "
          f"tuck-angle closure (the layout LP's equality) {r.closure_residual_max:.1e} rad; "
          f"Tachi's tuck-angle condition ({'imposed, --tuck-angles paper' if r.tuck_angles == 'paper' else 'measured; --tuck-angles paper imposes it'}): median {r.tuck_angle_residual_median_deg:.1f} deg, "
          f"worst {r.tuck_angle_residual_max_deg:.1f} deg at vertex {r.tuck_angle_worst_vertex}")
    fb = r.fold_back
    assert fb is not None  # write_unfolding measures it on the files it wrote
    print(f"folded back from parts.json: {fb.faces} faces within {fb.max_vertex_deviation_mm:.1e} mm of the surface, "
          f"{fb.hole_pairs} bolted hole pairs within {fb.max_hole_pair_gap_mm:.1e} mm; "
          + (f"{fb.flaps} tucks and flanges folded into their {r.flap_planes} planes run no deeper than the "
             f"sheet's {fb.clearance_mm:g} mm into each other or the faces" if not fb.collision_count else
             f"{fb.collision_count} of {fb.flaps} tucks and flanges run through another deeper than "
             f"{fb.clearance_mm:g} mm (--allow-collisions; deepest {fb.collisions[0].depth_mm:.1f} mm: "
             f"{fb.collisions[0].a} and {fb.collisions[0].b}; all in report.json)")
          + (f"; warning: {fb.tight_pair_count} pairs that share no vertex come closer than their steel needs "
             f"(closest {fb.tight_pairs[0].a} and {fb.tight_pairs[0].b}: {fb.tight_pairs[0].gap_mm:.2f} mm apart of "
             f"{fb.tight_pairs[0].need_mm:g}; all in report.json)" if fb.tight_pair_count else "")
          + ("; folded halfway between their faces instead, by eye, none collide" if not fb.halfway_collision_count
             else f"; folded halfway between their faces instead, by eye, {fb.halfway_collision_count} pairs would "
                  f"(deepest {fb.halfway_collisions[0].depth_mm:.1f} mm): fold to the angles on the assembly sheet"))
    fo = r.folding
    if fo is not None:
        print(f"folded from flat in the simulation (folding.json, folding.glb): {fo.together} of {fo.parts} parts clear "
              f"with every crease at once, {len(fo.reordered)} in an order of their own (on the assembly sheet)"
              + (f", {len(fo.in_contact)} with panels meeting on the way (deepest {fo.deepest_mm:.1f} mm: "
                 f"{' and '.join(fo.deepest[1:])} of {fo.deepest[0]})" if fo.in_contact else "")
              + (f", {len(fo.stuck)} that lock on the way ({', '.join(fo.stuck[:5])})" if fo.stuck else "")
              + f"; largest strain {fo.max_strain:.1e}"
              + (f" ({fo.unsettled} part steps snapping through, unsettled, not counted)" if fo.unsettled else ""))
    print(f"wrote {args.output}/ (parts.json, dxf/, svg/, assembly.html: the assembly sheet, print on A3)")
    return 0
