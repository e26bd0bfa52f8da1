"""What the folding simulation writes: ``folding.json`` (every part's path), a strip of
pictures per pattern at FRAMES of the way (``folding-K.png``), and ``folding.glb``, every
pattern folding from its flat layout onto the surface as a glTF morph animation.

Each part folds in its own frame (its first triangle held); for the pictures it is carried
from where it lies in its pattern's flat layout to where it sits on the surface by a rigid
motion interpolated along the way (the rotation by spherical interpolation).
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from sfs_base.files import atomic_write, write_json
from sfs_base.record import Record

from .bar_hinge import BAR_STIFFNESS, CREASE_STIFFNESS, PANEL_STIFFNESS
from .foldback import TOLERANCE_MM
from .folded_files import PART_SHADES
from .folding import FRAMES, LEAD, STEPS, STRAIN_LIMIT, FoldingPath, folding_paths

__all__ = ["FoldingSummary", "write_folding", "carried_frames"]


@dataclass(frozen=True)
class FoldingSummary(Record):
    """The folding simulation of every part, in short (each part's in folding.json)."""

    parts: int
    together: int  # parts that fold clear with every crease at once
    reordered: list[str] = field(default_factory=list)  # parts that fold clear in an order of their own
    in_contact: list[str] = field(default_factory=list)  # parts whose panels meet on the way in every order tried
    #: parts whose simulated path does not reach the written folded form (a loop of creases locks on the way)
    stuck: list[str] = field(default_factory=list)
    deepest_mm: float = 0.0
    deepest: list[str] = field(default_factory=list)  # its part and two regions
    max_strain: float = 0.0
    max_strain_part: str = ""
    max_end_mm: float = 0.0  # the simulated end from the written folded form, after a rigid fit
    #: steps, over all parts, at which a part had not settled into equilibrium (its strain uncounted)
    unsettled: int = 0


def _rigid(P: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) with P @ R.T + t the best fit of points P (k, 3) to Q (k, 3)."""
    cp, cq = P.mean(axis=0), Q.mean(axis=0)
    U, _, Vt = np.linalg.svd((P - cp).T @ (Q - cq))
    R = (U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))]) @ Vt).T
    return R, cq - R @ cp


def carried_frames(frames: np.ndarray, folded: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """(m, n, 3) a part's simulated frames (m, n, 3) carried from its place in the flat
    layout (moved by ``shift`` (3,)) at the first to where it sits on the surface
    (``folded`` (n, 3)) at the last, the rigid motion between interpolated."""
    R, t = _rigid(frames[-1], folded)
    c = frames[0].mean(axis=0)
    turn = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([np.eye(3), R])))
    out = np.empty_like(frames)
    for i, (X, s) in enumerate(zip(frames, FRAMES)):
        where = (1 - s) * (c + shift) + s * (R @ c + t)
        out[i] = (X - c) @ turn([s]).as_matrix()[0].T + where
    return out


def _pattern_frames(docs: list[dict[str, Any]], records: list[dict[str, Any]], frames: list[np.ndarray]
                    ) -> dict[int, list[tuple[np.ndarray, list[list[int]]]]]:
    """Pattern → per part its carried frames (m, n, 3) and faces; the patterns' flat
    layouts side by side along x."""
    by_pattern: dict[int, list[int]] = {}
    for i, rec in enumerate(records):
        by_pattern.setdefault(int(rec.get("pattern", 0)), []).append(i)
    out: dict[int, list[tuple[np.ndarray, list[list[int]]]]] = {}
    x0 = 0.0
    for k in sorted(by_pattern):
        idx = by_pattern[k]
        shifts = [np.append(np.asarray(records[i].get("placement", {}).get("translation", (0.0, 0.0)), float), 0.0)
                  for i in idx]
        lo = min(float((frames[i][0][:, 0] + s[0]).min()) for i, s in zip(idx, shifts))
        hi = max(float((frames[i][0][:, 0] + s[0]).max()) for i, s in zip(idx, shifts))
        out[k] = [(carried_frames(frames[i], np.asarray(docs[i]["file_frames"][0]["vertices_coords"], float),
                                  s + np.array([x0 - lo, 0.0, 0.0])), docs[i]["faces_vertices"])
                  for i, s in zip(idx, shifts)]
        x0 += hi - lo + 100.0
    return out


def _strip(path: Path, parts: list[tuple[np.ndarray, list[list[int]]]], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from ..preview import frame_view, save_figure

    fig = plt.figure(figsize=(3.2 * len(FRAMES), 3.4), dpi=90)
    pts = [np.vstack([F[i] for F, _ in parts]) for i in range(len(FRAMES))]
    half = max(float(np.ptp(P, axis=0).max()) for P in pts) / 2  # one scale for every frame, each centred
    for i, s in enumerate(FRAMES):
        ax = fig.add_subplot(1, len(FRAMES), i + 1, projection="3d")
        mid = (pts[i].min(axis=0) + pts[i].max(axis=0)) / 2
        for j, (F, faces) in enumerate(parts):
            ax.add_collection3d(Poly3DCollection([F[i][f] for f in faces], facecolor=PART_SHADES[j % len(PART_SHADES)],
                                                 edgecolor=(0.2, 0.2, 0.2, 0.5), linewidth=0.2))
        frame_view(ax, mid - half, mid + half, 28, -60, f"{title}: {s:.0%}", zoom=1.5)
    fig.subplots_adjust(left=0, right=1, bottom=0, top=0.92, wspace=0)
    save_figure(fig, path)


def _glb(path: Path, patterns: dict[int, list[tuple[np.ndarray, list[list[int]]]]]) -> None:
    """One node per pattern: a mesh at the first frame with a morph target per further
    frame, and an animation that steps through them one second each."""
    blob = bytearray()
    views: list[dict[str, Any]] = []
    accessors: list[dict[str, Any]] = []

    def put(a: np.ndarray, kind: str, ctype: int, target: int | None = None, bounds: bool = False) -> int:
        while len(blob) % 4:
            blob.append(0)
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": a.nbytes,
                      **({"target": target} if target else {})})
        blob.extend(a.tobytes())
        acc: dict[str, Any] = {"bufferView": len(views) - 1, "componentType": ctype, "count": len(a), "type": kind}
        if bounds:
            acc["min"] = a.reshape(len(a), -1).min(axis=0).tolist()
            acc["max"] = a.reshape(len(a), -1).max(axis=0).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    meshes, nodes, materials, channels, samplers = [], [], [], [], []
    m = len(FRAMES)
    times = put(np.arange(m, dtype=np.float32), "SCALAR", 5126, bounds=True)
    for k, parts in patterns.items():
        V = np.concatenate([F for F, _ in parts], axis=1) / 1000.0  # (m, n, 3), glTF's metres
        at, tris = 0, []
        for F, faces in parts:
            for f in faces:
                tris += [[at + f[0], at + f[i], at + f[i + 1]] for i in range(1, len(f) - 1)]
            at += F.shape[1]
        base = V[0].astype(np.float32)
        pos = put(base, "VEC3", 5126, 34962, bounds=True)
        targets = [{"POSITION": put((V[i] - V[0]).astype(np.float32), "VEC3", 5126, 34962, bounds=True)}
                   for i in range(1, m)]
        idx = put(np.asarray(tris, np.uint32).ravel(), "SCALAR", 5125, 34963)
        rgb = [int(PART_SHADES[k % len(PART_SHADES)][j:j + 2], 16) / 255 for j in (1, 3, 5)]
        materials.append({"name": f"pattern {k}", "doubleSided": True,
                          "pbrMetallicRoughness": {"baseColorFactor": [*rgb, 1.0], "metallicFactor": 0.3}})
        meshes.append({"name": f"pattern {k}", "weights": [0.0] * (m - 1),
                       "primitives": [{"attributes": {"POSITION": pos}, "indices": idx, "targets": targets,
                                       "material": len(materials) - 1}]})
        nodes.append({"name": f"pattern {k}", "mesh": len(meshes) - 1})
        weights = np.vstack([np.zeros(m - 1), np.eye(m - 1)]).astype(np.float32).ravel()  # frame i: target i
        samplers.append({"input": times, "output": put(weights, "SCALAR", 5126), "interpolation": "LINEAR"})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": len(nodes) - 1, "path": "weights"}})
    while len(blob) % 4:
        blob.append(0)
    doc = {"asset": {"version": "2.0", "generator": "sfs-cam unfold"}, "scene": 0,
           "scenes": [{"nodes": list(range(len(nodes)))}], "nodes": nodes, "meshes": meshes, "materials": materials,
           "accessors": accessors, "bufferViews": views, "buffers": [{"byteLength": len(blob)}],
           "animations": [{"name": "fold", "channels": channels, "samplers": samplers}]}
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    with atomic_write(path, "wb") as fh:
        fh.write(struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(text) + 8 + len(blob)))
        fh.write(struct.pack("<II", len(text), 0x4E4F534A) + text)
        fh.write(struct.pack("<II", len(blob), 0x004E4942) + bytes(blob))


def write_folding(folder: str | Path, docs: list[dict[str, Any]], records: list[dict[str, Any]],
                  thickness: float = 0.5) -> tuple[FoldingSummary, list[FoldingPath]]:
    """Fold every part's FOLD crease pattern (:func:`.folding.folding_paths`); write
    folding.json, folding-K.png per pattern and folding.glb into ``folder``."""
    out = Path(folder)
    paths, frames = folding_paths(docs, thickness)
    write_json(out / "folding.json", {
        "steps": STEPS, "clearance_mm": thickness, "lead": LEAD, "strain_limit": STRAIN_LIMIT,
        "stiffness": {"bar": BAR_STIFFNESS, "panel": PANEL_STIFFNESS, "crease": CREASE_STIFFNESS},
        "parts": [p.to_json() for p in paths]})
    patterns = _pattern_frames(docs, records, frames)
    for k, parts in patterns.items():
        _strip(out / f"folding-{k}.png", parts, f"pattern {k}")
    _glb(out / "folding.glb", patterns)
    return _summary(paths), paths


def _summary(paths: list[FoldingPath]) -> FoldingSummary:
    stuck = [p for p in paths if not p.end_mm <= TOLERANCE_MM]
    hit = [p for p in paths if p.contact_at is not None]
    deepest = max(hit, key=lambda p: p.contact_mm, default=None)
    strained = max(paths, key=lambda p: p.strain, default=None)
    return FoldingSummary(
        parts=len(paths), stuck=[p.part for p in stuck],
        together=sum(1 for p in paths if p.contact_at is None and len(p.order) == 1 and p not in stuck),
        reordered=[p.part for p in paths if p.contact_at is None and len(p.order) > 1 and p not in stuck],
        in_contact=[p.part for p in hit], deepest_mm=deepest.contact_mm if deepest else 0.0,
        deepest=[deepest.part, *deepest.contact] if deepest else [],
        max_strain=strained.strain if strained else 0.0, max_strain_part=strained.part if strained else "",
        max_end_mm=max((p.end_mm for p in paths), default=0.0), unsettled=sum(p.unsettled for p in paths))
