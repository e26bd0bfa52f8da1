"""What the simulated GRBL does with a ``$`` line: reports (``$$ $# $G $I $N``), check
mode, unlock, homing, sleep, jogging, restoring defaults and storing settings, with GRBL
1.1h's state rules and error codes (``system.c``, ``settings.c``)."""

from __future__ import annotations

from drivers.grbl.sim.interpreter import SimController, gcode_block

__all__ = ["default_settings", "system_command", "status_report", "apply_override"]

_OVERRIDES = {0x90: ("f", None), 0x91: ("f", 10), 0x92: ("f", -10), 0x93: ("f", 1), 0x94: ("f", -1),
              0x95: ("r", 100), 0x96: ("r", 50), 0x97: ("r", 25),
              0x99: ("s", None), 0x9A: ("s", 10), 0x9B: ("s", -10), 0x9C: ("s", 1), 0x9D: ("s", -1)}


def default_settings(max_s: float, laser: bool, feed: float, accel: float, status_mask: int, jd: float,
                     homing: bool) -> dict[int, float]:
    """The 34 settings of GRBL 1.1h (``$$``), generic defaults with the given machine."""
    s: dict[int, float] = {0: 10, 1: 25, 2: 0, 3: 0, 4: 0, 5: 0, 6: 0, 10: status_mask, 11: jd, 12: 0.002, 13: 0,
                           20: 0, 21: 0, 22: int(homing), 23: 0, 24: 25.0, 25: 500.0, 26: 250, 27: 1.0,
                           30: max_s, 31: 0, 32: int(laser)}
    for axis in range(3):
        s[100 + axis], s[110 + axis], s[120 + axis], s[130 + axis] = 250.0, feed, accel, 200.0
    return s


def system_command(sim: SimController, s: str) -> str | None:
    """GRBL's answer to a ``$`` line (None: it comes later, as ``$H``'s at the end of the cycle)."""
    st = sim.state
    rest = s[1:]
    if rest == "":
        sim.emit("[HLP:$$ $# $G $I $N $x=val $Nx=line $J=line $SLP $C $X $H ~ ! ? ctrl-x]")
        return "ok"
    if rest.startswith("J"):
        if st not in ("Idle", "Jog"):
            return "error:8"
        if not rest.startswith("J="):
            return "error:3"
        reply, segs = gcode_block(sim, rest[2:], jog=True)
        if reply == "ok" and segs:
            sim.queue(segs)
        return reply
    if rest in ("$", "G", "C", "X"):
        if rest == "$":
            if st in ("Run", "Jog") or st.startswith("Hold"):
                return "error:8"
            for k in sorted(sim.settings):
                v = sim.settings[k]
                sim.emit(f"${k}={v:.3f}" if isinstance(v, float) and not float(v).is_integer() or k in (11, 12, 24, 25, 27)
                         or 100 <= k < 140 else f"${k}={int(v)}")
        elif rest == "G":
            m = sim.modal
            sim.emit(f"[GC:G{m.motion} G{54 + m.wcs} G17 G{20 if m.inches else 21} G{90 if m.absolute else 91} "
                     f"G{93 if m.inverse_time else 94} M{m.laser} M{m.coolant} T{m.tool} F{m.feed:g} S{m.s:g}]")
        elif rest == "C":
            if st == "Check":
                sim.emit("[MSG:Disabled]")
                sim.reset_after_reply = True
            elif st != "Idle":
                return "error:8"
            else:
                sim.state = "Check"
                sim.emit("[MSG:Enabled]")
        elif rest == "X":
            if st == "Alarm":
                sim.emit("[MSG:Caution: Unlocked]")
                sim.state, sim.alarm = "Idle", 0
        return "ok"
    if st not in ("Idle", "Alarm"):
        return "error:8"
    if rest == "#":
        m = sim.modal
        for k, o in enumerate(m.offsets):
            sim.emit(f"[G{54 + k}:{o[0]:.3f},{o[1]:.3f},0.000]")
        sim.emit(f"[G28:{m.g28[0]:.3f},{m.g28[1]:.3f},0.000]")
        sim.emit(f"[G30:{m.g30[0]:.3f},{m.g30[1]:.3f},0.000]")
        sim.emit(f"[G92:{m.g92[0]:.3f},{m.g92[1]:.3f},0.000]")
        sim.emit("[TLO:0.000]")
        sim.emit("[PRB:0.000,0.000,0.000:0]")
        return "ok"
    if rest == "H":
        if not sim.settings.get(22):
            return "error:5"
        if sim.cfg.home_time > 0:  # the cycle runs (state Home); its ok comes when it is done
            sim.state, sim.homing_left = "Home", sim.cfg.home_time
            return None
        sim.home()
        return "ok"
    if rest == "I":
        if sim.cfg.grblhal:
            sim.emit("[VER:1.1f.20240101:]")
            sim.emit(f"[OPT:VNMZL,{sim.cfg.planner},{sim.cfg.rx_size},3]")
        else:
            sim.emit("[VER:1.1h.20190825:]")
            sim.emit(f"[OPT:V,{sim.cfg.planner},{sim.cfg.rx_size}]")
        return "ok"
    if rest == "SLP":
        sim.state = "Sleep"
        sim.emit("[MSG:Sleeping]")
        return "ok"
    if rest.startswith("RST="):
        if rest[4:] not in ("$", "#", "*"):
            return "error:3"
        sim.emit("[MSG:Restoring defaults]")
        sim.restore_defaults(rest[4:])
        sim.reset_after_reply = True
        return "ok"
    if rest == "N":
        sim.emit("$N0=")
        sim.emit("$N1=")
        return "ok"
    if rest.startswith("N"):
        return "error:3" if "=" not in rest else ("ok" if st == "Idle" else "error:8")
    key, eq, value = rest.partition("=")
    try:
        number = float(key)
    except ValueError:
        return "error:2"
    if not eq:
        return "error:3"
    try:
        v = float(value)
    except ValueError:
        return "error:2"
    return _store_setting(sim, int(number), v)


def _store_setting(sim: SimController, k: int, v: float) -> str:
    if v < 0:
        return "error:4"
    if k not in sim.settings:
        return "error:3"
    if k == 0 and int(v) < 3:
        return "error:6"
    if k == 20 and int(v) and not sim.settings.get(22):
        return "error:10"
    sim.settings[k] = v if k in (11, 12, 24, 25, 27) or k >= 100 else int(v)
    if k == 22 and not int(v):
        sim.settings[20] = 0
    return "ok"


def status_report(sim: SimController) -> str:
    """The ``<…>`` answer to ``?``: state, position, Bf (``$10``), FS, Pn, and WCO / Ov every
    few reports, as ``report.c`` does."""
    x, y = sim.position()
    run = sim.state in ("Run", "Jog") and sim.planner and not sim.stalled
    b = sim.planner[0] if sim.planner else None
    feed = (sim.cfg.rapid if b and b.rapid else (b.feed if b else 0.0)) if run else 0.0
    power = b.power if run and b else 0.0
    mask = int(sim.settings[10])
    wco = sim.modal.wco()
    if mask & 1:
        parts = [sim.state, f"MPos:{x:.3f},{y:.3f},0.000"]
    else:
        parts = [sim.state, f"WPos:{x - wco[0]:.3f},{y - wco[1]:.3f},0.000"]
    if mask & 2:
        parts.append(f"Bf:{sim.cfg.planner - len(sim.planner)},{sim.cfg.rx_size - len(sim.rx)}")
    parts.append(f"FS:{feed:.0f},{power:.0f}")
    if sim.state.startswith("Door") and sim.state != "Door:0":
        parts.append("Pn:D")
    busy = sim.state not in ("Idle", "Alarm", "Check", "Sleep")
    k = sim.reports
    sim.reports += 1
    if k % (30 if busy else 10) == 0:
        parts.append(f"WCO:{wco[0]:.3f},{wco[1]:.3f},0.000")
    elif k % (20 if busy else 10) == 1:
        o = sim.overrides
        parts.append(f"Ov:{o['f']},{o['r']},{o['s']}")
    return "<" + "|".join(parts) + ">"


def apply_override(overrides: dict[str, int], byte: int) -> None:
    """A real-time override byte (0x90–0x9D): feed 10–200 %, rapid 25/50/100 %, spindle 10–200 %."""
    if byte not in _OVERRIDES:
        return
    key, step = _OVERRIDES[byte]
    if step is None:
        overrides[key] = 100
    elif key == "r":
        overrides[key] = step
    else:
        overrides[key] = min(200, max(10, overrides[key] + step))
