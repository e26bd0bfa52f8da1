"""Every stage's own checks, asserted on the files a ``sfs-cam run`` left in OUTDIR.

Each check reads what the next stage (or the user) reads — the OBJ, parts.json, the sheet
DXF and G-code — rather than trusting the reports alone.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cam.job import JobSummary
from drivers.gcode_lines import moves as gcode_moves
from drivers.gcode_lines import read_program, split_program, words
from drivers.gcode_state import ParserState, execute_block
from sfs.design import DesignReport, SolutionReport
from sfs.unfold.unfolding import UnfoldReport
from sfs_cam.report import StreamResult


def _json(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


def check_design(out: Path) -> SolutionReport:
    from sfs.io import read_obj_surface
    from sfs.surface import surface_report

    sol = DesignReport.from_json(_json(out / "design" / "report.json")).solutions[0]
    assert sol.reciprocal.max_angle_deg < 1e-6  # exact reciprocal: members ⟂ force faces
    assert sol.reciprocal.negative_members == 0
    srf = sol.surface
    assert srf.manifold and srf.orientable and srf.odd_interior_faces == 0
    assert srf.anticlastic_vertices == srf.interior_vertices  # every interior vertex a saddle
    # the surface file itself, re-read and re-checked
    again = surface_report(read_obj_surface(out / "design" / "surface.obj"))
    for key in ("V", "E", "F", "chi", "boundary_loops"):
        assert getattr(again, key) == getattr(srf, key), key
    assert again.manifold and again.max_planarity < 1e-6
    for name in ("surface_smooth.obj", "labyrinths.png", "view-0.png"):
        assert (out / "design" / name).stat().st_size > 0
    return sol


def check_unfold(out: Path) -> UnfoldReport:
    from cam.parts import read_parts

    rep = UnfoldReport.from_json(_json(out / "unfold" / "report.json"))
    # the parts.json a user gets, folded back onto the surface.obj a user gets
    from sfs.io import read_obj_surface
    from sfs.unfold.foldback import fold_back

    again = fold_back(_json(out / "unfold" / "parts.json")["parts"],
                      read_obj_surface(out / "design" / "surface.obj").vertices)
    assert again.worst_mm < 1e-3 and again.hole_pairs > 0 and again.faces == rep.faces
    assert rep.fold_back is not None and rep.fold_back.worst_mm < 1e-3
    import trimesh

    glb = trimesh.load(out / "unfold" / "folded.glb")  # what a viewer opens: one node per part
    assert sorted(glb.geometry) == sorted(p["id"] for p in _json(out / "unfold" / "parts.json")["parts"])
    assert all(p.fits for p in rep.patterns)
    w, h = rep.max_size_mm
    assert all(min(p.size_mm) <= min(w, h) + 1e-6 and max(p.size_mm) <= max(w, h) + 1e-6 for p in rep.patterns)
    parts = read_parts(out / "unfold" / "parts.json")  # what 'sfs-cam nest' reads
    assert len(parts) == len(rep.parts) and len({p.id for p in parts}) == len(parts)
    for p in parts:
        assert (out / "unfold" / "dxf" / f"{p.id}.dxf").is_file() and (out / "unfold" / "svg" / f"{p.id}.svg").is_file()
    return rep


def _outlines_from_dxf(path: Path) -> list:
    import ezdxf
    from shapely.geometry import Polygon

    doc = ezdxf.readfile(path)
    polys = [Polygon([(x, y) for x, y, *_ in e.get_points()]) for e in doc.modelspace().query("LWPOLYLINE[layer=='CUT']")
             if e.closed]
    # nesting depth: an outline lies inside an even number of cut contours (none, or a host's
    # outline and cut-out when nested part-in-part), a cut-out inside an odd number
    depth = [sum(q.contains(p) for q in polys if q is not p) for p in polys]
    return [p for p, d in zip(polys, depth) if d % 2 == 0]


def check_nest(out: Path, part_ids: list[str]) -> JobSummary:
    summary = JobSummary.from_json(_json(out / "nest" / "summary.json"))
    placed = sorted(pid for s in summary.per_sheet for pid in s.parts)
    assert placed == sorted(part_ids)  # every part exactly once
    sw, sh = summary.sheet_mm
    for s in summary.per_sheet:
        stem = out / "nest" / f"sheet-{s.sheet:02d}"
        outlines = _outlines_from_dxf(stem.with_suffix(".dxf"))
        assert len(outlines) == len(s.parts)
        for i, a in enumerate(outlines):
            x0, y0, x1, y1 = a.bounds
            assert x0 >= 0 and y0 >= 0 and x1 <= sw and y1 <= sh
            for b in outlines[i + 1:]:
                assert a.boundary.distance(b.boundary) > 1.0  # parts never touch (the gap less two half kerfs)
        lines = split_program(stem.with_suffix(".gcode").read_text(encoding="ascii"))
        program = read_program(lines)  # what 'sfs-cam send' accepts
        assert all(len(line) <= 79 for line in lines)
        moves = gcode_moves(lines)
        assert all(m.power == 0 for m in moves if m.rapid)  # laser off on every travel
        st = ParserState()
        for cmd in program.commands:  # ... even on a controller whose G0 would fire ($32=0)
            st, _ = execute_block(st, words(cmd) or [])
            assert not cmd.startswith("G0") or st.s == 0, cmd
        cut = sum(float(np.hypot(*np.subtract(m.end, m.start))) for m in moves if m.power > 0)
        side = _json(stem.with_suffix(".json"))
        assert abs(cut - side["cut_length_mm"]) < 1e-3 * side["cut_length_mm"]
        ends = np.array([m.end for m in moves])
        assert ends.min() >= -1e-6 and ends[:, 0].max() <= sw + 1e-6 and ends[:, 1].max() <= sh + 1e-6
    return summary


def check_stream(out: Path, sheets: int) -> None:
    res = StreamResult.from_json(_json(out / "stream" / "result.json"))
    assert len(res.sheets) == sheets and all(s.ok for s in res.sheets)
    for s in res.sheets:
        lines = (out / "nest" / f"sheet-{s.sheet:02d}.gcode").read_text(encoding="ascii").splitlines()
        sent = [ln for ln in lines if ln.split(";", 1)[0].strip()]
        assert s.lines == len(sent)  # every line that carries a command was acknowledged


def check_pipeline(out: Path) -> tuple[SolutionReport, UnfoldReport, JobSummary]:
    sol = check_design(out)
    rep = check_unfold(out)
    ids = [p["id"] for p in _json(out / "unfold" / "parts.json")["parts"]]
    summary = check_nest(out, ids)
    check_stream(out, summary.sheets)
    assert (out / "report.html").stat().st_size > 10_000
    return sol, rep, summary
