"""Controllers sharing one interface: ``command(target, measurement=None, dt=...)`` and ``reset()``."""

from softact.control.fuzzy import FuzzyGainPID, FuzzyPID, FuzzySurface
from softact.control.pid import PID, Controller, PIDGains

__all__ = ["Controller", "PID", "PIDGains", "FuzzyGainPID", "FuzzyPID",
           "FuzzySurface"]
