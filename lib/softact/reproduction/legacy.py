"""The finding files notebooks 02 and 03 still write (``results_dir()/findings/*.json``).

Kept only so that those notebooks run until their finding cells are replaced by the results the
seed 000 rows read (:mod:`softact.reproduction.seed000`); the report ignores these files, so
nothing is counted twice. Remove this module once no notebook calls :func:`save_findings`.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

from softact import paths

__all__ = ["Finding", "save_findings", "REPRODUCED", "DIFFERS", "NEEDS_LAB", "INCONSISTENT",
           "RECOMPUTED", "TWIN", "PUBLISHED_MODEL"]

REPRODUCED = "reproduced"
DIFFERS = "differs"
NEEDS_LAB = "cannot be reproduced without the lab's data"
INCONSISTENT = "inconsistent within the paper"
RECOMPUTED = "recomputed exactly from the paper's own inputs"
PUBLISHED_MODEL = "evaluated on the paper's published model"
TWIN = "measured on the virtual rig (twin)"


@dataclass(frozen=True)
class Finding:
    """A finding in the old format (paper, item, paper value, workbook value, how, verdict)."""

    paper: str
    item: str
    paper_value: str
    workbook_value: str
    how: str
    verdict: str
    evidence: str = ""


def save_findings(findings: list[Finding], name: str) -> Path:
    """Write ``findings`` to ``results_dir()/findings/NAME.json`` (ignored by the report)."""
    folder = paths.results_dir() / "findings"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.json"
    path.write_text(json.dumps({"schema_version": 1, "findings": [asdict(f) for f in findings]},
                               indent=1) + "\n")
    return path
