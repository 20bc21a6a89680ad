"""Rig I/O: the serial protocol, the host client, the virtual rig, recorded runs and clock sync.

The protocol and the host: ``protocol``, ``client``. The virtual rig: ``firmware_sim`` (the C
firmware in Python), ``faults``, ``virtual_rig``, ``transport`` (the ``sim://`` port and the
pseudo-terminal server). A recorded run: ``record``, ``sequence``, ``characterise``,
``run_folder`` (its files and synced table) and ``sync`` (camera clock to rig clock by LED blinks).

Naming this package in ``serial.protocol_handler_packages`` lets pyserial open ``sim://`` URLs
through :mod:`softact.rig.protocol_sim`, importing the simulator only when one is opened.
"""

import serial

if __name__ not in serial.protocol_handler_packages:
    serial.protocol_handler_packages.append(__name__)

__all__: list[str] = []
