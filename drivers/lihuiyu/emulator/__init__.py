"""An emulated M2-Nano below pyusb: its decoder, the board, the USB backend."""
