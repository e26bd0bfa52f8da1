"""Progress on a terminal: the stage in progress redrawn on one line, with a bar and the time
left where its budget or its share done is known; plain lines elsewhere."""

import io
import json
import os
import pty
import subprocess
import sys
import time

from sfs_base.progress import Stage
from tests.cam.test_part_in_part import small


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _printed(monkeypatch, tty: bool, calls) -> str:
    from sfs_cam.output import progress_printer

    err = _Terminal() if tty else io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    step, close = progress_printer("nest", tick=0.02)
    for name, pause in calls:
        step(name)
        time.sleep(pause)
    close()
    time.sleep(0.05)  # the redrawing thread finds nothing in progress, and draws nothing more
    return err.getvalue()


def test_a_budget_draws_a_bar_with_the_time_left(monkeypatch):
    text = _printed(monkeypatch, True, [(Stage("packing", expected_s=10.0), 0.15), ("writing", 0.05)])
    frames = text.split("\r")
    packing = [f for f in frames if f.startswith("nest: packing [")]
    assert packing and all("s left" in f for f in packing)
    assert "about 10 s left" in packing[0]
    assert frames[-1].startswith("nest: writing ") and frames[-1].rstrip("\n ").endswith(" s")
    # each stage ends as one line with its time; no bar is left behind
    assert [ln.split("\r")[-1].split(" 0.")[0] for ln in text.split("\n")[:-1]] == ["nest: packing", "nest: writing"]


def test_the_share_done_moves_the_bar_and_makes_no_new_stage(monkeypatch):
    calls = [(Stage("streaming", done=f), 0.06) for f in (0.0, 0.25, 0.5, 1.0)]
    text = _printed(monkeypatch, True, calls)
    bars = [f.split("[")[1].split("]")[0].count("#") for f in text.split("\r") if f.startswith("nest: streaming [")]
    assert bars[0] == 0 and bars[-1] == 20 and bars == sorted(bars) and 5 in bars and 10 in bars
    assert text.count("\n") == 1  # one stage, one finished line
    # in a log: one plain line, no redrawing
    plain = _printed(monkeypatch, False, calls)
    assert "\r" not in plain and plain.count("\n") == 1 and plain.startswith("nest: streaming ")


def _on_a_terminal(args: list[str]) -> tuple[int, str]:
    """Exit status and stderr of ``sfs-cam ARGS`` with stderr on a pseudo-terminal."""
    master, slave = pty.openpty()
    p = subprocess.Popen([sys.executable, "-m", "sfs_cam", *args], stdin=subprocess.DEVNULL,
                         stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    got = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:  # the far end closed
            break
        if not chunk:
            break
        got += chunk
    os.close(master)
    return p.wait(timeout=60), got.decode().replace("\r\n", "\n")


def test_an_error_is_not_drawn_over(tmp_path):
    """A part too large for the sheet, found while nesting: the stage in progress is closed
    first, so the error starts its own line and nothing is redrawn after it. Mutation:
    without closing the stage on the error, the error runs on from the live line."""
    big = small(0)
    big["outline"] = [[0, 0], [900, 0], [900, 900], [0, 900]]
    src = tmp_path / "parts.json"
    src.write_text(json.dumps({"parts": [big]}))
    rc, err = _on_a_terminal(["nest", str(src), "--sheet", "500x300", "--time", "1", "--profile", "cardstock-0.3",
                              "-o", str(tmp_path / "job")])
    assert rc != 0 and "error: part S0" in err
    before, after = err.split("sfs-cam nest: error", 1)
    assert before.endswith("\n") and "\r" not in after, err[-400:]  # on its own line, nothing drawn after


def test_sfs_cam_nest_on_a_terminal_shows_its_budget(tmp_path):
    """A real terminal (a pseudo-terminal) under the CLI: the strip's 2 s budget is drawn as
    a bar that fills, then the finished line. Mutation: a plain str stage has no bar."""
    src = tmp_path / "parts.json"
    src.write_text(json.dumps({"parts": [small(i) for i in range(4)]}))
    rc, err = _on_a_terminal(["nest", str(src), "--sheet", "500x300", "--time", "2", "--profile", "cardstock-0.3",
                              "-o", str(tmp_path / "job")])
    assert rc == 0
    frames = err.split("\r")
    bars = [f for f in frames if "packing all 4 parts in one strip [" in f]
    assert bars, err[-2000:]
    filled = [f.split("[")[1].split("]")[0].count("#") for f in bars]
    assert filled[-1] > filled[0] and "about 2 s left" in bars[0]
