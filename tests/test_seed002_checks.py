"""Seed 002's tables as data and its rows in the reproduction layer."""

import math
import shutil

import numpy as np
import pandas as pd
import pytest

from softact import metrics, paths
from softact.control import PID
from softact.materials.yeoh import tube_pressure_kpa, yeoh_stress
from softact.metrics import pose_error, sigma_interval
from softact.plants.pressure_loop import PressureLoopPlant
from softact.protocols import seed002 as protocol002
from softact.reproduction import common, seed002
from softact.results import Results

TABLES = [1, 3, 4, 5, 6, 7, 8, 9]


@pytest.fixture(scope="module")
def rows():
    return {r.item: r for r in seed002.paper_rows()}


def _copy_tables(tmp_path):
    for f in paths.paper_dir().glob("seed002_*.csv"):
        shutil.copy(f, tmp_path / f.name)
    return tmp_path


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


def _e_rows(rows):
    return [r for k, r in rows.items() if k.startswith("Table 8 row")]


def test_every_table8_row_is_checked_and_the_known_disagreements_found(rows):
    e_rows = _e_rows(rows)
    assert len(e_rows) == 24
    t8 = pd.read_csv(paths.paper_dir() / "seed002_table8.csv", comment="#")
    got = [float(r.workbook_value.split(" %")[0]) for r in e_rows]
    np.testing.assert_allclose(got, pose_error(t8.x_exp_mm, t8.y_exp_mm, t8.x_sim_mm, t8.y_sim_mm),
                               atol=5e-4)
    bad = [int(r.item.split("row ")[1].split(" ")[0]) for r in e_rows
           if r.verdict == common.DOES_NOT_AGREE]
    # row 5 (issue 25): its coordinates to 0.01 mm, like every other row, give 3.013-3.299 %
    assert bad == [2, 3, 5, 8, 11, 12, 14, 15, 17, 18, 20, 21, 23, 24]
    # row 2 by hand: |(-0.39, -0.31)| / |(-11.41, -9.74)| = 3.32 %, printed 4.12 %
    assert got[1] == pytest.approx(100 * math.hypot(0.39, 0.31) / math.hypot(11.41, 9.74), abs=5e-4)
    mean = rows["mean E over the 24 points of Table 8"]
    assert mean.verdict == common.DOES_NOT_AGREE and "3.056 %" in mean.workbook_value


def test_table8_simulation_is_a_uniform_scaling_of_the_experiment(rows):
    k, sd, n = protocol002.scale_factor()
    # by hand on four rows: 17.1 / 16.57, 45.15 / 43.87, -48.3 / -46.89, 39.82 / 38.66
    by_hand = np.array([17.1 / 16.57, 45.15 / 43.87, 48.3 / 46.89, 39.82 / 38.66])
    assert abs(by_hand - k).max() < 0.003 and round(k, 4) == 1.0306 and round(sd, 4) == 0.0009
    assert n == 40
    r = rows["Table 8: simulated tip against experimental tip"]
    assert r.verdict == common.DOES_NOT_AGREE and "1.0306 x" in r.workbook_value


def test_table9_intervals_recomputed_from_sigma(rows):
    hi70 = rows["Table 9, 70 kPa: 95% interval of sigma, upper end"]
    assert hi70.verdict == common.AGREES and hi70.workbook_value.startswith(
        f"{float(sigma_interval(0.45, 30)[1]):.4f}")
    bands = [r for k, r in rows.items() if k.startswith("Table 9,") and k.endswith("sigma band")]
    assert len(bands) == 4 and all(r.test == "identity" for r in bands)
    popov = [rows[f"Table 9 vs Fig. 32, {p} kPa: sigma allowed by errors in [0, 1] mm"].verdict
             for p in (60, 70, 80, 90)]
    # with 6.3's IQR under 0.6 mm the bound is 0.435 mm, below 70 kPa's 0.45 mm (issue 25)
    assert popov == [common.AGREES, common.INCONSISTENT, common.INCONSISTENT, common.INCONSISTENT]
    # Popoviciu's bound is attained by 15 zeros and 15 ones
    assert metrics.sigma_bound(30) == pytest.approx(np.std([0.0] * 15 + [1.0] * 15, ddof=1))


def test_sigma_allowed_by_the_median_and_the_iqr():
    # by hand: 16 zeros (median 0), x_17..x_23 <= 0.6 (x_23 the upper quartile), x_24..x_30 <= 1;
    # 13 zeros, three at 0.6 and seven at 1: mean 8.8 / 30, sum of squares 8.08
    sd = math.sqrt((8.08 - 8.8 ** 2 / 30) / 29)
    got = metrics.sigma_allowed(30, 1.0, 0.0, 0.6)
    assert got["bound"] == pytest.approx(sd) and round(sd, 4) == 0.4354
    assert got["bound"] >= max(np.std([0.0] * (16 + 7 - m) + [0.6] * m + [1.0] * 7, ddof=1)
                               for m in range(8)) - 1e-12
    assert metrics.sigma_allowed(30, 1.0, 0.0, 1.0)["bound"] < metrics.sigma_bound(30)
    with pytest.raises(ValueError, match="median"):
        metrics.sigma_allowed(30, 1.0, 0.2, 0.6)


def test_table7_cannot_be_a_60_kpa_step(rows):
    ise = [rows[f"Table 7, {c}: ISE against its own rise time"] for c in ("conventional PID",
                                                                          "fuzzy PID")]
    assert [r.verdict for r in ise] == [common.INCONSISTENT] * 2
    assert ise[0].workbook_value == f"ISE >= {36 * 0.32:.2f} kPa^2 s"
    window = rows["Table 7, conventional PID: integration window of ISE and IAE"]
    # 5.4: the step is a 10 s level of the square wave; by hand sqrt(10 x 4.21) = 6.488 < 18.9
    assert window.verdict == common.INCONSISTENT and "= 6.49 kPa s" in window.workbook_value
    assert protocol002.step_integrals(0.32, 4.21, 6.4, 60.0, 10.0)["iae_max"] > 6.4
    vol = rows["Table 7's rise time against the pump and the accumulator"]
    assert vol.verdict == common.INCONSISTENT and float(vol.workbook_value.split("at most ")[1]
                                                         .split(" mL")[0]) < 30.0
    claims = [r for k, r in rows.items() if k.startswith("Table 7: reduction of")]
    assert len(claims) == 4 and all(r.verdict == common.AGREES for r in claims)


def test_table1_is_judged_against_outside_data(rows):
    r = rows["Table 1: uniaxial nominal stress at the ultimate stretch"]
    s62 = float(yeoh_stress(6.2, [0.886022692, 7.401624909e-5]))
    assert r.kind == common.OUTSIDE and r.verdict == common.DISAGREES_OUTSIDE
    assert r.workbook_value.startswith(f"{s62:.2f} MPa") and "Ecoflex 00-20" in r.evidence
    strain = rows["strain limit from the ultimate stretch"]
    assert strain.verdict == common.INCONSISTENT and "520 %" in strain.workbook_value
    sf = rows["safety factor of the strain limit over the simulated wall strain"]
    assert sf.verdict == common.AGREES and "2.21" in sf.workbook_value


def test_tube_pressure_against_the_neo_hookean_closed_form():
    c10, a, b, lam = 0.2, 3.5, 5.0, 1.8
    lb = math.sqrt(1 + (lam ** 2 - 1) * a ** 2 / b ** 2)
    closed = 1000 * (2 * c10 * math.log(lam / lb) + c10 * (lb ** -2 - lam ** -2))
    assert tube_pressure_kpa(lam, c10, 0.0, a, b) == pytest.approx(closed, rel=1e-9)


def test_bending_angles_against_table8_and_the_new_rows(rows):
    bend = rows["Fig. 11: single-chamber bending angles of the simulation"]
    assert bend.verdict == common.UNSTATED and "Table 8 gives 2.64" in bend.workbook_value
    ratio = (1 - math.cos(math.radians(82))) / math.radians(82) / (
        (1 - math.cos(math.radians(16))) / math.radians(16))
    assert f"{ratio:.2f}" in bend.workbook_value
    assert rows["maximum simulated wall strain at 90 kPa"].verdict == common.DOES_NOT_AGREE


def test_rule_example_and_heuristics(rows):
    ex = [rows[f"the rule at e = PB, ec = NB: {w}"] for w in ("dKp", "dKi", "dKd")]
    assert [r.verdict for r in ex] == [common.INCONSISTENT, common.INCONSISTENT, common.AGREES]
    assert [r.workbook_value for r in ex] == ["Table 4: ZO", "Table 5: ZO", "Table 6: PB"]
    kp = rows["Table 4 against 'increase k_p when |e| is large'"]
    assert kp.verdict == common.INCONSISTENT and "in 25 of 25 cells" in kp.evidence
    assert kp.workbook_value == "e = NB: 4 raised, 0 lowered; e = PB: 0 raised, 4 lowered"
    assert rows["Table 6 against 'raise k_d when the error slope is steep'"].verdict == common.AGREES


def test_rows_follow_the_tables(tmp_path):
    folder = _copy_tables(tmp_path)
    path = folder / "seed002_table8.csv"
    path.write_text(path.read_text().replace(",-10.05,4.12", ",-10.05,3.32"))
    lines = (folder / "seed002_table4.csv").read_text().splitlines()
    table = {ln.split(",")[0]: ln for ln in lines[2:]}
    table["PB"] = "PB," + table["NB"].split(",", 1)[1]          # a Table 4 that acts on |e|
    table["PS"] = "PS," + table["NS"].split(",", 1)[1]
    (folder / "seed002_table4.csv").write_text("\n".join(lines[:2] + list(table.values())) + "\n")
    got = {r.item: r for r in seed002.paper_rows(folder)}
    assert got["Table 8 row 2 (p_A/p_B/p_C = 0/60/0 kPa): error E of Eq. 18"].verdict == common.AGREES
    assert got["Table 4 against 'increase k_p when |e| is large'"].verdict == common.AGREES


def test_eq6_does_not_reproduce_table3(rows):
    r = rows["Eq. 6: the cubic in PWM of each pump coefficient"]
    assert r.verdict == common.DOES_NOT_AGREE
    # by hand: a0(100) = 6.50e-4 100^3 - 0.15 100^2 + 11.14 100 - 105.22 = 158.8, Table 3: 187.24
    assert 6.50e-4 * 1e6 - 0.15 * 1e4 + 11.14 * 100 - 105.22 == pytest.approx(158.78)
    assert rows["Eq. 7 is Eq. 6 substituted into Eq. 4"].verdict == common.AGREES


def _loop_results(fz_ts, pid_ts):
    t7 = pd.DataFrame([{"plant": p, "controller": c, "t_r_s": 5.3, "t_s_s": ts, "M_p_pct": mp,
                        "e_ss_kPa": 0.05, "ISE_kPa2_s": 9000.0, "IAE_kPa_s": 150.0,
                        "TV_pct_pwm": 300.0}
                       for p in ("seed 002 (300 mL)", "small volume (10 mL)")
                       for c, ts, mp in (("PID", pid_ts, 0.23), ("fuzzy PID", fz_ts, 0.12))])
    stair = pd.DataFrame({"controller": ["PID", "fuzzy PID"], "t_s_s": [1.0, 1.2]})
    square = pd.DataFrame({"controller": ["PID", "fuzzy PID"], "direction": ["inflation"] * 2,
                           "t_r_s": [1.0, 0.9]})
    return Results("07_pressure_loop", {"main_plant": "seed 002 (300 mL)",
                                               "plant": {"accumulator_ml": 300.0}},
                          {"table7": t7, "staircase": stair, "square": square}, None)


def test_the_22_percent_claim_is_judged_against_its_margin():
    got = {r.item: r for r in seed002.pressure_loop_rows(_loop_results(6.548, 6.568))}
    ts = got["fuzzy PID reduces the settling time on the 20 -> 80 kPa step"]
    assert ts.kind == common.TWIN and ts.verdict == common.DOES_NOT_HOLD and "+0.3 %" in ts.workbook_value
    got = {r.item: r for r in seed002.pressure_loop_rows(_loop_results(5.0, 6.568))}
    assert got["fuzzy PID reduces the settling time on the 20 -> 80 kPa step"].verdict == common.HOLDS
    assert got["fuzzy PID against PID on the staircase (Fig. 26)"].verdict == common.DOES_NOT_HOLD
    assert got["fuzzy PID against PID on the square wave (Fig. 27)"].verdict == common.HOLDS


def _overshoot_results(pid_mp, fuzzy_mp):
    t7 = pd.DataFrame({"plant": ["main"] * 2, "controller": ["PID", "fuzzy PID"],
                       "t_r_s": [5.3, 5.3], "t_s_s": [6.57, 6.55], "M_p_pct": [pid_mp, fuzzy_mp],
                       "e_ss_kPa": [0.0005, 0.0025], "ISE_kPa2_s": [6792, 6793],
                       "IAE_kPa_s": [179.7, 179.6], "TV_pct_pwm": [84.8, 173.9]})
    steps = pd.DataFrame({"controller": ["PID", "fuzzy PID"], "direction": ["inflation"] * 2,
                          "t_s_s": [2.0, 1.0], "t_r_s": [2.0, 1.0]})
    return Results("07_pressure_loop", {"main_plant": "main"},
                          {"table7": t7, "staircase": steps, "square": steps}, None)


def test_twin_overshoot_and_steady_error_near_zero_need_the_lab():
    rows = {r.item: r for r in seed002.pressure_loop_rows(_overshoot_results(0.23, 0.12))}
    over = rows["fuzzy PID overshoot below 2 % and below the PID's"]
    # issue 25: the PID's 0.23 % is already below the 2 % the fuzzy PID is claimed to reach
    assert (over.kind, over.verdict) == (common.LAB, common.LAB) and "0.23 %" in over.evidence
    assert rows["fuzzy PID reduces the steady-state error on the 20 -> 80 kPa step"].verdict == \
        common.LAB                                       # 0.0005 and 0.0025 kPa < 0.01 kPa
    rows = {r.item: r for r in seed002.pressure_loop_rows(_overshoot_results(6.5, 1.8))}
    assert rows["fuzzy PID overshoot below 2 % and below the PID's"].verdict == common.HOLDS
    rows = {r.item: r for r in seed002.pressure_loop_rows(_overshoot_results(6.5, 2.5))}
    assert rows["fuzzy PID overshoot below 2 % and below the PID's"].verdict == \
        common.DOES_NOT_HOLD
    assert rows["fuzzy PID against PID on the staircase (Fig. 26)"].verdict == common.HOLDS


def test_rows_the_second_audit_added(rows):
    # by hand: Table 3's a0 column is P(Q = 0); 187.24 kPa at 100 % > 100 kPa, 184.06 > 160.61
    assert protocol002.shut_off() == {"top": 187.24, "top_pwm": 100.0, "at_60": 184.06,
                                      "at_80": 160.61}
    r = rows["Table 3's shut-off pressures against 4.1's 100 kPa rating of the pump/valve assembly"]
    assert r.verdict == common.INCONSISTENT and "0-800 kPa" in r.evidence
    # normal IQR = 2 x 0.6745 sigma: 0.45 mm -> 0.607 mm > 0.6 mm
    assert 2 * 0.6745 * 0.45 == pytest.approx(0.607, abs=1e-3)
    assert protocol002.normal_iqr()["over"] == 3
    # chamber B at 60 kPa: atan2(-9.74, -11.41) = -139.5 degrees, |r| = 15.00 mm
    tips = protocol002.chamber_tips()
    assert tips["b60"] == pytest.approx(math.degrees(math.atan2(-9.74, -11.41)))
    assert tips["rb60"] == pytest.approx(math.hypot(11.41, 9.74))
    # gaps -139.5 -> 0.4 -> 126.0 -> 220.5: 139.9, 125.6, 94.5 degrees; worst 25.5 from 120
    assert tips["worst"] == pytest.approx(120 - (360 - 139.51 - 126.01), abs=0.05)
    assert rows["Table 8's single-chamber tips against the three cavities 120° apart"].verdict \
        == common.INCONSISTENT
    assert rows["Table 2's pump flow rate against Table 3's pump curve"].verdict == \
        common.INCONSISTENT


# --------------------------------------------------------------------------- notebook 07's tuning
def test_tuning_protocol_tunes_both_controllers_on_the_same_step_cost():
    plant = PressureLoopPlant.seed002(accumulator_ml=10.0)
    step = {"dt": 1e-3, "pre_s": 0.5, "window_s": 2.0}
    tuned = protocol002.tune_pressure_loop(plant, {"kp": [8.0, 32.0], "ki": [40.0], "kd": [0.0]},
                                           {"e_scale": [5.0, 20.0], "de_scale": [10.0]}, **step)
    assert tuned["pid_params"]["ki"] == 40.0 and tuned["fuzzy PID"].base.kp == tuned["pid_params"]["kp"]
    res, m = protocol002.run_step(plant, tuned["PID"], **step)
    assert m.iae == pytest.approx(tuned["costs"][0]) and res.t_s.size == 2501
    table, runs = protocol002.table7_runs({"small": plant}, {"small": tuned}, **step)
    assert table.controller.tolist() == ["PID", "fuzzy PID"] and set(runs) == {
        ("small", "PID"), ("small", "fuzzy PID")}
    assert table["IAE (kPa s)"].tolist() == pytest.approx(list(tuned["costs"]))
    saved = protocol002.saved_tables(table, pd.DataFrame({"step (kPa)": ["10->20"]}), pd.DataFrame())
    assert "e_ss_kPa" in saved["table7"] and "t_r_s" in saved["table7"]
    assert saved["staircase"].columns.tolist() == ["step_kPa"]
    gains = protocol002.relative_gains(res, tuned["fuzzy PID"])
    assert set(gains) == {"Kp", "Ki"}


def test_staircase_and_square_tables_have_a_row_per_step_and_controller():
    from softact.control import PID

    plant = PressureLoopPlant.seed002(accumulator_ml=10.0)
    pid = protocol002.incremental_pid(8.0, 40.0, 0.0)
    assert isinstance(pid, PID)
    t = np.arange(0.0, 6.0, 1e-3)
    target = protocol002.step_signal(t, 10.0, 10.0, 2.0, 30.0)
    runs = protocol002.signal_runs(plant, {"PID": pid, "fuzzy PID": pid}, target)
    stair = protocol002.staircase_table(t, target, runs)
    assert stair["step (kPa)"].tolist() == ["10->20", "10->20", "20->30", "20->30"]
    square = protocol002.square_table(t, protocol002.square_signal(t, 20.0, 40.0, 2.0), runs)
    assert square.direction.tolist() == ["inflation", "deflation"] * 2
    assert protocol002.at_limits(np.array([0.2, 1.0, 4.6, 5.0]), (0.2, 5.0)) == (0.5, 0.75)
