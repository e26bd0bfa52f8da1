"""Material and machine profiles (TOML) shipped with sfs-cam; loaded by :mod:`cam.profiles`."""

from pathlib import Path

SHIPPED = Path(__file__).resolve().parent
