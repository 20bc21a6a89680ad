"""REPRODUCTION.md's verdicts against the report before the claims table (be6eeab): every row
keeps its verdict except the corrections listed here, and the rows added are listed too."""

import csv
import re

import pytest

from softact import paths
from softact import reproduction as rp

#: The second audit's corrections (issue 25): row id -> (verdict before, verdict now).
CHANGED = {
    "000.12": ("does not agree", "agrees"),     # P(H)'s dip is a fifth of the fit's own RMSE
    "001.7": ("holds on the twin", "does not hold on the twin"),   # the claim itself, judged
    "002.5": ("agrees", "does not agree"),      # Table 8's coordinates read to 0.01 mm throughout
    "002.35": ("agrees", "inconsistent within the paper"),   # 6.3's IQR bounds sigma by 0.435 mm
    "002.58": ("unstated in the paper", "inconsistent within the paper"),   # 5.4's 10 s level
    "002.60": ("unstated in the paper", "inconsistent within the paper"),   # the same, fuzzy PID
    "002.84": ("inconsistent within the paper", "agrees"),   # three 5 x 5 tables, 75 rules
    "002.93": ("holds on the twin", "needs the lab's data"),   # both overshoots near zero
}
#: Rows the audit found missing: row id -> (item, verdict).
ADDED = {
    # from the not-results list (II-B's data sheets), re-examined
    "000.45": ("the regulator's output range against the characterisation steps",
               "inconsistent within the paper"),
    "000.46": ("the pressure sensor's range against the loops' pressures", "agrees"),
    "001.15": ("Table 1 against its worked example (row SN, column EN)", "agrees"),
    "002.97": ("Table 3's shut-off pressures against 4.1's 100 kPa rating of the pump/valve assembly",
               "inconsistent within the paper"),
    "002.98": ("the inter-quartile ranges under 0.6 mm against Table 9's sigma",
               "inconsistent within the paper"),
    "002.99": ("Table 8's single-chamber tips against the three cavities 120° apart",
               "inconsistent within the paper"),
    # from the not-results list (Table 2's data sheet), re-examined
    "002.100": ("Table 2's pressure-sensor range against the loop's pressures", "agrees"),
    "002.101": ("Table 2's pump flow rate against Table 3's pump curve",
                "inconsistent within the paper"),
}


def _before() -> list[dict]:
    with open(paths.project_root() / "tests" / "data" / "reproduction_verdicts.csv") as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))


def _expected() -> dict:
    out = {}
    for r in _before():
        old, new = CHANGED.get(r["id"], (r["verdict"], r["verdict"]))
        assert old == r["verdict"], f"{r['id']}: the fixture says {r['verdict']!r}, not {old!r}"
        out[r["id"]] = new
    return out | {k: v for k, (_, v) in ADDED.items()}


def test_the_report_changes_only_the_listed_verdicts():
    text = (paths.project_root() / "REPRODUCTION.md").read_text()
    got = {m[1]: m[2] for m in re.finditer(r"^\| (00\d\.\d+) \|.*\| \*\*(.+?)\*\* \|", text,
                                           re.MULTILINE)}
    want = _expected()
    assert {k: (want.get(k), got.get(k)) for k in want.keys() | got.keys()
            if want.get(k) != got.get(k)} == {}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The rows as the layer builds them with no notebook results."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SOFTACT_OUTPUT", str(tmp_path_factory.mktemp("empty")))
        return rp.rows()


def test_the_rows_that_need_no_results_keep_their_verdicts(built):
    want = {r["item"]: _expected()[r["id"]] for r in _before()}
    want |= {item: v for item, v in ADDED.values()}
    got = {r.item: r.verdict for r in built if r.verdict != rp.NOT_RUN}
    assert {k: (want.get(k), v) for k, v in got.items() if want.get(k) != v} == {}


def test_the_rows_that_need_no_results_are_the_reports_own(built, tmp_path):
    """Every row built without notebook results, its table line and its evidence, is in
    REPRODUCTION.md word for word (the rows that read results say "not run" here)."""
    ours = rp.write_markdown(built, tmp_path / "R.md").read_text().splitlines()
    report = set((paths.project_root() / "REPRODUCTION.md").read_text().splitlines())
    lines = [ln for ln in ours if ln.startswith(("| 00", "- **00")) and "**not run**" not in ln]
    assert len(lines) > 200 and [ln for ln in lines if ln not in report] == []
