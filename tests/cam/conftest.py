import numpy as np
import pytest

from cam.parts import parts_from_data


def star(n_points=7, r_out=120.0, r_in=70.0, seed=0):
    rng = np.random.default_rng(seed)
    a = np.linspace(0, 2 * np.pi, 2 * n_points, endpoint=False)
    r = np.where(np.arange(2 * n_points) % 2 == 0, r_out, r_in) * rng.uniform(0.85, 1.0, 2 * n_points)
    pts = np.stack([r * np.cos(a), r * np.sin(a)], 1)
    return pts - pts.min(axis=0)


def part_record(i=0, seed=0):
    """A realistic part: a star outline, a square cut-out, folds of both kinds, holes, a label."""
    outline = star(seed=seed)
    c = outline.mean(axis=0)
    cut = (c + np.array([[-15, -15], [-15, 15], [15, 15], [15, -15]])).tolist()  # clockwise hole
    return {
        "id": f"T{i}", "pattern": 1, "outline": outline.tolist(), "cutouts": [cut],
        "folds": [{"kind": "valley", "points": [(c + [-100, -40]).tolist(), (c + [100, -40]).tolist()]},
                  {"kind": "mountain", "points": [(c + [-40, 30]).tolist(), (c + [-40, 90]).tolist()]}],
        "screws": [(c + [30, 30]).tolist(), (c + [-30, -20]).tolist()],
        "labels": [{"text": f"T{i}", "at": (c + [0, 45]).tolist(), "height": 6.0}],
        "faces": [i],
    }


@pytest.fixture
def parts():
    return parts_from_data({"parts": [part_record(i, seed=i) for i in range(6)]})
