"""A simulated GRBL 1.1 laser controller, faithful where a streamer can tell.

Bytes from the host arrive at baud/10 per second; real-time bytes (``?``, ``!``, ``~``,
``0x18`` and anything above 0x7F) are taken off on arrival; the rest go into a 128-byte
receive buffer that silently drops (and counts) what does not fit. Lines are parsed with
GRBL's stripping, 79-character limit and error codes, into a 15-block planner that stops
parsing when full; ``ok`` means "queued". Blocks run with trapezoidal timing from feed and
acceleration (junction speeds from the junction deviation; a block with nothing queued
after it must stop), scaled by ``time_scale``. States, alarms, ``$C $X $H $$ $I $10``, the
welcome on open and reset, and a record of every laser-on segment are kept; faults can be
injected. The engine runs on its own thread; the ``sim://`` URL handler
(:mod:`drivers.urlhandler.protocol_sim`) and :class:`drivers.pty_sim.PtySim` are its two faces.
"""

from __future__ import annotations

import math
import re
import threading
import time
from collections import deque
from dataclasses import dataclass

__all__ = ["SimConfig", "LaserSegment", "GrblSim", "WELCOME"]

WELCOME = "Grbl 1.1h ['$' for help]"
REALTIME = {ord("?"), ord("!"), ord("~"), 0x18}
_WORD = re.compile(r"([A-Z])(-?(?:\d+\.?\d*|\.\d+))")


@dataclass
class SimConfig:
    baud: int = 115200
    rx_size: int = 128
    planner: int = 15
    line_length: int = 79
    time_scale: float = 1.0  # motion durations are multiplied by this
    accel: float = 500.0  # mm/s²
    max_feed: float = 6000.0
    rapid: float = 6000.0
    junction_deviation: float = 0.01
    max_s: int = 1000
    laser_mode: bool = True
    status_mask: int = 1  # $10
    grblhal: bool = False
    # fault injection (1-based counts)
    error_line: int = 0
    error_code: int = 20
    alarm_after: int = 0  # blocks executed
    alarm_code: int = 1
    door_after: int = 0
    disconnect_after: int = 0  # lines received
    latency_ms: float = 0.0
    corrupt_line: int = 0
    welcome: bool = True


@dataclass(frozen=True)
class LaserSegment:
    start: tuple[float, float]
    end: tuple[float, float]
    power: float
    t: float  # machine time at the end


@dataclass
class _Block:
    start: tuple[float, float]
    end: tuple[float, float]
    feed: float  # mm/min
    rapid: bool
    power: float
    line: int
    duration: float = 0.0
    elapsed: float = 0.0


@dataclass
class _Modal:
    motion: int = 0
    absolute: bool = True
    feed: float = 0.0
    s: float = 0.0
    laser: int = 5  # 3, 4 or 5
    coolant: int = 9


class GrblSim:
    """The simulated controller. Thread-safe ``write``/``read``; call ``close`` when done."""

    def __init__(self, cfg: SimConfig | None = None):
        self.cfg = cfg or SimConfig()
        self._lock = threading.RLock()
        self._wire: deque[tuple[float, int]] = deque()  # (arrival wall time, byte)
        self._wire_free_at = 0.0
        self.rx = bytearray()
        self._out = bytearray()
        self._late: deque[tuple[float, bytes]] = deque()
        self._out_cond = threading.Condition(self._lock)
        self.dropped = 0
        self.lines_received = 0
        self.responses = 0
        self.blocks_done = 0
        self.state = "Idle"
        self.alarm = 0
        self.check = False
        self.hold = False
        self.pos = (0.0, 0.0)
        self.modal = _Modal()
        self.planner: deque[_Block] = deque()
        self.laser: list[LaserSegment] = []
        self.machine_time = 0.0
        self.connected = True
        self.settings = {0: 10, 1: 25, 10: self.cfg.status_mask, 11: self.cfg.junction_deviation, 30: self.cfg.max_s,
                         31: 0, 32: int(self.cfg.laser_mode), 110: self.cfg.max_feed, 111: self.cfg.max_feed,
                         120: self.cfg.accel, 121: self.cfg.accel}
        self._prev_exit_speed = 0.0
        self._stop = threading.Event()
        self._last = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="grbl-sim", daemon=True)
        self._thread.start()
        if self.cfg.welcome:
            self._emit("\r\n" + WELCOME)

    # -- host side -------------------------------------------------------------------
    def write(self, data: bytes) -> None:
        with self._lock:
            if not self.connected:
                raise ConnectionError("simulated controller disconnected")
            now = time.monotonic()
            per_byte = 10.0 / self.cfg.baud
            t = max(now, self._wire_free_at)
            for b in data:
                t += per_byte
                self._wire.append((t, b))
            self._wire_free_at = t

    def read(self, size: int = 1, timeout: float | None = 0.0) -> bytes:
        with self._out_cond:
            end = None if timeout is None else time.monotonic() + timeout
            self._release()
            while not self._out and self.connected:
                remaining = None if end is None else end - time.monotonic()
                if remaining is not None and remaining <= 0:
                    break
                wait = 0.05 if remaining is None else remaining
                if self._late:
                    wait = min(wait, max(0.0, self._late[0][0] - time.monotonic()))
                self._out_cond.wait(wait)
                self._release()
            if not self._out and not self.connected:
                raise ConnectionError("simulated controller disconnected")
            data = bytes(self._out[:size])
            del self._out[:size]
            return data

    def in_waiting(self) -> int:
        with self._lock:
            if not self.connected:
                raise ConnectionError("simulated controller disconnected")
            self._release()
            return len(self._out)

    def discard_output(self) -> None:
        """Drop what the controller sent and the host has not read (pyserial's reset_input_buffer)."""
        with self._lock:
            self._out.clear()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        with self._lock:
            self._laser_off_now()

    @property
    def laser_on(self) -> bool:
        """Is the beam firing right now?"""
        with self._lock:
            if not self.planner or self.hold or self.state not in ("Run",):
                return False
            b = self.planner[0]
            return b.power > 0 and not b.rapid

    # -- device side -----------------------------------------------------------------
    def _emit(self, text: str) -> None:
        data = (text + "\r\n").encode("ascii")
        with self._out_cond:
            if self.cfg.latency_ms:  # the link delivers it later; the controller goes on meanwhile
                self._late.append((time.monotonic() + self.cfg.latency_ms / 1000.0, data))
            else:
                self._out += data
            self._out_cond.notify_all()

    def _release(self) -> None:
        now = time.monotonic()
        while self._late and self._late[0][0] <= now:
            self._out += self._late.popleft()[1]

    def _run(self) -> None:
        while not self._stop.is_set():
            time.sleep(0.0005)
            with self._lock:
                now = time.monotonic()
                dt = now - self._last
                self._last = now
                self._deliver(now)
                self._parse()
                self._execute(dt)

    def _deliver(self, now: float) -> None:
        while self._wire and self._wire[0][0] <= now:
            _, b = self._wire.popleft()
            if b in REALTIME or b > 0x7F:
                self._realtime(b)
            elif len(self.rx) < self.cfg.rx_size:
                self.rx.append(b)
            else:
                self.dropped += 1

    def _realtime(self, b: int) -> None:
        if b == ord("?"):
            self._emit(self._status())
        elif b == ord("!"):
            if self.state in ("Run", "Idle") and self.planner:
                self.hold = True
                self.state = "Hold:0"
        elif b == ord("~"):
            if self.state.startswith("Hold"):
                self.hold = False
                self.state = "Run" if self.planner else "Idle"
        elif b == 0x18:
            self._reset()
        # other bytes above 0x7F are overrides and the like: taken off, not buffered

    def _reset(self) -> None:
        moving = bool(self.planner) and self.state in ("Run", "Hold:0", "Hold:1")
        self._laser_off_now(partial=True)
        self.planner.clear()
        self.rx.clear()
        self.modal = _Modal()
        self.hold = False
        self.check = False
        if moving or self.alarm:
            self.state = "Alarm"
            if moving:
                self.alarm = 3
                self._emit("ALARM:3")
        else:
            self.state = "Idle"
        self._emit("\r\n" + WELCOME)
        if self.state == "Alarm":
            self._emit("[MSG:'$H'|'$X' to unlock]")

    def _status(self) -> str:
        x, y = self._current_position()
        feed = 0.0
        spd = 0.0
        if self.planner and self.state == "Run":
            b = self.planner[0]
            feed = self.cfg.rapid if b.rapid else b.feed
            spd = b.power
        parts = [self.state, f"MPos:{x:.3f},{y:.3f},0.000", f"FS:{feed:.0f},{spd:.0f}"]
        if int(self.settings[10]) & 2:
            parts.append(f"Bf:{self.cfg.planner - len(self.planner)},{self.cfg.rx_size - len(self.rx)}")
        return "<" + "|".join(parts) + ">"

    def _current_position(self) -> tuple[float, float]:
        if not self.planner:
            return self.pos
        b = self.planner[0]
        f = 0.0 if b.duration <= 0 else min(1.0, b.elapsed / b.duration)
        return (b.start[0] + f * (b.end[0] - b.start[0]), b.start[1] + f * (b.end[1] - b.start[1]))

    def _parse(self) -> None:
        while len(self.planner) < self.cfg.planner:
            # take one line out of the receive buffer
            nl = -1
            for i, c in enumerate(self.rx):
                if c in (10, 13):
                    nl = i
                    break
            if nl < 0:
                return
            raw = bytes(self.rx[:nl])
            del self.rx[:nl + 1]
            self.lines_received += 1
            n = self.lines_received
            if self.cfg.disconnect_after and n >= self.cfg.disconnect_after:
                self.connected = False
                self._laser_off_now(partial=True)
                self.planner.clear()
                with self._out_cond:
                    self._out_cond.notify_all()
                return
            text = raw.decode("ascii", "replace")
            if self.cfg.corrupt_line and n == self.cfg.corrupt_line and text:
                text = "#" + text[1:]
            if self.cfg.error_line and n == self.cfg.error_line:
                self._respond(f"error:{self.cfg.error_code}")
                continue
            self._respond(self._line(text, n))

    def _respond(self, msg: str) -> None:
        self.responses += 1
        self._emit(msg)

    def _line(self, text: str, n: int) -> str:
        # GRBL strips spaces and comments, upper-cases, and limits the line length
        s = re.sub(r"\(.*?\)", "", text.split(";", 1)[0]).replace(" ", "").replace("\t", "").upper()
        if len(s) > self.cfg.line_length:
            return "error:11"
        if not s:
            return "ok"
        if s.startswith("$"):
            return self._system(s)
        if self.state == "Alarm":
            return "error:9"
        words = _WORD.findall(s)
        if "".join(a + b for a, b in words) != s:
            return "error:1" if not s[0].isalpha() else "error:2"
        return self._gcode(words, n)

    def _system(self, s: str) -> str:
        if s == "$$":
            for k, v in sorted(self.settings.items()):
                self._emit(f"${k}={v:g}" if isinstance(v, float) else f"${k}={v}")
            return "ok"
        if s == "$I":
            if self.cfg.grblhal:
                self._emit("[VER:1.1f.20240101:]")
                self._emit(f"[OPT:VNMZL,{self.cfg.planner},{self.cfg.rx_size},3]")
            else:
                self._emit("[VER:1.1h.20190825:]")
                self._emit(f"[OPT:V,{self.cfg.planner},{self.cfg.rx_size}]")
            return "ok"
        if s == "$X":
            if self.state == "Alarm":
                self.state = "Idle"
                self.alarm = 0
                self._emit("[MSG:Caution: Unlocked]")
            return "ok"
        if s == "$H":
            self.state, self.alarm, self.pos = "Idle", 0, (0.0, 0.0)
            return "ok"
        if s == "$C":
            if self.state not in ("Idle", "Check"):
                return "error:8"
            self.check = not self.check
            self.state = "Check" if self.check else "Idle"
            self._emit("[MSG:Enabled]" if self.check else "[MSG:Disabled]")
            if not self.check:  # leaving check mode soft-resets
                self.modal = _Modal()
            return "ok"
        m = re.fullmatch(r"\$(\d+)=(-?\d+(?:\.\d*)?)", s)
        if m:
            if self.state not in ("Idle", "Check", "Alarm"):
                return "error:8"
            k, v = int(m.group(1)), float(m.group(2))
            self.settings[k] = int(v) if v.is_integer() else v
            return "ok"
        return "error:3"

    def _gcode(self, words: list[tuple[str, str]], n: int) -> str:
        md = self.modal
        target = list(self.pos if not self.planner else self.planner[-1].end)
        seen: set[str] = set()
        has_xy = False
        new_motion = None
        for letter, val in words:
            v = float(val)
            if letter in "XYZFS" and letter in seen:
                return "error:25"
            seen.add(letter)
            if letter == "G":
                if v in (0, 1):
                    new_motion = int(v)
                elif v == 90:
                    md.absolute = True
                elif v == 91:
                    md.absolute = False
                elif v in (17, 21, 94, 54):
                    pass
                else:
                    return "error:20"
            elif letter == "M":
                if v in (3, 4, 5):
                    md.laser = int(v)
                elif v in (8, 9):
                    md.coolant = int(v)
                elif v in (0, 1, 2, 30):
                    pass
                else:
                    return "error:20"
            elif letter == "F":
                if v <= 0:
                    return "error:4" if v < 0 else "error:22"
                md.feed = v
            elif letter == "S":
                if v < 0:
                    return "error:4"
                md.s = v
            elif letter in "XY":
                idx = 0 if letter == "X" else 1
                target[idx] = v if md.absolute else target[idx] + v
                has_xy = True
            elif letter == "Z":
                pass
            else:
                return "error:20"
        if new_motion is not None:
            md.motion = new_motion
        if has_xy:
            if md.motion == 1 and md.feed <= 0:
                return "error:22"
            if self.check:
                return "ok"
            start = tuple(self.pos if not self.planner else self.planner[-1].end)
            end = (target[0], target[1])
            if end != start:
                rapid = md.motion == 0
                power = 0.0 if (rapid or md.laser == 5) else min(md.s, self.cfg.max_s)
                self.planner.append(_Block(start, end, min(md.feed, self.cfg.max_feed) if not rapid else self.cfg.rapid,
                                           rapid, power, n))
                if self.state == "Idle":
                    self.state = "Run"
        return "ok"

    def _block_time(self, b: _Block) -> float:
        a = self.cfg.accel
        L = math.dist(b.start, b.end)
        v = b.feed / 60.0

        def junction(u: tuple[float, float] | None, w: tuple[float, float], vmax: float) -> float:
            if u is None:
                return 0.0
            cos_t = -(u[0] * w[0] + u[1] * w[1])
            sin_half = math.sqrt(max(0.0, 0.5 * (1 - cos_t)))
            if sin_half >= 1 - 1e-12:
                return vmax
            return min(vmax, math.sqrt(a * self.cfg.junction_deviation * sin_half / (1 - sin_half)))

        v_in = self._prev_exit_speed if not b.rapid else 0.0
        # look ahead over every queued block, as GRBL's planner does: the last one must stop
        chain = list(self.planner)
        limits = []  # junction speed limit at the end of chain[k]
        for k in range(len(chain) - 1):
            p_, q_ = chain[k], chain[k + 1]
            if p_.rapid or q_.rapid:
                limits.append(0.0)
                continue
            L1, L2 = math.dist(p_.start, p_.end), math.dist(q_.start, q_.end)
            if L1 <= 0 or L2 <= 0:
                limits.append(0.0)
                continue
            u = ((p_.end[0] - p_.start[0]) / L1, (p_.end[1] - p_.start[1]) / L1)
            w = ((q_.end[0] - q_.start[0]) / L2, (q_.end[1] - q_.start[1]) / L2)
            limits.append(junction(u, w, min(p_.feed, q_.feed) / 60.0))
        limits.append(0.0)
        exit_max = 0.0
        for k in range(len(chain) - 1, 0, -1):  # backward pass down to the current block's exit
            Lk = math.dist(chain[k].start, chain[k].end)
            exit_max = min(limits[k - 1], math.sqrt(exit_max ** 2 + 2 * a * Lk))
        v_out = exit_max if len(chain) > 1 else 0.0
        v_out = min(v_out, math.sqrt(v_in ** 2 + 2 * a * L))
        v_in = min(v_in, math.sqrt(v_out ** 2 + 2 * a * L))
        acc_d = (v * v - v_in * v_in) / (2 * a)
        dec_d = (v * v - v_out * v_out) / (2 * a)
        if acc_d + dec_d <= L:
            t = (v - v_in) / a + (v - v_out) / a + (L - acc_d - dec_d) / v
        else:
            vp = math.sqrt(max((2 * a * L + v_in ** 2 + v_out ** 2) / 2, 0.0))
            t = (vp - v_in) / a + (vp - v_out) / a
        self._prev_exit_speed = v_out
        return t

    def _execute(self, dt: float) -> None:
        if not self.planner or self.hold or self.state in ("Alarm",) or self.state.startswith("Door"):
            if self.hold and self.state == "Hold:0":
                self.state = "Hold:1"
            if not self.planner and self.state == "Run":
                self.state = "Idle"
            return
        self.state = "Run"
        budget = dt / max(self.cfg.time_scale, 1e-9)
        self.machine_time += budget
        while budget > 0 and self.planner:
            b = self.planner[0]
            if b.duration == 0.0:
                b.duration = max(self._block_time(b), 1e-9)
            take = min(budget, b.duration - b.elapsed)
            b.elapsed += take
            budget -= take
            if b.elapsed >= b.duration - 1e-12:
                self.planner.popleft()
                self.pos = b.end
                self.blocks_done += 1
                if b.power > 0 and not b.rapid:
                    self.laser.append(LaserSegment(b.start, b.end, b.power, self.machine_time))
                if b.rapid:
                    self._prev_exit_speed = 0.0
                if self.cfg.alarm_after and self.blocks_done >= self.cfg.alarm_after:
                    self.cfg.alarm_after = 0
                    self.planner.clear()
                    self.state, self.alarm = "Alarm", self.cfg.alarm_code
                    self._emit(f"ALARM:{self.cfg.alarm_code}")
                    return
                if self.cfg.door_after and self.blocks_done >= self.cfg.door_after:
                    self.cfg.door_after = 0
                    self.state = "Door:0"
                    self.hold = True
                    return
        if not self.planner:
            self.state = "Idle"
            self._prev_exit_speed = 0.0

    def _laser_off_now(self, partial: bool = False) -> None:
        """Stop the beam: a block cut short leaves the part of it already cut on record."""
        if partial and self.planner:
            b = self.planner[0]
            if b.power > 0 and not b.rapid and b.elapsed > 0:
                x, y = self._current_position()
                self.laser.append(LaserSegment(b.start, (x, y), b.power, self.machine_time))
                self.pos = (x, y)
