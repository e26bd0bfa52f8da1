"""Opening ports by URL: real ports, socket://, rfc2217://, loop:// and our sim://."""

from __future__ import annotations

import serial
from serial.serialutil import SerialException
from serial.tools import list_ports

from sfs.errors import SfsCamError

from . import protocol_sim  # noqa: F401  (registers the sim:// scheme)

__all__ = ["ConnectionFailed", "open_port", "list_serial_ports"]


class ConnectionFailed(SfsCamError, OSError):
    """A port could not be opened, or the link was lost."""


def open_port(url: str, baud: int = 115200, timeout: float = 0.05) -> serial.SerialBase:
    try:
        return serial.serial_for_url(url, baudrate=baud, timeout=timeout, write_timeout=5)
    except (SerialException, ValueError, OSError) as exc:
        raise ConnectionFailed(f"cannot open {url}: {exc}") from None


def list_serial_ports() -> list[dict]:
    """Serial ports with their USB vendor/product ids where known."""
    out = []
    for p in list_ports.comports():
        out.append({"device": p.device, "description": p.description,
                    "vid": f"{p.vid:04x}" if p.vid is not None else None,
                    "pid": f"{p.pid:04x}" if p.pid is not None else None,
                    "serial": p.serial_number, "manufacturer": p.manufacturer})
    return out
