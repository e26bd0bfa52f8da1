"""drivers — the lasers: G-code read as GRBL reads it, GRBL controllers (and a simulated one),
Lihuiyu boards over USB (and an emulated one), the registry of both, the shop's queue and worker."""

import logging

# a library logs, an application decides where to (sfs-cam serve and queue run: a rotating file)
logging.getLogger(__name__).addHandler(logging.NullHandler())
