"""Reading Lihuiyu M2-Nano commands as the board does: bytes in, moves out.

The emulated board (:mod:`.usb_emulator`) runs what this decoder reads. The language's
state follows the behaviour documented by the meerk40t project's parser of the same
language: in the default mode distances gather and run at ``S`` or ``P`` (a travel at the
board's own speed); ``I…S1E`` enters the cutting mode, where every command first runs the
distance gathered so far at the speed code's speed, the beam on after ``D`` and off after
``U``; ``@NSE`` returns to the default mode, ``FNSE`` finishes (all is ignored until the
next ``I``), and two ``P`` after one ``I`` home the head. In the cutting mode ``N…SE`` is a
travel at the board's own speed (the distances gather after ``N`` and run at ``S``); the
``E`` returns to the cutting mode and reverses the direction of its major axis. Bytes the language does not
have are counted in ``unknown``.
"""

from __future__ import annotations

from dataclasses import dataclass

from drivers.lihuiyu.codes import M_MEASURED, speed_of_code

__all__ = ["BoardMove", "BoardDecoder"]


@dataclass(frozen=True)
class BoardMove:
    """One move the board makes: from, to (board steps), beam on or off, mm/s (None: the
    board's travel speed); ``home`` for a homing travel."""

    start: tuple[int, int]
    end: tuple[int, int]
    beam: bool
    speed: float | None
    home: bool = False


class BoardDecoder:
    """The board's command interpreter. ``feed(bytes)`` returns the moves they make."""

    def __init__(self, slope: float = M_MEASURED) -> None:
        """slope : the board's timer slope (the real one by default: moves at ≈ 92 % of the
        codes' nominal speed, as meerk40t measured it)."""
        self.slope = slope
        self.pos = (0, 0)
        self.cutting = False  # the compact (cutting) mode
        self.finished = False
        self.paused = False
        self.returning_finished = False
        self.returning_cutting = True
        self.left = self.top = False
        self.x_on = self.y_on = False
        self.horizontal_major = False  # set by S1E: the axis its last direction letter named
        self.beam = False
        self.small_jump = False
        self.dx = self.dy = 0
        self.speed: float | None = None  # mm/s of the last speed code
        self.digits = ""
        self.digits_for = "distance"  # or "speed", "mode"
        self.code = ""  # the speed code being read
        self.mode: int | None = None
        self.unknown = 0
        self.commands = 0
        self._out: list[BoardMove] = []

    def feed(self, data: bytes) -> list[BoardMove]:
        self._out = []
        for b in data:
            self._byte(b)
        return self._out

    def _run(self) -> None:
        if not (self.dx or self.dy):
            return
        x, y = self.pos
        end = (x - self.dx if self.left else x + self.dx, y - self.dy if self.top else y + self.dy)
        self._out.append(BoardMove(self.pos, end, self.beam and self.cutting, self.speed if self.cutting else None))
        self.pos = end
        self.dx = self.dy = 0

    def _add(self, n: int) -> None:
        if self.x_on:
            self.dx += n
        if self.y_on:
            self.dy += n

    def _end_code(self, c: str) -> bool:
        """The speed code ends at the first non-digit; a ``C`` right after it is its slow suffix."""
        self.digits_for = "distance"
        code, self.code = "CV" + self.digits, ""
        self.digits = ""
        slow = c == "C"
        try:
            self.speed = speed_of_code(code + ("C" if slow else ""), self.slope) / 60.0
        except ValueError:
            self.unknown += 1
        return slow

    def _byte(self, b: int) -> None:
        c = chr(b)
        if c == "I":
            self.finished = self.cutting = self.paused = False
            self.dx = self.dy = 0
        if self.finished:
            return
        self.commands += 1
        if c.isdigit():
            if self.digits_for == "speed":
                self.digits += c
            elif self.digits_for == "mode":
                self.mode = int(c)
                self.digits_for = "distance"
            else:
                self.digits += c
                if len(self.digits) == 3:
                    self._add(int(self.digits))
                    self.digits = ""
            return
        if self.digits_for == "speed":
            if self._end_code(c):
                return  # the C was the code's own
        self.digits = ""
        self.digits_for = "distance"
        if self.cutting:
            self._run()
        if c == "|":
            self._add(25)
            self.small_jump = True
        elif "a" <= c <= "y":
            self._add(b - 96)
            self.small_jump = False
        elif c == "z":
            self._add(26 if self.small_jump else 255)
            self.small_jump = False
        elif c in "BT":
            self.left, self.x_on, self.y_on = c == "T", True, False
        elif c in "RL":
            self.top, self.x_on, self.y_on = c == "L", False, True
        elif c == "M":
            self.x_on = self.y_on = True
        elif c in "UD":
            self.beam = c == "D"
        elif c == "F":
            self.returning_cutting, self.returning_finished = False, True
        elif c == "@":
            self.returning_cutting = self.returning_finished = False
        elif c == "C":
            self.code = "C"
        elif c == "V":
            self.digits_for = "speed"
        elif c == "S":
            self.beam = False
            self._run()
            self.mode = None
            self.digits_for = "mode"
        elif c == "E":
            if self.mode is None:
                self.cutting = self.returning_cutting
                self.finished = self.returning_finished
                if self.horizontal_major:  # SE reverses the major axis (what meerk40t's jog undoes)
                    self.left, self.x_on, self.y_on = not self.left, True, False
                else:
                    self.top, self.x_on, self.y_on = not self.top, False, True
            elif self.mode == 1:
                self.cutting = True
                self.horizontal_major = self.x_on
            self.returning_finished, self.returning_cutting = False, True
            self.beam = False
        elif c == "P":
            self.beam = False
            if self.paused:  # the second P after an I: home
                self._out.append(BoardMove(self.pos, (0, 0), False, None, home=True))
                self.pos = (0, 0)
                self.dx = self.dy = 0
                self.finished, self.paused = True, False
            else:
                self._run()
                self.paused = True
        elif c == "N":
            self._run()
            self.beam = False
            self.cutting = False
        elif c != "I":
            self.unknown += 1
