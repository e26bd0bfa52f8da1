"""The folding simulation (issue 31, item 1): a bar-and-hinge model folded from flat to the
written angles, checked against hand-folded patterns, the parts' own folded frames, a flap
that swings through a wall, and a trial-piece part that needs an order."""

import json
from pathlib import Path

import numpy as np
import pytest

from sfs.unfold.bar_hinge import bar_hinge, hinge_angles, hinge_gradients
from sfs.unfold.files import write_parts_json
from sfs.unfold.fold_files import part_fold
from sfs.unfold.folding import STRAIN_LIMIT, folding_paths
from sfs.unfold.options import UnfoldOptions
from sfs.unfold.unfolding import unfold
from tests.surfaces import saddle

DATA = Path(__file__).resolve().parents[1] / "data"


@pytest.mark.parametrize("seed", range(5))
def test_hinge_gradients_are_the_derivatives_of_the_angles(seed):
    rng = np.random.default_rng(seed)
    X = np.array([[0, 0, 0], [1, 0, 0], [0.3, 0.8, 0], [0.6, -0.7, 0]], float) + rng.normal(0, 0.25, (4, 3))
    H = np.array([[0, 1, 2, 3]])
    g = hinge_gradients(X, H)[0]
    fd = np.zeros((4, 3))
    for i in range(4):
        for j in range(3):
            d = np.zeros((4, 3))
            d[i, j] = 1e-6
            fd[i, j] = (hinge_angles(X + d, H) - hinge_angles(X - d, H))[0] / 2e-6
    assert np.abs(g - fd).max() < 1e-6


def test_a_valley_is_positive():
    # the far triangle rises toward the viewer of the crease pattern (+z): FOLD's valley
    X = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -np.cos(0.3), np.sin(0.3)]])
    assert hinge_angles(X, np.array([[0, 1, 2, 3]]))[0] == pytest.approx(0.3)


def _strip(angles, widths=(100.0, 100.0, 100.0), height=60.0, names=None):
    """A FOLD strip of panels side by side along x, creases between them at ``angles``
    (degrees), with its folded frame folded here by hand (each panel turned about its left
    side by minus the sum of the angles so far, about +y as the strip runs)."""
    xs = np.concatenate([[0.0], np.cumsum(widths)])
    V = [[x, 0.0] for x in xs] + [[x, height] for x in xs]
    n = len(xs)
    faces = [[i, i + 1, n + i + 1, n + i] for i in range(len(widths))]
    edges, kinds, fold = [], [], []
    for i in range(len(widths)):
        edges += [[i, i + 1], [n + i, n + i + 1]]
        kinds += ["B", "B"]
        fold += [0.0, 0.0]
    edges += [[0, n], [n - 1, 2 * n - 1]]
    kinds += ["B", "B"]
    fold += [0.0, 0.0]
    for i, a in enumerate(angles):
        edges.append([i + 1, n + i + 1])
        kinds.append("V" if a > 0 else "M")
        fold.append(a)
    # by hand: walk along x, turning down by each valley (the far panel rises: the strip bends up)
    pts = np.zeros((n, 2))  # (x, z) of the crease lines
    heading = 0.0
    for i, w in enumerate(widths):
        if i:
            heading += np.radians(angles[i - 1])
        pts[i + 1] = pts[i] + w * np.array([np.cos(heading), np.sin(heading)])
    folded = [[p[0], 0.0, p[1]] for p in pts] + [[p[0], height, p[1]] for p in pts]
    return {"file_spec": 1.2, "file_title": "part strip", "frame_classes": ["creasePattern"],
            "vertices_coords": V, "faces_vertices": faces, "edges_vertices": edges, "edges_assignment": kinds,
            "edges_foldAngle": fold, "faces_sfs:region": names or [f"f{i}" for i in range(len(widths))],
            "file_frames": [{"frame_classes": ["foldedForm"], "vertices_coords": folded}]}


def test_a_tree_of_panels_folds_rigidly_to_its_angles():
    doc = _strip([90.0, -60.0])
    [path], [frames] = folding_paths([doc])
    assert path.strain < 1e-6 and path.lag_deg < 1e-2 and path.bend_deg < 1e-2
    assert path.end_mm < 1e-3, "the end is the strip folded by hand"
    assert path.contact_at is None and path.order == ["all creases together"]
    m = bar_hinge([doc])
    crease = m.crease
    assert np.degrees(hinge_angles(frames[-1], m.hinges))[crease] == pytest.approx(m.target[crease] * 180 / np.pi,
                                                                                    abs=1e-2)
    # halfway every crease is at half its angle (a tree folds each crease at its share)
    assert np.degrees(hinge_angles(frames[2], m.hinges))[crease] == pytest.approx([45.0, -30.0], abs=1e-2)
    # mutation: the hand-folded frame with the mountain taken as a valley is not where it ends
    wrong = _strip([90.0, 60.0])
    doc["file_frames"] = wrong["file_frames"]
    [bad], _ = folding_paths([doc])
    assert bad.end_mm > 10


def test_a_flap_swinging_through_a_wall_is_caught():
    # the left panel stands up as a wall; the long right one folds over the middle through it
    doc = _strip([-90.0, 170.0][::-1], widths=(40.0, 100.0, 160.0), names=["wall", "middle", "flap"])
    doc["edges_foldAngle"][-2:] = [90.0, 170.0]
    doc["edges_assignment"][-2:] = ["V", "V"]
    [path], _ = folding_paths([doc], rounds=0)
    assert path.contact_at is not None and 0 < path.contact_at <= 1 and set(path.contact) == {"wall", "flap"}
    assert path.contact_mm > 0.5
    # mutation: the wall folded down instead (a mountain) is out of the flap's way
    doc["edges_foldAngle"][-2] = -90.0
    doc["edges_assignment"][-2] = "M"
    [clear], _ = folding_paths([doc], rounds=0)
    assert clear.contact_at is None


@pytest.fixture(scope="module")
def saddle_folds(tmp_path_factory):
    s = saddle(6, 300.0)
    u = unfold(s, UnfoldOptions(patterns=2, parts=3))
    path = tmp_path_factory.mktemp("parts") / "parts.json"
    write_parts_json(path, u, 3.4)
    return [part_fold(r, s.vertices) for r in json.loads(path.read_text())["parts"]]


def test_every_saddle_part_folds_onto_its_folded_frame(saddle_folds):
    paths, frames = folding_paths(saddle_folds)
    assert len(paths) == 6 and all(p.end_mm < 1e-3 for p in paths)
    assert all(p.strain < STRAIN_LIMIT and p.contact_at is None for p in paths)
    loops = [p for p in paths if p.strain > 1e-9]
    assert loops, "some parts close loops round a vertex: there the creases lag behind their shares"
    # mutation: one crease of a part with a loop off by 5 degrees: the written frame is not reached
    i = next(k for k, p in enumerate(paths) if p.strain > 1e-9)
    doc = json.loads(json.dumps(saddle_folds[i]))
    k = next(j for j, a in enumerate(doc["edges_assignment"]) if a in "MV" and abs(doc["edges_foldAngle"][j]) < 170)
    doc["edges_foldAngle"][k] += 5.0
    [bad], _ = folding_paths([doc], rounds=0)
    assert bad.end_mm > 0.1 or bad.strain > 10 * paths[i].strain


def test_a_part_that_collides_folding_at_once_gets_an_order():
    doc = json.loads((DATA / "piece_P2-2.fold").read_text())
    [at_once], _ = folding_paths([doc], rounds=0)
    assert at_once.contact_at is not None and {c[:-1] for c in at_once.contact} == {"t70", "t113"}
    [path], _ = folding_paths([doc])
    assert path.contact_at is None and path.order[0].startswith("t113 from 0% to 75%")
    assert path.strain <= STRAIN_LIMIT and path.end_mm < 1e-3


def test_the_rigid_trees_and_the_solve_fold_a_tree_alike(saddle_folds, monkeypatch):
    """Two ways to one path: the parts whose faces form a tree folded by composing turns
    (rigid_trees) and by the bar-and-hinge solve agree at every step."""
    import sfs.unfold.folding as folding
    from sfs.unfold.rigid_trees import tree_parts

    m = bar_hinge(saddle_folds)
    trees = tree_parts(m)
    assert trees.any() and not trees.all()
    h = len(m.hinges)
    rigid, _, _, _ = folding.fold_steps(m, np.zeros(h), np.ones(h), 12)
    monkeypatch.setattr(folding, "tree_parts", lambda model: np.zeros(int(model.part.max()) + 1, bool))
    solved, _, _, _ = folding.fold_steps(m, np.zeros(h), np.ones(h), 12)
    on = trees[m.part]
    assert np.abs(rigid[:, on] - solved[:, on]).max() < 0.05
    # mutation: a tree folded with every crease the other way does not agree
    flipped = folding.tree_frames(m, trees, -np.ones((1, h)))[0]
    assert np.abs(flipped[on] - rigid[-1][on]).max() > 10


def test_the_strain_counted_is_that_of_equilibria(saddle_folds, monkeypatch):
    """A state the solver left unsettled is no equilibrium of the steel: solved on from
    there it moves; a settled one stays. Only the settled ones' strain is reported."""
    import sfs.unfold.folding as folding
    from sfs.unfold.bar_hinge import bar_strains, equilibrium
    from sfs.unfold.rigid_trees import tree_parts

    doc = next(d for d in saddle_folds if not tree_parts(bar_hinge([d]))[0])  # a loop of creases: solved
    m = bar_hinge([doc])
    h = len(m.hinges)

    def moved_on(X, theta, target):
        Y, _, _ = equilibrium(m, X, target, theta, 400, 1e-6)
        return np.abs(Y - X).max()

    Xs, thetas, targets, settled = folding.fold_steps(m, np.zeros(h), np.ones(h), 12)
    assert settled.all()
    assert max(moved_on(Xs[k], thetas[k], targets[k]) for k in range(1, 13)) < 0.05
    # mutation: one iteration a step leaves states unsettled, and those move when solved on
    monkeypatch.setattr(folding, "SETTLE", 1)
    Xs, thetas, targets, settled = folding.fold_steps(m, np.zeros(h), np.ones(h), 12)
    loose = [k for k in range(1, 13) if not settled[k, 0]]
    assert loose and max(moved_on(Xs[k], thetas[k], targets[k]) for k in loose) > 1e-2
    [path], _ = folding_paths([doc], rounds=0, steps=12)
    counted = [np.abs(bar_strains(Xs[k], m)).max() for k in range(13) if settled[k, 0]]
    assert path.unsettled == len(loose) and path.strain == pytest.approx(max(counted))


def test_a_part_whose_creases_lock_is_named_stuck():
    from sfs.unfold.folding_files import _summary

    locked = json.loads((DATA / "lattice_P33-4.fold").read_text())
    clear = json.loads((DATA / "piece_P2-2.fold").read_text())
    paths, _ = folding_paths([locked, clear], rounds=0)
    assert paths[0].end_mm > 100 and paths[1].end_mm < 1e-3
    s = _summary(paths)
    assert s.stuck == ["P33-4"] and "P33-4" not in s.reordered and s.together == 0


def _two_panels(surface):
    """One FOLD object of two loose square panels (surface vertex ids ``surface``, 8 of
    them), and their vertices moved so that the second, upright, runs 0.2 mm through the
    first's corner."""
    flat = [[5, 0], [0, 5], [-5, 0], [0, -5], [20, -5], [30, -5], [30, 5], [20, 5]]
    doc = {"vertices_coords": flat, "faces_vertices": [[0, 1, 2, 3], [4, 5, 6, 7]],
           "edges_vertices": [[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4]],
           "edges_assignment": ["B"] * 8, "edges_foldAngle": [0.0] * 8, "faces_sfs:region": ["f1", "f2"],
           "vertices_sfs:surfaceVertex": surface}
    X = np.array([[5, 0, 0], [0, 5, 0], [-5, 0, 0], [0, -5, 0],
                  [4.8, -5, -5], [4.8, 5, -5], [4.8, 5, 5], [4.8, -5, 5]], float)
    return bar_hinge([doc]), X


def test_panels_on_no_common_surface_vertex_may_not_graze():
    """Two panels of a part crossing by 0.2 mm: under the sheet's 0.5 mm, which panels that
    meet at a surface vertex may graze by; on no common surface vertex, a contact. Panels
    whose surface vertices a FOLD file does not give graze as before (mutation: the
    sheet's clearance for every pair)."""
    from sfs.unfold.folding import _contacts

    none = np.zeros(0, np.int64)
    model, X = _two_panels([0, 1, 2, 3, 10, 11, 12, 13])
    hits = _contacts(model, X, none, 0.5)
    assert len(hits) == 1 and 0.1 < hits[0][2] < 0.2
    model, X = _two_panels([0, 1, 2, 3, 10, 11, 0, 13])
    assert not _contacts(model, X, none, 0.5)
    model, X = _two_panels([-1] * 8)
    assert not _contacts(model, X, none, 0.5)


def test_a_large_kit_folds_alike_on_one_process_or_two(saddle_folds, monkeypatch):
    """A large kit's parts are shared out into models of their own, folded on the cores
    there are: each part comes back in its place, and on the same path whatever the number
    of processes (the shares, not the cores, fix it)."""
    import sfs.unfold.folding as folding

    docs = [*saddle_folds, json.loads((DATA / "piece_P2-2.fold").read_text())]  # the last needs an order
    whole, whole_frames = folding_paths(docs, workers=1)
    shared: list[int] = []

    class Counted(folding.ProcessPoolExecutor):
        def submit(self, fn, /, *args, **kwargs):
            shared.append(len(args[0]))
            return super().submit(fn, *args, **kwargs)

    monkeypatch.setattr(folding, "ProcessPoolExecutor", Counted)
    monkeypatch.setattr(folding, "SHARED_FROM", 0)  # this small kit counts as large
    one, one_frames = folding_paths(docs, workers=1)
    assert not shared
    two, two_frames = folding_paths(docs, workers=2)
    assert len(shared) >= 3 and sum(shared[:folding.SHARES]) == len(docs), "both rounds shared out, each part once"
    names = [str(d["file_title"]).removeprefix("part ") for d in docs]
    assert [p.part for p in one] == [p.part for p in two] == [p.part for p in whole] == names
    assert one == two and all(np.array_equal(a, b) for a, b in zip(one_frames, two_frames))
    assert one[-1].order[0].startswith("t113"), "the retry round ran"
    # folded in one model instead, a part settles on a path within the solver's 0.01 mm
    for a, b, fa, fb in zip(whole, one, whole_frames, one_frames):
        assert (a.order, a.contact, a.contact_at) == (b.order, b.contact, b.contact_at)
        assert abs(b.strain - a.strain) < 1e-5 and np.abs(fa - fb).max() < 0.05
