"""A G-code job file as the CLI reads it: its lines, the program they hold (checked before
any port is opened), the machine it was made for, and the box around its cuts."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from sfs_base.errors import InputError

if TYPE_CHECKING:
    from drivers.device import JobNeeds
    from drivers.gcode_lines import Program
    from profiles import MachineProfile

__all__ = ["job_machine", "read_job", "cut_bounds", "needs_of", "check_bed"]


def job_machine(path: Path, name: str | None) -> MachineProfile | None:
    """The machine profile named on the command line, else by the job's sidecar, else None."""
    from profiles import load_machine

    if name:
        return load_machine(name)
    side = path.with_suffix(".json")
    if side.is_file():
        try:
            data = json.loads(side.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise InputError(f"the job's sidecar cannot be read ({exc})", source=str(side)) from None
        if isinstance(data, dict) and data.get("gcode") == path.name and isinstance(data.get("machine"), str):
            return load_machine(data["machine"])
    return None


def read_job(path: Path, machine: MachineProfile | None) -> tuple[list[str], Program]:
    """The job file's lines, and the program they hold, checked line by line (before any
    port is opened)."""
    from drivers.gcode_lines import GRBL_LINE, read_program, split_program

    if not path.is_file():
        raise InputError("no such file", source=str(path))
    lines = split_program(path.read_bytes().decode("latin-1"))  # every byte kept: a bad one is named
    length, rx = (machine.line_length, machine.rx_buffer) if machine else (GRBL_LINE, 128)
    return lines, read_program(lines, length, rx, str(path))


def cut_bounds(program: Program) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """The box around every move that fires the laser (the parts), or None."""

    pts = [p for m in program.moves if m.power > 0 for p in (m.start, m.end)]
    if not pts:
        return None
    return (min(p[0] for p in pts), min(p[1] for p in pts)), (max(p[0] for p in pts), max(p[1] for p in pts))


def needs_of(program: Program, machine: MachineProfile | None) -> JobNeeds | None:
    """What the job asks of the controller, when its machine is known."""
    from drivers.device import job_needs

    if machine is None:
        return None
    return job_needs(program, machine)


def check_bed(program: Program, machine: MachineProfile | None, source: str) -> None:
    """Refuse a job whose moves leave the machine's bed (nothing to check without a machine)."""

    if machine is None:
        return
    pts = [m.end for m in program.moves]
    if pts and (min(min(p) for p in pts) < 0 or max(p[0] for p in pts) > machine.bed_width
                or max(p[1] for p in pts) > machine.bed_height):
        raise InputError(f"the job leaves the {machine.bed_width:g} x {machine.bed_height:g} mm bed of "
                         f"{machine.name}", source=source)
