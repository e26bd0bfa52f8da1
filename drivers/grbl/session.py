"""The operator's commands to a GRBL laser: status, home, unlock, jog, one console line.

The terminal (``sfs-cam machine``) and the web console call these. Every motion is
checked first as ``sfs-cam send`` checks a job: not in Alarm, not while a job or a jog
runs, laser mode on (``$32=1``) before anything that could fire, and — with the machine's
bed given — a target on the bed. ``$X`` is sent only when asked, and its explanation
names the alarm it clears; a reset (Ctrl-X) first holds and waits for rest, so the
position is kept.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import serial

from drivers.gcode_lines import fmt, strip
from drivers.gcode_state import ParserState
from drivers.grbl.codes import ALARMS_LOSING_POSITION, alarm_text
from drivers.grbl.connection import open_port
from drivers.grbl.console_rules import console_verdict
from drivers.grbl.link import Status
from drivers.grbl.parser_report import controller_state
from drivers.grbl.streamer import GrblStreamer, StopReport
from sfs_base.errors import ControllerError
from sfs_base.tol import EDGE_MM

__all__ = ["STATES", "PINS", "ACCESSORIES", "describe_report", "Bed", "Machine", "NeedsConfirmation"]

STATES = {"Idle": "ready", "Run": "moving through queued motion", "Hold:0": "feed hold, at rest (~ resumes)",
          "Hold:1": "feed hold, slowing down", "Jog": "jogging", "Alarm": "alarm: motion locked until $H or $X",
          "Door:0": "door open, at rest", "Door:1": "door closed, about to resume", "Door:2": "door open, stopping",
          "Door:3": "door closed, restoring", "Check": "check mode ($C): parses, does not move",
          "Home": "homing", "Sleep": "asleep ($SLP): reset to wake"}
PINS = {"X": "X limit switch", "Y": "Y limit switch", "Z": "Z limit switch", "P": "probe", "D": "door open",
        "H": "hold button", "R": "reset button", "S": "cycle start button"}
ACCESSORIES = {"S": "laser on (M3)", "C": "laser on, dynamic (M4)", "F": "air assist (M8)", "M": "mist (M7)"}
_FIELDS = {"MPos": "machine position", "WPos": "work position", "WCO": "work offset", "Ln": "line number",
           "F": "feed", "FS": "feed, power"}


def describe_report(line: str) -> list[tuple[str, str]]:
    """Every field of a ``<…>`` status report as (name, meaning), in the report's order."""
    body = line.strip()
    if not (body.startswith("<") and body.endswith(">")):
        raise ValueError(f"not a status report: {line!r}")
    state, *fields = body[1:-1].split("|")
    out = [("state", f"{state}: {STATES.get(state, STATES.get(state.split(':')[0], 'unknown state'))}")]
    for f in fields:
        key, _, value = f.partition(":")
        v = value.split(",")
        if key in ("MPos", "WPos", "WCO"):
            out.append((_FIELDS[key], " ".join(f"{a} {x} mm" for a, x in zip("XYZ", v))))
        elif key == "Bf":
            out.append(("buffers free", f"{v[0]} planner blocks, {v[1]} bytes of receive buffer"))
        elif key == "Ln":
            out.append((_FIELDS[key], value))
        elif key == "F":
            out.append(("feed", f"{v[0]} mm/min"))
        elif key == "FS":
            out.append(("feed, power", f"{v[0]} mm/min, S{v[1]}"))
        elif key == "Pn":
            out.append(("inputs", ", ".join(PINS.get(c, f"pin {c}") for c in value) or "none"))
        elif key == "Ov":
            out.append(("overrides", f"feed {v[0]} %, rapid {v[1]} %, power {v[2]} %"))
        elif key == "A":
            out.append(("accessories", ", ".join(ACCESSORIES.get(c, c) for c in value)))
        else:
            out.append((key, value))
    return out


class NeedsConfirmation(ControllerError):
    """A console line that moves, fires, unlocks or changes settings, sent unconfirmed."""


@dataclass(frozen=True)
class Bed:
    """The machine's bed (mm), from its profile: where a motion may go."""

    name: str
    width: float
    height: float

    def check(self, x: float, y: float, what: str) -> None:
        if not (-EDGE_MM <= x <= self.width + EDGE_MM and -EDGE_MM <= y <= self.height + EDGE_MM):
            raise ControllerError(f"{what} would go to X{x:g} Y{y:g}, off the {self.width:g} x {self.height:g} mm "
                                  f"bed of {self.name}")


class Machine:
    """One controller, open for the operator. Use as a context manager."""

    def __init__(self, url: str, baud: int = 115200, bed: Bed | None = None, port: serial.SerialBase | None = None,
                 on_status: Callable[[Status], None] | None = None, interrupted: Callable[[], bool] | None = None):
        """Open ``url``, or use ``port`` already open (then left open on :meth:`close`).
        ``on_status`` sees every status report; ``interrupted`` (an operator's STOP) ends
        any wait at once with :class:`ControllerError`."""
        self.url, self.bed = url, bed
        self.interrupted = interrupted
        self._own = port is None
        self.port = open_port(url, baud=baud) if port is None else port
        try:
            self.grbl = GrblStreamer(self.port)
            self.grbl.link.on_status, self.grbl.link.interrupted = on_status, interrupted
            self.info = self.grbl.connect(require_laser_mode=False, operator=True)
        except BaseException:
            self.close()
            raise
        self.link = self.grbl.link

    def close(self) -> None:
        if self._own:
            self.port.close()

    def __enter__(self) -> Machine:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def status(self) -> tuple[Status, str]:
        """The current report, parsed and as it came (for :func:`describe_report`)."""
        self.link.write(b"?")
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            ln = self.link.readline(0.05)
            if ln is not None and self.link.take_async(ln) and ln.startswith("<"):
                return self.link.status, ln
        st = self.link.query_status()
        return st, ""

    def _ready_for_motion(self, what: str) -> Status:
        st, _ = self.status()
        if st.state.startswith("Alarm"):
            raise ControllerError(f"{what}: the controller is in Alarm; home it (sfs-cam machine home) or, if the "
                                  "position is known to be good, unlock it (sfs-cam machine unlock)")
        if st.state not in ("Idle", "Jog"):
            raise ControllerError(f"{what}: the controller is {st.state} ({STATES.get(st.state, '')}): wait for it "
                                  "to come to rest")
        return st

    def home(self, wait: float = 120.0) -> Status:
        """``$H``; returns once the cycle is done."""
        st, _ = self.status()
        if st.state not in ("Idle", "Alarm"):
            raise ControllerError(f"home: the controller is {st.state}: home only from Idle or Alarm")
        self.link.command("$H", wait=wait)
        return self.status()[0]

    def unlock(self) -> str:
        """``$X``, only in Alarm; what it cleared and what to check."""
        st, _ = self.status()
        if not st.state.startswith("Alarm"):
            raise ControllerError(f"unlock: the controller is {st.state}, not in Alarm: there is nothing to unlock")
        code = self.link.alarms[-1] if self.link.alarms else None
        self.link.command("$X")
        if code is None:
            why = "an alarm raised before this connection (homing required at power-on, or a reset while moving)"
        else:
            why = alarm_text(code)
        text = f"unlocked ($X): cleared {why}"
        if code is None or code in ALARMS_LOSING_POSITION:
            text += "; the position may be wrong: home ($H) before cutting"
        return text

    def jog(self, dx: float, dy: float, feed: float) -> Status:
        """A relative jog (``$J=G91 G21``), checked against the bed; returns at once (the
        jog runs; :meth:`jog_cancel` stops it)."""
        if feed <= 0:
            raise ControllerError(f"jog: feed {feed:g} mm/min must be positive")
        st = self._ready_for_motion("jog")
        x, y = st.pos[0] + dx, st.pos[1] + dy
        if self.bed is not None:
            self.bed.check(x, y, "the jog")
        self.link.command(f"$J=G91G21X{dx:.3f}Y{dy:.3f}F{feed:g}")
        return self.status()[0]

    def jog_cancel(self) -> None:
        self.link.write(b"\x85")

    def wait_idle(self, wait: float = 60.0) -> Status:
        end = time.monotonic() + wait
        while True:
            if self.interrupted is not None and self.interrupted():
                raise ControllerError("interrupted by STOP")
            st = self.link.query_status()
            if st.state in ("Idle", "Alarm") or st.state.startswith(("Door", "Hold:0")) or time.monotonic() > end:
                return st
            time.sleep(0.05)

    def realtime(self, key: str) -> str:
        """The console's keys: ``?`` status, ``!`` hold, ``~`` resume, Ctrl-X reset (held
        and at rest first)."""
        if key == "?":
            return "\n".join(f"{k}: {v}" for k, v in describe_report(self.status()[1] or "<Unknown>"))
        if key == "!":
            self.link.write(b"!")
            return "feed hold sent"
        if key == "~":
            self.link.write(b"~")
            return "cycle start (resume) sent"
        if key == "\x18":
            rep: StopReport = self.grbl.stop()
            return rep.text()
        raise ValueError(f"not a console key: {key!r}")

    def parser_state(self, st: Status) -> ParserState:
        """The controller's parser state (see :func:`~drivers.grbl.parser_report.controller_state`)."""
        return controller_state(self.link, st, self.info.settings)

    def set_origin(self, x: float, y: float) -> ParserState:
        """Put the work origin of the coordinate system in force at machine (x, y) mm, and
        clear a G92 offset, so that jobs are cut from exactly there (``G10 L2``: the controller
        keeps it through resets and power cycles). Refused off the bed, in Alarm or while
        the machine runs; returns the parser state after it."""
        self.wait_idle()
        st = self._ready_for_motion("setting the origin")
        if self.bed is not None:
            self.bed.check(x, y, "the work origin")
        state = self.parser_state(st)
        self.link.command(f"G10L2P{state.wcs + 1}X{fmt(x)}Y{fmt(y)}")
        if any(state.offsets.g92):
            self.link.command("G92.1")
        return self.parser_state(self.status()[0])

    def console_line(self, text: str, confirmed: bool = False) -> list[str]:
        """One line as the operator typed it; the controller's answers. Read as GRBL reads
        it (:func:`~drivers.grbl.console_rules.console_verdict`): what it may not do is refused,
        what moves, fires, unlocks or changes settings or offsets needs ``confirmed``
        (else :class:`NeedsConfirmation` says why), and what moves waits for rest first."""
        s = strip(text)
        if not s:
            return []
        if any(c in s for c in "?!~\x18"):
            raise ControllerError("real-time characters go alone on a line: ?, !, ~ or Ctrl-X")
        if s.startswith("$") and not s.startswith("$J="):
            verdict = console_verdict(s, ParserState(), self.info.settings, self._bed())
        else:
            self.wait_idle()  # the port is this console's alone: what runs is its own last line
            verdict = console_verdict(s, self.parser_state(self.status()[0]), self.info.settings, self._bed())
            if verdict.moves:
                self._ready_for_motion(s)
        if verdict.refused:
            raise ControllerError(verdict.refused)
        if verdict.confirm and not confirmed:
            raise NeedsConfirmation(f"{s} " + "; ".join(verdict.confirm) + ": it needs confirmation")
        if s == "$H":
            self.home()
            return ["ok (homed)"]
        if s == "$X":
            return [self.unlock()]
        return self.link.command(s, wait=10.0) + ["ok"]

    def _bed(self) -> tuple[float, float] | None:
        return (self.bed.width, self.bed.height) if self.bed is not None else None
