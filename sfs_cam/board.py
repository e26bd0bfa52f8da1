"""The CLI's side of a USB laser whose power is set on its panel (the Lihuiyu M2-Nano)."""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Callable

from sfs_base.errors import InputError

if TYPE_CHECKING:
    from drivers.device import PanelStep
    from profiles import MachineProfile, MaterialProfile

__all__ = ["panel_powers", "panel_asker", "refuse_unattended_panel_changes"]


def panel_powers(material: MaterialProfile) -> dict[float, list[str]]:
    """The material's powers (%) in pass order, each with the operations cut at it."""
    out: dict[float, list[str]] = {}
    for op in ("engrave", "perforate", "cut"):
        out.setdefault(getattr(material, op).power, []).append(op)
    return out


def refuse_unattended_panel_changes(material: MaterialProfile, machine: MachineProfile) -> None:
    """A run nobody attends cannot stop for the operator to turn the panel's knob."""
    powers = panel_powers(material)
    if machine.power_control or len(powers) == 1:
        return
    text = ", then ".join(f"{p:g} % ({', '.join(ops)})" for p, ops in powers.items())
    raise InputError(f"{machine.name} has no power control and {material.name} needs {text}: each sheet would stop "
                     "for the panel to be set; stream the sheets with 'sfs-cam send' (it asks at each change) or use "
                     "a material with one power for every operation (e.g. cardstock-0.3-k40)")


def panel_asker() -> Callable[[PanelStep], bool]:
    """Ask the operator at a terminal to set the panel (the streamer has stopped the beam)."""

    def ask(step: PanelStep) -> bool:
        print(f"\nthe beam is off: set the panel to {step.power:.0f} % for {', '.join(step.kinds)}", flush=True)
        if not sys.stdin.isatty():
            raise InputError("not a terminal: nobody can set the panel power between passes")
        return input("continue? [y/N] ").strip().lower() in ("y", "yes")

    return ask
