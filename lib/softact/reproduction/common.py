"""What every reproduction row shares: the vocabulary, the row type and the report.

A row says what kind of evidence it rests on (``kind``, :data:`KINDS`) and what that evidence
shows (``verdict``, one of the kind's :data:`VERDICTS`); no verdict says "reproduced". The
vocabulary: ``docs/REPRODUCTION_LAYER.md``.

>>> Row("seed 000", "III-B", "x", "1", "2", TWIN, AGREES, "t")
Traceback (most recent call last):
...
ValueError: row 'x': verdict 'agrees' is not one of ('holds on the twin',
'does not hold on the twin', 'not run') for kind 'tested on a twin'
"""

from __future__ import annotations

import textwrap
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

import pandas as pd

from softact import paths
from softact.paper import decimals, half_unit

__all__ = ["RECOMPUTED", "TWIN", "LAB", "OUTSIDE", "KINDS", "AGREES", "DOES_NOT_AGREE",
           "INCONSISTENT", "UNSTATED", "HOLDS", "DOES_NOT_HOLD", "AGREES_OUTSIDE",
           "DISAGREES_OUTSIDE", "NOT_RUN", "VERDICTS", "TESTS", "Row", "rounds_to", "decimals",
           "half_unit", "ROW_COLUMNS", "format_rows", "write_markdown", "headline", "figure_index"]

RECOMPUTED = "recomputed from the paper's own numbers"
TWIN = "tested on a twin"
LAB = "needs the lab's data"
OUTSIDE = "against outside data"
KINDS = (RECOMPUTED, TWIN, LAB, OUTSIDE)

AGREES = "agrees"
DOES_NOT_AGREE = "does not agree"
INCONSISTENT = "inconsistent within the paper"
UNSTATED = "unstated in the paper"
HOLDS = "holds on the twin"
DOES_NOT_HOLD = "does not hold on the twin"
AGREES_OUTSIDE = "agrees with outside data"
DISAGREES_OUTSIDE = "disagrees with outside data"
NOT_RUN = "not run"

#: The verdicts each kind of evidence can give.
VERDICTS = {
    RECOMPUTED: (AGREES, DOES_NOT_AGREE, INCONSISTENT, UNSTATED, NOT_RUN),
    TWIN: (HOLDS, DOES_NOT_HOLD, NOT_RUN),
    LAB: (LAB, NOT_RUN),                    # the kind is its own verdict
    OUTSIDE: (AGREES_OUTSIDE, DISAGREES_OUTSIDE, NOT_RUN),
}
TESTS = ("value", "identity", "bound", "claim")

#: What the evidence of these kinds and verdicts must state.
_EVIDENCE_NEEDED = {TWIN: "what the twin builds in", INCONSISTENT: "the two statements",
                    UNSTATED: "the assumption used", OUTSIDE: "the outside source"}


@dataclass(frozen=True)
class Row:
    """One published number (or claim) and what the workbook makes of it.

    Every row states its ``tolerance`` and why, and its ``evidence`` unless not run; ``test``: identities
    and bounds are not counted as recomputed values; ``sources``: the quotes and tables it uses.
    """

    paper: str
    section: str
    item: str
    paper_value: str
    workbook_value: str
    kind: str
    verdict: str
    tolerance: str
    evidence: str = ""
    test: str = "value"
    sources: tuple = field(default=())

    def __post_init__(self) -> None:
        if self.kind not in VERDICTS:
            raise ValueError(f"row {self.item!r}: kind {self.kind!r} is not one of {KINDS}")
        if self.verdict not in VERDICTS[self.kind]:
            raise ValueError(f"row {self.item!r}: verdict {self.verdict!r} is not one of "
                             f"{VERDICTS[self.kind]} for kind {self.kind!r}")
        if self.test not in TESTS:
            raise ValueError(f"row {self.item!r}: test {self.test!r} is not one of {TESTS}")
        if not self.tolerance.strip():
            raise ValueError(f"row {self.item!r}: every row states its tolerance and why")
        if self.verdict != NOT_RUN:
            for key in (self.kind, self.verdict):
                if key in _EVIDENCE_NEEDED and not self.evidence.strip():
                    raise ValueError(f"row {self.item!r}: {key!r} rows must state "
                                     f"{_EVIDENCE_NEEDED[key]} in evidence")
            if not self.evidence.strip():
                raise ValueError(f"row {self.item!r}: every row states its evidence (the numbers "
                                 "and the working it rests on)")
        object.__setattr__(self, "sources", tuple(self.sources))

    def as_dict(self) -> dict:
        """Plain dict (for a DataFrame row)."""
        out = asdict(self)
        out["sources"] = " ".join(self.sources)
        return out


# ----------------------------------------------------------------------------- numbers
def rounds_to(value: float, printed: str) -> bool:
    """Whether ``value`` rounds to ``printed`` at its printed precision (half a unit either way).

    >>> rounds_to(71.08, "71"), rounds_to(70.67, "71"), rounds_to(70.4, "71")
    (True, True, False)
    """
    return abs(value - float(printed.replace("−", "-").lstrip("±"))) <= half_unit(printed) * (
        1 + 1e-9)


# ----------------------------------------------------------------------------- report
#: Columns of :func:`format_rows`: (heading, Row attribute, default width in characters).
ROW_COLUMNS = (("item", "item", 26), ("paper", "paper_value", 16),
               ("workbook", "workbook_value", 22), ("kind", "kind", 12),
               ("verdict", "verdict", 12), ("tolerance", "tolerance", 22))


def format_rows(rows: list[Row], widths: dict | None = None) -> str:
    """The rows as a plain-text table, each cell wrapped to its column (``widths`` by heading,
    defaults in :data:`ROW_COLUMNS`): what a notebook prints of the rows that concern it.

    >>> r = Row("seed 000", "III-B", "improvement, inflation", "71 %", "70.7 %", RECOMPUTED,
    ...         AGREES, "printed to the unit", "1 - 0.807 / 2.79")
    >>> print(format_rows([r], {"item": 12, "paper": 5, "workbook": 7, "kind": 14,
    ...                         "verdict": 7, "tolerance": 10}))
    item          paper  workbook  kind            verdict  tolerance
    ------------  -----  -------  --------------  -------  ----------
    improvement,  71 %   70.7 %   recomputed      agrees   printed to
    inflation                     from the                 the unit
                                  paper's own
                                  numbers
    """
    cols = [(head, attr, int((widths or {}).get(head, width))) for head, attr, width in ROW_COLUMNS]
    unknown = set(widths or {}) - {head for head, _, _ in cols}
    if unknown:
        raise ValueError(f"format_rows: unknown column(s) {sorted(unknown)}; the columns are "
                         f"{[head for head, _, _ in cols]}")

    def line(cells):
        return "  ".join(c.ljust(w) for c, (_, _, w) in zip(cells, cols)).rstrip()

    out = [line([head for head, _, _ in cols]), line(["-" * w for _, _, w in cols])]
    for k, row in enumerate(rows):
        if k:
            out.append("")
        wrapped = [textwrap.wrap(str(getattr(row, attr)), w) or [""] for _, attr, w in cols]
        for i in range(max(len(c) for c in wrapped)):
            out.append(line([c[i] if i < len(c) else "" for c in wrapped]))
    return "\n".join(out)


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def headline(rows: list[Row]) -> pd.DataFrame:
    """Rows counted by kind and verdict, with the identities or bounds and the claims among them."""
    out = []
    for kind in KINDS:
        for verdict in VERDICTS[kind]:
            sel = [r for r in rows if r.kind == kind and r.verdict == verdict]
            if sel:
                c = Counter(r.test for r in sel)
                out.append({"kind": kind, "verdict": verdict, "rows": len(sel),
                            "identities or bounds": c["identity"] + c["bound"],
                            "claims": c["claim"]})
    return pd.DataFrame(out, columns=["kind", "verdict", "rows", "identities or bounds",
                                      "claims"])


def write_markdown(rows: list[Row], path: str | Path, preamble: str = "",
                   coverage: str = "") -> Path:
    """Write the reproduction report: the headline table, a table per paper, the evidence."""
    path = Path(path)
    lines = ["# Reproduction report", "",
             "Generated by `make run` (notebook `09_figures_and_report`); do not edit by hand.", ""]
    if preamble:
        lines += [preamble, ""]
    head = headline(rows)
    lines += ["| kind of evidence | verdict | rows | of which identities or bounds | of which "
              "claims |", "|---|---|---|---|---|"]
    lines += [f"| {h.kind} | {h.verdict} | {h.rows} | {h['identities or bounds']} | "
              f"{h.claims} |" for _, h in head.iterrows()]
    lines += [f"| **all** | | **{len(rows)}** | {int(head['identities or bounds'].sum())} | "
              f"{int(head.claims.sum())} |"]
    if coverage:
        lines += ["", coverage]
    numbered = {}
    for seed in sorted({r.paper for r in rows}):
        lines += ["", f"## {seed}", "",
                  "| # | section | item | paper | workbook | kind | verdict | tolerance |",
                  "|---|---|---|---|---|---|---|---|"]
        for k, r in enumerate([r for r in rows if r.paper == seed], start=1):
            tag = f"{seed.split()[-1]}.{k}"
            numbered[id(r)] = tag
            lines.append(f"| {tag} | {_cell(r.section)} | {_cell(r.item)} | "
                         f"{_cell(r.paper_value)} | {_cell(r.workbook_value)} | {_cell(r.kind)} "
                         f"| **{r.verdict}** | {_cell(r.tolerance)} |")
    with_evidence = [r for r in rows if r.evidence]
    if with_evidence:
        lines += ["", "## Evidence", "",
                  "The working behind each row that needs it: for twin rows what the twin builds "
                  "in, for inconsistencies the two statements, for unstated numbers the "
                  "assumption, for outside data the source.", ""]
        lines += [f"- **{numbered[id(r)]}** ({r.paper}, {_cell(r.item)}; {r.verdict}): "
                  f"{_cell(r.evidence)}" for r in with_evidence]
    path.write_text("\n".join(lines) + "\n")
    return path


def figure_index(folder: str | Path | None = None) -> list[dict]:
    """Every figure of ``data/paper/figures.csv``, with whether its PNG and PDF are in ``folder``.

    >>> [f["file"] for f in figure_index()][:1]
    ['seed000_fig4_published_mpi_time']
    """
    folder = Path(folder) if folder is not None else paths.figures_dir()
    listed = pd.read_csv(paths.paper_dir() / "figures.csv", comment="#", dtype=str)
    return [row | {"present": (folder / f"{row['file']}.png").is_file()
                   and (folder / f"{row['file']}.pdf").is_file()}
            for row in listed.to_dict("records")]
