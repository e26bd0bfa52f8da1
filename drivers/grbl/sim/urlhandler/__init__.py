"""pyserial URL handlers of sfs-cam: the ``sim://`` scheme (a simulated GRBL laser).

pyserial looks a scheme ``X`` up as ``<package>.protocol_X`` in the packages listed in
``serial.protocol_handler_packages``; importing this package adds it there.
"""

import serial

if __name__ not in serial.protocol_handler_packages:
    serial.protocol_handler_packages.append(__name__)
