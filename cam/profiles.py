"""Material and machine profiles: TOML files validated into frozen dataclasses.

Profiles ship in the ``profiles`` package; a file of the same name in the user's profile
folder (``$SFS_CAM_PROFILES``, else the platform config folder + ``sfs-cam/profiles``)
overrides the shipped one. Every key is checked: unknown keys and out-of-range values are
rejected with the file, the key and the allowed range.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from sfs.errors import SfsCamError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["ProfileError", "Operation", "Perforation", "SheetStock", "MaterialProfile", "MachineProfile",
           "load_profile", "load_material", "load_machine", "profile_dirs", "list_profiles", "user_profile_dir"]


class ProfileError(SfsCamError, ValueError):
    """A profile file is missing, malformed, or has a key out of range."""


@dataclass(frozen=True)
class Operation:
    """Laser settings of one operation."""

    power: float  # % of the machine's max S
    speed: float  # mm/min
    passes: int
    air: bool


@dataclass(frozen=True)
class Perforation:
    """Dash-line fold cuts: slots of (1 - density) · period, bridges of density · period."""

    period: float  # mm
    density: float  # fraction of the line left uncut
    dash_width: float  # mm; equal to the kerf: one pass per slot
    clearance: float  # mm kept free of slots next to cut contours

    @property
    def bridge(self) -> float:
        return self.density * self.period

    @property
    def slot(self) -> float:
        return (1.0 - self.density) * self.period


@dataclass(frozen=True)
class SheetStock:
    width: float
    height: float
    gap: float
    margin: float
    rotations: str  # "free" | "90" | "fixed"
    part_in_part: bool = True  # small parts into large cut-outs


@dataclass(frozen=True)
class MaterialProfile:
    name: str
    description: str
    machine: str
    thickness: float
    kerf: float
    min_feature: float
    hole_diameter: float
    cut: Operation
    perforate: Operation
    engrave: Operation
    valley: Perforation
    mountain: Perforation
    sheet: SheetStock
    source: str
    lead_in: float = 0.0  # mm: pierce this far off every closed cut, in its scrap (0: none)
    tabs: int = 0  # uncut bridges per outline that hold a part in the sheet (0: none)
    tab_width: float = 0.5  # mm, kerf included
    overcut: float = 0.0  # mm cut again past the start of every closed cut (0: none)


@dataclass(frozen=True)
class MachineProfile:
    name: str
    description: str
    dialect: str  # "grbl-1.1" | "grblhal"
    bed_width: float
    bed_height: float
    max_s: int
    max_feed: float
    rapid: float
    acceleration: float  # mm/s²
    laser_mode: bool
    air_assist: bool
    baud: int
    rx_buffer: int
    line_length: int
    source: str


# key -> (type, low, high) or (str, choices)
_OPERATION = {"power": (float, 0.0, 100.0), "speed": (float, 1.0, 200000.0), "passes": (int, 1, 20),
              "air": (bool,)}
_PERFORATION = {"period": (float, 0.1, 50.0), "density": (float, 0.05, 0.95), "dash_width": (float, 0.0, 5.0),
                "clearance": (float, 0.0, 20.0)}
_SHEET = {"width": (float, 10.0, 10000.0), "height": (float, 10.0, 10000.0), "gap": (float, 0.0, 100.0),
          "margin": (float, 0.0, 200.0), "rotations": (str, ("free", "90", "fixed")), "part_in_part": (bool,)}
#: keys that may be left out, with the value they then take
_DEFAULTS = {"sheet.part_in_part": True, "lead_in": 0.0, "tabs": 0, "tab_width": 0.5, "overcut": 0.0}
_MATERIAL = {"kind": (str, ("material",)), "name": (str, None), "description": (str, None), "machine": (str, None),
             "thickness": (float, 0.01, 20.0), "kerf": (float, 0.0, 2.0), "min_feature": (float, 0.0, 20.0),
             "hole_diameter": (float, 0.5, 30.0), "cut": _OPERATION, "perforate": _OPERATION, "engrave": _OPERATION,
             "perforation": {"valley": _PERFORATION, "mountain": _PERFORATION}, "sheet": _SHEET,
             "lead_in": (float, 0.0, 20.0), "tabs": (int, 0, 50), "tab_width": (float, 0.05, 20.0),
             "overcut": (float, 0.0, 5.0)}
_MACHINE = {"kind": (str, ("machine",)), "name": (str, None), "description": (str, None),
            "dialect": (str, ("grbl-1.1", "grblhal")), "bed_width": (float, 10.0, 20000.0),
            "bed_height": (float, 10.0, 20000.0), "max_s": (int, 1, 100000), "max_feed": (float, 1.0, 500000.0),
            "rapid": (float, 1.0, 500000.0), "acceleration": (float, 1.0, 100000.0), "laser_mode": (bool,),
            "air_assist": (bool,), "baud": (int, 300, 4000000), "rx_buffer": (int, 16, 65536),
            "line_length": (int, 20, 256)}


def _check(data: dict[str, Any], schema: dict[str, Any], src: str, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in data:
        if key not in schema:
            raise ProfileError(f"{src}: unknown key {prefix + key!r} (allowed: {', '.join(prefix + k for k in schema)})")
    for key, rule in schema.items():
        name = prefix + key
        if key not in data:
            if name in _DEFAULTS:
                out[key] = _DEFAULTS[name]
                continue
            raise ProfileError(f"{src}: missing key {name!r}")
        value = data[key]
        if isinstance(rule, dict):
            if not isinstance(value, dict):
                raise ProfileError(f"{src}: {name!r} must be a table")
            out[key] = _check(value, rule, src, name + ".")
            continue
        typ = rule[0]
        if typ is bool:
            if not isinstance(value, bool):
                raise ProfileError(f"{src}: {name!r} must be true or false, got {value!r}")
        elif typ is str:
            if not isinstance(value, str):
                raise ProfileError(f"{src}: {name!r} must be a string, got {value!r}")
            if rule[1] is not None and value not in rule[1]:
                raise ProfileError(f"{src}: {name!r} = {value!r}; allowed: {', '.join(rule[1])}")
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or (typ is int and not isinstance(value, int)):
                raise ProfileError(f"{src}: {name!r} must be {'an integer' if typ is int else 'a number'}, got {value!r}")
            lo, hi = rule[1], rule[2]
            if not lo <= value <= hi:
                raise ProfileError(f"{src}: {name!r} = {value} is out of range [{lo}, {hi}]")
            value = typ(value)
        out[key] = value
    return out


def user_profile_dir() -> Path:
    """The user's profile folder (it need not exist)."""
    env = os.environ.get("SFS_CAM_PROFILES")
    if env:
        return Path(env)
    if sys.platform == "win32":
        base = Path(os.environ.get("APPDATA", Path.home() / "AppData" / "Roaming"))
    elif sys.platform == "darwin":
        base = Path.home() / "Library" / "Application Support"
    else:
        base = Path(os.environ.get("XDG_CONFIG_HOME", Path.home() / ".config"))
    return base / "sfs-cam" / "profiles"


def profile_dirs() -> list[Path]:
    """Where profiles are looked up, the user's folder first."""
    from profiles import SHIPPED

    return [user_profile_dir(), SHIPPED]


def list_profiles() -> list[tuple[str, str, Path]]:
    """(name, kind, path) of every profile that would be found, user files winning."""
    seen: dict[str, tuple[str, str, Path]] = {}
    for d in profile_dirs():
        if not d.is_dir():
            continue
        for p in sorted(d.glob("*.toml")):
            if p.stem in seen:
                continue
            try:
                kind = str(tomllib.loads(p.read_text(encoding="utf-8")).get("kind", "?"))
            except (tomllib.TOMLDecodeError, OSError, UnicodeDecodeError):
                kind = "invalid"
            seen[p.stem] = (p.stem, kind, p)
    return sorted(seen.values())


def _resolve(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" or os.sep in name_or_path:
        if not p.is_file():
            raise ProfileError(f"{p}: no such profile file")
        return p
    for d in profile_dirs():
        cand = d / f"{name_or_path}.toml"
        if cand.is_file():
            return cand
    names = ", ".join(n for n, _, _ in list_profiles())
    raise ProfileError(f"no profile named {name_or_path!r} (found: {names})")


def load_profile(name_or_path: str) -> MaterialProfile | MachineProfile:
    """Load and validate a profile by name or path."""
    path = _resolve(name_or_path)
    src = str(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"{src}: not valid TOML ({exc})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ProfileError(f"{src}: cannot read ({exc})") from None
    kind = data.get("kind")
    if kind == "material":
        d = _check(data, _MATERIAL, src)
        if d["kerf"] >= d["hole_diameter"]:
            raise ProfileError(f"{src}: 'kerf' = {d['kerf']} must be smaller than 'hole_diameter'")
        if d["tabs"] and d["tab_width"] <= d["kerf"]:
            raise ProfileError(f"{src}: 'tab_width' = {d['tab_width']} must be wider than the kerf ({d['kerf']})")
        return MaterialProfile(
            name=d["name"], description=d["description"], machine=d["machine"], thickness=d["thickness"],
            kerf=d["kerf"], min_feature=d["min_feature"], hole_diameter=d["hole_diameter"],
            cut=Operation(**d["cut"]), perforate=Operation(**d["perforate"]), engrave=Operation(**d["engrave"]),
            valley=Perforation(**d["perforation"]["valley"]), mountain=Perforation(**d["perforation"]["mountain"]),
            sheet=SheetStock(**d["sheet"]), source=src, lead_in=d["lead_in"], tabs=d["tabs"],
            tab_width=d["tab_width"], overcut=d["overcut"])
    if kind == "machine":
        d = _check(data, _MACHINE, src)
        return MachineProfile(**{f.name: d[f.name] for f in fields(MachineProfile) if f.name != "source"}, source=src)
    raise ProfileError(f"{src}: 'kind' must be \"material\" or \"machine\", got {kind!r}")


def load_material(name: str) -> MaterialProfile:
    p = load_profile(name)
    if not isinstance(p, MaterialProfile):
        raise ProfileError(f"{p.source}: is a machine profile, a material profile was expected")
    return p


def load_machine(name: str) -> MachineProfile:
    p = load_profile(name)
    if not isinstance(p, MachineProfile):
        raise ProfileError(f"{p.source}: is a material profile, a machine profile was expected")
    return p
