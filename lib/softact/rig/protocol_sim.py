"""pyserial's handler module for ``sim://`` URLs (found through :mod:`softact.rig`): its
``Serial`` is :class:`softact.rig.transport.SimSerial`."""

from softact.rig.transport import SimSerial as Serial

__all__ = ["Serial"]
