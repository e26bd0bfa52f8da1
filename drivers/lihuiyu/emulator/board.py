"""An emulated Lihuiyu M2-Nano board: packets in, status out, the head and beam moving in time.

Every packet's CRC is checked (a bad one is dropped and answered ``CRC error``); good
ones fill a buffer of ``buffer_packets`` (status ``busy`` while it is over that) that the
head runs in order at the speed codes' speeds, ``time_scale`` fast-forwarding the clock.
The beam is taken to be gated by the step timer: standing still it does not burn, but a
buffer that runs dry with the beam on in the cutting mode is counted (``starved_lit``) —
on a real board that is where a spot would be burnt. Every stretch the beam cut is
recorded in the job's frame (mm, Y up from the bed's front edge), the record the GRBL
simulator keeps. The pause packet (``PN``, as meerk40t sends it) stops the head where it is
and the same packet again lets it go on. Faults are injected by :class:`BoardConfig`.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Callable

from drivers.device import LaserSegment
from drivers.lihuiyu.codes import BUSY, CRC_ERROR, FINISHED, OK, PAUSE, STEP_MM, crc8
from drivers.lihuiyu.emulator.decoder import BoardDecoder, BoardMove
from drivers.lihuiyu.encode import job_point

__all__ = ["BoardConfig", "Unplugged", "EmulatedBoard"]


@dataclass
class BoardConfig:
    """The emulated board's settings; the fault fields count packets from 1."""

    time_scale: float = 1.0  # machine seconds per wall second: 0.001 runs an hour in 3.6 s
    buffer_packets: int = 8
    rapid: float = 100.0  # mm/s, the board's own travel speed
    bed_height: float = 200.0  # mm, for the record's frame
    crc_error_at: int = 0  # this packet arrives with a flipped bit
    busy_at: int = 0  # after this packet the board reports busy ...
    busy_polls: int = 0  # ... for this many status requests
    unplug_at: int = 0  # after this packet the device is gone from the bus
    mute: bool = False  # the board never answers a status request


class Unplugged(ConnectionError):
    """The device is no longer on the bus."""


class EmulatedBoard:
    """One board. Thread-safe; the USB side calls :meth:`receive` and :meth:`status`."""

    def __init__(self, cfg: BoardConfig | None = None, clock: Callable[[], float] = time.monotonic):
        self.cfg = cfg or BoardConfig()
        self.clock = clock
        self.lock = threading.Lock()
        self.decoder = BoardDecoder()
        self.queue: deque[list[BoardMove]] = deque()
        self.laser: list[LaserSegment] = []
        self.packets = 0  # packets received, good or bad
        self.accepted = 0
        self.crc_errors = 0
        self.overruns = 0  # good packets sent while busy: dropped
        self.starved_lit = 0
        self.homed = 0
        self.homes: list[int] = []  # len(laser) at each homing: where each job's record starts
        self.gone = False
        self.machine_time = 0.0
        self._wall = clock()
        self._bad = False
        self.paused = False
        self._busy_left = 0
        self._done = 0.0  # fraction of the head move in progress already run
        self._pos = (0.0, 0.0)  # steps, where the head is

    # the USB side -------------------------------------------------------------------------
    def receive(self, frame: bytes) -> None:
        """One packet as the CH341 hands it on: ``00 <30 bytes> <crc>``."""
        with self.lock:
            self._check_plugged()
            self._advance()
            self.packets += 1
            payload = bytearray(frame[1:31])
            if self.packets == self.cfg.crc_error_at:
                payload[7] ^= 0x10  # noise on the wire
            if len(frame) != 32 or frame[0] != 0 or crc8(bytes(payload)) != frame[31]:
                self.crc_errors += 1
                self._bad = True
            elif bytes(payload) == PAUSE:  # a pause toggles; it is not a command of the job
                self._bad = False
                self.accepted += 1
                self.paused = not self.paused
            elif len(self.queue) > self.cfg.buffer_packets:
                self.overruns += 1
            else:
                self._bad = False
                self.accepted += 1
                self.queue.append(list(self.decoder.feed(bytes(payload))))
                if self.packets == self.cfg.busy_at:
                    self._busy_left = self.cfg.busy_polls
            if self.cfg.unplug_at and self.packets >= self.cfg.unplug_at:
                self.gone = True

    def status(self) -> int | None:
        """The status byte, or None when the board does not answer."""
        with self.lock:
            self._check_plugged()
            self._advance()
            if self.cfg.mute:
                return None
            if self._bad:
                return CRC_ERROR
            if self._busy_left > 0:
                self._busy_left -= 1
                return BUSY
            if len(self.queue) > self.cfg.buffer_packets:
                return BUSY
            if not self.queue and self.decoder.finished:
                return FINISHED
            return OK

    def _check_plugged(self) -> None:
        if self.gone:
            self._advance()  # the board runs on from its own supply
            raise Unplugged("no such device")

    # the machine -----------------------------------------------------------------------------
    def run_out(self) -> None:
        """Let the head run everything it holds (as it would with nobody watching)."""
        with self.lock:
            self._advance(math.inf)

    @property
    def idle(self) -> bool:
        with self.lock:
            self._advance()
            return not self.queue

    def _advance(self, budget: float | None = None) -> None:
        now = self.clock()
        if budget is None:
            budget = (now - self._wall) / self.cfg.time_scale
        self._wall = now
        if self.paused:  # the head stands where it stopped, the beam off
            return
        while self.queue and budget > 0:
            moves = self.queue[0]
            if not moves:
                self.queue.popleft()
                if not self.queue and self.decoder.cutting and self.decoder.beam:
                    self.starved_lit += 1
                continue
            m = moves[0]
            length = math.dist(m.start, m.end) * STEP_MM
            speed = m.speed if m.speed else self.cfg.rapid
            left = (1.0 - self._done) * length / speed
            if left > budget:
                f0 = self._done
                self._done += budget / (length / speed)
                self._record(m, f0, self._done, budget)
                budget = 0.0
                break
            self._record(m, self._done, 1.0, left)
            budget -= left
            self._done = 0.0
            if m.home:
                self.homed += 1
                self.homes.append(len(self.laser))
            moves.pop(0)

    def _record(self, m: BoardMove, f0: float, f1: float, dt: float) -> None:
        self.machine_time += dt
        a = (m.start[0] + f0 * (m.end[0] - m.start[0]), m.start[1] + f0 * (m.end[1] - m.start[1]))
        b = (m.start[0] + f1 * (m.end[0] - m.start[0]), m.start[1] + f1 * (m.end[1] - m.start[1]))
        self._pos = b
        if m.beam and f1 > f0:
            h = self.cfg.bed_height
            self.laser.append(LaserSegment(job_point(*a, h), job_point(*b, h), 1.0, self.machine_time))

    @property
    def position(self) -> tuple[float, float]:
        """Where the head is, in the job's frame (mm)."""
        with self.lock:
            self._advance()
            return job_point(*self._pos, self.cfg.bed_height)
