"""Options of the unfold step, and the tuck width an M3 pair needs (no heavy imports:
the CLI reads these to build its help)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["M3_CLEARANCE", "UnfoldOptions", "default_tuck_width"]

M3_CLEARANCE = 3.4  # mm, ISO 273 medium


def default_tuck_width(thickness: float, hole: float = M3_CLEARANCE) -> float:
    """Smallest tuck that holds an M3 pair: each half holds a hole with a margin of
    max(2 thicknesses, 1 mm) to the crease and to the leg."""
    margin = max(2.0 * thickness, 1.0)
    return 4.0 * (hole / 2 + margin)


@dataclass(frozen=True)
class UnfoldOptions:
    """Options of the unfold step (see ``sfs-cam unfold --help``); lengths in mm."""

    patterns: int = 4
    parts: int = 7
    max_size: tuple[float, float] = (760.0, 700.0)
    thickness: float = 0.5
    tuck_width: float | None = None  # default: default_tuck_width(thickness)
    hole: float = M3_CLEARANCE
    max_cut_rounds: int = 200

    @property
    def min_width(self) -> float:
        return self.tuck_width if self.tuck_width is not None else default_tuck_width(self.thickness, self.hole)

    @property
    def margin(self) -> float:
        return max(2.0 * self.thickness, 1.0)
