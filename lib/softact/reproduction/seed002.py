"""Seed 002 (Zhang et al., multi-chamber actuator, fuzzy PID): its rows.

The ``paper`` rows recompute the paper's numbers from its own tables and text (the studies in
:mod:`softact.protocols.seed002`); the ``pressure_loop`` rows test Table 7's claims on the
pressure-loop twin from what notebook 07 saved.

>>> r = {r.item: r for r in paper_rows()}["Table 8 row 2 (p_A/p_B/p_C = 0/60/0 kPa): error E of Eq. 18"]
>>> r.paper_value, r.verdict
('4.12 %', 'does not agree')
"""

from __future__ import annotations

from pathlib import Path

from softact.reproduction import claims
from softact.reproduction.common import Row
from softact.results import load_results

__all__ = ["rows", "paper_rows", "pressure_loop_rows", "RESULTS"]

SEED = "seed002"
#: The results notebook 07 saves (:func:`softact.results.save_results`).
RESULTS = "07_pressure_loop"


def paper_rows(folder: str | Path | None = None) -> list[Row]:
    """The ``paper`` rows, from the tables in ``folder`` (default ``data/paper/``)."""
    return claims.build(SEED, "paper", folder)


def pressure_loop_rows(results=None) -> list[Row]:
    """The ``pressure_loop`` rows, from ``results`` (default: notebook 07's)."""
    return claims.build(SEED, "pressure_loop", results=results or load_results(RESULTS))


def rows(folder: str | Path | None = None, results=None) -> list[Row]:
    """Every seed 002 row, in the claims table's order."""
    return claims.build(SEED, None, folder, results=results or load_results(RESULTS))
