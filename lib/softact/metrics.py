"""Performance metrics, pure functions over numpy arrays: set-point segments (:func:`plateaus`),
step-response metrics (:func:`step_metrics`), pose error and repeatability (seed 002 Eq. 18-20)
and the steady-state errors of a step trajectory (seed 000 Fig. 7 and 9).

>>> import numpy as np
>>> t = np.linspace(0, 10, 10001)
>>> y = 20 + 60 * (1 - np.exp(-t))            # 20 -> 80 kPa first-order step, tau = 1 s
>>> m = step_metrics(t, y, 80.0, y0=20.0)
>>> round(m.rise_time_s, 3), round(m.settling_time_s, 3), m.overshoot_pct
(2.197, 3.912, 0.0)
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
from scipy import special

__all__ = ["Plateau", "plateaus", "tail_mean", "StepMetrics", "step_metrics", "pose_error",
           "sigma_bound", "sigma_allowed", "Repeatability", "repeatability", "sigma_interval",
           "PHASES", "step_phases", "SteadyStep", "PhaseErrors", "SteadyStateErrors",
           "steady_state_errors", "improvement_pct", "SteadyRepeatability", "steady_repeatability",
           "steady_state_summary"]


def _series(t, y, what: str = "y") -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or y.shape != t.shape or t.size < 2:
        raise ValueError(f"t and {what} must be 1-D of equal length >= 2, got {t.shape} and {y.shape}")
    for name, arr in (("t", t), (what, y)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise ValueError(f"{name}[{bad[0]}] is not finite")
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"t must increase strictly (t[{int(np.argmin(np.diff(t)))}])")
    return t, y


# ---------------------------------------------------------------------------- 1. set-point segments
@dataclass(frozen=True)
class Plateau:
    """A constant-set-point segment: samples ``start:stop`` at ``value``, from ``t_start_s``."""

    start: int
    stop: int
    value: float
    previous: float
    t_start_s: float
    t_stop_s: float


def plateaus(t, target, atol: float = 1e-9) -> list[Plateau]:
    """Constant segments of a piecewise-constant set-point (``previous``: the value before, or its own).

    >>> [(p.start, p.stop, p.value, p.previous) for p in plateaus([0, 1, 2, 3], [1, 1, 5, 5])]
    [(0, 2, 1.0, 1.0), (2, 4, 5.0, 1.0)]
    """
    t, r = _series(t, target, "target")
    edges = np.flatnonzero(np.abs(np.diff(r)) > atol) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [r.size]])
    out = []
    for k, (a, b) in enumerate(zip(starts, stops)):
        prev = float(r[starts[k - 1]]) if k else float(r[a])
        t_stop = float(t[b]) if b < t.size else float(t[-1] + (t[-1] - t[-2]))
        out.append(Plateau(int(a), int(b), float(r[a]), prev, float(t[a]), t_stop))
    return out


def tail_mean(t, y, t_start: float, t_stop: float, window_s: float) -> float:
    """Mean of ``y`` over the last ``window_s`` seconds of ``[t_start, t_stop)``.

    >>> tail_mean([0, 1, 2, 3, 4], [0, 0, 1, 3, 5], 0.0, 4.0, 2.5)
    2.0
    """
    t, y = _series(t, y)
    lo = max(t_start, t_stop - window_s)
    sel = (t >= lo) & (t < t_stop)
    if not sel.any():
        raise ValueError(f"no samples in [{lo}, {t_stop})")
    return float(np.mean(y[sel]))


# ------------------------------------------------------------------------- 2. step-response metrics
@dataclass(frozen=True)
class StepMetrics:
    """Step-response metrics (:func:`step_metrics`), times from the step instant; rise and settling
    times NaN (``reached_90``, ``settled`` False) for a response that never gets there;
    ``steady_state_error`` is ``target - tail mean``."""

    rise_time_s: float
    settling_time_s: float
    overshoot_pct: float
    steady_state_error: float
    ise: float
    iae: float
    total_variation: float
    initial_value: float
    final_value: float
    target: float
    t10_s: float
    t90_s: float
    peak_value: float
    reached_90: bool
    settled: bool

    def as_dict(self) -> dict:
        """Plain dict (for DataFrame rows)."""
        return asdict(self)


def _crossings_up(x: np.ndarray, level: float) -> np.ndarray:
    """Indices i with x[i] < level <= x[i+1]."""
    return np.flatnonzero((x[:-1] < level) & (x[1:] >= level))


def _interp_cross(t: np.ndarray, x: np.ndarray, i: int, level: float) -> float:
    if x[i + 1] == x[i]:
        return float(t[i + 1])
    return float(t[i] + (level - x[i]) / (x[i + 1] - x[i]) * (t[i + 1] - t[i]))


def _rise(tw: np.ndarray, yn: np.ndarray, lo_lim: float, hi_lim: float
          ) -> tuple[float, float, float, bool]:
    """``(t10, t90, rise time, reached)`` of a response normalised to 0 before and 1 at the end."""
    up90 = _crossings_up(yn, hi_lim)
    if yn[0] >= hi_lim:
        t90 = float(tw[0])
    elif up90.size:
        t90 = _interp_cross(tw, yn, int(up90[0]), hi_lim)
    else:
        return math.nan, math.nan, math.nan, False
    below = np.flatnonzero((yn < lo_lim) & (tw < t90))
    if below.size == 0:
        t10 = float(tw[0])
    else:
        i = int(below[-1])
        t10 = _interp_cross(tw, yn, i, lo_lim) if i + 1 < tw.size else float(tw[i])
    return t10, t90, t90 - t10, True


def _settling(tw: np.ndarray, err: np.ndarray, band: float, t_step: float) -> tuple[float, bool]:
    """Settling time into ``|err| <= band`` after ``t_step`` (interpolated), and whether it settled."""
    outside = np.flatnonzero(err > band)
    if outside.size == 0:
        return 0.0, True
    if outside[-1] == tw.size - 1:
        return math.nan, False
    i = int(outside[-1])
    a, b = err[i] - band, err[i + 1] - band
    frac = a / (a - b) if a != b else 1.0
    return float(tw[i] + frac * (tw[i + 1] - tw[i]) - t_step), True


def _total_variation(u, t: np.ndarray, win: np.ndarray) -> float:
    """``sum |u[k+1] - u[k]|`` over the window."""
    u = np.asarray(u, dtype=float)
    if u.shape != t.shape:
        raise ValueError(f"u must match t in shape, got {u.shape} and {t.shape}")
    return float(np.sum(np.abs(np.diff(u[win]))))


def step_metrics(t, y, target: float, *, t_step: float | None = None, t_end: float | None = None,
                 y0: float | None = None, u=None, reference: str = "target",
                 settle_band: float = 0.02, rise_limits: tuple[float, float] = (0.1, 0.9),
                 tail_s: float | None = None, smooth: int = 1) -> StepMetrics:
    """Metrics of a step from ``y0`` to ``target`` at ``t_step``: rise time, settling time,
    overshoot, steady-state error, ISE, IAE and the command's total variation.

    ``y0`` defaults to the mean before ``t_step`` (else the window's first sample).
    ``reference="final"`` refers the band, overshoot and 90 % to the response's tail mean
    (python-control's ``step_info``) instead of the set-point; ``settle_band`` and ``rise_limits``
    are fractions of the step; ``tail_s`` the length averaged for the final value (default 10 % of
    the window); ``smooth`` an odd moving-average length for the timing metrics and the overshoot
    (ISE and IAE use the raw response); ``u`` the command, for the total variation.
    """
    t, y = _series(t, y)
    if reference not in ("target", "final"):
        raise ValueError(f"reference must be 'target' or 'final', got {reference!r}")
    if not 0 < settle_band < 1 or not 0 <= rise_limits[0] < rise_limits[1] <= 1:
        raise ValueError("need 0 < settle_band < 1 and 0 <= rise_limits[0] < rise_limits[1] <= 1")
    if smooth < 1 or smooth % 2 == 0:
        raise ValueError(f"smooth must be an odd number >= 1, got {smooth!r}")
    t_step = float(t[0]) if t_step is None else float(t_step)
    t_end = float(t[-1]) if t_end is None else float(t_end)
    win = (t >= t_step) & (t <= t_end)
    if win.sum() < 2:
        raise ValueError(f"fewer than 2 samples in the window [{t_step}, {t_end}]")
    before = t < t_step
    if y0 is None:
        y0 = float(np.mean(y[before])) if before.any() else float(y[win][0])
    tw, yw = t[win], y[win]
    ys = yw if smooth == 1 else _moving_average(yw, smooth)
    tail = 0.1 * (tw[-1] - tw[0]) if tail_s is None else float(tail_s)
    y_tail = tail_mean(tw, yw, tw[0], tw[-1] + 1e-12 * max(1.0, abs(tw[-1])), max(tail, 0.0)) \
        if tail > 0 else float(yw[-1])
    final = float(target) if reference == "target" else y_tail
    amp = final - y0
    if amp == 0:
        raise ValueError("step size is zero (final value equals the initial value)")
    sgn = 1.0 if amp > 0 else -1.0
    yn = (ys - y0) / amp                              # 0 before, 1 at the final value
    t10, t90, rise, reached = _rise(tw, yn, *rise_limits)
    settling, settled = _settling(tw, np.abs(ys - final), settle_band * abs(amp), t_step)
    peak = float(ys[np.argmax(sgn * ys)])
    overshoot = max(0.0, sgn * (peak - final)) / abs(amp) * 100.0
    e = float(target) - yw
    ise = float(np.trapezoid(e**2, tw))
    iae = float(np.trapezoid(np.abs(e), tw))
    tv = math.nan if u is None else _total_variation(u, t, win)
    return StepMetrics(
        rise_time_s=rise, settling_time_s=settling, overshoot_pct=overshoot,
        steady_state_error=float(target) - y_tail, ise=ise, iae=iae, total_variation=tv,
        initial_value=float(y0), final_value=final, target=float(target),
        t10_s=t10 - t_step if reached else math.nan, t90_s=t90 - t_step if reached else math.nan,
        peak_value=peak, reached_90=reached, settled=settled)


def _moving_average(y: np.ndarray, n: int) -> np.ndarray:
    """Centred moving average with shrinking windows at the ends."""
    half = n // 2
    c = np.concatenate([[0.0], np.cumsum(y)])
    idx = np.arange(y.size)
    lo = np.maximum(idx - half, 0)
    hi = np.minimum(idx + half + 1, y.size)
    return (c[hi] - c[lo]) / (hi - lo)


# --------------------------------------------- 3. pose error and repeatability (seed 002 Eq. 18-20)
def pose_error(x_exp, y_exp, x_sim, y_sim) -> np.ndarray:
    """Relative tip-position error E (%) of seed 002 Eq. 18: ``||sim - exp|| / ||exp|| * 100``.

    >>> pose_error([16.57], [0.12], [17.1], [0.12]).round(2)
    array([3.2])
    """
    xe, ye, xs, ys = (np.asarray(v, dtype=float) for v in (x_exp, y_exp, x_sim, y_sim))
    norm = np.hypot(xe, ye)
    if np.any(norm == 0):
        raise ValueError("experimental tip at the origin: E is undefined")
    return np.hypot(xs - xe, ys - ye) / norm * 100.0


def sigma_interval(sigma, n: int, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """Chi-square confidence interval of a standard deviation from ``n`` samples (seed 002 6.3).

    >>> lo, hi = sigma_interval(0.35, 30)
    >>> round(float(lo), 4), round(float(hi), 4)
    (0.2787, 0.4705)
    """
    if n < 2:
        raise ValueError(f"need n >= 2 samples, got {n}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    s = np.asarray(sigma, dtype=float)
    nu = n - 1
    # the chi-square quantiles as scipy.stats.chi2.ppf computes them (2 P^-1(nu / 2, q)), without
    # importing scipy.stats (a second per process that imports this module)
    hi_q = 2.0 * special.gammaincinv(nu / 2, 0.5 + confidence / 2)
    lo_q = 2.0 * special.gammaincinv(nu / 2, 0.5 - confidence / 2)
    return s * np.sqrt(nu / hi_q), s * np.sqrt(nu / lo_q)


def sigma_bound(n: int) -> float:
    """Largest sample standard deviation of ``n`` values that all lie in [0, 1] (Popoviciu's
    inequality with the sample correction): ``0.5 sqrt(n / (n - 1))``.

    >>> round(sigma_bound(30), 4)
    0.5085
    """
    return 0.5 * math.sqrt(n / (n - 1))


def sigma_allowed(n: float, whisker: float, median: float, iqr: float) -> dict:
    """Largest sample standard deviation of ``n`` (even) errors in [0, ``whisker``] with
    median 0 and upper quartile at most ``iqr``; and Popoviciu's bound without the quartile.

    Sorted, the errors have ``zeros`` = n/2 + 1 zeros; those up to the quartile's position ``q3``
    are at most ``iqr`` (``capped``), the ``free`` others at most ``whisker``. The variance is
    convex, so its maximum is at a corner of that box: ``m`` capped values at ``iqr``.

    >>> r = sigma_allowed(30, 1.0, 0.0, 0.6)          # 16 zeros, x_17..x_23 <= 0.6, 7 free
    >>> round(r["bound"], 4), r["capped"], r["free"], r["m"]
    (0.4354, 7, 7, 3)
    """
    n, half = int(n), int(n) // 2
    if n % 2 or median != 0:
        raise ValueError("sigma_allowed: an even count and a median of 0")
    q3 = half + (half + 1) // 2                        # 1-based position of the upper quartile
    capped, free = q3 - half - 1, n - q3
    sds = [np.std([0.0] * (half + 1 + capped - m) + [float(iqr)] * m + [float(whisker)] * free,
                  ddof=1) for m in range(capped + 1)]
    m = int(np.argmax(sds))
    return {"bound": float(sds[m]), "popoviciu": sigma_bound(n) * whisker, "capped": capped,
            "free": free, "m": m, "zeros": half + 1, "first_capped": half + 2, "q3": q3}


@dataclass(frozen=True)
class Repeatability:
    """Cycle-to-cycle statistics of tip errors (seed 002 Eq. 19-20, Table 9)."""

    n: int
    errors: np.ndarray
    mean: float
    sigma: float
    band_3sigma: float
    ci_low: float
    ci_high: float
    confidence: float


def repeatability(x, y, x_ref: float, y_ref: float, confidence: float = 0.95) -> Repeatability:
    """Euclidean errors ``e_i = ||(x_i, y_i) - ref||``, their sample sigma, +-3 sigma, CI.

    >>> r = repeatability([1.0, 1.0, 2.0], [0.0, 1.0, 0.0], 1.0, 0.0)
    >>> r.errors.tolist(), round(r.sigma, 4)
    ([0.0, 1.0, 1.0], 0.5774)
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.shape != y.shape or x.ndim != 1 or x.size < 2:
        raise ValueError("x and y must be 1-D of equal length >= 2")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("x and y must be finite")
    e = np.hypot(x - x_ref, y - y_ref)
    s = float(np.std(e, ddof=1))
    lo, hi = sigma_interval(s, e.size, confidence)
    return Repeatability(e.size, e, float(e.mean()), s, 3 * s, float(lo), float(hi), confidence)


# ------------------------------------ 4. seed 000's steady-state errors of a step trajectory (III-B, C)
#: The phases of an up-down step trajectory.
PHASES = ("inflation", "deflation")


def step_phases(targets, first: str = "inflation") -> np.ndarray:
    """Phase of every step: up ``"inflation"``, down ``"deflation"``, equal keeps it, the first ``first``.

    >>> step_phases([3.5, 4.5, 5.5, 4.5, 3.5]).tolist()
    ['inflation', 'inflation', 'inflation', 'deflation', 'deflation']
    """
    r = np.asarray(targets, dtype=float).reshape(-1)
    if first not in PHASES:
        raise ValueError(f"first: expected one of {PHASES}, got {first!r}")
    bad = np.flatnonzero(~np.isfinite(r))
    if bad.size:
        raise ValueError(f"targets[{bad[0]}] is not finite")
    out = np.empty(r.size, dtype=object)
    phase = first
    for k in range(r.size):
        if k and r[k] > r[k - 1]:
            phase = "inflation"
        elif k and r[k] < r[k - 1]:
            phase = "deflation"
        out[k] = phase
    return out.astype(str)


@dataclass(frozen=True)
class SteadyStep:
    """Steady-state statistics of one step's ``n`` samples (error: measured minus target; ``ddof=1``)."""

    index: int
    target: float
    phase: str
    t_start_s: float
    t_stop_s: float
    n: int
    mean_abs: float
    max_abs: float
    mean_error: float
    std: float


@dataclass(frozen=True)
class PhaseErrors:
    """One phase's errors pooled over its steps' samples; ``mean_std``: the mean of the steps' sds."""

    phase: str
    n_steps: int
    n_samples: int
    mean_abs: float
    max_abs: float
    mean_std: float


@dataclass(frozen=True)
class SteadyStateErrors:
    """Steady-state errors of one trial: per step, per phase (and ``"all"``), and the samples used."""

    steps: tuple
    phases: dict
    t: np.ndarray
    error: np.ndarray
    step: np.ndarray
    settle_s: float
    window_s: float | None

    @property
    def targets(self) -> np.ndarray:
        """Set point of every step."""
        return np.array([s.target for s in self.steps])

    def table(self) -> pd.DataFrame:
        """One row per step (the :class:`SteadyStep` fields)."""
        return pd.DataFrame([asdict(s) for s in self.steps])


def _phase_errors(phase: str, steps: list, error: np.ndarray, step: np.ndarray) -> PhaseErrors:
    idx = [s.index for s in steps]
    e = np.abs(error[np.isin(step, idx)])
    stds = [s.std for s in steps if np.isfinite(s.std)]
    return PhaseErrors(phase, len(steps), int(e.size), float(e.mean()) if e.size else math.nan,
                       float(e.max()) if e.size else math.nan,
                       float(np.mean(stds)) if stds else math.nan)


def steady_state_errors(t, target, measured, *, settle_s: float = 2.5,
                        window_s: float | None = None, phases=None,
                        first: str = "inflation") -> SteadyStateErrors:
    """Steady-state position errors of a step trajectory (seed 000 Fig. 7 and 9).

    In each constant step the samples from ``settle_s`` after the set-point change to its end (or
    its last ``window_s`` seconds) are the steady state; NaN measurements (frames lost) are left
    out. Steps get their phase from :func:`step_phases` unless ``phases`` gives one per step.

    >>> t = np.arange(8.0)                       # two 4 s steps, 1 Hz
    >>> target = [1, 1, 1, 1, 2, 2, 2, 2]
    >>> measured = [0, 0.5, 0.8, 1.2, 1, 2.5, 2.5, 1.9]
    >>> ss = steady_state_errors(t, target, measured, settle_s=2.0)
    >>> [(s.phase, s.n, round(s.mean_abs, 3), round(s.max_abs, 3)) for s in ss.steps]
    [('inflation', 2, 0.2, 0.2), ('inflation', 2, 0.3, 0.5)]
    """
    t, r = _series(t, target, "target")
    y = np.asarray(measured, dtype=float)
    if y.shape != t.shape:
        raise ValueError(f"measured must have the shape of t {t.shape}, got {y.shape}")
    bad = np.flatnonzero(np.isinf(y))
    if bad.size:
        raise ValueError(f"measured[{bad[0]}] is infinite")
    if not (math.isfinite(settle_s) and settle_s >= 0):
        raise ValueError(f"settle_s: expected a finite value >= 0, got {settle_s!r}")
    if window_s is not None and not (math.isfinite(window_s) and window_s > 0):
        raise ValueError(f"window_s: expected a positive value or None, got {window_s!r}")
    segs = plateaus(t, r)
    if phases is None:
        labels = step_phases([p.value for p in segs], first)
    else:
        labels = np.asarray(phases, dtype=str).reshape(-1)
        if labels.size != len(segs):
            raise ValueError(f"phases: expected {len(segs)} values (one per step), got "
                             f"{labels.size}")
        unknown = sorted(set(labels) - set(PHASES))
        if unknown:
            raise ValueError(f"phases: unknown phase(s) {unknown}; expected {PHASES}")
    steps, keep_t, keep_e, keep_k = [], [], [], []
    for k, (seg, phase) in enumerate(zip(segs, labels)):
        lo = seg.t_start_s + settle_s
        if window_s is not None:
            lo = max(lo, seg.t_stop_s - window_s)
        ts, ys = t[seg.start:seg.stop], y[seg.start:seg.stop]
        sel = (ts >= lo - 1e-9) & (ts < seg.t_stop_s) & np.isfinite(ys)
        e = ys[sel] - seg.value
        a = np.abs(e)
        steps.append(SteadyStep(
            k, seg.value, str(phase), seg.t_start_s, seg.t_stop_s, int(e.size),
            float(a.mean()) if e.size else math.nan, float(a.max()) if e.size else math.nan,
            float(e.mean()) if e.size else math.nan,
            float(np.std(e, ddof=1)) if e.size >= 2 else math.nan))
        keep_t.append(ts[sel])
        keep_e.append(e)
        keep_k.append(np.full(e.size, k))
    t_ss, e_ss, k_ss = (np.concatenate(v) for v in (keep_t, keep_e, keep_k))
    summary = {ph: _phase_errors(ph, [s for s in steps if s.phase == ph], e_ss, k_ss)
               for ph in PHASES}
    summary["all"] = _phase_errors("all", steps, e_ss, k_ss)
    return SteadyStateErrors(tuple(steps), summary, t_ss, e_ss, k_ss.astype(int), float(settle_s),
                             None if window_s is None else float(window_s))


def improvement_pct(reference: float, improved: float, *, check: bool = True) -> float:
    """Seed 000's improvement ``100 (1 - improved / reference)`` of two mean absolute errors.

    ``check=False`` takes any values (a zero or NaN reference gives what the division gives).

    >>> round(improvement_pct(2.79, 0.807), 1)
    71.1
    """
    if check and not (math.isfinite(reference) and reference > 0 and math.isfinite(improved)):
        raise ValueError(f"improvement_pct: expected a positive reference and a finite value, "
                         f"got {reference!r} and {improved!r}")
    return 100.0 * (1.0 - improved / reference)


@dataclass(frozen=True)
class SteadyRepeatability:
    """Per step the sd of its errors pooled over repeated trials, its mean per phase; NaN for one trial."""

    n_trials: int
    per_step: np.ndarray
    phases: dict

    @property
    def overall(self) -> float:
        """Mean over all steps (seed 000's "overall mean steady-state standard deviation")."""
        return self.phases["all"]


def _same_steps(results) -> None:
    if not results:
        raise ValueError("expected at least one trial")
    ref = results[0]
    for i, res in enumerate(results[1:], start=1):
        if (len(res.steps) != len(ref.steps)
                or not np.allclose(res.targets, ref.targets, atol=1e-9)
                or [s.phase for s in res.steps] != [s.phase for s in ref.steps]):
            raise ValueError(f"trial {i} has a different step sequence from trial 0 "
                             f"({len(res.steps)} vs {len(ref.steps)} steps)")


def steady_repeatability(results) -> SteadyRepeatability:
    """Repeatability of trials of the same steps (:class:`SteadyRepeatability`).

    >>> t = np.arange(6.0)
    >>> a = steady_state_errors(t, [1, 1, 1, 2, 2, 2], [1, 1.1, 0.9, 2, 2, 2], settle_s=1.0)
    >>> b = steady_state_errors(t, [1, 1, 1, 2, 2, 2], [1, 1.1, 1.1, 2, 2.2, 2.2], settle_s=1.0)
    >>> rep = steady_repeatability([a, b])
    >>> rep.per_step.round(4).tolist(), round(rep.overall, 4)
    ([0.1, 0.1155], 0.1077)
    """
    _same_steps(results)
    n = len(results[0].steps)
    per_step = np.full(n, math.nan)
    for k in range(n if len(results) >= 2 else 0):
        e = np.concatenate([res.error[res.step == k] for res in results])
        if e.size >= 2:
            per_step[k] = float(np.std(e, ddof=1))
    phases_of = np.array([s.phase for s in results[0].steps])
    out = {}
    for ph in PHASES + ("all",):
        sel = np.ones(n, bool) if ph == "all" else phases_of == ph
        vals = per_step[sel & np.isfinite(per_step)]
        out[ph] = float(vals.mean()) if vals.size else math.nan
    return SteadyRepeatability(len(results), per_step, out)


def steady_state_summary(results) -> pd.DataFrame:
    """Per phase (and ``all``) over trials: the mean of the trials' mean absolute errors, its sd,
    min and max, the largest error of any trial and :func:`steady_repeatability`."""
    _same_steps(results)
    rep = steady_repeatability(results)
    rows = []
    for ph in PHASES + ("all",):
        means = np.array([res.phases[ph].mean_abs for res in results])
        maxes = np.array([res.phases[ph].max_abs for res in results])
        ok = np.isfinite(means)
        rows.append({"phase": ph, "trials": len(results),
                     "mean_abs_mm": float(means[ok].mean()) if ok.any() else math.nan,
                     "mean_abs_sd_mm": float(np.std(means[ok], ddof=1)) if ok.sum() >= 2
                     else math.nan,
                     "mean_abs_min_mm": float(means[ok].min()) if ok.any() else math.nan,
                     "mean_abs_max_mm": float(means[ok].max()) if ok.any() else math.nan,
                     "max_abs_mm": float(np.nanmax(maxes)) if np.isfinite(maxes).any()
                     else math.nan,
                     "repeatability_mm": rep.phases[ph]})
    return pd.DataFrame(rows).set_index("phase")
