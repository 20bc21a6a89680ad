"""Rate-independent hysteresis operators: play, dead-zone, PI and MPI models, and their inverses.

Everything here works on normalised, float64 arrays and is pure: operator state goes in as an
argument and the final state comes out, nothing is kept between calls. The loops run in private
numba kernels; the public wrappers validate their inputs and raise ``ValueError`` naming the
argument and the offending index.

Definitions (seed 000 Eq. 3-4, seed 001 Eq. 4-5)
-------------------------------------------------
play        ``F_r[x](k) = max(x(k) - r, min(x(k) + r, F_r[x](k-1)))``, i.e. the previous output
            clamped into ``[x(k) - r, x(k) + r]``; threshold ``r >= 0`` (``r = 0`` is the identity).
dead-zone   one-sided, after Xie et al. (2018): ``S_d(z) = max(z - d, 0)`` for ``d > 0``,
            ``S_0(z) = z`` (the identity), ``S_d(z) = min(z - d, 0)`` for ``d < 0``.
PI          ``z = sum_i w_i F_{r_i}[x]``.
MPI         ``y = z + sum_j v_j S_{d_j}(z)`` with ``z`` the PI output.

Examples
--------
>>> import numpy as np
>>> y, s = play(np.array([0.0, 0.5, 1.0, 0.5, 0.0]), 0.2)
>>> y.round(2).tolist(), round(s, 2)
([0.0, 0.3, 0.8, 0.7, 0.2], 0.2)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

__all__ = [
    "play",
    "play_bank",
    "dead_zone",
    "dead_zone_slope",
    "pi",
    "mpi",
    "mpi_step",
    "pi_inverse_params",
    "pi_inverse",
    "pcpi",
    "pcpi_inverse",
    "PCPIInverse",
    "mpi_inverse",
    "InverseResult",
    "invertibility",
    "InvertibilityReport",
    "Dip",
]


# ----------------------------------------------------------------------------- validation
def _series(x, name: str) -> np.ndarray:
    arr = np.ascontiguousarray(np.asarray(x, dtype=np.float64))
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D series, got shape {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ValueError(f"{name}: non-finite value {float(arr[bad[0]])!r} at index {bad[0]}")
    return arr


def _thresholds(r, name: str, *, non_negative: bool = True) -> np.ndarray:
    arr = _series(r, name)
    if non_negative and (arr < 0).any():
        i = int(np.flatnonzero(arr < 0)[0])
        raise ValueError(f"{name}: thresholds must be >= 0, got {float(arr[i])!r} at index {i}")
    if arr.size > 1 and (np.diff(arr) < 0).any():
        i = int(np.flatnonzero(np.diff(arr) < 0)[0]) + 1
        raise ValueError(f"{name}: thresholds must be sorted ascending, index {i} "
                         f"({float(arr[i])!r}) is below index {i - 1} ({float(arr[i - 1])!r})")
    return arr


def _weights(wt, n: int, name: str, thr_name: str) -> np.ndarray:
    arr = _series(wt, name) if np.size(wt) else np.zeros(0)
    if arr.size != n:
        raise ValueError(f"{name}: {arr.size} weights for {n} thresholds in {thr_name}")
    return arr


def _state(state, r: np.ndarray, name: str = "state") -> np.ndarray:
    if state is None:
        return np.zeros(r.size)
    arr = _series(state, name)
    if arr.size != r.size:
        raise ValueError(f"{name}: {arr.size} values for {r.size} play operators")
    return arr.copy()


def _mpi_args(r, w, d, v):
    r = _thresholds(r, "r")
    w = _weights(w, r.size, "w", "r")
    d = _thresholds(np.zeros(0) if d is None else d, "d", non_negative=False) if (
        d is not None and np.size(d)) else np.zeros(0)
    v = _weights(np.zeros(0) if v is None else v, d.size, "v", "d")
    return r, w, d, v


# ----------------------------------------------------------------------------- kernels
@njit(cache=True, fastmath=False)
def _play_bank(x, r, state):
    n = x.shape[0]
    m = r.shape[0]
    out = np.empty((n, m))
    s = state.copy()
    for k in range(n):
        xk = x[k]
        for i in range(m):
            v = min(max(s[i], xk - r[i]), xk + r[i])
            s[i] = v
            out[k, i] = v
    return out, s


@njit(cache=True)
def _dz_value(z, d, v):
    acc = z
    for j in range(d.shape[0]):
        dj = d[j]
        if dj > 0.0:
            if z > dj:
                acc += v[j] * (z - dj)
        elif dj < 0.0:
            if z < dj:
                acc += v[j] * (z - dj)
        else:
            acc += v[j] * z
    return acc


@njit(cache=True)
def _mpi_eval(x, s, r, w, d, v):
    """MPI output at input x from play states s, without changing s (a trial evaluation)."""
    z = 0.0
    for i in range(r.shape[0]):
        z += w[i] * min(max(s[i], x - r[i]), x + r[i])
    return _dz_value(z, d, v)


@njit(cache=True)
def _mpi_series(x, r, w, d, v, state):
    n = x.shape[0]
    y = np.empty(n)
    s = state.copy()
    for k in range(n):
        xk = x[k]
        z = 0.0
        for i in range(r.shape[0]):
            si = min(max(s[i], xk - r[i]), xk + r[i])
            s[i] = si
            z += w[i] * si
        y[k] = _dz_value(z, d, v)
    return y, s


@njit(cache=True)
def _mpi_inverse(targets, r, w, d, v, state, eps, max_iter, lo, hi):
    n = targets.shape[0]
    xs = np.empty(n)
    iters = np.zeros(n, dtype=np.int64)
    conv = np.zeros(n, dtype=np.bool_)
    s = state.copy()
    for k in range(n):
        t = targets[k]
        f_lo = _mpi_eval(lo, s, r, w, d, v) - t
        f_hi = _mpi_eval(hi, s, r, w, d, v) - t
        if abs(f_lo) < eps:
            x, ok = lo, True
        elif abs(f_hi) < eps:
            x, ok = hi, True
        elif f_lo > 0.0:          # target below what this state can reach: clamp
            x, ok = lo, False
        elif f_hi < 0.0:          # target above what this state can reach: clamp
            x, ok = hi, False
        else:
            a, b = lo, hi
            x, ok = 0.5 * (a + b), False
            for it in range(1, max_iter + 1):
                x = 0.5 * (a + b)
                fm = _mpi_eval(x, s, r, w, d, v) - t
                iters[k] = it
                if abs(fm) < eps:
                    ok = True
                    break
                if fm < 0.0:
                    a = x
                else:
                    b = x
        xs[k] = x
        conv[k] = ok
        for i in range(r.shape[0]):  # only the accepted command moves the play states (Eq. 8)
            s[i] = min(max(s[i], x - r[i]), x + r[i])
    return xs, iters, conv, s


@njit(cache=True)
def _poly_q_scalar(x, q):
    out = 0.0
    for i in range(q.shape[0] - 1, -1, -1):
        out = (out + q[i]) * x
    return out


@njit(cache=True)
def _pcpi_inverse(target, r, w, q, r_inv, w_inv, s, tol, max_iter):
    n, m = target.shape[0], r.shape[0]
    xs, its = np.empty(n), np.zeros(n, dtype=np.int64)
    conv, res = np.zeros(n, dtype=np.bool_), np.empty(n)
    s = s.copy()
    s_inv, no_dz = np.empty(m), np.zeros(0)
    x_prev = s[0] if m else 0.0
    for k in range(n):
        tail, cum = 0.0, 0.0
        for i in range(m - 1, -1, -1):   # s'_i = W_i s_i + sum_{j>i} w_j s_j
            s_inv[i] = tail
            tail += w[i] * s[i]
        for i in range(m):
            cum += w[i]
            s_inv[i] += cum * s[i]
        x = x_prev
        for it in range(1, max_iter + 1):
            x_new = _mpi_eval(target[k] - _poly_q_scalar(x, q), s_inv, r_inv, w_inv, no_dz, no_dz)
            its[k] = it
            step, x = abs(x_new - x), x_new
            if step <= tol:
                conv[k] = True
                break
            if not np.isfinite(x):
                break
        xs[k] = x
        if np.isfinite(x):
            z = 0.0
            for i in range(m):
                s[i] = min(max(s[i], x - r[i]), x + r[i])
                z += w[i] * s[i]
            res[k] = z + _poly_q_scalar(x, q) - target[k]
            x_prev = x
        else:
            res[k] = np.nan
    return xs, its, conv, res, s


# ----------------------------------------------------------------------------- forward models
def play(x, r: float, y0: float = 0.0) -> tuple[np.ndarray, float]:
    """One play (backlash) operator over a series (seed 000 Eq. 4).

    Parameters
    ----------
    x : array_like, shape (n,)
        Input series.
    r : float
        Threshold (half the backlash width), ``r >= 0``; ``r = 0`` gives the identity.
    y0 : float
        Output before the first sample (the operator's initial state).

    Returns
    -------
    y : ndarray, shape (n,)
        Operator output; always within ``[x - r, x + r]``.
    y_final : float
        State after the last sample, to pass as ``y0`` to continue the series.

    Examples
    --------
    >>> y, s = play([0.0, 1.0, 0.0], 0.25)
    >>> y.tolist(), s
    ([0.0, 0.75, 0.25], 0.25)
    """
    out, s = play_bank(x, np.array([float(r)]), np.array([float(y0)]))
    return out[:, 0], float(s[0])


def play_bank(x, r, state=None) -> tuple[np.ndarray, np.ndarray]:
    """A bank of play operators with thresholds ``r`` over one input series.

    Parameters
    ----------
    x : array_like, shape (n,)
        Input series.
    r : array_like, shape (m,)
        Thresholds, non-negative and sorted ascending.
    state : array_like, shape (m,), optional
        Initial outputs of the operators (default zeros: the demagnetised state for inputs >= 0).

    Returns
    -------
    out : ndarray, shape (n, m)
        ``out[k, i]`` is operator ``i`` after sample ``k``.
    state : ndarray, shape (m,)
        Final outputs, to continue the series.

    Examples
    --------
    >>> out, s = play_bank([0.4, 0.0], [0.0, 0.1, 0.3])
    >>> out.round(2).tolist()
    [[0.4, 0.3, 0.1], [0.0, 0.1, 0.1]]
    """
    x = _series(x, "x")
    r = _thresholds(r, "r")
    return _play_bank(x, r, _state(state, r))


def dead_zone(z, d) -> np.ndarray:
    """One-sided dead-zone operators ``S_d(z)`` (seed 000 Eq. 3; Xie et al. 2018).

    ``d > 0``: ``max(z - d, 0)``; ``d = 0``: the identity ``z``; ``d < 0``: ``min(z - d, 0)``.

    Parameters
    ----------
    z : array_like, shape (n,)
        Input (in the MPI model: the PI output).
    d : array_like, shape (m,)
        Thresholds, sorted ascending (negative values allowed: mirrored operators).

    Returns
    -------
    ndarray, shape (n, m)

    Examples
    --------
    >>> dead_zone([-0.5, 0.2, 0.8], [-0.2, 0.0, 0.5]).round(2).tolist()
    [[-0.3, -0.5, 0.0], [0.0, 0.2, 0.0], [0.0, 0.8, 0.3]]
    """
    z = _series(z, "z")[:, None]
    d = _thresholds(d, "d", non_negative=False)[None, :]
    shifted = z - d
    return np.where(d > 0, np.maximum(shifted, 0.0), np.where(d < 0, np.minimum(shifted, 0.0),
                                                                z + 0.0 * d))


def dead_zone_slope(z, d) -> np.ndarray:
    """Derivative ``dS_d/dz`` (0 or 1) of each dead-zone operator; shape (n, m).

    Examples
    --------
    >>> dead_zone_slope([0.2, 0.8], [0.0, 0.5]).tolist()
    [[1.0, 0.0], [1.0, 1.0]]
    """
    z = _series(z, "z")[:, None]
    d = _thresholds(d, "d", non_negative=False)[None, :]
    return np.where(d > 0, z > d, np.where(d < 0, z < d, True)).astype(np.float64)


def pi(x, r, w, state=None) -> tuple[np.ndarray, np.ndarray]:
    """Prandtl-Ishlinskii model ``z = sum_i w_i F_{r_i}[x]`` (seed 001 Eq. 5).

    Returns the output series and the final play states.

    Examples
    --------
    >>> z, s = pi([0.0, 1.0, 0.0], [0.0, 0.5], [1.0, 1.0])
    >>> z.tolist()
    [0.0, 1.5, 0.5]
    """
    return mpi(x, r, w, None, None, state)


def mpi(x, r, w, d=None, v=None, state=None) -> tuple[np.ndarray, np.ndarray]:
    """Modified Prandtl-Ishlinskii model of seed 000 Eq. 3 over a whole input series.

    ``y = z + sum_j v_j S_{d_j}(z)`` with ``z = sum_i w_i F_{r_i}[x]``.

    Parameters
    ----------
    x : array_like, shape (n,)
        Normalised input series.
    r, w : array_like, shape (n_p,)
        Play thresholds (>= 0, ascending) and weights.
    d, v : array_like, shape (n_d,), optional
        Dead-zone thresholds (ascending) and weights; omit both for a plain PI model.
    state : array_like, shape (n_p,), optional
        Initial play outputs (default zeros).

    Returns
    -------
    y : ndarray, shape (n,)
    state : ndarray, shape (n_p,)
        Final play outputs.

    Examples
    --------
    >>> y, s = mpi([0.0, 1.0, 0.0], [0.0], [1.0], [0.0, 0.5], [0.0, 1.0])
    >>> y.tolist()
    [0.0, 1.5, 0.0]
    """
    x = _series(x, "x")
    r, w, d, v = _mpi_args(r, w, d, v)
    return _mpi_series(x, r, w, d, v, _state(state, r))


def mpi_step(x_k: float, state, r, w, d=None, v=None) -> tuple[float, np.ndarray]:
    """One MPI sample: output at input ``x_k`` and the new play states; ``state`` is not modified.

    Examples
    --------
    >>> s0 = np.zeros(2)
    >>> y, s1 = mpi_step(0.6, s0, [0.0, 0.2], [0.5, 0.5])
    >>> round(y, 3), s1.tolist(), s0.tolist()
    (0.5, [0.6, 0.4], [0.0, 0.0])
    """
    y, s = mpi(np.array([float(x_k)]), r, w, d, v, state)
    return float(y[0]), s


# ----------------------------------------------------------------------------- PI inverse
def pi_inverse_params(r, w, state=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Kuhnen's analytic inverse of a PI model: thresholds, weights and initial states.

    For ``z = sum_i w_i F_{r_i}[x]`` with ``0 = r_1 < r_2 < ...`` and all cumulative weights
    ``W_i = w_1 + ... + w_i > 0``, the inverse is again a PI model ``x = sum_i w'_i F_{r'_i}[z]``:

    ``r'_i = sum_{j<=i} w_j (r_i - r_j)``, ``w'_1 = 1 / w_1``,
    ``w'_i = -w_i / (W_i W_{i-1})``, and initial states
    ``s'_i = W_i s_i + sum_{j>i} w_j s_j``.

    Seed 001 prints Eq. 7 with ``sum_{j=2}^{i-1} beta_j`` as the second factor of the
    denominator. That sum is empty (zero) for ``i = 2`` and drops ``beta_1`` for every other
    ``i``, so Eq. 7 as printed does not invert Eq. 5; the factor must be ``W_{i-1}``, the sum
    from ``j = 1``. The tests check ``pi(pi_inverse(z)) == z``.

    Raises
    ------
    ValueError
        If ``r_1 != 0``, thresholds are not strictly increasing, or a cumulative weight is not
        positive (the model is then not invertible).

    Examples
    --------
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


def pi_inverse(z, r, w, state=None) -> tuple[np.ndarray, np.ndarray]:
    """Input series that drives the PI model ``(r, w)`` from ``state`` along output ``z``.

    Returns the input series and the final play states of the *forward* model, so the
    result can be chained with :func:`pi` or further inverse calls.

    Examples
    --------
    >>> x, s = pi_inverse([0.0, 1.5, 0.5], [0.0, 0.5], [1.0, 1.0])
    >>> x.round(12).tolist()
    [0.0, 1.0, 0.0]
    """
    z = _series(z, "z")
    r_inv, w_inv, s_inv = pi_inverse_params(r, w, state)
    x, _ = _mpi_series(z, r_inv, w_inv, np.zeros(0), np.zeros(0), s_inv)
    r = np.asarray(r, dtype=np.float64)
    _, s = _play_bank(x, r, _state(state, r))
    return x, s


# ----------------------------------------------------------------------------- polynomial-corrected PI
def pcpi(x, r, w, q, state=None) -> tuple[np.ndarray, np.ndarray]:
    """Polynomial-corrected PI model of seed 001 Eq. 8-9: ``H = Hp[x] + Q(x)``.

    ``Q(x) = sum_{i=1}^{N} q_i x^i``, given as ``q = [q_1, ..., q_N]`` (no constant term).

    Examples
    --------
    >>> h, _ = pcpi([0.0, 1.0], [0.0], [1.0], [0.0, 0.5])
    >>> h.tolist()
    [0.0, 1.5]
    """
    x = _series(x, "x")
    q = _series(q, "q") if np.size(q) else np.zeros(0)
    z, s = pi(x, r, w, state)
    return z + _poly_q(x, q), s


def _poly_q(x, q: np.ndarray):
    out = np.zeros_like(np.asarray(x, dtype=np.float64))
    for c in q[::-1]:
        out = (out + c) * x
    return out


@dataclass(frozen=True)
class PCPIInverse:
    """Result of :func:`pcpi_inverse`.

    Attributes
    ----------
    x : ndarray
        Input series found.
    iterations : ndarray of int
        Feedback-loop iterations per sample.
    converged : ndarray of bool
        Whether the iteration met ``tol`` within ``max_iter``.
    residual : ndarray
        ``H(x) - target`` per sample, from the forward model.
    state : ndarray
        Final forward play states.
    """

    x: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    residual: np.ndarray
    state: np.ndarray


def pcpi_inverse(target, r, w, q, state=None, tol: float = 1e-9,
                 max_iter: int = 100) -> PCPIInverse:
    """Approximate inverse of the polynomial-corrected PI model by its feedback loop (Eq. 10).

    Seed 001 writes the inverse as the loop ``H^-1 = Hp^-1 / (1 + Q Hp^-1)``: the polynomial is
    fed back around the analytic PI inverse, which is the fixed-point iteration
    ``x <- Hp^-1[target - Q(x)]`` at the current play state. It converges when the loop gain
    ``|Q'(x)| / W`` stays below 1 (small-gain condition, ``W`` the local PI slope). Each sample
    iterates until ``|x_new - x| <= tol``; trial iterations do not move the play state, only the
    accepted input does.

    Examples
    --------
    >>> res = pcpi_inverse([0.0, 0.75, 1.2], [0.0, 0.2], [1.0, 0.5], [0.0, 0.2])
    >>> bool(res.converged.all()), float(abs(res.residual).max()) < 1e-8
    (True, True)
    """
    target = _series(target, "target")
    r = _thresholds(r, "r")
    w = _weights(w, r.size, "w", "r")
    q = _series(q, "q") if np.size(q) else np.zeros(0)
    s = _state(state, r)
    r_inv, w_inv, _ = pi_inverse_params(r, w, s)   # thresholds and weights do not change
    xs, its, conv, res, s = _pcpi_inverse(target, r, w, q, r_inv, w_inv, s, float(tol),
                                          int(max_iter))
    return PCPIInverse(xs, its, conv, res, s)


# ----------------------------------------------------------------------------- MPI inverse
@dataclass(frozen=True)
class InverseResult:
    """Result of the stateful bisection inverse.

    Attributes
    ----------
    x : ndarray
        Accepted (normalised) inputs, one per target.
    iterations : ndarray of int
        Bisection iterations per target (0 when an end of the interval already met the tolerance
        or the target was out of reach and clamped).
    converged : ndarray of bool
        ``|f(x)| < eps`` reached; ``False`` for clamped or capped targets.
    state : ndarray
        Play states after the last accepted input.
    """

    x: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    state: np.ndarray


def mpi_inverse(targets, r, w, d=None, v=None, state=None, eps: float = 0.0022,
                max_iter: int = 64, lo: float = 0.0, hi: float = 1.0) -> InverseResult:
    """Stateful bisection inverse of the MPI model (seed 000 Eq. 6-8), normalised units.

    For each target ``y*`` in turn, bisect ``[lo, hi]`` for the input ``x`` with
    ``|MPI(x; state) - y*| < eps``, evaluating the model from the *current* play states without
    changing them; then accept ``x`` and move the play states with it (Eq. 8). A target outside
    what the current state can reach is clamped to ``lo`` or ``hi`` and flagged unconverged.

    Parameters
    ----------
    targets : array_like, shape (n,)
        Normalised target outputs.
    r, w, d, v : array_like
        Model parameters as in :func:`mpi`.
    state : array_like, optional
        Initial play states (default zeros).
    eps : float
        Tolerance on the normalised output (seed 000: 0.05 mm, about 0.0022 normalised).
    max_iter : int
        Iteration cap (seed 000: 64).
    lo, hi : float
        Input search interval.

    Examples
    --------
    >>> res = mpi_inverse([0.5, 0.2], [0.0, 0.1], [0.5, 0.5], eps=1e-6)
    >>> y, _ = mpi(res.x, [0.0, 0.1], [0.5, 0.5])
    >>> bool(np.abs(y - [0.5, 0.2]).max() < 1e-6), res.iterations.tolist()
    (True, [18, 19])
    """
    targets = _series(targets, "targets")
    r, w, d, v = _mpi_args(r, w, d, v)
    if not (eps > 0 and np.isfinite(eps)):
        raise ValueError(f"eps: expected a positive tolerance, got {eps!r}")
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ValueError(f"lo, hi: expected a finite interval lo < hi, got [{lo!r}, {hi!r}]")
    if max_iter < 1:
        raise ValueError(f"max_iter: expected >= 1, got {max_iter!r}")
    x, it, ok, s = _mpi_inverse(targets, r, w, d, v, _state(state, r), float(eps), int(max_iter),
                                float(lo), float(hi))
    return InverseResult(x, it, ok, s)


# ----------------------------------------------------------------------------- invertibility
@dataclass(frozen=True)
class Dip:
    """A stretch of a monotone-input branch along which the model output runs backwards.

    Attributes
    ----------
    branch : str
        Which branch: ``"initial loading"``, ``"unloading from X"`` or ``"reloading from X"``.
    direction : str
        ``"inflation"`` (input increasing) or ``"deflation"`` (input decreasing).
    x_start, x_end : float
        Input interval over which the output is behind its running extreme.
    x_deepest : float
        Input where the dip is deepest.
    depth : float
        Largest amount the output falls back (normalised output units).
    y_low, y_high : float
        Output interval swept twice by the dip: targets in it may miss the tolerance.
    """

    branch: str
    direction: str
    x_start: float
    x_end: float
    x_deepest: float
    depth: float
    y_low: float
    y_high: float


@dataclass(frozen=True)
class InvertibilityReport:
    """Monotonicity of a PI/MPI model from the reachable states checked.

    Attributes
    ----------
    monotone : bool
        Output non-decreasing in the input on every branch checked (no dip at all).
    invertible_within_tol : bool
        Every dip is shallower than ``tol``: the bisection inverse meets ``tol`` everywhere.
    tol : float
        Tolerance used (normalised output units).
    max_depth : float
        Deepest dip found (0 when monotone).
    dips : list of Dip
        Every dip deeper than 1e-12, merged per branch.
    pi_cumulative : ndarray
        Cumulative play weights ``W_k = w_1 + ... + w_k``: the PI slope once the ``k`` smallest
        plays move. A negative entry makes the PI part itself non-monotone.
    dz_slopes : ndarray, shape (n_d + 1, 3)
        Rows ``(z_from, z_to, slope)`` of the static dead-zone map ``z -> y`` (its slope in each
        interval between thresholds). A negative slope folds the output back.
    """

    monotone: bool
    invertible_within_tol: bool
    tol: float
    max_depth: float
    dips: list = field(default_factory=list)
    pi_cumulative: np.ndarray = field(default_factory=lambda: np.zeros(0))
    dz_slopes: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def summary(self) -> str:
        """A few lines for a notebook or a log."""
        verdict = ("monotone" if self.monotone else
                   f"invertible within tol={self.tol:g}" if self.invertible_within_tol else
                   f"NOT invertible within tol={self.tol:g}")
        lines = [f"{verdict}; deepest dip {self.max_depth:.3g} over {len(self.dips)} dip(s)"]
        for dip in sorted(self.dips, key=lambda d: -d.depth)[:8]:
            lines.append(f"  {dip.direction:9s} {dip.branch:22s} x in [{dip.x_start:.3f}, "
                         f"{dip.x_end:.3f}], deepest {dip.depth:.2g} at x={dip.x_deepest:.3f}")
        neg = np.flatnonzero(self.pi_cumulative < 0)
        if neg.size:
            lines.append(f"  negative cumulative play weight at k = {(neg + 1).tolist()}")
        neg_dz = self.dz_slopes[self.dz_slopes[:, 2] < 0] if self.dz_slopes.size else []
        for z0, z1, sl in neg_dz:
            lines.append(f"  dead-zone map slope {sl:.3g} for z in [{z0:.3f}, {z1:.3f}]")
        return "\n".join(lines)


def _branch_points(r, w, d, v, s0, x_from, x_to):
    """Exact breakpoints of the piecewise-linear MPI output along a monotone input segment."""
    up = x_to > x_from
    knots = s0 + r if up else s0 - r
    inside = (knots - x_from) * (x_to - knots) > 0
    xs = np.unique(np.concatenate([[x_from, x_to], knots[inside]]))
    xs = xs if up else xs[::-1]
    s_b = np.clip(s0[None, :], xs[:, None] - r[None, :], xs[:, None] + r[None, :])
    z = s_b @ w
    if d.size:  # add the points where z crosses a dead-zone threshold inside a linear piece
        extra = []
        for j in range(d.size):
            za, zb = z[:-1] - d[j], z[1:] - d[j]
            cross = np.flatnonzero(za * zb < 0)
            extra.extend(xs[cross] + (xs[cross + 1] - xs[cross]) * za[cross] / (za[cross] - zb[cross]))
        if extra:
            xs = np.unique(np.concatenate([xs, extra]))
            xs = xs if up else xs[::-1]
            s_b = np.clip(s0[None, :], xs[:, None] - r[None, :], xs[:, None] + r[None, :])
            z = s_b @ w
    y = z + (dead_zone(z, d) @ v if d.size else 0.0)
    return xs, y, s_b[-1]


def _dips(xs, y, branch, direction, floor=1e-12):
    lag = (np.maximum.accumulate(y) - y) if direction == "inflation" else (y - np.minimum.accumulate(y))
    out, k, n = [], 0, y.size
    while k < n:
        if lag[k] > floor:
            j = k
            while j + 1 < n and lag[j + 1] > floor:
                j += 1
            seg = slice(k - 1 if k else k, min(j + 2, n))
            deepest = k + int(np.argmax(lag[k:j + 1]))
            xa, xb = sorted((float(xs[seg][0]), float(xs[seg][-1])))
            ya, yb = sorted((float(y[deepest]), float(y[deepest] + (lag[deepest] if
                             direction == "inflation" else -lag[deepest]))))
            out.append(Dip(branch, direction, xa, xb, float(xs[deepest]), float(lag[deepest]),
                           ya, yb))
            k = j + 1
        else:
            k += 1
    return out


def invertibility(r, w, d=None, v=None, tol: float = 0.0022, n_reversals: int = 20,
                  lo: float = 0.0, hi: float = 1.0) -> InvertibilityReport:
    """Check that a PI/MPI model's output is monotone in its input from reachable states.

    Along a monotone input segment the model is piecewise linear: play ``i`` starts to move
    where the input passes ``s_i +/- r_i`` and each dead-zone switches where the PI output
    passes ``d_j``. The branches are evaluated exactly at those breakpoints (no sampling gaps)
    from the demagnetised state (initial loading ``lo -> hi``) and from the states reached after
    ``n_reversals`` turning points on each side (unloading from ``x_peak`` down to ``lo`` after
    loading to ``x_peak``; reloading from ``x_valley`` up to ``hi`` after a full cycle), the
    first-order reversal curves that every staircase or step trajectory is built from.

    A dip is a stretch where the output runs back against the input direction; its depth is how
    far it falls behind the running extreme. Bisection meets its tolerance ``tol`` wherever every
    dip is shallower than ``tol``, so such a model is reported invertible within ``tol``.

    Parameters
    ----------
    r, w, d, v : array_like
        Model parameters as in :func:`mpi` (normalised).
    tol : float
        The inverse's tolerance in normalised output units.
    n_reversals : int
        Turning points per side, evenly spaced in ``(lo, hi)``.
    lo, hi : float
        Input range.

    Examples
    --------
    >>> invertibility([0.0, 0.5], [1.0, 0.5]).monotone
    True
    >>> rep = invertibility([0.0, 0.3], [1.0, -1.5])
    >>> rep.monotone, rep.invertible_within_tol
    (False, False)
    """
    r, w, d, v = _mpi_args(r, w, d, v)
    zero = np.zeros(r.size)
    dips: list[Dip] = []
    xs, y, s_top = _branch_points(r, w, d, v, zero, lo, hi)
    dips += _dips(xs, y, "initial loading", "inflation")
    xs, y, s_bottom = _branch_points(r, w, d, v, s_top, hi, lo)
    dips += _dips(xs, y, f"unloading from {hi:g}", "deflation")
    turns = lo + (hi - lo) * np.arange(1, n_reversals + 1) / (n_reversals + 1)
    for peak in turns:
        _, _, s_peak = _branch_points(r, w, d, v, zero, lo, peak)
        xs, y, _ = _branch_points(r, w, d, v, s_peak, peak, lo)
        dips += _dips(xs, y, f"unloading from {peak:.3f}", "deflation")
    for valley in turns:
        _, _, s_valley = _branch_points(r, w, d, v, s_top, hi, valley)
        xs, y, _ = _branch_points(r, w, d, v, s_valley, valley, hi)
        dips += _dips(xs, y, f"reloading from {valley:.3f}", "inflation")
    max_depth = max((dip.depth for dip in dips), default=0.0)
    edges = np.concatenate([[-np.inf], d, [np.inf]])
    mids = np.concatenate([d[:1] - 1.0, 0.5 * (d[:-1] + d[1:]), d[-1:] + 1.0]) if d.size else [0.0]
    slope = 1.0 + (dead_zone_slope(mids, d) @ v if d.size else 0.0)
    dz_slopes = np.column_stack([edges[:-1], edges[1:], slope])
    return InvertibilityReport(monotone=max_depth == 0.0, invertible_within_tol=max_depth < tol,
                               tol=float(tol), max_depth=float(max_depth), dips=dips,
                               pi_cumulative=np.cumsum(w), dz_slopes=dz_slopes)
