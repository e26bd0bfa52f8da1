"""The Lihuiyu M2-Nano's wire format: steps, distances, speed codes, packets and statuses.

The board (LHYMICRO-GL) moves in steps of 1/1000 inch, relative to where it is, with Y
growing away from its home corner (top left, where the K40 homes). Commands are ASCII
letters; a distance follows a direction letter as ``a``…``y`` (1–25 steps), ``|a``…``|z``
(26–51), three digits (52–254) and ``z`` for each further 255. The speed code
``CV…`` sets the period of the step timer: value = 65536 − (b + m·T) for a step period T
in ms, with the board's constants (the M2 equation of the board's own software, as
published by the meerk40t project: m = 12120, b by acceleration class; below 7 mm/s, or
at every speed in the "twitchless" form, the ``C``-suffixed form with b = 8, m = 12120/12).
meerk40t measured the real timer's slope at 11148: a code runs at ≈ 92 % of its nominal
speed, which is what the time estimates and the emulated board credit it with.

Data goes to the board in packets of 30 command bytes, framed by the CH341 as
``A6 00 <30 bytes> A6 <crc>`` (two EPP writes); the CRC is the 1-Wire CRC-8 of the 30
bytes. A status request ``A0`` is answered with 6 bytes, the status in the second.
"""

from __future__ import annotations

import math

from sfs_base.errors import InputError

__all__ = ["STEP_MM", "MIN_FEED", "MAX_FEED", "OK", "BUSY", "CRC_ERROR", "FINISHED", "POWER_LOW", "BAD_STATE",
           "M3_FINISHED", "PAUSE", "is_finished", "status_name", "crc8", "frame", "distance", "speed_code", "speed_of_code", "packets",
           "M", "M_MEASURED"]

STEP_MM = 25.4 / 1000.0  #: one board step (1/1000 inch) in mm
MIN_FEED = 24.0  #: mm/min: the slow speed code's floor (0.4 mm/s)
MAX_FEED = 14400.0  #: mm/min: 240 mm/s, the fastest vector speed the board's firmware takes

PACKET = 30  #: command bytes per packet
PAD = ord("F")  #: what fills a short last packet (the board's own no-op at the end of a job)
#: the board's pause: the head stops where it is and the same packet again goes on (meerk40t's ``PN``)
PAUSE = (b"PN" + bytes([PAD]) * PACKET)[:PACKET]

# status bytes, second byte of the answer to A0
OK = 0xCE  #: ready: the last packet was taken
BUSY = 0xEE  #: its buffer is full: wait
CRC_ERROR = 0xCF  #: the last packet failed its CRC: send it again
FINISHED = 0xEC  #: the job ran to its end and the board is idle
POWER_LOW = 0xEF  #: the board's supply is low (meerk40t's STATUS_POWER)
BAD_STATE = 0xCC  #: M3-Nano boards: ok / finished (meerk40t's STATUS_SERIAL_CORRECT_M3_FINISH)
M3_FINISHED = BAD_STATE


def is_finished(code: int) -> bool:
    """The board has run all it holds: the PEMP bit (0x02) clear, as meerk40t reads it
    (0xEC finished, 0xCC the M3-Nano's finished)."""
    return bool(code) and code & 0x02 == 0

_NAMES = {OK: "ok", BUSY: "busy", CRC_ERROR: "CRC error", FINISHED: "finished", POWER_LOW: "power low",
          M3_FINISHED: "ok/finished (M3-Nano)", 0: "no answer"}


def status_name(code: int) -> str:
    return _NAMES.get(code, f"unknown status 0x{code:02x}")


def _crc_table() -> list[int]:
    """The reflected 1-Wire (Dallas/Maxim) CRC-8, polynomial x^8 + x^5 + x^4 + 1."""
    table = []
    for b in range(256):
        crc = b
        for _ in range(8):
            crc = (crc >> 1) ^ 0x8C if crc & 1 else crc >> 1
        table.append(crc)
    return table


_TABLE = _crc_table()


def crc8(data: bytes) -> int:
    crc = 0
    for b in data:
        crc = _TABLE[crc ^ b]
    return crc


def frame(payload: bytes, corrupt: bool = False) -> bytes:
    """The USB bytes of one packet: ``A6 00 <30 bytes> A6 <crc>``."""
    if len(payload) != PACKET:
        raise ValueError(f"a packet is {PACKET} bytes, got {len(payload)}")
    crc = crc8(payload) ^ (0xFF if corrupt else 0)
    return bytes([0xA6, 0x00]) + payload + bytes([0xA6, crc])


def packets(data: bytes) -> list[bytes]:
    """``data`` cut into 30-byte packets, the last one padded with ``F``."""
    out = [data[k:k + PACKET] for k in range(0, len(data), PACKET)]
    if out and len(out[-1]) < PACKET:
        out[-1] = out[-1] + bytes([PAD]) * (PACKET - len(out[-1]))
    return out


def distance(steps: int) -> bytes:
    """The letters of a distance of ``steps`` ≥ 0 (empty for 0)."""
    if steps < 0:
        raise ValueError("a distance is never negative: the direction letter gives the sign")
    out = b"z" * (steps // 255)
    rest = steps % 255
    if rest == 0:
        return out
    if rest < 26:
        return out + bytes([96 + rest])
    if rest < 52:
        return out + b"|" + bytes([96 + rest - 25])
    return out + f"{rest:03d}".encode()


def _accel(mm_s: float) -> int:
    return 1 if mm_s <= 25.4 else 2 if mm_s <= 60 else 3 if mm_s < 127 else 4


def _b(accel: int) -> float:
    return {3: 5632.0, 4: 6144.0}.get(accel, 5120.0)


def _enc16(v: int) -> str:
    return f"{(v >> 8) & 0xFF:03d}{v & 0xFF:03d}"


M = 12120.0  #: the slope the board's own software computes speed codes with (nominal speeds)
#: the slope of the board's real timer, as meerk40t measured it (its ``fix_speeds``): a code
#: made with :data:`M` runs at M_MEASURED / M ≈ 92 % of its nominal speed
M_MEASURED = 11148.0
D_RATIO = 0.261199033289  # the diagonal correction the board's own software uses


def speed_code(feed_mm_min: float, source: str = "job", twitchless: bool = False) -> str:
    """The board's speed code for a vector feed. Refused outside what the board runs.

    twitchless : the ``C``-suffixed form at every speed (meerk40t's default; the board does not
        pause to "twitch" at direction changes), not only below 7 mm/s. The codes are the
        nominal ones the board's own software and meerk40t send (slope :data:`M`).
    """
    if not MIN_FEED <= feed_mm_min <= MAX_FEED:
        raise InputError(f"feed {feed_mm_min:g} mm/min is outside the M2-Nano's {MIN_FEED:g}–{MAX_FEED:g} mm/min",
                         source=source)
    v = feed_mm_min / 60.0
    period = 1.0 / (v / 25.4)  # ms per step, in the order meerk40t works it out (25.4 / v rounds apart)
    accel = _accel(v)
    slow = twitchless or v < 7.0
    b, m = (8.0, M / 12.0) if slow else (_b(accel), M)
    value = int(65536 - (b + m * period))
    step = min(int(math.floor(v) + 1), 128)
    diag = int(D_RATIO * m * period / step)
    return f"CV{_enc16(value)}{1 if slow else accel}{step:03d}{_enc16(diag)}" + ("C" if slow else "")


def speed_of_code(code: str, slope: float = M) -> float:
    """The feed (mm/min) a speed code from :func:`speed_code` runs at on a board whose timer
    has ``slope``: the nominal feed with :data:`M`, the measured real one with :data:`M_MEASURED`."""
    slow = code.endswith("C")
    digits = code[2:-1] if slow else code[2:]
    if not code.startswith("CV") or not digits.isdigit() or len(digits) != 16:
        raise ValueError(f"not an M2 speed code: {code!r}")
    value = int(digits[0:3]) * 256 + int(digits[3:6])
    accel = int(digits[6])
    b, m = (8.0, slope / 12.0) if slow else (_b(accel), slope)
    period = (65536 - value - b) / m
    return 60.0 * 25.4 / period
