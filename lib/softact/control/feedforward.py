"""Feedforward position controllers of seed 000: polynomial P(H) and the MPI inverse, and the
MPI feedforward plus PID feedback that seed 001 argues for.

Feedforward controllers see only the fitted model. Targets outside its range, or that the MPI
model cannot reach from its state, are clamped with a warning and counted; roots made
non-unique by dips are reported (``multi_root``, ``max_jump``, ``report``).

>>> from softact import paper
>>> ff = MPIFeedforward(paper.hbma_mpi())
>>> p = ff.command(10.0)
>>> round(p, 4), ff.last_roots, ff.last_converged
(0.1207, 1, True)
>>> bisect = MPIFeedforward(paper.hbma_mpi(), inverse="bisection", eps=0.05, max_iter=64)
>>> round(bisect.command(10.0), 4), bisect.last_iterations
(0.1207, 9)
"""

from __future__ import annotations

import warnings
from functools import cached_property

import numpy as np

from softact.hysteresis.models import MPIModel, PolyModel
from softact.control.pid import PID

__all__ = ["PolyFeedforward", "MPIFeedforward", "FeedforwardPID", "INVERSES"]

#: Inverses :class:`MPIFeedforward` can use.
INVERSES = ("exact", "bisection")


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

    ``h_range``: the positions it was fitted on (targets outside are clamped); ``p_range``: the
    regulator's output limits (bar).

    >>> from softact import paper
    >>> ff = PolyFeedforward(paper.hbma_poly(), h_range=(3.5, 25.7), p_range=(0.0, 0.25))
    >>> round(ff.command(10.0), 4)
    0.1047
    """

    def __init__(self, poly: PolyModel, h_range: tuple[float, float],
                 p_range: tuple[float, float]) -> None:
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
    """Pressure from a stateful inverse of an MPI model.

    ``inverse="exact"`` (:func:`~softact.hysteresis.inverses.mpi_inverse_exact`) keeps the
    commands continuous on the branch the target travels; ``"bisection"`` is seed 000's (Eq.
    6-8), which can jump between the roots of a dip. The play states persist between commands
    and move only with each accepted one.

    ``eps`` (mm; seed 000: 0.05) and ``max_iter`` (64) are the bisection's, needed by it and by
    :attr:`report`; ``target_range`` (default the model's output range) the positions accepted.

    Since the last reset: ``iterations`` per command (bisection iterations or pieces walked),
    ``clamped`` targets and, of those, ``unreachable`` ones (then the pressure whose position is
    nearest), ``multi_root`` targets, ``max_jump`` (bar); of the last command
    ``last_iterations``, ``last_converged``, ``last_roots`` (-1: bisection), ``last_jump``.
    """

    def __init__(self, model: MPIModel, inverse: str = "exact", *, eps: float | None = None,
                 max_iter: int | None = None,
                 target_range: tuple[float, float] | None = None) -> None:
        if not isinstance(model, MPIModel):
            raise ValueError(f"model: expected an MPIModel or PIModel, got {type(model).__name__}")
        if inverse not in INVERSES:
            raise ValueError(f"inverse: expected one of {INVERSES}, got {inverse!r}")
        if inverse == "bisection" and (eps is None or max_iter is None):
            raise ValueError("inverse 'bisection': give its tolerance eps (mm) and max_iter "
                             "(seed 000's: softact.protocols.seed000.SETUP)")
        self.model, self.inverse = model, inverse
        self.eps = None if eps is None else float(eps)
        self.max_iter = None if max_iter is None else int(max_iter)
        sc = model.scaling
        lo, hi = target_range if target_range is not None else (sc.y_min, sc.y_max)
        self._clamp = _Clamp(float(lo), float(hi), "MPIFeedforward")
        self.reset()

    @cached_property
    def report(self):
        """The model's :func:`~softact.hysteresis.invertibility.invertibility` report with the
        bisection tolerance ``eps`` (computed on first use)."""
        if self.eps is None or self.max_iter is None:
            raise ValueError("MPIFeedforward.report needs the bisection's eps (mm) and max_iter")
        return self.model.invertibility(eps=self.eps, max_iter=self.max_iter)

    @property
    def clamped(self) -> int:
        return self._clamp.clamped + self.unreachable

    def reset(self) -> None:
        """Demagnetised play states, empty iteration log, counts 0."""
        self.state = self.model.initial_state()
        self.x_prev: float | None = None       # None: implied by the demagnetised state
        self._p_last = float(self.model.scaling.x_from_n(0.0))
        self.iterations: list[int] = []
        self.last_iterations, self.last_converged, self.last_roots = 0, True, -1
        self.last_jump, self.max_jump = 0.0, 0.0
        self.unreachable, self.multi_root = 0, 0
        self._clamp.clamped = 0

    def command(self, target: float, measurement: float | None = None,
                dt: float | None = None) -> float:
        """Pressure (bar) for the target position (mm); ``measurement`` is ignored."""
        inside = self._clamp(target)
        # with a zero threshold the states hold the previous command exactly; else pass it
        x_prev = None if self.model.n_p and self.model.r[0] == 0.0 else self.x_prev
        res = self.model.invert([inside], self.state, eps=self.eps, max_iter=self.max_iter,
                                method=self.inverse, x_prev=x_prev, count_roots=True)
        p = float(res.x[0])
        self.last_jump = abs(p - self._p_last)
        self.max_jump = max(self.max_jump, self.last_jump)
        self.state, self.x_prev, self._p_last = res.state, p, p
        self.last_iterations, self.last_converged = int(res.iterations[0]), bool(res.converged[0])
        self.last_roots = int(res.n_roots[0])
        self.iterations.append(self.last_iterations)
        self.multi_root += self.last_roots > 1
        if not res.reachable[0]:
            self.unreachable += 1
            warnings.warn(f"MPIFeedforward: target {inside:g} cannot be reached from the current "
                          f"state; commanded {p:g} (predicted {float(res.y[0]):g})", stacklevel=2)
        return p


class FeedforwardPID:
    """Feedforward plus PID feedback on the measured position, ``u = ff(target) + pid(e)``
    limited to ``p_range``: the PID corrects what the model misses (creep, drift).

    >>> from softact import paper
    >>> ff = MPIFeedforward(paper.hbma_mpi())
    >>> ctrl = FeedforwardPID(ff, PID(kp=0.002, ki=0.004, dt=0.1), p_range=(0.0, 0.25))
    >>> round(ctrl.command(10.0, measurement=9.0), 4)
    0.1231
    """

    def __init__(self, feedforward, pid: PID, p_range: tuple[float, float]) -> None:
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
