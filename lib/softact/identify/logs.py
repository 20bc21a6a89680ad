"""Input-output logs for identification: read from CSV or built from arrays, and validated.

Every refusal names the file, the row (1-based data row and file line) and the column.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from softact.errors import DataError, MissingFileError, show
from softact.files import unusable
from softact.identify.units import ColumnUnit, column_unit

__all__ = ["MIN_ROWS", "Log", "read_csv_text", "read_log", "log_from_arrays", "file_sha256"]

#: fewest samples a log (and a preprocessed series) must have to be identified
MIN_ROWS = 10


def file_sha256(path: str | Path) -> str:
    """SHA-256 hex digest of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


@dataclass(frozen=True)
class Log:
    """A validated input-output log: time (s, increasing), input, output, an optional step
    (command) signal marking the steps, the column names, source, digest and units."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    step: np.ndarray | None
    time_col: str
    input_col: str
    output_col: str
    step_col: str | None
    source: str
    sha256: str
    input_unit: ColumnUnit
    output_unit: ColumnUnit

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.size)


def _validate(t, x, y, step, source, time_col, input_col, output_col, step_col,
              raws: dict | None = None, min_rows: int = MIN_ROWS) -> None:
    raws = raws or {}
    n = t.size
    series = [(x, input_col), (y, output_col)] + ([(step, step_col)] if step is not None else [])
    for arr, col in series:
        if arr.shape != t.shape:
            raise DataError(f"{source}: column {col!r} has {arr.size} values for {n} times")
    if n < min_rows:
        raise DataError(f"{source}: only {n} rows, need at least {min_rows} to identify a model")
    for arr, col in [(t, time_col)] + series:
        found = unusable(arr)  # not finite, or too large for a sum of squares
        if found:
            i, why = found
            shown = show(raws[col][i] if col in raws else arr[i])
            raise DataError(f"{source}: row {i + 1} (line {i + 2}), column {col!r}: {why} "
                            f"({shown})")
    dt = np.diff(t)
    if (dt <= 0).any():
        i = int(np.flatnonzero(dt <= 0)[0]) + 1
        raise DataError(f"{source}: row {i + 1} (line {i + 2}), column {time_col!r}: time not "
                        f"increasing ({show(t[i])} after {show(t[i - 1])})")
    if np.ptp(x) == 0:
        raise DataError(f"{source}: column {input_col!r} is constant ({show(x[0])}) over all "
                        f"{n} rows; a constant input cannot identify a model")


def _units(input_col: str, input_unit: str | None, output_col: str,
           output_unit: str | None) -> tuple[ColumnUnit, ColumnUnit]:
    return (column_unit(input_col, input_unit, "--input-unit"),
            column_unit(output_col, output_unit, "--output-unit"))


def log_from_arrays(t, x, y, step=None, *, time_col: str = "t_s",
                    input_col: str = "p_meas_bar", output_col: str = "h_mm",
                    step_col: str | None = None, source: str = "<arrays>",
                    min_rows: int = MIN_ROWS, input_unit: str | None = None,
                    output_unit: str | None = None) -> Log:
    """Build a validated :class:`Log` from arrays (same checks and units as :func:`read_log`)."""
    arrays = [np.ascontiguousarray(np.asarray(a, dtype=np.float64)).ravel() for a in (t, x, y)]
    st = None if step is None else np.ascontiguousarray(np.asarray(step, dtype=np.float64)).ravel()
    if st is not None and step_col is None:
        step_col = "step"
    _validate(*arrays, st, source, time_col, input_col, output_col, step_col, min_rows=min_rows)
    return Log(*arrays, st, time_col, input_col, output_col, step_col, source, "",
               *_units(input_col, input_unit, output_col, output_unit))


def read_csv_text(path: str | Path, what: str = "file") -> pd.DataFrame:
    """Read a CSV file with every cell as text, for loaders that validate cell by cell.

    Raises :class:`~softact.errors.MissingFileError` (``"PATH: no such WHAT"``) or
    :class:`~softact.errors.DataError` (not a readable CSV file).
    """
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"{path}: no such {what}")
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError,
            ValueError) as exc:
        raise DataError(f"{path}: not a readable CSV file ({' '.join(str(exc).split())})") from None
    return frame


def read_log(path: str | Path, input_col: str = "p_meas_bar", output_col: str = "h_mm",
             time_col: str = "t_s", step_col: str | None = "auto",
             min_rows: int = MIN_ROWS, input_unit: str | None = None,
             output_unit: str | None = None) -> Log:
    """Read and validate an input-output log from a CSV file with a header row.

    ``step_col="auto"`` takes ``p_cmd_bar`` when the file has it; units are by default read
    from the column names. Raises :class:`~softact.errors.MissingFileError` or
    :class:`~softact.errors.DataError` naming the row and column.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "log.csv"
    >>> rows = "\\n".join(f"{k / 7.5},{k / 100},{3 + k}" for k in range(12))
    >>> _ = p.write_text("t_s,p_meas_bar,h_mm\\n" + rows + "\\n")
    >>> log = read_log(p)
    >>> log.n, log.step_col, len(log.sha256), log.output_unit.unit
    (12, None, 64, 'mm')
    """
    path = Path(path)
    frame = read_csv_text(path)
    if step_col == "auto":
        step_col = "p_cmd_bar" if "p_cmd_bar" in frame.columns and input_col != "p_cmd_bar" else None
    wanted = [time_col, input_col, output_col] + ([step_col] if step_col else [])
    missing = [c for c in wanted if c not in frame.columns]
    if missing:
        raise DataError(f"{path}: row 0 (line 1, header), missing column(s) "
                        f"{', '.join(repr(c) for c in missing)}; have {list(frame.columns)}")
    values, raws = {}, {}
    for col in wanted:
        raws[col] = frame[col].to_numpy(dtype=object)
        values[col] = pd.to_numeric(frame[col].str.strip(), errors="coerce").to_numpy(
            dtype=np.float64, na_value=np.nan)
    step = values[step_col] if step_col else None
    _validate(values[time_col], values[input_col], values[output_col], step, str(path), time_col,
              input_col, output_col, step_col, raws=raws, min_rows=min_rows)
    return Log(values[time_col], values[input_col], values[output_col], step, time_col,
               input_col, output_col, step_col, str(path), file_sha256(path),
               *_units(input_col, input_unit, output_col, output_unit))
