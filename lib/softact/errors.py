"""The project's own error types: an expected failure is a :class:`SoftactError`.

The ``softact`` command and the tests tell a failure the user can act on (a bad file, a refused
argument, a busy port) from a bug; each also derives from the built-in type code has always caught.
Messages name the file (row, column) or the argument and the reason; :func:`show` formats values.

>>> import numpy as np
>>> err = DataError(f"log.csv: row 3, column 'h_mm': not finite ({show(np.float64('inf'))})")
>>> isinstance(err, SoftactError), isinstance(err, ValueError), str(err)
(True, True, "log.csv: row 3, column 'h_mm': not finite (inf)")
>>> show(np.float64(0.1)), show(np.int64(3)), show("0.1x"), show(np.array([1.5, 2.0]))
('0.1', '3', "'0.1x'", '[1.5, 2.0]')
"""

from __future__ import annotations

import math

__all__ = ["SoftactError", "DataError", "MissingFileError", "UsageError", "DeviceError", "show"]


class SoftactError(Exception):
    """An expected failure with a message for the user (file or argument, and the reason)."""


class DataError(SoftactError, ValueError):
    """A file (or array) holds something the project cannot use: file, row, column, reason."""


class MissingFileError(SoftactError, FileNotFoundError):
    """A file or folder that was asked for does not exist."""

    def __str__(self) -> str:  # one message, not FileNotFoundError's "[Errno ...]" form
        return str(self.args[0]) if self.args else "file not found"


class UsageError(SoftactError, ValueError):
    """An argument, option or output path is refused."""


class DeviceError(SoftactError, RuntimeError):
    """A device (serial port, rig) cannot be used or refused a command."""


def show(value) -> str:
    """A value as messages show it: numbers plainly (floats round-trip, no numpy wrapper), text quoted."""
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        value = value.tolist()  # numpy scalar or array -> Python objects
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(show(v) for v in value) + "]"
    return repr(value)
