"""Terminal helpers for the CLI: progress lines and an all-or-nothing output folder."""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterator

if TYPE_CHECKING:
    from sfs.unfold.unfolding import UnfoldReport

__all__ = ["halving_note", "progress_printer", "staged_folder"]


def halving_note(r: UnfoldReport) -> str:
    """" (the counts fitted to a small surface) (N split off: K too large for W x H, J too
    curved to lie flat in one piece)", or ""."""
    extra = len(r.patterns) - r.patterns_requested
    fitted = f" ({r.counts_fitted})" if r.counts_fitted else ""
    if extra <= 0:
        return fitted
    size = sum(1 for p in r.patterns if "size" in p.halved)
    curved = sum(1 for p in r.patterns if "curvature" in p.halved)
    why = []
    if size:
        why.append(f"{size} from regions too large for {r.max_size_mm[0]:g} x {r.max_size_mm[1]:g} mm")
    if curved:
        why.append(f"{curved} from regions too curved to lie flat in one piece")
    tries = f" after {r.partitions_tried} partitions tried" if r.partitions_tried > 1 else ""
    return fitted + (f" ({extra} split off{tries}: " + "; ".join(why) + ")" if why else f" ({extra} split off{tries})")


def progress_printer(prefix: str, quiet: bool = False, tick: float = 0.2
                     ) -> tuple[Callable[[str], None], Callable[[], None]]:
    """A progress callback and its closing call: each stage with its time on stderr. On a
    terminal the stage in progress is redrawn on one line every ``tick`` seconds with its
    time so far, and with a bar and the time left where the stage says how long it should
    take or how far it is (:class:`sfs_base.progress.Stage`); elsewhere (a log, CI, a pipe)
    one plain line per finished stage. Nothing when ``quiet``."""
    tty = sys.stderr.isatty()
    lock = threading.Lock()
    current: list[str] = []  # the stage in progress, if any
    began = [0.0]
    shown = [0]  # the width of the line drawn last, to blank what a shorter one leaves

    def draw(text: str, end: str = "") -> None:
        print("\r" + text.ljust(shown[0]), end=end, file=sys.stderr, flush=True)
        shown[0] = 0 if end else len(text)

    def live() -> str:
        name = current[0]
        el = time.perf_counter() - began[0]
        done, expected = getattr(name, "done", None), getattr(name, "expected_s", None)
        if done:  # how far it is says best how long is left
            left: float | None = el / done * (1.0 - done)
        elif expected:  # a budget: it runs about that long
            done, left = min(1.0, el / expected), max(0.0, expected - el)
        elif done is None:
            return f"{prefix}: {name} ... {el:.0f} s"
        else:
            left = None
        bar = "#" * round(20 * done)
        return f"{prefix}: {name} [{bar:<20}] {el:.0f} s" + (f", about {left:.0f} s left" if left is not None else "")

    def ticker() -> None:
        while True:
            time.sleep(tick)
            with lock:
                if current:
                    draw(live())

    def close() -> None:
        with lock:
            if current and not quiet:
                dt = time.perf_counter() - began[0]
                if tty:
                    draw(f"{prefix}: {current[0]} {dt:.2f} s", end="\n")
                else:
                    print(f"{prefix}: {current[0]} {dt:.2f} s", file=sys.stderr, flush=True)
            current.clear()

    def step(name: str) -> None:
        if current and name == current[0] and getattr(name, "done", None) is not None:
            with lock:  # the same stage further on
                current[0] = name
            return
        close()
        with lock:
            current.append(name)
            began[0] = time.perf_counter()
            if tty and not quiet:
                draw(live())
        if tty and not quiet and not ticking:
            ticking.append(threading.Thread(target=ticker, name="progress", daemon=True))
            ticking[0].start()

    ticking: list[threading.Thread] = []
    return step, close


#: the list of files a command wrote into its output folder, so the next run into that
#: folder can take away what it no longer writes (and nothing else)
MANIFEST = ".sfs-cam-files"


@contextmanager
def staged_folder(outdir: str | os.PathLike[str]) -> Iterator[Path]:
    """Write into a temporary sibling folder; move the files into ``outdir`` only on success.

    Files an earlier run wrote there (its manifest lists them) that this run does not write
    are removed, so a re-run leaves no stale results beside the new ones; files the user
    put there are never touched."""
    out = Path(outdir)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        yield tmp
        written = sorted(str(p.relative_to(tmp)) for p in tmp.rglob("*") if p.is_file())
        (tmp / MANIFEST).write_text("".join(f"{w}\n" for w in written), encoding="utf-8")
        try:
            before = (out / MANIFEST).read_text(encoding="utf-8").splitlines()
        except OSError:
            before = []
        out.mkdir(parents=True, exist_ok=True)
        for path in sorted(tmp.rglob("*")):
            if path.is_file():
                dest = out / path.relative_to(tmp)
                dest.parent.mkdir(parents=True, exist_ok=True)
                os.replace(path, dest)
        for rel in sorted(set(before) - set(written) - {MANIFEST}):
            stale = out / rel
            if ".." not in Path(rel).parts and stale.is_file():
                stale.unlink()
                for parent in stale.parents:  # and the folders that leaves empty
                    if parent == out or any(parent.iterdir()):
                        break
                    parent.rmdir()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
