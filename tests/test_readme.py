"""The README's commands as a newcomer runs them: taken from the README itself, unedited, in
order, in a fresh copy of the project (the tracked files), with a fresh virtualenv."""

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: the README's test command: .ci/run runs it (running it here would run this test again)
TEST_COMMAND = "python3 -m venv .venv && .venv/bin/pip install -q -e '.[test]' && .venv/bin/python -m pytest"


def bash_blocks(text: str) -> list[str]:
    """The ```bash blocks of a Markdown text, in order."""
    return [b.strip() for b in re.findall(r"^```bash\n(.*?)^```", text, flags=re.S | re.M)]


def test_the_readme_opens_with_the_two_set_up_commands():
    blocks = bash_blocks((ROOT / "README.md").read_text())
    assert blocks[0].startswith("python3 -m venv .venv && .venv/bin/pip install . && .venv/bin/sfs-cam run")
    assert blocks[1] == TEST_COMMAND
    assert TEST_COMMAND in (ROOT / ".ci" / "run").read_text()  # CI runs the README's test command


def _fresh_copy(dest: Path) -> None:
    if not (ROOT / ".git").exists() or shutil.which("git") is None:
        pytest.skip("not a git checkout: no list of the files a user gets")
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    for name in files.decode().split("\0"):
        if name and (ROOT / name).is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, dest / name)


@pytest.mark.slow
def test_the_readme_commands_run_unedited(tmp_path):
    copy = tmp_path / "sfs-cam"
    _fresh_copy(copy)
    ran = 0
    for block in bash_blocks((copy / "README.md").read_text()):
        if block == TEST_COMMAND:
            continue
        r = subprocess.run(["bash", "-e", "-c", block], cwd=copy, capture_output=True, text=True, timeout=1500)
        assert r.returncode == 0, f"README command failed: {block}\n{r.stderr[-3000:]}"
        ran += 1
    assert ran >= 2
    out = copy / "out" / "piece"
    for f in ("report.html", "design/report.json", "design/surface.obj", "unfold/parts.json", "unfold/overview.png",
              "unfold/assembly.html", "nest/summary.json", "nest/sheet-01.gcode", "stream/result.json"):
        assert (out / f).stat().st_size > 0, f
    # every sheet went to the simulated laser and was acknowledged to its last line
    import json

    sheets = json.loads((out / "stream" / "result.json").read_text())["sheets"]
    assert sheets and all(s["ok"] for s in sheets)
