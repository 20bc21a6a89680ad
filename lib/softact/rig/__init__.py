"""Rig I/O: the serial protocol, the host client, the virtual rig, clock sync and recorded runs.

Importing this package registers the ``sim://`` URL scheme with pyserial, so
``serial.serial_for_url("sim://?seed=1")`` and :class:`softact.rig.client.RigClient` reach the
virtual rig through the same code path as a real port.
"""

from softact.rig import sim as _sim  # noqa: F401  (registers the sim:// URL handler)

__all__: list[str] = []
