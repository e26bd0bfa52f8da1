"""A GRBL-family controller as a :class:`~drivers.device.Device`: the handshake and its
checks, a job streamed from any line, and a restart that asks the controller where it is."""

from __future__ import annotations

import time
from typing import Sequence

import serial

from drivers.device import ControllerInfo, JobNeeds, JobResult, PanelStep, StreamOptions, job_needs
from drivers.gcode_lines import GRBL_LINE, Program, read_program
from drivers.gcode_state import ParserState
from drivers.grbl.connection import open_port
from drivers.grbl.parser_report import controller_state
from drivers.grbl.streamer import GrblStreamer
from drivers.program_state import (
    check_resume,
    executed_through,
    off_bed,
    origin_text,
    placed,
    restore_lines,
    state_before,
)
from sfs_base.errors import ControllerError, InputError
from sfs_base.tol import EDGE_MM, ZERO

__all__ = ["GrblDevice", "check_controller", "check_placement"]


def check_controller(info: ControllerInfo, needs: JobNeeds) -> list[str]:
    """Refuse (:class:`ControllerError`) what the controller's settings cannot run as the
    job expects; return warnings for what only changes the time estimate."""
    s = info.settings
    refuse, warn = [], []
    if 30 in s and int(s[30]) != needs.machine.max_s:
        refuse.append(f"$30={s[30]:g} but the job's power is scaled to S{needs.machine.max_s} ({needs.machine.name}): every "
                      "cut would run at the wrong power")
    for k, axis in ((110, "X"), (111, "Y")):
        if k in s and needs.feed > s[k] + ZERO:
            refuse.append(f"${k}={s[k]:g} mm/min caps the {axis} feed below the job's {needs.feed:g} mm/min: "
                          "cuts would run slower than set and burn")
    (x0, y0), (x1, y1) = needs.bounds
    if s.get(20) == 1:  # soft limits on: the travel settings are enforced
        for k, hi, axis in ((130, x1, "X"), (131, y1, "Y")):
            if k in s and hi > s[k] + EDGE_MM:
                refuse.append(f"the job reaches {axis}{hi:g} but ${k} allows {s[k]:g} mm of travel")
    for k in (120, 121):
        if k in s and abs(s[k] - needs.machine.acceleration) > 0.2 * needs.machine.acceleration:
            warn.append(f"${k}={s[k]:g} mm/s² differs from the {needs.machine.acceleration:g} of {needs.machine.name}: the time "
                        "estimate is off")
    if refuse:
        raise ControllerError("; ".join(refuse))
    return warn


def check_placement(program: Program, state: ParserState, needs: JobNeeds | None, origin: tuple[float, float] | None,
                    source: str) -> Program:
    """The program placed on the controller's ``state`` (see :func:`~drivers.program_state.placed`),
    refused (:class:`ControllerError`) when it would leave the bed there, or when the job
    must run at ``origin`` (a resume: where its first part was cut) and the controller's work
    origin is elsewhere."""
    if origin is not None:
        x, y = state.work_offset
        if abs(x - origin[0]) > EDGE_MM or abs(y - origin[1]) > EDGE_MM:
            raise ControllerError(f"{source} was started with its work origin at X{origin[0]:.3f} Y{origin[1]:.3f} "
                                  f"(machine mm) and the controller's {origin_text(state)}: the rest would be cut "
                                  "elsewhere on the sheet (a reset clears G92); set the origin back, then resume")
    try:
        here = placed(program, state, source)
    except InputError as exc:
        raise ControllerError(str(exc)) from None
    if needs is not None:
        out = off_bed(here, needs.bed)
        if out is not None:
            m, p = out
            raise ControllerError(f"from the controller's {origin_text(state)}, line {program.file_line[m.command]} of "
                                  f"{source} would take the head to X{p[0]:.1f} Y{p[1]:.1f}, off the "
                                  f"{needs.bed[0]:g} x {needs.bed[1]:g} mm bed of {needs.machine.name}: move the origin "
                                  "(G10 L20 at the sheet's corner) or the job")
    return here


class GrblDevice:
    """A GRBL controller on ``url`` (a serial device, ``sim://…`` or another pyserial URL).

    needs : what the job asks, checked against the controller's settings before any motion;
    line_length, rx_buffer : how the job's lines are read; port : a serial port already
    open (a server that keeps it open), used and left open.
    """

    def __init__(self, url: str, needs: JobNeeds | None = None, *, baud: int = 115200,
                 line_length: int = GRBL_LINE, rx_buffer: int = 128, port: serial.SerialBase | None = None) -> None:
        self.url, self.needs, self.baud = url, needs, baud
        self.line_length, self.rx_buffer, self.port = line_length, rx_buffer, port

    def probe(self) -> ControllerInfo:
        port = self.port or open_port(self.url, baud=self.baud)
        try:
            info = GrblStreamer(port).connect()
            if self.needs is not None:
                check_controller(info, self.needs)
            return info
        finally:
            if self.port is None:
                port.close()

    def panel_steps(self, program: Program, lines: Sequence[str], start_line: int = 1,
                    source: str = "job") -> tuple[PanelStep, ...]:
        return ()  # the job's S words set the power

    def run(self, lines: Sequence[str], options: StreamOptions = StreamOptions(),
            program: Program | None = None) -> JobResult:
        """Bad lines are refused before the port is opened; the controller's settings are
        checked before any motion. After a restart the start is taken from where the
        controller says it is (see :func:`executed_through`)."""
        o = options
        if program is None:
            program = read_program(list(lines), self.line_length, self.rx_buffer, o.source)
        port = self.port or open_port(self.url, baud=self.baud)
        try:
            st = GrblStreamer(port, stall=o.stall)
            info = st.connect(wait_busy=o.wait_busy)
            longest = max((len(c) for c in program.commands), default=0)
            if longest + 1 > info.rx_size:
                raise ControllerError(f"the controller's receive buffer is {info.rx_size} bytes; the job has a "
                                      f"{longest + 1}-byte line")
            start = program.index_at_line(o.start_line) if o.start_line > 1 else 0
            note = ""
            state = controller_state(st.link, st.link.query_status(), info.settings)
            if o.after_restart is not None:  # the controller stopped inside the job: its state is the job's own
                start, note = self._restart_point(program, state.pos, o.after_restart, o.start_line, start)
            else:
                program = check_placement(program, state, self.needs, o.origin, o.source)
            needs = self.needs
            if needs is not None and program.initial != ParserState():
                needs = job_needs(program, needs.machine)
            warnings = check_controller(info, needs) if needs is not None else []
            if o.check:
                st.check_mode(True)
            t0 = time.monotonic()
            pre = restore_lines(state_before(program, start), state) if start > 0 else []
            bad = check_resume(program, start, pre, state) if start > 0 else None
            if bad is not None:
                raise ControllerError(f"{o.source} cannot be resumed at line {program.file_line[start]}: from there "
                                      f"line {program.file_line[bad]} would not move as in one pass (it continues a "
                                      "mode set earlier that cannot be restored alone, such as an arc's G2/G3): "
                                      "resume at an earlier line")
            prog = st.stream(program, start, pre, on_progress=o.on_progress, should_stop=o.should_stop,
                             should_hold=o.should_hold, origin=state.work_offset)
            if o.check:
                st.check_mode(False)
            return JobResult(prog, time.monotonic() - t0, info, tuple(warnings), note)
        finally:
            if self.port is None:
                port.close()

    @staticmethod
    def _restart_point(program: Program, pos: tuple[float, float], acked: int, start_line: int,
                       start: int) -> tuple[int, str]:
        done = executed_through(program, pos, acked - 1)
        if done is None:
            return start, (f"could not tell from the controller's position X{pos[0]:.2f} Y{pos[1]:.2f} what it "
                           f"finished: resuming at line {start_line}, as recorded")
        nxt = done + 1
        c = program.contour[nxt] if nxt < len(program) else None
        if nxt < len(program) and c is not None and c == program.contour[done]:
            nxt = program.index_at_line(program.marker_line[c])  # redo the unfinished contour
        return nxt, (f"the controller finished line {program.file_line[done]} (it rests at X{pos[0]:.2f} "
                     f"Y{pos[1]:.2f}): resuming at line {program.resume_line(nxt) if nxt < len(program) else 'end'}")
