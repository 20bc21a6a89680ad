"""Discrete PID controllers: positional and incremental (seed 002 Eq. 13) forms.

Every controller of the workbook has one interface (:class:`Controller`):
``u = controller.command(target, measurement, dt)`` for one sample and ``controller.reset()``;
``dt`` may be left out with a fixed ``dt`` or a ``clock`` (seconds, e.g. ``time.monotonic``).
Feedforward controllers ignore ``measurement``.

:class:`PID` holds continuous-time gains that may change between samples without a bump. Its
two forms are the same controller when nothing saturates:

* ``form="positional"`` (seed 002 Eq. 11): ``u = u0 + kp e + I + D``, ``I += ki e dt``.
* ``form="incremental"`` (seed 002 Eq. 13): ``u_k = u_{k-1} + du`` with
  ``du = kp (e_k - e_{k-1}) + ki dt e_k + kd (e_k - 2 e_{k-1} + e_{k-2}) / dt``, the stored
  ``u_{k-1}`` limited, so it cannot wind up.

Before the first sample the loop is at rest: previous errors 0, previous measurement the first.

>>> pid = PID(kp=2.0, ki=1.0, dt=0.1)
>>> [round(pid.command(1.0, 0.0), 3) for _ in range(3)]
[2.1, 2.2, 2.3]
>>> inc = PID(kp=2.0, ki=1.0, dt=0.1, form="incremental")
>>> [round(inc.command(1.0, 0.0), 3) for _ in range(3)]
[2.1, 2.2, 2.3]
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

__all__ = ["Controller", "PIDGains", "PID", "sample_time", "error_rate"]


@runtime_checkable
class Controller(Protocol):
    """The interface every controller of the workbook implements."""

    def command(self, target: float, measurement: float | None = None,
                dt: float | None = None) -> float:
        """Return the actuator command for one sample."""
        ...

    def reset(self) -> None:
        """Forget all history (integrator, previous errors, clock)."""
        ...


@dataclass(frozen=True)
class PIDGains:
    """Continuous-time PID gains: ``kp`` [u/e], ``ki`` [u/(e s)], ``kd`` [u s/e]."""

    kp: float
    ki: float = 0.0
    kd: float = 0.0

    def discrete(self, dt: float) -> tuple[float, float, float]:
        """Seed 002's per-sample gains ``(K_p, K_i, K_d) = (kp, ki T, kd / T)`` of Eq. 13."""
        return self.kp, self.ki * dt, self.kd / dt


def check_timing(u_min: float, u_max: float, u0: float, dt: float | None, tau: float,
                 tau_name: str) -> None:
    """Check output limits, rest output, default sample time and a filter time constant."""
    if not u_min < u_max:
        raise ValueError(f"need u_min < u_max, got {u_min} and {u_max}")
    if not u_min <= u0 <= u_max:
        raise ValueError(f"u0 = {u0} lies outside [{u_min}, {u_max}]")
    if dt is not None and not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be finite and > 0, got {dt!r}")
    if not (math.isfinite(tau) and tau >= 0):
        raise ValueError(f"{tau_name} must be finite and >= 0, got {tau!r}")


def sample_time(dt: float | None, default: float | None, who: str) -> float:
    """``dt``, else ``default``; ``ValueError`` naming ``who`` unless it is finite and > 0."""
    h = dt if dt is not None else default
    if h is None or not (math.isfinite(h) and h > 0):
        raise ValueError(f"{who} needs dt: a positive dt as argument or dt=... (clocks are not "
                         f"used for the error rate), got {h!r}")
    return h


def error_rate(e: float, e1: float | None, de: float, h: float, tau: float) -> float:
    """The error-rate estimate ``de`` moved by a first-order low-pass (time constant ``tau``, 0:
    all the way) towards the first difference ``(e - e1) / h`` (0 when ``e1`` is None: no
    previous sample, no rate kick)."""
    raw = 0.0 if e1 is None else (e - e1) / h
    a = 1.0 if tau == 0.0 else h / (tau + h)
    return de + a * (raw - de)


_FORMS = ("positional", "incremental")
_WINDUP = ("clamp", "backcalc", "none")
_DERIV = ("error", "measurement")


class PID:
    """PID controller, positional or incremental, with limits and anti-windup.

    Gains as :class:`PIDGains`; ``dt`` is the default sample time (s) when :meth:`command` gets
    none and there is no ``clock`` (seconds); ``u_min``, ``u_max`` the output limits, ``u0`` the
    output at rest (bias, or initial ``u_{k-1}``). ``anti_windup`` (positional form only):
    ``"clamp"`` (conditional integration), ``"backcalc"`` (gain ``kaw``, 1/s, default
    ``ki / kp`` or 1) or ``"none"``. ``derivative_on="measurement"``: no derivative kick on
    set-point steps; ``d_tau``: derivative low-pass time constant (s).

    >>> t = iter([0.0, 0.5, 1.5])
    >>> pid = PID(kp=1.0, ki=2.0, clock=lambda: next(t), dt=0.5)
    >>> [pid.command(1.0, 0.0) for _ in range(3)]    # dt: 0.5 (first sample), 0.5, 1.0
    [2.0, 3.0, 5.0]
    """

    def __init__(self, kp: float, ki: float = 0.0, kd: float = 0.0, *, form: str = "positional",
                 dt: float | None = None, u_min: float = -math.inf, u_max: float = math.inf,
                 u0: float = 0.0, anti_windup: str = "clamp", kaw: float | None = None,
                 derivative_on: str = "error", d_tau: float = 0.0,
                 clock: Callable[[], float] | None = None) -> None:
        if form not in _FORMS:
            raise ValueError(f"form must be one of {_FORMS}, got {form!r}")
        if anti_windup not in _WINDUP:
            raise ValueError(f"anti_windup must be one of {_WINDUP}, got {anti_windup!r}")
        if derivative_on not in _DERIV:
            raise ValueError(f"derivative_on must be one of {_DERIV}, got {derivative_on!r}")
        check_timing(u_min, u_max, u0, dt, d_tau, "d_tau")
        self.form, self.anti_windup, self.derivative_on = form, anti_windup, derivative_on
        self.dt, self.u_min, self.u_max, self.u0, self.d_tau = dt, u_min, u_max, u0, d_tau
        self.clock = clock
        self._kaw = kaw
        self.set_gains(kp, ki, kd)
        self.reset()

    # -- gains ---------------------------------------------------------------------------------
    @property
    def gains(self) -> PIDGains:
        """Current gains."""
        return PIDGains(self.kp, self.ki, self.kd)

    def set_gains(self, kp: float, ki: float = 0.0, kd: float = 0.0) -> None:
        """Change the gains; the next output continues without a bump."""
        for name, v in (("kp", kp), ("ki", ki), ("kd", kd)):
            if not math.isfinite(v):
                raise ValueError(f"{name} must be finite, got {v!r}")
        self.kp, self.ki, self.kd = float(kp), float(ki), float(kd)

    # -- state -----------------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to rest: integrator 0, previous errors 0, output ``u0``, clock forgotten."""
        self.integral = 0.0
        self.u = self.u0
        self._e1 = 0.0           # e_{k-1}
        self._slope1 = 0.0       # filtered derivative signal at k-1 (de/dt or -dy/dt)
        self._y1: float | None = None
        self._t1: float | None = None

    def _step_dt(self, dt: float | None) -> float:
        if dt is None and self.clock is not None:
            now = float(self.clock())
            if self._t1 is None:
                self._t1 = now
                if self.dt is None:
                    raise ValueError("first sample with a clock needs a default dt (PID(dt=...))")
                return self.dt
            dt, self._t1 = now - self._t1, now
        elif dt is None:
            dt = self.dt
        if dt is None:
            raise ValueError("no dt: pass dt=..., or build the PID with dt or a clock")
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be finite and > 0, got {dt!r}")
        return float(dt)

    def command(self, target: float, measurement: float | None = None,
                dt: float | None = None) -> float:
        """One control sample: the limited output for ``target`` and ``measurement``."""
        if measurement is None:
            raise ValueError("PID.command needs a measurement")
        if not (math.isfinite(target) and math.isfinite(measurement)):
            raise ValueError(f"target and measurement must be finite, got {target!r}, {measurement!r}")
        h = self._step_dt(dt)
        e = target - measurement
        y1 = measurement if self._y1 is None else self._y1
        raw = (e - self._e1) / h if self.derivative_on == "error" else -(measurement - y1) / h
        slope = raw if self.d_tau == 0.0 else self._slope1 + h / (self.d_tau + h) * (raw - self._slope1)
        if self.form == "incremental":
            du = (self.kp * (e - self._e1) + self.ki * h * e + self.kd * (slope - self._slope1))
            u = min(max(self.u + du, self.u_min), self.u_max)
        else:
            u = self._positional(e, slope, h)
        self._e1, self._slope1, self._y1, self.u = e, slope, measurement, u
        return u

    def _positional(self, e: float, slope: float, h: float) -> float:
        p_d = self.u0 + self.kp * e + self.kd * slope
        trial = self.integral + self.ki * e * h
        v = p_d + trial
        u = min(max(v, self.u_min), self.u_max)
        if self.anti_windup == "none" or u == v:
            self.integral = trial
        elif self.anti_windup == "clamp":
            # integrate only when that does not drive the output further into the limit
            if (v > self.u_max and e * self.ki < 0) or (v < self.u_min and e * self.ki > 0):
                self.integral = trial
        else:
            kaw = self._kaw if self._kaw is not None else (self.ki / self.kp if self.kp else 1.0)
            self.integral = trial + kaw * h * (u - v)
        return u
