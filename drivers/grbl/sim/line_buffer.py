"""GRBL's line buffer (``protocol.c``): characters out of the receive buffer into the line
being read, spaces, control characters and ``/`` dropped, comments skipped, upper case,
and an overflow flagged past the line's length (error:11 at its end)."""

from __future__ import annotations

from drivers.gcode_lines import strip

__all__ = ["LineBuffer"]


class LineBuffer:
    """The line being read. flags : "(" or ";" while in a comment, "!" after an overflow."""

    def __init__(self, length: int) -> None:
        self.length = length
        self.line = bytearray()
        self.flags = ""

    def clear(self) -> None:
        self.line.clear()
        self.flags = ""

    def take_char(self, c: str) -> None:
        """One character, as GRBL takes it."""
        if self.flags:
            if self.flags == "(" and c == ")":
                self.flags = ""
            return
        if c <= " " or c == "/":
            return
        if c in "(;":
            self.flags = c
        elif len(self.line) >= self.length:
            self.flags = "!"
        else:
            self.line += strip(c).encode("ascii", "replace")

    def take_plain(self, rx: bytearray) -> bool | None:
        """Plain characters (printable ASCII, no comment) out of ``rx`` at once, up to and
        with the end of the line, kept as :meth:`take_char` would keep them one by one: True
        when the line ended, False when all of ``rx`` was taken and it goes on, None
        (nothing taken) when the next character is not plain."""
        if self.flags:
            return None
        ends = [i for i in (rx.find(10), rx.find(13)) if i >= 0]
        end = min(ends) if ends else len(rx)
        text = rx[:end].decode("latin-1")
        if not (text.isascii() and text.isprintable()) or "(" in text or ";" in text:
            return None
        kept = text.replace(" ", "").replace("/", "").upper()
        del rx[:end + 1 if ends else end]
        room = self.length - len(self.line)
        if len(kept) > room:
            self.flags = "!"  # GRBL keeps the first line_length characters, then flags the overflow
            kept = kept[:room]
        self.line += kept.encode("ascii")
        return bool(ends)
