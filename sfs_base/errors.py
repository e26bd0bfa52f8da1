"""Exception hierarchy shared by every sfs-cam package.

Every error a user can cause derives from :class:`SfsCamError` *and* the matching
built-in, so library callers can catch either. The CLI turns any ``SfsCamError`` into
one line on stderr and a non-zero exit status.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "SfsCamError",
    "InputError",
    "NeedsScale",
    "GeometryError",
    "NeedsCut",
    "TopologyError",
    "ReciprocalError",
    "ProfileError",
    "ConnectionFailed",
    "ControllerError",
    "StreamError",
    "QueueError",
]


class SfsCamError(Exception):
    """Base class of all errors raised on purpose by sfs-cam."""


class InputError(SfsCamError, ValueError):
    """A file or an argument is malformed or describes invalid geometry.

    The message names the file (when there is one), the object (cell, face, vertex)
    and the reason.
    """

    def __init__(self, reason: str, *, source: str | None = None, obj: str | None = None):
        self.reason = reason
        self.source = source
        self.obj = obj
        parts = [p for p in (source, obj) if p]
        super().__init__(": ".join(parts + [reason]))


class NeedsScale(InputError):
    """A surface too small or too large for the hardware and the sheet; ``scale`` is the
    (lowest, highest) factor that would build it, or None when no scale does."""

    def __init__(self, reason: str, scale: tuple[float, float] | None, *, source: str | None = None):
        super().__init__(reason, source=source)
        self.scale = scale


class GeometryError(SfsCamError, ValueError):
    """A computation met geometry it cannot handle (degenerate, self-intersecting)."""


class TopologyError(SfsCamError, ValueError):
    """A complex or surface does not have the connectivity an operation needs."""


class NeedsCut(GeometryError):
    """A pattern's layout failed around ``vertices``; cutting toward them may fix it."""

    def __init__(self, message: str, vertices: list[int]):
        super().__init__(message)
        self.vertices = vertices


class ReciprocalError(SfsCamError, ArithmeticError):
    """The reciprocal form diagram could not be computed (the weight LP failed)."""


class ProfileError(SfsCamError, ValueError):
    """A profile file is missing, malformed, or has a key out of range."""


class ConnectionFailed(SfsCamError, ConnectionError):
    """A port could not be opened, the link was lost, or nothing on it answers like GRBL
    (a :class:`ConnectionError`, so a caller that catches that catches this too)."""


class ControllerError(SfsCamError, RuntimeError):
    """The controller refused a command, is in a state that forbids the job, or does not
    match the machine profile."""


class StreamError(SfsCamError, RuntimeError):
    """Streaming stopped: the message says why; ``progress`` says how far it got;
    ``kind`` is one of error, alarm, door, disconnect, timeout, stalled, aborted."""

    def __init__(self, message: str, progress: Any, kind: str):
        super().__init__(message)
        self.progress = progress
        self.kind = kind


class QueueError(SfsCamError, RuntimeError):
    """A queue operation is not allowed (unknown job, wrong state, port busy)."""
