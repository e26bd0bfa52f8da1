"""``sfs-cam run``: force diagram → design → unfold → nest → G-code → stream, in one go.

Each stage writes into its own folder of OUTDIR (design/, unfold/, nest/, stream/), the
same files the stage's own command writes, so any later stage can be re-run alone on them.
Without ``--port`` the job goes to the built-in simulated laser, fast-forwarded.
"""

from __future__ import annotations

import argparse
import json
import shlex
import shutil
import time
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from sfs_base.tol import EDGE_MM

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
from .output import halving_note, progress_printer, staged_folder

if TYPE_CHECKING:
    from cam.profiles import MachineProfile, MaterialProfile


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


def _check_before_work(args: argparse.Namespace, material: MaterialProfile, machine: MachineProfile,
                       step: Callable[[str], None]) -> None:
    """What would stop the run at its end, checked before its first stage: the sheet against
    the bed, and a real laser's port, controller state, laser mode and settings."""
    from drivers.device import JobNeeds
    from drivers.registry import dialect_family, open_device
    from sfs_base.errors import InputError

    w, h = args.sheet or (material.sheet.width, material.sheet.height)
    if w > machine.bed_width + EDGE_MM or h > machine.bed_height + EDGE_MM:
        raise InputError(f"a {w:g} x {h:g} mm sheet does not fit the {machine.bed_width:g} x "
                         f"{machine.bed_height:g} mm bed of {machine.name}")
    if not machine.power_control:
        from .board import refuse_unattended_panel_changes

        refuse_unattended_panel_changes(material, machine)
    if args.port:
        step(f"checking the laser on {args.port}")
        feed = min(max(op.speed for op in (material.cut, material.perforate, material.engrave)), machine.max_feed)
        needs = JobNeeds(machine.name, machine.max_s, feed, ((0.0, 0.0), (w, h)), machine.acceleration,
                         (machine.bed_width, machine.bed_height), machine.rapid, machine.rx_buffer)
        baud = machine.baud if dialect_family(machine.dialect).console else 115200
        open_device(args.port, needs, baud=baud).probe()


def run(args: argparse.Namespace) -> int:
    from cam.job import make_job
    from cam.parts import parts_from_data
    from cam.profiles import load_machine
    from cam.sheet_files import write_job
    from drivers.device import StreamOptions
    from drivers.gcode_lines import read_program
    from drivers.grbl.streamer import describe_stop
    from drivers.registry import dialect_family, open_device, stand_in
    from sfs.design import design, solution_problem
    from sfs.design_files import form_json, write_design
    from sfs.examples import example, example_design
    from sfs.io import read_force_diagram
    from sfs.preview import write_preview, write_views
    from sfs.unfold.files import part_record, write_unfolding
    from sfs.unfold.member_forces import with_force_widths
    from sfs.unfold.unfolding import unfold
    from sfs_base.errors import InputError, StreamError
    from sfs_base.files import write_json

    from .jobfile import needs_of
    from .report import SheetStream, StreamResult, write_run_report

    if args.port and args.no_stream:
        raise InputError("--port names a laser to stream to and --no-stream streams nothing: use one of them")
    if args.port and not args.yes:
        raise InputError("streaming to a real laser needs --yes (or use 'sfs-cam send' to confirm per sheet)")
    out = Path(args.output)
    step, close = progress_printer("run", quiet=args.quiet or args.json)
    t0 = time.monotonic()
    args.example = None if args.force_file else args.example or "piece"
    force = read_force_diagram(args.force_file) if args.force_file else example(args.example, args.seed)
    size, sub = example_design(args.example) if args.example else (EXAMPLE_SIZE, None)
    args.size = args.size or size
    args.subdivide = args.subdivide or sub
    material = material_from(args)
    machine = load_machine(args.machine or material.machine)
    dopts = design_options(args, (args.labyrinth,))
    opts = unfold_options(args, material)
    widths_from_forces = args.tuck_width == "force"
    _check_before_work(args, material, machine, step)
    d = design(force, dopts, step)
    why = solution_problem(d.report.solutions[0])
    if why:  # a folded form is not a result: nothing is written
        raise InputError(why, source=args.force_file or f"--example {args.example}")
    step("writing design/")
    all_three = design(force, replace(dopts, splits=(0, 1, 2)))
    with staged_folder(out / "design") as tmp:
        write_design(d, tmp)
        write_views(tmp, d)
        write_preview(tmp / "labyrinths.png", all_three)
    sol = d.solutions[0]
    if widths_from_forces:
        opts = with_force_widths(sol.surface, form_json(sol), opts, "design/form.json")
    u = unfold(sol.surface, opts, source="design/surface.obj", progress=step)
    step("writing unfold/")
    with staged_folder(out / "unfold") as tmp:
        urep = write_unfolding(u, tmp, opts.hole, opts.thickness, args.allow_collisions)
    parts = parts_from_data({"parts": [part_record(p, opts.hole) for p in u.parts]}, "unfold/parts.json")
    job = make_job(parts, material, machine, args.sheet, args.time, args.seed, args.rotations, progress=step,
                   part_in_part=args.part_in_part, reproducible=args.reproducible)
    step("writing nest/")
    with staged_folder(out / "nest") as tmp:
        write_job(job, tmp)
    family = dialect_family(machine.dialect)
    url, backend = (args.port, None) if args.port else stand_in(
        machine.dialect, args.time_scale, bed_height=machine.bed_height, rx_buffer=machine.rx_buffer,
        acceleration=machine.acceleration, max_feed=machine.max_feed, rapid=machine.rapid)
    results = []
    for sj in job.sheets if not args.no_stream else ():
        step(f"streaming sheet {sj.sheet.index + 1} to {'the simulated laser' if not args.port else args.port}")
        name = f"nest/sheet-{sj.sheet.index + 1:02d}.gcode"
        try:
            program = read_program(sj.gcode, machine.line_length, machine.rx_buffer, name)
            # a board without a console needs the bed and travel speed; GRBL's settings are the simulator's own
            needs = needs_of(program, machine) if not family.console else None
            res = open_device(url, needs, rx_buffer=machine.rx_buffer, backend=backend).run(
                sj.gcode, StreamOptions(source=name), program=program)
        except StreamError as exc:
            close()
            raise StreamError(describe_stop(exc, str(out / name)) + "; then stream the later sheets with "
                              "'sfs-cam send'", exc.progress, exc.kind) from None
        results.append(SheetStream(sheet=sj.sheet.index + 1, lines=res.progress.acked, wall_s=res.seconds,
                                   estimated_machine_s=sj.seconds, ok=res.progress.acked == res.progress.total))
    if args.no_stream:  # an earlier run's stream/ would tell of sheets this run did not send
        shutil.rmtree(out / "stream", ignore_errors=True)
    else:
        (out / "stream").mkdir(parents=True, exist_ok=True)
        write_json(out / "stream" / "result.json",
                   StreamResult(port=args.port or "built-in simulated laser",
                                time_scale=None if args.port else args.time_scale, sheets=results).to_json())
    write_run_report(out, title=f"sfs-cam run: {args.force_file or args.example}",
                     command=shlex.join(["sfs-cam", *args.argv]),
                     created=datetime.now(timezone.utc).isoformat(timespec="seconds"))
    close()
    srep = sol.report.surface
    rec = sol.report.reciprocal
    s = job.summary
    if args.json:
        fb = urep.fold_back
        print(json.dumps({
            "output": str(out), "seconds": round(time.monotonic() - t0, 1),
            "design": {"tets": d.report.tets.count, "faces": srep.F, "chi": srep.chi, "manifold": srep.manifold,
                       "max_angle_deg": rec.max_angle_deg},
            "unfold": {"patterns": len(u.patterns), "patterns_requested": urep.patterns_requested,
                       "parts": len(u.parts), "material_overhead": urep.material_overhead,
                       "fold_back_mm": fb.worst_mm if fb else None, "collisions": fb.collision_count if fb else None,
                       "halfway_collisions": fb.halfway_collision_count if fb else None,
                       "bolts": urep.bolts // 2},
            "nest": {"sheets": s.sheets, "utilisation": s.utilisation_overall, "estimated_seconds": s.estimated_seconds},
            "stream": None if args.no_stream else {"port": args.port or "built-in simulated laser",
                                                   "lines": sum(r.lines for r in results),
                                                   "ok": all(r.ok for r in results)}}))
        return 0
    print(f"design: {d.report.tets.count} tets, surface {srep.F} faces, chi {srep.chi}, "
          f"{'2-manifold' if srep.manifold else 'NOT manifold'}, max angle {rec.max_angle_deg:.1e} deg")
    split = halving_note(urep)
    assert urep.fold_back is not None  # write_unfolding measures it on the files it wrote
    print(f"unfold: {len(u.patterns)} patterns{split}, {len(u.parts)} parts, overhead {urep.material_overhead:.0%}, "
          f"folded back from parts.json within {urep.fold_back.worst_mm:.1e} mm, "
          f"{urep.fold_back.collision_count} of {urep.fold_back.flaps} flaps colliding "
          f"({urep.fold_back.halfway_collision_count} pairs if folded halfway by eye)"
          + (f" ({len(urep.reslit_edges)} tucks slit into seams: no plane behind their faces cleared them)"
             if urep.reslit_edges else ""))
    print(f"nest: {s.sheets} sheet(s) of {s.sheet_mm[0]:g} x {s.sheet_mm[1]:g} mm, "
          f"{s.utilisation_overall:.0%} used, estimated cut time {s.estimated_seconds / 60:.0f} min"
          + (f", {len(s.part_in_part)} parts nested in cut-outs" if s.part_in_part else ""))
    sent = sum(r.lines for r in results)
    wall = sum(r.wall_s for r in results)
    where = args.port or (f"the built-in emulated K40 (M2-Nano) at {1 / args.time_scale:g}x speed" if backend else
                          f"the built-in simulated laser at {1 / args.time_scale:g}x speed")
    panel = ""
    if not machine.power_control:
        from .board import panel_powers

        panel = "; the panel at " + ", then ".join(f"{p:g} % ({', '.join(ops)})"
                                                   for p, ops in panel_powers(material).items())
    if args.no_stream:
        print(f"stream: none (--no-stream); send nest/sheet-NN.gcode with 'sfs-cam send'{panel}; everything in "
              f"{time.monotonic() - t0:.0f} s")
    else:
        print(f"stream: {sent} lines to {where}, all acknowledged: {all(r.ok for r in results)}, "
              f"{wall:.1f} s wall; everything in {time.monotonic() - t0:.0f} s{panel}")
    print(f"wrote {out}/ (design/, unfold/, nest/{'' if args.no_stream else ', stream/'}, report.html; the assembly "
          "sheet: unfold/assembly.html)")
    return 0
