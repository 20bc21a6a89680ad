"""Coverage of the seeds' numbers: every number printed in a seed is in a report row or in a
reasoned list of numbers that are not results.

``data/paper/seeds/`` holds each seed's text, its sections (printed tables checked against their
CSVs) and its listed non-results (formats: ``docs/REPRODUCTION_LAYER.md``). Numbers in a
structural context (:data:`STRUCTURAL`) need no listing.

>>> [n.why for n in extract("E = 3.2 % (Fig. 30), C10 = 0.886")]
['', 'figure, table, equation or section reference', 'part of a name or symbol', '']
"""

from __future__ import annotations

import re
from collections import Counter
from decimal import Decimal
from dataclasses import dataclass, field
from itertools import accumulate
from pathlib import Path

from softact import paths
from softact.paper import quotes, strings

__all__ = ["Number", "extract", "Section", "sections", "Coverage", "check", "STRUCTURAL",
           "seed_text", "table_lines"]

_SCI = r"\d+(?:\.\d+)?\s*×\s*10(?:\^\{?|\s*[−-]|\s+)\s*[−-]?\s*\d+\}?"
_NUM = re.compile(rf"(?P<sci>{_SCI})|(?P<num>\d{{1,3}}(?:,\d{{3}})+(?:\.\d+)?|\d+\.\d+|\.\d+|\d+)")

#: Contexts whose numbers are not results, and why (checked in this order).
STRUCTURAL = [
    ("figure, table, equation or section reference",
     re.compile(r"(?:\b(?:Figs?|Eqs?)\.|\bFigures?|\bTables?|\bTABLE|\bEquations?|\bequations?|"
                r"\bformula|\bSections?|\bSubsection|\bpanel)\s*\(?$")),
    ("figure, table, equation or section reference",
     re.compile(r"(?:\b(?:Figs?|Eqs?)\.|\bFigures?|\bTables?|\bEquations?|\bSections?)\s*"
                r"\d+[a-zA-Z]?(?:\s*(?:,\s*and|,|and|–|-|to|&)\s*(?:(?:Figs?\.|Figures?|Tables?)\s*)?"
                r"\d+[a-zA-Z]?)*\s*(?:,\s*and|,|and|–|-|to|&)\s*(?:(?:Figs?\.|Figures?|Tables?)\s*)?$")),
    ("citation", re.compile(r"\[(?:\d+\s*[,–-]\s*)*$")),
    ("label of an experiment, case or loop",
     re.compile(r"\b(?:Experiment|Case|case|cases|Cases|loop|loops|Loop)\s*(?:\d+\s*"
                r"(?:,|and|-|–|to)\s*)*$")),
]

_NAME = re.compile(r"[A-Za-zµ]")


@dataclass(frozen=True)
class Number:
    """One number printed in a text: where, as printed, and the context that excuses it."""

    text: str
    start: int
    end: int
    why: str = ""

    @property
    def canonical(self) -> str:
        """The number as a comparable string: no thousands separator, ``AeB`` for powers of ten."""
        t = self.text.replace("−", "-")
        if "×" in t:
            m = re.match(r"(\d+(?:\.\d+)?)\s*×\s*10\s*\^?\{?\s*(-?)\s*(\d+)", t)
            return f"{m.group(1)}e{m.group(2)}{int(m.group(3))}"
        return t.replace(",", "")

    @property
    def value(self) -> Decimal:
        """The number's exact decimal value (for comparing with a table's cells)."""
        return Decimal(self.canonical).normalize()


def _in_math(text: str, i: int) -> bool:
    before = text[:i]
    return before.count("$$") % 2 == 1 or before.replace("$$", "").count("$") % 2 == 1


def _why(text: str, m: re.Match) -> str:
    s, e = m.start(), m.end()
    before, after = text[max(0, s - 60):s], text[e:e + 3]
    for why, rx in STRUCTURAL:
        if rx.search(before):
            return why
    if re.search(r"(?:[_^]\{?-?|\{[A-Za-z]=)$", before) or re.match(
            r"(?:\s*,\s*\d+)*\s*,\s*\\dots", text[e:e + 40]):
        return "index, exponent or equation tag in a formula"
    if _in_math(text, s):
        if re.search(r"\\quad\s*\($", before) or re.match(r"\)\s*\$\$", after) \
                or re.search(r"[A-Za-z]\s*[-+]\s*$", before) or re.match(r"\s*[-+]\s*[A-Za-z]\b", after):
            return "index, exponent or equation tag in a formula"
    if (s > 0 and _NAME.match(text[s - 1])) or (e < len(text) and _NAME.match(text[e])):
        return "part of a name or symbol"
    if before.endswith("(") and after.startswith(")"):
        return "number of a list item"
    head = re.match(r"^\s*\d+(?:\.\d+)*\.?\s", text)
    if head and e <= head.end():
        return "heading number"
    return ""


def extract(text: str) -> list[Number]:
    """Every number of ``text`` (signs dropped: a dash is often a range), with the context that excuses it."""
    return [Number(m.group(0), m.start(), m.end(), _why(text, m)) for m in _NUM.finditer(text)]


def seed_text(seed: str, folder: str | Path | None = None) -> str:
    """The kept copy of a seed's text (``data/paper/seeds/SEED.txt``)."""
    folder = Path(folder) if folder is not None else paths.paper_dir() / "seeds"
    return (folder / f"{seed}.txt").read_text(encoding="utf-8")


@dataclass(frozen=True)
class Section:
    """Lines ``[first, last)`` of a seed's text (0-based) under one section marker."""

    name: str
    first: int
    last: int
    table: str
    layout: str


def sections(seed: str, folder: str | Path | None = None) -> list[Section]:
    """The seed's text cut at the markers of ``seeds/SEED_sections.csv``."""
    folder = Path(folder) if folder is not None else paths.paper_dir() / "seeds"
    lines = seed_text(seed, folder).splitlines()
    spec = strings(f"{seed}_sections", folder)
    starts, pos = [], 0
    for i, row in enumerate(spec.itertuples(index=False), start=2):
        hit = next((k for k in range(pos, len(lines))
                    if lines[k].strip().startswith(row.starts_with)), None)
        if hit is None:
            raise ValueError(f"{folder / (seed + '_sections.csv')}: row {i}: no line after line "
                             f"{pos} starts with {row.starts_with!r}")
        starts.append((hit, row))
        pos = hit + 1
    out = [Section("before the first marker", 0, starts[0][0], "", "")] if starts[0][0] else []
    for j, (k, row) in enumerate(starts):
        last = starts[j + 1][0] if j + 1 < len(starts) else len(lines)
        out.append(Section(row.section, k, last, row.table, row.layout))
    return out


def _squash(text: str) -> str:
    """A printed table line reduced to its digits, points and minus signs (letters dropped)."""
    t = text.replace("−", "-")
    t = re.sub(r"(\d+(?:\.\d+)?)\s*×\s*10\s*-\s*(\d+)", lambda m: f"{m.group(1)}e-{m.group(2)}", t)
    return re.sub(r"[^0-9.\-e]", "", re.sub(r"[A-Za-df-z±–]", "", t))


def _csv_cell(s: str) -> str:
    s = s.strip()
    m = re.fullmatch(r"(-?\d+(?:\.\d+)?)e([-+]?)0*(\d+)", s)
    return f"{m.group(1)}e{'-' if m.group(2) == '-' else ''}{m.group(3)}" if m else s


def table_lines(seed: str, sec: Section, lines: list[str]) -> tuple[set, list[str]]:
    """Check a printed table against its CSV; returns the matched line numbers and problems."""
    frame = strings(sec.table)
    body = list(range(sec.first + 1, sec.last))
    problems, matched = [], set()
    if sec.layout == "rows":
        has_letters = not any(re.search(r"\d", c) for c in frame.iloc[:, -1])
        want = []
        for _, r in frame.iterrows():
            cells = [_csv_cell(c) for c in r.tolist()]
            if has_letters:
                cells = cells[1:]                       # rule tables print no row label
                want.append("".join(cells))
            else:
                want.append(_squash("".join(cells)))
        pos = 0
        for k, w in enumerate(want):
            hit = next((i for i in body[pos:] if (lines[i].strip() if has_letters
                                                  else _squash(lines[i])) == w), None)
            if hit is None:
                problems.append(f"{sec.table}.csv row {k + 1} ({w!r}) is not printed in "
                                f"{sec.name}")
                continue
            matched.add(hit)
            pos = body.index(hit) + 1
    elif sec.layout == "cells":
        block = [i for i in body if "\t" in lines[i] and re.search(r"\d", lines[i])]
        printed = Counter(abs(n.value) for i in block for n in extract(lines[i]))
        cells = Counter(abs(Decimal(c.strip()).normalize()) for col in frame.columns
                        for c in frame[col] if re.fullmatch(r"-?[\d.]+(?:e-?\d+)?", c.strip()))
        if printed != cells:
            problems.append(f"{sec.name}: printed numbers and {sec.table}.csv differ: only "
                            f"printed {dict(printed - cells)}, only in the CSV {dict(cells - printed)}")
        matched.update(block)
    else:
        problems.append(f"{sec.name}: unknown table layout {sec.layout!r}")
    return matched, problems


@dataclass
class Coverage:
    """Result of :func:`check` for one seed."""

    seed: str
    covered: list = field(default_factory=list)       # (section, number, by)
    not_results: list = field(default_factory=list)   # (section, number, reason)
    structural: list = field(default_factory=list)    # (section, number, why)
    uncovered: list = field(default_factory=list)     # (section, line, number, context)
    problems: list = field(default_factory=list)

    def summary(self) -> str:
        """How the seed's numbers are accounted for (a clause of the report's coverage note)."""
        return (f"{self.seed}: {len(self.covered)} in rows, {len(self.not_results)} listed as not "
                f"results, {len(self.structural)} references, indices or names"
                + (f", **{len(self.uncovered)} uncovered**" if self.uncovered else ""))


def _not_results(seed: str, folder: Path) -> list[tuple]:
    path = folder / f"{seed}_not_results.csv"
    frame = strings(f"{seed}_not_results", folder)
    if "line_contains" not in frame:
        frame["line_contains"] = ""
    out = []
    for i, row in enumerate(frame.itertuples(index=False), start=2):
        if not row.reason.strip():
            raise ValueError(f"{path}: row {i}: every entry needs a reason")
        out.append((i, row.section, row.numbers.split(), row.reason, row.line_contains))
    return out


def check(seed: str, used: set, folder: str | Path | None = None) -> Coverage:
    """Every number of ``seed``'s text against the rows' sources ``used`` and the lists.

    ``used``: quote keys (``"seed000_text:eps_mm"``), tables (``"seed002_table8"``) or table
    columns (``"seed002_table7:t_r_s"``).
    """
    folder = Path(folder) if folder is not None else paths.paper_dir() / "seeds"
    text = seed_text(seed, folder)
    lines = text.splitlines()
    offsets = [0, *accumulate(len(ln) + 1 for ln in lines)]
    cov = Coverage(seed)
    secs = sections(seed, folder)
    line_sec = {k: s for s in secs for k in range(s.first, s.last)}
    # quotes: spans of the used ones
    spans = []
    for key, q in quotes(seed).items():
        where = [m.start() for m in re.finditer(re.escape(q.quote), text)]
        in_sec = [p for p in where if line_sec[text.count("\n", 0, p)].name == q.section]
        if not in_sec:
            cov.problems.append(f"{seed}_text.csv {key}: quote {q.quote!r} not found in section "
                                f"{q.section} ({len(where)} occurrence(s) elsewhere)")
            continue
        if q.key in used:
            spans += [(p, p + len(q.quote), q) for p in in_sec]
    # tables
    table_cover = {}
    for s in secs:
        if s.table:
            matched, probs = table_lines(seed, s, lines)
            cov.problems += probs
            cols = strings(s.table).columns
            unused = [c for c in cols if s.table not in used and f"{s.table}:{c}" not in used]
            table_cover.update({k: (s.table, unused) for k in matched})
    entries = _not_results(seed, folder)
    hits = Counter()
    for k, ln in enumerate(lines):
        s = line_sec[k]
        for n in extract(ln):
            pos = offsets[k] + n.start
            canon = n.canonical.lstrip("-")
            if k in table_cover:
                name, unused = table_cover[k]
                if unused:
                    listed = [e for e in entries if e[1] == s.name and "*" in e[2]]
                    if not listed:
                        cov.uncovered.append((s.name, k + 1, n.text, f"table {name}: columns "
                                              f"{unused} used by no row"))
                        continue
                    hits[listed[0][0], "*"] += 1
                    cov.not_results.append((s.name, n.text, listed[0][3]))
                else:
                    cov.covered.append((s.name, n.text, name))
                continue
            by = [q.key for a, b, q in spans if a <= pos < b
                  and (q.text == "*" or q.text.replace("−", "-").lstrip("-") == canon)]
            if by:
                cov.covered.append((s.name, n.text, by[0]))
                continue
            listed = [(e, t) for e in entries if e[1] == s.name and e[4] in ln for t in e[2]
                      if t in (canon, n.text, "*")]
            listed.sort(key=lambda et: not et[0][4])          # lines named first
            if listed:
                (e, t), = listed[:1]
                hits[e[0], t] += 1
                cov.not_results.append((s.name, n.text, e[3]))
                continue
            if n.why:
                cov.structural.append((s.name, n.text, n.why))
                continue
            ctx = ln[max(0, n.start - 40):n.end + 40]
            cov.uncovered.append((s.name, k + 1, n.text, ctx))
    for i, sec, numbers, _, _ in entries:
        stale = [t for t in numbers if not hits[i, t]]
        if stale:
            cov.problems.append(f"{seed}_not_results.csv row {i} ({sec}): {' '.join(stale)} "
                                "matches no number left uncovered: remove it")
    return cov
