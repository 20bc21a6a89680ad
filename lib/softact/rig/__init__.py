"""Rig I/O: the serial protocol, the host client, the virtual rig, recorded runs and clock sync.

================  ================================================================================
``protocol``      the serial protocol: framing, checksums, commands and messages
``client``        the host client (:class:`~softact.rig.client.RigClient`), on any serial URL
``firmware_sim``  the firmware in Python, byte for byte the C firmware
``faults``        the faults the virtual rig injects, and their application to a link's bytes
``virtual_rig``   the firmware, the actuator twin and the camera on one virtual clock
``transport``     the ``sim://`` pyserial port and the pseudo-terminal server
``protocol_sim``  pyserial's handler module for ``sim://`` URLs
``record``        the recorder that writes a run folder as data arrives; camera sources
``sequence``      a recorded run: a schedule or a policy driven through the client
``characterise``  a characterisation, recorded (``softact characterise``)
``run_folder``    run folders: their files, the synced table, loading
``sync``          the camera clock mapped to the rig's by the LED blinks
================  ================================================================================

``sim://`` URLs open the virtual rig through pyserial's own URL handlers: this package is named
in ``serial.protocol_handler_packages`` and holds the handler module, so the simulator is imported
only when such a URL is opened.
"""

import serial

if __name__ not in serial.protocol_handler_packages:
    serial.protocol_handler_packages.append(__name__)

__all__: list[str] = []
