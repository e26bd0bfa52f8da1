"""Which device a port URL and a machine profile mean: the one place that tells the device
families apart (by the URL's scheme or the profile's dialect). Everything else asks a
:class:`Family` what it can do, or opens the device here."""

from __future__ import annotations

from dataclasses import dataclass

import serial

from drivers.device import Device, JobNeeds
from drivers.gcode_lines import GRBL_LINE

__all__ = ["Family", "GRBL", "LIHUIYU", "url_family", "dialect_family", "is_simulated", "stand_in", "open_device"]


@dataclass(frozen=True)
class Family:
    """A family of controllers.

    name : "grbl" or "lihuiyu"; console : it takes operator commands (jog, home, ``$$``, a
    check mode) on a port kept open; default_machine : the profile its ports mean when none
    is named (None: the job's own); emulated_url : the URL of the built-in stand-in
    """

    name: str
    console: bool
    default_machine: str | None
    emulated_url: str


GRBL = Family("grbl", True, None, "sim://")
LIHUIYU = Family("lihuiyu", False, "lihuiyu-m2nano", "usb://lihuiyu")

_DIALECTS = {"grbl-1.1": GRBL, "grblhal": GRBL, "lihuiyu-m2": LIHUIYU}


def url_family(url: str) -> Family:
    """The family a port URL belongs to: ``usb://`` is a Lihuiyu board, anything else a
    serial port (a device, ``sim://``, or another pyserial URL) with a GRBL controller."""
    return LIHUIYU if url.startswith("usb://") else GRBL


def dialect_family(dialect: str) -> Family:
    """The family a machine profile's ``dialect`` names."""
    try:
        return _DIALECTS[dialect]
    except KeyError:
        raise ValueError(f"unknown dialect {dialect!r}; known: {', '.join(sorted(_DIALECTS))}") from None


def is_simulated(url: str) -> bool:
    """The built-in simulated GRBL (``sim://``): it names no device of its own."""
    return url.startswith("sim://")


def open_device(url: str, needs: JobNeeds | None = None, *, baud: int = 115200, line_length: int = GRBL_LINE,
                rx_buffer: int = 128, port: serial.SerialBase | None = None, backend: object | None = None) -> Device:
    """The device on ``url``. ``needs``: what the job asks (a Lihuiyu board cannot run
    without it: it gives the bed); ``port``: a GRBL port already open, left open;
    ``backend``: a Lihuiyu board's pyusb backend (None: the system's)."""
    if url_family(url) is LIHUIYU:
        from drivers.lihuiyu.device import BoardDevice

        return BoardDevice(url, needs, backend=backend)
    from drivers.grbl.device import GrblDevice

    return GrblDevice(url, needs, baud=baud, line_length=line_length, rx_buffer=rx_buffer, port=port)


def stand_in(dialect: str, time_scale: float, *, bed_height: float, rx_buffer: int, acceleration: float,
             max_feed: float, rapid: float) -> tuple[str, object | None]:
    """The built-in stand-in for a machine of ``dialect`` running ``time_scale`` machine
    seconds per wall second: its URL and, for a Lihuiyu board, the emulated USB backend to
    open it with (None for the simulated GRBL, which its URL configures)."""
    if dialect_family(dialect) is LIHUIYU:
        from drivers.lihuiyu.emulator.backend import EmulatedBackend
        from drivers.lihuiyu.emulator.board import BoardConfig

        return LIHUIYU.emulated_url, EmulatedBackend(board=BoardConfig(time_scale=time_scale, bed_height=bed_height))
    return (f"{GRBL.emulated_url}?time_scale={time_scale}&baud=8000000&status_mask=3&rx_size={rx_buffer}"
            f"&accel={acceleration}&max_feed={max_feed}&rapid={rapid}"), None
