"""A stage name as a progress callback hears it, with what is known of its length.

Library code reports progress by calling ``progress(name)``; a :class:`Stage` is such a
name (a ``str``, so any callback taking strings takes it) that may also carry the seconds
the stage is expected to take (a time budget) or the fraction of it done. A terminal can
then draw a bar with the time left; a log just prints the name."""

from __future__ import annotations

__all__ = ["Stage"]


class Stage(str):
    """A stage's name; ``expected_s`` the seconds it should take (None: unknown), ``done``
    the fraction of it done, 0–1 (None: unknown). Heard again with the same name and a
    new ``done``, it is the same stage further on."""

    expected_s: float | None
    done: float | None

    def __new__(cls, name: str, expected_s: float | None = None, done: float | None = None) -> "Stage":
        self = super().__new__(cls, name)
        self.expected_s = expected_s
        self.done = None if done is None else min(1.0, max(0.0, float(done)))
        return self
