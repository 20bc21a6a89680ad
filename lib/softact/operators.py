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

from dataclasses import dataclass
from functools import lru_cache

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
    "mpi_inverse_exact",
    "mpi_roots",
    "mpi_branch",
    "dz_table",
    "InverseResult",
    "invertibility",
    "InvertibilityReport",
    "Dip",
    "RootBand",
    "Reach",
    "Sweep",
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
    xs, ys = np.empty(n), np.empty(n)
    iters = np.zeros(n, dtype=np.int64)
    conv = np.zeros(n, dtype=np.bool_)
    bracketed = np.ones(n, dtype=np.bool_)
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
            bracketed[k] = False
        elif f_hi < 0.0:          # target above what this state can reach: clamp
            x, ok = hi, False
            bracketed[k] = False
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
        ys[k] = _mpi_eval(x, s, r, w, d, v)
        for i in range(r.shape[0]):  # only the accepted command moves the play states (Eq. 8)
            s[i] = min(max(s[i], x - r[i]), x + r[i])
    return xs, iters, conv, bracketed, ys, s


# Exact inverse. From a fixed play state the MPI output is y(x) = F(z(x)): the PI output
# z(x) = sum_i w_i clamp(s_i, x - r_i, x + r_i) is piecewise linear in the trial input x (play i
# starts to move where x passes s_i + r_i going up, s_i - r_i going down), and the dead-zone map F
# is a fixed piecewise-linear function of z, tabulated as values Fb at its breakpoints bp with the
# slopes a_lo, a_hi beyond them. The kernels find the z-levels where F = target (closed intervals,
# ascending) and walk the pieces of z(x) outwards from the previous input.
@njit(cache=True)
def _dz_map(z, bp, fb, a_lo, a_hi):
    """F(z) from the table: linear interpolation between breakpoints, end slopes beyond."""
    k = bp.shape[0]
    if z <= bp[0]:
        return fb[0] + a_lo * (z - bp[0])
    if z >= bp[k - 1]:
        return fb[k - 1] + a_hi * (z - bp[k - 1])
    a, b = 0, k - 1
    while b - a > 1:
        mid = (a + b) // 2
        if bp[mid] <= z:
            a = mid
        else:
            b = mid
    return fb[a] + (fb[b] - fb[a]) * ((z - bp[a]) / (bp[b] - bp[a]))


@njit(cache=True)
def _add_root(zl, zh, n, lo, hi):
    """Append the closed interval [lo, hi] to the ascending root list, merging an overlap."""
    if n > 0 and lo <= zh[n - 1]:
        if hi > zh[n - 1]:
            zh[n - 1] = hi
        return n
    zl[n] = lo
    zh[n] = hi
    return n + 1


@njit(cache=True)
def _z_roots(t, bp, fb, a_lo, a_hi, run_g0, run_g1, run_sign, zl, zh):
    """Levels z with F(z) = t as ascending closed intervals (points have zl == zh); their count.

    ``F`` is split into runs of segments with one slope sign (segment 0 is ``z <= bp[0]``,
    segment ``g`` is ``[bp[g-1], bp[g]]``, the last ``z >= bp[-1]``); a monotone run holds at
    most one root, found by bisecting its breakpoints, a flat run holds an interval or nothing.
    """
    k = bp.shape[0]
    n = 0
    for q in range(run_g0.shape[0]):
        g0, g1, sg = run_g0[q], run_g1[q], run_sign[q]
        i0 = g0 - 1 if g0 > 0 else 0            # first and last breakpoint of the run
        i1 = g1 if g1 < k else k - 1
        if sg == 0:
            if t == fb[i0]:
                n = _add_root(zl, zh, n, bp[g0 - 1] if g0 > 0 else -np.inf,
                              bp[g1] if g1 < k else np.inf)
            continue
        f_first, f_last = sg * (fb[i0] - t), sg * (fb[i1] - t)
        if (g0 > 0 and f_first > 0.0) or (g1 < k and f_last < 0.0):
            continue                              # t outside this run's outputs
        if f_first >= 0.0:
            z = bp[0] + (t - fb[0]) / a_lo if f_first > 0.0 else bp[i0]
        elif f_last <= 0.0:
            z = bp[k - 1] + (t - fb[k - 1]) / a_hi if f_last < 0.0 else bp[i1]
        else:
            a, b = i0, i1
            while b - a > 1:
                mid = (a + b) // 2
                if sg * (fb[mid] - t) <= 0.0:
                    a = mid
                else:
                    b = mid
            z = bp[a] + (t - fb[a]) * ((bp[b] - bp[a]) / (fb[b] - fb[a]))
        n = _add_root(zl, zh, n, z, z)
    return n


def _runs(bp: np.ndarray, fb: np.ndarray, a_lo: float, a_hi: float):
    """Runs of the dead-zone map's segments with one slope sign: first and last segment, sign."""
    sign = np.sign(np.concatenate([[a_lo], np.diff(fb) / np.diff(bp), [a_hi]])).astype(np.int64)
    cut = np.flatnonzero(sign[1:] != sign[:-1]) + 1
    g0 = np.concatenate([[0], cut]).astype(np.int64)
    g1 = np.concatenate([cut - 1, [sign.size - 1]]).astype(np.int64)
    return g0, g1, sign[g0].astype(np.float64)


@njit(cache=True)
def _ordered(s, r):
    """``|s_{i+1} - s_i| <= r_{i+1} - r_i`` for all i: then the plays start to move in index
    order on both sides (``s_i + r_i`` ascending, ``s_i - r_i`` descending). The demagnetised
    state has the property and every play update keeps it, so it holds for every state the
    model reaches."""
    for i in range(1, r.shape[0]):
        if abs(s[i] - s[i - 1]) > r[i] - r[i - 1] + 1e-12:
            return False
    return True


@njit(cache=True)
def _play_orders(s, r, ordered, up, down):
    """Order in which the plays start to move going up and going down from the state."""
    if ordered:
        for i in range(r.shape[0]):
            up[i] = i
            down[i] = i
    else:
        up[:] = np.argsort(s + r)
        down[:] = np.argsort(r - s)


@njit(cache=True)
def _walk(direction, x0, z0, s, r, w, order, end, zl, zh, nz, roots, collect):
    """Walk one side of y(x) = F(z(x)) from x0 to ``end`` piece by piece.

    ``collect`` False: return ``(x, pieces)`` of the first root met (``nan`` if none).
    ``collect`` True: store every root met (excluding x0) in ``roots`` and return their count.
    """
    m = r.shape[0]
    x, z, g = x0, z0, 0.0
    idx, pieces, count = 0, 0, 0
    while True:
        # the next piece: the plays that already move join the slope g; the piece ends where
        # the next play starts to move (written out in each walk: as a helper it costs numba
        # 2-3x the time of the whole inverse)
        b = end
        while idx < m:
            i = order[idx]
            bi = s[i] + direction * r[i]
            if (bi - x) * direction <= 0.0:      # play i already moves on this side
                g += w[i]
                idx += 1
            else:
                if (bi - end) * direction < 0.0:
                    b = bi
                break
        zb = z + g * (b - x)
        pieces += 1
        if zb > z:                                # first root level in (z, zb]
            for q in range(nz):
                if zh[q] > z:
                    zc = max(zl[q], z)
                    if zc > zb:
                        break
                    xr = min(max(x + (zc - z) / g, min(x, b)), max(x, b))
                    if not collect:
                        return xr, pieces
                    roots[count] = xr
                    count += 1
        elif zb < z:                              # first root level in [zb, z)
            for q in range(nz - 1, -1, -1):
                if zl[q] < z:
                    zc = min(zh[q], z)
                    if zc < zb:
                        break
                    xr = min(max(x + (zc - z) / g, min(x, b)), max(x, b))
                    if not collect:
                        return xr, pieces
                    roots[count] = xr
                    count += 1
        if b == end:
            break
        x, z = b, zb
    if collect:
        return float(count), pieces
    return np.nan, pieces


@njit(cache=True)
def _walk_nearest(direction, x0, z0, s, r, w, order, end, t, bp, fb, a_lo, a_hi, folds, best):
    """Walk one side for the input whose output is nearest ``t`` (piece ends and the dead-zone
    map's turning points are the only candidates); ``best = [err, dist, x]`` is updated."""
    m = r.shape[0]
    x, z, g = x0, z0, 0.0
    idx = 0
    while True:
        b = end
        while idx < m:
            i = order[idx]
            bi = s[i] + direction * r[i]
            if (bi - x) * direction <= 0.0:
                g += w[i]
                idx += 1
            else:
                if (bi - end) * direction < 0.0:
                    b = bi
                break
        zb = z + g * (b - x)
        for f in folds:
            zf = bp[f]
            if (zf - z) * (zf - zb) < 0.0:
                xf = x + (zf - z) / g
                err, dist = abs(fb[f] - t), abs(xf - x0)
                if err < best[0] or (err == best[0] and dist < best[1]):
                    best[0], best[1], best[2] = err, dist, xf
        err, dist = abs(_dz_map(zb, bp, fb, a_lo, a_hi) - t), abs(b - x0)
        if err < best[0] or (err == best[0] and dist < best[1]):
            best[0], best[1], best[2] = err, dist, b
        if b == end:
            return
        x, z = b, zb


@njit(cache=True)
def _exact_inverse(targets, r, w, bp, fb, a_lo, a_hi, runs0, runs1, runs_sign, folds, state, x0,
                   lo, hi, count_roots):
    n, m = targets.shape[0], r.shape[0]
    xs, ys = np.empty(n), np.empty(n)
    reach = np.zeros(n, dtype=np.bool_)
    nroots = np.full(n, -1, dtype=np.int64)
    pieces = np.zeros(n, dtype=np.int64)
    s = state.copy()
    nzmax = runs0.shape[0] + 1
    zl, zh = np.empty(nzmax), np.empty(nzmax)
    roots = np.empty((m + 1) * nzmax)
    up, down = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
    ordered = _ordered(s, r)
    _play_orders(s, r, ordered, up, down)
    best = np.empty(3)
    z0 = 0.0
    for i in range(m):
        z0 += w[i] * s[i]
    for k in range(n):
        t = targets[k]
        nz = _z_roots(t, bp, fb, a_lo, a_hi, runs0, runs1, runs_sign, zl, zh)
        if not ordered:
            _play_orders(s, r, ordered, up, down)
        at_x0 = False
        for q in range(nz):
            if zl[q] <= z0 <= zh[q]:
                at_x0 = True
        x, p, pref = x0, 0, 1.0
        if not at_x0:
            pref = 1.0 if t > _dz_map(z0, bp, fb, a_lo, a_hi) else -1.0
            x, p = _walk(pref, x0, z0, s, r, w, up if pref > 0 else down, hi if pref > 0 else lo,
                         zl, zh, nz, roots, False)
            if np.isnan(x):
                x, p2 = _walk(-pref, x0, z0, s, r, w, down if pref > 0 else up,
                              lo if pref > 0 else hi, zl, zh, nz, roots, False)
                p += p2
        reach[k] = not np.isnan(x)
        if not reach[k]:
            best[0], best[1], best[2] = abs(_dz_map(z0, bp, fb, a_lo, a_hi) - t), 0.0, x0
            _walk_nearest(pref, x0, z0, s, r, w, up if pref > 0 else down, hi if pref > 0 else lo,
                          t, bp, fb, a_lo, a_hi, folds, best)
            _walk_nearest(-pref, x0, z0, s, r, w, down if pref > 0 else up,
                          lo if pref > 0 else hi, t, bp, fb, a_lo, a_hi, folds, best)
            x = best[2]
            reach[k] = best[0] <= 1e-12        # met to rounding at an end of the range
        if count_roots:
            c_up, _ = _walk(1.0, x0, z0, s, r, w, up, hi, zl, zh, nz, roots, True)
            c_dn, _ = _walk(-1.0, x0, z0, s, r, w, down, lo, zl, zh, nz, roots, True)
            nroots[k] = max(int(c_up) + int(c_dn) + (1 if at_x0 else 0), 1 if reach[k] else 0)
        pieces[k] = p
        xs[k] = x
        z0 = 0.0
        for i in range(m):
            si = min(max(s[i], x - r[i]), x + r[i])
            s[i] = si
            z0 += w[i] * si
        ys[k] = _dz_map(z0, bp, fb, a_lo, a_hi)
        x0 = x
    return xs, ys, reach, nroots, pieces, s


@njit(cache=True)
def _roots_of(t, r, w, bp, fb, a_lo, a_hi, runs0, runs1, runs_sign, s, x0, lo, hi):
    """Every input in [lo, hi] with output t from state s, ascending."""
    m = r.shape[0]
    nzmax = runs0.shape[0] + 1
    zl, zh = np.empty(nzmax), np.empty(nzmax)
    nz = _z_roots(t, bp, fb, a_lo, a_hi, runs0, runs1, runs_sign, zl, zh)
    up, down = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
    _play_orders(s, r, _ordered(s, r), up, down)
    z0 = 0.0
    for i in range(m):
        z0 += w[i] * s[i]
    buf_up, buf_dn = np.empty((m + 1) * nzmax), np.empty((m + 1) * nzmax)
    c_up, _ = _walk(1.0, x0, z0, s, r, w, up, hi, zl, zh, nz, buf_up, True)
    c_dn, _ = _walk(-1.0, x0, z0, s, r, w, down, lo, zl, zh, nz, buf_dn, True)
    at_x0 = False
    for q in range(nz):
        if zl[q] <= z0 <= zh[q]:
            at_x0 = True
    mid = np.array([x0]) if at_x0 else np.zeros(0)
    return np.concatenate((buf_dn[:int(c_dn)][::-1], mid, buf_up[:int(c_up)]))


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


# ----------------------------------------------------------------------------- MPI inverses
@dataclass(frozen=True)
class InverseResult:
    """Result of an MPI inverse over a target sequence (:func:`mpi_inverse`,
    :func:`mpi_inverse_exact`).

    Attributes
    ----------
    x : ndarray
        Accepted (normalised) inputs, one per target.
    iterations : ndarray of int
        Bisection: iterations per target (0 when an end of the interval already met the
        tolerance or the target was clamped). Exact: linear pieces walked.
    converged : ndarray of bool
        Bisection: ``|f(x)| < eps`` reached. Exact: the target was met (it is reachable).
    state : ndarray
        Play states after the last accepted input.
    y : ndarray
        Model output after each accepted input: the target (to rounding) when it was met, else
        the nearest output the inverse could reach.
    reachable : ndarray of bool
        Exact: the target is an output of the model from the state it was commanded in.
        Bisection: it lies between the outputs at ``lo`` and ``hi`` (the bisection's bracket).
    n_roots : ndarray of int
        Exact with ``count_roots``: how many inputs give the target from that state (a dip in the
        branch gives several); -1 when not counted.
    method : str
        ``"bisection"`` or ``"exact"``.
    """

    x: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    state: np.ndarray
    y: np.ndarray
    reachable: np.ndarray
    n_roots: np.ndarray
    method: str


def mpi_inverse(targets, r, w, d=None, v=None, state=None, eps: float = 0.0022,
                max_iter: int = 64, lo: float = 0.0, hi: float = 1.0) -> InverseResult:
    """Stateful bisection inverse of the MPI model (seed 000 Eq. 6-8), normalised units.

    For each target ``y*`` in turn, bisect ``[lo, hi]`` for the input ``x`` with
    ``|MPI(x; state) - y*| < eps``, evaluating the model from the *current* play states without
    changing them; then accept ``x`` and move the play states with it (Eq. 8). A target outside
    the outputs at ``lo`` and ``hi`` from the current state is clamped to ``lo`` or ``hi`` and
    flagged unconverged and not ``reachable``.

    From a fixed state the output is continuous in the input, so the bisection meets ``eps`` for
    every bracketed target. Where the branch has dips the target has several roots and which one
    the bisection lands on depends on the midpoints, not on the previous command: the commands
    can jump back and forth on a slowly moving target (:func:`invertibility` counts this);
    :func:`mpi_inverse_exact` keeps them continuous.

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
    """The dead-zone map ``F(z) = z + sum_j v_j S_{d_j}(z)`` as a table.

    ``F`` is piecewise linear in ``z`` with breakpoints at the non-zero thresholds.

    Returns
    -------
    bp : ndarray
        Breakpoints, ascending (``[0.0]`` when there are none, so the table is never empty).
    fb : ndarray
        ``F`` at the breakpoints.
    a_lo, a_hi : float
        Slopes of ``F`` below the first and above the last breakpoint.
    folds : ndarray of int
        Indices into ``bp`` where the slope of ``F`` changes sign (or turns zero): the only
        places where ``F`` can have a local extremum.

    Examples
    --------
    >>> bp, fb, a_lo, a_hi, folds = dz_table([0.0, 0.2, 0.5], [0.5, -2.0, 2.0])
    >>> bp.tolist(), fb.round(3).tolist(), a_lo, a_hi, folds.tolist()
    ([0.2, 0.5], [0.3, 0.15], 1.5, 1.5, [0, 1])
    """
    d = _thresholds(d, "d", non_negative=False) if np.size(d) else np.zeros(0)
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


@njit(cache=True)
def _input_interval(s, r):
    """Inputs consistent with the play states: ``[max(s - r), min(s + r)]``."""
    a, b = -np.inf, np.inf
    for i in range(r.shape[0]):
        a = max(a, s[i] - r[i])
        b = min(b, s[i] + r[i])
    return a, b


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
    """Exact stateful inverse of the MPI model: every root, and a rule that keeps commands continuous.

    From the current play states the output is ``y(x) = F(z(x))``: the PI output ``z`` is
    piecewise linear in the trial input ``x`` (play ``i`` starts to move where ``x`` passes
    ``s_i + r_i`` going up and ``s_i - r_i`` going down) and the dead-zone map ``F`` is piecewise
    linear in ``z`` (breakpoints at the thresholds ``d_j``, :func:`dz_table`). The inverse finds
    the levels ``z`` where ``F(z) = y*`` and walks the pieces of ``z(x)`` outwards from the
    previous input ``x0``: each root is found exactly (to rounding), with no tolerance and no
    iteration cap. Trial evaluations never change the stored states; only the accepted input
    moves them.

    Continuity rule (which root)
        A rising target (``y* > y(x0)``) takes the root nearest ``x0`` on the loading side
        ``x >= x0``; a falling one the root nearest ``x0`` on the unloading side ``x <= x0``:
        the command keeps travelling the branch the target is travelling. Only when that side
        has no root is the nearest root on the other side taken. A slowly rising (falling)
        target therefore gives a non-decreasing (non-increasing) command sequence that jumps
        forward only where the branch folds back (a dip), never backwards.
    Unreachable targets
        When no input in ``[lo, hi]`` gives ``y*`` from the current state (below the branch's
        floor or above its ceiling), the command is clamped to the input whose output is
        nearest ``y*`` (nearest ``x0`` among equals); ``reachable`` is ``False`` and ``y`` is
        that nearest reachable output.

    Parameters
    ----------
    targets : array_like, shape (n,)
        Normalised target outputs.
    r, w, d, v : array_like
        Model parameters as in :func:`mpi`.
    state : array_like, optional
        Initial play states (default zeros).
    x_prev : float, optional
        The input the states were left at (default: implied by the states; with ``r[0] = 0``
        it is ``state[0]``).
    lo, hi : float
        Input range.
    count_roots : bool
        Also count every root of each target (``n_roots``); a second walk over the range.

    Returns
    -------
    InverseResult
        ``method="exact"``; ``iterations`` counts the linear pieces walked.

    Examples
    --------
    A PI model whose loading branch dips (cumulative weight ``1 - 1.5 < 0`` for ``x`` in
    (0.3, 0.5)): output 0.25 has three inputs on initial loading; the exact inverse takes the
    first, the one reached by travelling up from 0.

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
    """Every input in ``[lo, hi]`` whose output is ``target`` from ``state``, ascending.

    The same exact piecewise-linear walk as :func:`mpi_inverse_exact`, without choosing.

    Examples
    --------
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


def mpi_branch(r, w, d=None, v=None, state=None, x_prev=None, lo: float = 0.0,
               hi: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The output for every trial input in ``[lo, hi]`` from a fixed state, as exact vertices.

    Loading side (``x >= x_prev``) and unloading side (``x <= x_prev``) of the state's branch,
    ascending in ``x``: between consecutive vertices the output is linear in the input (the
    vertices are where a play starts to move and where the PI output crosses a breakpoint of
    the dead-zone map). The walk of :func:`invertibility`, from any state.

    Returns
    -------
    x, y : ndarray
        Vertices (normalised input and output); ``x_prev`` is one of them.

    Examples
    --------
    >>> x, y = mpi_branch([0.0, 0.3, 0.5], [1.0, -1.5, 1.5])
    >>> x.round(6).tolist(), y.round(6).tolist()
    ([0.0, 0.3, 0.5, 1.0], [0.0, 0.3, 0.2, 0.7])
    """
    r, w, d, v = _mpi_args(r, w, d, v)
    _interval(lo, hi)
    s = _state(state, r)
    x0 = _previous_input(s, r, x_prev, float(lo), float(hi))
    bp, fb, a_lo, a_hi, _, _ = _tables(d.tobytes(), v.tobytes())
    every = np.arange(bp.size)                    # a vertex at every breakpoint of F: linear pieces
    size = 2 * (r.size + 2) * (every.size + 1) + 4
    sides = []
    for direction, end in ((-1.0, float(lo)), (1.0, float(hi))):
        bx, by = np.empty(size), np.empty(size)
        n = _side_vertices(direction, x0, s, r, w, bp, fb, a_lo, a_hi, every, end, bx, by)
        sides.append((bx[:n], by[:n]))
    (xd, yd), (xu, yu) = sides
    return np.concatenate([xd[::-1], xu[1:]]), np.concatenate([yd[::-1], yu[1:]])


# ----------------------------------------------------------------------------- invertibility
@njit(cache=True)
def _side_vertices(direction, x0, s, r, w, bp, fb, a_lo, a_hi, folds, end, out_x, out_y):
    """Vertices of y(x) on one side of x0, in walk order, x0 first: the pieces' ends and where
    z crosses a turning point of F; y is monotone between consecutive vertices. Their count."""
    m = r.shape[0]
    up, down = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
    _play_orders(s, r, _ordered(s, r), up, down)
    order = up if direction > 0 else down
    z = 0.0
    for i in range(m):
        z += w[i] * s[i]
    out_x[0], out_y[0] = x0, _dz_map(z, bp, fb, a_lo, a_hi)
    n, x, g, idx = 1, x0, 0.0, 0
    while True:
        b = end
        while idx < m:
            i = order[idx]
            bi = s[i] + direction * r[i]
            if (bi - x) * direction <= 0.0:
                g += w[i]
                idx += 1
            else:
                if (bi - end) * direction < 0.0:
                    b = bi
                break
        zb = z + g * (b - x)
        lo_z, hi_z = min(z, zb), max(z, zb)
        if zb != z:
            f_range = range(folds.shape[0]) if zb > z else range(folds.shape[0] - 1, -1, -1)
            for q in f_range:
                zf = bp[folds[q]]
                if lo_z < zf < hi_z:
                    out_x[n], out_y[n] = x + (zf - z) / g, fb[folds[q]]
                    n += 1
        if b != x:
            out_x[n], out_y[n] = b, _dz_map(zb, bp, fb, a_lo, a_hi)
            n += 1
        if b == end:
            return n
        x, z = b, zb


@dataclass(frozen=True)
class Dip:
    """A stretch of a monotone-input branch along which the model output runs backwards.

    Attributes
    ----------
    history : tuple of float
        Turning points (normalised inputs) that lead from the demagnetised state to the state
        the branch starts from; the branch starts at the last one (``()``: initial loading).
    direction : str
        ``"inflation"`` (input increasing) or ``"deflation"`` (input decreasing).
    x_start, x_end : float
        Where the output stood at its running extreme before falling back, and where it
        regains that level (or the end of the branch).
    x_deepest : float
        Input where the dip is deepest.
    depth : float
        Largest amount the output falls back (normalised output units).
    y_low, y_high : float
        Output interval swept twice by the dip: targets in it have at least two roots.
    """

    history: tuple
    direction: str
    x_start: float
    x_end: float
    x_deepest: float
    depth: float
    y_low: float
    y_high: float

    def branch(self, fmt=None, unit: str = "") -> str:
        """The branch in words, e.g. ``"inflating after 0 -> 0.96 -> 0"``.

        ``fmt`` formats the turning points (default ``"{:.3g}"`` of the normalised input),
        ``unit`` follows them.

        >>> Dip((0.96, 0.0), "inflation", 0.8, 0.89, 0.88, 0.02, 0.74, 0.76).branch()
        'inflating after 0 -> 0.96 -> 0'
        """
        if not self.history:
            return "initial loading" if self.direction == "inflation" else "deflating"
        verb = "inflating" if self.direction == "inflation" else "deflating"
        return f"{verb} after {_path(self.history, fmt)}{unit}"


def _path(history, fmt=None) -> str:
    fmt = fmt or (lambda x: f"{x:.3g}")
    return " -> ".join(fmt(x) for x in (0.0, *history))


def _rank(value: float) -> float:
    """``value`` rounded to 1e-9 normalised, for ranking dips, bands and reachable ranges."""
    return round(float(value), 9)


def _better(dip: Dip, than: Dip | None) -> bool:
    """Deeper, or as deep (to 1e-12) with fewer turning points."""
    if than is None or dip.depth > than.depth + 1e-12:
        return True
    return dip.depth >= than.depth - 1e-12 and len(dip.history) < len(than.history)


@dataclass(frozen=True)
class RootBand:
    """Targets with several roots from one state: the widest contiguous band.

    Attributes
    ----------
    history : tuple of float
        Turning points leading to the state (see :class:`Dip`).
    y_low, y_high : float
        The band (normalised outputs); every target inside has at least two roots.
    max_roots : int
        Most roots of any target from this state.
    """

    history: tuple
    y_low: float
    y_high: float
    max_roots: int


@dataclass(frozen=True)
class Reach:
    """What the model can reach from one state: targets outside ``[floor, ceiling]`` are not an
    output for any input in the range (the inverse clamps them)."""

    history: tuple
    floor: float
    ceiling: float


@dataclass(frozen=True)
class Sweep:
    """One inverse driven along a slow monotone target sweep from a state.

    Attributes
    ----------
    name : str
        What the sweep is, e.g. ``"rising from the demagnetised state"``.
    method : str
        ``"exact"`` or ``"bisection"``.
    history : tuple of float
        Turning points leading to the starting state.
    n_targets : int
    reversals : int
        Sign changes of the command increments (0: the command moved one way only).
    backward : int
        Command increments against the sweep's direction.
    max_backward : float
        Largest of those (normalised input). Within the bisection's tolerance band the command
        jitters back and forth a little even on a monotone branch; jumps between the roots of
        a dip move it back much further.
    max_jump : float
        Largest ``|x_k - x_{k-1}|`` (normalised input) between consecutive commands.
    jump_target : float
        Target at which it happened (normalised output).
    unmet : int
        Targets the inverse could have met but missed: bisection targets inside its bracket that
        missed the tolerance within the iteration cap (exact: none, by construction).
    clamped : int
        Targets the inverse clamped: exact, not reachable from the state; bisection, outside
        its bracket (the outputs at ``lo`` and ``hi``), which can be reachable where the branch
        dips below its end.
    """

    name: str
    method: str
    history: tuple
    n_targets: int
    reversals: int
    backward: int
    max_backward: float
    max_jump: float
    jump_target: float
    unmet: int
    clamped: int


@dataclass(frozen=True)
class InvertibilityReport:
    """Dips, multiple roots, reach and command jumps of a PI/MPI model (:func:`invertibility`).

    Attributes
    ----------
    monotone : bool
        No dip on any branch checked: every target has at most one root.
    max_depth : float
        Deepest dip found (0 when monotone), normalised output units.
    deepest : Dip or None
    dips : list of Dip
        The deepest dip of every state family searched (demagnetised, first- and second-order
        grid, random sequences, refined), deepest first.
    root_bands : list of RootBand
        The widest bands of targets with several roots, one per state, widest first.
    max_roots : int
        Most roots any target has from any state checked.
    multi_root_states : int
        States (of ``n_states``) from which some target has several roots.
    n_states : int
        States checked.
    reach : list of Reach
        Demagnetised, at the top (after ``0 -> hi``), at the bottom after a full cycle, and the
        states with the highest floor and the lowest ceiling.
    sweeps : list of Sweep
        Both inverses on slow rising and falling target sweeps.
    tol : float
        The bisection's tolerance in the sweeps (normalised output).
    sweep_step : float
        Target step of the sweeps (normalised output).
    pi_cumulative : ndarray
        Cumulative play weights ``W_k = w_1 + ... + w_k``: the PI slope while the ``k``
        smallest plays move. A negative entry makes the PI output run backwards.
    dz_slopes : ndarray, shape (n_d + 1, 3)
        Rows ``(z_from, z_to, slope)`` of the dead-zone map ``z -> y``. A negative slope folds
        the output back.
    scaling : tuple or None
        ``(x_min, x_max, y_min, y_max)`` for physical units in :meth:`summary`.
    """

    monotone: bool
    max_depth: float
    deepest: Dip | None
    dips: list
    root_bands: list
    max_roots: int
    multi_root_states: int
    n_states: int
    reach: list
    sweeps: list
    tol: float
    sweep_step: float
    pi_cumulative: np.ndarray
    dz_slopes: np.ndarray
    scaling: tuple | None = None

    def summary(self, x_unit: str = "", y_unit: str = "") -> str:
        """A few lines for a notebook or a log; physical values (with the given unit names)
        beside the normalised ones when the report has a scaling."""
        if self.scaling is None:
            px = py = dy = (lambda v: f"{v:.3g}")
        else:
            x0, x1, y0, y1 = self.scaling
            px = (lambda v: f"{x0 + v * (x1 - x0):.4g}")
            py = (lambda v: f"{y0 + v * (y1 - y0):.4g}")
            dy = (lambda v: f"{v * (y1 - y0):.3g}")
        xu, yu = (f" {x_unit}" if x_unit else ""), (f" {y_unit}" if y_unit else "")
        lines = []
        if self.deepest is None:
            lines.append(f"monotone: no dip from the {self.n_states} states checked; every "
                         "target has at most one root")
        else:
            dp = self.deepest
            lines.append(f"deepest dip {dp.depth:.4f} normalised ({dy(dp.depth)}{yu}), "
                         f"{dp.branch(px, xu)}: input {px(dp.x_start)}-{px(dp.x_end)}{xu}, "
                         f"deepest at {px(dp.x_deepest)}{xu}")
            lines.append(f"dips (deepest per state family, of {self.n_states} states checked):")
            for dip in self.dips[:6]:
                lines.append(f"  {dip.depth:.4f} ({dy(dip.depth)}{yu}) {dip.branch(px, xu)}, "
                             f"deepest at {px(dip.x_deepest)}{xu}")
        lines.append(f"targets with several roots: from {self.multi_root_states} of "
                     f"{self.n_states} states, up to {self.max_roots} roots")
        for band in self.root_bands[:3]:
            lines.append(f"  {py(band.y_low)}-{py(band.y_high)}{yu} after "
                         f"{_path(band.history, px)}{xu} ({band.max_roots} roots)")
        lines.append("reachable outputs (targets outside are clamped):")
        for rc, what in zip(self.reach, ("demagnetised", "at the top", "after a full cycle",
                                         "highest floor", "lowest ceiling")):
            lines.append(f"  {what:18s} {py(rc.floor)}-{py(rc.ceiling)}{yu} "
                         f"(after {_path(rc.history, px)}{xu})")
        lines.append(f"slow sweeps (target step {self.sweep_step:.3g} normalised): command "
                     "reversals, largest step back, largest jump")
        dx = (lambda v: f"{v * (1 if self.scaling is None else x1 - x0):.3g}{xu}")
        for sw in self.sweeps:
            lines.append(f"  {sw.name:36s} {sw.method:9s} {sw.reversals:4d} reversals, back "
                         f"{dx(sw.max_backward)}, jump {dx(sw.max_jump)} at "
                         f"{py(sw.jump_target)}{yu}, {sw.clamped} clamped, {sw.unmet} missed")
        neg = np.flatnonzero(self.pi_cumulative < 0)
        if neg.size:
            lines.append(f"negative cumulative play weight at k = {(neg + 1).tolist()}")
        for z0, z1, sl in (self.dz_slopes[self.dz_slopes[:, 2] < 0] if self.dz_slopes.size else []):
            lines.append(f"dead-zone map slope {sl:.3g} for z in [{z0:.3f}, {z1:.3f}]")
        return "\n".join(lines)


class _Model:
    """The arrays the report needs, and the static map y(x) from a state as vertices."""

    def __init__(self, r, w, d, v, lo, hi):
        self.r, self.w, self.d, self.v, self.lo, self.hi = r, w, d, v, lo, hi
        self.bp, self.fb, self.a_lo, self.a_hi, self.folds = dz_table(d, v)
        size = 2 * (r.size + 2) * (self.folds.size + 1) + 4
        self._bx, self._by = np.empty(size), np.empty(size)

    def state(self, history) -> tuple[np.ndarray, float]:
        s, x = np.zeros(self.r.size), min(max(0.0, self.lo), self.hi)
        for x in history:
            s = np.clip(s, x - self.r, x + self.r)
        return s, float(x)

    def side(self, s, x0, direction):
        """Vertices (x, y) of one side of the map from x0 in walk order, x0 first."""
        n = _side_vertices(float(direction), x0, s, self.r, self.w, self.bp, self.fb, self.a_lo,
                           self.a_hi, self.folds, self.hi if direction > 0 else self.lo,
                           self._bx, self._by)
        return self._bx[:n].copy(), self._by[:n].copy()


def _dip_on(xs, ys, history, direction) -> Dip | None:
    """The deepest dip along one side's vertices (walk order), or None."""
    run = np.maximum.accumulate(ys) if direction == "inflation" else np.minimum.accumulate(ys)
    lag = np.abs(run - ys)
    j = int(np.argmax(lag))
    if lag[j] <= 1e-12:
        return None
    top = int(np.flatnonzero(lag[:j] <= 1e-12)[-1])
    level = run[j]
    after = np.flatnonzero((ys[j:] - level) * (1 if direction == "inflation" else -1) >= 0)
    if after.size:
        k = j + int(after[0])
        frac = (level - ys[k - 1]) / (ys[k] - ys[k - 1])
        x_end = float(xs[k - 1] + frac * (xs[k] - xs[k - 1]))
    else:
        x_end = float(xs[-1])
    xa, xb = sorted((float(xs[top]), x_end))
    return Dip(tuple(float(h) for h in history), direction, xa, xb, float(xs[j]), float(lag[j]),
               float(min(ys[j], level)), float(max(ys[j], level)))


def _root_band(x, y) -> tuple[float, float, int, bool]:
    """Widest band of targets with several roots of the map with vertices (x, y), ascending."""
    u = np.unique(y)
    if u.size < 2:
        return 0.0, 0.0, int(u.size > 0), False
    mids = 0.5 * (u[:-1] + u[1:])
    cross = ((y[:-1, None] - mids[None, :]) * (y[1:, None] - mids[None, :]) < 0).sum(axis=0)
    multi = cross >= 2
    if not multi.any():
        return 0.0, 0.0, int(cross.max()), False
    best, start, widest = (0.0, 0.0), None, -1.0
    for k in range(mids.size + 1):
        if k < mids.size and multi[k]:
            start = k if start is None else start
        elif start is not None:
            lo_, hi_ = float(u[start]), float(u[k])
            if hi_ - lo_ > widest:
                best, widest = (lo_, hi_), hi_ - lo_
            start = None
    return best[0], best[1], int(cross.max()), True


def _analyse(model: _Model, history):
    """Dips of both sides, the widest multi-root band and the reach of one state."""
    s, x0 = model.state(history)
    xu, yu = model.side(s, x0, 1)
    xd, yd = model.side(s, x0, -1)
    dips = [dip for dip in (_dip_on(xu, yu, history, "inflation"),
                            _dip_on(xd, yd, history, "deflation")) if dip is not None]
    x = np.concatenate([xd[::-1], xu[1:]])
    y = np.concatenate([yd[::-1], yu[1:]])
    lo_, hi_, nmax, multi = _root_band(x, y)
    band = RootBand(tuple(float(h) for h in history), lo_, hi_, nmax)
    return dips, band, multi, Reach(band.history, float(y.min()), float(y.max()))


def _depth(model: _Model, history) -> float:
    dips, _, _, _ = _analyse(model, history)
    return max((d.depth for d in dips), default=0.0)


def _valid(history, lo, hi) -> bool:
    """Turning points alternate (up from lo first) and stay within [lo, hi]."""
    prev, up = lo, True
    for x in history:
        if not lo <= x <= hi or (x <= prev if up else x >= prev):
            return False
        prev, up = x, not up
    return True


def _refine(model: _Model, history, depth: float, step: float) -> tuple[tuple, float]:
    """Coordinate search on the turning points, halving the step down to 1e-5."""
    hist = list(history)
    while step >= 1e-5:
        improved = True
        while improved:
            improved = False
            for k in range(len(hist)):
                for sign in (1.0, -1.0):
                    trial = hist.copy()
                    trial[k] = min(max(trial[k] + sign * step, model.lo), model.hi)
                    if not _valid(trial, model.lo, model.hi):
                        continue
                    dep = _depth(model, trial)
                    if dep > depth + 1e-15:
                        hist, depth, improved = trial, dep, True
        step /= 2
    return tuple(hist), depth


def _sweep(model: _Model, name, history, direction, step, tol):
    """Both inverses along a slow target sweep from ``history`` towards the side's extreme."""
    s, x0 = model.state(history)
    xs, ys = model.side(s, x0, direction)
    end = ys.max() if direction > 0 else ys.min()
    targets = np.arange(ys[0] + direction * step, end, direction * step)
    out = []
    if targets.size < 2:
        return out
    for method in ("exact", "bisection"):
        if method == "exact":
            res = mpi_inverse_exact(targets, model.r, model.w, model.d, model.v, s, x0,
                                    model.lo, model.hi)
        else:
            res = mpi_inverse(targets, model.r, model.w, model.d, model.v, s, eps=tol,
                              lo=model.lo, hi=model.hi)
        dx = np.diff(np.concatenate([[x0], res.x]))
        moves = np.sign(dx[np.abs(dx) > 1e-12])
        j = int(np.argmax(np.abs(dx)))
        back = -direction * dx
        out.append(Sweep(name, method, tuple(float(h) for h in history), int(targets.size),
                         int((moves[1:] != moves[:-1]).sum()), int((moves == -direction).sum()),
                         float(max(back.max(), 0.0)), float(abs(dx[j])), float(targets[j]),
                         int((res.reachable & ~res.converged).sum()),
                         int((~res.reachable).sum())))
    return out


def invertibility(r, w, d=None, v=None, tol: float = 0.0022, n_grid: int = 50,
                  n_random: int = 1000, seed: int = 0, sweep_step: float = 5e-4,
                  lo: float = 0.0, hi: float = 1.0, scaling: tuple | None = None
                  ) -> InvertibilityReport:
    """Where a PI/MPI model's output runs backwards, what that does to its inverses, and what
    it can reach.

    From any fixed state the output is continuous in the input, so both inverses meet their
    target whenever it lies between the branch's floor and ceiling: dips never make the inverse
    fail. What dips do is make it non-unique: a target in a dip's output band has several roots,
    and an inverse that does not follow the branch (the bisection) jumps between them. The
    report gives, over the states checked, the deepest dip and where, the targets with several
    roots, the targets that cannot be reached (clamped by the inverse), and the command
    reversals and largest command jump of both inverses on slow rising and falling sweeps.

    States checked: the demagnetised state; first-order reversal states ``0 -> p`` and
    second-order ``0 -> p -> q`` (``q < p``) for ``p, q`` on a grid of ``n_grid + 1`` points of
    ``[lo, hi]``; ``n_random`` random alternating sequences of 3-6 turning points; then the
    deepest few refined by a coordinate search on their turning points. From each, both sides
    of the static map ``y(x)`` are walked exactly (piecewise linear: vertices where a play
    starts to move and where the PI output crosses a turning point of the dead-zone map).

    Why this covers the dips. Along a monotone branch the slope of the output is
    ``F'(z) * W``: ``F'`` the slope of the dead-zone map at the PI output ``z``, ``W`` the
    summed weight of the plays that move. Away from a turning point the plays join in
    threshold order (reachable states keep ``s_i + r_i`` ascending and ``s_i - r_i``
    descending), so ``W`` only takes the cumulative weights ``W_k = w_1 + ... + w_k``, each
    over a travel of at most ``2 (r_{k+1} - r_k)``, the full length only when the previous
    branch was long enough to saturate play ``k + 1``; older turning points can only make
    plays join together and skip some ``W_k``. A dip therefore comes from a negative ``W_k``
    (the PI output runs back) or a negative ``F'`` (the dead-zone map folds it back), and it is
    deepest where a full-length negative-``W`` stretch meets a steep part of ``F``, or where
    ``z`` crosses a falling part of ``F`` at full speed. The full length needs a turning point
    after a long branch (first order: unloading from a peak; second order: reloading from a
    valley after a peak) and the two turning points of the second-order grid place the
    stretch at any level of ``z``; the random longer sequences check that more turning points
    find nothing deeper (seed 000's deepest dip is second order: re-inflating after
    ``0 -> 0.96 -> 0``, deeper than any first-order one), and the tests compare the result
    with a brute-force search over random third-order sequences.

    Parameters
    ----------
    r, w, d, v : array_like
        Model parameters as in :func:`mpi` (normalised).
    tol : float
        The bisection's tolerance in the sweeps (seed 000: 0.0022).
    n_grid : int
        Grid intervals for the first- and second-order turning points.
    n_random : int
        Random turning-point sequences (``seed`` seeds them).
    seed : int
    sweep_step : float
        Target increment of the slow sweeps (normalised output).
    lo, hi : float
        Input range.
    scaling : tuple, optional
        ``(x_min, x_max, y_min, y_max)`` carried into the report for physical units.

    Examples
    --------
    >>> invertibility([0.0, 0.5], [1.0, 0.5], n_grid=4, n_random=0).monotone
    True
    >>> rep = invertibility([0.0, 0.3, 0.5], [1.0, -1.5, 1.5], n_grid=10, n_random=20)
    >>> rep.monotone, round(rep.max_depth, 3), rep.max_roots
    (False, 0.2, 3)
    >>> [(s.method, s.reversals) for s in rep.sweeps[:2]]
    [('exact', 0), ('bisection', 0)]
    """
    r, w, d, v = _mpi_args(r, w, d, v)
    _interval(lo, hi)
    if n_grid < 1 or n_random < 0:
        raise ValueError(f"n_grid >= 1 and n_random >= 0 expected, got {n_grid!r}, {n_random!r}")
    if not (sweep_step > 0 and np.isfinite(sweep_step)):
        raise ValueError(f"sweep_step: expected a positive step, got {sweep_step!r}")
    model = _Model(r, w, d, v, float(lo), float(hi))
    grid = lo + (hi - lo) * np.arange(n_grid + 1) / n_grid
    rng = np.random.default_rng(seed)
    families = {"demagnetised": [()], "first order": [(p,) for p in grid[1:]],
                "second order": [(p, q) for p in grid[1:] for q in grid if q < p],
                "random": []}
    for _ in range(n_random):
        hist, x, up = [], lo, True
        for _ in range(int(rng.integers(3, 7))):
            x = rng.uniform(x, hi) if up else rng.uniform(lo, x)
            hist.append(float(x))
            up = not up
        families["random"].append(tuple(hist))
    best: dict[str, Dip] = {}
    bands, reach, n_multi, max_roots, n_states = [], [], 0, 0, 0
    for family, histories in families.items():
        for hist in histories:
            dips, band, multi, rc = _analyse(model, hist)
            n_states += 1
            n_multi += multi
            max_roots = max(max_roots, band.max_roots)
            if multi:
                bands.append(band)
            reach.append(rc)
            for dip in dips:
                if _better(dip, best.get(family)):
                    best[family] = dip
    # ranks compare values rounded to 1e-9 normalised, then the simpler history: equal dips and
    # bands (the same analytic depth reached from several states) tie exactly, and their order must
    # not follow the last bits of the arithmetic, which differ between CPUs' code paths
    order = (lambda dp: (-_rank(dp.depth), len(dp.history)))
    ranked = sorted(best.values(), key=order)
    for dip in ranked[:3]:
        hist, _ = _refine(model, dip.history, dip.depth, (hi - lo) / n_grid / 2)
        found, _, _, _ = _analyse(model, hist)
        n_states += 1
        top = max(found, key=lambda dp: dp.depth)
        if _better(top, best.get("refined")):
            best["refined"] = top
    dips = sorted({dp.history + (dp.direction,): dp for dp in best.values()}.values(), key=order)
    deepest = dips[0] if dips else None
    bands.sort(key=lambda b: (-_rank(b.y_high - b.y_low), len(b.history), _rank(b.y_low)))
    top_state = (float(hi),)
    cycle = (float(hi), float(lo))
    reach_out = [_analyse(model, h)[3] for h in ((), top_state, cycle)]
    reach_out += [min(reach, key=lambda rc: (-_rank(rc.floor), len(rc.history))),
                  min(reach, key=lambda rc: (_rank(rc.ceiling), len(rc.history)))]
    sweeps = _sweep(model, "rising from the demagnetised state", (), 1, sweep_step, tol)
    sweeps += _sweep(model, "falling from the top", top_state, -1, sweep_step, tol)
    if deepest is not None and deepest.history:
        sweeps += _sweep(model, "through the deepest dip", deepest.history,
                         1 if deepest.direction == "inflation" else -1, sweep_step, tol)
    edges = np.concatenate([[-np.inf], d, [np.inf]])
    mids = np.concatenate([d[:1] - 1.0, 0.5 * (d[:-1] + d[1:]), d[-1:] + 1.0]) if d.size else [0.0]
    slope = 1.0 + (dead_zone_slope(mids, d) @ v if d.size else 0.0)
    return InvertibilityReport(
        monotone=deepest is None, max_depth=0.0 if deepest is None else deepest.depth,
        deepest=deepest, dips=dips, root_bands=bands[:10], max_roots=max_roots,
        multi_root_states=n_multi, n_states=n_states, reach=reach_out, sweeps=sweeps,
        tol=float(tol), sweep_step=float(sweep_step), pi_cumulative=np.cumsum(w),
        dz_slopes=np.column_stack([edges[:-1], edges[1:], slope]), scaling=scaling)
