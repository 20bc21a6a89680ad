"""Rate-independent hysteresis operators: play, dead-zone, PI, MPI and polynomial-corrected PI.

Pure functions on normalised float64 arrays: the operator state goes in as an argument and the
final state comes out. The loops run in private numba kernels (also those of
:mod:`~softact.hysteresis.inverses` and :mod:`~softact.hysteresis.invertibility`); the public
wrappers validate their inputs and raise ``ValueError`` naming the argument and the index.

Definitions (seed 000 Eq. 3-4, seed 001 Eq. 4-5)
-------------------------------------------------
==========  ========================================================================================
play        ``F_r[x](k) = max(x(k) - r, min(x(k) + r, F_r[x](k-1)))``, i.e. the previous output
            clamped into ``[x(k) - r, x(k) + r]``; threshold ``r >= 0`` (``r = 0`` is the identity).
dead-zone   one-sided, after Xie et al. (2018): ``S_d(z) = max(z - d, 0)`` for ``d > 0``,
            ``S_0(z) = z`` (the identity), ``S_d(z) = min(z - d, 0)`` for ``d < 0``.
PI          ``z = sum_i w_i F_{r_i}[x]``.
MPI         ``y = z + sum_j v_j S_{d_j}(z)`` with ``z`` the PI output.
==========  ========================================================================================
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["play", "play_bank", "dead_zone", "dead_zone_slope", "pi", "mpi", "mpi_step", "pcpi"]


# ----------------------------------------------------------------------------- validation
def _frozen(arr: np.ndarray) -> np.ndarray:
    """A read-only view: the kernels see one array type (a model's arrays are read-only), so
    numba compiles each kernel once, not once per mix."""
    view = arr.view()
    view.flags.writeable = False
    return view


#: the empty dead-zone of a PI model, as the kernels take it
_EMPTY = _frozen(np.zeros(0))


def _series(x, name: str) -> np.ndarray:
    arr = np.ascontiguousarray(np.asarray(x, dtype=np.float64))
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D series, got shape {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ValueError(f"{name}: non-finite value {float(arr[bad[0]])!r} at index {bad[0]}")
    return _frozen(arr)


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
    arr = _series(wt, name) if np.size(wt) else _EMPTY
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
    d = _thresholds(d, "d", non_negative=False) if (d is not None and np.size(d)) else _EMPTY
    v = _weights(_EMPTY if v is None else v, d.size, "v", "d")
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
    """``|s_{i+1} - s_i| <= r_{i+1} - r_i`` for all i (so in every state the model reaches): the
    plays then start to move in index order on both sides."""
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
        # element by element: numba compiles an array-to-slice assignment with its shape-mismatch
        # message, seconds of compile time for the same copy
        by_up, by_down = np.argsort(s + r), np.argsort(r - s)
        for i in range(r.shape[0]):
            up[i] = by_up[i]
            down[i] = by_down[i]


#: What :func:`_walk` does on each piece: stop at the first root, store every root, look for the
#: output nearest the target, or store the branch's vertices.
FIRST_ROOT, EVERY_ROOT, NEAREST, VERTICES = 0, 1, 2, 3


@njit(cache=True)
def _walk(mode, direction, x0, z0, s, r, w, order, end, zl, zh, nz, t, bp, fb, a_lo, a_hi, folds,
          best, out_x, out_y):
    """Walk one side of y(x) = F(z(x)) from x0 to ``end`` piece by piece; ``(value, pieces)``.

    On each piece z is linear in x with slope ``g``, the weight of the plays that move; walking
    in ``direction`` (+1 up, -1 down), play ``order[idx]`` starts to move next, at
    ``s_i + direction * r_i``. The per-piece work is inline: a helper called on every piece
    costs numba's reference counting 2-3x the time of the whole inverse.

    ``FIRST_ROOT``: the first input whose z lies in a root level ``zl[:nz]``-``zh[:nz]``
    (:func:`_z_roots`), or nan. ``EVERY_ROOT``: every such input after x0 into ``out_x``, their
    count. ``NEAREST``: update ``best = [err, dist, x]`` with the input whose output is nearest
    ``t`` (pieces' ends and turning points ``bp[folds]``), nan. ``VERTICES``: the vertices
    (x, y) into ``out_x``, ``out_y``, x0 first, y monotone between them; their count.
    """
    m = r.shape[0]
    x, z, g = x0, z0, 0.0
    idx, pieces, n = 0, 0, 0
    if mode == VERTICES:
        out_x[0], out_y[0] = x0, _dz_map(z0, bp, fb, a_lo, a_hi)
        n = 1
    while True:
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
        if mode == FIRST_ROOT or mode == EVERY_ROOT:
            if zb > z:                            # first root level in (z, zb]
                for q in range(nz):
                    if zh[q] > z:
                        zc = max(zl[q], z)
                        if zc > zb:
                            break
                        xr = min(max(x + (zc - z) / g, min(x, b)), max(x, b))
                        if mode == FIRST_ROOT:
                            return xr, pieces
                        out_x[n] = xr
                        n += 1
            elif zb < z:                          # first root level in [zb, z)
                for q in range(nz - 1, -1, -1):
                    if zl[q] < z:
                        zc = min(zh[q], z)
                        if zc < zb:
                            break
                        xr = min(max(x + (zc - z) / g, min(x, b)), max(x, b))
                        if mode == FIRST_ROOT:
                            return xr, pieces
                        out_x[n] = xr
                        n += 1
        elif mode == NEAREST:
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
        else:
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
            break
        x, z = b, zb
    if mode == FIRST_ROOT or mode == NEAREST:
        return np.nan, pieces
    return float(n), pieces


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
        if not at_x0:              # the side the target travels first, then the other one
            pref = 1.0 if t > _dz_map(z0, bp, fb, a_lo, a_hi) else -1.0
            for side in (pref, -pref):
                x, p_side = _walk(FIRST_ROOT, side, x0, z0, s, r, w, up if side > 0 else down,
                                  hi if side > 0 else lo, zl, zh, nz, t, bp, fb, a_lo, a_hi,
                                  folds, best, roots, roots)
                p += p_side
                if not np.isnan(x):
                    break
        reach[k] = not np.isnan(x)
        if not reach[k]:
            best[0], best[1], best[2] = abs(_dz_map(z0, bp, fb, a_lo, a_hi) - t), 0.0, x0
            for side in (pref, -pref):
                _walk(NEAREST, side, x0, z0, s, r, w, up if side > 0 else down,
                      hi if side > 0 else lo, zl, zh, nz, t, bp, fb, a_lo, a_hi, folds, best,
                      roots, roots)
            x = best[2]
            reach[k] = best[0] <= 1e-12        # met to rounding at an end of the range
        if count_roots:
            c_up, _ = _walk(EVERY_ROOT, 1.0, x0, z0, s, r, w, up, hi, zl, zh, nz, t, bp, fb,
                            a_lo, a_hi, folds, best, roots, roots)
            c_dn, _ = _walk(EVERY_ROOT, -1.0, x0, z0, s, r, w, down, lo, zl, zh, nz, t, bp, fb,
                            a_lo, a_hi, folds, best, roots, roots)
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
    no_folds, best = np.zeros(0, dtype=np.int64), np.empty(3)
    c_up, _ = _walk(EVERY_ROOT, 1.0, x0, z0, s, r, w, up, hi, zl, zh, nz, t, bp, fb, a_lo, a_hi,
                    no_folds, best, buf_up, buf_up)
    c_dn, _ = _walk(EVERY_ROOT, -1.0, x0, z0, s, r, w, down, lo, zl, zh, nz, t, bp, fb, a_lo,
                    a_hi, no_folds, best, buf_dn, buf_dn)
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

    ``r >= 0`` is the threshold (half the backlash width), ``y0`` the output before the first
    sample. Returns the output series and the state after the last sample (the ``y0`` that
    continues the series).

    >>> y, s = play([0.0, 1.0, 0.0], 0.25)
    >>> y.tolist(), s
    ([0.0, 0.75, 0.25], 0.25)
    """
    out, s = play_bank(x, np.array([float(r)]), np.array([float(y0)]))
    return out[:, 0], float(s[0])


def play_bank(x, r, state=None) -> tuple[np.ndarray, np.ndarray]:
    """A bank of play operators with thresholds ``r`` (>= 0, ascending) over one input series.

    ``state`` holds the operators' initial outputs (default zeros: demagnetised). Returns
    ``out`` of shape ``(n, m)``, ``out[k, i]`` operator ``i`` after sample ``k``, and the final
    outputs.

    >>> out, s = play_bank([0.4, 0.0], [0.0, 0.1, 0.3])
    >>> out.round(2).tolist()
    [[0.4, 0.3, 0.1], [0.0, 0.1, 0.1]]
    """
    x = _series(x, "x")
    r = _thresholds(r, "r")
    return _play_bank(x, r, _state(state, r))


def dead_zone(z, d) -> np.ndarray:
    """One-sided dead-zone operators ``S_d(z)`` (seed 000 Eq. 3) for ascending thresholds ``d``,
    shape ``(n, m)``: ``max(z - d, 0)`` for ``d > 0``, ``z`` for ``d = 0``, ``min(z - d, 0)``
    for ``d < 0``.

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

    >>> dead_zone_slope([0.2, 0.8], [0.0, 0.5]).tolist()
    [[1.0, 0.0], [1.0, 1.0]]
    """
    z = _series(z, "z")[:, None]
    d = _thresholds(d, "d", non_negative=False)[None, :]
    return np.where(d > 0, z > d, np.where(d < 0, z < d, True)).astype(np.float64)


def pi(x, r, w, state=None) -> tuple[np.ndarray, np.ndarray]:
    """Prandtl-Ishlinskii model ``z = sum_i w_i F_{r_i}[x]`` (seed 001 Eq. 5).

    Returns the output series and the final play states.

    >>> z, s = pi([0.0, 1.0, 0.0], [0.0, 0.5], [1.0, 1.0])
    >>> z.tolist()
    [0.0, 1.5, 0.5]
    """
    return mpi(x, r, w, None, None, state)


def mpi(x, r, w, d=None, v=None, state=None) -> tuple[np.ndarray, np.ndarray]:
    """Modified Prandtl-Ishlinskii model of seed 000 Eq. 3 over a normalised input series.

    ``y = z + sum_j v_j S_{d_j}(z)`` with ``z = sum_i w_i F_{r_i}[x]``: play thresholds ``r``
    (>= 0, ascending) and weights ``w``, dead-zone thresholds ``d`` (ascending) and weights
    ``v`` (omit both for a PI model), initial play outputs ``state`` (default zeros). Returns
    the output series and the final play outputs.

    >>> y, s = mpi([0.0, 1.0, 0.0], [0.0], [1.0], [0.0, 0.5], [0.0, 1.0])
    >>> y.tolist()
    [0.0, 1.5, 0.0]
    """
    x = _series(x, "x")
    r, w, d, v = _mpi_args(r, w, d, v)
    return _mpi_series(x, r, w, d, v, _state(state, r))


def mpi_step(x_k: float, state, r, w, d=None, v=None) -> tuple[float, np.ndarray]:
    """One MPI sample: output at input ``x_k`` and the new play states; ``state`` is not modified.

    >>> s0 = np.zeros(2)
    >>> y, s1 = mpi_step(0.6, s0, [0.0, 0.2], [0.5, 0.5])
    >>> round(y, 3), s1.tolist(), s0.tolist()
    (0.5, [0.6, 0.4], [0.0, 0.0])
    """
    y, s = mpi(np.array([float(x_k)]), r, w, d, v, state)
    return float(y[0]), s


# ------------------------------------------------------------------------- polynomial-corrected PI
def pcpi(x, r, w, q, state=None) -> tuple[np.ndarray, np.ndarray]:
    """Polynomial-corrected PI model of seed 001 Eq. 8-9: ``H = Hp[x] + Q(x)``, with
    ``Q(x) = sum_{i=1}^{N} q_i x^i`` given as ``q = [q_1, ..., q_N]``.

    >>> h, _ = pcpi([0.0, 1.0], [0.0], [1.0], [0.0, 0.5])
    >>> h.tolist()
    [0.0, 1.5]
    """
    x = _series(x, "x")
    q = _series(q, "q") if np.size(q) else _EMPTY
    z, s = pi(x, r, w, state)
    return z + _poly_q(x, q), s


def _poly_q(x, q: np.ndarray):
    out = np.zeros_like(np.asarray(x, dtype=np.float64))
    for c in q[::-1]:
        out = (out + c) * x
    return out


@njit(cache=True)
def _input_interval(s, r):
    """Inputs consistent with the play states: ``[max(s - r), min(s + r)]``."""
    a, b = -np.inf, np.inf
    for i in range(r.shape[0]):
        a = max(a, s[i] - r[i])
        b = min(b, s[i] + r[i])
    return a, b


# ---------------------------------------------------------------------- kernels of the branch walk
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
    no_roots = np.zeros(0)
    n, _ = _walk(VERTICES, direction, x0, z, s, r, w, order, end, no_roots, no_roots, 0, 0.0, bp,
                 fb, a_lo, a_hi, folds, no_roots, out_x, out_y)
    return int(n)
