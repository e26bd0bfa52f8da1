"""``sfs-cam nest`` and ``sfs-cam profiles``: parts → nested sheets → G-code."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from cam.job import make_job
from cam.parts import read_parts
from cam.profiles import MaterialProfile, list_profiles, load_machine, load_material, load_profile, user_profile_dir
from cam.sheet_files import write_job

from sfs.errors import InputError

from .argtypes import size
from .output import progress_printer, staged_folder


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("nest", help="nest parts on sheets and write the laser job (G-code)",
                       description="Apply a material profile to parts.json (kerf, perforated folds, holes, "
                                   "engraving), nest every part onto stock sheets, order the cuts and write "
                                   "G-code per sheet with DXF, SVG and PNG previews.")
    p.add_argument("parts", metavar="PARTS.json", help="parts from 'sfs-cam unfold' (or written by hand)")
    add_nest_options(p)
    p.add_argument("-o", "--output", required=True, metavar="JOBDIR", help="folder for the job")
    p.set_defaults(run=run)

    q = sub.add_parser("profiles", help="list, show or check material and machine profiles",
                       description=f"Profiles ship with sfs-cam; a file of the same name in {user_profile_dir()} "
                                   "(or $SFS_CAM_PROFILES) overrides the shipped one.")
    q.add_argument("action", choices=("list", "show", "check"))
    q.add_argument("name", nargs="?", help="profile name (show) or file (check)")
    q.set_defaults(run=run_profiles)


def add_nest_options(p: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """The material, machine and nesting options shared by ``nest`` and ``run``."""
    p.add_argument("--profile", default="stainless-0.5", help="material profile name or .toml (default stainless-0.5)")
    p.add_argument("--machine", help="machine profile name or .toml (default: the material's)")
    p.add_argument("--sheet", type=size, metavar="WxH", help="stock sheet in mm (default: the material's)")
    p.add_argument("--rotations", choices=("fixed", "90", "free"), help="allowed part rotations (default: the material's)")
    p.add_argument("--time", type=float, default=20.0, metavar="S", help="nesting time budget in seconds (default 20)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the nesting (default 0)")
    p.add_argument("--reproducible", action="store_true",
                   help="count the budget in sparrow evaluations, not seconds: the same seed then gives the same "
                        "sheets on any machine (a slower machine just takes longer)")
    p.add_argument("--part-in-part", action=argparse.BooleanOptionalAction, default=None,
                   help="nest small parts inside the large cut-outs of others (default: the material's, on)")
    p.add_argument("--lead-in", type=float, metavar="MM",
                   help="pierce this far off every closed cut, in its scrap (default: the material's, 0 = none)")
    p.add_argument("--tabs", type=int, metavar="N", help="uncut tabs per outline holding parts in the sheet "
                   "(default: the material's, 0 = none)")
    p.add_argument("--tab-width", type=float, metavar="MM", help="tab width (default: the material's)")
    p.add_argument("--overcut", type=float, metavar="MM", help="cut this far again past the start of every closed "
                   "cut (default: the material's, 0 = none)")


def material_from(args: argparse.Namespace) -> MaterialProfile:
    """The material profile with the command line's overrides."""
    m = load_material(args.profile)
    lead = m.lead_in if args.lead_in is None else args.lead_in
    tabs = m.tabs if args.tabs is None else args.tabs
    width = m.tab_width if args.tab_width is None else args.tab_width
    overcut = m.overcut if args.overcut is None else args.overcut
    if not 0 <= overcut <= 5:
        raise InputError(f"--overcut {overcut:g} is out of range [0, 5] mm")
    if not 0 <= lead <= 20:
        raise InputError(f"--lead-in {lead:g} is out of range [0, 20] mm")
    if tabs < 0:
        raise InputError("--tabs must be 0 or more")
    if tabs and width <= m.kerf:
        raise InputError(f"--tab-width {width:g} must be wider than the {m.kerf:g} mm kerf of {m.name}")
    return replace(m, lead_in=lead, tabs=tabs, tab_width=width, overcut=overcut)


def run(args: argparse.Namespace) -> int:
    parts = read_parts(args.parts)
    material = material_from(args)
    machine = load_machine(args.machine or material.machine)
    step, close = progress_printer("nest")
    job = make_job(parts, material, machine, args.sheet, args.time, args.seed, args.rotations, progress=step,
                   part_in_part=args.part_in_part, reproducible=args.reproducible)
    step("writing")
    with staged_folder(args.output) as tmp:
        write_job(job, Path(tmp))
    close()
    s = job.summary
    mins = s["estimated_seconds"] / 60
    print(f"{s['parts']} parts on {s['sheets']} sheet(s) of {s['sheet_mm'][0]:g} x {s['sheet_mm'][1]:g} mm "
          f"(lower bound {s['sheets_lower_bound']}), {s['utilisation_overall']:.0%} used; "
          f"{s['sheet_length_in_use_mm']:.0f} mm of sheet length in use")
    if s["part_in_part"]:
        hosts = sorted({r["inside"] for r in s["part_in_part"]})
        print(f"  part-in-part: {len(s['part_in_part'])} parts inside the cut-outs of {', '.join(hosts)}")
    for ps in s["per_sheet"]:
        print(f"  sheet {ps['sheet']}: {len(ps['parts'])} parts, {ps['utilisation']:.0%}, cut {ps['cut_length_mm'] / 1000:.1f} m, "
              f"travel {ps['travel_mm'] / 1000:.1f} m (file order {ps['file_order_travel_mm'] / 1000:.1f} m, "
              f"at least {ps['travel_lower_bound_mm'] / 1000:.1f} m), "
              f"~{ps['estimated_seconds'] / 60:.0f} min")
    print(f"{material.name} on {machine.name}: estimated {mins:.0f} min in all")
    print(f"wrote {args.output}/")
    return 0


def run_profiles(args: argparse.Namespace) -> int:
    if args.action == "list":
        for name, kind, path in list_profiles():
            print(f"{name:<20} {kind:<9} {path}")
        return 0
    if not args.name:
        print(f"sfs-cam profiles {args.action}: a profile name or file is needed")
        return 2
    prof = load_profile(args.name)
    if args.action == "check":
        kind = "material" if isinstance(prof, MaterialProfile) else "machine"
        print(f"{prof.source}: valid {kind} profile {prof.name!r}")
        return 0
    for key, value in vars(prof).items():
        print(f"{key:<14} {value}")
    return 0
