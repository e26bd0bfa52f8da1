"""The libraries log and never print: without an application's handler nothing reaches
stderr; ``serve`` and ``queue run`` give them a rotating file."""

import logging
import subprocess
import sys

from sfs_cam.logfile import LOGGERS, shop_log

SAY = "import logging, {mod}; logging.getLogger('{name}').warning('the library spoke')"


def test_without_a_handler_the_libraries_say_nothing():
    for top in ("sfs", "cam", "drivers"):
        r = subprocess.run([sys.executable, "-c", SAY.format(mod=top, name=f"{top}.somewhere")],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 0 and r.stderr == "", (top, r.stderr)
    # the mutation: without the package's NullHandler, logging's last resort prints the warning
    bare = SAY.format(mod="drivers", name="drivers.somewhere").replace(
        "; logging.getLogger", "; logging.getLogger('drivers').handlers.clear(); logging.getLogger")
    r = subprocess.run([sys.executable, "-c", bare], capture_output=True, text=True, timeout=60)
    assert "the library spoke" in r.stderr


def test_the_shop_log_rolls_over(tmp_path):
    path = tmp_path / "data" / "sfs-cam.log"
    handler = shop_log(path, max_bytes=2000, backups=2)
    try:
        for k in range(200):
            logging.getLogger("drivers.shop.worker").info("job %d: done", k)
        logging.getLogger("drivers.shop.worker").debug("not kept: below INFO")
    finally:
        for name in LOGGERS:
            logging.getLogger(name).removeHandler(handler)
        handler.close()
    files = sorted(p.name for p in path.parent.iterdir())
    assert files == ["sfs-cam.log", "sfs-cam.log.1", "sfs-cam.log.2"]
    text = path.read_text()
    assert "job 199: done" in text and "INFO drivers.shop.worker" in text and "not kept" not in text
    assert all(p.stat().st_size <= 2000 for p in path.parent.iterdir())
