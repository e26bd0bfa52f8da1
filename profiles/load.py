"""Material and machine profiles: TOML files validated into frozen dataclasses.

Profiles ship in the ``profiles`` package; a file of the same name in the user's profile
folder (``$SFS_CAM_PROFILES``, else the platform config folder + ``sfs-cam/profiles``)
overrides the shipped one. Every key is checked: unknown keys and out-of-range values are
rejected with the file, the key and the allowed range.
"""

from __future__ import annotations

import os
import sys
from dataclasses import MISSING, fields, is_dataclass, replace
from pathlib import Path
from typing import Any, TypeVar, get_type_hints

from sfs_base.errors import InputError, ProfileError

from .spec import MachineProfile, MaterialProfile, rotation_angles

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["load_profile", "load_material", "load_machine", "profile_dirs", "list_profiles", "user_profile_dir"]

T = TypeVar("T")


def _value(rule: dict[str, Any], typ: type, value: Any, src: str, name: str) -> Any:
    if typ is bool:
        if not isinstance(value, bool):
            raise ProfileError(f"{src}: {name!r} must be true or false, got {value!r}")
        return value
    if typ is str:
        if not isinstance(value, str):
            raise ProfileError(f"{src}: {name!r} must be a string, got {value!r}")
        if rule["choices"] is not None and value not in rule["choices"]:
            raise ProfileError(f"{src}: {name!r} = {value!r}; allowed: {', '.join(rule['choices'])}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (typ is int and not isinstance(value, int)):
        raise ProfileError(f"{src}: {name!r} must be {'an integer' if typ is int else 'a number'}, got {value!r}")
    lo, hi = rule["range"]
    if not lo <= value <= hi:
        raise ProfileError(f"{src}: {name!r} = {value} is out of range [{typ(lo)}, {typ(hi)}]")
    return typ(value)


def _table(cls: type[T], data: dict[str, Any], src: str, prefix: str = "") -> T:
    """``cls`` from a TOML table, every key checked against the field's spec."""
    hints = get_type_hints(cls)
    specs = [f for f in fields(cls) if f.name != "source"]  # type: ignore[arg-type]
    keys = {f.name: (f.metadata.get("toml") or f.name).split(".") for f in specs}
    tables: dict[str, set[str]] = {"": set()}
    for path in keys.values():
        for k in range(len(path)):
            tables.setdefault(".".join(path[:k]), set()).add(path[k])
    for table, allowed in tables.items():
        sub = data
        for part in table.split(".") if table else ():
            sub = sub.get(part, {}) if isinstance(sub, dict) else {}
        for key in sub if isinstance(sub, dict) else ():
            if key not in allowed:
                full = prefix + (table + "." if table else "")
                raise ProfileError(f"{src}: unknown key {full + key!r} "
                                   f"(allowed: {', '.join(full + k for k in sorted(allowed))})")
    out: dict[str, Any] = {}
    for f in specs:
        name = prefix + ".".join(keys[f.name])
        value: Any = data
        for part in keys[f.name]:
            if not isinstance(value, dict):
                raise ProfileError(f"{src}: {name.rsplit('.', 1)[0]!r} must be a table")
            if part not in value:
                value = MISSING
                break
            value = value[part]
        typ = hints[f.name]
        if value is MISSING:
            if f.default is MISSING:
                raise ProfileError(f"{src}: missing key {name!r}")
            out[f.name] = f.default
        elif isinstance(typ, type) and is_dataclass(typ):
            if not isinstance(value, dict):
                raise ProfileError(f"{src}: {name!r} must be a table")
            out[f.name] = _table(typ, value, src, name + ".")
        else:
            out[f.name] = _value(dict(f.metadata), typ, value, src, name)
    return cls(**out)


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
    return [user_profile_dir(), Path(__file__).resolve().parent]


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
    kind = data.pop("kind", None)
    if kind == "material":
        m = _table(MaterialProfile, data, src)
        given = "hole" in data.get("fastener", {}) if isinstance(data.get("fastener"), dict) else False
        if m.hole_diameter and given and m.hole_diameter != m.fastener.hole:
            raise ProfileError(f"{src}: 'hole_diameter' = {m.hole_diameter} and 'fastener.hole' = "
                               f"{m.fastener.hole} disagree; give the clearance hole once, as 'fastener.hole'")
        if m.hole_diameter and m.hole_diameter < 0.5:
            raise ProfileError(f"{src}: 'hole_diameter' = {m.hole_diameter} is out of range [0.5, 30.0]")
        if m.hole_diameter and not given:  # profiles written before [fastener] existed
            m = replace(m, fastener=replace(m.fastener, hole=m.hole_diameter))
        m = replace(m, hole_diameter=m.fastener.hole)
        try:
            rotation_angles(m.sheet.rotations)
        except InputError as exc:
            raise ProfileError(f"{src}: 'sheet.rotations' = {m.sheet.rotations!r}: {exc.reason}") from None
        if m.kerf >= m.hole_diameter:
            raise ProfileError(f"{src}: 'kerf' = {m.kerf} must be smaller than 'hole_diameter'")
        if m.tabs and m.tab_width <= m.kerf:
            raise ProfileError(f"{src}: 'tab_width' = {m.tab_width} must be wider than the kerf ({m.kerf})")
        return replace(m, source=src)
    if kind == "machine":
        machine = _table(MachineProfile, data, src)
        if not machine.laser_mode:  # sfs-cam's jobs fire only on feed moves: M4 with G0 beam-off
            raise ProfileError(f"{src}: 'laser_mode' = false, but sfs-cam's jobs need a controller in laser mode "
                               "($32=1: the beam off on every G0 and scaled to the speed): in spindle mode M4 would "
                               "burn along every travel; set $32=1 on the controller and laser_mode = true")
        return replace(machine, source=src)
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
