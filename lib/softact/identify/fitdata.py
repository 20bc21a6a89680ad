"""The rows a fit runs on (:class:`FitData`): normalised, compressed, with the operators' history
before the fit window and the window's raw samples, which every fit is scored on."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace

import numpy as np

from softact.hysteresis import operators as ops
from softact.hysteresis.models import Scaling
from softact.identify.preprocess import Prepared, compress
from softact.identify.scoring import RawSamples, window_mask

__all__ = ["FitData"]


@dataclass(frozen=True)
class FitData:
    """Normalised rows to fit, optionally steady-state compressed.

    ``weight`` is ``sqrt(count)``, ``count`` the uncompressed rows behind each row, ``offset``
    the compression offset ``C``. ``history`` is the input before the first row (empty:
    demagnetised), ``raw`` the raw log with the window marked; ``rows_raw`` says the rows are
    the window's raw samples as recorded.

    Examples
    --------
    >>> data = FitData.from_arrays([0.0, 0.0, 0.0, 1.0], [0.1, 0.2, 0.3, 0.9])
    >>> data.x.tolist(), data.count.tolist(), data.n_rows, round(data.offset, 3)
    ([0.0, 1.0], [3, 1], 4, 0.02)
    """

    x: np.ndarray
    y: np.ndarray
    weight: np.ndarray
    count: np.ndarray
    offset: float
    scaling: Scaling
    provenance: dict = field(default_factory=dict)
    history: np.ndarray = field(default_factory=lambda: np.zeros(0))
    raw: RawSamples | None = None
    rows_raw: bool = False

    @property
    def n_rows(self) -> int:
        """Uncompressed number of scored rows ``N`` (the RMSE divides by it)."""
        return int(self.count.sum())

    def fingerprint(self) -> str:
        """SHA-256 of the rows, history, raw samples and scaling."""
        digest = hashlib.sha256()
        for arr in (self.x, self.y, self.count.astype(np.int64)):
            digest.update(np.ascontiguousarray(arr).tobytes())
        digest.update(repr(self.scaling).encode())
        if self.history.size:
            digest.update(b"history" + np.ascontiguousarray(self.history).tobytes())
        if self.raw is not None:
            digest.update(b"raw" + self.raw.fingerprint().encode())
        return digest.hexdigest()

    def play_state(self, r: np.ndarray) -> np.ndarray | None:
        """States of plays with thresholds ``r`` at the first row (``None``: demagnetised)."""
        return ops.play_bank(self.history, r)[1] if self.history.size else None

    def play_matrix(self, r: np.ndarray) -> np.ndarray:
        """The play bank of the rows, from the states the history leaves."""
        return ops.play_bank(self.x, r, self.play_state(r))[0]

    @classmethod
    def from_arrays(cls, xn, yn, scaling: Scaling | None = None, *, compress_rows: bool = True,
                    provenance: dict | None = None, mask=None, history=None,
                    raw: RawSamples | None = None) -> "FitData":
        """Rows from normalised arrays; rows out of ``mask`` drive the operators but weigh
        nothing."""
        scaling = Scaling.identity() if scaling is None else scaling
        xn = np.asarray(xn, dtype=np.float64).ravel()
        yn = np.asarray(yn, dtype=np.float64).ravel()
        hist = np.zeros(0) if history is None else np.ascontiguousarray(
            np.asarray(history, dtype=np.float64).ravel())
        if hist.size and not np.isfinite(hist).all():
            raise ValueError(f"history: non-finite value at index "
                             f"{int(np.flatnonzero(~np.isfinite(hist))[0])}")
        cnt = None if mask is None else np.asarray(mask, dtype=bool).ravel().astype(np.int64)
        if cnt is not None and cnt.shape != xn.shape:
            raise ValueError(f"mask: {cnt.size} values for {xn.size} rows")
        c = compress(xn, yn, count=cnt)  # validates the rows either way
        if compress_rows:
            rows = (c.x, c.y, c.weight, c.count, c.offset)
        else:
            ones = np.ones(xn.size, dtype=np.int64) if cnt is None else cnt
            rows = (xn.copy(), yn.copy(), ones.astype(np.float64), ones, 0.0)
        return cls(*rows, scaling, dict(provenance or {}), hist, raw)

    @classmethod
    def from_prepared(cls, prep: Prepared, *, compress_rows: bool = True,
                      window: tuple[float | None, float | None] | None = None) -> "FitData":
        """Rows from :func:`~softact.identify.preprocess.preprocess` output; with ``window =
        (fit_from, fit_to)`` (s) those in it, the rows before becoming the history."""
        provenance = prep.provenance()
        xn, yn, scaling, history = prep.xn, prep.yn, prep.scaling, None
        if window is None or window == (None, None):
            raw = RawSamples.from_log(prep.log, label=f"all {prep.log.n} raw samples")
            provenance["window"] = {"fit_from_s": None, "fit_to_s": None}
        else:
            rows = np.flatnonzero(window_mask(prep.t, window))
            if not rows.size:
                raise ValueError(f"{prep.log.source}: no preprocessed row in the window "
                                 f"--fit-from {window[0]} --fit-to {window[1]} (rows span "
                                 f"{prep.t[0]:.6g} to {prep.t[-1]:.6g} s)")
            if rows.size < 2 or np.ptp(prep.x[rows]) == 0 or np.ptp(prep.y[rows]) == 0:
                raise ValueError(f"{prep.log.source}: the window --fit-from {window[0]} --fit-to "
                                 f"{window[1]} holds {rows.size} rows with a constant input or "
                                 f"output; widen it")
            scaling = Scaling.from_data(prep.x[rows], prep.y[rows])
            raw = RawSamples.from_log(prep.log, window=window,
                                      label=f"raw samples of {window[0]} to {window[1]} s")
            provenance["window"] = {"fit_from_s": window[0], "fit_to_s": window[1],
                                    "rows": int(rows.size), "history_rows": int(rows[0])}
            x_all = scaling.x_to_n(prep.x)
            xn, yn, history = x_all[rows], scaling.y_to_n(prep.y[rows]), x_all[: rows[0]]
        data = cls.from_arrays(xn, yn, scaling, compress_rows=compress_rows,
                               provenance=provenance, history=history, raw=raw)
        return replace(data, rows_raw=prep.config.raw)
