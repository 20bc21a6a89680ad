"""Inverses of the hysteresis models: Kuhnen's analytic PI inverse, the polynomial-corrected PI
feedback inverse (seed 001 Eq. 10), seed 000's bisection (Eq. 6-8) and the exact MPI inverse.

Pure functions on normalised arrays, as :mod:`softact.hysteresis.operators` (whose kernels run
the loops): trial evaluations never change the play states, only the accepted input does.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from softact.hysteresis.operators import (_EMPTY, _exact_inverse, _input_interval, _mpi_args,
                                          _mpi_inverse, _pcpi_inverse, _roots_of, _runs, _series,
                                          _state, _thresholds, _weights, dead_zone,
                                          dead_zone_slope)

__all__ = ["pi_inverse_params", "pcpi_inverse", "PCPIInverse", "mpi_inverse",
           "mpi_inverse_exact", "mpi_roots", "dz_table", "InverseResult"]


# ----------------------------------------------------------------------------- PI inverse
def pi_inverse_params(r, w, state=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Kuhnen's analytic inverse of a PI model: thresholds, weights and initial states.

    For ``z = sum_i w_i F_{r_i}[x]`` with ``0 = r_1 < r_2 < ...`` and all cumulative weights
    ``W_i = w_1 + ... + w_i > 0``, the inverse is again a PI model ``x = sum_i w'_i F_{r'_i}[z]``:

    ``r'_i = sum_{j<=i} w_j (r_i - r_j)``, ``w'_1 = 1 / w_1``, ``w'_i = -w_i / (W_i W_{i-1})``,
    initial states ``s'_i = W_i s_i + sum_{j>i} w_j s_j``.

    Seed 001's Eq. 7 prints the second factor of the denominator as ``sum_{j=2}^{i-1} beta_j``,
    which is empty at ``i = 2``; it must be ``W_{i-1}`` (the sum from ``j = 1``).

    Raises ``ValueError`` if ``r_1 != 0``, the thresholds are not strictly increasing or a
    cumulative weight is not positive (not invertible).

    >>> ri, wi, si = pi_inverse_params([0.0, 0.2], [1.0, 1.0])
    >>> ri.tolist(), wi.tolist()
    ([0.0, 0.2], [1.0, -0.5])
    """
    r = _thresholds(r, "r")
    w = _weights(w, r.size, "w", "r")
    if r.size == 0:
        raise ValueError("r: a PI model needs at least one play operator")
    if r[0] != 0.0:
        raise ValueError(f"r: the analytic inverse needs r[0] == 0 (a linear term), "
                         f"got {float(r[0])!r}")
    if r.size > 1 and (np.diff(r) <= 0).any():
        i = int(np.flatnonzero(np.diff(r) <= 0)[0]) + 1
        raise ValueError(f"r: thresholds must be strictly increasing for the inverse (index {i})")
    cum = np.cumsum(w)
    if (cum <= 0).any():
        i = int(np.flatnonzero(cum <= 0)[0])
        raise ValueError(f"w: cumulative weight w[0] + ... + w[{i}] = {cum[i]:.6g} is not positive;"
                         " the PI model is not invertible")
    r_inv = r * cum - np.cumsum(w * r)          # sum_{j<=i} w_j (r_i - r_j)
    w_inv = np.empty_like(w)
    w_inv[0] = 1.0 / w[0]
    w_inv[1:] = -w[1:] / (cum[1:] * cum[:-1])
    return r_inv, w_inv, _inverse_state(w, cum, _state(state, r))


def _inverse_state(w: np.ndarray, cum: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Initial states of the inverse plays: ``s'_i = W_i s_i + sum_{j>i} w_j s_j``."""
    tail = np.concatenate([np.cumsum((w * s)[::-1])[::-1][1:], [0.0]])
    return cum * s + tail


@dataclass(frozen=True)
class PCPIInverse:
    """Result of :func:`pcpi_inverse`: inputs found, loop iterations and whether they met
    ``tol`` per sample, the residual ``H(x) - target`` and the final forward play states."""

    x: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    residual: np.ndarray
    state: np.ndarray


def pcpi_inverse(target, r, w, q, state=None, tol: float = 1e-9,
                 max_iter: int = 100) -> PCPIInverse:
    """Approximate inverse of the polynomial-corrected PI model by its feedback loop (Eq. 10).

    Seed 001's loop ``H^-1 = Hp^-1 / (1 + Q Hp^-1)`` is the fixed-point iteration
    ``x <- Hp^-1[target - Q(x)]`` at the current play state, until ``|x_new - x| <= tol``. It
    converges while the loop gain ``|Q'(x)| / W`` (``W`` the local PI slope) stays below 1.

    >>> res = pcpi_inverse([0.0, 0.75, 1.2], [0.0, 0.2], [1.0, 0.5], [0.0, 0.2])
    >>> bool(res.converged.all()), float(abs(res.residual).max()) < 1e-8
    (True, True)
    """
    target = _series(target, "target")
    r = _thresholds(r, "r")
    w = _weights(w, r.size, "w", "r")
    q = _series(q, "q") if np.size(q) else _EMPTY
    s = _state(state, r)
    r_inv, w_inv, _ = pi_inverse_params(r, w, s)   # thresholds and weights do not change
    xs, its, conv, res, s = _pcpi_inverse(target, r, w, q, r_inv, w_inv, s, float(tol),
                                          int(max_iter))
    return PCPIInverse(xs, its, conv, res, s)


# ----------------------------------------------------------------------------- MPI inverses
@dataclass(frozen=True)
class InverseResult:
    """Result of an MPI inverse over a target sequence (:func:`mpi_inverse`,
    :func:`mpi_inverse_exact`).

    Per target: the accepted (normalised) input ``x``, ``iterations`` (bisection; exact: pieces
    walked), ``converged`` (``|f(x)| < eps``; exact: met), the output ``y`` after it,
    ``reachable`` (exact: from its state; bisection: between the outputs at ``lo`` and ``hi``),
    ``n_roots`` (exact with ``count_roots``, else -1); ``state`` after the last, ``method``.
    """

    x: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    state: np.ndarray
    y: np.ndarray
    reachable: np.ndarray
    n_roots: np.ndarray
    method: str


def mpi_inverse(targets, r, w, d=None, v=None, state=None, *, eps: float, max_iter: int,
                lo: float = 0.0, hi: float = 1.0) -> InverseResult:
    """Stateful bisection inverse of the MPI model (seed 000 Eq. 6-8), normalised units.

    For each target in turn, bisect ``[lo, hi]`` for an input whose output from the current
    play states is within ``eps``, then accept it and move the states (Eq. 8). A target outside
    the outputs at ``lo`` and ``hi`` is clamped to that end, unconverged and not ``reachable``.
    Where the branch dips a target has several roots, and which one the bisection lands on does
    not follow the previous command (:func:`mpi_inverse_exact` does).

    ``targets`` are normalised outputs; ``r, w, d, v, state`` as in :func:`mpi`; ``eps`` the
    tolerance on the normalised output (seed 000: 0.05 mm, about 0.0022), ``max_iter`` the cap
    (seed 000: 64), ``[lo, hi]`` the input interval.

    >>> from softact.hysteresis.operators import mpi
    >>> res = mpi_inverse([0.5, 0.2], [0.0, 0.1], [0.5, 0.5], eps=1e-6, max_iter=64)
    >>> y, _ = mpi(res.x, [0.0, 0.1], [0.5, 0.5])
    >>> bool(np.abs(y - [0.5, 0.2]).max() < 1e-6), res.iterations.tolist()
    (True, [18, 19])
    """
    targets = _series(targets, "targets")
    r, w, d, v = _mpi_args(r, w, d, v)
    if not (eps > 0 and np.isfinite(eps)):
        raise ValueError(f"eps: expected a positive tolerance, got {eps!r}")
    _interval(lo, hi)
    if max_iter < 1:
        raise ValueError(f"max_iter: expected >= 1, got {max_iter!r}")
    x, it, ok, bracketed, y, s = _mpi_inverse(targets, r, w, d, v, _state(state, r), float(eps),
                                              int(max_iter), float(lo), float(hi))
    return InverseResult(x, it, ok, s, y, bracketed, np.full(x.size, -1, dtype=np.int64),
                         "bisection")


def _interval(lo, hi) -> None:
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ValueError(f"lo, hi: expected a finite interval lo < hi, got [{lo!r}, {hi!r}]")


def dz_table(d, v) -> tuple[np.ndarray, np.ndarray, float, float, np.ndarray]:
    """The dead-zone map ``F(z) = z + sum_j v_j S_{d_j}(z)``, piecewise linear, as a table.

    Returns the ascending breakpoints ``bp`` (``[0.0]`` when there are none), ``F`` there, the
    slopes below the first and above the last, and the indices into ``bp`` where the slope
    changes sign or turns zero.

    >>> bp, fb, a_lo, a_hi, folds = dz_table([0.0, 0.2, 0.5], [0.5, -2.0, 2.0])
    >>> bp.tolist(), fb.round(3).tolist(), a_lo, a_hi, folds.tolist()
    ([0.2, 0.5], [0.3, 0.15], 1.5, 1.5, [0, 1])
    """
    d = _thresholds(d, "d", non_negative=False) if np.size(d) else _EMPTY
    v = _weights(v, d.size, "v", "d")
    bp = np.unique(d[d != 0.0])
    if bp.size == 0:
        bp = np.zeros(1)
    fb = bp + (dead_zone(bp, d) @ v if d.size else 0.0)
    ends = np.array([bp[0] - 1.0, bp[-1] + 1.0])
    a_lo, a_hi = 1.0 + (dead_zone_slope(ends, d) @ v if d.size else np.zeros(2))
    slopes = np.concatenate([[a_lo], np.diff(fb) / np.diff(bp), [a_hi]])
    sign = np.sign(slopes)
    folds = np.flatnonzero((sign[:-1] != sign[1:]) | (sign[:-1] == 0))
    return bp, fb, float(a_lo), float(a_hi), folds.astype(np.int64)


@lru_cache(maxsize=64)
def _tables(d_bytes: bytes, v_bytes: bytes):
    """:func:`dz_table` and its monotone runs, cached per model (a controller asks every period)."""
    bp, fb, a_lo, a_hi, folds = dz_table(np.frombuffer(d_bytes), np.frombuffer(v_bytes))
    return bp, fb, a_lo, a_hi, folds, _runs(bp, fb, a_lo, a_hi)


def _previous_input(s: np.ndarray, r: np.ndarray, x_prev, lo: float, hi: float) -> float:
    """The input the play states were left at: ``x_prev`` checked, or the states' own."""
    a, b = _input_interval(s, r)
    if x_prev is None:
        if a > b + 1e-9:
            raise ValueError(f"state: no input is consistent with these play states "
                             f"(max(s - r) = {a:.6g} > min(s + r) = {b:.6g}); pass states the "
                             "model reached, or the previous command as x_prev")
        if r.size and r[0] == 0.0:
            x = float(s[0])                       # the identity play holds the input itself
        else:
            x = min(max(0.5 * (a + b) if np.isfinite(a + b) else 0.0, a), b)
    else:
        x = float(x_prev)
        if not (np.isfinite(x) and a - 1e-9 <= x <= b + 1e-9):
            raise ValueError(f"x_prev: {x_prev!r} is not consistent with the play states (they "
                             f"allow [{a:.6g}, {b:.6g}])")
    if not lo - 1e-12 <= x <= hi + 1e-12:
        raise ValueError(f"state: the previous input {x:.6g} lies outside [lo, hi] = "
                         f"[{lo:g}, {hi:g}]")
    return min(max(x, lo), hi)


def mpi_inverse_exact(targets, r, w, d=None, v=None, state=None, x_prev=None, lo: float = 0.0,
                      hi: float = 1.0, count_roots: bool = False) -> InverseResult:
    """Exact stateful inverse of the MPI model: every root, and the one that keeps commands
    continuous.

    From fixed play states the output is ``y(x) = F(z(x))``, the PI output ``z`` piecewise
    linear in the trial input ``x`` and the dead-zone map ``F`` piecewise linear in ``z``
    (:func:`dz_table`). The inverse finds the levels ``z`` where ``F(z) = y*`` and walks the
    pieces of ``z(x)`` outwards from the previous input ``x0``: exact to rounding, with no
    tolerance or iteration cap.

    Which root: a rising target (``y* > y(x0)``) takes the root nearest ``x0`` with
    ``x >= x0``, a falling one the nearest with ``x <= x0``, the other side only when that side
    has none; so a slowly rising target gives non-decreasing commands that jump forward only
    over a dip. A target no input in ``[lo, hi]`` reaches is clamped to the input whose output
    is nearest (nearest ``x0`` among equals), ``reachable`` False.

    Arguments as :func:`mpi_inverse`; ``x_prev`` is the input the states were left at (default
    implied by them), ``count_roots`` also counts every root (``n_roots``), ``iterations`` are
    the linear pieces walked.

    A PI model whose loading branch dips (cumulative weight ``1 - 1.5 < 0`` on (0.3, 0.5)):
    output 0.25 has three inputs on initial loading; the inverse takes the first.

    >>> r, w = [0.0, 0.3, 0.5], [1.0, -1.5, 1.5]
    >>> res = mpi_inverse_exact([0.25], r, w, count_roots=True)
    >>> res.x.round(6).tolist(), res.n_roots.tolist(), bool(res.reachable[0])
    ([0.25], [3], True)
    >>> mpi_roots(0.25, r, w).round(6).tolist()
    [0.25, 0.4, 0.55]

    Up to 0.2, then past the dip's top (0.3) to 0.31, then a target out of reach:

    >>> res = mpi_inverse_exact([0.2, 0.31, 2.0], r, w)
    >>> res.x.round(6).tolist(), res.reachable.tolist(), round(float(res.y[-1]), 6)
    ([0.2, 0.61, 1.0], [True, True, False], 0.7)
    """
    targets = _series(targets, "targets")
    r, w, d, v = _mpi_args(r, w, d, v)
    _interval(lo, hi)
    s = _state(state, r)
    x0 = _previous_input(s, r, x_prev, float(lo), float(hi))
    bp, fb, a_lo, a_hi, folds, runs = _tables(d.tobytes(), v.tobytes())
    x, y, reach, nroots, pieces, s = _exact_inverse(targets, r, w, bp, fb, a_lo, a_hi, *runs,
                                                    folds, s, x0, float(lo), float(hi),
                                                    bool(count_roots))
    return InverseResult(x, pieces, reach.copy(), s, y, reach, nroots, "exact")


def mpi_roots(target: float, r, w, d=None, v=None, state=None, x_prev=None, lo: float = 0.0,
              hi: float = 1.0) -> np.ndarray:
    """Every input in ``[lo, hi]`` whose output is ``target`` from ``state``, ascending (the
    walk of :func:`mpi_inverse_exact`, without choosing).

    >>> mpi_roots(0.5, [0.0, 0.2], [0.5, 0.5]).round(6).tolist()
    [0.6]
    """
    r, w, d, v = _mpi_args(r, w, d, v)
    _interval(lo, hi)
    t = float(_series(target, "target")[0])
    s = _state(state, r)
    x0 = _previous_input(s, r, x_prev, float(lo), float(hi))
    bp, fb, a_lo, a_hi, _, runs = _tables(d.tobytes(), v.tobytes())
    return _roots_of(t, r, w, bp, fb, a_lo, a_hi, *runs, s, x0, float(lo), float(hi))
