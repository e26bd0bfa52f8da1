"""A simulated GRBL 1.1h laser controller, faithful where a sender can tell.

Host bytes arrive at baud/10 per second (:mod:`.sim_wire`); real-time bytes (``? ! ~``,
``0x18``, ``0x84`` door, ``0x85`` jog cancel, overrides: anything above 0x7F) are taken
off on arrival, the rest fill a 128-byte receive buffer that drops (and counts) overflow.
As in ``protocol.c`` characters go one at a time into an 80-byte line (longer: error:11),
lines end at ``\n`` or ``\r``, and a line that needs the planner waits while the 15 blocks
are full, so ``ok`` means "queued". Lines are interpreted by :mod:`.sim_interpreter` and
:mod:`.sim_system`; blocks run with GRBL's trapezoid timing (:mod:`.sim_motion`), scaled by
``time_scale``. A hold decelerates (Hold:1) then rests (Hold:0); a reset while moving is
ALARM:3. Every stretch the beam cut is recorded; faults can be injected (:mod:`.sim_config`).
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque

from drivers.device import LaserSegment
from drivers.grbl.sim.config import SimConfig
from drivers.grbl.sim.interpreter import Modal, gcode_block
from drivers.grbl.sim.line_buffer import LineBuffer
from drivers.grbl.sim.motion import Block, Segment, block_time, decelerate, planned_block
from drivers.grbl.sim.system import apply_override, default_settings, status_report, system_command
from drivers.grbl.sim.wire import Wire
from sfs_base.tol import FLOOR, ZERO

__all__ = ["SimConfig", "GrblSim", "WELCOME"]

WELCOME = "Grbl 1.1h ['$' for help]"

#: s between the controller's ticks when nothing reaches it (its motion advances by the clock)
TICK = 0.0005


class GrblSim:
    """The simulated controller. Thread-safe ``write``/``read``; call ``close`` when done."""

    def __init__(self, cfg: SimConfig | None = None):
        self.cfg = cfg or SimConfig()
        c = self.cfg
        self._lock = threading.RLock()
        self.wire = Wire(c.baud, c.latency_ms, self._lock)
        self.rx = bytearray()
        self._line = LineBuffer(self.cfg.line_length)
        self._ready: str | None = None  # a complete line waiting for planner room
        self._queued: deque[Segment] = deque()  # segments of the current line still to plan
        self._reply: str | None = None  # sent once the current line's segments are all planned
        self.reset_after_reply = False
        self.dropped = self.lines_received = self.responses = self.blocks_done = 0
        self.settings = default_settings(c.max_s, c.laser_mode, c.max_feed, c.accel, c.status_mask,
                                         c.junction_deviation, c.homing)
        self.overrides = {"f": 100, "r": 100, "s": 100}
        self.state = "Alarm" if c.homing else "Idle"
        self.alarm = 0
        self.pos = (0.0, 0.0)
        self.modal = Modal()
        self.planner: deque[Block] = deque()
        self.laser: list[LaserSegment] = []
        self._junctions: dict = {}  # junction speeds worked out (sim.motion.block_time)
        self.machine_time = 0.0
        self.stalled = False
        self.homing_left = 0.0  # machine seconds of the homing cycle in progress
        self.check_pos: tuple[float, float] | None = None  # the parser's position in check mode
        self.resets: list[str] = []  # the state at every reset
        self.fault: Exception | None = None  # what killed the engine, if anything did
        self._hold_speed = 0.0  # mm/s left to shed while a hold decelerates
        self._prev_exit_speed = 0.0
        self.reports = 0
        self._stop = threading.Event()
        self._last = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="grbl-sim", daemon=True)
        self._thread.start()
        if c.welcome:
            self._welcome()

    # -- host side (bytes go through ``wire``) ---------------------------------------
    @property
    def check(self) -> bool:
        return self.state == "Check"

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        with self._lock:
            self._cut_short()

    @property
    def laser_on(self) -> bool:
        """Is the beam firing right now?"""
        with self._lock:
            if not self.planner or self.state != "Run" or self.stalled:
                return False
            b = self.planner[0]
            return b.power > 0 and not b.dwell

    # -- used by the interpreter -----------------------------------------------------
    def emit(self, text: str) -> None:
        self.wire.emit(text)

    def planned_end(self) -> tuple[float, float]:
        """Where the last planned (or queued) motion ends: the parser's position (in check
        mode, where the last block ended: GRBL moves its parser there, and nothing else)."""
        if self.check:
            return self.check_pos or self.pos
        if self._queued:
            return self._queued[-1].end
        return self.planner[-1].end if self.planner else self.pos

    def queue(self, segs: list[Segment]) -> None:
        self._queued.extend(segs)

    def home(self) -> None:
        self.state, self.alarm = "Idle", 0
        self.pos = (0.0, 0.0)

    def restore_defaults(self, what: str) -> None:
        """``$RST=``: GRBL's compiled-in defaults (laser mode off among them)."""
        c = self.cfg
        if what in ("$", "*"):
            self.settings = default_settings(c.max_s, False, 500.0, 10.0, 1, 0.01, False)
        if what in ("#", "*"):
            self.modal = Modal()

    def reset(self, soft: bool = False) -> None:
        """Soft reset (0x18, or leaving check mode): the planner and buffers are dropped."""
        self.pos = self.position()
        homing = self.state == "Home"
        moving = bool(self.planner) and self.state in ("Run", "Hold:1", "Jog", "Home")
        moving = moving or (self.state.startswith("Door") and self._hold_speed > 0)
        self.resets.append(self.state)
        self._cut_short()
        self.planner.clear()
        self._queued.clear()
        self.rx.clear()
        self._line.clear()
        self._ready, self._reply = None, None
        self._hold_speed, self._prev_exit_speed, self.stalled, self.check_pos = 0.0, 0.0, False, None
        saved = self.modal
        self.modal = Modal(offsets=saved.offsets, g28=saved.g28, g30=saved.g30)  # EEPROM-held offsets survive
        if homing or moving:  # ALARM:6, reset during a homing cycle; ALARM:3, while moving
            self.state, self.alarm = "Alarm", 6 if homing else 3
            self.emit(f"ALARM:{self.alarm}")
        elif self.state == "Alarm" or (self.settings.get(22) and self.state != "Check" and not soft):
            self.state = "Alarm"
        else:
            self.state = "Idle"
        self._welcome()

    def _welcome(self) -> None:
        self.emit("\r\n" + WELCOME)
        if self.state == "Alarm":
            self.emit("[MSG:'$H'|'$X' to unlock]")

    # -- device side -----------------------------------------------------------------
    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                # a tick at most every TICK s (motion runs on), at once when a byte reaches it
                due = self.wire.next_arrival()
                self.wire.woken.wait(TICK if due is None else min(TICK, max(0.0, due - time.monotonic())))
                self.wire.woken.clear()
                with self._lock:
                    now = time.monotonic()
                    dt, self._last = now - self._last, now
                    self._deliver(now)
                    self._parse()
                    self._execute(dt)
        except Exception as exc:  # noqa: BLE001 - a fault of the device: it goes dead, and says why
            self.fault = exc
            self.wire.unplug()

    def _deliver(self, now: float) -> None:
        data = self.wire.arrived(now)
        if len(data) <= self.cfg.rx_size - len(self.rx) and data.isascii() and not any(c in data for c in b"?!~\x18"):
            self.rx += data  # no real-time byte in it: all of it into the receive buffer at once
            return
        for b in data:
            if b in (0x3F, 0x21, 0x7E, 0x18) or b > 0x7F:
                self._realtime(b)
            elif len(self.rx) < self.cfg.rx_size:
                self.rx.append(b)
            else:
                self.dropped += 1

    def _realtime(self, b: int) -> None:
        if b == ord("?"):
            self.emit(status_report(self))
        elif b == ord("!"):
            if self.cfg.lost_holds > 0:
                self.cfg.lost_holds -= 1
            else:
                self._hold()
        elif b == ord("~"):
            if self.state == "Hold:0" or self.state == "Door:0":
                self.state = "Run" if self.planner else "Idle"
        elif b == 0x18:
            self.reset()
        elif b == 0x84:
            if self.state not in ("Alarm", "Check", "Sleep") and not self.state.startswith("Door"):
                self._hold(door=True)
        elif b == 0x85:
            if self.state == "Jog":
                self._cut_short()
                self.planner.clear()
                self._queued.clear()
                self.state = "Idle"
        else:
            apply_override(self.overrides, b)

    def _hold(self, door: bool = False) -> None:
        if self.state in ("Run", "Jog") and self.planner and not self.stalled:
            b = self.planner[0]
            self._cut_short()  # the beam goes off at the hold (laser mode)
            self._hold_speed = min((self.cfg.rapid if b.rapid else b.feed) / 60.0, self._speed_now())
            self.state = "Door:2" if door else "Hold:1"
        elif self.state in ("Run", "Idle", "Jog") or (door and self.state.startswith("Hold")):
            self.state = "Door:1" if door else "Hold:0"

    def _speed_now(self) -> float:
        b = self.planner[0] if self.planner else None
        if b is None or b.duration <= 0 or b.dwell:
            return 0.0
        return math.dist(b.start, b.end) / b.duration * 1.0

    def position(self) -> tuple[float, float]:
        """Where the head is now (mm, machine coordinates)."""
        if not self.planner:
            return self.pos
        b = self.planner[0]
        f = 0.0 if b.duration <= 0 else min(1.0, b.elapsed / b.duration)
        return (b.start[0] + f * (b.end[0] - b.start[0]), b.start[1] + f * (b.end[1] - b.start[1]))

    def _parse(self) -> None:
        """Characters out of the receive buffer into the line, as GRBL's main loop does."""
        while self.state != "Home":  # GRBL reads no line while it homes
            if self._queued or self._ready is not None:
                if not self._plan():
                    return
                continue
            if not self.rx:
                return
            ended = self._line.take_plain(self.rx)
            if ended is False:
                return  # the buffer is taken; the line goes on when more arrives
            if ended is None:
                c = self.rx.pop(0)
                if c not in (10, 13):
                    self._line.take_char(chr(c))
                    continue
            self.lines_received += 1
            n = self.lines_received
            if self.cfg.disconnect_after and n >= self.cfg.disconnect_after:
                self.wire.unplug()
                self._cut_short()
                self.planner.clear()
                return
            line, overflow = bytes(self._line.line).decode("ascii", "replace"), self._line.flags == "!"
            self._line.clear()
            if self.cfg.corrupt_line and n == self.cfg.corrupt_line and line:
                line = "#" + line[1:]
            if overflow:
                self._respond("error:11")
            elif self.cfg.error_line and n == self.cfg.error_line:
                self._respond(f"error:{self.cfg.error_code}")
            elif not line:
                self._respond("ok")
            else:
                self._ready = line

    def _plan(self) -> bool:
        """Execute the waiting line and move its segments into the planner; False while full."""
        if self._ready is not None:
            line = self._ready
            segs: list[Segment]
            if line.startswith("$"):
                reply, segs = system_command(self, line), []
            elif self.state in ("Alarm", "Sleep"):
                reply, segs = "error:9", []
            else:  # also during a hold: GRBL parses ahead, the blocks wait in the planner
                reply, segs = gcode_block(self, line)
            self._ready = None
            self._reply = reply
            if reply == "ok" and self.check:
                self.check_pos = segs[-1].end if segs else self.check_pos
            elif reply == "ok":
                self._queued.extend(segs)
        while self._queued:
            if len(self.planner) >= self.cfg.planner:
                return False
            s = self._queued.popleft()
            start = self.planner[-1].end if self.planner else self.pos
            if s.end != start or s.dwell:
                self.planner.append(planned_block(start, s, self.lines_received, self.cfg.rapid, self._axes(110), self._axes(120)))
                if self.state == "Idle":
                    self.state = "Jog" if s.jog else "Run"
        if self._reply is not None:
            self._respond(self._reply)
            self._reply = None
        if self.reset_after_reply:  # $C off and $RST=: GRBL answers, then resets
            self.reset_after_reply = False
            self.reset(soft=True)
        return True

    def _respond(self, msg: str) -> None:
        self.responses += 1
        self.emit(msg)

    def _execute(self, dt: float) -> None:
        budget = dt / max(self.cfg.time_scale, ZERO)
        if self.state == "Home":  # a hold does not stop homing; only a reset does
            self.homing_left -= budget
            if self.homing_left <= 0:
                self.home()
                self._respond("ok")
            return
        if self.state in ("Hold:1", "Door:2") and self.planner:
            budget = self._decelerate(budget)
        if not self.planner or self.state not in ("Run", "Jog") or self.stalled:
            if not self.planner and self.state in ("Run", "Jog"):
                self.state = "Idle"
            return
        self.machine_time += budget
        while budget > 0 and self.planner:
            b = self.planner[0]
            if b.duration == 0.0:
                b.duration = max(b.dwell or self._block_time(b), ZERO)
            take = min(budget, b.duration - b.elapsed)
            b.elapsed += take
            budget -= take
            if b.elapsed < b.duration - FLOOR:
                break
            self.planner.popleft()
            self.pos = b.end
            self.blocks_done += 1
            if b.power > 0 and not b.dwell:
                self.laser.append(LaserSegment(b.start, b.end, b.power, self.machine_time))
            if b.rapid or b.dwell:
                self._prev_exit_speed = 0.0
            if self._inject():
                return
        if not self.planner:
            self.state = "Idle"
            self._prev_exit_speed = 0.0

    def _inject(self) -> bool:
        c = self.cfg
        if c.alarm_after and self.blocks_done >= c.alarm_after:
            c.alarm_after = 0
            self._cut_short()
            self.planner.clear()
            self._queued.clear()
            self.state, self.alarm = "Alarm", c.alarm_code
            self.emit(f"ALARM:{c.alarm_code}")
            return True
        if c.door_after and self.blocks_done >= c.door_after:
            c.door_after = 0
            self._hold(door=True)
            return True
        if c.stall_after and self.blocks_done >= c.stall_after:
            c.stall_after = 0
            self._cut_short()
            self.stalled = True  # reports Run, moves no more (a jammed axis, a lost step driver)
            return True
        return False

    def _decelerate(self, budget: float) -> float:
        """A hold sheds speed along the planned path (dark: the beam went off at the hold);
        then it rests (Hold:0, or Door:1). Returns the budget left."""
        self._hold_speed, used, end = decelerate(self.planner, self._hold_speed, float(self.settings[120]), budget)
        self.machine_time += used
        if end is not None:
            self.pos = end
        if self._hold_speed <= 0.0:
            self._prev_exit_speed = 0.0
            self.state = "Door:1" if self.state == "Door:2" else "Hold:0"
        return budget - used

    def _axes(self, first: int) -> tuple[float, float]:  # X and Y of $110.. or $120.. settings
        return float(self.settings[first]), float(self.settings[first + 1])

    def _block_time(self, b: Block) -> float:
        t, self._prev_exit_speed = block_time(list(self.planner), b, self._prev_exit_speed, self._axes(120),
                                              float(self.settings[11]), self.overrides["r" if b.rapid else "f"] / 100,
                                              self._junctions)
        return t

    def _cut_short(self) -> None:
        """The beam stops now: a block cut short leaves the part already cut on record, and
        goes on (dark) from where it is."""
        if not self.planner:
            return
        b = self.planner[0]
        x, y = self.position()
        if b.power > 0 and not b.dwell and b.elapsed > 0 and self.state == "Run" and not self.stalled:
            self.laser.append(LaserSegment(b.start, (x, y), b.power, self.machine_time))
        if b.elapsed > 0 and not b.dwell:
            self.planner[0] = Block((x, y), b.end, b.feed, b.rapid, b.power, b.line, b.jog, b.dwell, b.accel)
