"""``sfs-cam coupon``: calibration coupons that set a material profile from measurement."""

from __future__ import annotations

import argparse
from pathlib import Path

from profiles import load_machine, load_material
from sfs_base.errors import InputError

from . import argtypes
from .output import staged_folder


def register(sub: argparse._SubParsersAction) -> None:
    from cam.coupons import COUPON_KINDS

    p = sub.add_parser("coupon", help="write calibration coupons (power/speed grid, kerf comb, perforation folds)",
                       description="Write small test plates to cut from scrap of the profile's material, each cell "
                                   "engraved with its own values: 'power' a grid of squares over cut power and speed, "
                                   "'kerf' a comb whose width gives the kerf and a screw-fit row, 'perforation' fold "
                                   "strips over the valley and mountain densities. The profile's numbers are then "
                                   "set from what was measured. G-code, DXF, SVG, PNG and a JSON of the cells per "
                                   "coupon; the G-code runs from the work origin like a sheet (set it at the scrap's "
                                   "corner).")
    p.add_argument("kinds", nargs="*", type=_kind, metavar="KIND",
                   help=f"{', '.join(COUPON_KINDS)} (default: all three)")
    p.add_argument("--profile", default="stainless-0.5", help="material profile name or .toml (default stainless-0.5)")
    p.add_argument("--machine", help="machine profile name or .toml (default: the material's)")
    p.add_argument("--powers", type=argtypes.numbers, metavar="P,P,...",
                   help="cut powers in %% for the power grid (default: 60-140 %% of the profile's)")
    p.add_argument("--speeds", type=argtypes.numbers, metavar="F,F,...",
                   help="cut speeds in mm/min for the power grid (default: half to twice the profile's)")
    p.add_argument("--densities", type=argtypes.numbers, metavar="D,D,...",
                   help="perforation densities, fractions of the line left uncut (default: the profile's ±0.1, ±0.2)")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="folder for the coupons")
    p.set_defaults(run=run)


def _kind(text: str) -> str:
    from cam.coupons import COUPON_KINDS

    if text not in COUPON_KINDS:
        raise argparse.ArgumentTypeError(f"invalid choice: {text!r} (choose from {', '.join(map(repr, COUPON_KINDS))})")
    return text


def run(args: argparse.Namespace) -> int:
    from cam.coupons import COUPON_KINDS, coupon_sheet, make_coupon
    from cam.sheet_files import write_sheet

    material = load_material(args.profile)
    machine = load_machine(args.machine or material.machine)
    if args.densities and not all(0 < d < 1 for d in args.densities):
        raise InputError(f"--densities {','.join(f'{d:g}' for d in args.densities)}: each must be in (0, 1)")
    kinds = list(dict.fromkeys(args.kinds or COUPON_KINDS))
    made = []
    with staged_folder(args.output) as tmp:
        for kind in kinds:
            coupon = make_coupon(kind, material, machine, powers=args.powers, speeds=args.speeds,
                                 densities=args.densities)
            sj = coupon_sheet(coupon, material, machine)
            write_sheet(sj, Path(tmp) / f"coupon-{kind}", material.name, machine.name,
                        f"{kind} coupon, {material.name} on {machine.name}: {len(coupon.cells)} cells", kerf=material.kerf,
                        coupon=kind, reading=coupon.reading, cells=[c.to_json() for c in coupon.cells])
            made.append((coupon, sj))
    for coupon, sj in made:
        w, h = coupon.size
        print(f"coupon-{coupon.kind}: {len(coupon.cells)} cells on {w:.0f} x {h:.0f} mm of scrap, "
              f"~{sj.seconds / 60:.1f} min; {coupon.reading}")
    print(f"{material.name} on {machine.name}; wrote {args.output}/ (cells and values: coupon-KIND.json)")
    return 0
