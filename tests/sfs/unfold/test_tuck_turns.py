"""The tucks' turns and Tachi's tuck-angle condition (oracles.md → "Patterns and parts")."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sfs.unfold.options import UnfoldOptions
from sfs.unfold.tuck_angles import _angle, tuck_angle_residuals
from sfs.unfold.unfolding import unfold
from sfs.unfold.vertex_axes import fit_vertex_axes
from tests.surfaces import saddle


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@given(st.integers(0, 2**32 - 1), st.integers(3, 6))
def test_vertex_axis_found_when_one_exists(seed, k):
    rng = np.random.default_rng(seed)
    axis = _unit(rng.normal(size=3))
    dirs = _unit(rng.normal(size=(1, k, 3)))
    beta = np.arccos(np.clip(dirs[0] @ axis, -1, 1))[None]
    mask = np.ones((1, k), dtype=bool)
    found, rms = fit_vertex_axes(dirs, beta, mask)
    # the exact axis exists: the fit reaches it (up to directions that fit equally well)
    assert rms[0] < 1e-5
    assert np.allclose(np.arccos(np.clip(dirs[0] @ found[0], -1, 1)), beta[0], atol=1e-5)
    # mutation: one tuck angle 5 degrees off cannot be fitted exactly by any axis of k ≥ 4 edges
    # in general position (the fit spreads it over the others). Three cones can still share
    # another axis, or nearly (seed 2608474 leaves 7e-5 rad): k = 3 proves nothing
    bent = beta.copy()
    bent[0, 0] += np.radians(5)
    _, rms_bent = fit_vertex_axes(dirs, bent, mask)
    if k >= 4 and np.linalg.matrix_rank(dirs[0], tol=1e-2) == 3:
        assert rms_bent[0] > 1e-4


@pytest.fixture(scope="module")
def saddles():
    s = saddle()
    return s, {mode: unfold(s, UnfoldOptions(tuck_angles=mode)) for mode in ("compact", "paper")}


def test_tuck_angles_are_the_etms_base_angles(saddles):
    """β_u = π/2 + θ/2 and β_v = π/2 − θ/2 on the laid-out ETMs: the relation the LP is built on."""
    _, us = saddles
    for lay in us["paper"].patterns:
        U_f, V_f, V_g, U_g = (lay.etm[:, i] for i in range(4))
        bu = np.array([_angle(a, b) for a, b in zip(V_f - U_f, U_g - U_f)])
        bv = np.array([_angle(a, b) for a, b in zip(U_f - V_f, V_g - V_f)])
        assert np.allclose(bu, np.pi / 2 + lay.theta / 2, atol=1e-9)
        assert np.allclose(bv, np.pi / 2 - lay.theta / 2, atol=1e-9)


def test_paper_objective_lowers_the_residual_and_keeps_the_hard_conditions(saddles):
    s, us = saddles
    med = {m: np.median(list(tuck_angle_residuals(s, list(u.patterns)).values())) for m, u in us.items()}
    assert med["paper"] < 0.5 * med["compact"]
    assert us["paper"].report.tuck_angles == "paper"
    assert us["paper"].report.tuck_angle_residual_median_deg == pytest.approx(med["paper"])
    for lay in us["paper"].patterns:
        for theta_sum, defect in lay.vertex_defect.values():
            assert theta_sum == pytest.approx(defect, abs=1e-9)
        assert lay.widths.min() >= us["paper"].report.tuck_width_mm - 1e-7
        assert np.abs(lay.theta).max() < UnfoldOptions(tuck_angles="paper").max_turn_rad


def test_turns_and_axes_stepped_together_meet_the_condition_on_the_coarse_bridge(monkeypatch):
    """The built-in bridge (41 faces, long steep edges) with --tuck-angles paper: turns and
    axes stepped together lower the median residual well below what the alternation alone
    (axes refitted to the turns in turn, the mutation) reaches, in 4 patterns, with the hard
    conditions kept and nothing colliding folded back from the written records, chosen
    planes or halfway. How far below depends on the last bits of the BLAS and the CPU: 0.00
    degrees where the paper target was measured, 2.33 on one AMD EPYC (alternation: 4.51),
    3.45 on another with numpy 2.4 (alternation: 7.61). So the test holds the ratio, which
    every machine meets, and a loose ceiling; the 2-degree target is benchmarks/fold.py's
    to report, not this test's."""
    import json

    from sfs.design import DesignOptions, design
    from sfs.examples import example
    from sfs.unfold import layout
    from sfs.unfold.files import part_record
    from sfs.unfold.foldback import fold_back

    s = design(example("bridge"), DesignOptions(size=620.0)).solutions[0].surface
    opts = UnfoldOptions(tuck_angles="paper")
    u = unfold(s, opts)
    r = u.report
    assert len(u.patterns) == 4 and r.tuck_angle_residual_median_deg < 4.0, r.tuck_angle_residual_median_deg
    for lay in u.patterns:
        for theta_sum, defect in lay.vertex_defect.values():
            assert theta_sum == pytest.approx(defect, abs=1e-9)
        assert lay.widths.min() >= r.tuck_width_mm - 1e-7 and np.abs(lay.theta).max() < opts.max_turn_rad
    fb = fold_back(json.loads(json.dumps([part_record(p, 3.4) for p in u.parts])), s.vertices)
    assert fb.collision_count == 0 and fb.halfway_collision_count == 0 and fb.max_vertex_deviation_mm < 0.1

    flatten = layout.flatten_pattern
    monkeypatch.setattr(layout, "flatten_pattern", lambda *a, **k: flatten(*a, **{**k, "joint_axes": False}))
    alternation = unfold(s, opts).report.tuck_angle_residual_median_deg
    assert alternation > 4.0 and r.tuck_angle_residual_median_deg < 0.6 * alternation, alternation
