"""A shop console server in this process, on a free port, with simulated lasers (a helper
module for the console tests, not tests)."""

import threading
import time

import uvicorn

from sfs_cam.console_app import console_app
from sfs_cam.lasers import Laser


class ConsoleServer:
    """``lasers`` : name → sim:// URL, or (URL, machine profile). ``base`` is the page's address;
    ``lasers[name].sim.sim`` the simulator."""

    def __init__(self, db, lasers, token=None):
        self.lasers = {n: Laser(n, u, db) if isinstance(u, str) else Laser(n, u[0], db, u[1])
                       for n, u in lasers.items()}
        self.token = token
        self.server = uvicorn.Server(uvicorn.Config(console_app(self.lasers, db, token), host="127.0.0.1", port=0,
                                                    log_level="warning"))
        self.thread = threading.Thread(target=self.server.run, daemon=True)
        self.thread.start()
        end = time.monotonic() + 20
        while not self.server.started:
            assert time.monotonic() < end, "the console server did not start"
            time.sleep(0.02)
        port = self.server.servers[0].sockets[0].getsockname()[1]
        self.base = f"http://127.0.0.1:{port}"

    def headers(self):
        return {"Authorization": f"Bearer {self.token}"} if self.token else {}

    def close(self):
        self.server.should_exit = True
        self.thread.join(10)
        for lz in self.lasers.values():
            lz.close()
