"""pyserial's handler module for ``sim://`` URLs.

``serial.serial_for_url("sim://...")`` imports ``protocol_sim`` from each package named in
``serial.protocol_handler_packages`` and opens its ``Serial`` class; :mod:`softact.rig` names
itself there, so the virtual rig (:class:`softact.rig.transport.SimSerial`) is found when a
``sim://`` URL is opened and not before.

Examples
--------
>>> import serial
>>> port = serial.serial_for_url("sim://?seed=1", timeout=0.5)
>>> type(port).__name__, port.read(200).startswith(b"$HELLO,1,hbma_rig,")
('SimSerial', True)
>>> port.close()
"""

from softact.rig.transport import SimSerial as Serial

__all__ = ["Serial"]
