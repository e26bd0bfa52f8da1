"""The fold-back's collision candidates (oracles.md → "Patterns and parts"): the sweep finds every
pair a brute-force test finds."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sfs.unfold.collisions import COPLANAR_MM, _candidate_pairs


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


@settings(deadline=None, max_examples=60)
@given(st.integers(0, 2**32 - 1), st.integers(2, 40), st.integers(1, 3))
def test_candidate_pairs_are_the_brute_force_pairs(seed, n, chunk):
    rng = np.random.default_rng(seed)
    C = rng.uniform(0, 100, (n, 1, 3)) + rng.normal(0, 15, (n, 4, 3))  # small random quads
    lo, hi = C.min(axis=1), C.max(axis=1)
    N = rng.normal(size=(n, 3))
    N /= np.linalg.norm(N, axis=1)[:, None]
    D = np.einsum("nj,nj->n", N, C.mean(axis=1))
    is_flap = rng.random(n) < 0.6
    got = [tuple(p) for p in _candidate_pairs(lo, hi, is_flap, C, N, D, chunk=chunk).tolist()]
    want = _brute(lo, hi, is_flap, C, N, D)
    assert got == want
    if want:  # mutation: a box shrunk by a hair loses a pair the brute force keeps
        i, j = want[0]
        lo2 = lo.copy()
        lo2[j] = np.maximum(lo2[j], hi[i] + 1e-3)
        assert (i, j) not in [tuple(p) for p in _candidate_pairs(lo2, np.maximum(hi, lo2), is_flap, C, N, D).tolist()]
