"""The simulator on a pseudo-terminal, so any program can open it like a real port."""

from __future__ import annotations

import os
import threading
import tty

from drivers.grbl.sim.controller import GrblSim, SimConfig

__all__ = ["PtySim"]


class PtySim:
    """A :class:`GrblSim` behind a raw pseudo-terminal; ``device`` is the path to open."""

    def __init__(self, cfg: SimConfig | None = None):
        import pty

        self.master, self.slave = pty.openpty()
        tty.setraw(self.slave)
        tty.setraw(self.master)
        self.device = os.ttyname(self.slave)
        self.sim = GrblSim(cfg)
        self.error: OSError | None = None
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._host_to_sim, daemon=True),
                         threading.Thread(target=self._sim_to_host, daemon=True)]
        for t in self._threads:
            t.start()

    def _host_to_sim(self) -> None:
        import select

        while not self._stop.is_set():
            r, _, _ = select.select([self.master], [], [], 0.05)
            if r:
                try:
                    data = os.read(self.master, 4096)
                except OSError as exc:  # we hold the slave open, so this is a real fault
                    self._broken(exc)
                    return
                if data:
                    try:
                        self.sim.wire.send(data)
                    except ConnectionError:
                        return

    def _sim_to_host(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.sim.wire.read(4096, timeout=0.05)
            except ConnectionError:
                return
            if data:
                try:
                    os.write(self.master, data)
                except OSError as exc:
                    self._broken(exc)
                    return

    def _broken(self, exc: OSError) -> None:
        """The pseudo-terminal failed: the device stops answering, and says why in ``error``."""
        if not self._stop.is_set():
            self.error = exc

    def close(self) -> None:
        self._stop.set()
        self.sim.close()
        for t in self._threads:
            t.join(timeout=1)
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass
