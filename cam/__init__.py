"""cam — from parts to laser jobs: profiles, perforation, kerf, nesting, cut order, G-code."""

import logging

# a library logs, an application decides where to (sfs-cam serve and queue run: a rotating file)
logging.getLogger(__name__).addHandler(logging.NullHandler())
