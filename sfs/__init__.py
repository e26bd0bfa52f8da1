"""sfs — the design core of sfs-cam: force diagram → labyrinths → reciprocal → shellular surface."""

__version__ = "0.1.0"
