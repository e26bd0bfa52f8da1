"""What the simulated GRBL can be set to, and reading that from a ``sim://`` URL:
``sim://?baud=115200&rx=128&planner=15&time_scale=0.01&error_line=40`` sets any field."""

from __future__ import annotations

import urllib.parse
from dataclasses import dataclass, fields

from drivers.gcode_lines import GRBL_LINE

__all__ = ["SimConfig", "config_from_url"]


@dataclass
class SimConfig:
    """Settings of the simulated controller (every field can be set from a ``sim://``
    query); the fault fields inject one fault each, counted from 1."""

    baud: int = 115200
    rx_size: int = 128
    planner: int = 15
    line_length: int = GRBL_LINE
    time_scale: float = 1.0  # motion durations are multiplied by this
    accel: float = 500.0  # mm/s² ($120/$121)
    max_feed: float = 6000.0  # $110/$111
    rapid: float = 6000.0
    junction_deviation: float = 0.01
    max_s: int = 1000
    laser_mode: bool = True
    status_mask: int = 1  # $10
    homing: bool = False  # $22: on, the controller starts in Alarm until homed
    home_time: float = 0.0  # machine seconds a homing cycle ($H) takes (scaled by time_scale); 0: at once
    grblhal: bool = False
    # fault injection (1-based counts)
    error_line: int = 0
    error_code: int = 20
    alarm_after: int = 0  # blocks executed
    alarm_code: int = 1
    door_after: int = 0
    disconnect_after: int = 0  # lines received
    stall_after: int = 0  # blocks executed: then the machine reports Run and stops moving
    lost_holds: int = 0  # feed holds that do not take (seen on grbl-sim while it parses buffered lines)
    latency_ms: float = 0.0
    corrupt_line: int = 0
    welcome: bool = True


_ALIASES = {"rx": "rx_size"}


def config_from_url(url: str) -> SimConfig:
    parts = urllib.parse.urlsplit(url)
    if parts.scheme != "sim":
        raise ValueError(f"expected a sim:// URL, got {url!r}")
    cfg = SimConfig()
    types = {f.name: f.type for f in fields(SimConfig)}
    for key, values in urllib.parse.parse_qs(parts.query).items():
        name = _ALIASES.get(key, key)
        if name not in types:
            raise ValueError(f"unknown sim:// option {key!r} (options: {', '.join(sorted(types))})")
        raw = values[-1]
        cur = getattr(cfg, name)
        try:
            value = (raw.lower() in ("1", "true", "yes")) if isinstance(cur, bool) else type(cur)(float(raw) if isinstance(cur, int) else raw)
        except ValueError:
            raise ValueError(f"sim:// option {key}={raw!r} is not a number") from None
        setattr(cfg, name, value)
    return cfg
