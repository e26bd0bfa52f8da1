"""A pyusb backend with emulated K40 lasers on it: the CH341 bridge and an M2-Nano behind it.

It sits below pyusb (``usb.core.find(backend=...)``), so everything above — finding the
device, its descriptors and serial string, claiming the interface, bulk and control
transfers, their errors — runs through pyusb's own code as with libusb. The CH341
(VID 0x1a86, PID 0x5512) takes 32-byte bulk packets on endpoint 0x02, each a command
byte and its data: ``A6`` carries bytes for the board (which arrive as 32-byte frames),
``A0`` asks for a status that endpoint 0x82 then answers in 6 bytes. The parallel mode
is set with the vendor request ``B1``; data sent before it is lost (and counted).

``SFS_CAM_USB_EMULATOR`` makes :func:`drivers.lihuiyu.usb.usb_backend` hand out one shared
emulator per process: ``1`` or a query of :class:`EmulatorConfig` and
:class:`~drivers.lihuiyu.emulator.board.BoardConfig` fields, e.g.
``devices=2&serials=A1,B2&time_scale=0.001&crc_error_at=5``.
"""

from __future__ import annotations

import errno
import time
import urllib.parse
from dataclasses import dataclass, fields
from types import SimpleNamespace

import usb.backend
from usb.core import USBError, USBTimeoutError

from drivers.lihuiyu.emulator.board import BoardConfig, EmulatedBoard, Unplugged

__all__ = ["EmulatorConfig", "EmulatedBackend", "config_from_query", "VENDOR", "PRODUCT"]

VENDOR, PRODUCT = 0x1A86, 0x5512


@dataclass
class EmulatorConfig:
    devices: int = 1
    serials: str = ""  # comma-separated serial strings (a real CH341 usually has none)
    access_denied: bool = False  # as when no udev rule gives this user the device
    latency_ms: float = 0.0  # added to every read: a USB round trip (full speed: about 1 ms)


def config_from_query(query: str) -> tuple[EmulatorConfig, BoardConfig]:
    """Both configs from ``key=value&…`` (``1`` or empty: the defaults)."""
    emu, board = EmulatorConfig(), BoardConfig()
    if query.strip() in ("", "1"):
        return emu, board
    known = {f.name: emu for f in fields(EmulatorConfig)} | {f.name: board for f in fields(BoardConfig)}
    for key, values in urllib.parse.parse_qs(query, keep_blank_values=True).items():
        if key not in known:
            raise ValueError(f"unknown USB emulator option {key!r} (options: {', '.join(sorted(known))})")
        target, raw = known[key], values[-1]
        cur = getattr(target, key)
        try:
            value = (raw.lower() in ("1", "true", "yes")) if isinstance(cur, bool) else raw if isinstance(cur, str) \
                else type(cur)(float(raw))
        except ValueError:
            raise ValueError(f"USB emulator option {key}={raw!r} is not a number") from None
        setattr(target, key, value)
    return emu, board


def _err(text: str, code: int, no: int) -> USBError:
    return USBError(text, code, no)


def _gone() -> USBError:
    return _err("No such device (it may have been disconnected)", -4, errno.ENODEV)


class _Device:
    def __init__(self, n: int, serial: str | None, board: EmulatedBoard):
        self.bus, self.address = 1, n + 2
        self.serial = serial
        self.board = board
        self.claimed_by: object | None = None
        self.parallel = False  # the CH341's EPP mode, set by vendor request B1
        self.before_init = 0  # bytes sent before it
        self.epp = bytearray()
        self.answers: list[bytes] = []
        self.configured = 0


class EmulatedBackend(usb.backend.IBackend):
    """pyusb backend of ``devices`` emulated lasers; ``boards[i]`` is the i-th one's board."""

    def __init__(self, emu: EmulatorConfig | None = None, board: BoardConfig | None = None):
        super().__init__()
        self.cfg = emu or EmulatorConfig()
        serials = [s for s in self.cfg.serials.split(",") if s]
        self._devices = [_Device(k, serials[k] if k < len(serials) else None, EmulatedBoard(board))
                         for k in range(self.cfg.devices)]

    @property
    def boards(self) -> list[EmulatedBoard]:
        return [d.board for d in self._devices]

    # enumeration and descriptors -------------------------------------------------------------
    def enumerate_devices(self):
        return [d for d in self._devices if not d.board.gone]

    def get_device_descriptor(self, dev: _Device):
        return SimpleNamespace(bLength=18, bDescriptorType=1, bcdUSB=0x0110, bDeviceClass=0xFF, bDeviceSubClass=0,
                               bDeviceProtocol=0, bMaxPacketSize0=8, idVendor=VENDOR, idProduct=PRODUCT,
                               bcdDevice=0x0304, iManufacturer=0, iProduct=0, iSerialNumber=3 if dev.serial else 0,
                               bNumConfigurations=1, address=dev.address, bus=dev.bus, port_number=dev.address,
                               port_numbers=(dev.address,), speed=2)

    def get_configuration_descriptor(self, dev: _Device, config: int):
        return SimpleNamespace(bLength=9, bDescriptorType=2, wTotalLength=39, bNumInterfaces=1, bConfigurationValue=1,
                               iConfiguration=0, bmAttributes=0x80, bMaxPower=48, extra_descriptors=[])

    def get_interface_descriptor(self, dev: _Device, intf: int, alt: int, config: int):
        if intf != 0 or alt != 0:
            raise IndexError("the CH341 has one interface")
        return SimpleNamespace(bLength=9, bDescriptorType=4, bInterfaceNumber=0, bAlternateSetting=0, bNumEndpoints=3,
                               bInterfaceClass=0xFF, bInterfaceSubClass=1, bInterfaceProtocol=2, iInterface=0,
                               extra_descriptors=[])

    def get_endpoint_descriptor(self, dev: _Device, ep: int, intf: int, alt: int, config: int):
        addr, attr = ((0x82, 2), (0x02, 2), (0x81, 3))[ep]
        return SimpleNamespace(bLength=7, bDescriptorType=5, bEndpointAddress=addr, bmAttributes=attr,
                               wMaxPacketSize=32, bInterval=1, bRefresh=0, bSynchAddress=0, extra_descriptors=[])

    # handles ---------------------------------------------------------------------------------------
    def open_device(self, dev: _Device):
        if dev.board.gone:
            raise _gone()
        if self.cfg.access_denied:
            raise _err("Access denied (insufficient permissions)", -3, errno.EACCES)
        return SimpleNamespace(dev=dev)

    def close_device(self, handle) -> None:
        if handle.dev.claimed_by is handle:
            handle.dev.claimed_by = None

    def set_configuration(self, handle, value: int) -> None:
        self._live(handle).configured = value

    def get_configuration(self, handle) -> int:
        return self._live(handle).configured

    def claim_interface(self, handle, intf: int) -> None:
        dev = self._live(handle)
        if dev.claimed_by is not None and dev.claimed_by is not handle:
            raise _err("Resource busy", -6, errno.EBUSY)
        dev.claimed_by = handle

    def release_interface(self, handle, intf: int) -> None:
        if handle.dev.claimed_by is handle:
            handle.dev.claimed_by = None

    def is_kernel_driver_active(self, handle, intf: int) -> bool:
        return False

    def detach_kernel_driver(self, handle, intf: int) -> None:
        pass

    def attach_kernel_driver(self, handle, intf: int) -> None:
        pass

    def reset_device(self, handle) -> None:
        self._live(handle)

    def clear_halt(self, handle, ep: int) -> None:
        pass

    def _live(self, handle) -> _Device:
        if handle.dev.board.gone:
            raise _gone()
        return handle.dev

    def _mine(self, handle) -> _Device:
        dev = self._live(handle)
        if dev.claimed_by is not handle:
            raise _err("Access denied: the interface is not claimed", -3, errno.EACCES)
        return dev

    # transfers --------------------------------------------------------------------------------------
    def bulk_write(self, handle, ep: int, intf: int, data, timeout: int) -> int:
        dev = self._mine(handle)
        if ep != 0x02:
            raise _err("Pipe error", -9, errno.EPIPE)
        raw = bytes(data)
        try:
            for k in range(0, len(raw), 32):  # the bulk endpoint's packets: a command byte and its data
                chunk = raw[k:k + 32]
                if chunk[0] == 0xA6:
                    if not dev.parallel:
                        dev.before_init += len(chunk) - 1
                        continue
                    dev.epp += chunk[1:]
                    while len(dev.epp) >= 32:
                        frame, dev.epp = bytes(dev.epp[:32]), dev.epp[32:]
                        dev.board.receive(frame)
                elif chunk[0] == 0xA0:
                    code = dev.board.status()
                    if code is not None:
                        dev.answers.append(bytes([0xFF, code, 0, 0, 0, 0]))
        except Unplugged:
            raise _gone() from None
        return len(raw)

    def bulk_read(self, handle, ep: int, intf: int, buff, timeout: int) -> int:
        dev = self._mine(handle)
        if ep != 0x82:
            raise _err("Pipe error", -9, errno.EPIPE)
        if self.cfg.latency_ms:
            time.sleep(self.cfg.latency_ms / 1000.0)
        if not dev.answers:
            raise USBTimeoutError("Operation timed out", -7, errno.ETIMEDOUT)
        answer = dev.answers.pop(0)
        n = min(len(buff), len(answer))
        buff[:n] = type(buff)(buff.typecode, answer[:n])
        return n

    def ctrl_transfer(self, handle, bmRequestType: int, bRequest: int, wValue: int, wIndex: int, data,
                      timeout: int) -> int:
        dev = self._live(handle)
        if bmRequestType == 0x40 and bRequest == 0xB1:  # init the parallel port (EPP 1.9)
            dev.parallel = True
            dev.epp.clear()
            return 0
        if bmRequestType == 0x40 and bRequest == 0x9A:  # parallel mode register
            return 0
        reply: bytes | None = None
        if bmRequestType == 0xC0 and bRequest == 0x5F:  # chip version
            reply = bytes([0x30, 0x00])
        elif bmRequestType == 0x80 and bRequest == 0x06 and wValue >> 8 == 3:  # a string descriptor
            index = wValue & 0xFF
            if index == 0:
                reply = bytes([4, 3, 0x09, 0x04])  # English (US)
            elif index == 3 and dev.serial:
                text = dev.serial.encode("utf-16-le")
                reply = bytes([2 + len(text), 3]) + text
        if reply is None:
            raise _err("Pipe error", -9, errno.EPIPE)
        n = min(len(data), len(reply))
        data[:n] = type(data)(data.typecode, reply[:n])
        return n
