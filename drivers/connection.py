"""Opening ports by URL: real ports, socket://, rfc2217://, loop:// and our sim://.

A real port is opened exclusively (``flock`` on the device): a second process of any user
that tries to open the same laser, through any path to it, is refused instead of sharing
the wire.
"""

from __future__ import annotations

import serial
from serial.serialutil import SerialException
from serial.tools import list_ports

from sfs.errors import ConnectionFailed

from . import urlhandler  # noqa: F401  (registers the sim:// scheme)

__all__ = ["ConnectionFailed", "open_port", "list_serial_ports"]


def open_port(url: str, baud: int = 115200, timeout: float = 0.05) -> serial.SerialBase:
    """Open ``url`` (a device path or a pyserial URL) at ``baud``, exclusively."""
    try:
        return serial.serial_for_url(url, baudrate=baud, timeout=timeout, write_timeout=5, exclusive=True)
    except (SerialException, ValueError, OSError) as exc:
        text = str(exc)
        if "exclusively lock" in text:
            text = "another program (or another sfs-cam) has it open"
        raise ConnectionFailed(f"cannot open {url}: {text}") from None


def list_serial_ports() -> list[dict]:
    """Serial ports with their USB vendor/product ids where known."""
    out = []
    for p in list_ports.comports():
        out.append({"device": p.device, "description": p.description,
                    "vid": f"{p.vid:04x}" if p.vid is not None else None,
                    "pid": f"{p.pid:04x}" if p.pid is not None else None,
                    "serial": p.serial_number, "manufacturer": p.manufacturer})
    return out
