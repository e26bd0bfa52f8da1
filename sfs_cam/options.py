"""Option groups shared by the stage commands and ``sfs-cam run``, and their conversion
into the library's option values. Defined once here; every command imports them from here.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from profiles import MaterialProfile, load_material
from sfs.tets import APEX_RULES, METHODS
from sfs.unfold.options import BOLT_SPACING, M3_WASHER, UnfoldOptions, default_tuck_width
from sfs_base.errors import InputError

if TYPE_CHECKING:
    from sfs.design import DesignOptions

from . import argtypes

__all__ = ["EXAMPLE_SIZE", "labyrinth_choice", "add_design_options", "design_options", "add_unfold_options", "unfold_options",
           "add_nest_options", "material_from"]

Group = argparse.ArgumentParser | argparse._ArgumentGroup

#: mm: the form diagonal a force file is designed at in 'run' (examples bring their own, sfs.examples)
EXAMPLE_SIZE = 620.0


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


def labyrinth_choice(text: str) -> tuple[int, ...]:
    if text == "all":
        return (0, 1, 2)
    if text in ("0", "1", "2"):
        return (int(text),)
    raise argparse.ArgumentTypeError("choose 0, 1, 2 or all")


def add_design_options(p: Group, size: float | None = None, size_note: str | None = None) -> None:
    """The design options shared by ``design`` and ``run`` (read back by ``design_options``)."""
    p.add_argument("--seed-tet", type=int, default=0, help="tet the labyrinth march starts from (default 0)")
    p.add_argument("--tets", choices=("auto", *METHODS), default="auto",
                   help="tetrahedralisation: fan from an apex per cell (the paper's), five tets per hexahedron, "
                        "barycentric (never singular, never folds), or auto (default): the fan where it makes a "
                        "funicular form, else barycentric")
    p.add_argument("--apex", default="lowest", metavar="RULE|FILE",
                   help=f"apex of the fan per cell: a rule ({' or '.join(APEX_RULES)}: lowest vertex index, always "
                        "conforming, or highest valence) or a JSON file mapping cell index to apex vertex")
    p.add_argument("--subdivide", type=_split, metavar="N[xM]",
                   help="anticlastic subdivision: split every A labyrinth edge in N and B edge in M parts, then "
                        "recompute the exact reciprocal")
    p.add_argument("--smooth", type=int, default=1, metavar="K", help="Catmull-Clark levels of the smoothed surface "
                   "(0 for none; default 1)")
    p.add_argument("--patch", type=argtypes.unit, default=1.0, metavar="P",
                   help="patch size in (0, 1]: target length of members inside a force cell relative to members "
                        "between cells; smaller pulls each anticlastic patch toward its CFS node (default 1)")
    p.add_argument("--weights", choices=("even", "lp"), default="even",
                   help="reciprocal weights: even (least squares toward even members, LP fallback) or lp (maximise "
                        "the smallest member); both are exact (default even)")
    p.add_argument("--boundary-length", type=argtypes.positive, metavar="L",
                   help="drawn length of the external force edges closing boundary faces (default: mean member)")
    p.add_argument("--size", type=argtypes.positive, metavar="D", default=size,
                   help="bounding-box diagonal of the form diagram" + (
                       f" in mm ({size_note})" if size_note else
                       f" in mm (default {size:g})" if size else " (default: the force diagram's; a built-in "
                       "example's own)"))


def design_options(args: argparse.Namespace, splits: tuple[int, ...]) -> DesignOptions:
    from sfs.design import DesignOptions  # imports scipy: not needed for --help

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


def add_unfold_options(p: Group, material: bool = False) -> None:
    """The unfold options shared by ``unfold`` and ``run``: the sheet thickness and the bolts
    come from the material profile (``--profile``; ``material``: the caller adds that option
    itself, with the nesting ones), each overridable here."""
    p.add_argument("--patterns", type=int, default=None,
                   help="number of patterns (default 4, as in the paper; fewer on a surface of under 48 faces, at "
                        "least 12 faces a pattern)")
    p.add_argument("--parts", type=int, default=None,
                   help="parts per pattern (default 7, as in the paper; fewer where a pattern has under 14 faces, at "
                        "least 2 a part)")
    p.add_argument("--max-size", type=argtypes.size, default=(760.0, 700.0), metavar="WxH",
                   help="every pattern must fit this rectangle, in mm (default 760x700)")
    if not material:
        p.add_argument("--profile", default="stainless-0.5",
                       help="material profile name or .toml: its thickness and [fastener] (default stainless-0.5)")
    p.add_argument("--thickness", type=argtypes.positive, default=None,
                   help="sheet thickness in mm (default the material's: 0.5 for stainless-0.5)")
    p.add_argument("--tuck-width", type=argtypes.tuck_width, metavar="MM|force",
                   help="smallest tuck width in mm (default: each half takes a bolt with its washer, the washer "
                        f"a margin of two thicknesses from the creases: {default_tuck_width(0.5):.1f} mm for M3 "
                        "at 0.5 mm); 'force': each tuck that wide times its member's force over the least member "
                        "force (the paper's constant-stress outlook; the forces from the design's form.json)")
    p.add_argument("--washer", type=argtypes.positive, default=None, metavar="MM",
                   help=f"widest hardware round a hole, washer, nut or head (default the profile's [fastener]: "
                        f"{M3_WASHER:g}, an ISO 7089 M3 washer): holes keep it clear of creases and edges")
    p.add_argument("--bolt-spacing", type=argtypes.positive, default=None, metavar="MM",
                   help="longest stretch of seam one bolt holds; longer seams get two or more (default the "
                        f"profile's [fastener]: {BOLT_SPACING:g})")
    p.add_argument("--tuck-angles", choices=("compact", "paper"), default="compact",
                   help="how far the tucks turn: compact (narrow, even tucks; default) or paper (the paper's "
                        "tuck-angle condition first: a smaller residual, wider tucks, often more patterns)")
    p.add_argument("--max-turn", type=argtypes.positive, default=None, metavar="DEG",
                   help="largest angle a tuck turns by, under 180 (default 60 with --tuck-angles compact, 120 "
                        "with paper: its condition asks steep edges for large turns); larger turns mean wider "
                        "tucks, smaller ones more cuts")
    p.add_argument("--hole", type=argtypes.positive, default=None, metavar="MM",
                   help="screw clearance hole diameter (default the profile's [fastener]: 3.4 for M3)")
    p.add_argument("--flap-planes", choices=("chosen", "halfway"), default="chosen",
                   help="where each folded tuck and flange goes, behind its two faces: chosen (the plane that "
                        "clears every other flap and face; default) or halfway (between its two faces, where a "
                        "folder would put it by eye: tucks still meeting there are slit, even at the cost of more "
                        "patterns); parts.json and the assembly sheet give the fold angles")
    p.add_argument("--allow-collisions", action="store_true",
                   help="write the parts even when folded tucks, flanges or faces run through each other deeper "
                        "than the sheet is thick (an error otherwise); report.json lists them")
    p.add_argument("--allow-unjoined", action="store_true",
                   help="write the parts even when a seam longer than a tab is joined by nothing (no flange "
                        "carries a bolt there and no tab fits; an error otherwise); report.json and the assembly "
                        "sheet list it")


def unfold_options(args: argparse.Namespace, material: MaterialProfile) -> UnfoldOptions:
    """Unfold options from the command line, the thickness and hardware from ``material``
    unless the command line overrides them."""
    if (args.patterns is not None and args.patterns < 1) or (args.parts is not None and args.parts < 1):
        raise InputError("--patterns and --parts must be at least 1")
    if args.max_turn is not None and args.max_turn >= 180.0:
        raise InputError(f"--max-turn {args.max_turn:g}: a tuck cannot turn by 180 degrees or more")
    fast = material.fastener
    return UnfoldOptions(patterns=args.patterns or 4, parts=args.parts or 7,
                         fit_counts=args.patterns is None and args.parts is None, max_size=args.max_size,
                         thickness=args.thickness or material.thickness,
                         tuck_width=None if args.tuck_width == "force" else args.tuck_width,
                         hole=args.hole or fast.hole, washer=args.washer or fast.widest,
                         hardware_margin=fast.margin, bolt_spacing=args.bolt_spacing or fast.spacing,
                         fastener=fast.name, tuck_angles=args.tuck_angles, flap_planes=args.flap_planes,
                         max_turn=args.max_turn, allow_unjoined=args.allow_unjoined)


def add_nest_options(p: Group) -> None:
    """The material, machine and nesting options shared by ``nest`` and ``run``."""
    p.add_argument("--profile", default="stainless-0.5", help="material profile name or .toml (default stainless-0.5)")
    p.add_argument("--machine", help="machine profile name or .toml (default: the material's)")
    p.add_argument("--sheet", type=argtypes.size, metavar="WxH", help="stock sheet in mm (default: the material's)")
    p.add_argument("--rotations", metavar="fixed|90|free|A,B,...",
                   help="allowed part rotations: none, quarter turns, any, or a list of angles in degrees such as "
                        "0,180 for grained sheet that may be flipped but not turned (default: the material's)")
    p.add_argument("--time", type=float, default=None, metavar="S",
                   help="nesting time budget in seconds (default: up to 20, ending once a short first solve fits "
                        "every part on one sheet, where more time would only tighten the offcut)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the nesting (default 0)")
    p.add_argument("--reproducible", action="store_true",
                   help="count the budget in sparrow evaluations, not seconds: the same seed then gives the same "
                        "sheets on any machine (a slower machine just takes longer)")
    p.add_argument("--fold-lines", choices=("dashed", "solid"), default="dashed",
                   help="fold lines in the sheet DXF and SVG: the perforation's dashes (default), or each fold whole "
                        "on layers FOLD_VALLEY / FOLD_MOUNTAIN for a laser program that perforates a line itself "
                        "(LightBurn's perforation mode); the G-code always perforates")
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
    if getattr(args, "hole", None):  # run's --hole: the holes cam cuts are the ones unfold checked
        m = replace(m, hole_diameter=args.hole, fastener=replace(m.fastener, hole=args.hole))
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
