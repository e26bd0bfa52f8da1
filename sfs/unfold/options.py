"""Options of the unfold step, and the tuck width an M3 pair needs (no heavy imports:
the CLI reads these to build its help)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

__all__ = ["M3_CLEARANCE", "M3_WASHER", "BOLT_SPACING", "UnfoldOptions", "default_tuck_width"]

M3_CLEARANCE = 3.4  # mm, ISO 273 medium
#: mm, the widest M3 hardware on a tuck: an ISO 7089 washer (a 4032 nut is 6.0 across its
#: corners, a pan head 5.6)
M3_WASHER = 7.0
#: mm, the longest stretch of seam one bolt holds: seams longer than this get two or more
BOLT_SPACING = 40.0


def default_tuck_width(thickness: float, hole: float = M3_CLEARANCE, washer: float = M3_WASHER,
                       hardware_margin: float = 1.0) -> float:
    """Smallest tuck whose halves each take a bolt with its washer: the washer's rim keeps a
    margin of max(2 thicknesses, ``hardware_margin``) from the crease and from the leg (18 mm
    for M3)."""
    margin = max(2.0 * thickness, hardware_margin)
    return 4.0 * (max(hole, washer) / 2 + margin)

#: the fewest faces a pattern and a part get when the counts are fitted to the surface
FACES_PER_PATTERN = 12
FACES_PER_PART = 2


def fitted_counts(faces: int, patterns: int, parts: int) -> tuple[int, int]:
    """(patterns, parts) at most as given, for a surface of ``faces`` faces: each pattern
    at least FACES_PER_PATTERN faces, each part at least FACES_PER_PART."""
    k = max(1, min(patterns, faces // FACES_PER_PATTERN))
    return k, max(1, min(parts, faces // k // FACES_PER_PART))


@dataclass(frozen=True)
class UnfoldOptions:
    """Options of the unfold step (see ``sfs-cam unfold --help``); lengths in mm."""

    patterns: int = 4
    parts: int = 7
    #: patterns and parts as many as given at most, fewer on a small surface: at least
    #: FACES_PER_PATTERN faces a pattern and FACES_PER_PART a part (the paper's 4 x 7 is 126 faces)
    fit_counts: bool = False
    max_size: tuple[float, float] = (760.0, 700.0)
    thickness: float = 0.5
    tuck_width: float | None = None  # default: default_tuck_width(thickness)
    hole: float = M3_CLEARANCE
    washer: float = M3_WASHER  # the widest hardware round a hole (washer, nut or head)
    hardware_margin: float = 1.0  # least steel between the hardware's rim and a crease or an edge
    bolt_spacing: float = BOLT_SPACING  # longest stretch of seam between bolts
    fastener: str = "M3"  # the hardware's name, for the reports
    #: write a kit with seams that nothing joins (longer than a tab's side: no flange, no tab
    #: fits); an error otherwise. Shorter seams are where parts meet at a point: reported only
    allow_unjoined: bool = False
    #: least ETM width per surface edge (in poly_topology's edge order), above the hardware's:
    #: the member forces' widths of --tuck-width force (sfs.unfold.member_forces)
    edge_widths: tuple[float, ...] | None = None
    max_cut_rounds: int = 200
    partition_tries: int = 4  # partitions seeded from other faces, tried when a region must be halved
    #: how the tucks turn: "compact" (narrow, even tucks) or "paper" (Tachi's tuck-angle
    #: condition first; wider tucks, more patterns — see sfs.unfold.tuck_turns)
    tuck_angles: str = "compact"
    #: degrees, the largest turn of a tuck (None: 60 for "compact", 120 for "paper", whose
    #: condition asks steep edges for large turns; width grows by 2 L sin(turn / 2))
    max_turn: float | None = None
    #: where the folded tucks and flanges go: "chosen" (the plane behind their faces that
    #: clears every other flap and face, sfs.unfold.tuck_planes) or "halfway" (the plane
    #: halfway between their two faces, where a folder would put them)
    flap_planes: str = "chosen"
    #: surface edges never tucked (slit into a bolted seam instead), and how many times
    #: ``unfold`` may slit the tucks whose folded planes still run into other steel
    slit_edges: tuple[int, ...] = ()
    reslit_rounds: int = 3

    @property
    def min_width(self) -> float:
        if self.tuck_width is not None:
            return self.tuck_width
        return default_tuck_width(self.thickness, self.hole, self.washer, self.hardware_margin)

    @property
    def widths(self) -> np.ndarray | None:
        import numpy as np  # here: the CLI's help reads this module

        return None if self.edge_widths is None else np.asarray(self.edge_widths, float)

    @property
    def max_turn_rad(self) -> float:
        return math.radians(self.max_turn if self.max_turn is not None else 120.0 if self.tuck_angles == "paper" else 60.0)

    @property
    def margin(self) -> float:
        return max(2.0 * self.thickness, self.hardware_margin)

    @property
    def bolt_clearance(self) -> float:
        """Least distance from a bolt's centre to a crease or an edge: the hardware's radius
        plus the margin."""
        return max(self.hole, self.washer) / 2 + self.margin
