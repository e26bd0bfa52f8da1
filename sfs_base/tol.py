"""Named tolerances: one number per meaning, so that two checks of the same thing agree
(a point the bed check lets through is not refused by the console's)."""

from __future__ import annotations

__all__ = ["EDGE_MM", "ZERO", "REL", "FLOOR", "TINY"]

#: mm a point or a size may pass an edge (of a bed, a sheet, a strip) and still count as
#: inside it: the noise of millimetres written with 3–4 decimals, far below a laser's step
EDGE_MM = 1e-6
#: below this a length (mm), an angle (rad), a time (s) or a difference of powers is zero:
#: float noise, not geometry
ZERO = 1e-9
#: the floor of a denominator where a ratio of two vanishing numbers must stay finite
FLOOR = 1e-12
#: below this fraction of a size it is measured against (a diagonal, the largest area, a
#: cosine's distance from 1) a quantity is zero: float noise relative to the model's scale
REL = 1e-9
#: the floor of a denominator that only has to stay positive (a ratio of any two finite
#: numbers stays finite); smaller than any length, area or volume a model can have
TINY = 1e-300
