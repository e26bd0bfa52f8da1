"""``sfs-cam run``: force diagram → design → unfold → nest → G-code → stream, in one go.

Each stage writes into its own folder of OUTDIR (design/, unfold/, nest/, stream/), the
same files the stage's own command writes, so any later stage can be re-run alone on them.
Without ``--port`` the job goes to the built-in simulated laser, fast-forwarded.
"""

from __future__ import annotations

import argparse
import json
import shlex
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING

from sfs_base.text import counted

from .argtypes import positive
from .options import (
    EXAMPLE_SIZE,
    add_design_options,
    add_nest_options,
    add_unfold_options,
    design_options,
    material_from,
    unfold_options,
)
from .output import halving_note, progress_printer

if TYPE_CHECKING:
    from .pipeline import RunOptions, RunResult


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="the whole pipeline: design, unfold, nest, G-code and stream",
                       description="Run every stage on a force diagram (or the built-in trial piece) and stream the "
                                   "sheets to a laser, or to the built-in simulated one when --port is not given.")
    src = p.add_mutually_exclusive_group()
    src.add_argument("force_file", nargs="?", metavar="FORCE_FILE", help="force diagram (.json or .obj)")
    src.add_argument("--example", default=None, metavar="NAME[:AxBxC]",
                     help="built-in force diagram (default: piece, the paper's 620 x 620 x 310 mm trial piece; see "
                          "'sfs-cam design --help')")
    p.add_argument("-o", "--output", required=True, metavar="OUTDIR")
    g = p.add_argument_group("design (as 'sfs-cam design')")
    g.add_argument("--labyrinth", type=int, choices=(0, 1, 2), default=0,
                   help="labyrinth solution carried on to fabrication (default 0); the report shows all three")
    add_design_options(g, size_note=f"default: the example's own; {EXAMPLE_SIZE:g} for a force file")
    add_unfold_options(p.add_argument_group("unfold (as 'sfs-cam unfold')"), material=True)
    g = p.add_argument_group("nest (as 'sfs-cam nest'); --seed also seeds the voronoi example")
    add_nest_options(g)
    g = p.add_argument_group("stream (as 'sfs-cam send')")
    g.add_argument("--port", metavar="URL", help="laser port or URL (default: the built-in simulated laser)")
    g.add_argument("--time-scale", type=positive, default=0.001,
                   help="speed of the built-in simulated laser: 0.001 runs an hour of cutting in 3.6 s")
    g.add_argument("--yes", action="store_true", help="stream to a real --port without asking")
    g.add_argument("--no-stream", action="store_true",
                   help="stop once nest/ is written: stream nothing (send the sheets later with 'sfs-cam send')")
    p.add_argument("--quiet", action="store_true", help="no progress lines (the summary still prints)")
    p.add_argument("--json", action="store_true",
                   help="for scripts: no progress lines, and the summary as one JSON object on stdout")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from profiles import load_machine
    from sfs.examples import example, example_design
    from sfs.io import read_force_diagram
    from sfs_base.errors import InputError

    from .pipeline import RunOptions, run_pipeline
    from .report import write_run_report

    if args.port and args.no_stream:
        raise InputError("--port names a laser to stream to and --no-stream streams nothing: use one of them")
    if args.port and not args.yes:
        raise InputError("streaming to a real laser needs --yes (or use 'sfs-cam send' to confirm per sheet)")
    out = Path(args.output)
    args.example = None if args.force_file else args.example or "piece"
    force = read_force_diagram(args.force_file) if args.force_file else example(args.example, args.seed)
    size, sub = example_design(args.example) if args.example else (EXAMPLE_SIZE, None)
    args.size = args.size or size
    args.subdivide = args.subdivide or sub
    material = material_from(args)
    options = RunOptions(
        design=design_options(args, (args.labyrinth,)), unfold=unfold_options(args, material), material=material,
        machine=load_machine(args.machine or material.machine), force_widths=args.tuck_width == "force",
        allow_collisions=args.allow_collisions, sheet=args.sheet, nest_seconds=args.time, seed=args.seed,
        rotations=args.rotations, part_in_part=args.part_in_part, reproducible=args.reproducible,
        solid_folds=args.fold_lines == "solid", port=args.port,
        time_scale=args.time_scale, stream=not args.no_stream, source=args.force_file or f"--example {args.example}")
    step, close = progress_printer("run", quiet=args.quiet or args.json)
    try:
        r = run_pipeline(force, options, out, step)
        write_run_report(out, title=f"sfs-cam run: {args.force_file or args.example}",
                         command=shlex.join(["sfs-cam", *args.argv]),
                         created=datetime.now(timezone.utc).isoformat(timespec="seconds"))
    finally:
        close()
    _summary(args, options, r, out)
    return 0


def _summary(args: argparse.Namespace, options: RunOptions, r: RunResult, out: Path) -> None:
    import numpy as np

    d, u, urep, job, results = r.design, r.unfolding, r.unfold_report, r.job, r.streams
    machine, material = options.machine, options.material
    sol = d.solutions[0]
    srep = sol.report.surface
    rec = sol.report.reciprocal
    s = job.summary
    if args.json:
        fb = urep.fold_back
        print(json.dumps({
            "output": str(out), "seconds": round(r.seconds, 1),
            "design": {"tets": d.report.tets.count, "faces": srep.F, "chi": srep.chi, "manifold": srep.manifold,
                       "max_angle_deg": rec.max_angle_deg},
            "unfold": {"patterns": len(u.patterns), "patterns_requested": urep.patterns_requested,
                       "parts": len(u.parts), "material_overhead": urep.material_overhead,
                       "fold_back_mm": fb.worst_mm if fb else None, "collisions": fb.collision_count if fb else None,
                       "halfway_collisions": fb.halfway_collision_count if fb else None,
                       "bolts": urep.bolts // 2},
            "nest": {"sheets": s.sheets, "utilisation": s.utilisation_overall, "estimated_seconds": s.estimated_seconds},
            "stream": None if args.no_stream else {"port": args.port or "built-in simulated laser",
                                                   "lines": sum(s.lines for s in results),
                                                   "ok": all(s.ok for s in results)}}))
        return
    if d.report.tets.why:
        print(f"design: tetrahedralised barycentrically: the fan did not do ({d.report.tets.why})")
    box = " x ".join(f"{v:.0f}" for v in np.ptp(sol.surface.vertices, axis=0))
    print(f"design: {d.report.tets.count} tets, surface {srep.F} faces {box} mm, chi {srep.chi}, "
          f"{'2-manifold' if srep.manifold else 'NOT manifold'}, max angle {rec.max_angle_deg:.1e} deg")
    split = halving_note(urep)
    assert urep.fold_back is not None  # write_unfolding measures it on the files it wrote
    print(f"unfold: {counted(len(u.patterns), 'pattern')}{split}, {counted(len(u.parts), 'part')}, overhead {urep.material_overhead:.0%}, "
          f"folded back from parts.json within {urep.fold_back.worst_mm:.1e} mm, "
          f"{urep.fold_back.collision_count} of {urep.fold_back.flaps} flaps colliding "
          f"({urep.fold_back.halfway_collision_count} pairs if folded halfway by eye)"
          + (f" ({len(urep.reslit_edges)} tucks slit into seams: no plane behind their faces cleared them)"
             if urep.reslit_edges else ""))
    print(f"nest: {counted(s.sheets, 'sheet')} of {s.sheet_mm[0]:g} x {s.sheet_mm[1]:g} mm, "
          f"{s.utilisation_overall:.0%} used, estimated cut time {s.estimated_seconds / 60:.0f} min"
          + (f", {counted(len(s.part_in_part), 'part')} nested in cut-outs" if s.part_in_part else ""))
    sent = sum(s.lines for s in results)
    wall = sum(s.wall_s for s in results)
    from drivers.registry import dialect_family

    where = args.port or (f"the built-in emulated K40 (M2-Nano) at {1 / args.time_scale:g}x speed"
                          if not dialect_family(machine.dialect).console else
                          f"the built-in simulated laser at {1 / args.time_scale:g}x speed")
    panel = ""
    if not machine.power_control:
        from .board import panel_powers

        panel = "; the panel at " + ", then ".join(f"{p:g} % ({', '.join(ops)})"
                                                   for p, ops in panel_powers(material).items())
    if args.no_stream:
        print(f"stream: none (--no-stream); send nest/sheet-NN.gcode with 'sfs-cam send'{panel}; everything in "
              f"{r.seconds:.0f} s")
    else:
        print(f"stream: {sent} lines to {where}, all acknowledged: {all(s.ok for s in results)}, "
              f"{wall:.1f} s wall; everything in {r.seconds:.0f} s{panel}")
    print(f"wrote {out}/ (design/, unfold/, nest/{'' if args.no_stream else ', stream/'}, report.html; the assembly "
          "sheet: unfold/assembly.html)")
