"""Feedforward position controllers of seed 000: polynomial P(H) and the MPI inverse, and the
MPI feedforward plus PID feedback that seed 001 argues for.

All follow the workbook's controller interface: ``p = ctrl.command(target_mm, measurement, dt)``
and ``ctrl.reset()``. Feedforward controllers see only the fitted model, never the plant.

Targets outside the model's output range are clamped into it with a warning; the count is kept
in ``clamped``.

Examples
--------
>>> from softact import paper
>>> ff = MPIFeedforward(paper.hbma_mpi(), allow_non_invertible=True)
>>> p = ff.command(10.0)
>>> round(p, 4), ff.last_iterations, ff.last_converged
(0.1207, 9, True)
"""

from __future__ import annotations

import warnings

import numpy as np

from softact.models import MPIModel, PolyModel
from softact.control.pid import PID

__all__ = ["PolyFeedforward", "MPIFeedforward", "FeedforwardPID", "NotInvertibleError"]


class NotInvertibleError(ValueError):
    """The model's invertibility report rules out the requested target range."""


class _Clamp:
    def __init__(self, lo: float, hi: float, what: str) -> None:
        self.lo, self.hi, self.what, self.clamped = lo, hi, what, 0

    def __call__(self, target: float) -> float:
        if not np.isfinite(target):
            raise ValueError(f"target must be finite, got {target!r}")
        if self.lo <= target <= self.hi:
            return float(target)
        self.clamped += 1
        inside = min(max(target, self.lo), self.hi)
        warnings.warn(f"{self.what}: target {target:g} outside the model's range "
                      f"[{self.lo:g}, {self.hi:g}], clamped to {inside:g}", stacklevel=3)
        return float(inside)


class PolyFeedforward:
    """Pressure from the single polynomial ``P(H)`` (seed 000 Eq. 1), blind to hysteresis.

    Parameters
    ----------
    poly : PolyModel
        ``P(H)``: pressure from position.
    h_range : (float, float)
        Positions the polynomial was fitted on; targets outside are clamped.
    p_range : (float, float)
        Output limits of the regulator (bar).

    Examples
    --------
    >>> from softact import paper
    >>> ff = PolyFeedforward(paper.hbma_poly(), h_range=(3.5, 25.7), p_range=(0.0, 0.25))
    >>> round(ff.command(10.0), 4)
    0.1047
    """

    def __init__(self, poly: PolyModel, h_range: tuple[float, float],
                 p_range: tuple[float, float] = (0.0, 0.25)) -> None:
        if not isinstance(poly, PolyModel):
            raise ValueError(f"poly: expected a PolyModel, got {type(poly).__name__}")
        self.poly, self.p_range = poly, (float(p_range[0]), float(p_range[1]))
        self._clamp = _Clamp(float(h_range[0]), float(h_range[1]), "PolyFeedforward")

    @property
    def clamped(self) -> int:
        return self._clamp.clamped

    def command(self, target: float, measurement: float | None = None,
                dt: float | None = None) -> float:
        """Pressure (bar) for the target position (mm); ``measurement`` is ignored."""
        p = float(self.poly(self._clamp(target)))
        return min(max(p, self.p_range[0]), self.p_range[1])

    def reset(self) -> None:
        """Stateless: nothing to forget but the clamp count."""
        self._clamp.clamped = 0


class MPIFeedforward:
    """Pressure from the stateful bisection inverse of an MPI model (seed 000 Eq. 6-8).

    The play states persist between commands and move only with each accepted command, so the
    controller follows inflation and deflation branches as the actuator does.

    Parameters
    ----------
    model : MPIModel
        Fitted model (physical scaling: bar in, mm out).
    eps : float
        Tolerance on the predicted position (mm); seed 000: 0.05 mm.
    max_iter : int
        Bisection cap; seed 000: 64.
    target_range : (float, float), optional
        Positions the controller will be asked for (default: the model's output range); the
        model's invertibility report is checked over it.
    allow_non_invertible : bool
        Accept a model whose output runs backwards by more than ``eps`` somewhere in
        ``target_range`` (the bisection then may miss the tolerance there). Default: refuse.

    Attributes
    ----------
    iterations : list of int
        Bisection iterations of every command since the last reset.
    last_iterations, last_converged
        Of the most recent command.
    report : InvertibilityReport
    """

    def __init__(self, model: MPIModel, eps: float = 0.05, max_iter: int = 64,
                 target_range: tuple[float, float] | None = None,
                 allow_non_invertible: bool = False) -> None:
        if not isinstance(model, MPIModel):
            raise ValueError(f"model: expected an MPIModel or PIModel, got {type(model).__name__}")
        self.model, self.eps, self.max_iter = model, float(eps), int(max_iter)
        sc = model.scaling
        lo, hi = target_range if target_range is not None else (sc.y_min, sc.y_max)
        self._clamp = _Clamp(float(lo), float(hi), "MPIFeedforward")
        self.report = model.invertibility(eps=self.eps)
        bad = [d for d in self.report.dips if d.depth >= self.report.tol
               and sc.y_from_n(d.y_high) >= lo and sc.y_from_n(d.y_low) <= hi]
        if bad and not allow_non_invertible:
            worst = max(bad, key=lambda d: d.depth)
            raise NotInvertibleError(
                f"the model is not invertible within {self.eps} mm over [{lo:g}, {hi:g}] mm: "
                f"{len(bad)} dip(s), deepest {worst.depth * sc.y_span:.3f} mm on the "
                f"{worst.direction} branch ({worst.branch}) near "
                f"{sc.x_from_n(worst.x_deepest):.4f} bar, positions "
                f"{sc.y_from_n(worst.y_low):.2f}-{sc.y_from_n(worst.y_high):.2f} mm; pass "
                "allow_non_invertible=True to use it anyway")
        self.non_invertible_dips = bad
        self.reset()

    @property
    def clamped(self) -> int:
        return self._clamp.clamped

    def reset(self) -> None:
        """Demagnetised play states, empty iteration log, clamp count 0."""
        self.state = self.model.initial_state()
        self.iterations: list[int] = []
        self.last_iterations, self.last_converged = 0, True
        self._clamp.clamped = 0

    def command(self, target: float, measurement: float | None = None,
                dt: float | None = None) -> float:
        """Pressure (bar) for the target position (mm); ``measurement`` is ignored."""
        res = self.model.invert([self._clamp(target)], self.state, eps=self.eps,
                                max_iter=self.max_iter)
        self.state = res.state
        self.last_iterations, self.last_converged = int(res.iterations[0]), bool(res.converged[0])
        self.iterations.append(self.last_iterations)
        return float(res.x[0])


class FeedforwardPID:
    """Feedforward plus PID feedback on the measured position: ``u = ff(target) + pid(e)``.

    The PID corrects what the model misses (creep, drift, a different membrane); its output is
    added to the feedforward pressure and the sum limited to ``p_range``.

    Examples
    --------
    >>> from softact import paper
    >>> ff = MPIFeedforward(paper.hbma_mpi(), allow_non_invertible=True)
    >>> ctrl = FeedforwardPID(ff, PID(kp=0.002, ki=0.004, dt=0.1))
    >>> round(ctrl.command(10.0, measurement=9.0), 4)
    0.1231
    """

    def __init__(self, feedforward, pid: PID, p_range: tuple[float, float] = (0.0, 0.25)) -> None:
        self.feedforward, self.pid = feedforward, pid
        self.p_range = (float(p_range[0]), float(p_range[1]))

    def command(self, target: float, measurement: float | None = None,
                dt: float | None = None) -> float:
        """Pressure (bar); needs the measured position (mm)."""
        if measurement is None:
            raise ValueError("FeedforwardPID.command needs the measured position")
        u = self.feedforward.command(target) + self.pid.command(target, measurement, dt)
        return min(max(u, self.p_range[0]), self.p_range[1])

    def reset(self) -> None:
        self.feedforward.reset()
        self.pid.reset()
