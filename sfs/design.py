"""The design step as one pure function: force diagram → shellular surface(s) and a report.

``design`` runs tetrahedralisation, the labyrinth solutions asked for, the exact
reciprocal, the surface, optional anticlastic subdivision and Catmull–Clark smoothing,
and collects every count and check with timings (:class:`DesignReport`). Writing it to
disk is :mod:`sfs.design_files`.
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, fields
from typing import Any, Callable, Mapping, TypeVar, cast

import numpy as np

from sfs_base.errors import GeometryError
from sfs_base.record import Record

from .complex import tet_adjacency
from .force import ForceDiagram
from .labyrinth import Labyrinths, labyrinth_edges, labyrinths
from .reciprocal import FormChecks, FormDiagram, form_checks, reciprocal
from .subdivision import anticlastic_subdivision, catmull_clark
from .surface import Surface, SurfaceReport, shellular_surface, surface_report
from .tet_checks import TetChecks, check_tet_complex
from .tets import TetComplex, TetMethod, tetrahedralise

__all__ = ["DesignOptions", "Solution", "Design", "design", "DesignReport", "SolutionReport", "ForceReport",
           "TetReport", "LabyrinthReport", "ReciprocalReport", "SingularTet", "form_problem"]

Progress = Callable[[str], None]
T = TypeVar("T")

#: the most a solution's nodes may be out of equilibrium (relative) and still be built
EQUILIBRIUM = 1e-6


@dataclass(frozen=True)
class DesignOptions:
    """Options of the design step (see ``sfs-cam design --help``)."""

    method: str = "auto"  # auto: the paper's fan where it makes a funicular form, else barycentric
    apex: str | Mapping[int, int] = "lowest"
    splits: tuple[int, ...] = (0,)
    seed_tet: int = 0
    patch: float = 1.0
    weights: str = "even"
    subdivide: tuple[int, int] | None = None
    smooth: int = 1
    boundary_length: float | None = None
    size: float | None = None


@dataclass(frozen=True)
class ForceReport(Record):
    """Counts of the force diagram (V, E, F, C), its diagonal, repairs made on loading."""

    V: int
    E: int
    F: int
    C: int
    diagonal: float
    repairs: list[str]
    loads: int
    supports: int
    units: str = ""  # as the input said ("" when it did not)


@dataclass(frozen=True)
class TetReport(Record):
    """The tetrahedralisation: method, tet count and :class:`~sfs.tet_checks.TetChecks`."""

    method: str
    count: int
    min_tet_quality: float
    volume: float
    volume_error: float | None
    why: str = ""  # with --tets auto: why the fan was not taken ("" when it was)


@dataclass(frozen=True)
class SingularTet(Record):
    """A singular tet found by the labyrinth march, with its monochrome triangles."""

    tet: int
    cell: int
    monochrome_triangles: list[list[int]]
    odd_edges: list[dict[str, Any]]


@dataclass(frozen=True)
class LabyrinthReport(Record):
    """A labyrinth solution: A/B edge counts, singular tets and how they were resolved."""

    A_edges: int
    B_edges: int
    singular_tets: int
    singular_cells: list[int]
    singular: list[SingularTet]  # the first 200
    resolution_added_vertices: int
    tets_after_resolution: int
    all_tets_2_2: bool


@dataclass(frozen=True)
class ReciprocalReport(FormChecks):
    """The form diagram's checks (:class:`~sfs.reciprocal.FormChecks`), margin, and how its
    weights were found (the fields of :class:`~sfs.reciprocal.WeightsInfo`), flat."""

    margin: float
    patch: float
    setup_s: float
    weights_s: float
    weights_used: str
    evenness: float
    negative_member_faces: list[list[int]]  # the first 200


def form_problem(rec: ReciprocalReport, split: int) -> str | None:
    """Why a solution's form diagram is not a funicular form, or None: members of the other
    sign (the form folds over itself, as the fan tetrahedralisation can do on irregular
    cells), or nodes out of equilibrium."""
    why = []
    if rec.negative_members:
        why.append(f"{rec.negative_members} of {rec.members} members have the other sign")
    if rec.equilibrium > EQUILIBRIUM:
        why.append(f"its nodes are out of equilibrium by {rec.equilibrium:.2g}")
    if not why:
        return None
    return (f"the form diagram of labyrinth {split} is not a funicular form: " + " and ".join(why) +
            "; --tets barycentric (never folds) or another --apex usually mends it")


def solution_problem(sol: "SolutionReport") -> str | None:
    """Why a solution is no result, or None: its form is not funicular (:func:`form_problem`)
    or its surface is not a 2-manifold (cells meeting at a T-junction do that)."""
    why = form_problem(sol.reciprocal, sol.split)
    if why or sol.surface.manifold:
        return why
    srf = sol.surface
    return (f"the surface of labyrinth {sol.split} is not a 2-manifold ({srf.nonmanifold_edges} edges on more "
            f"than two faces, {srf.nonmanifold_vertices} vertices where faces meet at a point): do cells of the "
            "force diagram meet at a T-junction, a face of one against part of a face of another?")


@dataclass(frozen=True)
class SolutionReport(Record):
    """Everything measured on one labyrinth solution, stage by stage."""

    split: int
    seed_tet: int
    labyrinths: LabyrinthReport
    complex: dict[str, Any]
    reciprocal: ReciprocalReport
    surface: SurfaceReport
    smooth: SurfaceReport | None
    timings_s: dict[str, float]


@dataclass(frozen=True)
class DesignReport(Record):
    """The design step's ``report.json``."""

    force_diagram: ForceReport
    tets: TetReport
    options: dict[str, Any]
    timings_s: dict[str, float]
    solutions: list[SolutionReport]


@dataclass(frozen=True)
class Solution:
    """One labyrinth solution carried through to its surfaces."""

    split: int
    labyrinths: Labyrinths
    complex: TetComplex  # the complex the form diagram is dual to (subdivided if asked)
    colours: np.ndarray  # (n,) int8 vertex colours on ``complex``
    form: FormDiagram
    surface: Surface
    smooth: Surface | None
    report: SolutionReport


@dataclass(frozen=True)
class Design:
    """The design step's result: the force diagram, its tets and the solutions asked for."""

    force: ForceDiagram
    tets: TetComplex
    solutions: tuple[Solution, ...]
    report: DesignReport


def _timed(progress: Progress | None, timings: dict[str, float], name: str, fn: Callable[[], T]) -> T:
    if progress:
        progress(name)
    t0 = time.perf_counter()
    out = fn()
    timings[name] = round(time.perf_counter() - t0, 4)
    return out


def _flat(record: Record) -> dict[str, Any]:
    return {f.name: getattr(record, f.name) for f in fields(record)}  # type: ignore[arg-type]


def _designed(force: ForceDiagram, method: str, options: DesignOptions, progress: Progress | None,
              timings: dict[str, float]) -> tuple[TetComplex, TetChecks, list[Solution]]:
    """The tets by ``method``, their checks, and the solutions asked for."""
    m = cast(TetMethod, method)  # tetrahedralise refuses a method it does not know
    tc = _timed(progress, timings, "tetrahedralise", lambda: tetrahedralise(force, m, options.apex))
    checks = _timed(progress, timings, "tet checks", lambda: check_tet_complex(tc, force))
    forms: dict[bytes, tuple] = {}  # splits that give the same complex share its reciprocal
    return tc, checks, [_solution(force, tc, split, options, progress, forms) for split in options.splits]


def design(force: ForceDiagram, options: DesignOptions = DesignOptions(),
           progress: Progress | None = None) -> Design:
    """Run the design step on a validated force diagram."""
    timings: dict[str, float] = {}
    why = ""
    if options.method == "auto":  # the paper's fan, unless it cannot make a funicular form here
        try:
            tc, checks, solutions = _designed(force, "fan", options, progress, timings)
            why = next((p for p in (form_problem(s.report.reciprocal, s.split) for s in solutions) if p), "")
        except GeometryError as exc:
            why = str(exc)
        if why:
            if progress:
                progress("the fan does not make a funicular form: tetrahedralising barycentrically")
            tc, checks, solutions = _designed(force, "barycentric", options, progress, timings)
    else:
        tc, checks, solutions = _designed(force, options.method, options, progress, timings)
    o = options
    report = DesignReport(
        force_diagram=ForceReport(**force.topology_counts(), diagonal=force.diagonal, repairs=list(force.repairs),
                                  loads=len(force.loads), supports=len(force.supports), units=force.units),
        tets=TetReport(method=tc.method, count=tc.n_tets, **_flat(checks), why=why),
        options={"method": o.method, "apex": o.apex if isinstance(o.apex, str) else "per cell",
                 "splits": list(o.splits), "patch": o.patch, "weights": o.weights,
                 "subdivide": list(o.subdivide) if o.subdivide else None,
                 "smooth": o.smooth, "boundary_length": o.boundary_length, "size": o.size},
        timings_s=timings,
        solutions=[s.report for s in solutions])
    return Design(force, tc, tuple(solutions), report)


def _labyrinth_report(lab: Labyrinths, cx: TetComplex, cols: np.ndarray) -> LabyrinthReport:
    la, lb = labyrinth_edges(lab.complex.tets, lab.colours)
    return LabyrinthReport(
        A_edges=int(len(la)), B_edges=int(len(lb)), singular_tets=len(lab.singular),
        singular_cells=lab.singular_cells,
        singular=[SingularTet(s.tet, s.cell, [list(f) for f in s.monochrome],
                              [{"edge": [a, b], "tets": k} for a, b, k in s.odd_edges]) for s in lab.singular[:200]],
        resolution_added_vertices=lab.added_vertices, tets_after_resolution=lab.complex.n_tets,
        all_tets_2_2=bool(np.all(cols[cx.tets].sum(axis=1) == 2)))


def _solution(force: ForceDiagram, tc: TetComplex, split: int, o: DesignOptions,
              progress: Progress | None, forms: dict[bytes, tuple] | None = None) -> Solution:
    t: dict[str, float] = {}
    lab = _timed(progress, t, f"labyrinths {split}", lambda: labyrinths(tc, split=split, seed_tet=o.seed_tet))
    cx, cols = lab.complex, lab.colours
    if lab.singular:
        _timed(progress, t, "tet checks", lambda: check_tet_complex(cx, force))
    if o.subdivide:
        n, m = o.subdivide
        cx, cols = _timed(progress, t, "anticlastic subdivision", lambda: anticlastic_subdivision(cx, cols, n, m))
    adj = tet_adjacency(cx.tets)
    # the reciprocal depends on the complex alone, not on the colours: the barycentric
    # complex is the same for all three splits, and its weights are solved once
    key = hashlib.sha1(b"".join(np.ascontiguousarray(x).tobytes() for x in (cx.vertices, cx.tets, cx.tet_cell))).digest()
    if forms is not None and key in forms:
        form, weights = forms[key]
    else:
        form, weights = _timed(progress, t, "reciprocal", lambda: reciprocal(cx, o.patch, o.size, o.weights, adj))
        if forms is not None:
            forms[key] = form, weights
    checks = _timed(progress, t, "form checks", lambda: form_checks(form, cx))
    surf = _timed(progress, t, "surface", lambda: shellular_surface(cx, cols, form, o.boundary_length, adj))
    surf_report = _timed(progress, t, "surface checks", lambda: surface_report(surf))
    smooth = None
    if o.smooth > 0 and surf_report.manifold:  # a non-manifold surface is no result (solution_problem says why)
        smooth, _ = _timed(progress, t, "catmull-clark", lambda: catmull_clark(surf, o.smooth))
    report = SolutionReport(
        split=split, seed_tet=o.seed_tet, labyrinths=_labyrinth_report(lab, cx, cols),
        complex={"tets": cx.n_tets, "vertices": int(len(cx.vertices)), "method": cx.method},
        reciprocal=ReciprocalReport(margin=form.margin, patch=form.patch, **_flat(checks), **_flat(weights),
                                    negative_member_faces=form.edge_faces[form.negative_members[:200]].tolist()),
        surface=surf_report,
        smooth=_timed(progress, t, "smooth surface checks", lambda: surface_report(smooth)) if smooth is not None else None,
        timings_s=t)
    return Solution(split, lab, cx, cols, form, surf, smooth, report)
