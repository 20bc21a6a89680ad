"""Seed 002's tables as data and the reproduction checks against the paper's own formulas."""

import math
import shutil

import numpy as np
import pandas as pd
import pytest

from softact import paths
from softact.materials.yeoh import yeoh_stress
from softact.metrics import pose_error, seed002_checks, sigma_interval

TABLES = [1, 3, 4, 5, 6, 7, 8, 9]


@pytest.fixture(scope="module")
def checks():
    return seed002_checks()


@pytest.mark.parametrize("n", TABLES)
def test_tables_have_source_line_and_unit_columns(n):
    path = paths.paper_dir() / f"seed002_table{n}.csv"
    first = path.read_text().splitlines()[0]
    assert first.startswith("# source: Modeling, Fabrication and Control Optimization Based on "
                            "Fuzzy PID of Multi-Chamber Flexible Mechanisms") and f"Table {n}:" in first
    frame = pd.read_csv(path, comment="#")
    assert not frame.isna().any().any()


def test_transcribed_values_spot_checks():
    t8 = pd.read_csv(paths.paper_dir() / "seed002_table8.csv", comment="#")
    assert len(t8) == 24 and t8.iloc[1].tolist() == [0, 60, 0, -11.41, -9.74, -11.8, -10.05, 4.12]
    t9 = pd.read_csv(paths.paper_dir() / "seed002_table9.csv", comment="#")
    assert t9.sigma_tip_mm.tolist() == [0.35, 0.45, 0.58, 0.72]
    t7 = pd.read_csv(paths.paper_dir() / "seed002_table7.csv", comment="#")
    assert t7.ISE_kPa2_s.tolist() == [4.21, 1.08]
    t3 = pd.read_csv(paths.paper_dir() / "seed002_table3.csv", comment="#")
    assert t3.pwm_pct.tolist() == list(range(100, 10, -10)) and t3.r2.max() == 1.0


def test_every_table8_row_is_checked_and_the_known_disagreements_found(checks):
    rows = checks[checks.source.str.startswith("seed 002 Table 8, row")]
    assert len(rows) == 24
    t8 = pd.read_csv(paths.paper_dir() / "seed002_table8.csv", comment="#")
    np.testing.assert_allclose(rows.recomputed.astype(float),
                               pose_error(t8.x_exp_mm, t8.y_exp_mm, t8.x_sim_mm, t8.y_sim_mm))
    bad = [int(s.split("row ")[1].split(" ")[0]) for s in rows[rows.verdict == "disagrees"].source]
    assert bad == [2, 3, 8, 11, 12, 14, 15, 17, 18, 20, 21, 23, 24]
    # row 2 by hand: |(-0.39, -0.31)| / |(-11.41, -9.74)| = 3.32 %, printed 4.12 %
    assert rows.recomputed.iloc[1] == pytest.approx(100 * math.hypot(0.39, 0.31) / math.hypot(11.41, 9.74))
    mean = checks[checks.quantity.str.startswith("mean E")].iloc[0]
    assert mean.verdict == "disagrees" and mean.recomputed == pytest.approx(3.056, abs=1e-3)


def test_table9_intervals_recomputed_from_sigma(checks):
    rows = checks[checks.source.str.match(r"seed 002 Table 9, \d+ kPa")]
    assert len(rows) == 12
    hi70 = rows[(rows.source == "seed 002 Table 9, 70 kPa") & rows.quantity.str.contains("upper")].iloc[0]
    assert hi70.verdict == "agrees within input rounding"
    assert hi70.recomputed == pytest.approx(float(sigma_interval(0.45, 30)[1]))
    assert (rows.verdict != "disagrees").all()
    popov = checks[checks.source.str.startswith("seed 002 Table 9 vs Fig. 32")]
    assert popov.verdict.tolist() == ["agrees", "agrees", "inconsistent", "inconsistent"]


def test_table7_cannot_be_a_60_kpa_step(checks):
    rows = checks[checks.source.str.startswith("seed 002 Table 7")]
    assert (rows.verdict == "inconsistent").sum() == 5
    ise = rows[rows.quantity.str.startswith("ISE lower bound")]
    np.testing.assert_allclose(ise.recomputed.astype(float), [36 * 0.32, 36 * 0.28])
    vol = rows[rows.quantity.str.startswith("largest volume")].iloc[0]
    assert float(vol.recomputed) < 30.0 < 300.0
    claims = checks[checks.source == "seed 002 Section 5.4 vs Table 7"]
    assert (claims.verdict == "agrees").all() and len(claims) == 6


def test_table1_is_implausible_for_shore_00_20(checks):
    rows = checks[checks.source == "seed 002 Table 1"]
    s62 = rows[rows.quantity.str.contains("6.2")].iloc[0]
    assert s62.recomputed == pytest.approx(float(yeoh_stress(6.2, [0.886022692, 7.401624909e-5])))
    assert 10.9 < s62.recomputed < 11.1 and s62.verdict == "implausible"
    strain = checks[checks.quantity.str.startswith("strain at the ultimate")].iloc[0]
    assert (strain.paper, strain.recomputed, strain.verdict) == (420.0, 520.0, "disagrees")


def test_every_check_states_a_paper_value(checks):
    # a check whose paper prints no number says what the paper states instead (never "nan")
    for row in checks.itertuples(index=False):
        assert isinstance(row.paper, str) or math.isfinite(row.paper), row
    table1 = checks[checks.source == "seed 002 Table 1"]
    assert table1.paper.str.contains("Shore 00-20").sum() == 2


def test_rule_example_against_tables(checks):
    rows = checks[checks.quantity.str.startswith("output set at e = PB")]
    assert rows.paper.tolist() == ["PS", "NB", "PB"] and rows.recomputed.tolist() == ["ZO", "ZO", "PB"]


def test_checks_follow_the_tables(tmp_path):
    for f in paths.paper_dir().glob("seed002_table*.csv"):
        shutil.copy(f, tmp_path / f.name)
    path = tmp_path / "seed002_table8.csv"
    path.write_text(path.read_text().replace(",-10.05,4.12", ",-10.05,3.32"))
    fixed = seed002_checks(tmp_path)
    row2 = fixed[fixed.source.str.startswith("seed 002 Table 8, row 2 ")].iloc[0]
    assert row2.verdict == "agrees"
    assert set(fixed.columns) == {"source", "quantity", "paper", "recomputed", "verdict", "note"}


# Section 5.3 (3), seed 002's text: "Their design follows the Mac Vicar-Whelan heuristics:
# increase k p when |e| is large; add k i only when |e| is small to prevent wind-up; raise k d
# when the error slope is steep to improve phase lead."
CENTRE = {"NB": -1.0, "NS": -0.5, "ZO": 0.0, "PS": 0.5, "PB": 1.0}


def _table(n, folder=None):
    frame = pd.read_csv((folder or paths.paper_dir()) / f"seed002_table{n}.csv", comment="#")
    return frame.set_index("e").loc[list(CENTRE), [f"ec_{c}" for c in CENTRE]].map(CENTRE.get)


def test_tables_4_and_5_act_on_the_sign_of_e_not_on_its_size(checks):
    kp, ki = _table(4).to_numpy(), _table(5).to_numpy()
    for t in (kp, ki):                             # T(-e, -ec) = -T(e, ec), cell by cell
        assert all(t[i, j] == -t[4 - i, 4 - j] for i in range(5) for j in range(5))
    # large positive error (row PB): Table 4 lowers K_p, Table 5 adds K_i
    assert list(kp[4]) == [0.0, -0.5, -0.5, -1.0, -1.0] and list(ki[4]) == [0.0, 0.5, 0.5, 1.0, 1.0]
    rows = checks[checks.source.str.startswith("seed 002 Section 5.3 (3)")].set_index("source")
    p4, p5 = rows.loc["seed 002 Section 5.3 (3) vs Table 4"], rows.loc["seed 002 Section 5.3 (3) vs Table 5"]
    assert p4.paper == "'increase k_p when |e| is large'" and p4.verdict == "inconsistent"
    assert "e = NB: 4 raised, 0 lowered, mean +0.60; e = PB: 0 raised, 4 lowered, mean -0.60" == p4.recomputed
    assert "in 25 of 25 cells" in p4.note and "in 25 of 25 cells" in p5.note
    assert p5.paper.startswith("'add k_i only when |e| is small") and p5.verdict == "inconsistent"
    assert "e = PB: 4 raised, 0 lowered" in p5.recomputed and "e = PS: 1, e = PB: 2" in p5.note
    p6 = rows.loc["seed 002 Section 5.3 (3) vs Table 6"]
    assert p6.verdict == "agrees" and "0 of 10" in p6.note


def test_heuristic_checks_follow_the_tables(tmp_path):
    for f in paths.paper_dir().glob("seed002_table*.csv"):
        shutil.copy(f, tmp_path / f.name)
    # a Table 4 that depends on |e|: the row e = PB mirrored from e = NB, NS from PS
    lines = (tmp_path / "seed002_table4.csv").read_text().splitlines()
    rows = {ln.split(",")[0]: ln for ln in lines[2:]}
    rows["PB"] = "PB," + rows["NB"].split(",", 1)[1]
    rows["PS"] = "PS," + rows["NS"].split(",", 1)[1]
    (tmp_path / "seed002_table4.csv").write_text("\n".join(lines[:2] + list(rows.values())) + "\n")
    assert _table(4, tmp_path).loc["PB"].tolist() == [1.0, 1.0, 0.5, 0.5, 0.0]
    got = seed002_checks(tmp_path).set_index("source")
    assert got.loc["seed 002 Section 5.3 (3) vs Table 4", "verdict"] == "agrees"
    assert got.loc["seed 002 Section 5.3 (3) vs Table 5", "verdict"] == "inconsistent"


def test_heuristic_findings_reach_the_report():
    from softact.reproduction import INCONSISTENT, REPRODUCED, seed002_findings

    got = {f.item: f for f in seed002_findings() if "Section 5.3 (3)" in f.item}
    assert len(got) == 3
    kp = got["seed 002 Section 5.3 (3) vs Table 4: dKp where |e| is large (rows e = NB, PB)"]
    assert kp.paper_value == "'increase k_p when |e| is large'" and kp.verdict == INCONSISTENT
    assert "antisymmetric" in kp.evidence
    assert [f.verdict for f in got.values()] == [INCONSISTENT, INCONSISTENT, REPRODUCED]
