"""The design step as a whole: what its solutions share."""

import sfs.design as design_module
from sfs.design import DesignOptions, design
from sfs.examples import voronoi


def test_splits_with_one_complex_solve_its_reciprocal_once(monkeypatch):
    """The barycentric complex is the same for all three splits: its weights are solved
    once and every solution gets the same form; the fan resolves singular cells per split,
    so there each complex gets its own."""
    calls = []
    real = design_module.reciprocal

    def counted(*args, **kw):
        calls.append(1)
        return real(*args, **kw)

    monkeypatch.setattr(design_module, "reciprocal", counted)
    d = design(voronoi(8, seed=1), DesignOptions(method="barycentric", splits=(0, 1, 2), smooth=0))
    assert len(calls) == 1 and len(d.solutions) == 3
    assert all(s.form is d.solutions[0].form for s in d.solutions)
    assert len({s.colours.tobytes() for s in d.solutions}) == 3  # yet each split has its own labyrinths
    assert [s.report.split for s in d.solutions] == [0, 1, 2]


def test_the_report_times_every_stage_it_runs():
    """The checks are stages too (on a 20³ lattice they took 2.4 s the report did not show)."""
    d = design(voronoi(6, seed=2), DesignOptions(smooth=1))
    assert {"tetrahedralise", "tet checks"} <= set(d.report.timings_s)
    for s in d.report.solutions:
        assert {"reciprocal", "form checks", "surface", "surface checks", "catmull-clark",
                "smooth surface checks"} <= set(s.timings_s)
