"""Rows as data: each seed's claims table, ``data/paper/seedNNN_claims.toml``, built into rows.

An entry of the table holds a row's fixed part: ``section``, ``item``, ``kind`` (``recomputed``,
``twin``, ``lab`` or ``outside``), ``test``, ``tolerance``, ``sources`` and the texts ``paper``,
``workbook`` and ``evidence`` (``evidence_fail`` when a failed check needs other words), which
are :meth:`str.format` templates over the row's numbers. The numbers come from

* ``args``: names for quoted numbers (``"q:KEY"``, the quote's source is added to the row's),
  table cells (``"t:TABLE:COLUMN:ROW"``, ``ROW`` counted from 0), cells of the row being
  expanded (``"r:COLUMN"``; a cell may itself be a ``q:`` or ``t:`` reference) or literals;
* ``compute``: ``"MODULE.FUNCTION"`` of this package, called with ``args`` by keyword; it returns
  the numbers a model run or a fit gives (a dict), or ``None`` when the notebook results it reads
  are missing (the row is then ``not run`` and says ``not_run``);
* ``check``: a name of :data:`softact.reproduction.checks.CHECKS` and ``check_args``, whose
  strings name numbers above; the check's ``ok`` gives the verdict (``pass`` and ``fail`` name
  other verdicts than the kind's own). A text field ending ``_fail`` replaces the field when
  the check fails, one ending ``_lab`` when the check finds that the row needs the lab's data.

The table's ``[texts]`` are templates shared by its rows (``{NAME}`` in a row's text, unless the
row's numbers hold ``NAME`` themselves).

An entry with ``each = "TABLE"`` and a list ``of`` of entries stands for those entries once per
row of the table (``{k}`` its number from 1, ``{row[COLUMN]}`` its cells).

Examples
--------
>>> p = Printed("0.807", "mm")
>>> f"{p}", f"{p:t}", f"{p:.1f}", p * 2
('0.807 mm', '0.807', '0.8', 1.614)
"""

from __future__ import annotations

import importlib
import inspect
import tomllib
from functools import lru_cache
from pathlib import Path

import pandas as pd

from softact import paths
from softact.reproduction import checks
from softact.reproduction.common import (AGREES, AGREES_OUTSIDE, DISAGREES_OUTSIDE,
                                         DOES_NOT_AGREE, DOES_NOT_HOLD, HOLDS, LAB, NOT_RUN,
                                         OUTSIDE, RECOMPUTED, TWIN, Row, quoted)

__all__ = ["Printed", "KIND", "entries", "build", "paper_table"]

#: The kinds of evidence by their short names in the tables.
KIND = {"recomputed": RECOMPUTED, "twin": TWIN, "lab": LAB, "outside": OUTSIDE}
_PASS_FAIL = {RECOMPUTED: (AGREES, DOES_NOT_AGREE), TWIN: (HOLDS, DOES_NOT_HOLD),
              LAB: (LAB, LAB), OUTSIDE: (AGREES_OUTSIDE, DISAGREES_OUTSIDE)}


class Printed(float):
    """A number (or label) as a paper prints it: a float whose plain format is its printed text
    and unit (``{x}``), ``{x:t}`` the text alone, ``{x:lc}`` the text with a lower-case first
    letter, any other format the float's (NaN for a label)."""

    def __new__(cls, text: str, unit: str = "") -> Printed:
        try:
            value = float(str(text).replace("−", "-"))
        except ValueError:
            value = float("nan")
        obj = super().__new__(cls, value)
        obj.text, obj.unit = str(text), unit
        return obj

    def __format__(self, spec: str) -> str:
        if spec == "":
            return f"{self.text} {self.unit}".strip()
        if spec in ("t", "lc"):
            return self.text if spec == "t" else self.text[:1].lower() + self.text[1:]
        return format(float(self), spec)

    def __str__(self) -> str:
        return format(self, "")


@lru_cache(maxsize=None)
def _table(name: str, folder: str) -> pd.DataFrame:
    return pd.read_csv(Path(folder) / f"{name}.csv", comment="#", dtype=str,
                       keep_default_na=False)


def paper_table(name: str, folder: str | Path | None = None) -> pd.DataFrame:
    """A paper table of ``data/paper/`` (or ``folder``) as printed: every cell a string.

    Examples
    --------
    >>> paper_table("seed002_table7").ISE_kPa2_s.tolist()
    ['4.21', '1.08']
    """
    return _table(name, str(folder if folder is not None else paths.paper_dir())).copy()


def entries(seed: str, folder: str | Path | None = None) -> list[dict]:
    """The entries of ``seed``'s claims table, expanded over the tables they name (each with its
    ``row`` and number ``k``), each with the table's shared ``texts``."""
    doc = tomllib.loads((paths.paper_dir() / f"{seed}_claims.toml").read_text())
    texts = doc.get("texts", {})
    out = []
    for e in doc["row"]:
        if "each" not in e:
            out.append(e | {"texts": texts})
            continue
        table = paper_table(e["each"], folder)
        for k, cells in enumerate(table.to_dict("records"), start=1):
            out += [sub | {"row": cells, "k": k, "group": e.get("group", "paper"),
                           "texts": texts} for sub in e["of"]]
    return out


def _resolve(ref, seed: str, entry: dict, folder, sources: list):
    if not isinstance(ref, str) or ref[:2] not in ("q:", "t:", "r:"):
        return ref
    kind, _, rest = ref.partition(":")
    if kind == "q":
        q = quoted(seed, rest)
        sources.append(q.key)
        return Printed(q.text, q.unit)
    if kind == "r":
        cell = entry["row"][rest]
        return _resolve(cell, seed, entry, folder, sources) if cell[:2] in ("q:", "t:") else (
            Printed(cell))
    table, column, row = rest.split(":")
    return Printed(paper_table(table, folder)[column].iloc[int(row)])


def _function(name: str):
    module, _, func = name.rpartition(".")
    return getattr(importlib.import_module(f"softact.reproduction.{module}"), func)


def _row(seed: str, entry: dict, folder, context: dict) -> Row:
    sources = list(entry.get("sources", ()))
    ns = {"k": entry.get("k"), "row": entry.get("row")}
    ns |= {name: _resolve(ref, seed, entry, folder, sources)
           for name, ref in entry.get("args", {}).items()}
    kind = KIND[entry["kind"]]
    paper = f"seed {seed[-3:]}"

    outcome = ""

    def text(field: str) -> str:
        template = entry.get(f"{field}_{outcome}", entry.get(field, ""))
        shared = {name: t.format(**ns) for name, t in entry["texts"].items()
                  if "{" + name in template and name not in ns}
        return template.format(**ns, **shared)

    if "compute" in entry:
        fn = _function(entry["compute"])
        wanted = inspect.signature(fn).parameters
        given = ns | context | ({"folder": Path(folder)} if folder is not None else {})
        got = fn(**{k: v for k, v in given.items() if k in wanted})
        if got is None:
            return Row(paper, text("section"), text("item"), text("paper"), entry["not_run"],
                       kind, NOT_RUN, text("tolerance"), test=entry.get("test", "value"),
                       sources=sources)
        ns |= got
    def value(v):
        return [value(x) for x in v] if isinstance(v, list) else (
            ns[v] if isinstance(v, str) and v in ns else v)

    args = {k: value(v) for k, v in entry.get("check_args", {}).items()}
    result = checks.CHECKS[entry["check"]](**args)
    ns = result | ns
    ok = result["ok"]
    kind = KIND.get(result.get("kind"), kind)
    outcome = "lab" if "kind" in result else "fail" if ok is False else ""
    if ok is None:
        verdict = result["verdict"]
    else:
        verdict = entry.get("pass", _PASS_FAIL[kind][0]) if ok else entry.get(
            "fail", _PASS_FAIL[kind][1])
    return Row(paper, text("section"), text("item"), text("paper"), text("workbook"), kind,
               verdict, text("tolerance"), text("evidence"), entry.get("test", "value"), sources)


def build(seed: str, group: str | None = None, folder: str | Path | None = None,
          **context) -> list[Row]:
    """The rows of ``seed``'s claims table (only those of ``group`` when given), from the
    tables in ``folder`` (default ``data/paper/``); ``context`` goes to the compute functions
    that take it (``results=...``, a notebook's saved results).

    Examples
    --------
    >>> rows = build("seed002", "paper")
    >>> [r.verdict for r in rows if r.item == "the number of test points"]
    ['agrees']
    """
    return [_row(seed, e, folder, context) for e in entries(seed, folder)
            if group is None or e.get("group", "paper") == group]
