"""Reading ``parts.json`` (the hand-over from fabrication, or written by hand)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from shapely.geometry import Polygon

from sfs_base.errors import InputError

__all__ = ["CamFold", "CamLabel", "CamPart", "read_parts", "parts_from_data"]


@dataclass(frozen=True)
class CamFold:
    """A crease as CAM reads it: kind "valley" | "mountain"; points (k, 2) float mm."""

    kind: str
    points: np.ndarray  # (k, 2)


@dataclass(frozen=True)
class CamLabel:
    """Text to engrave: ``at`` (2,) float mm, centre; ``height`` mm; baseline ``angle`` in degrees."""

    text: str
    at: np.ndarray
    height: float
    angle: float = 0.0


@dataclass(frozen=True)
class CamPart:
    """A part in millimetres: outline polygon with cut-outs, folds, screw centres, labels."""

    id: str
    polygon: Polygon
    folds: tuple[CamFold, ...]
    screws: np.ndarray  # (s, 2)
    labels: tuple[CamLabel, ...]
    pattern: int | None = None


def _points(value, src: str, obj: str, what: str, closed: bool) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a list of [x, y] points", source=src, obj=obj) from None
    if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < (3 if closed else 2) or not np.all(np.isfinite(arr)):
        raise InputError(f"{what} must be a list of at least {3 if closed else 2} finite [x, y] points",
                         source=src, obj=obj)
    if closed and len(arr) > 3 and np.allclose(arr[0], arr[-1]):
        arr = arr[:-1]
    return arr


def _text(value: object, src: str, obj: str, what: str) -> str:
    """Text that goes into G-code comments and engraving: printable ASCII only (a newline in
    a part id would become a G-code line of its own)."""
    text = str(value)
    bad = [c for c in text if not (32 <= ord(c) < 127)]
    if bad:
        raise InputError(f"{what} {text[:30]!r} has a character that is not printable ASCII ({bad[0]!r})",
                         source=src, obj=obj)
    return text


def parts_from_data(data, src: str = "parts.json") -> list[CamPart]:
    if not isinstance(data, dict) or not isinstance(data.get("parts"), list):
        raise InputError('expected {"parts": [...]}', source=src)
    parts: list[CamPart] = []
    seen: set[str] = set()
    for i, rec in enumerate(data["parts"]):
        if not isinstance(rec, dict):
            raise InputError("a part must be an object", source=src, obj=f"part {i}")
        pid = _text(rec.get("id", f"part{i}"), src, f"part {i}", "the id")
        obj = f"part {pid}"
        if pid in seen:
            raise InputError("duplicate part id", source=src, obj=obj)
        seen.add(pid)
        if "outline" not in rec:
            raise InputError("has no outline", source=src, obj=obj)
        outline = _points(rec["outline"], src, obj, "outline", True)
        cutouts = [_points(c, src, obj, "a cut-out", True) for c in rec.get("cutouts", [])]
        poly = Polygon(outline, cutouts)
        if not poly.is_valid or poly.area <= 0:
            from shapely.validation import explain_validity

            raise InputError(f"outline and cut-outs do not form a valid polygon ({explain_validity(poly)})",
                             source=src, obj=obj)
        folds = []
        for f in rec.get("folds", []):
            kind = f.get("kind") if isinstance(f, dict) else None
            if kind not in ("valley", "mountain"):
                raise InputError(f"fold kind must be valley or mountain, got {kind!r}", source=src, obj=obj)
            folds.append(CamFold(kind, _points(f.get("points"), src, obj, "a fold", False)))
        screws = np.array(rec.get("screws", []), dtype=float).reshape(-1, 2)
        labels = []
        for lb in rec.get("labels", []):
            try:
                text, at, height = lb["text"], np.array(lb["at"], dtype=float).reshape(2), float(lb.get("height", 5.0))
                angle = float(lb.get("angle", 0.0))
            except (KeyError, TypeError, ValueError, AttributeError):
                raise InputError('a label needs "text" and "at"', source=src, obj=obj) from None
            labels.append(CamLabel(_text(text, src, obj, "a label"), at, height, angle))
        pattern = rec.get("pattern")
        parts.append(CamPart(pid, poly, tuple(folds), screws, tuple(labels),
                             int(pattern) if isinstance(pattern, int) else None))
    if not parts:
        raise InputError("has no parts", source=src)
    return parts


def read_parts(path: str | Path) -> list[CamPart]:
    p = Path(path)
    if not p.is_file():
        raise InputError("no such file", source=str(p))
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON ({exc.msg} at line {exc.lineno})", source=str(p)) from None
    return parts_from_data(data, str(p))
