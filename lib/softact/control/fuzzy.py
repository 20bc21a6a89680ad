"""Fuzzy gain scheduling of a PID controller (seed 002, Section 5.2-5.3).

Two normalised inputs, the error ``e`` and its change ``ec``, each in ``[-1, 1]``, are covered by
``n`` triangular sets with 50 % overlap (centres evenly spaced from -1 to 1; outside the range
the end sets saturate). A rule table per output names the output set for every pair of input
sets; output sets are triangles of the same shape, so a set's "fuzzy quantitative value" is its
centre (NB, NS, ZO, PS, PB = -1, -0.5, 0, 0.5, 1 for five sets).

:class:`FuzzySurface` evaluates the rule base in two ways:

* ``inference="product"`` (seed 002 Eq. 15-16): rule strength ``M_e * M_ec``, output the
  strength-weighted mean of the consequent centres. Since the memberships of each input sum to
  one this is the bilinear interpolation of the table of centres between the set centres (Eq. 16),
  which is what :meth:`FuzzySurface.lookup` evaluates in a few microseconds.
* ``inference="mamdani"``: min for AND, clipped output sets, max aggregation and the centroid
  of the aggregated set (scikit-fuzzy's ``ControlSystem``). :meth:`FuzzySurface.evaluate`
  computes it exactly (piecewise-linear centroid); :meth:`FuzzySurface.lookup` interpolates a
  surface precomputed on a ``resolution x resolution`` grid.

:class:`FuzzyPID` applies the surface to a :class:`~softact.control.pid.PID`: each sample the
outputs ``dK = (dKp, dKi, dKd)`` update the gains relative to the base gains ``K0``:

* ``update="recursive"`` (Eq. 17 as printed): ``k(n) = k(n-1) + alpha * dK``, clipped to
  ``k_bounds``, with ``K = K0 * k``;
* ``update="offset"``: ``K = K0 * (1 + alpha * dK)`` (no memory: the usual fuzzy-PID form).

The rule tables and the scaling factors ``alpha`` are the caller's: seed 002's (Tables 4-6,
``alpha = (0.12, 0.08, 0.15)``, which the paper gives without a unit; reading them relative to the
base gains keeps them dimensionless) are :func:`softact.protocols.seed002.seed002_rules` and
:data:`softact.protocols.seed002.SEED002_ALPHA`.

Examples
--------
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

from softact.control.pid import PID, PIDGains

__all__ = [
    "FIVE_TERMS",
    "term_centres",
    "memberships",
    "FuzzySurface",
    "FuzzyPID",
]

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

    Parameters
    ----------
    rules : mapping
        ``output name -> table``; table rows are the ``e`` terms, columns the ``ec`` terms, both
        ordered like ``terms``; entries are term labels.
    terms : sequence of str
        Term labels from negative to positive (default :data:`FIVE_TERMS`).
    inference : {"product", "mamdani"}
        See the module notes.
    resolution : int
        Grid size of the precomputed Mamdani surface (ignored for ``product``).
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


class FuzzyPID:
    """PID whose gains a fuzzy rule base retunes every sample (seed 002 Fig. 23, Eq. 13-17).

    Parameters
    ----------
    kp, ki, kd : float
        Base gains ``K0`` (continuous-time, see :class:`~softact.control.pid.PID`).
    e_scale : float
        Error giving the normalised input 1 (units of the measurement).
    de_scale : float
        Error rate (units per second) giving the normalised error change 1.
    surface : FuzzySurface
        The rule base, with three outputs ``(dKp, dKi, dKd)`` (seed 002's:
        ``FuzzySurface(softact.protocols.seed002.seed002_rules())``).
    alpha : (float, float, float)
        Scaling factors of ``(dKp, dKi, dKd)`` (seed 002's: ``(0.12, 0.08, 0.15)``).
    update : {"recursive", "offset"}
        Gain update (module notes); ``recursive`` is Eq. 17.
    k_bounds : (float, float)
        Limits of the relative gains ``K / K0`` in the recursive update.
    de_tau : float
        Time constant (s) of a first-order low-pass on the error rate fed to the rule base
        (0: raw first difference; use a few ms with a noisy sensor at 1 kHz).
    **pid_options
        Passed to :class:`~softact.control.pid.PID` (``form`` defaults to ``"incremental"``
        as in seed 002; ``dt``, ``u_min``, ``u_max``, ``clock``, ...).

    Examples
    --------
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
        if update not in ("recursive", "offset"):
            raise ValueError(f"update must be 'recursive' or 'offset', got {update!r}")
        for name, v in (("e_scale", e_scale), ("de_scale", de_scale)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        if len(alpha) != 3 or not all(math.isfinite(a) for a in alpha):
            raise ValueError(f"alpha must be three finite numbers, got {alpha!r}")
        if not (math.isfinite(de_tau) and de_tau >= 0):
            raise ValueError(f"de_tau must be finite and >= 0, got {de_tau!r}")
        if not 0 <= k_bounds[0] < k_bounds[1]:
            raise ValueError(f"k_bounds must satisfy 0 <= low < high, got {k_bounds!r}")
        self.surface = surface
        if len(self.surface.outputs) != 3:
            raise ValueError("the surface must have three outputs (dKp, dKi, dKd)")
        self.base = PIDGains(kp, ki, kd)
        self.e_scale, self.de_scale = float(e_scale), float(de_scale)
        self.alpha = tuple(float(a) for a in alpha)
        self.update, self.k_bounds = update, (float(k_bounds[0]), float(k_bounds[1]))
        self.de_tau = float(de_tau)
        pid_options.setdefault("form", "incremental")
        self.pid = PID(kp, ki, kd, **pid_options)
        self.reset()

    @property
    def gains(self) -> PIDGains:
        """Gains used at the last sample."""
        return self.pid.gains

    @property
    def relative_gains(self) -> tuple[float, float, float]:
        """``K / K0`` used at the last sample."""
        return self._k

    def reset(self) -> None:
        """Base gains, PID at rest, error history cleared."""
        self.pid.reset()
        self.pid.set_gains(*(self.base.kp, self.base.ki, self.base.kd))
        self._k = (1.0, 1.0, 1.0)
        self._e1 = 0.0
        self._de = 0.0

    def command(self, target: float, measurement: float | None = None,
                dt: float | None = None) -> float:
        """One sample: fuzzy gain update from (e, de/dt), then the PID output."""
        if measurement is None:
            raise ValueError("FuzzyPID.command needs a measurement")
        h = dt if dt is not None else self.pid.dt
        if h is None:
            raise ValueError("FuzzyPID needs dt (argument or PID dt=...); clocks are not used "
                             "for the error rate")
        e = target - measurement
        de = (e - self._e1) / h
        if self.de_tau > 0.0:
            de = self._de + h / (self.de_tau + h) * (de - self._de)
        self._e1, self._de = e, de
        dkp, dki, dkd = self.surface.lookup(e / self.e_scale, de / self.de_scale)
        ap, ai, ad = self.alpha
        if self.update == "recursive":
            lo, hi = self.k_bounds
            kp, ki, kd = self._k
            kp, ki, kd = kp + ap * dkp, ki + ai * dki, kd + ad * dkd
            kp = lo if kp < lo else (hi if kp > hi else kp)
            ki = lo if ki < lo else (hi if ki > hi else ki)
            kd = lo if kd < lo else (hi if kd > hi else kd)
        else:
            kp, ki, kd = 1.0 + ap * dkp, 1.0 + ai * dki, 1.0 + ad * dkd
        self._k = (kp, ki, kd)
        b, pid = self.base, self.pid
        # finite by construction (finite base gains, bounded dK): skip set_gains' checks
        pid.kp, pid.ki, pid.kd = b.kp * kp, b.ki * ki, b.kd * kd
        return self.pid.command(target, measurement, h)

