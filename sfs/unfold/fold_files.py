"""FOLD files of the parts (edemaine/fold, spec 1.2): what origami tools read.

Each part's record of ``parts.json`` becomes one crease pattern: its regions (the faces,
the tuck halves, the flanges) as FOLD faces, counterclockwise seen from the engraved side
(+z), the corners they share as one vertex, every side as an edge: ``B`` on the part's
outline and round its cut-outs, ``M``/``V`` on a crease with its fold angle, ``F`` where two
regions meet without one. A second frame holds the folded form, the part as it sits on the
surface (the regions' poses from the fold-back, :func:`.foldback.folded_regions`).

FOLD's fold angle is the deviation from flat in degrees, positive for a valley: folding
the face across an edge by ρ turns it about the edge, taken the way the face on its other
side runs round it, by −ρ (right hand). The part's creases give a signed turn from one
region to the other; the sign is read off which way the first region runs along the
crease, and a valley comes out positive where the drawing is seen from the engraved side.
A crease folded flat (180°, a tuck's valley) ends alike either way; its kind says which.

Custom fields (FOLD's ``namespace:name``): ``vertices_sfs:surfaceVertex`` — the surface
vertex a corner folds onto (-1 for tuck and flange corners off the surface) — and
``faces_sfs:region`` — the region's id in ``parts.json``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sfs_base.files import write_json

from .foldback import folded_regions

__all__ = ["part_fold", "pattern_fold", "write_part_folds", "FOLD_SPEC"]

FOLD_SPEC = 1.2
#: mm: corners this close are one vertex; a corner this close to another region's side splits it
SNAP_MM = 1e-5
#: degrees: a crease this close to 180° is folded flat (a tuck's valley), its direction its kind's
FLAT_FOLD_DEG = 1e-6


def _ccw(ring: np.ndarray) -> np.ndarray:
    x, y = ring[:, 0], ring[:, 1]
    area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    return ring if area > 0 else ring[::-1]


def part_fold(record: dict[str, Any], surface_vertices: np.ndarray) -> dict[str, Any]:
    """The FOLD object (flat crease pattern and folded frame) of one ``parts.json`` part."""
    regions = record["regions"]
    rings = [_ccw(np.asarray(r["polygon"], float)) for r in regions]
    # one vertex per corner shared within SNAP_MM
    corners = np.concatenate(rings)
    key = np.round(corners / SNAP_MM).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    xy = corners[first]
    ids, at = [], 0
    for ring in rings:
        ids.append(inverse.ravel()[at:at + len(ring)].tolist())
        at += len(ring)
    # a corner in the middle of another region's side splits that side (FOLD faces share edges whole)
    faces: list[list[int]] = []
    for f in ids:
        out: list[int] = []
        for a, b in zip(f, f[1:] + f[:1]):
            out.append(a)
            d = xy[b] - xy[a]
            length2 = float(d @ d)
            t = (xy - xy[a]) @ d / length2
            off = np.abs((xy[:, 0] - xy[a, 0]) * d[1] - (xy[:, 1] - xy[a, 1]) * d[0]) / np.sqrt(length2)
            inner = np.flatnonzero((t > 1e-9) & (t < 1 - 1e-9) & (off < SNAP_MM))
            out += inner[np.argsort(t[inner])].tolist()
        faces.append(out)
    # edges, each once, with the faces on its two sides
    sides: dict[tuple[int, int], list[int]] = {}
    for fi, f in enumerate(faces):
        for a, b in zip(f, f[1:] + f[:1]):
            sides.setdefault((min(a, b), max(a, b)), []).append(fi)
    region_of = {r["id"]: i for i, r in enumerate(regions)}
    edges, assignment, angle = [], [], []
    for (a, b), fs in sides.items():
        edges.append([a, b])
        if len(fs) == 1:
            assignment.append("B")
            angle.append(0.0)
            continue
        crease = _crease_along(record["folds"], xy[a], xy[b], {regions[fs[0]]["id"], regions[fs[1]]["id"]})
        if crease is None:
            assignment.append("F")
            angle.append(0.0)
            continue
        # the written turn takes between[0] to between[1] about p0 → p1; FOLD turns the far
        # face by -ρ about the edge as the near one runs round it
        near = faces[region_of[crease["between"][0]]]
        i = near.index(a)
        runs_ab = near[(i + 1) % len(near)] == b
        p0, p1 = (np.asarray(p, float) for p in crease["points"][:2])
        along = float((p1 - p0) @ ((xy[b] - xy[a]) if runs_ab else (xy[a] - xy[b])))
        rho = -crease["angle"] if along > 0 else crease["angle"]
        if 180.0 - abs(rho) < FLAT_FOLD_DEG:  # folded flat: either way ends alike, the crease says which
            rho = 180.0 if crease["kind"] == "valley" else -180.0
        assignment.append("V" if rho > 0 else "M")
        angle.append(round(float(rho), 9))
    # the folded frame: every vertex where the regions' poses put it
    poses, _ = folded_regions(record, surface_vertices)
    xyz = np.zeros((len(xy), 3))
    surface_vertex = np.full(len(xy), -1)
    for r, f in zip(regions, faces):
        R, t = poses[r["id"]]
        xyz[f] = xy[f] @ R[:, :2].T + t
        if r["kind"] == "face":
            for corner, v in zip(np.asarray(r["polygon"], float), r["vertices"]):
                surface_vertex[int(np.argmin(np.linalg.norm(xy - corner, axis=1)))] = v
    return {
        "file_spec": FOLD_SPEC, "file_creator": "sfs-cam", "file_author": "sfs-cam unfold",
        "file_title": f"part {record['id']}", "file_classes": ["singleModel"],
        "frame_title": f"{record['id']}, flat (seen from the engraved side)", "frame_classes": ["creasePattern"],
        "frame_attributes": ["2D"], "frame_unit": "mm",
        "vertices_coords": np.round(xy, 6).tolist(),
        "faces_vertices": faces,
        "edges_vertices": edges, "edges_assignment": assignment, "edges_foldAngle": angle,
        "vertices_sfs:surfaceVertex": surface_vertex.tolist(),
        "faces_sfs:region": [r["id"] for r in regions],
        "file_frames": [{"frame_title": f"{record['id']}, folded onto the surface", "frame_classes": ["foldedForm"],
                         "frame_attributes": ["3D"], "frame_parent": 0, "frame_inherit": True, "frame_unit": "mm",
                         "vertices_coords": np.round(xyz, 6).tolist()}],
    }


def _crease_along(folds: list[dict[str, Any]], a: np.ndarray, b: np.ndarray, between: set[str]
                  ) -> dict[str, Any] | None:
    """The crease between those two regions whose line holds the side a → b."""
    for c in folds:
        if set(c.get("between") or ()) != between:
            continue
        p0, p1 = (np.asarray(p, float) for p in c["points"][:2])
        d = p1 - p0
        n = np.array([-d[1], d[0]]) / np.linalg.norm(d)
        if abs(float((a - p0) @ n)) < SNAP_MM and abs(float((b - p0) @ n)) < SNAP_MM:
            return c
    return None


def pattern_fold(pattern: int, docs: list[dict[str, Any]], records: list[dict[str, Any]]) -> dict[str, Any]:
    """One FOLD object of a pattern's parts (their FOLD objects ``docs`` and records, in
    turn) as they lie in the pattern's flat layout, each part a component of its own (the
    cuts between them are boundaries), and its folded frame: every part on the surface.
    ``faces_sfs:part`` names each face's part."""
    coords, frame, faces, edges, kinds, angles, regions, part_of, surface = [], [], [], [], [], [], [], [], []
    at = 0
    for doc, rec in zip(docs, records):
        shift = np.asarray(rec.get("placement", {}).get("translation", (0.0, 0.0)), float)
        coords += np.round(np.asarray(doc["vertices_coords"], float) + shift, 6).tolist()
        frame += doc["file_frames"][0]["vertices_coords"]
        faces += [[v + at for v in f] for f in doc["faces_vertices"]]
        edges += [[a + at, b + at] for a, b in doc["edges_vertices"]]
        kinds += doc["edges_assignment"]
        angles += doc["edges_foldAngle"]
        regions += doc["faces_sfs:region"]
        part_of += [rec["id"]] * len(doc["faces_vertices"])
        surface += doc["vertices_sfs:surfaceVertex"]
        at += len(doc["vertices_coords"])
    return {
        "file_spec": FOLD_SPEC, "file_creator": "sfs-cam", "file_author": "sfs-cam unfold",
        "file_title": f"pattern {pattern}", "file_classes": ["singleModel"],
        "frame_title": f"pattern {pattern}, flat as laid out (seen from the engraved side)",
        "frame_classes": ["creasePattern"], "frame_attributes": ["2D"], "frame_unit": "mm",
        "vertices_coords": coords, "faces_vertices": faces, "edges_vertices": edges, "edges_assignment": kinds,
        "edges_foldAngle": angles, "vertices_sfs:surfaceVertex": surface, "faces_sfs:region": regions,
        "faces_sfs:part": part_of,
        "file_frames": [{"frame_title": f"pattern {pattern}, folded onto the surface", "frame_classes": ["foldedForm"],
                         "frame_attributes": ["3D"], "frame_parent": 0, "frame_inherit": True, "frame_unit": "mm",
                         "vertices_coords": frame}],
    }


def write_part_folds(folder: str | Path, records: list[dict[str, Any]], surface_vertices: np.ndarray
                     ) -> list[dict[str, Any]]:
    """``<part id>.fold`` for every part record and ``pattern-K.fold`` for every pattern, in
    ``folder``; returns the parts' FOLD objects."""
    docs = [part_fold(rec, surface_vertices) for rec in records]
    for rec, doc in zip(records, docs):
        write_json(Path(folder) / f"{rec['id']}.fold", doc)
    for k in sorted({int(rec.get("pattern", 0)) for rec in records}):
        mine = [i for i, rec in enumerate(records) if int(rec.get("pattern", 0)) == k]
        write_json(Path(folder) / f"pattern-{k}.fold",
                   pattern_fold(k, [docs[i] for i in mine], [records[i] for i in mine]))
    return docs
