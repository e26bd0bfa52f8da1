"""A Lihuiyu M2-Nano over USB through pyusb: finding it, claiming it, packets and statuses.

Ports are URLs as for serial: ``usb://lihuiyu`` (the first board found),
``usb://lihuiyu?index=1`` (the second, in the bus's order), ``usb://lihuiyu?serial=A1``
(where the CH341 has a serial string); ``timeout`` (s) bounds each transfer. The
interface is claimed (no other program can drive the laser meanwhile) and released on
every way out, including errors. The backend is pyusb's default (libusb), or the
emulator of :mod:`drivers.lihuiyu.emulator.backend` when ``SFS_CAM_USB_EMULATOR`` is set.
"""

from __future__ import annotations

import errno
import os
import urllib.parse
from dataclasses import dataclass

import usb.core
import usb.util

from drivers.lihuiyu.codes import frame
from sfs_base.errors import ConnectionFailed

__all__ = ["UsbTarget", "LhyLink", "parse_usb_url", "usb_backend", "list_usb_lasers", "UDEV_RULE"]

VENDOR, PRODUCT = 0x1A86, 0x5512
EP_OUT, EP_IN = 0x02, 0x82
UDEV_RULE = 'SUBSYSTEM=="usb", ATTRS{idVendor}=="1a86", ATTRS{idProduct}=="5512", MODE="0660", GROUP="plugdev"'

_shared: dict[str, object] = {}


@dataclass(frozen=True)
class UsbTarget:
    """Which board a ``usb://`` URL names, and how long a transfer may take (s)."""

    index: int | None = None
    serial: str | None = None
    timeout: float = 1.5


def parse_usb_url(url: str) -> UsbTarget:
    parts = urllib.parse.urlsplit(url)
    if parts.scheme != "usb" or parts.netloc not in ("lihuiyu", "m2nano"):
        raise ConnectionFailed(f"cannot open {url}: a USB laser is usb://lihuiyu[?index=N|serial=S]")
    q = {k: v[-1] for k, v in urllib.parse.parse_qs(parts.query).items()}
    bad = set(q) - {"index", "serial", "timeout"}
    if bad:
        raise ConnectionFailed(f"cannot open {url}: unknown option {sorted(bad)[0]!r} (index, serial, timeout)")
    try:
        index = int(q["index"]) if "index" in q else None
        timeout = float(q.get("timeout", 1.5))
    except ValueError:
        raise ConnectionFailed(f"cannot open {url}: index and timeout are numbers") from None
    if index is not None and index < 0 or timeout <= 0:
        raise ConnectionFailed(f"cannot open {url}: index ≥ 0 and timeout > 0")
    return UsbTarget(index, q.get("serial"), timeout)


def usb_backend() -> object | None:
    """The emulator when ``SFS_CAM_USB_EMULATOR`` is set (one per setting and process), else
    None: pyusb's own choice."""
    query = os.environ.get("SFS_CAM_USB_EMULATOR")
    if query is None:
        return None
    if query not in _shared:
        from drivers.lihuiyu.emulator.backend import EmulatedBackend, config_from_query

        try:
            _shared[query] = EmulatedBackend(*config_from_query(query))
        except ValueError as exc:
            raise ConnectionFailed(f"SFS_CAM_USB_EMULATOR: {exc}") from None
    return _shared[query]


def _serial(dev: usb.core.Device) -> str | None:
    if not dev.iSerialNumber:
        return None
    try:
        return usb.util.get_string(dev, dev.iSerialNumber)
    except (usb.core.USBError, ValueError):
        return None


def _find(backend: object | None) -> list[usb.core.Device]:
    try:
        return list(usb.core.find(find_all=True, idVendor=VENDOR, idProduct=PRODUCT, backend=backend))
    except usb.core.NoBackendError:
        raise ConnectionFailed("no USB library found: install libusb-1.0 (Debian: apt install libusb-1.0-0)") from None
    except usb.core.USBError as exc:
        raise ConnectionFailed(f"the USB bus cannot be read: {exc.strerror}") from None


def list_usb_lasers(backend: object | None = None) -> list[dict]:
    """Lihuiyu boards on the bus: index, bus, address, serial."""
    backend = backend if backend is not None else usb_backend()
    return [{"url": f"usb://lihuiyu?index={k}", "bus": d.bus, "address": d.address, "serial": _serial(d)}
            for k, d in enumerate(_find(backend))]


def _denied(url: str, dev: usb.core.Device) -> ConnectionFailed:
    return ConnectionFailed(
        f"cannot open {url}: permission denied on USB device 1a86:5512 (bus {dev.bus} address {dev.address}); "
        f"no udev rule gives you the laser: put {UDEV_RULE} in /etc/udev/rules.d/99-lihuiyu.rules, run "
        "'sudo udevadm control --reload && sudo udevadm trigger', add yourself to plugdev and plug the laser in again")


class LhyLink:
    """An open, claimed board. Use as a context manager, or call :meth:`close`."""

    def __init__(self, dev: usb.core.Device, url: str, timeout: float):
        self.dev, self.url = dev, url
        self.timeout_ms = int(timeout * 1000)
        self.claimed = False

    @classmethod
    def open(cls, url: str, backend: object | None = None) -> LhyLink:
        target = parse_usb_url(url)
        backend = backend if backend is not None else usb_backend()
        found = _find(backend)
        if not found:
            raise ConnectionFailed(f"cannot open {url}: no Lihuiyu laser (USB 1a86:5512) found; is it plugged in "
                                   "and switched on? ('sfs-cam ports' lists what is there)")
        if target.serial is not None:
            match = [d for d in found if _serial(d) == target.serial]
            if not match:
                have = ", ".join(str(_serial(d)) for d in found)
                raise ConnectionFailed(f"cannot open {url}: no board with serial {target.serial!r} (found: {have})")
            dev = match[0]
        else:
            k = target.index or 0
            if k >= len(found):
                raise ConnectionFailed(f"cannot open {url}: index {k}, but {len(found)} board(s) found "
                                       f"(index 0..{len(found) - 1})")
            dev = found[k]
        link = cls(dev, url, target.timeout)
        try:
            link._claim()
        except BaseException:
            link.close()
            raise
        return link

    def _claim(self) -> None:
        try:
            try:
                self.dev.set_configuration()
            except usb.core.USBError as exc:
                if exc.errno != errno.EBUSY:  # busy: already configured, e.g. by the kernel
                    raise
            if self.dev.is_kernel_driver_active(0):
                self.dev.detach_kernel_driver(0)
            usb.util.claim_interface(self.dev, 0)
            self.claimed = True
            self.dev.ctrl_transfer(0x40, 0xB1, 0x0102, 0, None, self.timeout_ms)  # parallel port, EPP 1.9
        except usb.core.USBError as exc:
            if exc.errno == errno.EACCES:
                raise _denied(self.url, self.dev) from None
            if exc.errno == errno.EBUSY:
                raise ConnectionFailed(f"cannot open {self.url}: another program (meerk40t, K40 Whisperer or "
                                       "another sfs-cam) has the laser") from None
            raise ConnectionFailed(f"cannot open {self.url}: {exc.strerror}") from None

    def status(self) -> int:
        """The board's status byte; 0 when it did not answer in time."""
        try:
            self.dev.write(EP_OUT, b"\xa0", self.timeout_ms)
            answer = self.dev.read(EP_IN, 6, self.timeout_ms)
        except usb.core.USBTimeoutError:
            return 0
        except usb.core.USBError as exc:
            raise self._lost(exc) from None
        return int(answer[1]) if len(answer) > 1 else 0

    def send(self, payload: bytes, corrupt: bool = False) -> None:
        """One 30-byte packet, framed with its CRC."""
        try:
            self.dev.write(EP_OUT, frame(payload, corrupt), self.timeout_ms)
        except usb.core.USBTimeoutError:
            raise ConnectionFailed(f"{self.url}: the board took no data for {self.timeout_ms} ms") from None
        except usb.core.USBError as exc:
            raise self._lost(exc) from None

    def _lost(self, exc: usb.core.USBError) -> ConnectionFailed:
        if exc.errno == errno.ENODEV:
            return ConnectionFailed(f"{self.url}: the laser is gone from USB (unplugged or switched off)")
        return ConnectionFailed(f"{self.url}: USB error: {exc.strerror}")

    def close(self) -> None:
        """Release the interface and the device's resources; never raises."""
        try:
            if self.claimed:
                usb.util.release_interface(self.dev, 0)
        except (usb.core.USBError, ValueError):
            pass
        self.claimed = False
        try:
            usb.util.dispose_resources(self.dev)
        except (usb.core.USBError, ValueError):
            pass

    def __enter__(self) -> LhyLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
