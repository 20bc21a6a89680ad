"""Every number printed in the seeds is in a report row or in a reasoned list of non-results."""

import hashlib
import shutil

import pytest

from softact import paths
from softact import reproduction as rp
from softact.reproduction import coverage

SEEDS = ("seed000", "seed001", "seed002")


@pytest.fixture(scope="module")
def used(tmp_path_factory):
    """The sources of every row, built with no notebook results (those rows say "not run")."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SOFTACT_OUTPUT", str(tmp_path_factory.mktemp("empty")))
        return {s for r in rp.rows() for s in r.sources}


@pytest.mark.parametrize("seed", SEEDS)
def test_every_printed_number_is_covered_or_listed(used, seed, capsys):
    c = coverage.check(seed, used)
    with capsys.disabled():
        print(f"\n{c.summary()}")
    assert not c.problems, "\n".join(c.problems)
    assert not c.uncovered, "\n".join(f"{s} line {ln}: {n!r} in ...{ctx}..."
                                      for s, ln, n, ctx in c.uncovered)
    assert len(c.covered) > 50


def test_the_kept_texts_are_the_seeds():
    note = (paths.paper_dir() / "seeds" / "SOURCE.md").read_text()
    for seed in SEEDS:
        digest = hashlib.sha256((paths.paper_dir() / "seeds" / f"{seed}.txt").read_bytes()).hexdigest()
        assert digest in note, f"{seed}.txt differs from the copy SOURCE.md records"


def test_extraction_and_context():
    got = coverage.extract("C10 = 0.886 MPa and C20 = 7.40 × 10−5 MPa (Table 1), 14,000 tries "
                           "in [12, 13] over 5.537×10^{-8} and 2 × 100 %")
    assert [(n.text, n.why) for n in got] == [
        ("10", "part of a name or symbol"), ("0.886", ""), ("20", "part of a name or symbol"),
        ("7.40 × 10−5", ""), ("1", "figure, table, equation or section reference"),
        ("14,000", ""), ("12", "citation"), ("13", "citation"), ("5.537×10^{-8}", ""),
        ("2", ""), ("100", "")]
    assert got[3].canonical == "7.40e-5" and got[5].canonical == "14000"


def _copy_seeds(tmp_path):
    seeds = tmp_path / "seeds"
    shutil.copytree(paths.paper_dir() / "seeds", seeds)
    return seeds


def test_an_uncovered_number_fails(tmp_path, used):
    seeds = _copy_seeds(tmp_path)
    text = (seeds / "seed000.txt").read_text(encoding="utf-8")
    marker = "These results highlight the limitations"
    (seeds / "seed000.txt").write_text(text.replace(marker, "It took 123.45 s. " + marker),
                                       encoding="utf-8")
    got = coverage.check("seed000", used, seeds)
    assert [(s, n) for s, _, n, _ in got.uncovered] == [("Abstract", "123.45")]


def test_an_unused_quote_leaves_its_number_uncovered(used):
    got = coverage.check("seed000", used - {"seed000_text:mae_full_inflation_mpi"})
    assert [(s, n) for s, _, n, _ in got.uncovered] == [("III-B", "0.807")]


def test_a_stale_entry_and_a_mistranscribed_table_are_reported(tmp_path, monkeypatch, used):
    seeds = _copy_seeds(tmp_path)
    with open(seeds / "seed001_not_results.csv", "a") as f:
        f.write('3.2,77.7,"a number that is not there",\n')
    got = coverage.check("seed001", used, seeds)
    assert any("77.7 matches no number" in p for p in got.problems)
    paper = tmp_path / "paper"
    shutil.copytree(paths.paper_dir(), paper)
    t9 = paper / "seed002_table9.csv"
    t9.write_text(t9.read_text().replace("80,0.58,1.74", "80,0.59,1.74"))
    monkeypatch.setattr(paths, "paper_dir", lambda: paper)
    got = coverage.check("seed002", used, paper / "seeds")
    assert any("seed002_table9.csv row 3" in p for p in got.problems)


def test_the_report_note_counts_each_list(used):
    c = coverage.Coverage("seed009", covered=[1, 2, 3], not_results=[1], structural=[1, 2])
    assert c.summary() == ("seed009: 3 in rows, 1 listed as not results, 2 references, indices "
                           "or names")
    c.uncovered.append(("III-B", 4, "0.5", "..."))
    assert c.summary().endswith("indices or names, **1 uncovered**")
    # the report's note is the three seeds' clauses and their total in rows (259 + 71 + 409)
    note = rp.coverage_summary([rp.Row("seed 000", "x", "x", "1", "1", rp.RECOMPUTED, rp.AGREES,
                                       "t", "e", sources=tuple(used))])
    line = next(ln for ln in (paths.project_root() / "REPRODUCTION.md").read_text().splitlines()
                if ln.startswith("Coverage of"))
    assert note == line and note.endswith(". 739 printed numbers appear in a row.")
