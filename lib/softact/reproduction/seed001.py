"""Seed 001 (Ma et al., spatial bending actuator, adaptive fuzzy PID): its rows.

The ``paper`` rows check the paper's formulas against its own statements; the ``twin`` rows its
claims on the SBPSA twin from what notebook 08 saved (numbers: :mod:`softact.protocols.seed001`).

>>> {r.item: r.verdict for r in paper_rows()}["Eq. 7: weights of the inverse PI model"]
'inconsistent within the paper'
"""

from __future__ import annotations

from softact.reproduction import claims
from softact.reproduction.common import Row
from softact.results import load_results

__all__ = ["rows", "paper_rows", "twin_rows", "RESULTS"]

SEED = "seed001"
#: The results notebook 08 saves.
RESULTS = "08_sbpsa"


def paper_rows() -> list[Row]:
    """The ``paper`` rows."""
    return claims.build(SEED, "paper")


def twin_rows(results=None) -> list[Row]:
    """The ``twin`` rows, from ``results`` (default: notebook 08's)."""
    return claims.build(SEED, "twin", results=results or load_results(RESULTS))


def rows(results=None) -> list[Row]:
    """Every seed 001 row, in the claims table's order."""
    return claims.build(SEED, None, results=results or load_results(RESULTS))
