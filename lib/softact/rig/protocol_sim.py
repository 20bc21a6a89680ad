"""pyserial's handler module for ``sim://`` URLs: ``serial.serial_for_url("sim://...")``
imports ``protocol_sim`` from each package in ``serial.protocol_handler_packages`` (where
:mod:`softact.rig` names itself) and opens its ``Serial``: :class:`softact.rig.transport.SimSerial`.
"""

from softact.rig.transport import SimSerial as Serial

__all__ = ["Serial"]
