"""Preprocessing of hysteresis logs for identification (seed 000 II-D).

:func:`preprocess` runs transient exclusion, smoothing, resampling, input hold and min-max
normalisation (seed 000's defaults, for a dwell staircase); :func:`detect_excitation` recognises
continuous excitation, for which every raw sample is kept. Steady-state compression
(:func:`compress`) is exact: a rate-independent model has one output ``f_g`` on a run of ``n_g``
equal inputs, so ``sum_k (f_g - y_k)^2 = n_g (f_g - ybar_g)^2 + C_g`` and one row ``ybar_g``
weighted ``sqrt(n_g)`` has the same minimiser; ``C`` is :attr:`Compressed.offset`.

Examples
--------
>>> import numpy as np
>>> c = compress([0.0, 0.0, 0.5, 0.5, 0.5], [1.0, 3.0, 2.0, 2.0, 5.0])
>>> c.x.tolist(), c.y.tolist(), c.count.tolist(), float(c.offset)
([0.0, 0.5], [2.0, 3.0], [2, 3], 8.0)
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from softact.hysteresis.models import Scaling
from softact.identify.logs import (MIN_ROWS, Log, file_sha256, log_from_arrays, read_csv_text,
                                   read_log)

__all__ = [
    "EXCITATIONS", "Excitation", "detect_excitation", "PreprocessConfig", "Prepared", "preprocess",
    "transient_mask", "noise_level", "Compressed", "compress",
    # from softact.identify.logs, still importable from here
    "MIN_ROWS", "Log", "read_csv_text", "read_log", "log_from_arrays", "file_sha256",
]

#: values of ``--excitation`` (``excitation=``)
EXCITATIONS = ("auto", "staircase", "continuous")


def _mad_noise(signal: np.ndarray, order: int) -> float:
    """White-noise level from the MAD of the ``order``-th differences (1 or 2)."""
    d = np.diff(signal, order)
    if d.size == 0:
        return 0.0
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2.0 if order == 1 else 6.0))


def noise_level(signal) -> float:
    """Robust white-noise level, ``1.4826 MAD(diff(signal)) / sqrt(2)`` (steps hardly count).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> round(noise_level(np.repeat([0.0, 1.0], 500) + 0.1 * rng.standard_normal(1000)), 2)
    0.1
    """
    return _mad_noise(np.asarray(signal, dtype=np.float64), 1)


def _equal_runs(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and length of every run of equal consecutive values."""
    start = np.flatnonzero(np.concatenate([[True], values[1:] != values[:-1]]))
    return start, np.diff(np.concatenate([start, [values.size]]))


def _true_runs(flags: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and length of every run of ``True`` in a boolean array."""
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    return starts, np.flatnonzero(edges == -1) - starts


def _covered(n: int, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Samples inside at least one of the spans ``[starts[i], ends[i])``."""
    cover = np.zeros(n + 1, dtype=np.int64)
    np.add.at(cover, starts, 1)
    np.add.at(cover, ends, -1)
    return np.cumsum(cover[:-1]) > 0


@dataclass(frozen=True)
class Excitation:
    """What :func:`detect_excitation` found (``kind``), why, the dwells and the column used."""

    kind: str
    reason: str
    dwell_fraction: float
    n_dwells: int
    median_dwell_s: float
    source: str

    def to_dict(self) -> dict:
        """Plain JSON-ready values."""
        return asdict(self)


def _steady_windows(t: np.ndarray, x: np.ndarray, k: int, sigma: float) -> np.ndarray:
    """Per sample, whether the ``k`` samples ending there lie on a line within ``2 sigma`` and
    change by at most ``4 sigma``."""
    steady = np.zeros(x.size, dtype=bool)
    if x.size < k:
        return steady
    tt = t - t[0]
    c = [np.concatenate([[0.0], np.cumsum(a)]) for a in
         (np.ones_like(tt), tt, x, tt * tt, tt * x, x * x)]
    s0, s1, sx, s2, sxy, sxx = (a[k:] - a[:-k] for a in c)
    vt = s2 - s1 * s1 / s0
    cov = sxy - s1 * sx / s0
    vx = sxx - sx * sx / s0
    slope = np.where(vt > 0, cov / np.where(vt > 0, vt, 1.0), 0.0)
    resid = np.sqrt(np.maximum(vx - slope * cov, 0.0) / (k - 2))
    span = tt[k - 1:] - tt[: tt.size - k + 1]
    steady[k - 1:] = (resid <= 2.0 * sigma) & (np.abs(slope) * span <= 4.0 * sigma)
    return steady


def detect_excitation(log: Log, *, min_dwell_s: float = 1.0, min_fraction: float = 0.5,
                      min_dwells: int = 3) -> Excitation:
    """Tell a dwell staircase from continuous excitation (sine, modulated sine, random walk).

    A dwell (``min_dwell_s`` and 5 samples or more) is a run of equal commands or, without a
    command column, a window where the input is level within its noise. A staircase has
    ``min_fraction`` of its samples in ``min_dwells`` dwells or more.

    Examples
    --------
    >>> t = np.arange(600) / 10.0
    >>> stairs = log_from_arrays(t, np.repeat(np.arange(12) * 0.01, 50), t)
    >>> sine = log_from_arrays(t, 0.1 + 0.1 * np.sin(2 * np.pi * t / 8), t)
    >>> detect_excitation(stairs).kind, detect_excitation(sine).kind
    ('staircase', 'continuous')
    """
    t = log.t
    dt = float(np.median(np.diff(t)))
    if log.step is not None:
        source = log.step_col or "step"
        start, length = _equal_runs(log.step)
        ends = np.minimum(start + length, log.n - 1)
        duration = t[ends] - t[start]
        dwell = (duration >= min_dwell_s) & (length >= 5)
        covered = int(length[dwell].sum())
        evidence = (f"the command {source!r} is held for {float(np.median(duration)):.3g} s "
                    f"(median of {start.size} holds)")
        durations = duration[dwell]
    else:
        source = log.input_col
        k = max(5, int(round(min_dwell_s / dt)) + 1)
        sigma = max(_mad_noise(log.x, 2), 1e-9 * float(np.ptp(log.x)))
        steady = _steady_windows(t, log.x, k, sigma)
        _, lengths = _true_runs(steady)
        idx = np.flatnonzero(steady)  # each steady window covers the k samples ending there
        covered = int(_covered(log.n, idx - k + 1, idx + 1).sum())
        durations = (lengths + k - 2) * dt
        evidence = (f"the input {source!r} is steady within its noise ({sigma:.2g}) for "
                    f"{covered / log.n:.0%} of the samples")
    fraction = covered / log.n
    n_dwells = int(durations.size)
    median = float(np.median(durations)) if n_dwells else 0.0
    if fraction >= min_fraction and n_dwells >= min_dwells:
        kind = "staircase"
        reason = (f"dwell staircase: {evidence}; {n_dwells} dwells of >= {min_dwell_s:g} s "
                  f"(median {median:.3g} s) hold {fraction:.0%} of the samples")
    else:
        kind = "continuous"
        reason = (f"continuous excitation: {evidence}; dwells of >= {min_dwell_s:g} s hold "
                  f"{fraction:.0%} of the samples (a staircase needs {min_fraction:.0%} in "
                  f">= {min_dwells} dwells)")
    return Excitation(kind, reason, round(float(fraction), 6), n_dwells, median, source)


@dataclass(frozen=True)
class PreprocessConfig:
    """Settings of :func:`preprocess` (all recorded in a fitted model's provenance).

    Attributes
    ----------
    transient : {"settle", "variance", "none"}
        ``"settle"`` drops ``settle_s`` seconds after each step: a change of the command
        column, else a change of the input by more than ``step_min`` (default ``4 sqrt(2)``
        :func:`noise_level`) within ``window_s``, then also dropping ``window_s`` before it.
        ``"variance"`` keeps a sample when the standard deviations of input and output over the
        trailing ``window_s`` are below ``max_std_x``, ``max_std_y`` (default three times
        :func:`noise_level`).
    smooth, smooth_window : str, int
        Centred moving ``"mean"`` or ``"median"`` of an odd number of samples, per segment.
    rate_hz : float or None
        Resample every segment onto one uniform clock (``None``: keep the samples).
    hold_input : bool
        Hold the input of each segment at its raw mean, so that :func:`compress` collapses it.
    """

    transient: str = "settle"
    settle_s: float = 2.0
    step_min: float | None = None
    window_s: float = 1.0
    max_std_x: float | None = None
    max_std_y: float | None = None
    smooth: str = "mean"
    smooth_window: int = 5
    rate_hz: float | None = 7.5
    hold_input: bool = True
    min_segment: int = 3

    def __post_init__(self) -> None:
        if self.transient not in ("settle", "variance", "none"):
            raise ValueError(f"transient: expected 'settle', 'variance' or 'none', "
                             f"got {self.transient!r}")
        if self.smooth not in ("mean", "median", "none"):
            raise ValueError(f"smooth: expected 'mean', 'median' or 'none', got {self.smooth!r}")
        for name in ("settle_s", "step_min", "window_s"):
            value = getattr(self, name)
            if value is None and name == "step_min":
                continue
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: expected a finite value >= 0, got {value!r}")
        if self.smooth_window < 1 or self.smooth_window % 2 == 0:
            raise ValueError(f"smooth_window: expected an odd number >= 1, got "
                             f"{self.smooth_window!r}")
        if self.rate_hz is not None and not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"rate_hz: expected a positive rate or None, got {self.rate_hz!r}")
        if self.hold_input and self.transient == "none":
            raise ValueError("hold_input (the default; --no-hold turns it off) holds the input "
                             "at each steady segment's mean, and transient='none' (--transient "
                             "none) delimits no steady segments: add --no-hold (hold_input=False), "
                             "or use --excitation continuous for a log without dwells")
        if self.min_segment < 1:
            raise ValueError(f"min_segment: expected >= 1, got {self.min_segment!r}")

    @classmethod
    def staircase(cls, **changes) -> "PreprocessConfig":
        """Seed 000's preprocessing of a dwell staircase (the defaults)."""
        return cls(**changes)

    @classmethod
    def continuous(cls, **changes) -> "PreprocessConfig":
        """Every raw sample as it is, for continuous excitation."""
        base = {"transient": "none", "smooth": "none", "rate_hz": None, "hold_input": False}
        return cls(**{**base, **changes})

    @classmethod
    def for_excitation(cls, kind: str, **changes) -> "PreprocessConfig":
        """The preprocessing of ``"staircase"`` or ``"continuous"`` excitation."""
        if kind == "staircase":
            return cls.staircase(**changes)
        if kind == "continuous":
            return cls.continuous(**changes)
        raise ValueError(f"excitation: expected 'staircase' or 'continuous', got {kind!r}")

    @property
    def raw(self) -> bool:
        """Whether every raw sample is kept as it is."""
        return (self.transient == "none" and self.smooth == "none" and self.rate_hz is None
                and not self.hold_input)

    def flags(self) -> str:
        """The command-line flags that select these settings.

        Examples
        --------
        >>> PreprocessConfig().flags()
        '--transient settle --settle-s 2 --smooth mean --smooth-window 5 --rate-hz 7.5'
        """
        out = [f"--transient {self.transient}"]
        if self.transient == "settle":
            out.append(f"--settle-s {self.settle_s:g}")
            if self.step_min is not None:
                out.append(f"--step-min {self.step_min:g}")
        if self.transient == "variance" or (self.transient == "settle" and self.step_min is None
                                            and self.window_s != 1.0):
            out.append(f"--window-s {self.window_s:g}")
        out.append(f"--smooth {self.smooth}")
        if self.smooth != "none":
            out.append(f"--smooth-window {self.smooth_window}")
        out.append(f"--rate-hz {0 if self.rate_hz is None else self.rate_hz:g}")
        if not self.hold_input:
            out.append("--no-hold")
        return " ".join(out)

    def to_dict(self) -> dict:
        """Plain JSON-ready values."""
        return asdict(self)


def _rolling_std(values: np.ndarray, n: int) -> np.ndarray:
    """Trailing standard deviation over ``n`` samples (fewer at the start)."""
    c1 = np.concatenate([[0.0], np.cumsum(values)])
    c2 = np.concatenate([[0.0], np.cumsum(values * values)])
    idx = np.arange(values.size)
    lo = np.maximum(idx + 1 - n, 0)
    cnt = idx + 1 - lo
    mean = (c1[idx + 1] - c1[lo]) / cnt
    var = (c2[idx + 1] - c2[lo]) / cnt - mean * mean
    return np.sqrt(np.maximum(var, 0.0))


def _step_flags(log: Log, config: PreprocessConfig) -> np.ndarray:
    """``True`` at every sample where a step of the step signal is seen."""
    flags = np.zeros(log.n, dtype=bool)
    if log.step is not None:
        threshold = 0.0 if config.step_min is None else config.step_min
        flags[1:] = np.abs(np.diff(log.step)) > threshold
        return flags
    threshold = (4.0 * np.sqrt(2.0) * noise_level(log.x) if config.step_min is None
                 else config.step_min)
    lag = max(1, int(round(config.window_s / float(np.median(np.diff(log.t))))))
    before = np.concatenate([np.full(lag, log.x[0]), log.x[:-lag]])
    flags[1:] = (np.abs(log.x - before) > threshold)[1:]
    return flags


def transient_mask(log: Log, config: PreprocessConfig = PreprocessConfig()) -> np.ndarray:
    """The samples the transient test of ``config`` keeps.

    Examples
    --------
    >>> t = np.arange(20) * 0.5
    >>> x = np.repeat([0.0, 0.1], 10)
    >>> log = log_from_arrays(t, x, x * 100, step=x)   # x is also the command
    >>> transient_mask(log, PreprocessConfig(settle_s=1.0)).astype(int).tolist()
    [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1]
    """
    t = log.t
    if config.transient == "none":
        return np.ones(t.size, dtype=bool)
    if config.transient == "settle":
        jumps = np.flatnonzero(_step_flags(log, config))
        # t_step - back <= t_k < t_step + settle_s, back: where the input's change was seen
        back = 0.0 if log.step is not None else config.window_s
        return ~_covered(t.size, np.searchsorted(t, t[jumps] - back, side="left"),
                         np.searchsorted(t, t[jumps] + config.settle_s, side="left"))
    dt = float(np.median(np.diff(t)))
    n = max(2, int(round(config.window_s / dt)) + 1)
    thr_x = config.max_std_x if config.max_std_x is not None else 3.0 * noise_level(log.x)
    thr_y = config.max_std_y if config.max_std_y is not None else 3.0 * noise_level(log.y)
    keep = (_rolling_std(log.x, n) <= thr_x) & (_rolling_std(log.y, n) <= thr_y)
    keep[: n - 1] = False  # the first window is not full yet: no evidence of steadiness
    return keep


def _segments(keep: np.ndarray, log: Log, config: PreprocessConfig) -> np.ndarray:
    """Segment id per sample (-1 where dropped): contiguous kept runs, split at steps."""
    seg = np.full(keep.size, -1, dtype=np.int64)
    start = np.ones(keep.size, dtype=bool)
    start[1:] = ~keep[:-1]
    if config.transient == "settle":
        start |= _step_flags(log, config)
    start &= keep
    ids = np.cumsum(start) - 1
    seg[keep] = ids[keep]
    return seg


def _smooth(values: np.ndarray, window: int, method: str) -> np.ndarray:
    if method == "none" or window == 1 or values.size == 1:
        return values.copy()
    half = window // 2
    if method == "mean":
        c = np.concatenate([[0.0], np.cumsum(values)])
        idx = np.arange(values.size)
        lo = np.maximum(idx - half, 0)
        hi = np.minimum(idx + half + 1, values.size)
        return (c[hi] - c[lo]) / (hi - lo)
    return np.array([np.median(values[max(k - half, 0): k + half + 1])
                     for k in range(values.size)])


@dataclass(frozen=True)
class Prepared:
    """A preprocessed log: samples, their segment, the same min-max normalised (seed 000 Eq. 2),
    the raw samples ``kept``, the settings, the raw log and the excitation detected, if any."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    segment: np.ndarray
    xn: np.ndarray
    yn: np.ndarray
    scaling: Scaling
    kept: np.ndarray
    config: PreprocessConfig
    log: Log
    excitation: Excitation | None = None

    @property
    def n(self) -> int:
        """Number of processed samples."""
        return int(self.t.size)

    def provenance(self) -> dict:
        """Where the data came from and how it was processed."""
        return {"data_file": self.log.source, "data_sha256": self.log.sha256,
                "time_col": self.log.time_col, "input_col": self.log.input_col,
                "output_col": self.log.output_col, "step_col": self.log.step_col,
                "input_unit": self.log.input_unit.unit or None,
                "output_unit": self.log.output_unit.unit or None,
                "raw_rows": self.log.n, "rows": self.n, "preprocess": self.config.to_dict(),
                **({"excitation": self.excitation.to_dict()} if self.excitation else {})}


def _flat(values: np.ndarray) -> bool:
    """Constant up to rounding (smoothing a constant leaves last-bit differences)."""
    return bool(np.ptp(values) <= 1e-12 * max(1.0, float(np.max(np.abs(values)))))


def _advice(log: Log, config: PreprocessConfig) -> str:
    """The flags to use instead when ``config`` leaves too little of ``log``."""
    if config.raw:
        return "check the log"
    found = detect_excitation(log)
    if found.kind == "continuous":
        return (f"the log looks like {found.reason}; use --excitation continuous (every raw "
                f"sample: {PreprocessConfig.continuous().flags()})")
    if config.transient != "none":
        return (f"shorten --settle-s (now {config.settle_s:g}), use --transient variance or "
                f"--transient none --no-hold, or --excitation continuous")
    return "use --excitation continuous"


def preprocess(log: Log, config: PreprocessConfig | None = None, *,
               excitation: str = "auto") -> Prepared:
    """Transients out, smooth, resample, hold, normalise: seed 000 II-D as one function.

    Without ``config``, the preprocessing of ``excitation`` (``"auto"``: detected). Raises
    ValueError, naming the flags that fit, if fewer than :data:`MIN_ROWS` samples survive or
    the kept input is constant.

    Examples
    --------
    >>> t = np.arange(60) / 7.5
    >>> x = np.repeat([0.0, 0.1, 0.2, 0.1], 15)
    >>> prep = preprocess(log_from_arrays(t, x, 10 + 50 * x, step=x),
    ...                   PreprocessConfig(settle_s=0.5))
    >>> prep.n, sorted(set(prep.xn.round(3).tolist()))
    (48, [0.0, 0.5, 1.0])
    """
    if excitation not in EXCITATIONS:
        raise ValueError(f"excitation: expected one of {EXCITATIONS}, got {excitation!r}")
    found = None
    if config is None:
        if excitation == "auto":
            found = detect_excitation(log)
            excitation = found.kind
        config = PreprocessConfig.for_excitation(excitation)
    keep = transient_mask(log, config)
    seg = _segments(keep, log, config)
    counts = np.bincount(seg[seg >= 0]) if keep.any() else np.zeros(0, dtype=np.int64)
    short = np.flatnonzero(counts < config.min_segment)
    if short.size:
        keep &= ~np.isin(seg, short)
        seg = np.where(keep, seg, -1)
    parts = []
    for sid in np.unique(seg[seg >= 0]):
        idx = np.flatnonzero(seg == sid)
        ts = log.t[idx]
        level = float(log.x[idx].mean())
        xs = _smooth(log.x[idx], config.smooth_window, config.smooth)
        ys = _smooth(log.y[idx], config.smooth_window, config.smooth)
        if config.rate_hz is not None:
            k0 = np.ceil((ts[0] - log.t[0]) * config.rate_hz - 1e-9)
            k1 = np.floor((ts[-1] - log.t[0]) * config.rate_hz + 1e-9)
            grid = log.t[0] + np.arange(k0, k1 + 1) / config.rate_hz
            if grid.size == 0:
                continue
            xs, ys, ts = np.interp(grid, ts, xs), np.interp(grid, ts, ys), grid
        if config.hold_input:
            xs = np.full(xs.size, level)
        parts.append((ts, xs, ys, np.full(ts.size, len(parts), dtype=np.int64)))
    n_left = sum(p[0].size for p in parts)
    if n_left < MIN_ROWS:
        raise ValueError(f"{log.source}: only {n_left} samples left after transient exclusion "
                         f"(--transient {config.transient}), need at least {MIN_ROWS}; "
                         f"{_advice(log, config)}")
    t, x, y, segment = (np.concatenate(a) for a in zip(*parts))
    if _flat(x):
        raise ValueError(f"{log.source}: column {log.input_col!r} is constant over the "
                         f"{t.size} samples kept ({config.flags()}); a constant input cannot "
                         f"identify a model; {_advice(log, config)}")
    if _flat(y):
        raise ValueError(f"{log.source}: column {log.output_col!r} is constant over the "
                         f"{t.size} samples kept; nothing to identify")
    scaling = Scaling(float(x.min()), float(x.max()), float(y.min()), float(y.max()))
    return Prepared(t, x, y, segment, np.asarray(scaling.x_to_n(x), dtype=float),
                    np.asarray(scaling.y_to_n(y), dtype=float), scaling, keep, config, log,
                    found)


@dataclass(frozen=True)
class Compressed:
    """Steady-state compressed rows: per run of equal inputs the input, mean output, length,
    weight ``sqrt(count)`` and first index; the offset ``C`` and the uncompressed count."""

    x: np.ndarray
    y: np.ndarray
    count: np.ndarray
    weight: np.ndarray
    start: np.ndarray
    offset: float
    n_rows: int


def compress(x, y, count=None) -> Compressed:
    """Collapse runs of equal consecutive inputs into one row weighted by ``sqrt(count)``.

    ``count`` is each sample's multiplicity (default 1): a sample of count 0 still moves the
    model's state but is not scored.
    """
    x = np.asarray(x, dtype=np.float64).ravel()
    y = np.asarray(y, dtype=np.float64).ravel()
    if x.shape != y.shape or x.size == 0:
        raise ValueError(f"compress: x and y must be non-empty and of equal length, got "
                         f"{x.size} and {y.size}")
    for arr, name in ((x, "x"), (y, "y")):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise ValueError(f"compress: {name} has a non-finite value at index {bad[0]}")
    start, length = _equal_runs(x)
    if count is None:
        ybar = np.add.reduceat(y, start) / length
        offset = float(np.sum((y - np.repeat(ybar, length)) ** 2))
        return Compressed(x[start].copy(), ybar, length, np.sqrt(length.astype(np.float64)),
                          start, offset, int(x.size))
    c = np.asarray(count, dtype=np.int64).ravel()
    if c.shape != x.shape or (c < 0).any():
        raise ValueError("compress: count must hold one non-negative integer per sample")
    n = np.add.reduceat(c, start)
    sums = np.add.reduceat(c * y, start)
    ybar = np.where(n > 0, sums / np.maximum(n, 1), np.add.reduceat(y, start) / length)
    offset = float(np.sum(c * (y - np.repeat(ybar, length)) ** 2))
    return Compressed(x[start].copy(), ybar, n, np.sqrt(n.astype(np.float64)), start, offset,
                      int(x.size))
