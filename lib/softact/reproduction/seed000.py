"""Seed 000 (Sowaruth and Herzig, HBMA, MPI feedforward): its rows.

The ``paper`` rows judge the paper's numbers against its own tables and published model; the
``grid`` rows notebook 02's fits; the ``trials`` rows notebook 03's trials on the virtual rig. The
numbers come from :mod:`softact.protocols.seed000`; a row whose notebook has not run says ``not run``.

>>> r = {r.item: r for r in paper_rows()}["overall steady-state standard deviation, full inflation"]
>>> r.verdict, r.workbook_value.split(";")[0]
('unstated in the paper', 'mean of the phases 0.138 mm')
"""

from __future__ import annotations

from pathlib import Path

from softact import paths
from softact.reproduction import claims
from softact.reproduction.common import Row

__all__ = ["rows", "paper_rows", "grid_rows", "controller_rows", "GRID_FOLDER", "TRIALS_FOLDER"]

SEED = "seed000"
#: Notebook 02's and 03's result folders under ``results_dir()``.
GRID_FOLDER = "02_mpi_grid_search"
TRIALS_FOLDER = "03_controller_runs"


def _folders(grid=None, trials=None) -> dict:
    return {"grid": Path(grid) if grid is not None else paths.results_dir() / GRID_FOLDER,
            "trials": Path(trials) if trials is not None else paths.results_dir() / TRIALS_FOLDER}


def paper_rows() -> list[Row]:
    """The ``paper`` rows."""
    return claims.build(SEED, "paper")


def grid_rows(folder: str | Path | None = None) -> list[Row]:
    """The ``grid`` rows, from notebook 02's models in ``folder``."""
    return claims.build(SEED, "grid", **_folders(grid=folder))


def controller_rows(folder: str | Path | None = None, mpi: str = "mpi",
                    poly: str = "poly") -> list[Row]:
    """The ``trials`` rows, from notebook 03's tables in ``folder`` (``mpi``, ``poly``: names in them)."""
    return claims.build(SEED, "trials", **_folders(trials=folder), mpi_name=mpi, poly_name=poly)


def rows(grid_folder=None, trials_folder=None) -> list[Row]:
    """Every seed 000 row, in the claims table's order."""
    return claims.build(SEED, None, **_folders(grid_folder, trials_folder), mpi_name="mpi",
                        poly_name="poly")
