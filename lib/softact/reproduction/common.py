"""What every reproduction row shares: the vocabulary, the row type, the paper's quoted numbers,
the notebooks' results format and the report.

Vocabulary
----------
A row says what kind of evidence it rests on (``kind``, :data:`KINDS`) and what that evidence
shows (``verdict``); each kind has its own verdicts (:data:`VERDICTS`, described in
``docs/REPRODUCTION_LAYER.md``), and any row may be ``not run`` when the notebook that measures
it has not saved its results. No verdict says "reproduced": a twin can show that a method works
on a plant like the lab's, never that the lab's number is right. Every row states its tolerance
and why, and ``test`` says what kind of comparison it is (``"value"``, ``"identity"``,
``"bound"``, ``"claim"``), so identities and bound checks are not counted as recomputed values.

Paper numbers
-------------
Tables are in ``data/paper/seedNNN_table*.csv`` (:mod:`softact.paper`); the numbers quoted in the
running text are in ``data/paper/seedNNN_text.csv``, one per row with its section and the
verbatim quote it comes from (:func:`quoted`). Rows name the numbers they use in ``sources``
(``"seed000_text:mae_full_inflation_mpi"``, ``"seed002_table8"``,
``"seed002_table7:ISE_kPa2_s"``), which is what the coverage test counts.

Results format
--------------
Notebooks save what they measured, never a verdict, with :func:`save_results`:
``results_dir()/reproduction/NAME.json`` holds ``{"schema_version": 1, "results": NAME,
"values": {...}, "tables": {"TABLE": "NAME.TABLE.csv"}}``, where ``values`` is plain JSON
(numbers, strings, lists, nested objects; NaN is written as ``null``) and each table is a CSV
next to it whose column names carry units. :func:`load_results` reads it back (``None`` when the
notebook has not run). Only the seed modules give these numbers a verdict.

Examples
--------
>>> r = Row("seed 000", "III-B", "improvement", "71 %", "71.1 %", RECOMPUTED, AGREES,
...         "printed to the unit: +-0.5 percentage point", "1 - 0.807 / 2.79")
>>> r.verdict, r.test
('agrees', 'value')
>>> Row("seed 000", "III-B", "x", "1", "2", TWIN, AGREES, "t")
Traceback (most recent call last):
...
ValueError: row 'x': verdict 'agrees' is not one of ('holds on the twin', 'does not hold on the twin', 'not run') for kind 'tested on a twin'
"""

from __future__ import annotations

import json
import math
import textwrap
from collections import Counter
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from softact import paths

__all__ = [
    "RECOMPUTED", "TWIN", "LAB", "OUTSIDE", "KINDS",
    "AGREES", "DOES_NOT_AGREE", "INCONSISTENT", "UNSTATED", "HOLDS", "DOES_NOT_HOLD",
    "AGREES_OUTSIDE", "DISAGREES_OUTSIDE", "NOT_RUN", "VERDICTS", "TESTS",
    "Row", "Quote", "quoted", "quotes", "Results", "save_results", "load_results",
    "results_folder", "rounds_to", "decimals", "fmt", "ROW_COLUMNS", "format_rows",
    "write_markdown", "headline", "figure_index",
]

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

#: Verdicts whose evidence must say something: what the twin builds in, the two statements,
#: the assumption, the source.
_EVIDENCE_NEEDED = {TWIN: "what the twin builds in", INCONSISTENT: "the two statements",
                    UNSTATED: "the assumption used", OUTSIDE: "the outside source"}


@dataclass(frozen=True)
class Row:
    """One published number (or claim) and what the workbook makes of it.

    Attributes
    ----------
    paper : str
        ``"seed 000"``, ``"seed 001"`` or ``"seed 002"``.
    section : str
        Where the paper prints it (``"Abstract"``, ``"III-B"``, ``"Table 8"``, ``"5.4"``).
    item : str
        What the number is.
    paper_value, workbook_value : str
        As printed, and the workbook's value, each with its unit.
    kind, verdict : str
        See the module docstring.
    tolerance : str
        The tolerance of the comparison and why it is that.
    evidence : str
        The numbers and the working the verdict rests on (required unless the row was not run):
        for twin rows what the twin builds in, for inconsistent rows the two statements, for
        unstated rows the assumption, for outside data the source.
    test : str
        ``"value"``, ``"identity"``, ``"bound"`` or ``"claim"``.
    sources : tuple of str
        The paper numbers the row uses (quote keys and table names, see :func:`quoted`).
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


# ----------------------------------------------------------------------------- paper numbers
@dataclass(frozen=True)
class Quote:
    """A number quoted in a paper's running text (one row of ``data/paper/seedNNN_text.csv``).

    ``text`` is the number as printed (``"0.807"``; ``"*"`` for a quoted formula whose every
    number is meant, see the CSV's own values table), ``quote`` the verbatim passage it stands in.
    """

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
        if row.value != "*":
            try:
                float(row.value.replace("−", "-"))
            except ValueError:
                raise ValueError(f"{path}: row {i} ({row.key}): value {row.value!r} is not a "
                                 "number") from None
            if row.value.replace("−", "-").lstrip("-") not in row.quote.replace("−", "-"):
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

    Examples
    --------
    >>> q = quoted("seed000", "mae_full_inflation_mpi")
    >>> q.value, str(q), q.section
    (0.807, '0.807 mm', 'III-B')
    """
    table = quotes(seed, folder)
    if key not in table:
        raise KeyError(f"{seed}_text.csv has no key {key!r}")
    return table[key]


# ----------------------------------------------------------------------------- numbers
def decimals(text: str) -> int:
    """Decimals printed in ``text`` (a unit after it ignored): ``decimals("0.807 mm") == 3``,
    ``decimals("71") == 0``."""
    text = text.strip().split(" ")[0].lstrip("+-−±")
    return len(text.split(".")[1]) if "." in text else 0


def rounds_to(value: float, printed: str) -> bool:
    """Whether ``value`` rounds to ``printed`` at its printed precision (half a unit of the
    last printed digit either way).

    >>> rounds_to(71.08, "71"), rounds_to(70.67, "71"), rounds_to(70.4, "71")
    (True, True, False)
    """
    half = 0.5 * 10.0 ** -decimals(printed)
    return abs(value - float(printed.replace("−", "-").lstrip("±"))) <= half * (1 + 1e-9)


def fmt(value, digits: int = 3) -> str:
    """A number for a report cell: ``digits`` significant digits, ``n/a`` for None or NaN.

    >>> fmt(0.60712), fmt(float("nan")), fmt(85.0833, 3)
    ('0.607', 'n/a', '85.1')
    """
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    return f"{float(value):.{digits}g}"


# ----------------------------------------------------------------------------- results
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
    """Save a notebook's measured numbers for the report (the format of the module docstring).

    Examples
    --------
    >>> import tempfile
    >>> d = tempfile.mkdtemp()
    >>> _ = save_results("demo", {"t_s": [0.5, float("nan")]}, {"runs": pd.DataFrame({"a_mm": [1]})}, d)
    >>> r = load_results("demo", d)
    >>> r["t_s"], r.table("runs").a_mm.tolist()
    ([0.5, None], [1])
    """
    folder = Path(folder) if folder is not None else results_folder()
    folder.mkdir(parents=True, exist_ok=True)
    tables = tables or {}
    names = {}
    for tname, frame in tables.items():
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


# ----------------------------------------------------------------------------- report
#: Columns of :func:`format_rows`: (heading, Row attribute, default width in characters).
ROW_COLUMNS = (("item", "item", 26), ("paper", "paper_value", 16),
               ("workbook", "workbook_value", 22), ("kind", "kind", 12),
               ("verdict", "verdict", 12), ("tolerance", "tolerance", 22))


def format_rows(rows: list[Row], widths: dict | None = None) -> str:
    """The rows as a plain-text table (item, paper, workbook, kind, verdict, tolerance), each
    cell wrapped to its column: what a notebook prints of the rows that concern it.

    Parameters
    ----------
    rows : list of Row
    widths : dict of str to int, optional
        Column widths by heading (defaults in :data:`ROW_COLUMNS`).

    Examples
    --------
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
    """Rows counted by kind of evidence and verdict, with how many are identities or bound
    checks (never counted as recomputed values)."""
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
    """Every paper figure the workbook regenerates (``data/paper/figures.csv``: paper, figure,
    what it shows, file stem) with, for each, whether its PNG and PDF are in ``folder``
    (default :func:`softact.paths.figures_dir`).

    >>> [f["file"] for f in figure_index()][:1]
    ['seed000_fig4_published_mpi_time']
    """
    folder = Path(folder) if folder is not None else paths.figures_dir()
    listed = pd.read_csv(paths.paper_dir() / "figures.csv", comment="#", dtype=str)
    return [row | {"present": (folder / f"{row['file']}.png").is_file()
                   and (folder / f"{row['file']}.pdf").is_file()}
            for row in listed.to_dict("records")]
