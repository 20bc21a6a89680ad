"""The reproduction layer: every published number of the three seeds, a verdict by kind of
evidence, and the report.

``common``: the vocabulary, :class:`Row`, the report; ``claims``: each paper's rows from its
claims table with the checks of ``checks``; ``seed000``...: each paper's groups of rows;
``coverage``: every number of the seeds' texts is in a row or a reasoned list of non-results.

>>> from softact import reproduction
>>> rows = reproduction.seed002.paper_rows()
>>> sorted({r.kind for r in rows})[:2]
['against outside data', "needs the lab's data"]
"""

from __future__ import annotations

from softact.reproduction import checks, claims, common, coverage, seed000, seed001, seed002
from softact.reproduction.common import *  # noqa: F401,F403
from softact.reproduction.common import __all__ as _common_all

__all__ = [*_common_all, "checks", "claims", "common", "coverage", "seed000", "seed001",
           "seed002", "rows", "coverage_check", "coverage_summary"]

_SEEDS = ("seed000", "seed001", "seed002")


def rows() -> list:
    """Every row of the three seeds, from the paper data and the notebooks' saved results."""
    return seed000.rows() + seed001.rows() + seed002.rows()


def coverage_check(all_rows: list) -> dict:
    """:func:`softact.reproduction.coverage.check` for each seed with the rows' sources."""
    used = {s for r in all_rows for s in r.sources}
    return {seed: coverage.check(seed, used) for seed in _SEEDS}


def coverage_summary(all_rows: list) -> str:
    """One paragraph for the report: how every printed number is accounted for."""
    found = coverage_check(all_rows).values()
    return ("Coverage of the seeds' printed numbers (data/paper/seeds/): "
            + "; ".join(c.summary() for c in found)
            + f". {sum(len(c.covered) for c in found)} printed numbers appear in a row.")
