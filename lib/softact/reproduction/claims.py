"""Rows as data: each seed's claims table, ``data/paper/seedNNN_claims.toml``, built into rows.

An entry's numbers (``args``: quotes ``q:KEY``, cells ``t:TABLE:COLUMN:ROW`` or ``r:COLUMN``,
literals) go through ``derive`` and ``compute`` to its ``check``; its texts are :meth:`str.format`
templates. The format: ``docs/REPRODUCTION_LAYER.md``.

>>> p = Printed("0.807", "mm")
>>> f"{p}", f"{p:t}", f"{p:.1f}", p * 2
('0.807 mm', '0.807', '0.8', 1.614)
>>> derive({"span": "top - floor", "share": "span / top"}, {"top": p, "floor": 0.5})
{'span': 0.30700000000000005, 'share': 0.3804213135068154}
"""

from __future__ import annotations

import ast
import importlib
import inspect
import math
import operator
import tomllib
from pathlib import Path

from softact import paper, paths
from softact.reproduction import checks
from softact.reproduction.common import (LAB, NOT_RUN, OUTSIDE, RECOMPUTED, TWIN, VERDICTS, Row,
                                         half_unit)

__all__ = ["Printed", "KIND", "entries", "derive", "build"]

#: The kinds of evidence by their short names in the tables.
KIND = {"recomputed": RECOMPUTED, "twin": TWIN, "lab": LAB, "outside": OUTSIDE}
#: A passed and a failed check's verdicts by kind (a lab row's verdict is its kind).
_PASS_FAIL = {kind: verdicts[:2] for kind, verdicts in VERDICTS.items()} | {LAB: (LAB, LAB)}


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


_OPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
        ast.Div: operator.truediv, ast.Pow: operator.pow, ast.USub: operator.neg}
_FUNCS = {"min": min, "max": max, "abs": abs, "sqrt": math.sqrt, "round": round}


def _eval(node, ns: dict):
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.Name):
        value = math.pi if node.id == "pi" else ns[node.id]
        return float(value) if isinstance(value, Printed) else value
    if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
        return _OPS[type(node.op)](_eval(node.left, ns), _eval(node.right, ns))
    if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
        return _OPS[type(node.op)](_eval(node.operand, ns))
    func = getattr(node, "func", None)
    if isinstance(node, ast.Call) and getattr(func, "id", "") == "half":
        return half_unit(ns[node.args[0].id])
    if isinstance(node, ast.Call) and getattr(func, "id", "") in _FUNCS:
        return _FUNCS[func.id](*(_eval(a, ns) for a in node.args))
    raise ValueError(f"derive: {ast.unparse(node)!r} is not arithmetic on the row's numbers")


def derive(expressions: dict, ns: dict) -> dict:
    """Each of ``expressions`` (name to arithmetic over ``ns`` and the names before it)
    evaluated in order; a printed number counts as its value, except in ``half``."""
    out = {}
    for name, text in expressions.items():
        out[name] = _eval(ast.parse(text, mode="eval").body, ns | out)
    return out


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
        table = paper.strings(e["each"], folder)
        for k, cells in enumerate(table.to_dict("records"), start=1):
            out += [sub | {"row": cells, "k": k, "group": e.get("group", "paper"),
                           "texts": texts} for sub in e["of"]]
    return out


def _resolve(ref, seed: str, entry: dict, folder, sources: list):
    if not isinstance(ref, str) or ref[:2] not in ("q:", "t:", "r:"):
        return ref
    kind, _, rest = ref.partition(":")
    if kind == "q":
        q = paper.quoted(seed, rest)
        sources.append(q.key)
        return Printed(q.text, q.unit)
    if kind == "r":
        cell = entry["row"][rest]
        return _resolve(cell, seed, entry, folder, sources) if cell[:2] in ("q:", "t:") else (
            Printed(cell))
    table, column, row = rest.split(":")
    return Printed(paper.strings(table, folder)[column].iloc[int(row)])


def _function(name: str):
    module, _, func = name.rpartition(".")
    return getattr(importlib.import_module(f"softact.{module}"), func)


def _row(seed: str, entry: dict, folder, context: dict) -> Row:
    sources = list(entry.get("sources", ()))
    ns = {"k": entry.get("k"), "row": entry.get("row")}
    ns |= {name: _resolve(ref, seed, entry, folder, sources)
           for name, ref in entry.get("args", {}).items()}
    kind, label, outcome = KIND[entry["kind"]], f"seed {seed[-3:]}", ""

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
            return Row(label, text("section"), text("item"), text("paper"), entry["not_run"],
                       kind, NOT_RUN, text("tolerance"), test=entry.get("test", "value"),
                       sources=sources)
        ns |= got
    ns |= derive(entry.get("derive", {}), ns)

    def value(v):
        return [value(x) for x in v] if isinstance(v, list) else (
            ns[v] if isinstance(v, str) and v in ns else v)

    args = {k: value(v) for k, v in entry.get("check_args", {}).items()}
    result = checks.CHECKS[entry["check"]](**args)
    ns = result | ns
    ok = result["ok"]
    kind = KIND.get(result.get("kind"), kind)
    outcome = "lab" if "kind" in result else "fail" if ok is False else ""
    verdict = result["verdict"] if ok is None else entry.get("pass" if ok else "fail",
                                                             _PASS_FAIL[kind][0 if ok else 1])
    return Row(label, text("section"), text("item"), text("paper"), text("workbook"), kind,
               verdict, text("tolerance"), text("evidence"), entry.get("test", "value"), sources)


def build(seed: str, group: str | None = None, folder: str | Path | None = None,
          **context) -> list[Row]:
    """The rows of ``seed``'s claims table (only ``group``'s when given); ``context`` goes to the
    compute functions that take it (``results=...``, a notebook's saved results).

    >>> rows = build("seed002", "paper")
    >>> [r.verdict for r in rows if r.item == "the number of test points"]
    ['agrees']
    """
    return [_row(seed, e, folder, context) for e in entries(seed, folder)
            if group is None or e.get("group", "paper") == group]
