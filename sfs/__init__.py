"""sfs — the design core of sfs-cam: force diagram → labyrinths → reciprocal → shellular surface."""

import logging

# a library logs, an application decides where to (sfs-cam serve and queue run: a rotating file)
logging.getLogger(__name__).addHandler(logging.NullHandler())

__version__ = "0.1.0"
