"""The fold-back's collision candidates (oracles.md → "Patterns and parts"): the R-tree finds
every pair a brute-force test finds."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sfs.unfold.collisions import COPLANAR_MM, candidate_pairs


def _brute(lo, hi, is_flap, C, N, D):
    out = []
    for i in range(len(lo)):
        for j in range(len(lo)):
            if i == j or not is_flap[i] or (is_flap[j] and j < i):
                continue
            if not (np.all(lo[j] <= hi[i]) and np.all(hi[j] >= lo[i])):
                continue
            sj, si = C[j] @ N[i] - D[i], C[i] @ N[j] - D[j]
            if sj.max() > -COPLANAR_MM and sj.min() < COPLANAR_MM and si.max() > -COPLANAR_MM and si.min() < COPLANAR_MM:
                out.append((i, j))
    return sorted(out)


@settings(deadline=None, max_examples=80)
@given(st.integers(0, 2**32 - 1), st.integers(2, 40), st.integers(1, 3), st.booleans(), st.booleans())
def testcandidate_pairs_are_the_brute_force_pairs(seed, n, chunk, some, touching):
    """Random quads (``touching``: corners on a 10 mm grid, so boxes meet exactly at a side),
    every pair or (``some``) only those with one of a random subset."""
    rng = np.random.default_rng(seed)
    C = rng.uniform(0, 100, (n, 1, 3)) + rng.normal(0, 15, (n, 4, 3))  # small random quads
    if touching:
        C = np.round(C / 10) * 10
    lo, hi = C.min(axis=1), C.max(axis=1)
    N = rng.normal(size=(n, 3))
    N /= np.linalg.norm(N, axis=1)[:, None]
    D = np.einsum("nj,nj->n", N, C.mean(axis=1))
    is_flap = rng.random(n) < 0.6
    wanted = rng.random(n) < 0.3 if some else None
    got = [tuple(p) for p in candidate_pairs(lo, hi, is_flap, C, N, D, wanted, chunk=chunk).tolist()]
    want = [(i, j) for i, j in _brute(lo, hi, is_flap, C, N, D) if wanted is None or wanted[i] or wanted[j]]
    assert got == want
    if want:  # mutation: a box shrunk by a hair loses a pair the brute force keeps
        i, j = want[0]
        lo2 = lo.copy()
        lo2[j] = np.maximum(lo2[j], hi[i] + 1e-3)
        assert (i, j) not in [tuple(p) for p in candidate_pairs(lo2, np.maximum(hi, lo2), is_flap, C, N, D).tolist()]


def _to_boundary(X, corners):
    """Each point's distance to the nearest of the polygon's sides, one side at a time."""
    P = np.asarray(corners, float)
    best = np.full(len(X), np.inf)
    for a, b in zip(P, np.roll(P, -1, axis=0)):
        s = np.clip((X - a) @ (b - a) / max((b - a) @ (b - a), 1e-300), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(X - (a + s[:, None] * (b - a)), axis=1))
    return best


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 100_000))
def test_the_depth_is_found_however_short_its_peak(seed):
    """Two random polygons in crossing planes: the depth along their shared stretch is no
    shallower than the deepest of 20,001 samples a stretch, and no deeper than that grid's
    spacing allows, narrow peaks included (issue 31: nine samples read 0.486 mm where two
    tucks crossed 0.527 mm deep). Mutation: without the crossings of two boundary pieces
    among the knots it reads shallow."""
    from sfs.unfold.collisions import _shared, penetration_prepared, prepare

    rng = np.random.default_rng(seed)

    def polygon(normal_tilt: float) -> np.ndarray:
        k = int(rng.integers(3, 8))
        a = np.sort(rng.uniform(0, 2 * np.pi, k))
        r = rng.uniform(2, 12, k)
        flat = np.stack([r * np.cos(a), r * np.sin(a), np.zeros(k)], 1) + [*rng.uniform(-3, 3, 2), 0]
        c, s_ = np.cos(normal_tilt), np.sin(normal_tilt)
        return flat @ np.array([[1, 0, 0], [0, c, s_], [0, -s_, c]])

    A, B = polygon(0.0), polygon(rng.uniform(0.3, 2.8))
    pa, pb = prepare(A), prepare(B)
    if pa is None or pb is None:
        return
    both, x0, u = _shared(pa, pb)
    brute, spacing = 0.0, 0.0
    for t0, t1 in both:
        t = np.linspace(t0, t1, 20_001)
        X = np.asarray(x0) + t[:, None] * np.asarray(u)
        brute = max(brute, float(np.minimum(_to_boundary(X, pa[0]), _to_boundary(X, pb[0])).max()))
        spacing = max(spacing, (t1 - t0) / 20_000)
    got = penetration_prepared(pa, pb)
    assert brute - 1e-9 <= got <= brute + spacing / 2 + 1e-9


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 100_000))
def test_the_array_test_passes_over_only_pairs_that_do_not_run_in(seed):
    """may_run_into over 300 random pairs of convex polygons (in random planes, some
    parallel, some in one plane, some sharing an edge's plane): every pair it passes over
    has no depth beyond ``above`` by the exact test, and it does pass over most of those
    (the point of it). Mutation: hulls allowed up to 4 x above are passed over: a pair
    running in 0.5-1 x above's depth gets lost."""
    from sfs.unfold.collisions import may_run_into, penetration_prepared, prepare

    rng = np.random.default_rng(seed)
    above = 0.5

    def polygon(k: int) -> np.ndarray:
        a = np.sort(rng.uniform(0, 2 * np.pi, k))
        r = rng.uniform(1, 6)
        flat = np.stack([r * np.cos(a), r * np.sin(a), np.zeros(k)], 1)
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        return flat @ q.T + rng.uniform(-4, 4, 3)

    pairs = []
    for n in range(300):
        A = polygon(int(rng.integers(3, 7)))
        B = polygon(int(rng.integers(3, 7)))
        if n % 10 == 0:  # A moved: in its own plane (one plane) or off it (parallel, apart)
            e1, e2 = A[1] - A[0], A[2] - A[0]
            normal = np.cross(e1, e2) / np.linalg.norm(np.cross(e1, e2))
            B = A + (rng.uniform(0.2, 2) * normal if n % 20 == 0 else rng.uniform(-2, 2) * e1 / np.linalg.norm(e1))
        pa, pb = prepare(A), prepare(B)
        if pa is not None and pb is not None:
            pairs.append((A, B, pa, pb))
    w = 6

    def padded(P):
        return np.vstack([P, np.repeat(P[-1:], w - len(P), axis=0)])

    A = np.stack([padded(a) for a, _, _, _ in pairs])
    B = np.stack([padded(b) for _, b, _, _ in pairs])
    NA, DA = np.array([p[1] for _, _, p, _ in pairs]), np.array([p[2] for _, _, p, _ in pairs])
    NB, DB = np.array([p[1] for _, _, _, p in pairs]), np.array([p[2] for _, _, _, p in pairs])
    keep = may_run_into(A, NA, DA, B, NB, DB, above)
    depth = np.array([penetration_prepared(pa, pb, above=above) for _, _, pa, pb in pairs])
    assert not np.any(~keep & (depth > above)), "a pair running in was passed over"
    assert np.all(depth[~keep] == 0.0)
    shallow = depth <= above
    assert (~keep).sum() >= 0.5 * shallow.sum()
