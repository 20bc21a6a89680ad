"""Rig I/O: the serial protocol, the host client, the virtual rig, clock sync and recorded runs.

``sim://`` URLs open the virtual rig through pyserial's own URL handlers: this package is named
in ``serial.protocol_handler_packages`` and holds the handler module
(:mod:`softact.rig.protocol_sim`), so ``serial.serial_for_url("sim://?seed=1")`` and
:class:`softact.rig.client.RigClient` reach the virtual rig through the same code path as a real
port, and the simulator is imported only when such a URL is opened.
"""

import serial

if __name__ not in serial.protocol_handler_packages:
    serial.protocol_handler_packages.append(__name__)

__all__: list[str] = []
