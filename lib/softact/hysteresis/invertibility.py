"""Invertibility of an MPI model: the turning points a state keeps, its branches from any state,
their dips, the targets with several roots, what each state can reach, and how both inverses
behave on slow sweeps.

Why the states :func:`invertibility` checks cover the dips: along a monotone branch the output's
slope is ``F'(z) W``, ``F'`` the dead-zone map's slope at the PI output ``z`` and ``W`` the
weight of the plays that move. Reachable states keep the plays joining in threshold order, so
``W`` takes only the cumulative weights ``W_k = w_1 + ... + w_k``, each over a travel of at most
``2 (r_{k+1} - r_k)``, the full length only after a branch long enough to saturate play
``k + 1``. A dip comes from a negative ``W_k`` or a negative ``F'``, deepest where a full-length
negative-``W`` stretch meets a steep part of ``F``: first-order (unloading from a peak) and
second-order (reloading from a valley after a peak) turning points place it at any level of
``z``; random longer sequences check that more turning points find nothing deeper (seed 000's
deepest dip is second order, re-inflating after ``0 -> 0.96 -> 0``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from softact.hysteresis.inverses import (_interval, _previous_input, dz_table, mpi_inverse,
                                         mpi_inverse_exact)
from softact.hysteresis.operators import _mpi_args, _side_vertices, _state, dead_zone_slope

__all__ = ["mpi_branch", "reversal_memory", "branch_dips", "invertibility", "InvertibilityReport",
           "Dip", "RootBand", "Reach", "Sweep"]


def mpi_branch(r, w, d=None, v=None, state=None, x_prev=None, lo: float = 0.0,
               hi: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The output for every trial input in ``[lo, hi]`` from a fixed state, as exact vertices.

    Both sides of the state's branch, ascending in ``x`` (``x_prev`` among them), linear between
    consecutive vertices: where a play starts to move and where the PI output crosses a
    breakpoint of the dead-zone map. Returns normalised inputs and outputs.

    >>> x, y = mpi_branch([0.0, 0.3, 0.5], [1.0, -1.5, 1.5])
    >>> x.round(6).tolist(), y.round(6).tolist()
    ([0.0, 0.3, 0.5, 1.0], [0.0, 0.3, 0.2, 0.7])
    """
    r, w, d, v = _mpi_args(r, w, d, v)
    _interval(lo, hi)
    s = _state(state, r)
    x0 = _previous_input(s, r, x_prev, float(lo), float(hi))
    x, y, _, _ = _Model(r, w, d, v, float(lo), float(hi), every_breakpoint=True).branch(s, x0)
    return x, y


@dataclass(frozen=True)
class Dip:
    """A stretch of a monotone-input branch along which the model output runs backwards.

    ``history``: the turning points (normalised inputs) that lead to the branch's start;
    ``direction``: ``"inflation"`` (input increasing) or ``"deflation"``; the output leaves its
    running extreme at ``x_start`` and regains it at ``x_end`` (or the branch ends), falling
    back most, by ``depth``, at ``x_deepest``; targets in ``[y_low, y_high]`` have two roots.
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
        """The branch in words; ``fmt`` formats the turning points (default ``"{:.3g}"``),
        ``unit`` follows them.

        >>> Dip((0.96, 0.0), "inflation", 0.8, 0.89, 0.88, 0.02, 0.74, 0.76).branch()
        'inflating after 0 -> 0.96 -> 0'
        """
        if not self.history:
            return "initial loading" if self.direction == "inflation" else "deflating"
        verb = "inflating" if self.direction == "inflation" else "deflating"
        return f"{verb} after {_path(self.history, fmt)}{unit}"


def reversal_memory(path, start: float = 0.0) -> tuple[float, ...]:
    """The turning points a play-operator memory keeps after the inputs ``path`` visited from
    the demagnetised state at ``start``.

    Points going the same way merge (the last counts), and a point that passes the turning
    point two back wipes out the loop between them (the wiping-out property of play models).

    >>> reversal_memory([0.15, 0.05, 0.12, 0.08])
    (0.15, 0.05, 0.12, 0.08)
    >>> reversal_memory([0.15, 0.05, 0.18, 0.10])     # 0.18 passes 0.15: 0.15 and 0.05 wiped out
    (0.18, 0.1)
    >>> reversal_memory([0.10, 0.15, 0.15, 0.02])     # 0.10 -> 0.15 is one rising segment
    (0.15, 0.02)
    """
    pts = [float(start)]
    for u in (float(p) for p in path):
        if not np.isfinite(u):
            raise ValueError(f"path: non-finite input {u!r}")
        if u == pts[-1]:
            continue
        if len(pts) >= 2 and (u - pts[-1]) * (pts[-1] - pts[-2]) > 0:
            pts[-1] = u                               # continues the last segment
        else:
            pts.append(u)
        while len(pts) >= 4 and (pts[-1] - pts[-3]) * (pts[-3] - pts[-2]) >= 0:
            del pts[-3:-1]                            # the loop pts[-3] -> pts[-2] is closed
    return tuple(pts[1:])


def branch_dips(x, y, history, direction: str) -> list[Dip]:
    """Every dip along one side of a branch: each stretch of the vertices ``x, y`` (walk order,
    the state's input first; ``direction`` ``"inflation"`` or ``"deflation"``) along which the
    output runs back from its running extreme; ``history`` leads to the state.

    >>> x, y = mpi_branch([0.0, 0.3, 0.5], [1.0, -1.5, 1.5])      # y falls back on [0.3, 0.5]
    >>> [(d.x_start, round(d.x_end, 6), d.x_deepest, round(d.depth, 6))
    ...  for d in branch_dips(x, y, (), "inflation")]
    [(0.3, 0.6, 0.5, 0.1)]
    """
    run = np.maximum.accumulate(y) if direction == "inflation" else np.minimum.accumulate(y)
    lag = np.abs(run - y)
    inside = lag > 1e-12
    out, j = [], 1
    while j < y.size:
        if not inside[j]:
            j += 1
            continue
        top, k = j - 1, j
        while k < y.size and inside[k]:
            k += 1
        level, deep = run[top], top + 1 + int(np.argmax(lag[top + 1:k]))
        if k < y.size:                                # regains the level between k-1 and k
            frac = (level - y[k - 1]) / (y[k] - y[k - 1])
            x_end = float(x[k - 1] + frac * (x[k] - x[k - 1]))
        else:
            x_end = float(x[-1])
        xa, xb = sorted((float(x[top]), x_end))
        depth = float(lag[deep])
        out.append(Dip(history, direction, xa, xb, float(x[deep]), depth,
                           float(min(y[deep], level)), float(max(y[deep], level))))
        j = k
    return out


def _path(history, fmt=None) -> str:
    fmt = fmt or (lambda x: f"{x:.3g}")
    return " -> ".join(fmt(x) for x in (0.0, *history))


def _rank(value: float) -> float:
    """``value`` rounded to 1e-9 normalised, for ranking dips, bands and reachable ranges: equal
    values (the same analytic depth from several states) must tie whatever the last bits of
    the arithmetic, which differ between CPUs' code paths; the simpler history goes first."""
    return round(float(value), 9)


def _better(dip: Dip, than: Dip | None) -> bool:
    """Deeper, or as deep (to 1e-12) with fewer turning points."""
    if than is None or dip.depth > than.depth + 1e-12:
        return True
    return dip.depth >= than.depth - 1e-12 and len(dip.history) < len(than.history)


@dataclass(frozen=True)
class RootBand:
    """The widest band ``[y_low, y_high]`` of targets with several roots from the state after
    ``history``, and the most roots of any target from it."""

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
    """One inverse (``method``) driven along a slow monotone target sweep from the state after
    ``history``.

    ``reversals``: sign changes of the command increments; ``backward``: increments against the
    sweep, the largest ``max_backward`` (the bisection jitters within its tolerance, a jump
    between a dip's roots goes much further); ``max_jump``: largest ``|x_k - x_{k-1}|``, at
    target ``jump_target``; ``unmet``: bisection targets in its bracket that missed the
    tolerance; ``clamped``: exact, unreachable; bisection, outside its bracket.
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

    ``monotone``: no dip on any branch checked; ``deepest`` dip (depth ``max_depth``); ``dips``:
    the deepest :class:`Dip` of each state family (demagnetised, first and second order, random,
    refined); ``root_bands``: the widest :class:`RootBand` of each state, widest first;
    ``max_roots``, ``multi_root_states`` of ``n_states``; ``reach``: demagnetised, at the top,
    after a full cycle, highest floor, lowest ceiling; ``sweeps`` (target step ``sweep_step``,
    bisection tolerance ``tol``); ``pi_cumulative`` weights ``W_k`` and the dead-zone map's
    ``dz_slopes`` rows ``(z_from, z_to, slope)`` (a negative one runs the output backwards);
    ``scaling`` ``(x_min, x_max, y_min, y_max)`` for physical units in :meth:`summary`.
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
    """The arrays the report needs, and the static map y(x) from a state as vertices (linear
    between them with ``every_breakpoint``, else monotone)."""

    def __init__(self, r, w, d, v, lo, hi, every_breakpoint: bool = False):
        self.r, self.w, self.d, self.v, self.lo, self.hi = r, w, d, v, lo, hi
        self.bp, self.fb, self.a_lo, self.a_hi, self.folds = dz_table(d, v)
        if every_breakpoint:
            self.folds = np.arange(self.bp.size)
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

    def branch(self, s, x0):
        """Both sides joined ascending in x, ``(x, y, up side, down side)``."""
        (xu, yu), (xd, yd) = self.side(s, x0, 1), self.side(s, x0, -1)
        return (np.concatenate([xd[::-1], xu[1:]]), np.concatenate([yd[::-1], yu[1:]]),
                (xu, yu), (xd, yd))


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
    x, y, (xu, yu), (xd, yd) = model.branch(*model.state(history))
    dips = [dip for dip in (_dip_on(xu, yu, history, "inflation"),
                            _dip_on(xd, yd, history, "deflation")) if dip is not None]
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


def _sweep(model: _Model, name, history, direction, step, tol, max_iter):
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
                              max_iter=max_iter, lo=model.lo, hi=model.hi)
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


def _families(n_grid: int, n_random: int, seed: int, lo: float, hi: float) -> dict:
    """The turning-point histories :func:`invertibility` checks, by family."""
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
    return families


def _dz_slopes(d: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rows ``(z_from, z_to, slope)`` of the dead-zone map."""
    edges = np.concatenate([[-np.inf], d, [np.inf]])
    mids = np.concatenate([d[:1] - 1.0, 0.5 * (d[:-1] + d[1:]), d[-1:] + 1.0]) if d.size else [0.0]
    slope = 1.0 + (dead_zone_slope(mids, d) @ v if d.size else 0.0)
    return np.column_stack([edges[:-1], edges[1:], slope])


def invertibility(r, w, d=None, v=None, *, tol: float, max_iter: int, n_grid: int = 50,
                  n_random: int = 1000, seed: int = 0, sweep_step: float = 5e-4,
                  lo: float = 0.0, hi: float = 1.0, scaling: tuple | None = None
                  ) -> InvertibilityReport:
    """Where a PI/MPI model's output runs backwards, what that does to its inverses, and what
    it can reach.

    From a fixed state the output is continuous in the input, so dips never make an inverse
    fail; they make it non-unique, and an inverse that does not follow the branch (the
    bisection) jumps between the roots. States checked: the demagnetised one, first-order
    ``0 -> p`` and second-order ``0 -> p -> q`` (``q < p``) on a grid of ``n_grid + 1`` points
    of ``[lo, hi]``, ``n_random`` random alternating sequences of 3-6 turning points (seeded by
    ``seed``), and the deepest three refined by a coordinate search (module notes). From each,
    both sides of ``y(x)`` are walked exactly.

    ``r, w, d, v`` are normalised as in :func:`mpi`; ``tol`` and ``max_iter`` the bisection's
    (seed 000: 0.0022 normalised, 64) in the sweeps of target step ``sweep_step``; ``scaling``
    ``(x_min, x_max, y_min, y_max)`` goes into the report for physical units.

    >>> invertibility([0.0, 0.5], [1.0, 0.5], tol=0.0022, max_iter=64, n_grid=4,
    ...               n_random=0).monotone
    True
    >>> rep = invertibility([0.0, 0.3, 0.5], [1.0, -1.5, 1.5], tol=0.0022, max_iter=64, n_grid=10,
    ...                     n_random=20)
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
    best: dict[str, Dip] = {}
    bands, reach, n_multi, max_roots, n_states = [], [], 0, 0, 0
    for family, histories in _families(n_grid, n_random, seed, lo, hi).items():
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
    sweeps = _sweep(model, "rising from the demagnetised state", (), 1, sweep_step, tol, max_iter)
    sweeps += _sweep(model, "falling from the top", top_state, -1, sweep_step, tol, max_iter)
    if deepest is not None and deepest.history:
        sweeps += _sweep(model, "through the deepest dip", deepest.history,
                         1 if deepest.direction == "inflation" else -1, sweep_step, tol,
                         max_iter)
    return InvertibilityReport(
        monotone=deepest is None, max_depth=0.0 if deepest is None else deepest.depth,
        deepest=deepest, dips=dips, root_bands=bands[:10], max_roots=max_roots,
        multi_root_states=n_multi, n_states=n_states, reach=reach_out, sweeps=sweeps,
        tol=float(tol), sweep_step=float(sweep_step), pi_cumulative=np.cumsum(w),
        dz_slopes=_dz_slopes(d, v), scaling=scaling)
