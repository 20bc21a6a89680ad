"""What a notebook measured, saved for the reproduction report (never a verdict).

:func:`save_results` writes ``NAME.json`` (``schema_version`` 1, ``values`` as plain JSON with NaN
as ``null``, and the names of the tables) and a CSV per table beside it; :func:`load_results`
reads it back (``None`` when the notebook has not run).

>>> import tempfile
>>> import pandas as pd
>>> d = tempfile.mkdtemp()
>>> _ = save_results("demo", {"t_s": [0.5, float("nan")]}, {"runs": pd.DataFrame({"a_mm": [1]})}, d)
>>> r = load_results("demo", d)
>>> r["t_s"], r.table("runs").a_mm.tolist()
([0.5, None], [1])
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from softact import paths

__all__ = ["Results", "save_results", "load_results", "results_folder"]


def results_folder() -> Path:
    """``results_dir()/reproduction``: where notebooks save their numbers for the report."""
    folder = paths.results_dir() / "reproduction"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def _plain(value):
    """JSON-safe copy: numpy scalars and arrays to Python, NaN and inf to None."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in (value.tolist() if isinstance(value, np.ndarray) else value)]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if value is None or isinstance(value, str):
        return value
    raise TypeError(f"results: {type(value).__name__} is not a plain number, string or list")


@dataclass(frozen=True)
class Results:
    """What one notebook saved (:func:`save_results`): plain values and CSV tables."""

    name: str
    values: dict
    tables: dict
    path: Path

    def __getitem__(self, key: str):
        return self.values[key]

    def get(self, key: str, default=None):
        return self.values.get(key, default)

    def table(self, name: str) -> pd.DataFrame:
        if name not in self.tables:
            raise KeyError(f"{self.path}: no table {name!r}; saved: {sorted(self.tables)}")
        return self.tables[name]


def save_results(name: str, values: dict, tables: dict | None = None,
                 folder: str | Path | None = None) -> Path:
    """Save a notebook's ``values`` (plain JSON) and ``tables`` (DataFrames, as CSV) under ``name``
    in ``folder`` (default :func:`results_folder`)."""
    folder = Path(folder) if folder is not None else results_folder()
    folder.mkdir(parents=True, exist_ok=True)
    names = {}
    for tname, frame in (tables or {}).items():
        if not isinstance(frame, pd.DataFrame):
            raise TypeError(f"results {name!r}: table {tname!r} must be a DataFrame")
        names[tname] = f"{name}.{tname}.csv"
        frame.to_csv(folder / names[tname], index=False)
    path = folder / f"{name}.json"
    doc = {"schema_version": 1, "results": name, "values": _plain(values), "tables": names}
    path.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return path


def load_results(name: str, folder: str | Path | None = None) -> Results | None:
    """The results a notebook saved under ``name``; ``None`` when there are none."""
    folder = Path(folder) if folder is not None else paths.results_dir() / "reproduction"
    path = folder / f"{name}.json"
    if not path.is_file():
        return None
    doc = json.loads(path.read_text())
    if doc.get("schema_version") != 1 or doc.get("results") != name:
        raise ValueError(f"{path}: expected schema_version 1 and results {name!r}, got "
                         f"{doc.get('schema_version')!r} and {doc.get('results')!r}")
    tables = {t: pd.read_csv(folder / f) for t, f in doc.get("tables", {}).items()}
    return Results(name, doc["values"], tables, path)
