"""The seeds' published tables (``data/paper/*.csv``) and the models they define.

Examples
--------
>>> m = hbma_mpi()
>>> m.n_p, m.n_d, m.scaling.x_max
(28, 30, 0.2)
>>> round(float(hbma_poly()(10.0)), 4)   # Table I: pressure (bar) at 10 mm
0.1047
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from softact import paths
from softact.hysteresis.models import MPIModel, PolyModel, Scaling

__all__ = ["table", "source", "hbma_mpi", "hbma_poly", "HBMA_SCALING"]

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


def _numeric(frame: pd.DataFrame, column: str, name: str) -> np.ndarray:
    if column not in frame:
        raise ValueError(f"{_path(name)}: missing column {column!r}")
    values = pd.to_numeric(frame[column], errors="coerce").to_numpy(float)
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise ValueError(f"{_path(name)}: row {bad[0] + 1}, column {column!r}: not a number")
    return values


def hbma_mpi() -> MPIModel:
    """Seed 000's published MPI model: Tables II (28 plays) and III (30 dead-zones).

    Scaling :data:`HBMA_SCALING`: 0-0.2 bar to 3.3-25.7 mm.
    """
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
