"""``sfs-cam nest`` and ``sfs-cam profiles``: parts → nested sheets → G-code."""

from __future__ import annotations

import argparse
from pathlib import Path

from profiles import MaterialProfile, list_profiles, load_machine, load_profile, profile_toml, user_profile_dir
from sfs_base.errors import InputError, SfsCamError
from sfs_base.files import read_json
from sfs_base.text import counted
from sfs_base.tol import ZERO

from .options import add_nest_options, material_from
from .output import progress_printer, staged_folder


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("nest", help="nest parts on sheets and write the laser job (G-code)",
                       description="Apply a material profile to parts.json (kerf, perforated folds, holes, "
                                   "engraving), nest every part onto stock sheets, order the cuts and write "
                                   "G-code per sheet with DXF, SVG and PNG previews.")
    p.add_argument("parts", metavar="PARTS.json", help="parts from 'sfs-cam unfold' (or written by hand)")
    add_nest_options(p)
    p.add_argument("-o", "--output", required=True, metavar="JOBDIR", help="folder for the job")
    p.add_argument("--accept-profile", action="store_true",
                   help="nest parts unfolded for another sheet thickness or hole than the profile's (an error "
                        "otherwise), with a warning")
    p.set_defaults(run=run)

    q = sub.add_parser("profiles", help="list, show or check material and machine profiles",
                       description=f"Profiles ship with sfs-cam; a file of the same name in {user_profile_dir()} "
                                   "(or $SFS_CAM_PROFILES) overrides the shipped one.")
    q.add_argument("action", choices=("list", "show", "check"))
    q.add_argument("name", nargs="?", help="profile name (show) or file (check)")
    q.set_defaults(run=run_profiles)


def profile_mismatch(made_for: dict | None, material: MaterialProfile) -> str:
    """How the parts' own record (parts.json "made_for") disagrees with the material
    profile they are about to be cut from, or "" (also for files without the record)."""
    if not isinstance(made_for, dict):
        return ""
    want = {"sheet": (made_for.get("thickness_mm"), material.thickness),
            "screw holes": (made_for.get("hole_mm"), material.fastener.hole)}
    bad = [f"{what} {a:g} mm, the profile's {b:g} mm" for what, (a, b) in want.items()
           if isinstance(a, (int, float)) and abs(a - b) > ZERO]
    return f"the parts were unfolded for other material ({'; '.join(bad)}; profile {material.name})" if bad else ""


def run(args: argparse.Namespace) -> int:
    from cam.job import make_job
    from cam.parts import read_parts
    from cam.sheet_files import write_job

    parts = read_parts(args.parts)
    material = material_from(args)
    mismatch = profile_mismatch(read_json(args.parts).get("made_for"), material)
    if mismatch and not args.accept_profile:
        raise InputError(f"{mismatch}: unfold them again with --profile {material.name}, or pass --accept-profile "
                         "to nest them anyway", source=args.parts)
    machine = load_machine(args.machine or material.machine)
    step, close = progress_printer("nest")
    try:  # closed on an error too: a live progress line must not be drawn over it
        job = make_job(parts, material, machine, args.sheet, args.time, args.seed, args.rotations, progress=step,
                       part_in_part=args.part_in_part, reproducible=args.reproducible)
        step("writing")
        with staged_folder(args.output) as tmp:
            write_job(job, Path(tmp), solid_folds=args.fold_lines == "solid")
    finally:
        close()
    s = job.summary
    mins = s.estimated_seconds / 60
    print(f"{counted(s.parts, 'part')} on {counted(s.sheets, 'sheet')} of {s.sheet_mm[0]:g} x {s.sheet_mm[1]:g} mm "
          f"(lower bound {s.sheets_lower_bound}), {s.utilisation_overall:.0%} used; "
          f"{s.sheet_length_in_use_mm:.0f} mm of sheet length in use")
    if s.part_in_part:
        hosts = sorted({r.inside for r in s.part_in_part})
        print(f"  part-in-part: {counted(len(s.part_in_part), 'part')} inside the cut-outs of {', '.join(hosts)}")
    for ps in s.per_sheet:
        print(f"  sheet {ps.sheet}: {counted(len(ps.parts), 'part')}, {ps.utilisation:.0%}, cut {ps.cut_length_mm / 1000:.1f} m, "
              f"travel {ps.travel_mm / 1000:.1f} m (file order {ps.file_order_travel_mm / 1000:.1f} m, "
              f"at least {ps.travel_lower_bound_mm / 1000:.1f} m), "
              f"~{ps.estimated_seconds / 60:.0f} min")
    print(f"{material.name} on {machine.name}: estimated {mins:.0f} min in all")
    if mismatch:
        print(f"  warning (--accept-profile): {mismatch}")
    print(f"wrote {args.output}/")
    return 0


def run_profiles(args: argparse.Namespace) -> int:
    if args.action == "list":
        print(f"{'profile':<20} {'kind':<9} {'status':<8} file")
        for name, kind, path in list_profiles():
            try:  # listed as it would load: a file that parses but would be refused says so
                load_profile(str(path))
                status, why = "ok", ""
            except SfsCamError as exc:
                status, why = "INVALID", f"  ({exc})"
            print(f"{name:<20} {kind:<9} {status:<8} {path}{why}")
        return 0
    if not args.name:
        print(f"sfs-cam profiles {args.action}: a profile name or file is needed")
        return 2
    prof = load_profile(args.name)
    if args.action == "check":
        kind = "material" if isinstance(prof, MaterialProfile) else "machine"
        print(f"{prof.source}: valid {kind} profile {prof.name!r}")
        return 0
    print(profile_toml(prof), end="")
    return 0
