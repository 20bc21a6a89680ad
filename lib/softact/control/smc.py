"""Sliding-mode controller: the SMC baseline of seed 001 §3.2 (after its ref. [19]).

Sliding variable ``s = de/dt + lam e`` with ``e = target - measurement``; on ``s = 0`` the error
decays as ``exp(-lam t)``. The switching law acts on the command's rate,
``du/dt = eta sat(s / phi)``, so the command is continuous (no chattering reaches the valve):
inside the boundary layer ``|s| < phi`` it is the PI controller ``u = (eta / phi) (e + lam int
e)``, outside it ramps at the rate ``eta``. ``phi`` trades chattering against accuracy.

>>> smc = SlidingMode(lam=5.0, eta=0.5, phi=0.25, dt=0.01)
>>> round(smc.command(0.1, 0.0), 4)                 # s = 5 * 0.1 = 0.5 > phi: full rate
0.005
>>> smc.reset(); round(smc.command(0.01, 0.0), 5)   # s = 0.05 inside the boundary layer
0.001
"""

from __future__ import annotations

import math

from softact.control.pid import check_timing, error_rate, sample_time

__all__ = ["SlidingMode"]


class SlidingMode:
    """Sliding-mode control with a boundary layer on the command rate: slope ``lam`` of the
    sliding surface (1/s), largest command rate ``eta`` (per second), boundary-layer width
    ``phi`` (error units per second), all > 0; default sample time ``dt``, command limits (no
    windup at them), command at rest ``u0`` and error-rate filter time constant ``de_tau``."""

    def __init__(self, lam: float, eta: float, phi: float, *, dt: float | None = None,
                 u_min: float = -math.inf, u_max: float = math.inf, u0: float = 0.0,
                 de_tau: float = 0.0) -> None:
        for name, v in (("lam", lam), ("eta", eta), ("phi", phi)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        check_timing(u_min, u_max, u0, dt, de_tau, "de_tau")
        self.lam, self.eta, self.phi = float(lam), float(eta), float(phi)
        self.dt, self.u_min, self.u_max, self.u0 = dt, u_min, u_max, u0
        self.de_tau = float(de_tau)
        self.reset()

    def reset(self) -> None:
        """Command back to ``u0``, error history cleared."""
        self.u = self.u0
        self.s = 0.0
        self._e1: float | None = None
        self._de = 0.0

    def command(self, target: float, measurement: float | None = None,
                dt: float | None = None) -> float:
        """One sample: the limited command for ``target`` and ``measurement``."""
        if measurement is None:
            raise ValueError("SlidingMode.command needs a measurement")
        if not (math.isfinite(target) and math.isfinite(measurement)):
            raise ValueError(f"target and measurement must be finite, got {target!r}, "
                             f"{measurement!r}")
        h = sample_time(dt, self.dt, "SlidingMode")
        e = target - measurement
        self._de = error_rate(e, self._e1, self._de, h, self.de_tau)
        self._e1 = e
        self.s = self._de + self.lam * e
        sat = max(-1.0, min(1.0, self.s / self.phi))
        self.u = min(max(self.u + h * self.eta * sat, self.u_min), self.u_max)
        return self.u
