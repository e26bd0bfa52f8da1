"""A shop console server in this process, on a free port, with simulated lasers (a helper
module for the console tests, not tests)."""

import secrets
import threading
import time

import httpx
import uvicorn

from sfs_cam.console_app import console_app
from sfs_cam.lasers import Laser


class ConsoleServer:
    """``lasers`` : name → sim:// URL, or (URL, machine profile). ``base`` is the page's address;
    ``lasers[name].sim.sim`` the simulator; ``refused`` the (path, reason) of every request its
    guard refused. ``app`` : build the ASGI app another way (a test's unguarded control)."""

    def __init__(self, db, lasers, token=None, app=None):
        self.lasers = {n: Laser(n, u, db) if isinstance(u, str) else Laser(n, u[0], db, u[1])
                       for n, u in lasers.items()}
        self.token = token or secrets.token_urlsafe(12)
        self.refused = []
        self.closing = threading.Event()
        made = (app or console_app)(self.lasers, db, self.token, on_refused=lambda p, r: self.refused.append((p, r)),
                                    closing=self.closing)
        self.server = uvicorn.Server(uvicorn.Config(made, host="127.0.0.1", port=0, log_level="warning"))
        self.thread = threading.Thread(target=self.server.run, daemon=True)
        self.thread.start()
        end = time.monotonic() + 20
        while not self.server.started:
            assert time.monotonic() < end, "the console server did not start"
            time.sleep(0.02)
        self.port = self.server.servers[0].sockets[0].getsockname()[1]
        self.base = f"http://127.0.0.1:{self.port}"

    def headers(self):
        return {"X-SFS-Token": self.token}

    def post(self, path, body=None, timeout=10):
        """A JSON POST as the console's page sends it."""
        return httpx.post(f"{self.base}{path}", json=body or {}, headers=self.headers(), timeout=timeout)

    def get(self, path, timeout=10):
        return httpx.get(f"{self.base}{path}", headers=self.headers(), timeout=timeout)

    def close(self):
        self.closing.set()
        self.server.should_exit = True
        self.thread.join(10)
        for lz in self.lasers.values():
            lz.close()
