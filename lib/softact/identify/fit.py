"""Single fits: the polynomial P(H) (seed 000 Eq. 1), PI by linear least squares, MPI (Eq. 5).

The MPI fit minimises Eq. 5 with scipy's trust-region ``least_squares`` (as MATLAB's
``lsqnonlin``) and the analytic Jacobian ``dy/dw = (1 + sum_j v_j S'_{d_j}(z)) P``,
``dy/dv = S(z)``, the play bank ``P`` computed once per fit. Compressed rows and moments
(:mod:`softact.identify.moments`) give the solver exactly the uncompressed cost.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace

import numpy as np
from scipy.optimize import least_squares, nnls

from softact import __version__
from softact.hysteresis import operators as ops
from softact.hysteresis.models import MPIModel, PIModel, PolyModel
from softact.identify._blas import single_thread_blas
from softact.identify.fitdata import FitData
from softact.identify.moments import MIN_ROWS_FOR_MOMENTS, MomentProblem, PlayGroups, play_groups
from softact.identify.scoring import Score, score
from softact.identify.units import column_unit

__all__ = [
    "parse_scheme", "thresholds", "FitResult", "MPIConfig", "MAX_NFEV", "RANDOM_FACTOR",
    "MIN_CONVEX_NFEV", "METHODS", "STARTS", "fit_poly", "fit_pi", "fit_mpi", "fit_mpi_starts",
    "restart_mpi", "random_start_cap", "fit_mpi_reference",
    "FitData",  # re-exported from softact.identify.fitdata
]

#: default evaluation cap of one start
MAX_NFEV = 400
#: a random start gets at most this many times the convex start's evaluations
RANDOM_FACTOR = 4
#: ... the convex start counting as at least this many
MIN_CONVEX_NFEV = 10
#: ways :func:`fit_mpi` can sum the least-squares problem (all give the same optimum)
METHODS = ("auto", "rows", "moments")
#: starting points of :class:`MPIConfig`
STARTS = ("convex", "random", "continuation")
#: continuation: first Tikhonov weight per scored sample, and the tolerance of the stages
CONTINUATION_LAM = 1e-4
CONTINUATION_TOL = 1e-4
#: restarts stop when one lowers the objective by less than this (relative)
RESTART_TOL = 1e-4


def parse_scheme(scheme: str) -> float:
    """Exponent ``gamma`` of a threshold scheme: ``"uniform"`` (1) or ``"power:GAMMA"``.

    Examples
    --------
    >>> parse_scheme("uniform"), parse_scheme("power:1.4")
    (1.0, 1.4)
    """
    if scheme == "uniform":
        return 1.0
    kind, sep, value = str(scheme).partition(":")
    try:
        gamma = float(value) if kind == "power" and sep else float("nan")
    except ValueError:
        gamma = float("nan")
    if not (np.isfinite(gamma) and gamma > 0):
        raise ValueError(f"threshold scheme {scheme!r}: expected 'uniform' or 'power:GAMMA' with "
                         f"GAMMA > 0")
    return gamma


def thresholds(n: int, scheme: str = "uniform") -> np.ndarray:
    """Thresholds ``r_i = ((i - 1) / (n - 1)) ** gamma``, ``i = 1..n``, spanning [0, 1].

    Seed 000's Table II plays follow ``gamma`` of about 1.4 and its Table III dead-zones about
    1.25. ``n = 1`` gives ``[0]`` (the identity operator).

    Examples
    --------
    >>> float(thresholds(28, "power:1.4")[1].round(3))   # Table II: r_2 = 0.010
    0.01
    """
    if int(n) != n or n < 0:
        raise ValueError(f"n: expected a count >= 0, got {n!r}")
    gamma = parse_scheme(scheme)
    if n <= 1:
        return np.zeros(int(n))
    return (np.arange(n) / (n - 1)) ** gamma


@dataclass(frozen=True)
class FitResult:
    """Outcome of one fit.

    ``model`` is the fitted model (unconverged: the last iterate); ``rmse`` is in output units,
    ``rmse_n`` normalised; ``objective`` is Eq. 5 over the uncompressed rows; ``status`` is
    ``"converged"``, ``"max_nfev"`` or ``"failed"``; ``raw`` holds the errors on the raw samples
    of the window (:attr:`FitData.raw`); ``method`` is ``"rows"``, ``"moments"`` or ``"linear"``.
    """

    model: object
    rmse: float
    rmse_n: float
    objective: float
    nfev: int
    njev: int
    time_s: float
    status: str
    message: str
    start: str
    raw: Score | None = None
    method: str = "rows"

    @property
    def success(self) -> bool:
        """The fit converged."""
        return self.status == "converged"

    @property
    def raw_rmse(self) -> float:
        """RMSE over the raw samples of the window (NaN without them)."""
        return self.raw.rmse if self.raw is not None else float("nan")


@dataclass(frozen=True)
class MPIConfig:
    """Settings of one MPI fit (recorded in the model's provenance).

    Thresholds come from the schemes (:func:`thresholds`) unless given in ``r``, ``d``. The
    start is ``"convex"`` (PI weights by linear least squares, then dead-zone weights on the PI
    output), ``"random"`` (seeded by ``seed``) or ``"continuation"`` (a heavily regularised
    convex start, refitted with the Tikhonov weights divided by ten down to ``lam_play``,
    ``lam_dz``). ``max_nfev=None`` is scipy's default cap.
    """

    n_p: int = 28
    n_d: int = 30
    r_scheme: str = "power:1.4"
    d_scheme: str = "power:1.25"
    r: tuple | None = None
    d: tuple | None = None
    lam_play: float = 1e-4
    lam_dz: float = 1e-4
    start: str = "convex"
    seed: int = 0
    ftol: float = 1e-6
    xtol: float = 1e-6
    gtol: float = 1e-6
    max_nfev: int | None = MAX_NFEV

    def __post_init__(self) -> None:
        for name, count in (("r", "n_p"), ("d", "n_d")):
            given = getattr(self, name)
            if given is not None:
                arr = tuple(float(v) for v in np.asarray(given, dtype=float).ravel())
                object.__setattr__(self, name, arr)
                object.__setattr__(self, count, len(arr))
        if int(self.n_p) != self.n_p or self.n_p < 1:
            raise ValueError(f"n_p: an MPI model needs at least one play operator, got "
                             f"{self.n_p!r}")
        if int(self.n_d) != self.n_d or self.n_d < 0:
            raise ValueError(f"n_d: expected a count >= 0, got {self.n_d!r}")
        object.__setattr__(self, "n_p", int(self.n_p))
        object.__setattr__(self, "n_d", int(self.n_d))
        for name in ("lam_play", "lam_dz"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: expected a finite value >= 0, got {value!r}")
        if self.start not in STARTS:
            raise ValueError(f"start: expected one of {STARTS}, got {self.start!r}")
        if self.max_nfev is not None and self.max_nfev < 1:
            raise ValueError(f"max_nfev: expected >= 1 or None, got {self.max_nfev!r}")
        self.play_thresholds()
        self.dz_thresholds()

    def play_thresholds(self) -> np.ndarray:
        """The play thresholds ``r`` (validated: >= 0, ascending)."""
        r = np.array(self.r) if self.r is not None else thresholds(self.n_p, self.r_scheme)
        return ops._thresholds(r, "r")

    def dz_thresholds(self) -> np.ndarray:
        """The dead-zone thresholds ``d`` (validated: ascending)."""
        d = np.array(self.d) if self.d is not None else thresholds(self.n_d, self.d_scheme)
        return ops._thresholds(d, "d", non_negative=False) if d.size else np.zeros(0)

    def to_dict(self) -> dict:
        """Plain JSON-ready values."""
        out = asdict(self)
        for name in ("r", "d"):
            out[name] = None if out[name] is None else list(out[name])
        return out


class _DeadZones:
    """Dead-zone values and slopes for fixed ascending ``d`` (negative, zero, positive blocks)."""

    def __init__(self, d: np.ndarray):
        self.d = d
        self.n_neg = int(np.count_nonzero(d < 0))
        self.n_nonpos = int(np.count_nonzero(d <= 0))

    def values(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(S, z - d)``, both of shape (n, n_d)."""
        shifted = z[:, None] - self.d[None, :]
        S = shifted.copy()
        np.minimum(S[:, : self.n_neg], 0.0, out=S[:, : self.n_neg])
        np.maximum(S[:, self.n_nonpos:], 0.0, out=S[:, self.n_nonpos:])
        return S, shifted

    def slopes(self, shifted: np.ndarray) -> np.ndarray:
        """0/1 slopes from ``z - d`` (one-sided at the kinks, as the operators module)."""
        D = np.ones_like(shifted)
        D[:, : self.n_neg] = shifted[:, : self.n_neg] < 0
        D[:, self.n_nonpos:] = shifted[:, self.n_nonpos:] > 0
        return D


def _output_and_jacobian(P: np.ndarray, w: np.ndarray, dz: _DeadZones, v: np.ndarray,
                         need_jac: bool = True):
    """MPI output on play-bank rows ``P``, ``dy/dw`` (``None`` unless ``need_jac``), ``dy/dv``."""
    z = P @ w
    if not dz.d.size:
        return z, (P if need_jac else None), np.zeros((z.size, 0))
    S, shifted = dz.values(z)
    y = z + S @ v
    if not need_jac:
        return y, None, S
    gain = 1.0 + dz.slopes(shifted) @ v
    return y, gain[:, None] * P, S


class _MPIProblem:
    """Weighted residuals of Eq. 5 on fixed play-bank rows, with the analytic Jacobian."""

    def __init__(self, P, y, weight, d, lam_play, lam_dz, offset):
        self.d = d
        self.P, self.y, self.weight, self.dz = P, y, weight, _DeadZones(d)
        self.m, self.n_p = P.shape
        self.sp, self.sd = np.sqrt(lam_play), np.sqrt(lam_dz)
        self.c = np.sqrt(max(offset, 0.0))
        n = self.n_p + d.size
        self.jac_buf = np.zeros((self.m + n + 1, n))
        idx = np.arange(n)
        self.jac_buf[self.m + idx, idx] = np.concatenate([np.full(self.n_p, self.sp),
                                                          np.full(d.size, self.sd)])

    def fun(self, theta):
        w, v = theta[: self.n_p], theta[self.n_p:]
        yhat, _, _ = _output_and_jacobian(self.P, w, self.dz, v, need_jac=False)
        return np.concatenate([self.weight * (yhat - self.y), self.sp * w, self.sd * v, [self.c]])

    def jac(self, theta):
        w, v = theta[: self.n_p], theta[self.n_p:]
        _, jw, jv = _output_and_jacobian(self.P, w, self.dz, v)
        J = self.jac_buf.copy()
        J[: self.m, : self.n_p] = self.weight[:, None] * jw
        J[: self.m, self.n_p:] = self.weight[:, None] * jv
        return J

    def data_cost(self, theta) -> float:
        res = self.fun(theta)[: self.m]
        return float(res @ res) + self.c * self.c

    def convex_start(self, lam_play: float, lam_dz: float):
        return _convex_start(self.P, self.y, self.weight, self.d, lam_play, lam_dz)


def _lsq(A: np.ndarray, b: np.ndarray, lam: float, nonneg: bool = False) -> np.ndarray:
    """``argmin ||A x - b||^2 + lam ||x||^2`` (optionally ``x >= 0``) via the augmented system."""
    n = A.shape[1]
    if n == 0:
        return np.zeros(0)
    if lam > 0:
        A = np.vstack([A, np.sqrt(lam) * np.eye(n)])
        b = np.concatenate([b, np.zeros(n)])
    if nonneg:
        return nnls(A, b)[0]
    return np.linalg.lstsq(A, b, rcond=None)[0]


def _convex_start(P, y, weight, d, lam_play, lam_dz):
    w0 = _lsq(weight[:, None] * P, weight * y, lam_play)
    z0 = P @ w0
    if not d.size:
        return w0, np.zeros(0)
    S, _ = _DeadZones(d).values(z0)
    v0 = _lsq(weight[:, None] * S, weight * (y - z0), lam_dz)
    return w0, v0


def _start(config: MPIConfig, convex):
    """``(w0, v0)``: ``convex()``, or random plays summing to about 1, small dead-zone weights."""
    if config.start == "convex":
        return convex()
    rng = np.random.default_rng([int(config.seed), config.n_p, config.n_d])
    return rng.uniform(0.0, 2.0 / config.n_p, config.n_p), rng.normal(0.0, 0.1, config.n_d)


_STATUS = {-1: "failed", 0: "max_nfev", 1: "converged", 2: "converged", 3: "converged",
           4: "converged"}


def _mpi_result(data: FitData, config: MPIConfig, r, d, theta, sol, t0: float, data_ss: float,
                extra: dict | None = None, method: str = "rows", raw_errors: bool = True
                ) -> FitResult:
    n_p = config.n_p
    w, v = theta[:n_p], theta[n_p:]
    rmse_n = float(np.sqrt(max(data_ss, 0.0) / data.n_rows))
    rmse = rmse_n * data.scaling.y_span
    objective = data_ss + config.lam_play * float(w @ w) + config.lam_dz * float(v @ v)
    status = _STATUS.get(int(sol.status), "failed")
    provenance = {"fit": "mpi", "software": f"softact {__version__}",
                  "config": config.to_dict(), "data": data.provenance,
                  "rmse": rmse, "rmse_n": rmse_n, "status": status, "method": method,
                  "nfev": int(sol.nfev), **(extra or {})}
    model = MPIModel(r=r, w=w, d=d, v=v, scaling=data.scaling, provenance=provenance)
    raw = None
    if raw_errors:
        model, raw = _with_raw_errors(model, data, rmse, rmse_n)
    return FitResult(model, rmse, rmse_n, float(objective), int(sol.nfev), int(sol.njev or 0),
                     time.perf_counter() - t0, status, str(sol.message),
                     (extra or {}).get("start", config.start), raw, method)


def _with_raw_errors(model, data: FitData, rmse: float, rmse_n: float):
    """The model with its errors on the fitted rows and the raw samples in its provenance."""
    errors = {"rows": {"rmse": rmse, "rmse_n": rmse_n, "rows": int(data.x.size),
                       "samples": data.n_rows}}
    raw = None
    if data.raw is not None:
        raw = score(model, data.raw)
        errors["raw"] = {**raw.to_dict(), **data.raw.describe()}
    prov = {**model.provenance, "errors": errors}
    return replace(model, provenance=prov), raw


def _choose_method(method: str, data: FitData, d: np.ndarray) -> str:
    if method not in METHODS:
        raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
    distinct = d.size < 2 or bool(np.all(np.diff(d) > 0))
    if method == "moments" and not distinct:
        raise ValueError("method='moments' needs distinct dead-zone thresholds")
    if method == "auto":
        return "moments" if data.x.size >= MIN_ROWS_FOR_MOMENTS and distinct else "rows"
    return method


def fit_mpi(data: FitData, config: MPIConfig = MPIConfig(), *, play_matrix=None,
            groups: PlayGroups | None = None, method: str = "auto",
            initial: tuple | None = None, raw_errors: bool = True) -> FitResult:
    """Fit an MPI model (seed 000 Eq. 3 and 5), with one BLAS thread (small matrices).

    ``play_matrix`` and ``groups`` may be passed when already computed. ``method="moments"``
    sums per piece of the play bank (much faster on long logs); ``"auto"`` does so from
    :data:`~softact.identify.moments.MIN_ROWS_FOR_MOMENTS` rows on when there are at least four
    times fewer pieces. ``initial = (w, v)`` starts from these weights.

    Examples
    --------
    >>> x = np.repeat([0.0, 0.5, 1.0, 0.5, 0.0, 0.7, 0.2], 5)
    >>> y = np.repeat([0.0, 0.4, 1.0, 0.6, 0.1, 0.65, 0.3], 5)
    >>> cfg = MPIConfig(n_p=3, n_d=2, lam_play=1e-6, lam_dz=1e-6)
    >>> fit = fit_mpi(FitData.from_arrays(x, y), cfg)
    >>> fit.status, fit.model.n_p, round(fit.rmse_n, 2)
    ('converged', 3, 0.02)
    """
    t0 = time.perf_counter()
    r, d = config.play_thresholds(), config.dz_thresholds()
    given = {"start": "given"} if initial else {}
    P = None if play_matrix is None else np.asarray(play_matrix)
    if groups is None and method != "rows":
        P = data.play_matrix(r) if P is None else P
        groups, _ = _pieces_for(method, data, config, P)
    if groups is not None:
        if groups.r.shape != r.shape or not np.array_equal(groups.r, r):
            raise ValueError("groups: cut for other play thresholds than config's")
        problem, sol = _solve(lambda lp, ld: MomentProblem(groups, d, lp, ld, data.offset),
                              config, data.n_rows, initial)
        return _mpi_result(data, config, r, d, sol.x, sol, t0, problem.data_cost(sol.x),
                           method="moments", extra={"pieces": groups.n_pieces, **given},
                           raw_errors=raw_errors)
    P = data.play_matrix(r) if P is None else P
    if P.shape != (data.x.size, r.size):
        raise ValueError(f"play_matrix: expected shape {(data.x.size, r.size)}, got {P.shape}")
    problem, sol = _solve(lambda lp, ld: _MPIProblem(P, data.y, data.weight, d, lp, ld,
                                                     data.offset), config, data.n_rows, initial)
    res = problem.fun(sol.x)[: problem.m]
    return _mpi_result(data, config, r, d, sol.x, sol, t0, float(res @ res) + data.offset,
                       extra=given, raw_errors=raw_errors)


def _solve(make_problem, config: MPIConfig, n_rows: int, initial=None):
    """Trust-region fit from ``config``'s start or ``initial``, on ``make_problem(lp, ld)``."""
    problem = make_problem(config.lam_play, config.lam_dz)
    budget, used = config.max_nfev, 0
    with single_thread_blas():
        if initial is not None:
            w0, v0 = (np.asarray(a, dtype=float).ravel() for a in initial)
            if w0.size != config.n_p or v0.size != config.n_d:
                raise ValueError(f"initial: expected {config.n_p} play and {config.n_d} "
                                 f"dead-zone weights, got {w0.size} and {v0.size}")
            theta = np.concatenate([w0, v0])
        elif config.start != "continuation":
            theta = np.concatenate(_start(config, lambda: problem.convex_start(config.lam_play,
                                                                               config.lam_dz)))
        else:  # stages of decreasing Tikhonov weights, each from the last one's optimum
            theta = None
            stage = CONTINUATION_LAM * max(n_rows, 1)
            while stage > max(config.lam_play, config.lam_dz) and (budget is None or used < budget):
                lp, ld = max(config.lam_play, stage), max(config.lam_dz, stage)
                stage_problem = make_problem(lp, ld)
                if theta is None:
                    theta = np.concatenate(stage_problem.convex_start(lp, ld))
                sol = least_squares(stage_problem.fun, theta, jac=stage_problem.jac,
                                    max_nfev=None if budget is None else budget - used,
                                    method="trf", ftol=CONTINUATION_TOL, xtol=CONTINUATION_TOL,
                                    gtol=CONTINUATION_TOL)
                theta, used = sol.x, used + int(sol.nfev)
                stage /= 10.0
            if theta is None:
                theta = np.concatenate(problem.convex_start(config.lam_play, config.lam_dz))
        sol = least_squares(problem.fun, theta, jac=problem.jac,
                            max_nfev=None if budget is None else max(budget - used, 1),
                            method="trf", ftol=config.ftol, xtol=config.xtol, gtol=config.gtol)
    sol.nfev = int(sol.nfev) + used
    return problem, sol


def random_start_cap(convex_nfev: int, max_nfev: int | None = MAX_NFEV,
                     factor: float = RANDOM_FACTOR) -> int:
    """Evaluation cap of a random start after a convex start that took ``convex_nfev``.

    Examples
    --------
    >>> random_start_cap(3), random_start_cap(25), random_start_cap(300)
    (40, 100, 400)
    """
    cap = int(np.ceil(factor * max(int(convex_nfev), MIN_CONVEX_NFEV)))
    return cap if max_nfev is None else min(cap, int(max_nfev))


def restart_mpi(data: FitData, fit: FitResult, config: MPIConfig, *, budget: int,
                tol: float = RESTART_TOL, method: str = "auto", play_matrix=None,
                groups: PlayGroups | None = None) -> FitResult:
    """Restart the trust region from ``fit``'s weights until a restart gains less than ``tol``
    (relative) or ``budget`` evaluations are spent: a fresh trust radius often goes on down a
    long shallow valley. The result counts the restarts' evaluations only."""
    best, used, t0 = fit, 0, time.perf_counter()
    while used < budget:
        cfg = replace(config, max_nfev=max(1, min(budget - used, config.max_nfev or budget)))
        nxt = fit_mpi(data, cfg, initial=(best.model.w, best.model.v), method=method,
                      play_matrix=play_matrix, groups=groups)
        used += nxt.nfev
        gain = best.objective - nxt.objective
        if nxt.objective < best.objective:
            best = nxt
        if gain <= tol * abs(fit.objective):
            break
    return replace(best, start="restarted", nfev=used, time_s=time.perf_counter() - t0)


def fit_mpi_starts(data: FitData, config: MPIConfig, starts: int = 2, *, seed: int = 0,
                   factor: float = RANDOM_FACTOR, method: str = "auto",
                   play_matrix=None, groups: PlayGroups | None = None,
                   continuation: bool = False, restarts: bool = False) -> list[FitResult]:
    """The convex start, then ``starts - 1`` others capped by :func:`random_start_cap`.

    Start ``k >= 1`` is ``"continuation"`` (``k = 1`` with ``continuation``) or ``"random"``
    with seed ``1000 * seed + k``. With ``restarts``, the best start is restarted
    (:func:`restart_mpi`) within the same cap and appended.

    Examples
    --------
    >>> x = np.repeat([0.0, 0.5, 1.0, 0.5, 0.0, 0.7, 0.2], 5)
    >>> y = np.repeat([0.0, 0.4, 1.0, 0.6, 0.1, 0.65, 0.3], 5)
    >>> fits = fit_mpi_starts(FitData.from_arrays(x, y), MPIConfig(n_p=3, n_d=2), 3)
    >>> [f.start for f in fits], all(f.nfev <= random_start_cap(fits[0].nfev) for f in fits)
    (['convex', 'random', 'random'], True)
    """
    if starts < 1:
        raise ValueError(f"starts: expected >= 1, got {starts!r}")
    r = config.play_thresholds()
    if groups is None:
        play_matrix = data.play_matrix(r) if play_matrix is None else play_matrix
        groups, method = _pieces_for(method, data, config, play_matrix)
    out = []
    for k in range(starts):
        kind = "convex" if k == 0 else ("continuation" if k == 1 and continuation else "random")
        cfg = replace(config, start=kind, seed=1000 * seed + k)
        if k:
            cfg = replace(cfg, max_nfev=random_start_cap(out[0].nfev, config.max_nfev, factor))
        out.append(fit_mpi(data, cfg, play_matrix=play_matrix, groups=groups, method=method))
    if restarts:
        best = min(out, key=lambda f: (not f.success, f.objective))
        out.append(restart_mpi(data, best, config, method=method, play_matrix=play_matrix,
                               groups=groups,
                               budget=random_start_cap(out[0].nfev, config.max_nfev, factor)))
    return out


def _pieces_for(method: str, data: FitData, config: MPIConfig, play_matrix
                ) -> tuple[PlayGroups | None, str]:
    """The pieces of the rows when ``method`` resolves to moments (else ``None``, "rows")."""
    how = _choose_method(method, data, config.dz_thresholds())
    if how == "rows":
        return None, "rows"
    groups = play_groups(play_matrix, data.x, data.y, data.weight, config.play_thresholds())
    if method == "auto" and groups.ratio < 4:
        return None, "rows"
    return groups, "moments"


def _mpi_python(x, r, w, d, v, state=None) -> np.ndarray:
    """The MPI model as a plain-Python loop over samples."""
    s = np.zeros(r.size) if state is None else np.array(state, dtype=float)
    y = np.empty(x.size)
    pos, neg = d > 0, d < 0
    for k in range(x.size):
        s = np.minimum(np.maximum(s, x[k] - r), x[k] + r)
        z = float(s @ w)
        shifted = z - d
        dz = np.where(pos, np.maximum(shifted, 0.0), np.where(neg, np.minimum(shifted, 0.0), z))
        y[k] = z + float(dz @ v)
    return y


def fit_mpi_reference(data: FitData, config: MPIConfig = MPIConfig(), *,
                      kernel: str = "python") -> FitResult:
    """The straightforward MPI fit, a baseline and independent check for :func:`fit_mpi`.

    Runs the model (``kernel="python"`` or ``"numba"``) over the rows at every evaluation and
    lets ``least_squares`` difference it, as a port of an ``lsqnonlin`` script would; starts,
    tolerances and objective are those of :func:`fit_mpi`.
    """
    if kernel not in ("python", "numba"):
        raise ValueError(f"kernel: expected 'python' or 'numba', got {kernel!r}")
    t0 = time.perf_counter()
    r, d = config.play_thresholds(), config.dz_thresholds()
    n_p = config.n_p
    sp, sd = np.sqrt(config.lam_play), np.sqrt(config.lam_dz)
    c = np.sqrt(max(data.offset, 0.0))
    state0 = data.play_state(r)
    model = _mpi_python if kernel == "python" else (lambda *args: ops.mpi(*args)[0])

    def fun(theta):
        yhat = model(data.x, r, theta[:n_p], d, theta[n_p:], state0)
        return np.concatenate([data.weight * (yhat - data.y), sp * theta[:n_p], sd * theta[n_p:],
                               [c]])

    P = data.play_matrix(r)
    with single_thread_blas():
        w0, v0 = _start(config, lambda: _convex_start(P, data.y, data.weight, d, config.lam_play,
                                                      config.lam_dz))
        sol = least_squares(fun, np.concatenate([w0, v0]), jac="2-point", method="trf",
                            ftol=config.ftol, xtol=config.xtol, gtol=config.gtol,
                            max_nfev=config.max_nfev)
    res = fun(sol.x)[: data.x.size]
    return _mpi_result(data, config, r, d, sol.x, sol, t0, float(res @ res) + data.offset,
                       extra={"jacobian": f"2-point, {kernel} model (reference)"})


def fit_pi(data: FitData, n_p: int | None = None, r_scheme: str = "uniform", *, r=None,
           lam: float = 0.0, nonneg: bool = False) -> FitResult:
    """Fit a PI model by linear least squares (Tikhonov weight ``lam``; ``nonneg``: ``w >= 0``,
    a monotone, invertible model) on thresholds ``r`` or ``n_p`` of ``r_scheme``.

    Examples
    --------
    >>> from softact.hysteresis import operators as ops
    >>> x = np.concatenate([np.linspace(0, 1, 20), np.linspace(1, 0, 20)])
    >>> y, _ = ops.pi(x, [0.0, 0.25, 0.5], [0.5, 0.3, 0.2])
    >>> fit = fit_pi(FitData.from_arrays(x, y), r=[0.0, 0.25, 0.5])
    >>> fit.model.w.round(6).tolist(), fit.rmse_n < 1e-9
    ([0.5, 0.3, 0.2], True)
    """
    t0 = time.perf_counter()
    if r is None:
        if n_p is None or n_p < 1:
            raise ValueError(f"n_p: a PI model needs at least one play operator, got {n_p!r}")
        r = thresholds(n_p, r_scheme)
    r = ops._thresholds(r, "r")
    if not (np.isfinite(lam) and lam >= 0):
        raise ValueError(f"lam: expected a finite value >= 0, got {lam!r}")
    P = data.play_matrix(r)
    w = _lsq(data.weight[:, None] * P, data.weight * data.y, lam, nonneg)
    res = data.weight * (P @ w - data.y)
    ss = float(res @ res) + data.offset
    rmse_n = float(np.sqrt(ss / data.n_rows))
    rmse = rmse_n * data.scaling.y_span
    provenance = {"fit": "pi", "software": f"softact {__version__}",
                  "config": {"n_p": int(r.size), "r_scheme": r_scheme, "lam": float(lam),
                             "nonneg": bool(nonneg)},
                  "data": data.provenance, "rmse": rmse, "rmse_n": rmse_n}
    model = PIModel(r=r, w=w, scaling=data.scaling, provenance=provenance)
    model, raw = _with_raw_errors(model, data, rmse, rmse_n)
    return FitResult(model, rmse, rmse_n, ss + lam * float(w @ w), 1, 0,
                     time.perf_counter() - t0, "converged", "linear least squares", "linear",
                     raw, "linear")


def fit_poly(x, y, degree: int = 6, *, input_col: str = "h_mm", output_col: str = "p_meas_bar",
             input_unit: str | None = None, output_unit: str | None = None,
             provenance: dict | None = None) -> FitResult:
    """Least-squares polynomial ``y = sum_n a_n x^n`` (seed 000 Eq. 1: P(H), degree 6).

    The RMSE is in the output's unit: bar for P(H) (seed 000 prints it in mm, although P(H)
    returns bar). The columns' names and units (by default read from the names) are recorded.

    Examples
    --------
    >>> h = np.linspace(3, 25, 50)
    >>> fit = fit_poly(h, 0.01 + 0.002 * h + 1e-4 * h**2, degree=2)
    >>> fit.model.coef.round(6).tolist(), fit.rmse < 1e-12
    ([0.01, 0.002, 0.0001], True)
    """
    t0 = time.perf_counter()
    x = np.asarray(x, dtype=np.float64).ravel()
    y = np.asarray(y, dtype=np.float64).ravel()
    if int(degree) != degree or degree < 0:
        raise ValueError(f"degree: expected an integer >= 0, got {degree!r}")
    if x.shape != y.shape:
        raise ValueError(f"fit_poly: x and y differ in length ({x.size} and {y.size})")
    for arr, col in ((x, input_col), (y, output_col)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise ValueError(f"fit_poly: {col!r} has a non-finite value at index {bad[0]}")
    if np.unique(x).size <= degree:
        raise ValueError(f"fit_poly: {np.unique(x).size} distinct {input_col!r} values cannot "
                         f"determine a degree-{degree} polynomial")
    coef = np.polynomial.Polynomial.fit(x, y, int(degree)).convert().coef
    coef = np.concatenate([coef, np.zeros(int(degree) + 1 - coef.size)])
    rmse = float(np.sqrt(np.mean((np.polynomial.polynomial.polyval(x, coef) - y) ** 2)))
    span = float(np.ptp(y)) or 1.0
    xu, yu = column_unit(input_col, input_unit), column_unit(output_col, output_unit)
    prov = {"fit": "poly", "software": f"softact {__version__}", "degree": int(degree),
            "data": dict(provenance or {}), "rmse": rmse, "rmse_unit": yu.unit}
    model = PolyModel(coef, input_name=xu.name, output_name=yu.name, input_unit=xu.unit,
                      output_unit=yu.unit, provenance=prov)
    return FitResult(model, rmse, rmse / span, rmse**2 * x.size, 1, 0, time.perf_counter() - t0,
                     "converged", "linear least squares", "linear")
