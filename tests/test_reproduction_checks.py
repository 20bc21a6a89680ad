"""The named checks of the claims tables, each on a case computed by hand, and the table format."""

import pytest

from softact.reproduction import checks, claims, common


def test_rounds_to_at_the_printed_precision():
    assert checks.rounds_to(70.67, "71")["ok"] and not checks.rounds_to(70.4, "71")["ok"]
    assert checks.rounds_to(0.45, "1.35", scale=3) == {"ok": True, "value": 1.35}
    assert not checks.rounds_to(0.45, "1.36", scale=3)["ok"]
    assert checks.rounds_to([99.73, 2.16], ["99.7", "2.2"])["ok"]
    assert not checks.rounds_to([99.73, 2.26], ["99.7", "2.2"])["ok"]
    assert checks.rounds_to(3.0, claims.Printed("3.0", "%"))["ok"]      # the text, not the unit


def test_overlaps_rounding():
    # 2.98 stands for 2.975-2.985: 3.013-3.299 misses it, 2.97-3.1 holds it
    assert not checks.overlaps_rounding(3.013, 3.299, "2.98")["ok"]
    assert checks.overlaps_rounding(2.97, 3.1, "2.98")["ok"]
    assert checks.overlaps_rounding(2.986, 3.1, "2.98")["ok"] is False
    assert checks.overlaps_rounding(3.85, 3.9, "3.8")["ok"]                # 3.75-3.85
    assert checks.overlaps_rounding(1, 2, "3.8")["half"] == pytest.approx(0.05)


def test_improvement_and_reduction():
    # 1 - 0.807 / 2.79 = 71.08 %; Table 7: 1 - 0.25 / 0.42 = 40.48 %
    assert checks.improvement(2.79, 0.807, 71)["value"] == pytest.approx(71.0753, abs=1e-4)
    assert checks.improvement(0.42, 0.25, 40)["ok"] and not checks.improvement(0.42, 0.25, 41)["ok"]
    r = checks.reduction_at_least(100.0, 80.0, 45)              # 20 % against half of 45 %
    assert r == {"ok": False, "value": pytest.approx(20.0), "needed": 22.5}
    assert checks.reduction_at_least(100.0, 77.0, 45)["ok"]
    # below the floor only when both are: 0.0005 and 0.0025 kPa need the lab, 0.5 and 0.005 not
    assert checks.reduction_at_least(0.0005, 0.0025, 40, floor=0.01)["kind"] == "lab"
    assert checks.reduction_at_least(0.5, 0.005, 40, floor=0.01)["ok"] is True
    assert checks.suppressed(6.5, 1.8, 2.0, floor=2.0)["ok"] is True
    assert checks.suppressed(0.23, 0.12, 2.0, floor=2.0)["verdict"] == common.LAB


def test_bound_between_identity_count_reading():
    assert checks.bound(0.45, 0.4354) == {"ok": False, "value": 0.45, "limit": 0.4354,
                                          "margin": pytest.approx(-0.0146)}
    assert checks.bound(11.52, 4.21, "below")["ok"] and not checks.bound(4.21, 11.52, "below")["ok"]
    with pytest.raises(ValueError, match="side"):
        checks.bound(1, 2, "over")
    assert checks.between(0.41, 0.4, 0.6)["ok"] and not checks.between(0.61, 0.4, 0.6)["ok"]
    assert checks.between(0.4, 0.4, 0.6)["ok"] and checks.between(0.6, 0.4, 0.6)["ok"]   # closed
    assert checks.identity(20.0, 2 * 10.0)["ok"] and not checks.identity(20.0, 20.1)["ok"]
    assert checks.identity(["ZO", "PB"], ["ZO", "PB"])["ok"]
    assert not checks.identity(["ZO", "PB"], ["ZO", "PS"])["ok"]
    assert checks.identity(claims.Printed("0.35", "mm"), claims.Printed("0.35"))["ok"]
    assert checks.count(75, 75) == {"ok": True, "count": 75} and not checks.count(75, 125)["ok"]
    assert not checks.count(125, 75)["ok"]
    assert checks.reading(common.UNSTATED) == {"ok": None, "verdict": common.UNSTATED}


def test_derive_evaluates_the_tables_arithmetic_in_order():
    # by hand: 100 (1 - 0.807 / 2.79) = 71.075 %; over the rounding (0.8075 / 2.785) = 71.005 %
    a, b = claims.Printed("0.807", "mm"), claims.Printed("2.79", "mm")
    got = claims.derive({"value": "(1 - a / b) * 100", "lo": "(1 - (a + half(a)) / (b - half(b)))"
                         " * 100", "span": "max(a, b) - min(a, b)", "c": "2 * pi * r_out",
                         "kpa": "round(fuzzy / 100 * step, 12)", "iae": "sqrt(level * ise)"},
                        {"a": a, "b": b, "r_out": 10, "fuzzy": 1.8, "step": 60.0, "level": 10.0,
                         "ise": 4.21})
    assert got["value"] == pytest.approx(71.0753, abs=1e-4)
    assert got["lo"] == pytest.approx(100 * (1 - 0.8075 / 2.785))
    assert got["span"] == pytest.approx(1.983) and type(got["span"]) is float
    assert got["c"] == pytest.approx(62.8319, abs=1e-4) and got["kpa"] == 1.08
    assert got["iae"] == pytest.approx(6.488, abs=1e-3)
    for bad in ("a.text", "a % 2", "open(a)"):
        with pytest.raises(ValueError, match="not arithmetic"):
            claims.derive({"x": bad}, {"a": a})


def test_printed_numbers_format_as_printed():
    p = claims.Printed("5.6", "mm")
    assert (f"{p}", f"{p:t}", f"{p:.2f}", p + 1) == ("5.6 mm", "5.6", "5.60", pytest.approx(6.6))
    assert str(claims.Printed("*")) == "*"


@pytest.fixture
def table(tmp_path, monkeypatch):
    """A claims table of two rows for seed002 in a copy of data/paper."""
    import shutil

    from softact import paths

    paper = tmp_path / "paper"
    shutil.copytree(paths.paper_dir(), paper)
    monkeypatch.setattr(paths, "paper_dir", lambda: paper)
    claims.paper._strings.cache_clear()
    (paper / "seed002_claims.toml").write_text('''
[[row]]
section = "6.2"
item = "test points"
kind = "recomputed"
test = "identity"
sources = ["seed002_table8"]
args = { points = "q:table8_points", n = 24 }
check = "count"
check_args = { n = "n", expected = "points" }
paper = "{points:t} points"
workbook = "{n} rows"
tolerance = "a count"
evidence = "the rows"
[[row]]
each = "seed002_table9"
[[row.of]]
section = "Table 9"
item = "{k}: {row[p_kPa]} kPa"
kind = "recomputed"
args = { sigma = "r:sigma_tip_mm", limit = 0.5 }
check = "bound"
check_args = { value = "sigma", limit = "limit" }
fail = "inconsistent within the paper"
paper = "{sigma}"
workbook = "{margin:+.2f}"
tolerance = "a bound"
evidence = "below"
evidence_fail = "above"
''')
    yield paper
    claims.paper._strings.cache_clear()


def test_a_claims_table_builds_its_rows(table):
    rows = claims.build("seed002")
    assert [(r.item, r.verdict) for r in rows] == [
        ("test points", common.AGREES), ("1: 60 kPa", common.AGREES), ("2: 70 kPa", common.AGREES),
        ("3: 80 kPa", common.INCONSISTENT), ("4: 90 kPa", common.INCONSISTENT)]
    assert rows[0].sources == ("seed002_table8", "seed002_text:table8_points")
    assert rows[0].paper_value == "24 points" and rows[3].workbook_value == "-0.08"
    assert (rows[1].evidence, rows[3].evidence) == ("below", "above")
