"""A Lihuiyu M2-Nano board over USB as a :class:`~drivers.device.Device`: the job encoded in
the board's commands once, its panel powers shown before it runs, then streamed."""

from __future__ import annotations

import time
from typing import Sequence

from drivers.device import ControllerInfo, JobNeeds, JobResult, PanelStep, StreamOptions
from drivers.gcode_lines import Program, read_program
from drivers.lihuiyu.encode import LhyJob, encode_job
from drivers.lihuiyu.stream import BoardStreamer
from drivers.lihuiyu.usb import LhyLink
from sfs_base.errors import ConnectionFailed, ControllerError

__all__ = ["BoardDevice"]


class BoardDevice:
    """The board on ``url`` (``usb://lihuiyu[?index=N|serial=S]``). ``needs`` (from the
    machine profile) gives the bed, the travel speed, the speed codes and the bound of what
    the board holds; ``backend``: the pyusb backend (None: the system's)."""

    def __init__(self, url: str, needs: JobNeeds | None, *, backend: object | None = None) -> None:
        if needs is None:
            raise ControllerError(f"{url} is a USB laser: its machine profile is needed to place the job on its "
                                  "bed (pass --machine lihuiyu-m2nano)")
        self.url, self.needs, self.backend = url, needs, backend
        self._encoded: tuple[Program, int, LhyJob] | None = None  # (the program, start, its bytes)

    @property
    def info(self) -> ControllerInfo:
        return ControllerInfo(f"Lihuiyu M2-Nano on {self.url}", self.needs.machine.rx_buffer, 0, {})

    def probe(self) -> ControllerInfo:
        """The board is there, claimed and released again, and answers a status request."""
        with LhyLink.open(self.url, self.backend) as link:
            if not link.status():
                raise ConnectionFailed(f"{self.url}: the board does not answer")
            return self.info

    def encode(self, program: Program, lines: Sequence[str], start: int, source: str = "job") -> LhyJob:
        """The board's bytes from command ``start`` (kept: the run after it sends the same)."""
        if self._encoded is not None and self._encoded[0] is program and self._encoded[1] == start:
            return self._encoded[2]
        m = self.needs.machine
        job = encode_job(program, list(lines), m.bed_height, m.max_s, m.rapid, start, source,
                         twitchless=m.twitchless, board_speed=m.board_speed)
        self._encoded = (program, start, job)
        return job

    def panel_steps(self, program: Program, lines: Sequence[str], start_line: int = 1,
                    source: str = "job") -> tuple[PanelStep, ...]:
        start = program.index_at_line(start_line) if start_line > 1 else 0
        return self.encode(program, lines, start, source).panel

    def run(self, lines: Sequence[str], options: StreamOptions = StreamOptions(),
            program: Program | None = None) -> JobResult:
        """The board homes first. A restart after a crash resumes at the recorded line: the
        board cannot say where it stopped."""
        o = options
        if program is None:
            program = read_program(list(lines), 79, self.needs.machine.rx_buffer, o.source)
        start = program.index_at_line(o.start_line) if o.start_line > 1 else 0
        job = self.encode(program, lines, start, o.source)
        note = ("the board cannot say where it stopped: resuming at the recorded line " f"{o.start_line}"
                if o.after_restart is not None else "")
        with LhyLink.open(self.url, self.backend) as link:
            st = BoardStreamer(link, buffer=self.needs.machine.rx_buffer, stall=o.stall)
            t0 = time.monotonic()
            prog = st.stream(job, program, on_progress=o.on_progress, should_stop=o.should_stop,
                             on_panel=o.on_panel, should_hold=o.should_hold)
            warn = (f"{st.crc_resends} packet(s) resent after a CRC error",) if st.crc_resends else ()
            return JobResult(prog, time.monotonic() - t0, self.info, warn, note)
