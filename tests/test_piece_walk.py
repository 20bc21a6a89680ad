"""The one piece walk of the exact MPI inverse, the root finder and the branch walk.

``operators._walk`` walks one side of ``y(x) = F(z(x))`` piece by piece for every caller, with
what it does on a piece chosen by its mode. Before, each caller had its own copy of the walk;
the previous kernels are kept here as plain Python (the walks :func:`walk_first_or_every`,
:func:`walk_nearest` and :func:`vertices`, and their callers). Each caller (``_exact_inverse``,
``_roots_of``, ``_side_vertices``) runs on random models and states, from states the model
reaches and from states whose plays start to move out of index order, and must give the
previous kernel's outputs to the bit.
"""

import numpy as np
import pytest

from softact.hysteresis import inverses, operators
from softact.hysteresis.operators import _dz_map


# ------------------------------------------------------------------ the walks before: references
def walk_first_or_every(direction, x0, z0, s, r, w, order, end, zl, zh, nz, roots, collect):
    """The first root met (``collect`` False) or every root met (True), as the inverse walked."""
    m = r.shape[0]
    x, z, g = x0, z0, 0.0
    idx, pieces, count = 0, 0, 0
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
        pieces += 1
        if zb > z:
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
        elif zb < z:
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


def walk_nearest(direction, x0, z0, s, r, w, order, end, t, bp, fb, a_lo, a_hi, folds, best):
    """The input whose output is nearest ``t``, into ``best = [err, dist, x]``."""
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


def vertices(direction, x0, z, s, r, w, order, end, bp, fb, a_lo, a_hi, folds, out_x, out_y):
    """The branch's vertices on one side, x0 first; their count."""
    m = r.shape[0]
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


def exact_inverse_before(targets, r, w, bp, fb, a_lo, a_hi, runs0, runs1, runs_sign, folds, state,
                         x0, lo, hi, count_roots):
    """``_exact_inverse`` before the walks became one."""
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
    ordered = operators._ordered(s, r)
    operators._play_orders(s, r, ordered, up, down)
    best = np.empty(3)
    z0 = 0.0
    for i in range(m):
        z0 += w[i] * s[i]
    for k in range(n):
        t = targets[k]
        nz = operators._z_roots(t, bp, fb, a_lo, a_hi, runs0, runs1, runs_sign, zl, zh)
        if not ordered:
            operators._play_orders(s, r, ordered, up, down)
        at_x0 = False
        for q in range(nz):
            if zl[q] <= z0 <= zh[q]:
                at_x0 = True
        x, p, pref = x0, 0, 1.0
        if not at_x0:
            pref = 1.0 if t > operators._dz_map(z0, bp, fb, a_lo, a_hi) else -1.0
            x, p = walk_first_or_every(pref, x0, z0, s, r, w, up if pref > 0 else down,
                                       hi if pref > 0 else lo, zl, zh, nz, roots, False)
            if np.isnan(x):
                x, p2 = walk_first_or_every(-pref, x0, z0, s, r, w, down if pref > 0 else up,
                                            lo if pref > 0 else hi, zl, zh, nz, roots, False)
                p += p2
        reach[k] = not np.isnan(x)
        if not reach[k]:
            best[0], best[1], best[2] = abs(operators._dz_map(z0, bp, fb, a_lo, a_hi) - t), 0.0, x0
            walk_nearest(pref, x0, z0, s, r, w, up if pref > 0 else down, hi if pref > 0 else lo,
                         t, bp, fb, a_lo, a_hi, folds, best)
            walk_nearest(-pref, x0, z0, s, r, w, down if pref > 0 else up,
                         lo if pref > 0 else hi, t, bp, fb, a_lo, a_hi, folds, best)
            x = best[2]
            reach[k] = best[0] <= 1e-12        # met to rounding at an end of the range
        if count_roots:
            c_up, _ = walk_first_or_every(1.0, x0, z0, s, r, w, up, hi, zl, zh, nz, roots, True)
            c_dn, _ = walk_first_or_every(-1.0, x0, z0, s, r, w, down, lo, zl, zh, nz, roots, True)
            nroots[k] = max(int(c_up) + int(c_dn) + (1 if at_x0 else 0), 1 if reach[k] else 0)
        pieces[k] = p
        xs[k] = x
        z0 = 0.0
        for i in range(m):
            si = min(max(s[i], x - r[i]), x + r[i])
            s[i] = si
            z0 += w[i] * si
        ys[k] = operators._dz_map(z0, bp, fb, a_lo, a_hi)
        x0 = x
    return xs, ys, reach, nroots, pieces, s


def roots_of_before(t, r, w, bp, fb, a_lo, a_hi, runs0, runs1, runs_sign, s, x0, lo, hi):
    """``_roots_of`` before: every input in [lo, hi] with output t from state s, ascending."""
    m = r.shape[0]
    nzmax = runs0.shape[0] + 1
    zl, zh = np.empty(nzmax), np.empty(nzmax)
    nz = operators._z_roots(t, bp, fb, a_lo, a_hi, runs0, runs1, runs_sign, zl, zh)
    up, down = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
    operators._play_orders(s, r, operators._ordered(s, r), up, down)
    z0 = 0.0
    for i in range(m):
        z0 += w[i] * s[i]
    buf_up, buf_dn = np.empty((m + 1) * nzmax), np.empty((m + 1) * nzmax)
    c_up, _ = walk_first_or_every(1.0, x0, z0, s, r, w, up, hi, zl, zh, nz, buf_up, True)
    c_dn, _ = walk_first_or_every(-1.0, x0, z0, s, r, w, down, lo, zl, zh, nz, buf_dn, True)
    at_x0 = False
    for q in range(nz):
        if zl[q] <= z0 <= zh[q]:
            at_x0 = True
    mid = np.array([x0]) if at_x0 else np.zeros(0)
    return np.concatenate((buf_dn[:int(c_dn)][::-1], mid, buf_up[:int(c_up)]))


def side_vertices_before(direction, x0, s, r, w, bp, fb, a_lo, a_hi, folds, end, out_x, out_y):
    """``_side_vertices`` before: the orders and z of the state, then the branch's vertices."""
    m = r.shape[0]
    up, down = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
    operators._play_orders(s, r, operators._ordered(s, r), up, down)
    order = up if direction > 0 else down
    z = 0.0
    for i in range(m):
        z += w[i] * s[i]
    return vertices(direction, x0, z, s, r, w, order, end, bp, fb, a_lo, a_hi, folds, out_x, out_y)


# ------------------------------------------------------------------ random models and states
def random_model(rng, k):
    """Thresholds with ties now and then, weights of both signs (dips), dead zones either side."""
    m = int(rng.integers(1, 10))
    r = np.concatenate([[0.0], np.sort(rng.uniform(0, 0.9, m - 1))])
    if k % 3 == 0:
        r = np.round(r, 1)
    w = rng.normal(0.3, 0.5, m)
    d = np.sort(rng.uniform(-0.3, 0.9, int(rng.integers(0, 5))))
    if d.size and k % 4 == 0:
        d[np.argmin(np.abs(d))] = 0.0
        d = np.sort(d)
    # read-only, as the library hands them to the kernels (other flags would compile anew)
    return tuple(operators._frozen(a) for a in (r, w, d, rng.normal(0.0, 0.4, d.size)))


def random_state(rng, r, k):
    """A state the model reaches (turning points), or any state consistent with one input (its
    plays then need not start to move in index order)."""
    if k % 2:
        s, x = np.zeros(r.size), 0.0
        for x in rng.uniform(0, 1, int(rng.integers(0, 6))):
            s = np.clip(s, x - r, x + r)
        return s, float(x)
    x = float(rng.uniform(0, 1))
    return x + rng.uniform(-1, 1, r.size) * r, x


def same_bits(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


CASES = range(60)


@pytest.mark.parametrize("count_roots", [False, True])
def test_the_exact_inverse_walks_as_before(count_roots):
    rng = np.random.default_rng(270 + count_roots)
    unreachable = unordered = 0
    for k in CASES:
        r, w, d, v = random_model(rng, k)
        s, x0 = random_state(rng, r, k)
        bp, fb, a_lo, a_hi, folds, runs = inverses._tables(d.tobytes(), v.tobytes())
        targets = operators._frozen(rng.uniform(-0.5, 1.5, 12))
        args = (targets, r, w, bp, fb, a_lo, a_hi, *runs, folds, s, x0, 0.0, 1.0, count_roots)
        now, before = operators._exact_inverse(*args), exact_inverse_before(*args)
        assert all(same_bits(a, b) for a, b in zip(now, before)), k
        unreachable += int((~now[2]).sum())     # the nearest walk ran
        unordered += not operators._ordered(s, r)
    assert unreachable > 10 and unordered > 10


def test_the_roots_walk_as_before():
    rng = np.random.default_rng(271)
    for k in CASES:
        r, w, d, v = random_model(rng, k)
        s, x0 = random_state(rng, r, k)
        bp, fb, a_lo, a_hi, _, runs = inverses._tables(d.tobytes(), v.tobytes())
        for t in rng.uniform(-0.2, 1.2, 4):
            args = (float(t), r, w, bp, fb, a_lo, a_hi, *runs, s, x0, 0.0, 1.0)
            assert same_bits(operators._roots_of(*args), roots_of_before(*args)), k


@pytest.mark.parametrize("every_breakpoint", [False, True])
def test_the_branch_vertices_walk_as_before(every_breakpoint):
    rng = np.random.default_rng(272 + every_breakpoint)
    for k in CASES:
        r, w, d, v = random_model(rng, k)
        s, x0 = random_state(rng, r, k)
        bp, fb, a_lo, a_hi, folds, _ = inverses._tables(d.tobytes(), v.tobytes())
        if every_breakpoint:                    # as mpi_branch asks
            folds = np.arange(bp.size)
        size = 2 * (r.size + 2) * (bp.size + 1) + 4
        for direction, end in ((-1.0, 0.0), (1.0, 1.0)):
            out = [np.full(size, np.nan) for _ in range(4)]
            n = operators._side_vertices(direction, x0, s, r, w, bp, fb, a_lo, a_hi, folds, end,
                                         out[0], out[1])
            n_before = side_vertices_before(direction, x0, s, r, w, bp, fb, a_lo, a_hi, folds, end,
                                            out[2], out[3])
            assert n == n_before and same_bits(out[0], out[2]) and same_bits(out[1], out[3]), k
