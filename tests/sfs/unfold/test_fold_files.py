"""FOLD files (issue 31, item 3), read back by a reader written here against the FOLD spec
(edemaine/fold, 1.2) that shares no code with the writer: the fields and their meanings are
checked, and the flat crease pattern is folded by its own fold angles onto the surface."""

import json
from collections import deque

import numpy as np
import pytest

from sfs.unfold.files import write_unfolding
from sfs.unfold.options import UnfoldOptions
from sfs.unfold.unfolding import unfold
from tests.surfaces import saddle

ASSIGNMENTS = set("BMVFUCJ")


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    s = saddle(6, 300.0)
    u = unfold(s, UnfoldOptions(patterns=2, parts=3))
    out = tmp_path_factory.mktemp("unfold")
    write_unfolding(u, out, 3.4)
    return s, u, out


def _rotation(axis, angle):
    x, y, z = axis / np.linalg.norm(axis)
    K = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * (K @ K)


def read_fold(doc, components=False):
    """Check a FOLD object against the spec; return its flat frame folded by its own angles:
    (n, 3) vertices, and the largest disagreement of two faces about a shared vertex. With
    ``components`` each connected piece is folded from its first face, in its own frame."""
    assert doc["file_spec"] >= 1.1 and "creasePattern" in doc["frame_classes"]
    V = np.asarray(doc["vertices_coords"], float)
    F, E = doc["faces_vertices"], doc["edges_vertices"]
    A, R = doc["edges_assignment"], doc["edges_foldAngle"]
    assert V.shape[1] == 2 and len(E) == len(A) == len(R)
    assert all(0 <= v < len(V) for f in F for v in f) and all(0 <= v < len(V) for e in E for v in e)
    sides = {}
    for fi, f in enumerate(F):
        x, y = V[f, 0], V[f, 1]
        assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0, "faces run counterclockwise"
        for a, b in zip(f, f[1:] + f[:1]):
            sides.setdefault(frozenset((a, b)), []).append((fi, a, b))
    assert {frozenset(e) for e in E} == set(sides), "the edges are the faces' sides"
    edge_of = {frozenset(e): k for k, e in enumerate(E)}
    for e, fs in sides.items():
        k = edge_of[e]
        assert A[k] in ASSIGNMENTS and -180 <= R[k] <= 180
        assert len(fs) == (1 if A[k] == "B" else 2), f"edge {k} ({A[k]}) on {len(fs)} faces"
        assert (A[k] == "V" and R[k] > 0) or (A[k] == "M" and R[k] < 0) or (A[k] in "BF" and R[k] == 0)
    # fold: a face's neighbour across an edge turns by -foldAngle about the edge as the face runs it
    X = np.column_stack([V, np.zeros(len(V))])
    pose = {}
    for seed in range(len(F) if components else 1):  # each component from its first face
        if seed in pose:
            continue
        pose[seed] = (np.eye(3), np.zeros(3))
        q = deque([seed])
        while q:
            fi = q.popleft()
            Rf, tf = pose[fi]
            f = F[fi]
            for a, b in zip(f, f[1:] + f[:1]):
                for gi, _, _ in sides[frozenset((a, b))]:
                    if gi == fi or gi in pose:
                        continue
                    k = edge_of[frozenset((a, b))]
                    Re = _rotation(X[b] - X[a], -np.radians(R[k]))
                    pose[gi] = (Rf @ Re, Rf @ (X[a] - Re @ X[a]) + tf)
                    q.append(gi)
    assert len(pose) == len(F), "every face is reached across edges"
    folded = np.full((len(V), 3), np.nan)
    gap = 0.0
    for fi, f in enumerate(F):
        Rf, tf = pose[fi]
        P = X[f] @ Rf.T + tf
        seen = ~np.isnan(folded[f, 0])
        if seen.any():
            gap = max(gap, float(np.linalg.norm(P[seen] - folded[f][seen], axis=1).max()))
        folded[f] = P
    return folded, gap


def _off_line(x, p0, p1):
    d, w = np.subtract(p1, p0), np.subtract(x, p0)
    return abs(d[0] * w[1] - d[1] * w[0]) / np.hypot(*d)


def _fitted(P, Q):
    """P (n, 3) moved rigidly onto Q (n, 3) as well as it goes (Kabsch)."""
    Pc, Qc = P - P.mean(axis=0), Q - Q.mean(axis=0)
    U, _, Vt = np.linalg.svd(Pc.T @ Qc)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    return Pc @ (Vt.T @ D @ U.T).T + Q.mean(axis=0)


def test_every_part_folds_by_its_fold_angles_onto_the_surface(written):
    """Every part's file passes the reader's checks, folds by its angles onto the surface
    within 0.1 mm and onto its own folded frame, and calls its creases mountain and valley
    as parts.json does. Mutations: every turn's sign flipped (off the surface); a flat-folded valley written -180 (named a mountain)."""
    s, u, out = written
    files = sorted((out / "fold").glob("P*.fold"))
    assert [f.stem for f in files] == sorted(p.id for p in u.parts)
    creases = 0
    for path in files:
        doc = json.loads(path.read_text())
        folded, gap = read_fold(doc)
        assert gap < 1e-4, f"{path.name}: faces disagree by {gap} mm about a shared vertex"
        sv = np.asarray(doc["vertices_sfs:surfaceVertex"])
        on = sv >= 0
        assert on.sum() >= 3
        dev = np.linalg.norm(_fitted(folded[on], s.vertices[sv[on]]) - s.vertices[sv[on]], axis=1).max()
        assert dev < 0.1, f"{path.name}: folded {dev:.3g} mm off the surface"
        frame = np.asarray(doc["file_frames"][0]["vertices_coords"], float)
        assert np.linalg.norm(frame[on] - s.vertices[sv[on]], axis=1).max() < 0.1  # the folded frame is on it
        assert np.linalg.norm(_fitted(folded, frame) - frame, axis=1).max() < 0.1  # and is what the angles fold
        creases += sum(a in "MV" for a in doc["edges_assignment"])
        # mountain and valley as parts.json and the DXF name them (seen from the engraved side)
        record = next(p for p in json.loads((out / "parts.json").read_text())["parts"] if p["id"] == path.stem)
        V = np.asarray(doc["vertices_coords"], float)
        for (a, b), kind in zip(doc["edges_vertices"], doc["edges_assignment"]):
            if kind in "MV":
                along = [c["kind"] for c in record["folds"] if all(_off_line(V[x], *c["points"][:2]) < 1e-4
                                                                    for x in (a, b))]
                assert along and along[0] == {"M": "mountain", "V": "valley"}[kind], f"{path.name}: edge {a}-{b}"
    assert creases >= sum(len(p.folds) for p in u.parts)


def test_every_pattern_file_holds_its_parts_as_laid_out_and_folded(written):
    """pattern-K.fold: the pattern's parts where its flat layout has them, each a component
    that the reader folds by its angles onto the surface, and a folded frame with every part
    on it. Mutation: a part left at its own origin is not where the layout puts it."""
    s, u, out = written
    records = json.loads((out / "parts.json").read_text())["parts"]
    patterns = sorted({r["pattern"] for r in records})
    assert sorted((out / "fold").glob("pattern-*.fold")) == [out / "fold" / f"pattern-{k}.fold" for k in patterns]
    for k in patterns:
        doc = json.loads((out / "fold" / f"pattern-{k}.fold").read_text())
        folded, gap = read_fold(doc, components=True)
        assert gap < 1e-4
        V = np.asarray(doc["vertices_coords"], float)
        part_of = np.asarray(doc["faces_sfs:part"])
        mine = [r for r in records if r["pattern"] == k]
        assert sorted(set(part_of)) == sorted(r["id"] for r in mine)
        sv = np.asarray(doc["vertices_sfs:surfaceVertex"])
        frame = np.asarray(doc["file_frames"][0]["vertices_coords"], float)
        on = sv >= 0
        assert np.linalg.norm(frame[on] - s.vertices[sv[on]], axis=1).max() < 0.1
        for r in mine:
            faces = [f for f, p in zip(doc["faces_vertices"], part_of) if p == r["id"]]
            vs = sorted({v for f in faces for v in f})
            part = json.loads((out / "fold" / f"{r['id']}.fold").read_text())
            shift = np.asarray(r["placement"]["translation"], float)
            assert np.abs(V[vs] - (np.asarray(part["vertices_coords"]) + shift)).max() < 1e-5
            assert not np.allclose(V[vs], part["vertices_coords"]) or not shift.any()
            got = [v for v in vs if sv[v] >= 0]
            dev = np.linalg.norm(_fitted(folded[got], s.vertices[sv[got]]) - s.vertices[sv[got]], axis=1).max()
            assert dev < 0.1
