"""Fuzzy gain scheduling of a PID controller (seed 002, Section 5.2-5.3; seed 001, Eq. 13-16).

The error ``e`` and its change ``ec``, normalised to ``[-1, 1]``, are covered by ``n`` triangular
sets with 50 % overlap (centres evenly spaced, end sets saturating). A rule table per output
names the output set for every pair of input sets; an output set's value is its centre (NB, NS,
ZO, PS, PB = -1, -0.5, 0, 0.5, 1). :class:`FuzzySurface` evaluates the rule base by
``inference="product"`` (seed 002 Eq. 15-16: the strength-weighted mean of the centres, i.e. the
bilinear interpolation of the table of centres) or ``"mamdani"`` (min, max and centroid, as
scikit-fuzzy's ``ControlSystem``).

:class:`FuzzyGainPID` is a PID whose gains a gain law sets every sample. Seed 002's
(:class:`FuzzyPID`, :class:`SurfaceGainLaw`) scales the base gains ``K0`` by ``k``, from the
surface's ``dK``: recursively (Eq. 17), ``k(n) = k(n-1) + alpha dK`` clipped to ``k_bounds``, or
``k = 1 + alpha dK``. Seed 001's is :class:`softact.control.adaptive_fuzzy.AdaptiveFuzzyPID`.

>>> from softact.protocols.seed002 import seed002_rules
>>> s = FuzzySurface(seed002_rules())
>>> s.outputs
('dkp', 'dki', 'dkd')
>>> s.lookup(1.0, -1.0)             # e = PB, ec = NB: Table 4-6 corner (ZO, ZO, PB)
(0.0, 0.0, 1.0)
>>> [round(v, 3) for v in s.lookup(0.3, -0.1)]
[-0.2, 0.2, -0.2]
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from softact.control.pid import PID, PIDGains, error_rate, sample_time

__all__ = ["FIVE_TERMS", "term_centres", "memberships", "FuzzySurface", "FuzzyGainPID",
           "SurfaceGainLaw", "FuzzyPID"]

#: Labels of the five linguistic terms of seed 002, from negative to positive.
FIVE_TERMS = ("NB", "NS", "ZO", "PS", "PB")

def term_centres(n: int) -> np.ndarray:
    """Centres of ``n`` evenly spaced triangular sets on [-1, 1] (50 % overlap).

    >>> term_centres(5).tolist()
    [-1.0, -0.5, 0.0, 0.5, 1.0]
    """
    if n < 2:
        raise ValueError(f"need at least 2 sets, got {n}")
    return np.linspace(-1.0, 1.0, n)


def memberships(x, n: int = 5) -> np.ndarray:
    """Memberships of ``x`` (clipped to [-1, 1]) in ``n`` triangular sets; rows sum to 1.

    >>> memberships([0.25, -2.0]).round(2).tolist()
    [[0.0, 0.0, 0.5, 0.5, 0.0], [1.0, 0.0, 0.0, 0.0, 0.0]]
    """
    x = np.clip(np.asarray(x, dtype=float), -1.0, 1.0)
    width = 2.0 / (n - 1)
    return np.clip(1.0 - np.abs(x[..., None] - term_centres(n)) / width, 0.0, 1.0)


class FuzzySurface:
    """Two-input fuzzy rule base with any number of outputs, evaluated fast.

    ``rules`` maps each output name to its table: rows the ``e`` terms, columns the ``ec``
    terms, entries term labels, all ordered like ``terms`` (negative to positive). The Mamdani
    surface is precomputed on a ``resolution`` square grid, which :meth:`lookup` interpolates
    (:meth:`evaluate` is exact).
    """

    def __init__(self, rules: Mapping[str, Sequence[Sequence[str]]],
                 terms: Sequence[str] = FIVE_TERMS, inference: str = "product",
                 resolution: int = 101) -> None:
        if inference not in ("product", "mamdani"):
            raise ValueError(f"inference must be 'product' or 'mamdani', got {inference!r}")
        terms = tuple(terms)
        n = len(terms)
        index = {t: i for i, t in enumerate(terms)}
        if not rules:
            raise ValueError("rules must name at least one output")
        tables = []
        for name, table in rules.items():
            rows = [list(r) for r in table]
            if len(rows) != n or any(len(r) != n for r in rows):
                raise ValueError(f"rule table {name!r} must be {n} x {n} (rows e, columns ec)")
            for i, row in enumerate(rows):
                for j, label in enumerate(row):
                    if label not in index:
                        raise ValueError(f"rule table {name!r}, row {terms[i]}, column "
                                         f"{terms[j]}: unknown term {label!r}; known {terms}")
            tables.append([[index[label] for label in row] for row in rows])
        self.terms, self.outputs, self.inference = terms, tuple(rules), inference
        self.consequents = np.array(tables, dtype=int)          # (n_out, n, n) set indices
        self.centres = term_centres(n)
        self.nodes = self.centres[self.consequents]             # (n_out, n, n) centre values
        if inference == "product":
            grid, values = self.centres, self.nodes
        else:
            if resolution < n:
                raise ValueError(f"resolution must be >= {n}, got {resolution}")
            grid = np.linspace(-1.0, 1.0, int(resolution))  # (resolution^2 exact inferences)
            ee, cc = np.meshgrid(grid, grid, indexing="ij")
            values = np.moveaxis(self.evaluate(ee.ravel(), cc.ravel()), -1, 0).reshape(
                len(self.outputs), grid.size, grid.size)
        self._grid_n = grid.size
        self._step = 2.0 / (grid.size - 1)
        # flat row-major node values per output, Python floats: the scalar path avoids numpy
        self._flat = [values[k].ravel().tolist() for k in range(len(self.outputs))]

    def evaluate(self, e, ec) -> np.ndarray:
        """Vectorised inference at normalised inputs: shape ``broadcast(e, ec) + (n_out,)``."""
        e, ec = np.broadcast_arrays(np.asarray(e, dtype=float), np.asarray(ec, dtype=float))
        shape = e.shape
        me = memberships(e.ravel(), len(self.terms))            # (N, n)
        mc = memberships(ec.ravel(), len(self.terms))
        if self.inference == "product":
            w = me[:, :, None] * mc[:, None, :]                 # (N, n, n), sums to 1
            out = np.einsum("pij,kij->pk", w, self.nodes)
        else:
            out = self._mamdani(me, mc)
        return out.reshape(shape + (len(self.outputs),))

    def _mamdani(self, me: np.ndarray, mc: np.ndarray) -> np.ndarray:
        n = len(self.terms)
        width = 2.0 / (n - 1)
        fire = np.minimum(me[:, :, None], mc[:, None, :])       # (N, n, n)
        out = np.empty((me.shape[0], len(self.outputs)))
        for k in range(len(self.outputs)):
            strength = np.zeros((me.shape[0], n))
            for s in range(n):
                mask = self.consequents[k] == s
                if mask.any():
                    strength[:, s] = fire[:, mask].max(axis=1)
            out[:, k] = _centroid(strength, self.centres, width)
        return out

    def lookup(self, e: float, ec: float) -> tuple[float, ...]:
        """Scalar fast path (bilinear on the node table); inputs are clipped to [-1, 1]."""
        g = self._grid_n
        x = ((e if e < 1.0 else 1.0) if e > -1.0 else -1.0) + 1.0
        y = ((ec if ec < 1.0 else 1.0) if ec > -1.0 else -1.0) + 1.0
        x /= self._step
        y /= self._step
        i = int(x) if x < g - 1 else g - 2
        j = int(y) if y < g - 1 else g - 2
        fx, fy = x - i, y - j
        b0 = i * g + j
        b1 = b0 + g
        w00, w01 = (1.0 - fx) * (1.0 - fy), (1.0 - fx) * fy
        w10, w11 = fx * (1.0 - fy), fx * fy
        return tuple([w00 * f[b0] + w01 * f[b0 + 1] + w10 * f[b1] + w11 * f[b1 + 1]
                      for f in self._flat])


def _centroid(strength: np.ndarray, centres: np.ndarray, width: float) -> np.ndarray:
    """Exact centroid on [-1, 1] of the max of triangles clipped at ``strength`` (rows: points).

    The aggregated set is piecewise linear with breakpoints at the set centres, the midpoints
    between them (where neighbouring edges cross) and wherever an edge meets a cut level
    (``centre +- width (1 - cut)``); the trapezoidal area and first-moment formulas are exact
    between breakpoints.
    """
    n_pts, n = strength.shape
    offs = width * (1.0 - strength)                                     # (N, n)
    cand = np.concatenate([
        np.broadcast_to(centres, (n_pts, n)),
        np.broadcast_to(0.5 * (centres[:-1] + centres[1:]), (n_pts, n - 1)),
        (centres[None, :, None] - offs[:, None, :]).reshape(n_pts, -1),
        (centres[None, :, None] + offs[:, None, :]).reshape(n_pts, -1)], axis=1)
    x = np.sort(np.clip(cand, -1.0, 1.0), axis=1)
    tri = np.clip(1.0 - np.abs(x[:, :, None] - centres) / width, 0.0, 1.0)
    mf = np.max(np.minimum(strength[:, None, :], tri), axis=2)
    x0, x1, m0, m1 = x[:, :-1], x[:, 1:], mf[:, :-1], mf[:, 1:]
    area = (0.5 * (m0 + m1) * (x1 - x0)).sum(axis=1)
    moment = ((x1 - x0) * (m0 * (2 * x0 + x1) + m1 * (x0 + 2 * x1)) / 6.0).sum(axis=1)
    return np.divide(moment, area, out=np.zeros(n_pts), where=area > 0)


def three_finite(name: str, values: Sequence[float]) -> tuple[float, float, float]:
    """Three finite numbers as floats, else ``ValueError`` naming ``name``."""
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name} must be three finite numbers, got {values!r}")
    return tuple(float(v) for v in values)


class FuzzyGainPID:
    """PID whose gains a gain law sets every sample from the normalised error and error rate.

    ``law(base, e, de) -> (kp, ki, kd)`` gives the gains for the base gains ``K0`` at the
    normalised error and error rate, with ``law.reset()`` and ``law.surface``
    (:class:`SurfaceGainLaw`, :class:`~softact.control.adaptive_fuzzy.RuleTableGainLaw`).
    ``e_scale`` and ``de_scale`` (per second) normalise to 1; ``de_tau`` is the error-rate
    low-pass (s, 0: none). ``rate_at_rest`` True (seed 002): the error before the first sample
    is 0, as the PID takes it, and with ``de_tau = 0`` the rate is the raw difference; False
    (seed 001): no rate at the first sample, and always :func:`~softact.control.pid.error_rate`
    (which rounds differently). ``pid_options`` go to :class:`~softact.control.pid.PID`.
    """

    def __init__(self, kp: float, ki: float = 0.0, kd: float = 0.0, *, law, e_scale: float,
                 de_scale: float, de_tau: float = 0.0, rate_at_rest: bool = False,
                 **pid_options) -> None:
        for name, v in (("e_scale", e_scale), ("de_scale", de_scale)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        if not (math.isfinite(de_tau) and de_tau >= 0):
            raise ValueError(f"de_tau must be finite and >= 0, got {de_tau!r}")
        self.law = law
        self.base = PIDGains(kp, ki, kd)
        self.e_scale, self.de_scale, self.de_tau = float(e_scale), float(de_scale), float(de_tau)
        self.rate_at_rest = bool(rate_at_rest)
        self.pid = PID(kp, ki, kd, **pid_options)
        self.reset()

    @property
    def surface(self) -> FuzzySurface:
        """The gain law's rule base."""
        return self.law.surface

    @property
    def gains(self) -> PIDGains:
        """Gains used at the last sample."""
        return self.pid.gains

    def reset(self) -> None:
        """Base gains, PID at rest, error history and the law's memory cleared."""
        self.pid.reset()
        self.pid.set_gains(self.base.kp, self.base.ki, self.base.kd)
        self.law.reset()
        self._e1: float | None = 0.0 if self.rate_at_rest else None
        self._de = 0.0

    def command(self, target: float, measurement: float | None = None,
                dt: float | None = None) -> float:
        """One sample: the law's gains from ``e = target - measurement`` and its rate, then the
        PID output."""
        if measurement is None:
            raise ValueError(f"{type(self).__name__}.command needs a measurement")
        h = sample_time(dt, self.pid.dt, type(self).__name__)
        e = target - measurement
        if self.rate_at_rest and self.de_tau == 0.0:
            self._de = (e - self._e1) / h
        else:
            self._de = error_rate(e, self._e1, self._de, h, self.de_tau)
        self._e1 = e
        pid = self.pid
        # finite by construction (finite base gains, bounded law outputs): skip set_gains' checks
        pid.kp, pid.ki, pid.kd = self.law(self.base, e / self.e_scale, self._de / self.de_scale)
        return pid.command(target, measurement, h)


class SurfaceGainLaw:
    """Seed 002's gain law (Eq. 17): gains ``K0 * k``, ``k`` from the ``dK`` of a three-output
    ``surface`` scaled by ``alpha``; ``update="recursive"`` (clipped to ``k_bounds``) or
    ``"offset"`` (module notes)."""

    def __init__(self, surface: FuzzySurface, alpha: Sequence[float], update: str = "recursive",
                 k_bounds: tuple[float, float] = (0.2, 5.0)) -> None:
        if update not in ("recursive", "offset"):
            raise ValueError(f"update must be 'recursive' or 'offset', got {update!r}")
        self.alpha = three_finite("alpha", alpha)
        if not 0 <= k_bounds[0] < k_bounds[1]:
            raise ValueError(f"k_bounds must satisfy 0 <= low < high, got {k_bounds!r}")
        if len(surface.outputs) != 3:
            raise ValueError("the surface must have three outputs (dKp, dKi, dKd)")
        self.surface, self.update = surface, update
        self.k_bounds = (float(k_bounds[0]), float(k_bounds[1]))
        self.reset()

    def reset(self) -> None:
        """Relative gains back to 1."""
        self.k = (1.0, 1.0, 1.0)

    def __call__(self, base: PIDGains, e: float, de: float) -> tuple[float, float, float]:
        dkp, dki, dkd = self.surface.lookup(e, de)
        ap, ai, ad = self.alpha
        if self.update == "recursive":
            lo, hi = self.k_bounds
            kp, ki, kd = self.k
            kp, ki, kd = kp + ap * dkp, ki + ai * dki, kd + ad * dkd
            kp = lo if kp < lo else (hi if kp > hi else kp)
            ki = lo if ki < lo else (hi if ki > hi else ki)
            kd = lo if kd < lo else (hi if kd > hi else kd)
        else:
            kp, ki, kd = 1.0 + ap * dkp, 1.0 + ai * dki, 1.0 + ad * dkd
        self.k = (kp, ki, kd)
        return base.kp * kp, base.ki * ki, base.kd * kd


class FuzzyPID(FuzzyGainPID):
    """Seed 002's fuzzy PID (Fig. 23, Eq. 13-17): :class:`FuzzyGainPID` with a
    :class:`SurfaceGainLaw` (``surface``, ``alpha``, ``update``, ``k_bounds``), the rate at rest
    and, by default, the incremental PID.

    >>> from softact.protocols.seed002 import SEED002_ALPHA, seed002_rules
    >>> c = FuzzyPID(2.0, 1.0, 0.0, surface=FuzzySurface(seed002_rules()), alpha=SEED002_ALPHA,
    ...              e_scale=10.0, de_scale=100.0, dt=0.001)
    >>> u = c.command(5.0, 0.0)      # e = PS, ec = PB (a jump): dKp = NB, dKi = PB
    >>> [round(g, 4) for g in (c.gains.kp, c.gains.ki)]
    [1.76, 1.08]
    """

    def __init__(self, kp: float, ki: float = 0.0, kd: float = 0.0, *, surface: FuzzySurface,
                 alpha: Sequence[float], e_scale: float, de_scale: float,
                 update: str = "recursive", k_bounds: tuple[float, float] = (0.2, 5.0),
                 de_tau: float = 0.0, **pid_options) -> None:
        pid_options.setdefault("form", "incremental")
        super().__init__(kp, ki, kd, law=SurfaceGainLaw(surface, alpha, update, k_bounds),
                         e_scale=e_scale, de_scale=de_scale, de_tau=de_tau, rate_at_rest=True,
                         **pid_options)

    @property
    def relative_gains(self) -> tuple[float, float, float]:
        """``K / K0`` used at the last sample."""
        return self.law.k
