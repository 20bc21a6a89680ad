"""Errors on the raw samples of a log, fit windows and held-out validation splits.

A fit runs on preprocessed rows, but a user sees how a model predicts the log as recorded:
:func:`score` runs it over the raw input from the first sample and returns its errors on the
scored samples, in physical units.

Examples
--------
>>> import numpy as np
>>> from softact.hysteresis.models import MPIModel, Scaling
>>> t = np.linspace(0.0, 4.0, 401)
>>> x = 0.1 - 0.1 * np.cos(np.pi * t)                   # 0 -> 0.2 -> 0 -> 0.2 -> 0 bar
>>> model = MPIModel(r=[0.0], w=[1.0], scaling=Scaling(0.0, 0.2, 0.0, 10.0))
>>> samples = RawSamples.from_log_arrays(t, x, 50 * x + 0.1, window=(1.0, None))
>>> s = score(model, samples)
>>> s.n, round(s.rmse, 6), round(s.max_abs, 6)
(301, 0.1, 0.1)
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from softact.identify.logs import MIN_ROWS, Log
from softact.identify.preprocess import noise_level

__all__ = ["RawSamples", "Score", "score", "window_mask", "turning_points", "validation_cut"]


def window_mask(t: np.ndarray, window: tuple[float | None, float | None] | None) -> np.ndarray:
    """Samples with ``fit_from <= t <= fit_to`` (either end ``None``: open).

    Examples
    --------
    >>> window_mask(np.arange(5.0), (1.0, 3.0)).tolist()
    [False, True, True, True, False]
    """
    t = np.asarray(t, dtype=float)
    keep = np.ones(t.size, dtype=bool)
    if window is None:
        return keep
    lo, hi = window
    if lo is not None:
        keep &= t >= lo
    if hi is not None:
        keep &= t <= hi
    return keep


@dataclass(frozen=True)
class RawSamples:
    """A log's raw samples from the first, the scored ones marked in ``mask``."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    mask: np.ndarray
    label: str = ""

    def __post_init__(self) -> None:
        if not (self.t.shape == self.x.shape == self.y.shape == self.mask.shape):
            raise ValueError("RawSamples: t, x, y and mask must have the same length")
        if not self.mask.any():
            raise ValueError(f"RawSamples{' ' + self.label if self.label else ''}: no sample "
                             f"is scored")

    @classmethod
    def from_log_arrays(cls, t, x, y, *, window=None, mask=None, label: str = ""
                        ) -> "RawSamples":
        """From arrays; ``window = (fit_from, fit_to)`` in seconds and/or a boolean ``mask``."""
        t, x, y = (np.ascontiguousarray(np.asarray(a, dtype=float)).ravel() for a in (t, x, y))
        keep = window_mask(t, window)
        if mask is not None:
            keep &= np.asarray(mask, dtype=bool)
        return cls(t, x, y, keep, label)

    @classmethod
    def from_log(cls, log: Log, *, window=None, mask=None, label: str = "") -> "RawSamples":
        """From a :class:`~softact.identify.logs.Log`."""
        return cls.from_log_arrays(log.t, log.x, log.y, window=window, mask=mask,
                                   label=label or log.source)

    @property
    def n(self) -> int:
        """Number of scored samples."""
        return int(self.mask.sum())

    @property
    def span_s(self) -> tuple[float, float]:
        """First and last scored time."""
        t = self.t[self.mask]
        return float(t[0]), float(t[-1])

    def fingerprint(self) -> str:
        """SHA-256 of the arrays."""
        digest = hashlib.sha256()
        for arr in (self.t, self.x, self.y, self.mask.astype(np.uint8)):
            digest.update(np.ascontiguousarray(arr).tobytes())
        return digest.hexdigest()

    def describe(self) -> dict:
        """JSON-ready summary."""
        lo, hi = self.span_s
        return {"label": self.label, "samples": self.n, "of": int(self.t.size),
                "from_s": lo, "to_s": hi}


@dataclass(frozen=True)
class Score:
    """Errors of a model on scored raw samples, in the output's physical units."""

    rmse: float
    max_abs: float
    n: int

    def to_dict(self) -> dict:
        return {"rmse": self.rmse, "max": self.max_abs, "samples": self.n}


def score(model, samples: RawSamples) -> Score:
    """Errors of ``model`` (``predict(x)`` or, a polynomial, ``model(x)``) over the scored
    samples, run from the demagnetised state at the first."""
    return _score_outputs(model.predict(samples.x)[0] if hasattr(model, "predict")
                          else model(samples.x), samples)


def _score_outputs(yhat, samples: RawSamples) -> Score:
    """:func:`score` from the outputs on every sample."""
    err = np.asarray(yhat, dtype=float)[samples.mask] - samples.y[samples.mask]
    if not np.isfinite(err).all():
        return Score(float("inf"), float("inf"), int(err.size))
    return Score(float(np.sqrt(np.mean(err * err))), float(np.max(np.abs(err))), int(err.size))


def turning_points(x, threshold: float | None = None) -> np.ndarray:
    """Indices of the input's reversals: extrema it leaves by more than ``threshold`` (default
    the larger of ten times its noise and 2 % of its range), the last open excursion aside."""
    x = np.asarray(x, dtype=float)
    if x.size < 3:
        return np.zeros(0, dtype=np.int64)
    if threshold is None:
        threshold = max(10.0 * noise_level(x), 0.02 * float(np.ptp(x)))
    out = []
    k_max = k_min = 0
    direction = 0
    for k in range(1, x.size):
        if x[k] > x[k_max]:
            k_max = k
        if x[k] < x[k_min]:
            k_min = k
        if direction >= 0 and x[k_max] - x[k] > threshold and (direction == 1 or k_max > k_min
                                                                 or x[k_max] - x[0] > threshold):
            out.append(k_max)
            direction, k_min = -1, k
        elif direction <= 0 and x[k] - x[k_min] > threshold and (direction == -1
                                                                   or k_min > k_max
                                                                   or x[0] - x[k_min] > threshold):
            out.append(k_min)
            direction, k_max = 1, k
    return np.asarray(out, dtype=np.int64)


def validation_cut(t, x, fraction: float, *, start: float | None = None) -> float:
    """Time to split off the last ``fraction`` of a log (after ``start``) for validation: the
    nearest turning point with :data:`~softact.identify.logs.MIN_ROWS` samples either side."""
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"--validate-last: expected a fraction in (0, 1), got {fraction!r}")
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    lo = t[0] if start is None else max(float(start), float(t[0]))
    target = t[-1] - fraction * (t[-1] - lo)
    turns = turning_points(x)
    ok = [k for k in turns if t[k] > lo and np.count_nonzero((t >= lo) & (t < t[k])) >= MIN_ROWS
          and np.count_nonzero(t >= t[k]) >= MIN_ROWS]
    if not ok:
        raise ValueError(f"--validate-last {fraction:g}: the input has no turning point with "
                         f"{MIN_ROWS} samples or more on either side ({turns.size} turning points "
                         f"in all); give a second log with --validate LOG, or split the log "
                         f"yourself with --fit-to")
    best = min(ok, key=lambda k: abs(t[k] - target))
    return float(t[best])
