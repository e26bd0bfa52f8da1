"""The whole pipeline as one library call: force diagram → design → unfold → nest → G-code
→ stream, each stage writing its own folder of the output (design/, unfold/, nest/,
stream/) with the same files its own command writes.

Each stage reads what the one before it *wrote*: nest takes the parts from
``unfold/parts.json`` as ``sfs-cam nest`` would, so a run is the stages run one by one on
its files. What would stop the run at its end (a sheet larger than the bed, a real laser's
port, controller and settings) is checked before its first stage.
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from sfs_base.errors import InputError, NeedsScale, StreamError
from sfs_base.files import read_json, write_json
from sfs_base.progress import Stage
from sfs_base.tol import EDGE_MM

from .output import staged_folder
from .report import SheetStream, StreamResult

if TYPE_CHECKING:
    from cam.job import Job
    from profiles import MachineProfile, MaterialProfile
    from sfs.design import Design, DesignOptions
    from sfs.force import ForceDiagram
    from sfs.unfold.options import UnfoldOptions
    from sfs.unfold.unfolding import Unfolding, UnfoldReport

__all__ = ["RunOptions", "RunResult", "run_pipeline", "check_before_work"]


@dataclass(frozen=True)
class RunOptions:
    """What a run does. design / unfold : each stage's options; material, machine : the
    profiles; force_widths : tuck widths from the members' forces (``--tuck-width force``);
    allow_collisions : write a kit whose flaps collide; sheet : (w, h) mm or the material's;
    nest_seconds, seed, rotations, part_in_part, reproducible : the packing's; port : a real
    laser's URL, or None for the built-in stand-in at ``time_scale``; stream : False stops
    once nest/ is written; source : the force diagram's name in messages."""

    design: DesignOptions
    unfold: UnfoldOptions
    material: MaterialProfile
    machine: MachineProfile
    force_widths: bool = False
    allow_collisions: bool = False
    sheet: tuple[float, float] | None = None
    nest_seconds: float | None = None
    seed: int = 0
    rotations: str | None = None
    part_in_part: bool | None = None  # None: the material's
    reproducible: bool = False
    solid_folds: bool = False  # fold lines whole in the sheet DXF and SVG (nest --fold-lines solid)
    port: str | None = None
    time_scale: float = 0.001
    stream: bool = True
    source: str = "force diagram"


@dataclass(frozen=True)
class RunResult:
    """What a run made: the design, the unfolding and its report (measured on the files),
    the nested job, the sheets streamed, and the seconds it took."""

    design: Design
    unfolding: Unfolding
    unfold_report: UnfoldReport
    job: Job
    streams: tuple[SheetStream, ...]
    seconds: float


def check_before_work(options: RunOptions, step: Callable[[str], None]) -> None:
    """What would stop the run at its end: the sheet against the bed, the panel powers of a
    laser without power control, and a real laser's port, controller state and settings."""
    from drivers.device import JobNeeds
    from drivers.registry import dialect_family, open_device

    material, machine = options.material, options.machine
    w, h = options.sheet or (material.sheet.width, material.sheet.height)
    if w > machine.bed_width + EDGE_MM or h > machine.bed_height + EDGE_MM:
        raise InputError(f"a {w:g} x {h:g} mm sheet does not fit the {machine.bed_width:g} x "
                         f"{machine.bed_height:g} mm bed of {machine.name}")
    if not machine.power_control:
        from .board import refuse_unattended_panel_changes

        refuse_unattended_panel_changes(material, machine)
    if options.port:
        step(f"checking the laser on {options.port}")
        feed = min(max(op.speed for op in (material.cut, material.perforate, material.engrave)), machine.max_feed)
        needs = JobNeeds(machine, feed, ((0.0, 0.0), (w, h)))
        baud = machine.baud if dialect_family(machine.dialect).console else 115200
        open_device(options.port, needs, baud=baud).probe()


def run_pipeline(force: ForceDiagram, options: RunOptions, out: Path,
                 progress: Callable[[str], None] = lambda _: None) -> RunResult:
    """Run every stage on ``force`` into ``out``; ``progress`` hears each stage begin."""
    from sfs.design import design, solution_problem
    from sfs.design_files import form_json, write_design
    from sfs.preview import write_preview, write_views
    from sfs.unfold.files import write_unfolding
    from sfs.unfold.member_forces import with_force_widths
    from sfs.unfold.unfolding import unfold

    t0 = time.monotonic()
    check_before_work(options, progress)
    d = design(force, options.design, progress)
    why = solution_problem(d.report.solutions[0])
    if why:  # a folded form is not a result: nothing is written
        raise InputError(why, source=options.source)
    progress("writing design/")
    all_three = design(force, replace(options.design, splits=(0, 1, 2), method=d.report.tets.method))
    with staged_folder(out / "design") as tmp:
        write_design(d, tmp)
        write_views(tmp, d)
        write_preview(tmp / "labyrinths.png", all_three)
    sol = d.solutions[0]
    uopts = options.unfold
    if options.force_widths:
        uopts = with_force_widths(sol.surface, form_json(sol), uopts, "design/form.json")
    try:
        u = unfold(sol.surface, uopts, source="design/surface.obj", progress=progress)
    except NeedsScale as exc:
        if exc.scale is None:
            raise
        now = float(np.linalg.norm(np.ptp(sol.form.nodes, axis=0)))  # what --size sets
        raise InputError(f"{exc.reason}: --size {now * exc.scale[0]:.0f} to {now * exc.scale[1]:.0f} (the form "
                         f"diagram's diagonal in mm; now {now:.0f})", source="design/surface.obj") from None
    progress("writing unfold/")
    with staged_folder(out / "unfold") as tmp:
        urep = write_unfolding(u, tmp, uopts.hole, uopts.thickness, options.allow_collisions)
    job = _nest(out, options, progress)
    streams = _stream(out, job, options, progress) if options.stream else ()
    if not options.stream:  # an earlier run's stream/ would tell of sheets this run did not send
        shutil.rmtree(out / "stream", ignore_errors=True)
    else:
        (out / "stream").mkdir(parents=True, exist_ok=True)
        write_json(out / "stream" / "result.json",
                   StreamResult(port=options.port or "built-in simulated laser",
                                time_scale=None if options.port else options.time_scale,
                                sheets=list(streams)).to_json())
    return RunResult(d, u, urep, job, streams, time.monotonic() - t0)


def _nest(out: Path, options: RunOptions, progress: Callable[[str], None]) -> Job:
    """nest/ from the parts unfold/ wrote, as ``sfs-cam nest unfold/parts.json`` reads them."""
    from cam.job import make_job
    from cam.parts import parts_from_data
    from cam.sheet_files import write_job

    data: Any = read_json(out / "unfold" / "parts.json")
    parts = parts_from_data(data, "unfold/parts.json")
    job = make_job(parts, options.material, options.machine, options.sheet, options.nest_seconds, options.seed,
                   options.rotations, progress=progress, part_in_part=options.part_in_part,
                   reproducible=options.reproducible)
    progress("writing nest/")
    with staged_folder(out / "nest") as tmp:
        write_job(job, tmp, solid_folds=options.solid_folds)
    return job


def _stream(out: Path, job: Job, options: RunOptions, progress: Callable[[str], None]) -> tuple[SheetStream, ...]:
    """Each sheet's G-code, as nest/ wrote it, to the laser (or its stand-in)."""
    from drivers.device import Progress, StreamOptions
    from drivers.gcode_lines import read_program, split_program
    from drivers.grbl.streamer import describe_stop
    from drivers.registry import dialect_family, open_device, stand_in

    from .jobfile import needs_of

    machine = options.machine
    family = dialect_family(machine.dialect)
    url, backend = (options.port, None) if options.port else stand_in(
        machine.dialect, options.time_scale, bed_height=machine.bed_height, rx_buffer=machine.rx_buffer,
        acceleration=machine.acceleration, max_feed=machine.max_feed, rapid=machine.rapid)
    results = []
    for sj in job.sheets:
        stage = (f"streaming sheet {sj.sheet.index + 1} to "
                 f"{'the simulated laser' if not options.port else options.port}")
        progress(stage)
        shown = [0]

        def on_progress(p: Progress, stage: str = stage, shown: list[int] = shown) -> None:
            if p.total and (p.acked - shown[0]) * 1000 >= p.total:  # every 0.1 %
                shown[0] = p.acked
                progress(Stage(stage, done=p.acked / p.total))

        name = f"nest/sheet-{sj.sheet.index + 1:02d}.gcode"
        lines = split_program((out / name).read_text(encoding="ascii"))
        try:
            # the file as written is what goes: its reading at nest is used only if they are the same lines
            program = sj.program if sj.program is not None and lines == sj.gcode else \
                read_program(lines, machine.line_length, machine.rx_buffer, name)
            # a board without a console needs the bed and travel speed; GRBL's settings are the simulator's own
            needs = needs_of(program, machine) if not family.console else None
            res = open_device(url, needs, rx_buffer=machine.rx_buffer, backend=backend).run(
                lines, StreamOptions(source=name, on_progress=on_progress), program=program)
        except StreamError as exc:
            raise StreamError(describe_stop(exc, str(out / name)) + "; then stream the later sheets with "
                              "'sfs-cam send'", exc.progress, exc.kind) from None
        results.append(SheetStream(sheet=sj.sheet.index + 1, lines=res.progress.acked, wall_s=res.seconds,
                                   estimated_machine_s=sj.seconds, ok=res.progress.acked == res.progress.total))
    return tuple(results)
