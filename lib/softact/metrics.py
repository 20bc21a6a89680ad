"""Performance metrics: step responses, pose error, repeatability, and seed 002's own checks.

Sections of this module (each a set of pure functions over numpy arrays plus a small result):

1. Set-point segments: :func:`plateaus` splits a piecewise-constant set-point into segments and
   :func:`tail_mean` averages a response over the end of one; the step metrics and any per-step
   steady-state statistics build on them.
2. Step-response metrics (:func:`step_metrics`): rise time (10-90 %), settling time (2 % band),
   overshoot, steady-state error, ISE, IAE and total variation of the command. They are measured
   from the value before the step (responses need not start at 0), optionally on a smoothed copy
   (noisy responses), and a response that never reaches 90 % or never settles gets NaN and a
   flag instead of an exception. On clean responses from 0 they agree with python-control's
   ``step_info`` to within one sample (``step_info`` does not interpolate).
3. Pose error and repeatability (seed 002 Eq. 18-20): :func:`pose_error`, :func:`repeatability`,
   :func:`sigma_interval` (chi-square confidence interval of a standard deviation).
4. Reproduction checks (:class:`Check`, :func:`seed002_checks`): seed 002's printed numbers
   against its own formulas, as data rows for a reproduction report.

Examples
--------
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
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from softact import paths

__all__ = [
    "Plateau",
    "plateaus",
    "tail_mean",
    "StepMetrics",
    "step_metrics",
    "pose_error",
    "Repeatability",
    "repeatability",
    "sigma_interval",
    "Check",
    "seed002_checks",
]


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


# ---------------------------------------------------------------------------------------------
# 1. set-point segments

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
    """Split a piecewise-constant set-point into its constant segments.

    ``previous`` is the value of the segment before (the segment's own value for the first).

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


# ---------------------------------------------------------------------------------------------
# 2. step-response metrics

@dataclass(frozen=True)
class StepMetrics:
    """Step-response metrics (:func:`step_metrics`); times from the step instant.

    ``reached_90`` is False (and ``rise_time_s`` NaN) when the response never reaches 90 % of
    the step; ``settled`` is False (``settling_time_s`` NaN) when it is outside the band at the
    end of the window. ``steady_state_error`` is ``target - tail mean`` (signed);
    ``total_variation`` is NaN when no command was given.
    """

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


def step_metrics(t, y, target: float, *, t_step: float | None = None, t_end: float | None = None,
                 y0: float | None = None, u=None, reference: str = "target",
                 settle_band: float = 0.02, rise_limits: tuple[float, float] = (0.1, 0.9),
                 tail_s: float | None = None, smooth: int = 1) -> StepMetrics:
    """Metrics of a step from ``y0`` to ``target`` at ``t_step``.

    Parameters
    ----------
    t, y : array_like
        Sample times (s, increasing) and response.
    target : float
        Set-point after the step.
    t_step, t_end : float, optional
        Analysis window ``[t_step, t_end]``; default the whole record.
    y0 : float, optional
        Value before the step; default the mean of the samples before ``t_step`` (if any), else
        the first sample of the window.
    u : array_like, optional
        Command samples aligned with ``t``, for the total variation ``sum |u[k+1] - u[k]|``.
    reference : {"target", "final"}
        Value the band, overshoot and 90 % refer to: the set-point, or the response's own tail
        mean (python-control's ``step_info`` convention).
    settle_band : float
        Half-width of the settling band as a fraction of the step size.
    rise_limits : (float, float)
        Fractions of the step defining the rise time.
    tail_s : float, optional
        Length of the window end averaged for the final value; default 10 % of the window.
    smooth : int
        Centred moving-average length (samples, odd) applied before the timing metrics and the
        overshoot, for noisy responses; ISE and IAE always use the raw response.

    Returns
    -------
    StepMetrics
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
    lo_lim, hi_lim = rise_limits
    up90 = _crossings_up(yn, hi_lim)
    if yn[0] >= hi_lim:
        t90 = float(tw[0])
    elif up90.size:
        t90 = _interp_cross(tw, yn, int(up90[0]), hi_lim)
    else:
        t90 = math.nan
    reached = not math.isnan(t90)
    if reached:
        below = np.flatnonzero((yn < lo_lim) & (tw < t90))
        if below.size == 0:
            t10 = float(tw[0])
        else:
            i = int(below[-1])
            t10 = _interp_cross(tw, yn, i, lo_lim) if i + 1 < tw.size else float(tw[i])
        rise = t90 - t10
    else:
        t10, rise = math.nan, math.nan
    err = np.abs(ys - final)
    band = settle_band * abs(amp)
    outside = np.flatnonzero(err > band)
    if outside.size == 0:
        settling, settled = 0.0, True
    elif outside[-1] == tw.size - 1:
        settling, settled = math.nan, False
    else:
        i = int(outside[-1])
        # interpolate the last entry into the band
        a, b = err[i] - band, err[i + 1] - band
        frac = a / (a - b) if a != b else 1.0
        settling, settled = float(tw[i] + frac * (tw[i + 1] - tw[i]) - t_step), True
    peak = float(ys[np.argmax(sgn * ys)])
    overshoot = max(0.0, sgn * (peak - final)) / abs(amp) * 100.0
    e = float(target) - yw
    ise = float(np.trapezoid(e**2, tw))
    iae = float(np.trapezoid(np.abs(e), tw))
    if u is not None:
        u = np.asarray(u, dtype=float)
        if u.shape != t.shape:
            raise ValueError(f"u must match t in shape, got {u.shape} and {t.shape}")
        tv = float(np.sum(np.abs(np.diff(u[win]))))
    else:
        tv = math.nan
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


# ---------------------------------------------------------------------------------------------
# 3. pose error and repeatability (seed 002 Eq. 18-20)

def pose_error(x_exp, y_exp, x_sim, y_sim) -> np.ndarray:
    """Relative tip-position error E (%) of seed 002 Eq. 18.

    ``E = ||(x_sim, y_sim) - (x_exp, y_exp)|| / ||(x_exp, y_exp)|| * 100``

    >>> pose_error([16.57], [0.12], [17.1], [0.12]).round(2)
    array([3.2])
    """
    xe, ye, xs, ys = (np.asarray(v, dtype=float) for v in (x_exp, y_exp, x_sim, y_sim))
    norm = np.hypot(xe, ye)
    if np.any(norm == 0):
        raise ValueError("experimental tip at the origin: E is undefined")
    return np.hypot(xs - xe, ys - ye) / norm * 100.0


def sigma_interval(sigma, n: int, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """Chi-square confidence interval of a standard deviation from ``n`` samples.

    ``sigma_low = s sqrt(nu / chi2_{(1+c)/2, nu})``, ``sigma_high = s sqrt(nu / chi2_{(1-c)/2, nu})``
    with ``nu = n - 1`` (seed 002 Section 6.3).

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
    hi_q = stats.chi2.ppf(0.5 + confidence / 2, nu)
    lo_q = stats.chi2.ppf(0.5 - confidence / 2, nu)
    return s * np.sqrt(nu / hi_q), s * np.sqrt(nu / lo_q)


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


# ---------------------------------------------------------------------------------------------
# 4. reproduction checks

@dataclass(frozen=True)
class Check:
    """One printed number against its recomputation.

    ``verdict`` is one of ``"agrees"`` (equal at the printed precision), ``"agrees within input
    rounding"`` (equal for some inputs within their printed precision), ``"disagrees"``,
    ``"inconsistent"`` (contradicts another statement or a physical bound) or ``"implausible"``.
    ``paper`` and ``recomputed`` are numbers, or labels for rule tables; where the paper prints
    no number (an implausibility check) ``paper`` says what it states instead.
    """

    source: str
    quantity: str
    paper: float | str
    recomputed: float | str
    verdict: str
    note: str = ""


def _decimals(text: str) -> int:
    text = text.strip().lstrip("+-−±")
    return len(text.split(".")[1]) if "." in text else 0


def _rounds_to(value: float, printed: str) -> bool:
    half = 0.5 * 10.0 ** -_decimals(printed)
    return abs(value - float(printed.replace("−", "-").lstrip("±"))) <= half * (1 + 1e-9)


def _read_strings(name: str, folder: Path | None) -> pd.DataFrame:
    path = (Path(folder) if folder is not None else paths.paper_dir()) / f"{name}.csv"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such table")
    frame = pd.read_csv(path, comment="#", dtype=str)
    if frame.empty:
        raise ValueError(f"{path}: no rows")
    return frame


def _pose_checks(t8: pd.DataFrame) -> list[Check]:
    cols = ["x_exp_mm", "y_exp_mm", "x_sim_mm", "y_sim_mm"]
    rows = []
    values = t8[cols].astype(float).to_numpy()
    e = pose_error(*values.T)
    corners = np.array(np.meshgrid(*[[-1, 1]] * 4, indexing="ij")).reshape(4, -1).T
    for k in range(len(t8)):
        printed = t8["E_pct"].iloc[k]
        half = np.array([0.5 * 10.0 ** -_decimals(t8[c].iloc[k]) for c in cols])
        box = values[k] + corners * half
        e_box = pose_error(*box.T)
        label = "/".join(t8[c].iloc[k] for c in ("p_A_kPa", "p_B_kPa", "p_C_kPa"))
        p = float(printed)
        h = 0.5 * 10.0 ** -_decimals(printed)
        if _rounds_to(e[k], printed):
            verdict = "agrees"
        elif e_box.min() <= p + h and e_box.max() >= p - h:
            verdict = "agrees within input rounding"
        else:
            verdict = "disagrees"
        rows.append(Check(f"seed 002 Table 8, row {k + 1} (p_A/p_B/p_C = {label} kPa)",
                          "error E of Eq. 18 (%)", p, float(e[k]), verdict,
                          f"E over the coordinates' rounding box: {e_box.min():.3f}-{e_box.max():.3f} %"))
    rows.append(Check("seed 002 Section 6.2", "mean E over the 24 points of Table 8 (%)", 3.2,
                      float(e.mean()),
                      "agrees" if _rounds_to(float(e.mean()), "3.2") else "disagrees",
                      f"mean of the printed column: {t8['E_pct'].astype(float).mean():.3f} %"))
    return rows


def _sigma_checks(t9: pd.DataFrame, n: int = 30) -> list[Check]:
    rows = []
    for k in range(len(t9)):
        s_txt = t9["sigma_tip_mm"].iloc[k]
        s = float(s_txt)
        h = 0.5 * 10.0 ** -_decimals(s_txt)
        p = t9["p_kPa"].iloc[k]
        lo, hi = (float(v) for v in sigma_interval(s, n))
        lo_rng = [float(v) for v in sigma_interval(np.array([s - h, s + h]), n)[0]]
        hi_rng = [float(v) for v in sigma_interval(np.array([s - h, s + h]), n)[1]]
        for quantity, col, value, rng in (
                ("+-3 sigma band (mm)", "band_3sigma_mm", 3 * s, [3 * (s - h), 3 * (s + h)]),
                ("95 % CI lower bound of sigma (mm)", "ci95_low_mm", lo, lo_rng),
                ("95 % CI upper bound of sigma (mm)", "ci95_high_mm", hi, hi_rng)):
            printed = t9[col].iloc[k]
            ph = 0.5 * 10.0 ** -_decimals(printed)
            pv = float(printed)
            if _rounds_to(value, printed):
                verdict = "agrees"
            elif rng[0] <= pv + ph and rng[1] >= pv - ph:
                verdict = "agrees within input rounding"
            else:
                verdict = "disagrees"
            rows.append(Check(f"seed 002 Table 9, {p} kPa", quantity, pv, value, verdict,
                              f"chi-square, nu = {n - 1}; sigma in [{s - h:.3f}, {s + h:.3f}] gives "
                              f"{rng[0]:.4f}-{rng[1]:.4f}"))
        # Fig. 32 / text: "no whisker or outlier exceeds 1 mm"; e_i >= 0 (Eq. 19, a norm).
        # Values in [0, 1] have sample sigma <= 0.5 sqrt(n / (n - 1)) (Popoviciu's inequality).
        bound = 0.5 * math.sqrt(n / (n - 1))
        rows.append(Check(f"seed 002 Table 9 vs Fig. 32, {p} kPa",
                          "sigma_tip allowed by errors within [0, 1] mm (mm)", s, bound,
                          "agrees" if s <= bound else "inconsistent",
                          "Eq. 19 errors are Euclidean norms (>= 0) and the text says none exceeds "
                          "1 mm; such samples cannot have a standard deviation above this bound"))
    return rows


def _table7_checks(t7: pd.DataFrame, step_kpa: float = 60.0, half_period_s: float = 10.0) -> list[Check]:
    num = t7.set_index("controller").astype(float)
    pid, fz = num.iloc[0], num.iloc[1]
    rows = []
    claims = (("t_s_s", "settling time reduction (%)", 22.0),
              ("e_ss_kPa", "steady-state error reduction (%)", 40.0),
              ("ISE_kPa2_s", "ISE reduction (%)", 74.0),
              ("IAE_kPa_s", "IAE reduction ('halves', %)", 50.0),
              ("TV_kPa", "TV reduction (%)", 45.0))
    for col, quantity, claimed in claims:
        red = (pid[col] - fz[col]) / pid[col] * 100.0
        verdict = "agrees" if abs(red - claimed) <= (5.0 if col == "e_ss_kPa" or col == "IAE_kPa_s"
                                                     else 1.0) else "disagrees"
        rows.append(Check("seed 002 Section 5.4 vs Table 7", quantity, claimed, float(red), verdict,
                          "text says 'roughly' / 'halves'" if col in ("e_ss_kPa", "IAE_kPa_s") else ""))
    rows.append(Check("seed 002 Section 5.4 vs Table 7", "fuzzy PID overshoot below 2 % (%)", 2.0,
                      float(fz["M_p_pct"]), "agrees" if fz["M_p_pct"] < 2.0 else "disagrees"))
    for name, r in (("conventional PID", pid), ("fuzzy PID", fz)):
        # between the 10 % and 90 % crossings the error exceeds 10 % of the step
        bound = (0.1 * step_kpa) ** 2 * r["t_r_s"]
        rows.append(Check(f"seed 002 Table 7, {name}", "ISE lower bound from the rise time (kPa^2 s)",
                          float(r["ISE_kPa2_s"]), float(bound),
                          "agrees" if r["ISE_kPa2_s"] >= bound else "inconsistent",
                          f"error >= {0.1 * step_kpa:.0f} kPa for at least t_r on a {step_kpa:.0f} kPa step"))
        window = r["IAE_kPa_s"] ** 2 / r["ISE_kPa2_s"]
        rows.append(Check(f"seed 002 Table 7, {name}",
                          "shortest integration window allowed by IAE^2 <= ISE * T (s)",
                          half_period_s, float(window),
                          "agrees" if window <= half_period_s else "inconsistent",
                          "Cauchy-Schwarz; the 20 <-> 80 kPa square wave holds each level for 10 s"))
    return rows


def _volume_check(t7: pd.DataFrame, accumulator_ml: float, chamber_ml: float,
                  folder: Path | None) -> Check:
    from softact.plants import MicroPump   # local: metrics stays importable without the plant

    pump = MicroPump.seed002(None if folder is None else folder / "seed002_table3.csv")
    p = np.linspace(26.0, 74.0, 481)       # 10 % -> 90 % of the 20 -> 80 kPa step
    q = np.array([pump.flow(v, 100.0) for v in p]) * 1000.0 / 60.0   # mL/s of free air
    seconds_per_ml = np.trapezoid(1.0 / (101.325 * q), p)             # dt = V dp / (p_atm Q)
    t_r = float(t7["t_r_s"].astype(float).max())   # the more lenient of the two
    v_max = t_r / seconds_per_ml
    total = accumulator_ml + chamber_ml
    return Check("seed 002 Table 7 vs Table 2-3", "largest volume the pump can fill 26 -> 74 kPa "
                 f"in t_r = {t_r} s (mL)", total, float(v_max),
                 "agrees" if v_max >= total else "inconsistent",
                 "paper value: 300 mL accumulator + chamber; recomputed: full-PWM flow of Table 3, "
                 "isothermal filling")


def _table1_checks(t1: pd.DataFrame) -> list[Check]:
    from softact.materials.yeoh import yeoh_stress

    c = t1[["c10_MPa", "c20_MPa"]].astype(float).to_numpy()[0]
    s62 = float(yeoh_stress(6.2, c))
    s2 = float(yeoh_stress(2.0, c))
    return [
        Check("seed 002 Table 1", "uniaxial nominal stress at the ultimate stretch 6.2 (MPa)",
              "Shore 00-20 silicone (breaks near 1.1 MPa)", s62, "implausible",
              "Shore 00-20 platinum silicones break near 1.1 MPa (e.g. Ecoflex 00-20 data sheet: "
              "tensile strength ~1.1 MPa, 100 % modulus ~0.055 MPa, elongation ~845 %); "
              "Table 1 predicts ~10x the breaking stress"),
        Check("seed 002 Table 1", "uniaxial nominal stress at 100 % strain (MPa)",
              "Shore 00-20 silicone (about 0.055 MPa)", s2, "implausible", "Shore 00-20 100 % modulus ~0.055 MPa; C10 = 0.886 MPa (mu = 1.77 MPa) "
              "is a Shore A 60-70 rubber"),
        Check("seed 002 Section 3.1", "strain at the ultimate stretch 6.2 (%)", 420.0,
              (6.2 - 1.0) * 100.0, "disagrees", "strain = stretch - 1"),
    ]


def _rule_centres(name: str, folder: Path | None) -> np.ndarray:
    """A seed 002 rule table as the centres of its output sets (rows e, columns ec, NB..PB)."""
    from softact.control.fuzzy import FIVE_TERMS, term_centres

    table = _read_strings(name, folder).set_index("e")
    centre = dict(zip(FIVE_TERMS, term_centres(len(FIVE_TERMS))))
    return np.array([[centre[table.loc[e, f"ec_{c}"].strip()] for c in FIVE_TERMS]
                     for e in FIVE_TERMS])


def _heuristic_checks(folder: Path | None) -> list[Check]:
    """Section 5.3 (3): "Their design follows the Mac Vicar-Whelan heuristics" against the tables.

    A rule that depends on ``|e|`` gives the same sign of change for a large negative error
    (row NB) and a large positive one (row PB). Tables 4 and 5 are antisymmetric instead,
    ``T(-e, -ec) = -T(e, ec)``: they act on the sign of the error, not on its size.
    """
    from softact.control.fuzzy import FIVE_TERMS

    kp, ki, kd = (_rule_centres(f"seed002_table{n}", folder) for n in (4, 5, 6))

    def antisymmetric(t):
        return int((t == -t[::-1, ::-1]).sum())

    def signs(row):
        return f"{int((row > 0).sum())} raised, {int((row < 0).sum())} lowered"

    def direction(row):
        m = row.mean()
        return "raises" if m > 0 else "lowers" if m < 0 else "leaves on average"

    def where(t, value):
        return ", ".join(f"e = {FIVE_TERMS[i]}: {int((t[i] == value).sum())}"
                         for i in range(t.shape[0]) if (t[i] == value).any())

    large = [0, 4]                                    # rows e = NB and e = PB
    rows = []
    kp_ok = bool((kp[large] >= 0).all() and (kp[large].mean(axis=1) > 0).all())   # never lowered
    rows.append(Check(
        "seed 002 Section 5.3 (3) vs Table 4", "dKp where |e| is large (rows e = NB, PB)",
        "'increase k_p when |e| is large'",
        f"e = NB: {signs(kp[0])}, mean {kp[0].mean():+.2f}; e = PB: {signs(kp[4])}, mean "
        f"{kp[4].mean():+.2f}", "agrees" if kp_ok else "inconsistent",
        f"Table 4 is antisymmetric, dKp(-e, -ec) = -dKp(e, ec), in {antisymmetric(kp)} of 25 "
        f"cells: it {direction(kp[0])} K_p for a large negative error and {direction(kp[4])} it "
        f"for a large positive one; over both large-|e| rows the mean change is "
        f"{kp[large].mean():+.2f} (set centres NB..PB = -1..1)"))
    ki_ok = bool((ki[large] <= 0).all())
    rows.append(Check(
        "seed 002 Section 5.3 (3) vs Table 5", "dKi > 0 where |e| is large (rows e = NB, PB)",
        "'add k_i only when |e| is small to prevent wind-up'",
        f"e = NB: {signs(ki[0])}; e = PB: {signs(ki[4])}; e = ZO: {signs(ki[2])}",
        "agrees" if ki_ok else "inconsistent",
        f"Table 5 is antisymmetric in {antisymmetric(ki)} of 25 cells: K_i is added in "
        f"{int((ki[large] > 0).sum())} of the 10 large-|e| cells; its largest increases (PB) "
        f"lie at {where(ki, 1.0)}"))
    steep, flat = [0, 4], [1, 2, 3]                   # columns ec = NB, PB and ec = NS..PS
    kd_ok = bool((kd[:, steep] >= 0).all()) and kd[:, steep].mean() > kd[:, flat].mean()
    rows.append(Check(
        "seed 002 Section 5.3 (3) vs Table 6",
        "dKd where the error slope is steep (columns ec = NB, PB)",
        "'raise k_d when the error slope is steep to improve phase lead'",
        f"ec = NB or PB: {signs(kd[:, steep].ravel())}, mean {kd[:, steep].mean():+.2f}; "
        f"ec = NS..PS: mean {kd[:, flat].mean():+.2f}", "agrees" if kd_ok else "inconsistent",
        f"steep-slope cells lowering K_d: {int((kd[:, steep] < 0).sum())} of 10"))
    return rows


def _rule_checks(folder: Path | None) -> list[Check]:
    from softact.control.fuzzy import FIVE_TERMS

    claimed = {"4": "PS", "5": "NB", "6": "PB"}
    rows = []
    for n, label in claimed.items():
        table = _read_strings(f"seed002_table{n}", folder).set_index("e")
        got = table.loc["PB", "ec_NB"]
        rows.append(Check(f"seed 002 Section 5.3 (4) vs Table {n}",
                          f"output set at e = PB, ec = NB ({'dkp dki dkd'.split()[int(n) - 4]})",
                          label, got, "agrees" if got == label else "disagrees",
                          f"rows e and columns ec ordered {', '.join(FIVE_TERMS)}"))
    return rows


def seed002_checks(folder: str | Path | None = None, accumulator_ml: float = 300.0,
                   chamber_ml: float = 4.04) -> pd.DataFrame:
    """Seed 002's printed numbers recomputed from its own formulas and tables.

    Rows (:class:`Check` fields): Table 8's E (Eq. 18) per row and its mean; Table 9's +-3 sigma
    and chi-square intervals and the Fig. 32 bound on sigma; Table 7 against the text's
    percentages, an ISE lower bound, the Cauchy-Schwarz window and the pump's filling time;
    Table 1's stresses at stretch 2 and 6.2 and the quoted strain limit; the rule example of
    Section 5.3 against Tables 4-6, and the three design heuristics Section 5.3 says Tables 4-6
    follow. Filter ``verdict != "agrees"`` for the disagreements.

    Parameters
    ----------
    folder : path, optional
        Folder of the ``seed002_table*.csv`` files (default ``data/paper/``).
    accumulator_ml, chamber_ml : float
        Volumes assumed by the filling-time check.
    """
    folder = Path(folder) if folder is not None else None
    checks = (_pose_checks(_read_strings("seed002_table8", folder))
              + _sigma_checks(_read_strings("seed002_table9", folder))
              + _table7_checks(_read_strings("seed002_table7", folder))
              + [_volume_check(_read_strings("seed002_table7", folder), accumulator_ml, chamber_ml,
                               folder)]
              + _table1_checks(_read_strings("seed002_table1", folder))
              + _rule_checks(folder)
              + _heuristic_checks(folder))
    return pd.DataFrame([asdict(c) for c in checks])


# ---------------------------------------------------------------------------------------------
# 5. seed 000 steady-state errors of a position controller on a step trajectory
#
# Seed 000 (III-B, III-C) reports, for an up-down step trajectory, the steady-state absolute
# position error with the transients excluded, split into the inflation and the deflation phase:
# mean and maximum per phase, the improvement of one controller over another "computed from the
# ratio of mean absolute errors", and, across repeated trials, the "mean steady-state standard
# deviation" as repeatability. The functions below compute exactly these from the logged target
# and measured position; they know nothing of the plant.

__all__ += [
    "PHASES",
    "step_phases",
    "SteadyStep",
    "PhaseErrors",
    "SteadyStateErrors",
    "steady_state_errors",
    "improvement_pct",
    "SteadyRepeatability",
    "steady_repeatability",
    "steady_state_summary",
]

#: The phases of an up-down step trajectory.
PHASES = ("inflation", "deflation")


def step_phases(targets, first: str = "inflation") -> np.ndarray:
    """Phase of every step of a step trajectory from the direction of its set-point change.

    A step above the previous one is ``"inflation"``, below it ``"deflation"``; a step equal to
    the previous one keeps its phase; the first step gets ``first`` (seed 000's trajectories
    start at the bottom of the inflation, 3.5 mm).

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
    """Steady-state statistics of one step (errors are measured minus target).

    ``n`` samples lie in the steady-state window; ``mean_abs``/``max_abs`` are the mean and
    maximum absolute error over them, ``mean_error`` the signed mean (positive: overshoot) and
    ``std`` their sample standard deviation (``ddof=1``; NaN for fewer than 2 samples), the
    scatter of the measured position while the target is held.
    """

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
    """One phase's steady-state errors, over the steady-state samples of all its steps.

    ``mean_abs`` and ``max_abs`` pool the samples of the phase's steps (steps with equal sample
    counts make ``mean_abs`` the mean of the step means); ``mean_std`` is the mean of the steps'
    standard deviations (steps with fewer than 2 samples left out).
    """

    phase: str
    n_steps: int
    n_samples: int
    mean_abs: float
    max_abs: float
    mean_std: float


@dataclass(frozen=True)
class SteadyStateErrors:
    """Steady-state errors of one trial: per step, per phase and the samples used.

    Attributes
    ----------
    steps : tuple of SteadyStep
    phases : dict of str -> PhaseErrors
        ``"inflation"``, ``"deflation"`` and ``"all"`` (both phases together).
    t, error, step : ndarray
        The steady-state samples: time, signed error (measured - target) and step index.
    settle_s : float
        Seconds excluded after every set-point change.
    window_s : float or None
        Length of the steady-state window at the end of each step (``None``: all of the step
        after ``settle_s``).
    """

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
    """Steady-state absolute position errors of a step trajectory (seed 000 Fig. 7 and 9).

    The target is split into its constant steps (:func:`plateaus`). In each step the samples
    from ``settle_s`` after the set-point change to the end of the step (or only the last
    ``window_s`` seconds of it) are the steady state; missing measurements (NaN, e.g. camera
    frames lost) are left out. Steps get their phase from :func:`step_phases`.

    Parameters
    ----------
    t : array_like
        Sample times (s), strictly increasing.
    target, measured : array_like
        Desired and measured position per sample (mm); ``measured`` may hold NaN.
    settle_s : float
        Transient excluded after each set-point change (s).
    window_s : float, optional
        Only the last ``window_s`` seconds of each step count.
    phases : sequence of str, optional
        Phase per step, overriding :func:`step_phases`.
    first : str
        Phase of the first step for :func:`step_phases`.

    Returns
    -------
    SteadyStateErrors

    Examples
    --------
    >>> t = np.arange(8.0)                       # two 4 s steps, 1 Hz
    >>> target = [1, 1, 1, 1, 2, 2, 2, 2]
    >>> measured = [0, 0.5, 0.8, 1.2, 1, 2.5, 2.5, 1.9]
    >>> ss = steady_state_errors(t, target, measured, settle_s=2.0)
    >>> [(s.phase, s.n, round(s.mean_abs, 3), round(s.max_abs, 3)) for s in ss.steps]
    [('inflation', 2, 0.2, 0.2), ('inflation', 2, 0.3, 0.5)]
    >>> round(ss.phases["inflation"].mean_abs, 3), ss.phases["deflation"].n_steps
    (0.25, 0)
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


def improvement_pct(reference: float, improved: float) -> float:
    """Seed 000's improvement: ``100 (1 - improved / reference)`` from two mean absolute errors.

    >>> round(improvement_pct(2.79, 0.807), 1)
    71.1
    """
    if not (math.isfinite(reference) and reference > 0 and math.isfinite(improved)):
        raise ValueError(f"improvement_pct: expected a positive reference and a finite value, "
                         f"got {reference!r} and {improved!r}")
    return 100.0 * (1.0 - improved / reference)


@dataclass(frozen=True)
class SteadyRepeatability:
    """Mean steady-state standard deviation across repeated trials.

    ``per_step`` is, for every step, the sample standard deviation (``ddof=1``) of the
    steady-state errors of that step pooled over all trials (the scatter of the held position
    within and between trials); ``phases`` maps ``"inflation"``, ``"deflation"`` and ``"all"``
    to the mean of ``per_step`` over the steps of the phase. With a single trial there is no
    repeatability: every value is NaN.
    """

    n_trials: int
    per_step: np.ndarray
    phases: dict

    @property
    def overall(self) -> float:
        """The mean over all steps (seed 000's "overall mean steady-state standard deviation")."""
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
    """Repeatability over trials of the same trajectory: mean steady-state standard deviation.

    Parameters
    ----------
    results : sequence of SteadyStateErrors
        One per trial, all with the same steps (targets and phases).

    Examples
    --------
    >>> t = np.arange(6.0)
    >>> a = steady_state_errors(t, [1, 1, 1, 2, 2, 2], [1, 1.1, 0.9, 2, 2, 2], settle_s=1.0)
    >>> b = steady_state_errors(t, [1, 1, 1, 2, 2, 2], [1, 1.1, 1.1, 2, 2.2, 2.2], settle_s=1.0)
    >>> rep = steady_repeatability([a, b])
    >>> rep.per_step.round(4).tolist(), round(rep.overall, 4)
    ([0.1, 0.1155], 0.1077)
    >>> steady_repeatability([a]).overall     # one trial: no repeatability
    nan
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
    """Per phase over trials: the mean absolute error and its spread, the maximum, repeatability.

    Rows ``inflation``, ``deflation``, ``all``; columns ``trials``, ``mean_abs_mm`` (mean over
    trials of each trial's mean absolute error), ``mean_abs_sd_mm`` (its standard deviation
    across trials, ``ddof=1``; NaN for one trial), ``mean_abs_min_mm``, ``mean_abs_max_mm``,
    ``max_abs_mm`` (largest absolute error of any trial) and ``repeatability_mm``
    (:func:`steady_repeatability`; NaN for one trial).
    """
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
