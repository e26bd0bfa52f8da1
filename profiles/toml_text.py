"""A loaded profile written back as the TOML a user would write: every value the loader
resolved (defaults included), with its unit, so ``profiles show`` can be saved as a file
and loaded again."""

from __future__ import annotations

from dataclasses import fields, is_dataclass
from typing import Any

from .spec import MachineProfile, MaterialProfile

__all__ = ["profile_toml"]

#: the unit of every numeric key, by name (both kinds of profile)
UNITS = {
    "thickness": "mm", "kerf": "mm", "min_feature": "mm", "lead_in": "mm", "tab_width": "mm", "overcut": "mm",
    "power": "% of the machine's max S", "speed": "mm/min", "period": "mm", "density": "fraction left uncut",
    "dash_width": "mm", "clearance": "mm", "width": "mm", "height": "mm", "gap": "mm", "margin": "mm",
    "hole": "mm", "nut": "mm across corners", "washer": "mm", "head": "mm", "spacing": "mm",
    "bed_width": "mm", "bed_height": "mm", "max_s": "$30", "max_feed": "mm/min", "rapid": "mm/min, G0",
    "acceleration": "mm/s²", "baud": "bit/s", "rx_buffer": "bytes", "line_length": "characters",
}
#: fields a profile carries that are not its own keys
SKIP = {"source", "hole_diameter"}


def _scalar(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(v)


def _lines(obj: Any) -> list[str]:
    out = []
    for f in fields(obj):
        v = getattr(obj, f.name)
        if f.name in SKIP or is_dataclass(v):
            continue
        unit = UNITS.get(f.name)
        out.append(f"{f.name} = {_scalar(v)}" + (f"  # {unit}" if unit else ""))
    return out


def profile_toml(prof: MaterialProfile | MachineProfile) -> str:
    """The profile as TOML (see module docstring)."""
    kind = "material" if isinstance(prof, MaterialProfile) else "machine"
    out = [f"# {prof.name}, as loaded from {prof.source}" if prof.source else f"# {prof.name}",
           f'kind = "{kind}"', *_lines(prof)]
    for f in fields(prof):
        v = getattr(prof, f.name)
        if is_dataclass(v):
            out += ["", f"[{f.metadata.get('toml') or f.name}]", *_lines(v)]
    return "\n".join(out) + "\n"
