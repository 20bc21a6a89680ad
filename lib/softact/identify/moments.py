"""Exact MPI least squares on long logs from per-piece moments of the play bank.

Each play operator is the identity, *follows* the input's extremum ``u`` or is *stuck*; in a
*piece* (rows where every operator keeps its state) the play bank is ``P_k = a + e x_k + c u_k``
and the MPI output is linear in ``z = P w`` within each *bucket* of the dead-zone thresholds, so
cost, ``J^T f`` and ``J^T J`` are sums of weighted moments of ``(1, x, u, t)``. Pieces are cut
into *parts* monotone in ``z`` up to a known spread (an *ascent* in time order, a *flat* part
sorted by the input), where a bucket's rows are found by bisection. Nothing is approximated.

Examples
--------
>>> import numpy as np
>>> from softact import hysteresis as ops
>>> t = np.linspace(0, 4 * np.pi, 4000)
>>> x = 0.5 + 0.45 * np.sin(t) * np.cos(t / 8)
>>> P, _ = ops.play_bank(x, [0.0, 0.1, 0.3])
>>> groups = play_groups(P, x, np.zeros(x.size), np.ones(x.size), np.array([0.0, 0.1, 0.3]))
>>> groups.n_rows, groups.n_pieces
(4000, 6)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["PlayGroups", "play_groups", "MomentProblem", "moment_sums", "MIN_ROWS_FOR_MOMENTS"]

#: below this many rows the row-by-row fit is as fast (and ``method="auto"`` uses it)
MIN_ROWS_FOR_MOMENTS = 2000
#: a run of at least this many rows with the same extremum is summed in input order
MIN_FLAT = 8
_ASCENT, _FLAT = 0, 1


@njit(cache=True)
def _pieces(P, x, r):
    """Per row: extremum ``u``, direction ``sigma``, whether a new piece starts there and
    whether any operator follows ``u``."""
    m, n_p = P.shape
    u = np.empty(m)
    sig = np.empty(m, dtype=np.int8)
    new = np.zeros(m, dtype=np.bool_)
    follows = np.zeros(m, dtype=np.bool_)
    follow_prev = np.zeros(n_p, dtype=np.bool_)
    s_cur = np.int8(1)
    u_cur = x[0] if m else 0.0
    for k in range(m):
        xk = x[k]
        for i in range(n_p):  # the smallest positive threshold at a bound sets the direction
            ri = r[i]
            if ri <= 0.0:
                continue
            if P[k, i] == xk - ri:
                s_cur, u_cur = np.int8(1), xk
                break
            if P[k, i] == xk + ri:
                s_cur, u_cur = np.int8(-1), xk
                break
        u[k] = u_cur
        sig[k] = s_cur
        start = k == 0 or sig[k - 1] != s_cur
        for i in range(n_p):
            ri = r[i]
            if ri <= 0.0:
                continue
            target = u_cur - ri if s_cur > 0 else u_cur + ri
            f = P[k, i] == target
            if k > 0 and (f != follow_prev[i] or (not f and P[k, i] != P[k - 1, i])):
                start = True
            follow_prev[i] = f
            follows[k] = follows[k] or f
        new[k] = start
    return u, sig, new, follows


@njit(cache=True)
def _subdivide(u, x, new, follows, min_flat):
    """Cut pieces into ascents (time order) and flats (rows sorted by the input).

    Returns the stored row order, each part's first stored row and kind, each piece's first
    part."""
    m = u.shape[0]
    order = np.arange(m)
    starts = []
    kinds = []
    firsts = []
    k = 0
    while k < m:
        e = k + 1
        while e < m and not new[e]:
            e += 1
        firsts.append(len(starts))
        j = k
        open_ascent = False
        while j < e:
            run = j + 1 if follows[k] else e  # z depends on the input alone: one flat part
            while run < e and u[run] == u[j]:
                run += 1
            if run - j >= min_flat or not follows[k]:
                flat = order[j:run][np.argsort(x[j:run], kind="mergesort")]
                for q in range(run - j):     # not order[j:run] = ...: see _describe
                    order[j + q] = flat[q]
                starts.append(j)
                kinds.append(_FLAT)
                open_ascent = False
            elif not open_ascent:
                starts.append(j)
                kinds.append(_ASCENT)
                open_ascent = True
            j = run
        k = e
    starts.append(m)
    firsts.append(len(starts) - 1)
    return (order, np.array(starts, dtype=np.int64), np.array(kinds, dtype=np.int8),
            np.array(firsts, dtype=np.int64))


@njit(cache=True)
def _describe(P, x, u, sig, t, w2, r, starts, kinds, firsts, order):
    """Per piece its affine map and mean; per part its moments, ranges, running moments and
    the range of what its driver leaves out of ``z``; per stored row the centred values."""
    n_pc = firsts.shape[0] - 1
    n_g = starts.shape[0] - 1
    n_p = P.shape[1]
    m = x.shape[0]
    Q = np.zeros((n_pc, n_p, 3))
    mean = np.zeros((n_pc, 3))
    Mp = np.zeros((n_pc, 4, 4))
    M = np.zeros((n_g, 4, 4))
    box = np.zeros((n_g, 4))
    xc, uc, tt, ww = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    pfx = np.zeros((m + n_g, 10))
    emin, emax = np.zeros(n_g), np.zeros(n_g)
    mono = np.zeros(n_g, dtype=np.bool_)
    phi = np.empty(4)
    for pc in range(n_pc):
        s, e = starts[firsts[pc]], starts[firsts[pc + 1]]
        wsum = mx = mu = mt = 0.0
        for k in range(s, e):
            o = order[k]
            wsum += w2[o]
            mx += w2[o] * x[o]
            mu += w2[o] * u[o]
            mt += w2[o] * t[o]
        o0 = order[s]
        if wsum > 0.0:
            mx, mu, mt = mx / wsum, mu / wsum, mt / wsum
        else:
            mx, mu, mt = x[o0], u[o0], t[o0]
        mean[pc, 0], mean[pc, 1], mean[pc, 2] = mx, mu, mt
        sg = sig[o0]
        for i in range(n_p):
            ri = r[i]
            if ri <= 0.0:
                Q[pc, i, 0], Q[pc, i, 1] = mx, 1.0
            elif P[o0, i] == (u[o0] - ri if sg > 0 else u[o0] + ri):
                Q[pc, i, 0], Q[pc, i, 2] = (-ri if sg > 0 else ri) + mu, 1.0
            else:
                Q[pc, i, 0] = P[o0, i]
        for g in range(firsts[pc], firsts[pc + 1]):
            flat = kinds[g] == _FLAT
            xlo = ulo = elo = np.inf
            xhi = uhi = ehi = -np.inf
            up = down = True
            row = starts[g] + g
            for k in range(starts[g], starts[g + 1]):
                o = order[k]
                xc[k], uc[k], tt[k], ww[k] = x[o] - mx, u[o] - mu, t[o], w2[o]
                xlo, xhi = min(xlo, xc[k]), max(xhi, xc[k])
                ulo, uhi = min(ulo, uc[k]), max(uhi, uc[k])
                ek = uc[k] if flat else xc[k] - uc[k]
                elo, ehi = min(elo, ek), max(ehi, ek)
                if k > starts[g]:
                    drv = xc[k] - xc[k - 1] if flat else uc[k] - uc[k - 1]
                    up = up and drv >= 0.0
                    down = down and drv <= 0.0
                phi[0], phi[1], phi[2], phi[3] = 1.0, xc[k], uc[k], t[o] - mt
                n = 0
                for a in range(4):
                    for b in range(a, 4):
                        value = w2[o] * phi[a] * phi[b]
                        M[g, a, b] += value
                        pfx[row + 1, n] = pfx[row, n] + value
                        n += 1
                row += 1
            for a in range(4):
                for b in range(a):
                    M[g, a, b] = M[g, b, a]
            # element by element: numba compiles an array-to-slice assignment with its
            # shape-mismatch message, seconds of compile time for the same sums
            for a in range(4):
                for b in range(4):
                    Mp[pc, a, b] += M[g, a, b]
            box[g, 0], box[g, 1], box[g, 2], box[g, 3] = xlo, xhi, ulo, uhi
            emin[g], emax[g], mono[g] = elo, ehi, up or down
    return Q, mean, Mp, M, box, xc, uc, tt, ww, pfx, emin, emax, mono


@dataclass(frozen=True)
class PlayGroups:
    """The rows of a fit cut into pieces of constant operator states, and those into parts.

    ``order`` is the fit row of each stored row; ``start``, ``kind`` (0 ascent, 1 flat) the
    first stored row and kind of each part, ``first`` the first part of each piece (both ending
    with the count). Per piece ``P_k = Q @ (1, x_k - xbar, u_k - ubar)``, ``mean = (xbar, ubar,
    tbar)``; ``Mp`` (per piece), ``M`` (per part) hold ``sum_k omega_k^2 phi_k phi_k^T``,
    ``phi = (1, x', u', t - tbar)``. Per part, ``box`` holds the ranges of ``x'``, ``u'``,
    ``emin``, ``emax`` that of what its driver leaves out of ``z``, ``mono`` whether the driver
    is monotone, ``pfx`` the running moments (from row ``start[g] + g``, zeros first). Per
    stored row: the centred ``xc``, ``uc``, the target ``t`` and the squared weight ``w2``.
    """

    r: np.ndarray
    order: np.ndarray
    start: np.ndarray
    kind: np.ndarray
    first: np.ndarray
    Q: np.ndarray
    mean: np.ndarray
    Mp: np.ndarray
    M: np.ndarray
    box: np.ndarray
    xc: np.ndarray
    uc: np.ndarray
    t: np.ndarray
    w2: np.ndarray
    pfx: np.ndarray
    emin: np.ndarray
    emax: np.ndarray
    mono: np.ndarray

    @property
    def n_rows(self) -> int:
        return int(self.t.size)

    @property
    def n_pieces(self) -> int:
        return int(self.first.size - 1)

    @property
    def n_parts(self) -> int:
        return int(self.start.size - 1)

    @property
    def ratio(self) -> float:
        """Rows per piece."""
        return self.n_rows / max(self.n_pieces, 1)

    def _cached(self, name, make):
        value = self.__dict__.get(name)
        if value is None:
            value = make()
            object.__setattr__(self, name, value)
        return value

    @property
    def Qt(self) -> np.ndarray:
        """The piece maps stacked, shape (3 n_pieces, n_p): ``zeta = (Qt @ w).reshape(-1, 3)``."""
        return self._cached("_Qt", lambda: np.ascontiguousarray(
            self.Q.transpose(0, 2, 1).reshape(3 * self.n_pieces, self.r.size)))

    @property
    def normal(self) -> tuple[np.ndarray, np.ndarray]:
        """``(P^T W P, P^T W t)`` of the rows (``W`` the squared weights): the linear least
        squares of the play weights alone."""
        def make():
            B = np.matmul(self.Q, self.Mp[:, :3, :3])            # (pieces, n_p, 3)
            A = B.transpose(1, 0, 2).reshape(self.r.size, -1) @ self.Qt
            rhs = self.Qt.T @ (self.Mp[:, :3, 3] + self.mean[:, 2:3] * self.Mp[:, :3, 0]).ravel()
            return 0.5 * (A + A.T), rhs
        return self._cached("_normal", make)


def play_groups(P, x, t, weight, r, *, min_flat: int = MIN_FLAT) -> PlayGroups:
    """Cut fit rows (play bank ``P`` of thresholds ``r``, input ``x``, target ``t``, residual
    ``weight``) into pieces and parts (:class:`PlayGroups`)."""
    P = np.ascontiguousarray(P, dtype=np.float64)
    # writable copies whatever the caller's flags: one compiled kernel signature for all
    x, t, weight, r = (np.array(a, dtype=np.float64, order="C") for a in (x, t, weight, r))
    if P.shape != (x.size, r.size) or t.shape != x.shape or weight.shape != x.shape:
        raise ValueError(f"play_groups: play bank {P.shape} does not match {x.size} rows and "
                         f"{r.size} thresholds")
    if x.size == 0:
        raise ValueError("play_groups: no rows")
    u, sig, new, follows = _pieces(P, x, r)
    order, starts, kinds, firsts = _subdivide(u, x, new, follows, int(min_flat))
    parts = _describe(P, x, u, sig, t, weight * weight, r, starts, kinds, firsts, order)
    return PlayGroups(r.copy(), order, starts, kinds, firsts, *parts)


@njit(cache=True)
def _bucket(z, d):
    """``#{d_j < z} + #{d_j <= z}`` (thresholds sorted, distinct): the dead-zone pattern of z."""
    lo, hi = 0, d.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if d[mid] < z:
            lo = mid + 1
        else:
            hi = mid
    if lo < d.shape[0] and d[lo] == z:
        return 2 * lo + 1
    return 2 * lo


@njit(cache=True)
def _block(Mb, zeta, tbar, b, gam, bet, need_jac, W, H, Ab, Bb, agg, span):
    """Add a block of rows lying in bucket ``b`` (weighted moments ``Mb`` of (1, x', u', t'));
    returns the block's cost. ``span`` holds the lowest and highest bucket touched."""
    span[0], span[1] = min(span[0], b), max(span[1], b)
    gm, bt = gam[b], bet[b]
    e0, e1, e2 = gm * zeta[0] - bt - tbar, gm * zeta[1], gm * zeta[2]
    me0 = Mb[0, 0] * e0 + Mb[0, 1] * e1 + Mb[0, 2] * e2 - Mb[0, 3]
    me1 = Mb[1, 0] * e0 + Mb[1, 1] * e1 + Mb[1, 2] * e2 - Mb[1, 3]
    me2 = Mb[2, 0] * e0 + Mb[2, 1] * e1 + Mb[2, 2] * e2 - Mb[2, 3]
    me3 = Mb[3, 0] * e0 + Mb[3, 1] * e1 + Mb[3, 2] * e2 - Mb[3, 3]
    cost = e0 * me0 + e1 * me1 + e2 * me2 - me3
    if need_jac:
        g2 = gm * gm
        for a in range(3):
            for c in range(3):
                W[a, c] += g2 * Mb[a, c]
        H[0] += gm * me0
        H[1] += gm * me1
        H[2] += gm * me2
        z0 = Mb[0, 0] * zeta[0] + Mb[0, 1] * zeta[1] + Mb[0, 2] * zeta[2]
        z1 = Mb[1, 0] * zeta[0] + Mb[1, 1] * zeta[1] + Mb[1, 2] * zeta[2]
        z2 = Mb[2, 0] * zeta[0] + Mb[2, 1] * zeta[1] + Mb[2, 2] * zeta[2]
        Ab[b, 0] += z0
        Ab[b, 1] += z1
        Ab[b, 2] += z2
        Bb[b, 0] += Mb[0, 0]
        Bb[b, 1] += Mb[1, 0]
        Bb[b, 2] += Mb[2, 0]
        agg[b, 0] += Mb[0, 0]
        agg[b, 1] += z0
        agg[b, 2] += zeta[0] * z0 + zeta[1] * z1 + zeta[2] * z2
        agg[b, 3] += zeta[0] * me0 + zeta[1] * me1 + zeta[2] * me2
        agg[b, 4] += me0
    return cost


@njit(cache=True)
def _rows(F, lo, hi, zeta, xc, uc, t, w2, d, gam, bet, need_jac, W, H, Ab, Bb, agg, span):
    """Add the stored rows ``[lo, hi)`` one by one to the cost ``F``; returns ``F``."""
    for k in range(lo, hi):
        wk = w2[k]
        if wk == 0.0:
            continue
        z = zeta[0] + zeta[1] * xc[k] + zeta[2] * uc[k]
        b = _bucket(z, d)
        span[0], span[1] = min(span[0], b), max(span[1], b)
        gm = gam[b]
        f = gm * z - bet[b] - t[k]
        phi1, phi2 = xc[k], uc[k]
        if need_jac:
            g2 = wk * gm * gm
            W[0, 0] += g2
            W[0, 1] += g2 * phi1
            W[0, 2] += g2 * phi2
            W[1, 1] += g2 * phi1 * phi1
            W[1, 2] += g2 * phi1 * phi2
            W[2, 2] += g2 * phi2 * phi2
            W[1, 0], W[2, 0], W[2, 1] = W[0, 1], W[0, 2], W[1, 2]
            gf = wk * gm * f
            H[0] += gf
            H[1] += gf * phi1
            H[2] += gf * phi2
            wz = wk * z
            Ab[b, 0] += wz
            Ab[b, 1] += wz * phi1
            Ab[b, 2] += wz * phi2
            Bb[b, 0] += wk
            Bb[b, 1] += wk * phi1
            Bb[b, 2] += wk * phi2
            agg[b, 0] += wk
            agg[b, 1] += wz
            agg[b, 2] += wz * z
            agg[b, 3] += wz * f
            agg[b, 4] += wk * f
        F += wk * f * f
    return F


@njit(cache=True)
def _reach(lo, hi, a0, slope, drv, dj, off, rising, strict):
    """By bisection, the first row of ``[lo, hi)`` where ``a0 + slope drv + off`` reaches
    ``dj`` (passes it if ``strict``) in the direction of travel (``hi`` if none does)."""
    while lo < hi:
        mid = (lo + hi) // 2
        a = a0 + slope * drv[mid] + off
        if (a > dj if strict else a >= dj) if rising else (a < dj if strict else a <= dj):
            hi = mid
        else:
            lo = mid + 1
    return lo


@njit(cache=True)
def _unpack(P, lo, hi, out):
    """Moments of rows ``[lo, hi)`` of a part from its running sums (10 unique entries)."""
    k = 0
    for a in range(4):
        for c in range(a, 4):
            value = P[hi, k] - P[lo, k]
            out[a, c] = value
            out[c, a] = value
            k += 1


@njit(cache=True)
def _chol3(W, L):
    """``L L^T = W`` for a positive semi-definite 3 x 3 ``W`` (a column of ``L`` is zero where
    the pivot vanishes)."""
    tol = 1e-13 * (abs(W[0, 0]) + abs(W[1, 1]) + abs(W[2, 2]))
    for j in range(3):
        for i in range(3):
            L[i, j] = 0.0
    for j in range(3):
        piv = W[j, j]
        for c in range(j):
            piv -= L[j, c] * L[j, c]
        if piv <= tol:
            continue
        ljj = np.sqrt(piv)
        L[j, j] = ljj
        for i in range(j + 1, 3):
            acc = W[i, j]
            for c in range(j):
                acc -= L[i, c] * L[j, c]
            L[i, j] = acc / ljj


@njit(cache=True)
def _sums(start, kind, first, Q, mean, M, box, xc, uc, t, w2, pfx, emin, emax, mono, d, zetas,
          gam, bet, need_jac):
    """Cost and (optionally) the sums that make the gradient and the Gauss-Newton matrix.

    ``zetas`` (pieces x 3) holds ``Q^T w`` of every piece. Returns ``F``; ``R`` (3 rows per
    piece, ``R^T R`` the play block of ``J^T J``); ``Hs`` (per piece, ``sum omega^2 gamma f phi``:
    the play part of ``J^T f`` is ``Qt^T Hs``); ``QA``, ``QB`` (per bucket, the sums of
    ``P_k z_k`` and ``P_k``, weighted); ``agg`` (per bucket: weight, sum z, sum z^2, sum z f,
    sum f).
    """
    n_pc, n_p = Q.shape[0], Q.shape[1]
    n_d = d.shape[0]
    n_b = 2 * n_d + 1
    F = 0.0
    R = np.zeros((3 * n_pc, n_p)) if need_jac else np.zeros((0, n_p))
    Hs = np.zeros((n_pc, 3))
    QA = np.zeros((n_b, n_p))
    QB = np.zeros((n_b, n_p))
    agg = np.zeros((n_b, 5))
    W = np.empty((3, 3))
    L = np.empty((3, 3))
    Mb = np.empty((4, 4))
    Ab = np.zeros((n_b, 3))
    Bb = np.zeros((n_b, 3))
    span = np.empty(2, dtype=np.int64)
    eps = 1e-9
    for pc in range(n_pc):
        zeta = zetas[pc]
        H = Hs[pc]
        z0 = zeta[0]
        tbar = mean[pc, 2]
        W[:, :] = 0.0
        span[0], span[1] = n_b, -1
        for g in range(first[pc], first[pc + 1]):
            s, e = start[g], start[g + 1]
            x_lo, x_hi = zeta[1] * box[g, 0], zeta[1] * box[g, 1]
            u_lo, u_hi = zeta[2] * box[g, 2], zeta[2] * box[g, 3]
            b_lo = _bucket(z0 + min(x_lo, x_hi) + min(u_lo, u_hi), d)
            b_hi = _bucket(z0 + max(x_lo, x_hi) + max(u_lo, u_hi), d)
            if b_lo == b_hi and b_lo % 2 == 0:  # the whole part in one bucket
                F += _block(M[g], zeta, tbar, b_lo, gam, bet, need_jac, W, H, Ab, Bb, agg, span)
                continue
            flat = kind[g] == _FLAT
            drv = xc if flat else uc
            slope = zeta[1] if flat else zeta[1] + zeta[2]
            coef = zeta[2] if flat else zeta[1]
            lo_e = min(coef * emin[g], coef * emax[g]) - eps
            hi_e = max(coef * emin[g], coef * emax[g]) + eps
            k = s
            if mono[g] and slope != 0.0 and drv[e - 1] != drv[s]:
                # z = A + (spread within [lo_e, hi_e]) with A = z0 + slope drv monotone along the
                # rows: between the bands where the spread can reach a threshold, a block of
                # rows lies in a known bucket
                rising = (slope > 0) == (drv[e - 1] > drv[s])
                a_end = z0 + slope * drv[e - 1]
                base = s + g
                if rising:
                    j = _bucket(z0 + slope * drv[s] + lo_e, d) // 2  # first d_j >= A_s + lo_e
                    if j < n_d and d[j] < z0 + slope * drv[s] + lo_e:
                        j += 1
                else:
                    j = _bucket(z0 + slope * drv[s] + hi_e, d)
                    j = (j - 1) // 2 if j % 2 else j // 2 - 1        # last d_j <= A_s + hi_e
                while k < e:
                    bk = 2 * j if rising else 2 * (j + 1)
                    inside = (j < n_d and d[j] <= a_end + hi_e) if rising else (
                        j >= 0 and d[j] >= a_end + lo_e)
                    # the rows before the band of d_j (all the rest past the last threshold)
                    end = _reach(k, e, z0, slope, drv, d[j], hi_e if rising else lo_e, rising,
                                 False) if inside else e
                    if end > k:
                        _unpack(pfx, base + k - s, base + end - s, Mb)
                        F += _block(Mb, zeta, tbar, bk, gam, bet, need_jac, W, H, Ab, Bb, agg,
                                    span)
                        k = end
                    if not inside:
                        break
                    end = _reach(k, e, z0, slope, drv, d[j], lo_e if rising else hi_e, rising,
                                 True)  # the band, row by row
                    F = _rows(F, k, end, zeta, xc, uc, t, w2, d, gam, bet, need_jac, W, H, Ab,
                              Bb, agg, span)
                    k = end
                    j = j + 1 if rising else j - 1
            F = _rows(F, k, e, zeta, xc, uc, t, w2, d, gam, bet, need_jac, W, H, Ab, Bb, agg,
                      span)  # no monotone driver: row by row
        if not need_jac:
            continue
        bmin, bmax = span[0], span[1]
        _chol3(W, L)
        for i in range(n_p):
            q0, q1, q2 = Q[pc, i, 0], Q[pc, i, 1], Q[pc, i, 2]
            for a in range(3):
                R[3 * pc + a, i] = q0 * L[0, a] + q1 * L[1, a] + q2 * L[2, a]
            for bb in range(bmin, bmax + 1):
                QA[bb, i] += q0 * Ab[bb, 0] + q1 * Ab[bb, 1] + q2 * Ab[bb, 2]
                QB[bb, i] += q0 * Bb[bb, 0] + q1 * Bb[bb, 1] + q2 * Bb[bb, 2]
        for bb in range(bmin, bmax + 1):
            for a in range(3):
                Ab[bb, a] = 0.0
                Bb[bb, a] = 0.0
    return F, R, Hs, QA, QB, agg


def _activity(d: np.ndarray) -> np.ndarray:
    """``act[b, j]``: whether dead-zone ``j`` is active in bucket ``b`` (as floats)."""
    n_d = d.size
    b = np.arange(2 * n_d + 1)[:, None]
    j = np.arange(n_d)[None, :]
    return np.where(d > 0, j < b // 2, np.where(d < 0, j >= b - b // 2, True)).astype(float)


def moment_sums(groups: PlayGroups, d: np.ndarray, w: np.ndarray, v: np.ndarray, *,
                need_jac: bool = True, act: np.ndarray | None = None):
    """Cost ``F`` (``need_jac=False``) or ``(F, J^T f, J^T J)`` over ``theta = (w, v)`` of the
    weighted data residuals ``omega_k (y_k - t_k)``, unregularised, from the pieces."""
    act = _activity(d) if act is None else act
    sums = _kernel_sums(groups, d, w, v, need_jac, act)
    return sums[0] if not need_jac else _assemble(groups, d, v, sums, act)


def _kernel_sums(groups: PlayGroups, d, w, v, need_jac: bool, act):
    gam, bet = 1.0 + act @ v, act @ (v * d)
    zetas = (groups.Qt @ w).reshape(-1, 3)
    return _sums(groups.start, groups.kind, groups.first, groups.Q, groups.mean, groups.M,
                 groups.box, groups.xc, groups.uc, groups.t, groups.w2, groups.pfx, groups.emin,
                 groups.emax, groups.mono, np.array(d, dtype=np.float64), zetas, gam, bet,
                 need_jac)


def _assemble(groups: PlayGroups, d, v, sums, act):
    """``(F, g, G)`` from the kernel's sums."""
    gam = 1.0 + act @ v
    F, R, Hs, QA, QB, agg = sums
    hw = groups.Qt.T @ Hs.ravel()
    G_ww = R.T @ R
    ga = gam[:, None] * act
    G_wv = QA.T @ ga - (QB.T @ ga) * d[None, :]
    N, Z1, Z2, ZF, F1 = agg.T
    g_v = act.T @ ZF - d * (act.T @ F1)
    # sum_b act_j act_l (Z2 - (d_j + d_l) Z1 + d_j d_l N)
    A2, A1, A0 = act.T @ (Z2[:, None] * act), act.T @ (Z1[:, None] * act), act.T @ (N[:, None] * act)
    G_vv = A2 - (d[:, None] + d[None, :]) * A1 + np.outer(d, d) * A0
    G = np.block([[G_ww, G_wv], [G_wv.T, G_vv]])
    return F, np.concatenate([hw, g_v]), G


class MomentProblem:
    """Eq. 5 through the pieces: ``n + 1`` compact residuals and their Jacobian.

    ``least_squares`` sees ``f = (sqrt(F), 0, ..., 0)`` and ``J = [g^T / sqrt(F); K]`` with
    ``K^T K = J^T J - g g^T / F``: the same trust-region iteration whatever the rows.
    """

    def __init__(self, groups: PlayGroups, d: np.ndarray, lam_play: float, lam_dz: float,
                 offset: float = 0.0):
        if d.size > 1 and np.any(np.diff(d) <= 0):
            raise ValueError("MomentProblem: dead-zone thresholds must be distinct")
        self.groups, self.d = groups, d
        self.act = _activity(d)
        self.n_p, self.n_d = groups.Q.shape[1], d.size
        self.offset = max(float(offset), 0.0)
        self.reg2 = np.concatenate([np.full(self.n_p, float(lam_play)),
                                    np.full(self.n_d, float(lam_dz))])
        self._last = None

    def data_cost(self, theta) -> float:
        """``sum_k omega_k^2 (y_k - t_k)^2`` plus the offset."""
        return moment_sums(self.groups, self.d, theta[: self.n_p], theta[self.n_p:],
                           need_jac=False, act=self.act) + self.offset

    def _sums(self, theta):
        """The kernel's sums at ``theta`` (kept for the Jacobian: the solver asks for it at
        the points whose cost it has just evaluated)."""
        if self._last is None or not np.array_equal(self._last[0], theta):
            w, v = theta[: self.n_p], theta[self.n_p:]
            self._last = (np.array(theta, dtype=float),
                          _kernel_sums(self.groups, self.d, w, v, True, self.act))
        return self._last[1]

    def fun(self, theta):
        out = np.zeros(1 + self.n_p + self.n_d)
        F = self._sums(theta)[0] + self.offset
        out[0] = np.sqrt(max(F + float(self.reg2 @ (theta * theta)), 0.0))
        return out

    def jac(self, theta):
        F, g, G = _assemble(self.groups, self.d, theta[self.n_p:], self._sums(theta), self.act)
        F = max(F + self.offset + float(self.reg2 @ (theta * theta)), 0.0)
        g = g + self.reg2 * theta
        G = G + np.diag(self.reg2)
        n = self.n_p + self.n_d
        J = np.zeros((1 + n, n))
        if F > 0:
            J[0] = g / np.sqrt(F)
            G = G - np.outer(g, g) / F
        G = 0.5 * (G + G.T)
        try:
            J[1:] = np.linalg.cholesky(G).T
        except np.linalg.LinAlgError:  # singular (no regularisation): a square root
            lam, V = np.linalg.eigh(G)
            J[1:] = np.sqrt(np.clip(lam, 0.0, None))[:, None] * V.T
        return J

    def convex_start(self, lam_play: float, lam_dz: float) -> tuple[np.ndarray, np.ndarray]:
        """The convex start of :func:`softact.identify.fit_mpi` from the normal equations."""
        gr = self.groups
        A, rhs = gr.normal
        w0 = _solve_reg(A, rhs, lam_play)
        if not self.n_d:
            return w0, np.zeros(0)
        _, g, G = moment_sums(gr, self.d, w0, np.zeros(self.n_d), act=self.act)
        n_p = self.n_p
        return w0, _solve_reg(G[n_p:, n_p:], -g[n_p:], lam_dz)


def _solve_reg(A: np.ndarray, b: np.ndarray, lam: float) -> np.ndarray:
    """Solve ``(A + lam I) x = b`` (by least squares, minimum-norm, when singular)."""
    A = 0.5 * (A + A.T) + lam * np.eye(A.shape[0])
    try:
        return np.linalg.solve(A, b) if lam > 0 else np.linalg.lstsq(A, b, rcond=None)[0]
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(A, b, rcond=None)[0]
