"""Folding every part from the flat sheet to its written angles, and what happens on the way.

The paper's patterns have one degree of freedom: every crease folds at once. Each part's
FOLD crease pattern (:mod:`.fold_files`) is folded in steps by the bar-and-hinge model of
:mod:`.bar_hinge`, each crease pulled toward the same share of its written angle (or, in a
*sequence*, the crease groups one after another: face creases, tucks, flanges). At every
step the panels (the FOLD faces) of a part are tested against each other: two that share
no side and run into each other deeper than the sheet thickness
(:func:`.collisions.penetration_prepared`) meet there — or at all, if they lie on no common
surface vertex (they have no corner to graze at). Pairs that lie stacked in the
folded form (a tuck's halves on the back of a face) are judged by the fold-back's test of
the end state, not here.

A part whose creases all folding at once run two panels into each other is folded again
in each sequence of :data:`SEQUENCES`; the first that clears is the folder's order.
"""

from __future__ import annotations

import os
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context
from typing import Any

import numpy as np

from sfs_base.record import Record
from sfs_base.tol import FLOOR

from .bar_hinge import BarHinge, bar_hinge, bar_strains, equilibrium
from .collisions import APART_MM, candidate_pairs, may_run_into, penetration_prepared, prepare
from .rigid_trees import tree_frames, tree_parts

__all__ = ["FoldingPath", "Plan", "folding_paths", "fold_steps", "plan_windows", "STEPS", "ROUNDS", "RETRIED", "LEAD", "FRAMES",
           "STRAIN_LIMIT", "SHARED_FROM", "SHARES"]

#: steps from flat to folded: a tuck's 180° valley turns 3.75° a step when all fold at
#: once (at 24 steps, 3 of the 56 parts of the 3 x 3 x 1 lattice piece passed as clear
#: met between two of them; 96 steps find no more than 48)
STEPS = 48
#: iterations of the bar-and-hinge model a step, at most, and the step (mm) under which a
#: part has settled: the few that snap through on the way take more, and the states they
#: pass unsettled are no equilibria, so their strain is not counted (it is how many)
SETTLE = 16
SETTLED_MM = 1e-2
#: the fractions of the way at which the parts are pictured
FRAMES = (0.0, 0.25, 0.5, 0.75, 1.0)
#: how many times a part's order is changed to clear a contact, at most
ROUNDS = 1
#: the share of the kit's panels folded again in a round, at most (the parts meeting
#: deepest first): a retry folds the whole part again (on the 3,308-face kit, retrying
#: every part that met took longer than the first folding and cleared 5 of 296)
RETRIED = 0.25
#: a folding order: the crease units (a tuck "t12", a seam's flange "s7", the creases
#: between faces "faces") that do not fold over the whole way, each with the fractions of
#: the way at which it starts and ends; the rest fold from 0 to 1, all together
Plan = tuple[tuple[str, float, float], ...]
TOGETHER: Plan = ()
#: how far a unit moved ahead of the others closes before them (or behind, starts after)
LEAD = 0.25
#: the largest bar strain a change of order may bring: 0.5 mm stainless (304) yields at
#: about 215 MPa / 193 GPa
STRAIN_LIMIT = 1.1e-3
#: panels from which a kit's parts are shared out into SHARES models, folded on as many
#: cores as there are (starting a worker costs about a second). The shares, not the cores,
#: fix the result: a part folds on its own, but the solver settles it only to SETTLED_MM,
#: on a path that roundoff in factoring a larger or smaller system can change (on the
#: 3,308-face kit, 5 of 818 parts' first contacts moved between one model and two)
SHARED_FROM = 4000
SHARES = 2


@dataclass(frozen=True)
class FoldingPath(Record):
    """How one part folds from flat to its written angles in the bar-and-hinge model.

    order: the stages, each what is folded together ("all creases" at once, "t12" a tuck,
    "s7" a seam's flange, "faces" the creases between faces, "the rest"); strain: the
    largest bar strain in the settled states on the way (as are the next two); bend_deg:
    the largest bend of a panel across a diagonal; lag_deg: the largest lag of a crease
    behind its share; end_mm: the end from the written folded form (after the best rigid
    fit); contact_at: the first fraction of the way at which two panels run into each
    other deeper than the sheet (None: none do), contact the two regions and contact_mm
    how deep (1.0: they cross in the folded form);
    stacked: panel pairs lying on each other in one plane in the folded form (judged by
    the fold-back's test of the end state, not here); unsettled: steps at which the part had
    not settled into equilibrium (snapping through; their strain is not counted).
    """

    part: str
    order: list[str]
    strain: float
    bend_deg: float
    lag_deg: float
    end_mm: float
    contact_at: float | None = None
    contact: list[str] = field(default_factory=list)
    contact_mm: float = 0.0
    stacked: int = 0
    unsettled: int = 0


def plan_windows(plan: Plan, units: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(h,) the fraction of the way at which each crease of these units starts and ends
    folding."""
    moved = {u: (t0, t1) for u, t0, t1 in plan}
    w = np.array([moved.get(u, (0.0, 1.0)) for u in units], float).reshape(-1, 2)
    return w[:, 0], w[:, 1]


def fold_steps(model: BarHinge, start: np.ndarray, end: np.ndarray, steps: int = STEPS
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The vertices (steps + 1, n, 3) from flat to folded, each crease turning between the
    fractions ``start`` and ``end`` (h,); the hinge angles and their targets (steps + 1, h);
    whether each part settled into equilibrium at each step (steps + 1, parts). Parts whose
    faces form a tree are folded rigidly (:mod:`.rigid_trees`), the others solved
    (:func:`.bar_hinge.equilibrium`, at most SETTLE iterations a step)."""
    shares = np.clip((np.arange(steps + 1)[:, None] / steps - start) / (end - start), 0.0, 1.0)
    trees = tree_parts(model)
    rigid = tree_frames(model, trees, shares)
    on_tree = trees[model.part][:, None]
    X = model.flat.copy()
    theta = np.zeros(len(model.hinges))
    Xs, thetas, targets = [X], [theta], [theta]
    settled = [np.ones(int(model.part.max()) + 1, bool)]
    for k in range(1, steps + 1):
        target = shares[k] * model.target
        # on along the way so far: a parabola through the last three forms starts closer to
        # the next than a line (the way curves), so fewer parts need a second iteration
        guess = _predicted(Xs, model.part)
        guess = np.where(on_tree, rigid[k], guess)
        last = k == steps  # the written form is an equilibrium: reached to the micrometre
        tolerance = 1e-4 if last else SETTLED_MM
        X, theta, moving = equilibrium(model, guess, target, theta, 400 if last else SETTLE, tolerance, held=trees)
        settled.append(moving <= tolerance)
        Xs.append(X)
        thetas.append(theta)
        targets.append(target)
    return np.stack(Xs), np.stack(thetas), np.stack(targets), np.stack(settled)


def _predicted(Xs: list[np.ndarray], part: np.ndarray) -> np.ndarray:
    """The next form (n, 3) from the forms so far (each (n, 3)): on along a parabola through
    the last three where a part's way bends smoothly (the bend under half its last step),
    else along a line (a part snapping through has no smooth way to follow)."""
    if len(Xs) < 3:
        return 2 * Xs[-1] - Xs[-2] if len(Xs) == 2 else Xs[-1]
    step, bend = Xs[-1] - Xs[-2], Xs[-1] - 2 * Xs[-2] + Xs[-3]
    parts = int(part.max()) + 1
    s, b = np.zeros(parts), np.zeros(parts)
    np.maximum.at(s, part, np.abs(step).max(axis=1))
    np.maximum.at(b, part, np.abs(bend).max(axis=1))
    smooth = (b < 0.5 * s)[part][:, None]
    return Xs[-1] + step + np.where(smooth, bend, 0.0)


def _adjacent(model: BarHinge) -> set[tuple[int, int]]:
    """Pairs of faces (i < j) that share a side."""
    by_side: dict[tuple[int, int], list[int]] = {}
    for fi, f in enumerate(model.faces):
        for a, b in zip(f.tolist(), np.roll(f, -1).tolist()):
            by_side.setdefault((min(a, b), max(a, b)), []).append(fi)
    return {(min(fs), max(fs)) for fs in by_side.values() if len(fs) == 2}


def _contacts(model: BarHinge, X: np.ndarray, skip: np.ndarray, clearance: float) -> list[tuple[int, int, float]]:
    """(i, j, depth) for every two faces (i < j) of one part, not in ``skip`` (sorted keys
    i · faces + j), that run into each other deeper than ``clearance`` at vertices X (n, 3).
    The planes of all faces at once; the exact test for the pairs that may run in."""
    # each part well away from the others (their flat frames overlap): the pairs are within parts
    X = X + (model.part * (np.ptp(X, axis=0).max() + 10 * clearance + 1.0))[:, None] * np.array([1.0, 0.0, 0.0])
    C = X[model.corners]  # (f, w, 3), the last corner repeated
    Nn = np.cross(C, np.roll(C, -1, axis=1)).sum(axis=1)  # Newell: the repeats add nothing
    norm = np.linalg.norm(Nn, axis=1)
    ok = norm > FLOOR
    N = Nn / np.where(ok, norm, 1.0)[:, None]
    sizes = np.array([len(f) for f in model.faces])
    centre = C.sum(axis=1) - (model.corners.shape[1] - sizes)[:, None] * C[:, -1]
    D = np.einsum("fj,fj->f", N, centre / sizes[:, None])
    lo, hi = C.min(axis=1) - clearance, C.max(axis=1) + clearance
    pairs = candidate_pairs(lo, hi, np.ones(len(C), bool), C, N, D)
    a, b = np.minimum(pairs[:, 0], pairs[:, 1]), np.maximum(pairs[:, 0], pairs[:, 1])
    keep = (model.face_part[a] == model.face_part[b]) & ok[a] & ok[b] & ~np.isin(a * len(C) + b, skip)
    a, b = a[keep], b[keep]
    # panels on no common surface vertex may not graze at all (collisions.APART_MM); a panel
    # whose surface vertices are unknown (a FOLD file of another tool's) grazes as before
    S = model.surface[model.corners]  # (f, w)
    known = (S >= 0).any(axis=1)
    common = ((S[a][:, :, None] == S[b][:, None, :]) & (S[a][:, :, None] >= 0)).any(axis=(1, 2))
    limit = np.where(known[a] & known[b] & ~common, APART_MM, clearance)
    keep = may_run_into(C[a], N[a], D[a], C[b], N[b], D[b], limit)
    out = []
    for i, j, lim in zip(a[keep].tolist(), b[keep].tolist(), limit[keep].tolist()):
        p, q = prepare(X[model.faces[i]]), prepare(X[model.faces[j]])
        if p is None or q is None:
            continue
        depth = penetration_prepared(p, q, above=lim)
        if depth > lim:
            out.append((i, j, depth))
    return out


#: mm: panels whose corners all lie this close to each other's planes lie on each other
STACKED_MM = 0.05


def _lie_on(P: np.ndarray, Q: np.ndarray) -> bool:
    """Do planar polygons P and Q (k, 3) lie in one plane (stacked, as a tuck's halves on
    the back of a face)?"""
    p, q = prepare(P), prepare(Q)
    if p is None or q is None:
        return False
    return bool(np.abs(P @ np.asarray(q[1]) - q[2]).max() < STACKED_MM
                and np.abs(Q @ np.asarray(p[1]) - p[2]).max() < STACKED_MM)


def _fit_gap(P: np.ndarray, Q: np.ndarray) -> float:
    """Largest distance between points P and Q (k, 3) after the best rigid motion of P."""
    Pc, Qc = P - P.mean(axis=0), Q - Q.mean(axis=0)
    U, _, Vt = np.linalg.svd(Pc.T @ Qc)
    R = U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))]) @ Vt
    return float(np.linalg.norm(Pc @ R - Qc, axis=1).max())


def _order(plan: Plan) -> list[str]:
    """The folding order in words: each unit moved, then the rest."""
    moved = [f"{u} from {t0:.0%} to {t1:.0%} of the way" for u, t0, t1 in plan]
    return [*moved, "the rest together"] if moved else ["all creases together"]


def _paths(model: BarHinge, names: list[str], plans: list[Plan], thickness: float, steps: int
           ) -> list[tuple[FoldingPath, np.ndarray]]:
    """Every part of ``model`` folded by its plan, and its vertices (len(FRAMES), n, 3) at
    the FRAMES."""
    hinge_part = model.part[model.hinges[:, 0]]
    start, end = np.zeros(len(model.hinges)), np.ones(len(model.hinges))
    for p, plan in enumerate(plans):
        on = np.flatnonzero(hinge_part == p)
        start[on], end[on] = plan_windows(plan, [model.unit[h] for h in on])
    Xs, thetas, targets, settled = fold_steps(model, start, end, steps)
    adjacent = _adjacent(model)
    nf = len(model.faces)
    at_end = _contacts(model, Xs[-1], np.array(sorted(a * nf + b for a, b in adjacent), np.int64), thickness)
    stacked = {(a, b) for a, b, _ in at_end if _lie_on(Xs[-1][model.faces[a]], Xs[-1][model.faces[b]])}
    skip = np.array(sorted(a * nf + b for a, b in adjacent | stacked), np.int64)
    first: dict[int, tuple[float, int, int, float]] = {}
    for k in range(1, steps + 1):
        for a, b, depth in (_contacts(model, Xs[k], skip, thickness) if k < steps else
                            [c for c in at_end if c[:2] not in stacked]):
            p = int(model.face_part[a])
            if p not in first or (first[p][0] == k / steps and depth > first[p][3]):
                first[p] = (k / steps, a, b, depth)
    bar_part = model.part[model.bars[:, 0]]
    strain = np.where(settled[:, bar_part], np.abs(np.stack([bar_strains(X, model) for X in Xs])), 0.0)
    lag = np.where(settled[:, hinge_part], np.degrees(np.abs(thetas - targets)), 0.0)
    out = []
    shown = Xs[np.round(np.asarray(FRAMES) * steps).astype(int)]
    for p, name in enumerate(names):
        vs, bs, hs = model.part == p, bar_part == p, hinge_part == p
        folded = model.folded[vs]
        hit = first.get(p)
        out.append((FoldingPath(
            part=name, order=_order(plans[p]),
            strain=float(strain[:, bs].max(initial=0.0)),
            bend_deg=float(lag[:, hs & ~model.crease].max(initial=0.0)),
            lag_deg=float(lag[:, hs & model.crease].max(initial=0.0)),
            end_mm=_fit_gap(Xs[-1][vs], folded) if np.isfinite(folded).all() else float("nan"),
            contact_at=None if hit is None else hit[0],
            contact=[] if hit is None else [model.face_name[hit[1]], model.face_name[hit[2]]],
            contact_mm=0.0 if hit is None else hit[3],
            stacked=sum(1 for a, _ in stacked if model.face_part[a] == p),
            unsettled=int((~settled[:, p]).sum())), shown[:, vs]))
    return out


def _unit_of(region: str) -> str:
    """The crease unit that moves a region: its tuck, its flange, or the faces' creases."""
    if region.startswith("t") and region[-1:] in ("f", "g"):
        return region[:-1]
    if region.startswith("s") and ":" in region:
        return region.partition(":")[0]
    return "faces"


def _moved(plan: Plan, unit: str, ahead: bool) -> Plan:
    """``plan`` with ``unit`` closing LEAD ahead of the rest, or starting LEAD behind."""
    kept = tuple(m for m in plan if m[0] != unit)
    return (*kept, (unit, 0.0, 1.0 - LEAD) if ahead else (unit, LEAD, 1.0))


def _paths_of(folds: list[dict[str, Any]], names: list[str], plans: list[Plan], thickness: float, steps: int
              ) -> list[tuple[FoldingPath, np.ndarray]]:
    """:func:`_paths` of these parts, in one model (what a worker runs)."""
    return _paths(bar_hinge(folds), names, plans, thickness, steps)


def _shares(weights: list[int], n: int) -> list[list[int]]:
    """Indices 0 .. len(weights) − 1 dealt into at most n lists of about equal weight, the
    heaviest first, each to the lightest list so far."""
    shares: list[list[int]] = [[] for _ in range(min(n, len(weights)))]
    load = [0] * len(shares)
    for i in sorted(range(len(weights)), key=lambda i: -weights[i]):
        k = load.index(min(load))
        shares[k].append(i)
        load[k] += weights[i]
    return [sorted(s) for s in shares if s]


def _folded(pool: Executor | None, folds: list[dict[str, Any]], names: list[str], plans: list[Plan],
            thickness: float, steps: int) -> list[tuple[FoldingPath, np.ndarray]]:
    """The parts folded by their plans: in one model, or from SHARED_FROM panels in SHARES,
    on ``pool`` if there is one."""
    weights = [len(d["faces_vertices"]) for d in folds]
    shares = _shares(weights, SHARES if sum(weights) >= SHARED_FROM else 1)
    args = [([folds[i] for i in s], [names[i] for i in s], [plans[i] for i in s], thickness, steps) for s in shares]
    if pool is None or len(shares) == 1:
        results = [_paths_of(*a) for a in args]
    else:
        results = [job.result() for job in [pool.submit(_paths_of, *a) for a in args]]
    out: list[tuple[FoldingPath, np.ndarray] | None] = [None] * len(folds)
    for s, paths in zip(shares, results):
        for i, result in zip(s, paths):
            out[i] = result
    return [r for r in out if r is not None]


def folding_paths(folds: list[dict[str, Any]], thickness: float = 0.5, steps: int = STEPS,
                  rounds: int = ROUNDS, workers: int | None = None) -> tuple[list[FoldingPath], list[np.ndarray]]:
    """Fold every FOLD crease pattern (one per part) with all its creases at once; a part
    whose panels run into each other is folded again with one of the two units that met
    (a tuck, a flange, the faces' creases) LEAD ahead of the rest, keeping the
    change that clears it or puts the contact furthest along the way without straining
    the steel past STRAIN_LIMIT (or past what folding at once does), up to ``rounds``
    changes, retrying at most RETRIED of the kit's panels a round.

    Every part of a round is folded in one model (:func:`.bar_hinge.bar_hinge`), or, from
    SHARED_FROM panels, in SHARES, on ``workers`` processes (default: every core; the
    paths do not depend on it). Returns
    the paths and each part's vertices (len(FRAMES), n, 3) at the FRAMES along its path,
    numbered as its FOLD file's."""
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    if min(workers, SHARES) <= 1 or sum(len(d["faces_vertices"]) for d in folds) < SHARED_FROM:
        return _folding_paths(None, folds, thickness, steps, rounds)
    # spawned, not forked: a fork copies the caller's threads' locks (the shop console's)
    with ProcessPoolExecutor(min(workers, SHARES), mp_context=get_context("spawn")) as pool:
        return _folding_paths(pool, folds, thickness, steps, rounds)


def _folding_paths(pool: Executor | None, folds: list[dict[str, Any]], thickness: float, steps: int, rounds: int
                   ) -> tuple[list[FoldingPath], list[np.ndarray]]:
    names = [str(d.get("file_title", i)).removeprefix("part ") for i, d in enumerate(folds)]
    plans: list[Plan] = [TOGETHER] * len(folds)
    first = _folded(pool, folds, names, plans, thickness, steps)
    best, frames = [p for p, _ in first], [f for _, f in first]
    at_once = list(best)
    todo = [i for i, p in enumerate(best) if p.contact_at is not None]
    for _ in range(rounds):
        if not todo:
            break
        tries: list[tuple[int, Plan]] = []
        budget = RETRIED * sum(len(d["faces_vertices"]) for d in folds)
        for i in sorted(todo, key=lambda i: -best[i].contact_mm):
            units = dict.fromkeys(_unit_of(r) for r in best[i].contact)
            budget -= len(units) * len(folds[i]["faces_vertices"])
            if budget < 0 and tries:
                break
            tries += [(i, _moved(plans[i], u, True)) for u in units]
        paths = _folded(pool, [folds[i] for i, _ in tries], [names[i] for i, _ in tries],
                        [plan for _, plan in tries], thickness, steps)
        improved: set[int] = set()
        for (i, plan), (path, shown) in zip(tries, paths):
            now = best[i].contact_at
            bearable = path.strain <= max(STRAIN_LIMIT, at_once[i].strain)
            if now is not None and bearable and (path.contact_at is None or path.contact_at > now):
                best[i], plans[i], frames[i] = path, plan, shown
                improved.add(i)
        todo = [i for i in improved if best[i].contact_at is not None]
    return best, frames
