"""A simulated GRBL 1.1 controller, behind a pyserial URL (sim://) or a pseudo-terminal."""
