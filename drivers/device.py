"""What every laser device is to the rest of sfs-cam, whatever its family.

A :class:`Device` (a GRBL controller on a serial port, a Lihuiyu board over USB) is made by
:func:`drivers.registry.open_device` from a port URL and what the job needs; it runs a job
from its G-code lines with a :class:`StreamOptions` and reports a :class:`JobResult`. The
types both families report in live here, so that neither family imports the other.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Protocol, Sequence

from drivers.gcode_lines import Program
from profiles.spec import MachineProfile

__all__ = ["Progress", "ControllerInfo", "JobResult", "JobNeeds", "job_needs", "PanelStep", "panel_text", "LaserSegment",
           "StreamOptions", "Device"]


@dataclass
class Progress:
    """How far a stream got. Indices count the program's commands; ``resume_line`` is the
    file line to pass to ``--resume-line`` (the start of the contour in progress)."""

    total: int = 0
    sent: int = 0
    acked: int = 0
    executing: int = 0
    resume_line: int = 1
    resume_contour: int | None = None
    state: str = ""
    pos: tuple[float, float] = (0.0, 0.0)
    started: float = field(default_factory=time.monotonic)
    feed: float | None = None  # mm/min, from the last status report
    planner_free: int | None = None  # blocks free in the planner, from the last status report
    origin: tuple[float, float] | None = None  # the work origin the job runs at, machine mm (GRBL)


@dataclass(frozen=True)
class ControllerInfo:
    """What the handshake learnt: welcome, buffer sizes, settings (``$$``)."""

    welcome: str
    rx_size: int
    planner: int
    settings: dict[int, float]
    warnings: tuple[str, ...] = ()

    @property
    def laser_mode(self) -> bool:
        return self.settings.get(32) == 1


@dataclass(frozen=True)
class JobResult:
    """How a streamed job ended: progress, seconds, what the handshake learnt, warnings."""

    progress: Progress
    seconds: float
    info: ControllerInfo
    warnings: tuple[str, ...] = ()
    note: str = ""  # how the start point was chosen, when the device decided it


@dataclass(frozen=True)
class JobNeeds:
    """What a job asks of the controller: its machine profile, as it is, and what its moves
    need. feed : the fastest feed it asks for (mm/min); bounds : ((x0, y0), (x1, y1)) mm
    around its moves."""

    machine: MachineProfile
    feed: float
    bounds: tuple[tuple[float, float], tuple[float, float]]

    @property
    def bed(self) -> tuple[float, float]:
        """(width, height) mm of the machine's bed."""
        return (self.machine.bed_width, self.machine.bed_height)


def job_needs(program: Program, machine: MachineProfile) -> JobNeeds:
    """What ``program`` asks of ``machine``'s controller."""
    ms = program.moves
    pts = [m.end for m in ms] or [(0.0, 0.0)]
    feed = max((m.feed for m in ms if not m.rapid), default=0.0)
    return JobNeeds(machine, feed, ((min(p[0] for p in pts), min(p[1] for p in pts)),
                                    (max(p[0] for p in pts), max(p[1] for p in pts))))


@dataclass(frozen=True)
class PanelStep:
    """A power the operator sets on the panel before command ``command`` runs (a laser
    without software power control).

    power : % of the machine's maximum (from the job's S over ``max_s``); kinds : the
    contour kinds cut at it; offset : byte offset in the job where it starts (a packet
    boundary)
    """

    command: int
    power: float
    kinds: tuple[str, ...]
    offset: int


def panel_text(steps: tuple[PanelStep, ...]) -> str:
    """What the operator sets on the panel, in order."""
    return "; then ".join(f"{s.power:.0f} % for {', '.join(s.kinds)}" for s in steps)


@dataclass(frozen=True)
class LaserSegment:
    """A stretch a simulated or emulated beam cut: start, end (x, y) mm at ``power``,
    ending at machine time ``t`` s."""

    start: tuple[float, float]
    end: tuple[float, float]
    power: float
    t: float  # machine time at the end


@dataclass(frozen=True)
class StreamOptions:
    """How a job runs: where it starts, who watches, what may hold or stop it.

    start_line : the file line to start at (1-based; a resume sends the modal state and a
        travel to the entry first); check : GRBL's check mode (parsed, nothing moves);
    source : the job's name in messages; after_restart : the acknowledged count a dead
        worker recorded (the start is then worked out from the device); stall : seconds
        without progress before the job stops as stalled; wait_busy : seconds to wait for a
        controller that is busy at the start; on_progress : called with the progress, live;
        should_stop : polled, true stops the job; should_hold : polled, true holds it in
        place (GRBL: a feed hold; a Lihuiyu board: its pause); on_panel : asked at each
        change of panel power (False stops the job)
    """

    start_line: int = 1
    check: bool = False
    source: str = "job"
    after_restart: int | None = None
    stall: float = 30.0
    wait_busy: float = 0.0
    on_progress: Callable[[Progress], None] | None = None
    should_stop: Callable[[], bool] | None = None
    should_hold: Callable[[], bool] | None = None
    on_panel: Callable[[PanelStep], bool] | None = None
    origin: tuple[float, float] | None = None


class Device(Protocol):
    """A laser a job can be run on."""

    url: str

    def probe(self) -> ControllerInfo:
        """Shake hands and check the controller against the job's needs, moving nothing."""
        ...

    def panel_steps(self, program: Program, lines: Sequence[str], start_line: int = 1,
                    source: str = "job") -> tuple[PanelStep, ...]:
        """The powers the operator sets on the panel, in order (none where software sets them)."""
        ...

    def run(self, lines: Sequence[str], options: StreamOptions = StreamOptions(),
            program: Program | None = None) -> JobResult:
        """Run the job (its file lines; ``program``: them already read) to its end or its stop."""
        ...
