"""Reading force diagrams and writing design outputs.

Readers: our JSON (``{"vertices": …, "cells": [[face, …], …]}``), the JSON COMPAS writes
for a VolMesh or CellNetwork (with or without its ``dtype``/``data`` wrapper), and OBJ with
one group (``g``) or object (``o``) per cell. Writers are atomic: each file is written to a
temporary name in its folder and renamed, so a failed run leaves no half-written output.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from sfs_base.errors import InputError
from sfs_base.files import atomic_write, write_json

from .force import LENGTH_UNITS, ForceDiagram, build_force_diagram
from .surface import Surface

__all__ = ["read_force_diagram", "write_obj", "write_ply", "write_force_json", "read_obj_surface", "surface_units"]


def read_force_diagram(path: str | os.PathLike[str]) -> ForceDiagram:
    """Read a force diagram from ``.json`` (ours or COMPAS) or ``.obj``."""
    p = Path(path)
    src = str(p)
    if not p.is_file():
        raise InputError("no such file", source=src)
    suffix = p.suffix.lower()
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", source=src) from None
    if suffix == ".obj":
        return _read_obj(text, src)
    if suffix == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(f"not valid JSON ({exc.msg} at line {exc.lineno})", source=src) from None
        return _from_json(data, src)
    raise InputError(f"unknown format {suffix or '(none)'}; use .json or .obj", source=src)


def _from_json(data: Any, src: str) -> ForceDiagram:
    if not isinstance(data, dict):
        raise InputError("top level must be an object", source=src)
    if "vertices" in data and "cells" in data:
        verts = data["vertices"]
        cells = data["cells"]
        if not isinstance(verts, list) or not isinstance(cells, list):
            raise InputError('"vertices" and "cells" must be lists', source=src)
        try:
            arr = np.array(verts, dtype=float)
        except (TypeError, ValueError):
            raise InputError('"vertices" must be a list of [x, y, z] numbers', source=src) from None
        for ci, c in enumerate(cells):
            if not isinstance(c, list) or not all(isinstance(f, list) for f in c):
                raise InputError("a cell must be a list of faces, each a list of vertex indices",
                                 source=src, obj=f"cell {ci}")
        return build_force_diagram(arr, cells, source=src, loads=data.get("loads", []),
                                   supports=data.get("supports", []), units=str(data.get("units", "")))
    inner = data.get("data", data.get("value", data))
    if isinstance(inner, dict) and "vertex" in inner and "cell" in inner:
        return _from_compas(inner, src)
    raise InputError('expected {"vertices", "cells"} or a COMPAS VolMesh/CellNetwork', source=src)


def _from_compas(d: dict[str, Any], src: str) -> ForceDiagram:
    """COMPAS VolMesh (2.x: cell → list of faces; 1.x: cell → u → v → face) or CellNetwork
    (cell → list of face keys into ``face``). Orientation is re-derived per cell."""
    vertex = d["vertex"]
    keys = list(vertex.keys())
    index = {str(k): i for i, k in enumerate(keys)}
    try:
        verts = np.array([[float(vertex[k][c]) for c in "xyz"] if isinstance(vertex[k], dict)
                          else [float(x) for x in vertex[k][:3]] for k in keys])
    except (KeyError, TypeError, ValueError):
        raise InputError("every COMPAS vertex needs x, y and z", source=src) from None
    faces_by_key = d.get("face") or d.get("halfface") or {}
    cells_out: list[list[list[int]]] = []
    names: list[str] = []

    def vids(face: Any, ck: str) -> list[int]:
        if isinstance(face, dict):  # CellNetwork-style face attributes are not faces
            raise InputError("unexpected face record", source=src, obj=f"cell {ck}")
        try:
            return [index[str(v)] for v in face]
        except KeyError as exc:
            raise InputError(f"face refers to unknown vertex {exc.args[0]}", source=src, obj=f"cell {ck}") from None

    for ck, cell in d["cell"].items():
        faces: list[list[int]] = []
        if isinstance(cell, dict):  # u -> v -> face (vertex list or face key)
            seen: set[tuple[int, ...]] = set()
            for u in cell.values():
                for f in u.values():
                    fverts = faces_by_key.get(str(f)) if not isinstance(f, list) else f
                    if fverts is None:
                        raise InputError(f"unknown face {f}", source=src, obj=f"cell {ck}")
                    fl = vids(fverts, ck)
                    key = tuple(sorted(fl))
                    if key not in seen:
                        seen.add(key)
                        faces.append(fl)
        elif isinstance(cell, list):
            # COMPAS 2 lists every halfface once per edge of its cell: keep each face once
            listed: set[tuple[int, ...]] = set()
            for f in cell:
                if isinstance(f, list):
                    fl = vids(f, ck)
                else:
                    fverts = faces_by_key.get(str(f))
                    if fverts is None:
                        raise InputError(f"unknown face {f}", source=src, obj=f"cell {ck}")
                    fl = vids(fverts, ck)
                if tuple(sorted(fl)) not in listed:
                    listed.add(tuple(sorted(fl)))
                    faces.append(fl)
        else:
            raise InputError("cell must be a list of faces", source=src, obj=f"cell {ck}")
        cells_out.append(faces)
        names.append(f"cell {ck}")
    return build_force_diagram(verts, cells_out, source=src, orient=True, cell_names=names)


def _read_obj(text: str, src: str) -> ForceDiagram:
    """Cells are objects (``o``) when the file has any, else groups (``g``): Rhino writes
    ``o Cell_i`` then ``g Default`` for every cell, and its groups would merge them all."""
    verts: list[list[float]] = []
    groups: dict[str, list[list[int]]] = {}
    order: list[str] = []
    current = None
    lines = text.splitlines()
    cell_tag = "o" if any(ln.split("#", 1)[0].split()[:1] == ["o"] for ln in lines) else "g"
    kind = "object" if cell_tag == "o" else "group"
    for ln, raw in enumerate(lines, 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        tag, *rest = line.split()
        if tag == "v":
            try:
                verts.append([float(x) for x in rest[:3]])
            except ValueError:
                raise InputError("bad vertex", source=src, obj=f"line {ln}") from None
            if len(verts[-1]) != 3:
                raise InputError("a vertex needs x y z", source=src, obj=f"line {ln}")
        elif tag == cell_tag:
            current = " ".join(rest) or f"{kind}{len(order)}"
            if current not in groups:
                groups[current] = []
                order.append(current)
        elif tag == "f":
            if current is None:
                current = "default"
                groups[current] = []
                order.append(current)
            face = []
            for tok in rest:
                try:
                    i = int(tok.split("/")[0])
                except ValueError:
                    raise InputError(f"bad face index {tok!r}", source=src, obj=f"line {ln}") from None
                face.append(i - 1 if i > 0 else len(verts) + i)
            groups[current].append(face)
    cells = [groups[g] for g in order if groups[g]]
    names = [f"{kind} {g!r}" for g in order if groups[g]]
    if not verts or not cells:
        raise InputError("no vertices or no faces in groups", source=src)
    return build_force_diagram(np.array(verts), cells, source=src, cell_names=names)


def surface_units(path: str | os.PathLike[str]) -> str:
    """The length unit a surface file's header comment names (``# … units: m``, as
    ``sfs-cam design`` writes it; a PLY's ``comment units: m``), or "" when it names none
    (or "unspecified")."""
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            head = [next(fh, "") for _ in range(12)]
    except OSError:
        return ""
    for ln in head:
        m = re.search(r"\bunits:\s*([A-Za-z]+)", ln) if ln.lstrip().startswith(("#", "comment")) else None
        if m and m.group(1) in LENGTH_UNITS:
            return m.group(1)
    return ""


def read_obj_surface(path: str | os.PathLike[str]) -> Surface:
    """Read an OBJ polygon surface (all faces, groups ignored). Raises :class:`InputError`
    naming the file and line for a missing or unreadable file, a bad vertex, a face of fewer
    than three corners, a corner index that is no vertex, or a corner repeated in a face."""
    src = str(path)
    p = Path(path)
    if not p.is_file():
        raise InputError("no such file", source=src)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", source=src) from None
    verts: list[list[float]] = []
    faces: list[list[int]] = []
    where: list[int] = []  # the line of every face
    for ln, raw in enumerate(text.splitlines(), 1):
        parts = raw.split("#", 1)[0].split()
        if not parts:
            continue
        if parts[0] == "v":
            try:
                xyz = [float(x) for x in parts[1:4]]
            except ValueError:
                raise InputError("bad vertex", source=src, obj=f"line {ln}") from None
            if len(xyz) != 3 or not np.isfinite(xyz).all():
                raise InputError("a vertex needs three finite numbers x y z", source=src, obj=f"line {ln}")
            verts.append(xyz)
        elif parts[0] == "f":
            face = []
            for tok in parts[1:]:
                try:
                    i = int(tok.split("/")[0])
                except ValueError:
                    raise InputError(f"bad face index {tok!r}", source=src, obj=f"line {ln}") from None
                if i == 0 or len(verts) + i < 0:
                    raise InputError(f"face corner {i} is no vertex", source=src, obj=f"line {ln}")
                face.append(i - 1 if i > 0 else len(verts) + i)  # OBJ counts from 1; negative: back from here
            if len(face) < 3:
                raise InputError("a face needs at least three corners", source=src, obj=f"line {ln}")
            if len(set(face)) < len(face):
                raise InputError("a face repeats a corner", source=src, obj=f"line {ln}")
            faces.append(face)
            where.append(ln)
    if not faces:
        raise InputError("no faces", source=src)
    for face, ln in zip(faces, where):
        if max(face) >= len(verts):
            raise InputError(f"face corner {max(face) + 1} is not one of the file's {len(verts)} vertices",
                             source=src, obj=f"line {ln}")
    fo = np.concatenate(([0], np.cumsum([len(f) for f in faces])))
    return Surface(np.array(verts), np.concatenate([np.array(f) for f in faces]), fo,
                   np.full((len(faces), 2), -1), 0)


def write_obj(path: str | os.PathLike[str], surface: Surface, comment: str = "") -> None:
    """Polygon OBJ (faces are not triangulated)."""
    with atomic_write(path) as fh:
        if comment:
            fh.write(f"# {comment}\n")
        np.savetxt(fh, surface.vertices, fmt="v %.17g %.17g %.17g")  # every double back exactly
        for f in surface.faces():
            fh.write("f " + " ".join(str(i + 1) for i in f) + "\n")


def write_ply(path: str | os.PathLike[str], surface: Surface, units: str = "") -> None:
    """ASCII PLY with polygon faces (``units`` in a comment)."""
    faces = surface.faces()
    with atomic_write(path) as fh:
        fh.write("ply\nformat ascii 1.0\ncomment sfs-cam shellular surface\n")
        if units:
            fh.write(f"comment units: {units}\n")
        fh.write(f"element vertex {len(surface.vertices)}\nproperty double x\nproperty double y\nproperty double z\n")
        fh.write(f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
        np.savetxt(fh, surface.vertices, fmt="%.17g")
        for f in faces:
            fh.write(f"{len(f)} " + " ".join(map(str, f)) + "\n")


def write_force_json(path: str | os.PathLike[str], vertices: np.ndarray, cells: Any) -> None:
    """A force diagram in our JSON format."""
    write_json(path, {"vertices": vertices, "cells": [[list(f) for f in c] for c in cells]})
