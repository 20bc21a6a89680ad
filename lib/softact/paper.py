"""The seeds' published tables (``data/paper/*.csv``), the numbers quoted in their running text
(``data/paper/seedNNN_text.csv``) and the models they define.

>>> m = hbma_mpi()
>>> m.n_p, m.n_d, m.scaling.x_max
(28, 30, 0.2)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from softact import paths
from softact.hysteresis.models import MPIModel, PolyModel, Scaling

__all__ = ["table", "strings", "source", "Quote", "quotes", "quoted", "decimals", "half_unit",
           "hbma_mpi", "hbma_poly", "HBMA_SCALING"]

#: Normalisation ranges of seed 000's published model, inferred from the paper: the regulator
#: sweeps 0-0.2 bar; the position runs from the 3.3 mm residual to the 25.7 mm peak, and
#: epsilon = 0.05 mm is said to be "about 0.0022" normalised (0.05 / 22.4 = 0.00223).
HBMA_SCALING = Scaling(x_min=0.0, x_max=0.2, y_min=3.3, y_max=25.7)


def _path(name: str) -> Path:
    path = paths.paper_dir() / f"{name}.csv"
    if not path.is_file():
        known = sorted(p.stem for p in paths.paper_dir().glob("*.csv"))
        raise ValueError(f"no paper table {name!r} in {paths.paper_dir()}; known: {known}")
    return path


def source(name: str) -> str:
    """The ``# source:`` line of a table: paper and table number."""
    first = _path(name).read_text().splitlines()[0]
    if not first.startswith("# source:"):
        raise ValueError(f"{_path(name)}: line 1 must be '# source: ...', got {first[:60]!r}")
    return first[len("# source:"):].strip()


def table(name: str) -> pd.DataFrame:
    """Load ``data/paper/NAME.csv`` (comment lines skipped), e.g. ``table("seed000_table2")``."""
    path = _path(name)
    source(name)
    frame = pd.read_csv(path, comment="#")
    if frame.empty:
        raise ValueError(f"{path}: no rows")
    return frame


def decimals(text: str) -> int:
    """Decimals printed in ``text`` (a unit after it ignored): ``decimals("0.807 mm") == 3``,
    ``decimals("71") == 0``."""
    text = text.strip().split(" ")[0].lstrip("+-−±")
    return len(text.split(".")[1]) if "." in text else 0


def half_unit(printed) -> float:
    """Half a unit of the last digit ``printed``: ``half_unit("0.45") == 0.005``."""
    return 0.5 * 10.0 ** -decimals(str(printed))


@lru_cache(maxsize=None)
def _strings(name: str, folder: str) -> pd.DataFrame:
    return pd.read_csv(Path(folder) / f"{name}.csv", comment="#", dtype=str,
                       keep_default_na=False)


def strings(name: str, folder: str | Path | None = None) -> pd.DataFrame:
    """A table of ``data/paper/`` (or ``folder``) as printed: every cell a string."""
    return _strings(name, str(folder if folder is not None else paths.paper_dir())).copy()


@dataclass(frozen=True)
class Quote:
    """A number quoted in a paper's text: ``text`` as printed (``"*"`` for a quoted formula whose
    every number is meant), ``quote`` the verbatim passage it stands in."""

    key: str
    section: str
    text: str
    unit: str
    quote: str

    @property
    def value(self) -> float:
        """The number as a float."""
        return float(self.text.replace("−", "-"))

    def __str__(self) -> str:
        return f"{self.text} {self.unit}".strip()


@lru_cache(maxsize=None)
def _quote_table(seed: str, folder: str) -> dict:
    path = Path(folder) / f"{seed}_text.csv"
    if not path.is_file():
        raise ValueError(f"{path}: no such file (the numbers quoted in {seed}'s text)")
    frame = pd.read_csv(path, comment="#", dtype=str, keep_default_na=False)
    need = ["key", "section", "value", "unit", "quote"]
    missing = [c for c in need if c not in frame]
    if missing:
        raise ValueError(f"{path}: missing column(s) {missing}; expected {need}")
    out = {}
    for i, row in enumerate(frame.itertuples(index=False), start=2):
        if row.key in out:
            raise ValueError(f"{path}: row {i}: duplicate key {row.key!r}")
        number = row.value.replace("−", "-")
        if row.value != "*":
            try:
                float(number)
            except ValueError:
                raise ValueError(f"{path}: row {i} ({row.key}): value {row.value!r} is not a "
                                 "number") from None
            if number.lstrip("-") not in row.quote.replace("−", "-"):
                raise ValueError(f"{path}: row {i} ({row.key}): value {row.value!r} is not in "
                                 f"its quote {row.quote!r}")
        out[row.key] = Quote(f"{seed}_text:{row.key}", row.section, row.value, row.unit,
                             row.quote)
    return out


def quotes(seed: str, folder: str | Path | None = None) -> dict:
    """Every quoted number of ``seed`` (``"seed000"``...), by key."""
    return dict(_quote_table(seed, str(folder if folder is not None else paths.paper_dir())))


def quoted(seed: str, key: str, folder: str | Path | None = None) -> Quote:
    """The number quoted in ``seed``'s text under ``key``.

    >>> q = quoted("seed000", "mae_full_inflation_mpi")
    >>> q.value, str(q), q.section
    (0.807, '0.807 mm', 'III-B')
    """
    table = quotes(seed, folder)
    if key not in table:
        raise KeyError(f"{seed}_text.csv has no key {key!r}")
    return table[key]


def _numeric(frame: pd.DataFrame, column: str, name: str) -> np.ndarray:
    if column not in frame:
        raise ValueError(f"{_path(name)}: missing column {column!r}")
    values = pd.to_numeric(frame[column], errors="coerce").to_numpy(float)
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise ValueError(f"{_path(name)}: row {bad[0] + 1}, column {column!r}: not a number")
    return values


def hbma_mpi() -> MPIModel:
    """Seed 000's published MPI model: Tables II (28 plays) and III (30 dead-zones), :data:`HBMA_SCALING`."""
    t2, t3 = table("seed000_table2"), table("seed000_table3")
    return MPIModel(r=_numeric(t2, "r_norm", "seed000_table2"), w=_numeric(t2, "w", "seed000_table2"),
                    d=_numeric(t3, "d_norm", "seed000_table3"), v=_numeric(t3, "v", "seed000_table3"),
                    scaling=HBMA_SCALING,
                    provenance={"source": "seed 000, Tables II and III",
                                "scaling": "inferred: 0-0.2 bar, 3.3-25.7 mm"})


def hbma_poly() -> PolyModel:
    """Seed 000's Table I polynomial P(H): pressure in bar from apex position in mm."""
    t1 = table("seed000_table1")
    power = _numeric(t1, "power", "seed000_table1").astype(int)
    coef = np.zeros(power.max() + 1)
    coef[power] = _numeric(t1, "coefficient_bar_per_mm_pow", "seed000_table1")
    return PolyModel(coef, input_name="h", output_name="p", input_unit="mm", output_unit="bar",
                     provenance={"source": "seed 000, Table I"})
