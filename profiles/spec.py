"""What a profile is: the material and machine profiles as frozen dataclasses, each field
with its allowed range or choices (:func:`spec`), and the sheet rotations a profile may name.

The loader (:mod:`profiles.load`) reads TOML into these; cam, the drivers and the CLI take
them as they are.
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass, field
from typing import Any

from sfs_base.errors import InputError

__all__ = ["spec", "Fastener", "Operation", "Perforation", "SheetStock", "MaterialProfile", "MachineProfile",
           "ROTATIONS", "rotation_angles"]

#: the named rotation sets a sheet may allow (None: any angle)
ROTATIONS: dict[str, list[float] | None] = {"fixed": [0.0], "90": [0.0, 90.0, 180.0, 270.0], "free": None}


def rotation_angles(text: str) -> list[float] | None:
    """The part rotations a name or list allows: "fixed", "90" (quarter turns), "free"
    (None: any angle), or angles in degrees like "0,180" (a flip, for grained sheet)."""
    if text in ROTATIONS:
        return ROTATIONS[text]
    try:
        angles = sorted({float(a) % 360.0 for a in text.split(",") if a.strip()})
    except ValueError:
        angles = []
    if not angles:
        raise InputError(f"rotations {text!r}: expected fixed, 90, free or a list of angles such as 0,180")
    return angles


def spec(lo: float | None = None, hi: float | None = None, *, choices: tuple[str, ...] | None = None,
         default: Any = MISSING, toml: str | None = None) -> Any:
    """A profile field with its allowed range or choices, its default (optional keys only)
    and, when it differs from the field name, its dotted key in the TOML file."""
    meta = {"range": (lo, hi), "choices": choices, "toml": toml}
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class Operation:
    """Laser settings of one operation."""

    power: float = spec(0.0, 100.0)  # % of the machine's max S
    speed: float = spec(1.0, 200000.0)  # mm/min
    passes: int = spec(1, 20)
    air: bool = spec()


@dataclass(frozen=True)
class Perforation:
    """Dash-line fold cuts: slots of (1 - density) · period, bridges of density · period."""

    period: float = spec(0.1, 50.0)  # mm
    density: float = spec(0.05, 0.95)  # fraction of the line left uncut
    dash_width: float = spec(0.0, 5.0)  # mm; under twice the kerf: one pass per slot, the kerf wide; wider: traced round
    clearance: float = spec(0.0, 20.0)  # mm kept free of slots next to cut contours

    @property
    def bridge(self) -> float:
        return self.density * self.period

    @property
    def slot(self) -> float:
        return (1.0 - self.density) * self.period


@dataclass(frozen=True)
class SheetStock:
    """Stock sheets (mm) and how parts go on them."""

    width: float = spec(10.0, 10000.0)
    height: float = spec(10.0, 10000.0)
    gap: float = spec(0.0, 100.0)
    margin: float = spec(0.0, 200.0)
    rotations: str = spec()  # "free" | "90" | "fixed" | angles like "0,180" (checked on load)
    part_in_part: bool = spec(default=True)  # small parts into large cut-outs


@dataclass(frozen=True)
class Fastener:
    """The bolt, nut and washer that close every tuck and seam (ISO M3 by default), in mm.

    The widest of nut, washer and head, with ``margin`` of sheet round it, sets how far a
    hole's centre stays from a crease or an edge, hence the default tuck width; ``spacing``
    is the longest stretch of seam one bolt holds.
    """

    name: str = spec(default="M3")
    hole: float = spec(0.5, 30.0, default=3.4)  # clearance hole, ISO 273 medium
    nut: float = spec(0.5, 60.0, default=6.01)  # across corners, ISO 4032
    washer: float = spec(0.5, 80.0, default=7.0)  # outside diameter, ISO 7089
    head: float = spec(0.5, 60.0, default=5.6)  # pan head, ISO 7045
    margin: float = spec(0.0, 20.0, default=1.0)  # sheet kept between the hardware's rim and a crease or edge
    spacing: float = spec(5.0, 2000.0, default=40.0)  # longest stretch of seam between two bolts

    @property
    def widest(self) -> float:
        """The widest hardware round a hole."""
        return max(self.hole, self.nut, self.washer, self.head)


@dataclass(frozen=True)
class MaterialProfile:
    """A sheet material and how the laser treats it (``kind = "material"``)."""

    name: str = spec()
    description: str = spec()
    machine: str = spec()  # the machine profile this material was set up on
    thickness: float = spec(0.01, 20.0)
    kerf: float = spec(0.0, 2.0)
    min_feature: float = spec(0.0, 20.0)
    cut: Operation = spec()
    perforate: Operation = spec()
    engrave: Operation = spec()
    valley: Perforation = spec(toml="perforation.valley")
    mountain: Perforation = spec(toml="perforation.mountain")
    sheet: SheetStock = spec()
    lead_in: float = spec(0.0, 20.0, default=0.0)  # mm: pierce this far off every closed cut, in its scrap
    tabs: int = spec(0, 50, default=0)  # uncut bridges per outline that hold a part in the sheet
    tab_width: float = spec(0.05, 20.0, default=0.5)  # mm, kerf included
    overcut: float = spec(0.0, 5.0, default=0.0)  # mm cut again past the start of every closed cut
    fastener: Fastener = spec(default=Fastener())
    hole_diameter: float = spec(0.0, 30.0, default=0.0)  # an older spelling of fastener.hole; set on load
    source: str = ""  # the file it was read from


@dataclass(frozen=True)
class MachineProfile:
    """A laser and its controller (``kind = "machine"``)."""

    name: str = spec()
    description: str = spec()
    dialect: str = spec(choices=("grbl-1.1", "grblhal", "lihuiyu-m2"))  # lihuiyu-m2: a K40's M2-Nano over USB
    bed_width: float = spec(10.0, 20000.0)  # mm
    bed_height: float = spec(10.0, 20000.0)
    max_s: int = spec(1, 100000)  # $30
    max_feed: float = spec(1.0, 500000.0)  # mm/min
    rapid: float = spec(1.0, 500000.0)  # mm/min, G0
    acceleration: float = spec(1.0, 100000.0)  # mm/s²
    laser_mode: bool = spec()  # $32 the job needs
    air_assist: bool = spec()
    baud: int = spec(300, 4000000)
    rx_buffer: int = spec(16, 65536)  # bytes
    line_length: int = spec(20, 256)  # characters a line may have after stripping
    arcs: bool = spec(default=True)  # G2/G3: holes cut as true circles (GRBL and grblHAL have them)
    power_control: bool = spec(default=True)  # False: power is set on the panel (the M2-Nano), one per pass
    min_feed: float = spec(0.0, 500000.0, default=0.0)  # mm/min: the slowest feed the controller runs
    twitchless: bool = spec(default=False)  # M2-Nano: speed codes in the C form at every speed (meerk40t's default)
    #: M2-Nano: what estimates credit a speed code with: "measured" (≈ 92 % of nominal) or "nominal"
    board_speed: str = spec(choices=("measured", "nominal"), default="measured")
    source: str = ""
