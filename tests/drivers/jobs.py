"""Jobs the driver tests stream (a helper module, not tests)."""

import math

from drivers.gcode_lines import moves, read_program

#: a fast simulated laser: motion 5000x faster, a quick wire, Bf: in status reports
FAST = "time_scale=0.0002&baud=2000000&status_mask=3"


def job(n_contours=60, seg=8):
    """A sheet-like job: squares cut in short segments, perforation with S0 bridges, markers."""
    out = ["G21 G90", "M4 S0", "M8"]
    for c in range(n_contours):
        x0, y0 = (c % 10) * 30.0, (c // 10) * 30.0
        out.append(f"; contour {c} outline T{c}")
        out.append(f"G0 X{x0:.3f} Y{y0:.3f} S0")
        pts = [(x0 + 20 * i / seg, y0) for i in range(1, seg + 1)] + [(x0 + 20, y0 + 20 * i / seg) for i in range(1, seg + 1)]
        for k, (x, y) in enumerate(pts):
            out.append(f"G1 X{x:.3f} Y{y:.3f} S{0 if k % 4 == 3 else 800}" + (" F3000" if k == 0 else ""))
    return out + ["M9", "M5", "G0 X0 Y0"]


def cut_length(lines):
    return sum(math.dist(m.start, m.end) for m in moves(lines) if m.power > 0)


def lit_segments(lines):
    """(rounded start, rounded end) of every segment the job fires → its contour."""
    prog = read_program(lines)
    return {seg_key(m): prog.contour[m.command] for m in prog.moves if not m.rapid and m.power > 0}


def seg_key(s):
    return tuple(round(v, 3) for v in s.start), tuple(round(v, 3) for v in s.end)


def eventually(predicate, timeout=30.0, what="the condition"):
    """Wait until ``predicate()`` holds (polled every 20 ms); fail after ``timeout`` s with ``what``.
    For states another process or thread reaches: a test must not guess a sleep."""
    import time

    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(0.02)


class Worker:
    """A thread that runs ``fn`` and keeps its result or exception for the test to check."""

    def __init__(self, fn):
        import threading

        self.result, self.error = None, None
        self.thread = threading.Thread(target=self._run, args=(fn,), daemon=True)
        self.thread.start()

    def _run(self, fn):
        try:
            self.result = fn()
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            self.error = exc

    def join(self, timeout=30.0):
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "the worker did not finish"
        if self.error is not None:
            raise self.error
        return self.result


def lit_moves(lines):
    """(n, 2, 2) start and end (mm) of every move the job fires the laser on."""
    import numpy as np

    ms = [m for m in moves(lines) if m.power > 0]
    return np.array([(m.start, m.end) for m in ms], dtype=float).reshape(-1, 2, 2)


def record_against_job(lines, record, sample=0.5):
    """How far a laser record strays from the job's lit moves and how much of them it misses
    (both mm, the largest over points sampled every ``sample`` mm): computed from the record
    alone, so a beam on during travel or a skipped cut both show."""
    import numpy as np
    import shapely

    lit = lit_moves(lines)
    rec = np.array([(s.start, s.end) for s in record], dtype=float).reshape(-1, 2, 2)

    def points(segs):
        out = [segs[:, 0], segs[:, 1]]
        for s in segs[np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1) > sample]:
            n = int(np.linalg.norm(s[1] - s[0]) / sample)
            t = np.arange(1, n + 1)[:, None] / (n + 1)
            out.append(s[0] + t * (s[1] - s[0]))
        return np.vstack(out)

    def worst(pts, segs):
        if len(pts) == 0:
            return 0.0  # nothing to stray or miss
        if len(segs) == 0:
            return math.inf  # everything missed: no segment to be near
        geoms = shapely.linestrings(segs)
        tree = shapely.STRtree(geoms)
        p = shapely.points(pts)
        return float(shapely.distance(p, geoms[tree.nearest(p)]).max())

    return worst(points(rec), lit), worst(points(lit), rec)


def lit_runs(segments):
    """From first to last point (mm) of every stretch cut without a break, from segments in
    order: the length of a straight dash, however many steps it was cut in."""
    import numpy as np

    runs, first, end = [], None, None
    for a, b in segments:
        a, b = np.asarray(a, float), np.asarray(b, float)
        if end is not None and np.linalg.norm(a - end) > 1e-6:
            runs.append(float(np.linalg.norm(end - first)))
            first = None
        first = a if first is None else first
        end = b
    return runs + ([float(np.linalg.norm(end - first))] if end is not None else [])


def run_job(url, lines, program=None, *, needs=None, backend=None, baud=115200, port=None, **options):
    """A job run on the device the registry opens for ``url``, options as StreamOptions'."""
    from drivers.device import StreamOptions
    from drivers.registry import open_device

    return open_device(url, needs, backend=backend, baud=baud, port=port).run(lines, StreamOptions(**options),
                                                                              program=program)
