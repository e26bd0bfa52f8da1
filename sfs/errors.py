"""Exception hierarchy shared by every sfs-cam package.

Every error a user can cause derives from :class:`SfsCamError` *and* the matching
built-in, so library callers can catch either. The CLI turns any ``SfsCamError`` into
one line on stderr and a non-zero exit status.
"""

from __future__ import annotations

__all__ = [
    "SfsCamError",
    "InputError",
    "GeometryError",
    "TopologyError",
    "ReciprocalError",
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


class GeometryError(SfsCamError, ValueError):
    """A computation met geometry it cannot handle (degenerate, self-intersecting)."""


class TopologyError(SfsCamError, ValueError):
    """A complex or surface does not have the connectivity an operation needs."""


class ReciprocalError(SfsCamError, ArithmeticError):
    """The reciprocal form diagram could not be computed."""
