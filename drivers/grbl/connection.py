"""Opening ports by URL: real ports, socket://, rfc2217://, loop:// and our sim://.

A real port is opened exclusively, twice over: pyserial's ``flock`` on the device refuses
a second sfs-cam (or any program that asks for the lock), and the terminal's own
exclusive mode (``TIOCEXCL``) makes the kernel refuse every later ``open`` of the device
with "device busy", by any path to it, from a program that asks for no lock at all (only
root can override it).
"""

from __future__ import annotations

import serial
from serial.serialutil import SerialException
from serial.tools import list_ports

from drivers.grbl.sim import urlhandler  # noqa: F401  (registers the sim:// scheme)
from sfs_base.errors import ConnectionFailed

try:
    import fcntl
    import termios
except ImportError:  # Windows: a COM port is exclusive already
    fcntl = termios = None  # type: ignore[assignment]

__all__ = ["ConnectionFailed", "open_port", "list_serial_ports"]


def open_port(url: str, baud: int = 115200, timeout: float = 0.05) -> serial.SerialBase:
    """Open ``url`` (a device path or a pyserial URL) at ``baud``, exclusively."""
    try:
        port = serial.serial_for_url(url, baudrate=baud, timeout=timeout, write_timeout=5, exclusive=True)
    except (SerialException, ValueError, OSError) as exc:
        text = str(exc)
        if "exclusively lock" in text:
            text = "another program (or another sfs-cam) has it open"
        raise ConnectionFailed(f"cannot open {url}: {text}") from None
    if "://" not in url and termios is not None:
        try:
            fcntl.ioctl(port.fileno(), termios.TIOCEXCL)  # the kernel refuses any other open
        except (OSError, AttributeError, ValueError):
            return port  # not a terminal (a plain file in a test): the flock still holds
        close = port.close

        def close_shared() -> None:
            # the mode outlives this file while anything else holds the device open (a
            # simulator's pseudo-terminal): give it up, or the next open by its user is refused
            try:
                fcntl.ioctl(port.fileno(), termios.TIOCNXCL)
            except (OSError, AttributeError, ValueError, SerialException):
                pass
            close()

        port.close = close_shared  # type: ignore[method-assign]
    return port


def list_serial_ports() -> list[dict]:
    """Serial ports with their USB vendor/product ids where known."""
    out = []
    for p in list_ports.comports():
        out.append({"device": p.device, "description": p.description,
                    "vid": f"{p.vid:04x}" if p.vid is not None else None,
                    "pid": f"{p.pid:04x}" if p.pid is not None else None,
                    "serial": p.serial_number, "manufacturer": p.manufacturer})
    return out
