"""Every benchmark script still runs (small, untimed): a benchmark that no longer imports
shows nothing. Their speed and quality targets are theirs to print, not the tests'."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

SMALL = {"design.py": ["--quick"], "fold.py": ["--surfaces", "bridge", "--modes", "paper"], "nest.py": ["--time", "1", "--stars", "blunt", "--strip-time", "1", "--mixed-time", "1",
                                    "--mixed-seeds", "1", "--mixed-jobs", "1", "--esicup-instances", "1"], "stream.py": ["--lines", "20"], "serve.py": ["--lines", "40"],
         "toolpath.py": [], "unfold.py": ["--faces", "100"],
         "run.py": ["--example", "cube", "--", "--no-stream", "--time", "1"]}


def test_every_benchmark_is_listed():
    scripts = {p.name for p in (ROOT / "benchmarks").glob("*.py") if not p.name.endswith("_runner.py")}
    assert scripts == set(SMALL)


@pytest.mark.slow
@pytest.mark.parametrize("script", sorted(SMALL))
def test_benchmark_runs(script):
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / script), *SMALL[script]], capture_output=True,
                       text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.strip(), "a benchmark that prints nothing"
