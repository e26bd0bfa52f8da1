"""The shop PC's log: what ``serve`` and ``queue run`` did, in a rotating file next to the
queue's database (the SQLite events table keeps each job's own record)."""

from __future__ import annotations

import logging
import logging.handlers
from pathlib import Path

__all__ = ["LOGGERS", "shop_log"]

#: the libraries' loggers the file takes
LOGGERS = ("drivers", "cam", "sfs", "sfs_cam")
_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


def shop_log(path: Path, max_bytes: int = 1_000_000, backups: int = 5) -> logging.Handler:
    """Send the libraries' INFO and above to ``path`` (at most ``max_bytes``, then it rolls
    over, keeping ``backups`` older files). Returns the handler (to remove it again)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handler = logging.handlers.RotatingFileHandler(path, maxBytes=max_bytes, backupCount=backups, encoding="utf-8")
    handler.setFormatter(logging.Formatter(_FORMAT))
    handler.setLevel(logging.INFO)
    for name in LOGGERS:
        logger = logging.getLogger(name)
        logger.addHandler(handler)
        if logger.level == logging.NOTSET or logger.level > logging.INFO:
            logger.setLevel(logging.INFO)
    return handler
