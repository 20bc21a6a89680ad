"""The reproduction layer: vocabulary, results format, report, seed 000 and seed 001 rows."""

import json
import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from softact import hysteresis as operators, paper, paths, results
from softact import reproduction as rp
from softact.protocols import seed000 as protocol000, seed001 as protocol001
from softact.reproduction import common, seed000, seed001


@pytest.fixture
def no_results(tmp_path, monkeypatch):
    """A results folder with nothing in it (no notebook has run)."""
    monkeypatch.setenv("SOFTACT_OUTPUT", str(tmp_path))
    return tmp_path


# ----------------------------------------------------------------------------- vocabulary
def test_every_kind_has_its_own_verdicts_and_none_says_reproduced():
    words = {v for vs in common.VERDICTS.values() for v in vs}
    assert not any("reproduc" in w or "differ" in w for w in words)
    assert set(common.VERDICTS) == set(common.KINDS)
    with pytest.raises(ValueError, match="not one of"):
        common.Row("seed 000", "III-B", "x", "1", "2", common.TWIN, common.AGREES, "t", "e")
    with pytest.raises(ValueError, match="tolerance"):
        common.Row("seed 000", "III-B", "x", "1", "2", common.RECOMPUTED, common.AGREES, " ")


@pytest.mark.parametrize("kind,verdict", [
    (common.RECOMPUTED, common.AGREES), (common.LAB, common.LAB),
    (common.TWIN, common.HOLDS), (common.RECOMPUTED, common.INCONSISTENT),
    (common.RECOMPUTED, common.UNSTATED), (common.OUTSIDE, common.DISAGREES_OUTSIDE)])
def test_every_row_states_its_evidence(kind, verdict):
    with pytest.raises(ValueError, match="evidence"):
        common.Row("seed 000", "III-B", "x", "1", "2", kind, verdict, "tol")
    assert common.Row("seed 000", "III-B", "x", "1", "2", kind, verdict, "tol", "why").evidence
    assert common.Row("seed 000", "III-B", "x", "1", "n/a", kind, common.NOT_RUN, "tol").verdict


def test_rounds_to_and_decimals():
    assert common.rounds_to(70.67, "71") and common.rounds_to(0.6855, "0.685")
    assert not common.rounds_to(0.6861, "0.685") and common.decimals("0.100") == 3
    assert common.decimals("0.807 mm") == 3 and common.decimals("71 %") == 0


# ----------------------------------------------------------------------------- results format
def test_results_round_trip_plain_json(tmp_path):
    values = {"a_s": np.float64(1.5), "v": np.array([1.0, np.nan]), "n": np.int64(3),
              "ok": np.bool_(True), "nested": {"x": [1, 2]}}
    path = results.save_results("nb", values, {"t": pd.DataFrame({"x_mm": [1.0, 2.0]})}, tmp_path)
    doc = json.loads(path.read_text())
    assert doc["schema_version"] == 1 and doc["tables"] == {"t": "nb.t.csv"}
    got = results.load_results("nb", tmp_path)
    assert got.values == {"a_s": 1.5, "v": [1.0, None], "n": 3, "ok": True, "nested": {"x": [1, 2]}}
    assert got.table("t").x_mm.tolist() == [1.0, 2.0]
    assert results.load_results("absent", tmp_path) is None
    with pytest.raises(TypeError, match="plain"):
        results.save_results("bad", {"f": object()}, folder=tmp_path)
    path.write_text(json.dumps({"schema_version": 2, "results": "nb", "values": {}}))
    with pytest.raises(ValueError, match="schema_version"):
        results.load_results("nb", tmp_path)


def test_quoted_numbers_are_in_their_quotes_and_the_loader_checks(tmp_path):
    for seed in ("seed000", "seed001", "seed002"):
        for q in paper.quotes(seed).values():
            assert q.text == "*" or q.text.lstrip("-") in q.quote.replace("−", "-")
    assert paper.quoted("seed000", "mae_full_inflation_mpi").value == 0.807
    (tmp_path / "seedX_text.csv").write_text("key,section,value,unit,quote\nk,III-B,0.5,mm,was 0.6 mm\n")
    with pytest.raises(ValueError, match="not in its quote"):
        paper.quotes("seedX", tmp_path)


# ----------------------------------------------------------------------------- report
def test_report_counts_by_kind_and_verdict_and_separates_identities(tmp_path):
    rows = [common.Row("seed 002", "Table 9", "band", "1.05", "1.05", common.RECOMPUTED,
                       common.AGREES, "exact", "3 x 0.35", test="identity"),
            common.Row("seed 002", "Table 8", "E", "4.12 %", "3.32 %", common.RECOMPUTED,
                       common.DOES_NOT_AGREE, "rounding", "E from the row's coordinates"),
            common.Row("seed 002", "5.4", "t_s", "22 %", "0.3 %", common.TWIN,
                       common.DOES_NOT_HOLD, "half the margin", "the plant", "claim")]
    head = common.headline(rows)
    assert head[["kind", "verdict", "rows", "identities or bounds"]].values.tolist() == [
        [common.RECOMPUTED, common.AGREES, 1, 1], [common.RECOMPUTED, common.DOES_NOT_AGREE, 1, 0],
        [common.TWIN, common.DOES_NOT_HOLD, 1, 0]]
    text = common.write_markdown(rows, tmp_path / "R.md", coverage="covered: 3").read_text()
    assert "| **all** | | **3** | 1 | 1 |" in text and "covered: 3" in text
    assert "| 002.2 | Table 8 | E | 4.12 % | 3.32 % |" in text
    assert "- **002.3** (seed 002, t_s; does not hold on the twin): the plant" in text
    assert "- **002.1** (seed 002, band; agrees): 3 x 0.35" in text


def test_without_results_twin_rows_say_not_run(no_results):
    rows = rp.rows()
    twin = [r for r in rows if r.kind == common.TWIN]
    assert twin and all(r.verdict == common.NOT_RUN for r in twin)
    assert all(r.tolerance for r in rows)


# ----------------------------------------------------------------------------- seed 000
@pytest.fixture(scope="module")
def s000():
    return {r.item: r for r in seed000.paper_rows()}


def test_seed000_recomputed_numbers(s000):
    r = s000["improvement of MPI over the polynomial, full inflation, deflation phase"]
    assert r.verdict == common.AGREES and "70.7 %" in r.workbook_value
    sd = s000["overall steady-state standard deviation, full inflation"]
    assert sd.verdict == common.UNSTATED and "0.138 mm" in sd.workbook_value
    assert "inflation weight of 0.39" in sd.workbook_value      # (0.134 - 0.119) / (0.157 - 0.119)
    half = s000["overall steady-state standard deviation, half inflation"]
    assert half.verdict == common.UNSTATED                       # 0.082 lies in 0.075-0.100
    assert s000["RMSE of the polynomial P(H)"].verdict == common.INCONSISTENT


def test_seed000_polynomial_dip_is_weighed_against_its_own_error(s000):
    r = s000["P(H) over the control range"]
    # issue 25: a 0.0029 bar fall inside the plateau, a fifth of the fit's 0.0143 RMSE, agrees
    assert r.verdict == common.AGREES and "9.97-13.16 mm" in r.workbook_value
    # by hand from Table I: the derivative of the printed coefficients falls below 0 near 11.5 mm
    coef = paper.table("seed000_table1").set_index("power").coefficient_bar_per_mm_pow
    dp = sum(k * coef[k] * 11.5 ** (k - 1) for k in range(1, 7))
    assert dp < 0 < sum(k * coef[k] * 9.9 ** (k - 1) for k in range(1, 7))
    p = [sum(coef[k] * h ** k for k in range(7)) for h in (9.97, 13.16)]
    assert p[0] - p[1] == pytest.approx(protocol000.published()["poly_fall"], abs=2e-5)
    assert 0.1 < (p[0] - p[1]) / 0.0143 < 0.3


def test_seed000_no_divergence_holds_and_the_dips_are_reported(s000):
    r = s000["no divergence of the bisection"]
    assert r.verdict == common.AGREES and "several roots" in r.evidence
    assert s000["bisection iterations per command"].verdict == common.UNSTATED
    assert s000["pressure of the inflation plateau"].verdict == common.INCONSISTENT


def test_branch_is_the_models_own_trial_evaluation():
    m = paper.hbma_mpi()
    rng = np.random.default_rng(3)
    _, state = m.predict(rng.uniform(0, 0.2, 40))
    xs = rng.uniform(0, 0.2, 25)
    want = [m.scaling.y_from_n(operators.mpi_step(m.scaling.x_to_n(x), state, m.r, m.w, m.d,
                                                  m.v)[0]) for x in xs]
    np.testing.assert_allclose(protocol000.branch(m, state, xs), want, rtol=0, atol=1e-12)


def _trial_tables(folder, mpi_means, poly_means):
    """steps.csv and summary.csv of two trials with given phase means (one step per phase)."""
    steps, summary = [], []
    for ctrl, means in (("mpi", mpi_means), ("poly", poly_means)):
        for trial in (0, 1):
            for k, ph in enumerate(("inflation", "deflation")):
                m = means[ph] * (1 + 0.1 * trial)
                steps.append({"index": k, "target": 5.0 + k, "phase": ph, "n": 10, "mean_abs": m,
                              "max_abs": 2 * m, "mean_error": -m, "std": 0.05,
                              "trajectory": "full", "controller": ctrl, "trial": trial})
        for ph in ("inflation", "deflation", "all"):
            m = means.get(ph, sum(means.values()) / 2) * 1.05
            summary.append({"phase": ph, "trials": 2, "mean_abs_mm": m, "max_abs_mm": 2.2 * m,
                            "repeatability_mm": 0.05, "trajectory": "full", "controller": ctrl})
    folder.mkdir(parents=True)
    pd.DataFrame(steps).to_csv(folder / "steps.csv", index=False)
    pd.DataFrame(summary).to_csv(folder / "summary.csv", index=False)


def test_seed000_controller_rows_from_notebook03_tables(tmp_path):
    _trial_tables(tmp_path / "runs", {"inflation": 0.6, "deflation": 0.3},
                  {"inflation": 4.0, "deflation": 1.2})
    rows = {r.item: r for r in seed000.controller_rows(tmp_path / "runs")}
    lower = rows["full inflation, inflation: MPI's mean steady-state error below P(H)'s"]
    assert lower.verdict == common.HOLDS and lower.kind == common.TWIN
    imp = rows["improvement of 71 % in both phases"]
    assert imp.kind == common.LAB and "inflation 85.0 %" in imp.workbook_value   # 1 - 0.6 / 4.0
    assert rows["the MPI controller's response is the more symmetric"].verdict == common.HOLDS
    _trial_tables(tmp_path / "worse", {"inflation": 0.6, "deflation": 1.5},
                  {"inflation": 4.0, "deflation": 1.2})
    rows = {r.item: r for r in seed000.controller_rows(tmp_path / "worse")}
    assert rows["full inflation, deflation: MPI's mean steady-state error below P(H)'s"].verdict \
        == common.DOES_NOT_HOLD
    assert all(r.verdict == common.NOT_RUN for r in seed000.controller_rows(tmp_path / "none"))


def test_seed000_repeatability_needs_two_trials(tmp_path):
    _trial_tables(tmp_path / "runs", {"inflation": 0.6, "deflation": 0.3},
                  {"inflation": 4.0, "deflation": 1.2})
    item = "repeatability of the MPI controller, full inflation"
    rows = {r.item: r for r in seed000.controller_rows(tmp_path / "runs")}
    assert rows[item].workbook_value == "0.050 mm (0.050, 0.050) over 2 trials"
    summary = pd.read_csv(tmp_path / "runs" / "summary.csv")
    summary = summary.assign(trials=1, repeatability_mm=np.nan)   # what one trial gives
    summary.to_csv(tmp_path / "runs" / "summary.csv", index=False)
    rows = {r.item: r for r in seed000.controller_rows(tmp_path / "runs")}
    assert rows[item].workbook_value == "none from 1 trial (needs at least 2)"


def test_seed000_grid_rows_read_notebook02_models(tmp_path):
    (tmp_path / "grid").mkdir()
    (tmp_path / "grid" / "best_model.json").write_text(json.dumps({"provenance": {
        "rmse": 0.0796, "config": {"n_p": 30, "n_d": 29},
        "data": {"data_file": "data/runs/virtual_characterisation_seed7/merged.csv"}}}))
    (tmp_path / "poly_p_of_h.json").write_text(json.dumps({"provenance": {"rmse": 0.01297,
                                                                           "rmse_unit": "bar"}}))
    rows = seed000.grid_rows(tmp_path)
    assert [r.verdict for r in rows] == [common.LAB, common.LAB]
    assert "0.080 mm (n_p = 30, n_d = 29) on the bundled virtual-rig" in rows[0].workbook_value
    assert rows[1].workbook_value.startswith("0.0130 bar")


# ----------------------------------------------------------------------------- seed 001
def test_eq12_as_printed_jumps_unless_the_durations_are_2_1_1():
    # by hand: at t = T + tau (second period, first hump) the printed hump is sin(pi (T + tau) / T1)
    b, T = (0.3, 0.18, 0.24), (8.0, 6.0, 10.0)
    t = 24.0 + 1.0
    assert protocol001.eq12_printed([t], b, T)[0] == pytest.approx(
        0.3 * math.sin(math.pi * t / 8.0))
    jump, low = protocol001.eq12_jumps(b, T)
    assert jump > 0.1 and low < -0.1
    jump, low = protocol001.eq12_jumps(b, (6.0, 3.0, 3.0))
    assert jump < 1e-3 and low > -1e-12


def _seed001_results(prop_settle, grid_settle):
    p2p = {name: {"rise_s": rise, "reach_s": reach, "settle_all_s": s, "settle_s": [s] * 3,
                  "steady_error_mm": err, "off_curve_mm": off}
           for name, rise, reach, s, err, off in (
               ("proposed", 0.5, 0.55, prop_settle, [0.01, 0.02, 0.02], 8.5),
               ("pid", 0.55, 0.7, 1.09, [0.02, 0.02, 0.03], 8.0),
               ("smc", 0.6, 0.8, 1.3, [0.05, 2.5, 0.1], 9.0),
               ("open-loop", 0.4, 0.45, math.nan, [1.4, 0.2, 0.1], 16.9))}
    values = {"twin": {"valve_tau_s": 0.03, "hyst_r_bar": [0, 0.1], "creep_gain": 0.03,
                       "f_hz": [2, 2, 3], "zeta": [0.3] * 3, "mocap_hz": 100, "mocap_noise_mm": 0.15},
              "settings": {"k0": [0.25, 3.0, 0.02], "smc_lam": 12, "smc_eta": 0.3, "smc_phi": 1.2},
              "p2p": p2p}
    grid = pd.DataFrame({"kp": [0.3, 0.4], "ki": [5.0, 4.0], "reach_s": [0.7, 0.66],
                         "settle_s": [grid_settle, 1.2]})
    return results.Results("08_sbpsa", values, {"pid_grid": grid}, None)


def test_seed001_proposed_against_the_grid_tuned_fixed_pid():
    rows = {r.item: r for r in seed001.twin_rows(_seed001_results(0.91, 0.81))}
    r = rows["the proposed method settles sooner and responds faster than the PID method"]
    assert r.verdict == common.DOES_NOT_HOLD and "settles in 0.81 s" in r.workbook_value
    rows = {r.item: r for r in seed001.twin_rows(_seed001_results(0.61, 0.81))}
    assert rows["the proposed method settles sooner and responds faster than the PID method"] \
        .verdict == common.HOLDS
    smc = rows["the sliding-mode controller drives the tip accurately to A_d"]
    assert smc.verdict == common.DOES_NOT_HOLD and "phi = 1.2" in smc.evidence   # 2.5 mm > 1.5 mm


def test_seed001_open_loop_claim_judged_against_the_papers_own_bound():
    item = ("open loop: fastest reaction, significant steady-state errors, leaves the workspace; "
            "the proposed method avoids airflow impact")
    res = _seed001_results(0.61, 0.81)
    # issue 25: the open loop's 1.4 mm is inside the 1.5 mm bound, the proposed strays 8.5 mm
    r = {r.item: r for r in seed001.twin_rows(res)}[item]
    assert r.verdict == common.DOES_NOT_HOLD and "8.5 mm from the curve" in r.evidence
    res.values["p2p"]["open-loop"]["steady_error_mm"] = [2.4, 0.2, 0.1]
    res.values["p2p"]["proposed"]["off_curve_mm"] = 1.2
    assert {r.item: r for r in seed001.twin_rows(res)}[item].verdict == common.HOLDS
    res.values["p2p"]["open-loop"]["rise_s"] = 0.52          # no longer the fastest (0.5 s)
    assert {r.item: r for r in seed001.twin_rows(res)}[item].verdict == common.DOES_NOT_HOLD


def test_seed001_table1_worked_example():
    r = {r.item: r for r in seed001.paper_rows()}["Table 1 against its worked example (row SN, "
                                                     "column EN)"]
    assert r.verdict == common.AGREES and "K_p in pP, K_i in iP, K_d in dN" in r.workbook_value


def test_seed001_paper_rows():
    rows = {r.item: r for r in seed001.paper_rows()}
    assert rows["Eq. 3: the determinant of the weight matrix F"].verdict == common.INCONSISTENT
    assert rows["Eq. 17's pressure against the safe working pressure"].verdict == common.UNSTATED
    assert "0.04-0.34 bar" in rows["Eq. 17's pressure against the safe working pressure"] \
        .workbook_value


# ----------------------------------------------------------------------------- layering
def test_the_verdict_layer_holds_verdicts_only():
    """Issue 25: computations live with their topic, so the layer stays within 1,200 lines."""
    folder = paths.project_root() / "lib" / "softact" / "reproduction"
    lines = sum(len(p.read_text().splitlines()) for p in folder.rglob("*.py"))
    assert lines <= 1200, f"lib/softact/reproduction/ has {lines} lines"


def test_metrics_imports_nothing_above_it():
    code = ("import sys, softact.metrics; "
            "print(sorted(m for m in sys.modules if m.startswith('softact.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "['softact.metrics']"


#: What only a verdict needs: the old finding type and its verdicts, and the layer's verdicts.
VERDICT_WORDS = ("Finding(", "Row(", "save_findings", "REPRODUCED", "DIFFERS", "HOLDS", "DOES_NOT",
                 "INCONSISTENT", "UNSTATED", "NEEDS_LAB", ".LAB")


def verdict_words(nb: dict) -> list[str]:
    """The verdict words in a notebook's code cells."""
    code = "\n".join("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code")
    return [word for word in VERDICT_WORDS if word in code]


@pytest.mark.parametrize("stem", ["02_mpi_grid_search", "03_controller_runs", "07_pressure_loop",
                                  "08_sbpsa", "09_figures_and_report"])
def test_notebooks_define_no_verdicts(stem):
    nb = json.loads((paths.project_root() / "notebooks" / f"{stem}.ipynb").read_text())
    assert verdict_words(nb) == [], f"{stem} defines verdicts"


def test_the_verdict_check_sees_an_old_finding_cell():
    nb = json.loads((paths.project_root() / "notebooks" / "02_mpi_grid_search.ipynb").read_text())
    nb["cells"].append({"cell_type": "code", "source": [
        "rp.save_findings([rp.Finding('seed 000', 'RMSE', '0.478 mm', '0.1 mm', 'twin', 'reproduced')],\n",
        "                 '02_mpi_grid_search')\n"]})
    assert verdict_words(nb) == ["Finding(", "save_findings"]
    nb["cells"][-1]["cell_type"] = "markdown"                 # prose may name them
    assert verdict_words(nb) == []


def test_seed000_trials_on_the_rig_say_so(tmp_path):
    _trial_tables(tmp_path / "runs", {"inflation": 0.6, "deflation": 0.3},
                  {"inflation": 4.0, "deflation": 1.2})
    rows = {r.item: r for r in seed000.controller_rows(tmp_path / "runs")}
    r = rows["the MPI controller's response is the more symmetric"]
    assert r.evidence == "measured on the rig of notebook 03's port"       # no run.json: no twin


def test_seed000_polynomial_lag_then_overshoot(tmp_path):
    _trial_tables(tmp_path / "runs", {"inflation": 0.6, "deflation": 0.3},
                  {"inflation": 4.0, "deflation": 1.2})
    steps = pd.read_csv(tmp_path / "runs" / "steps.csv")
    extra = steps[(steps.controller == "poly") & (steps.phase == "inflation")].assign(
        index=lambda d: d["index"] + 10, target=10.0)
    steps = pd.concat([steps, extra.assign(mean_error=0.8), extra.assign(index=extra["index"] + 11,
                                                                        target=12.0, mean_error=0.3)])
    steps.to_csv(tmp_path / "runs" / "steps.csv", index=False)
    item = "the polynomial controller lags early, then overshoots (Fig. 6)"
    r = {r.item: r for r in seed000.controller_rows(tmp_path / "runs")}[item]
    # by hand: targets <= 8.5 mm err -4.0 and -4.4 (mean -4.20); above, step means +0.8 and +0.3
    assert r.verdict == common.HOLDS and "-4.20 mm" in r.workbook_value and "+0.80 mm" in r.workbook_value
    steps.loc[steps.mean_error == 0.8, "mean_error"] = 0.4
    steps.to_csv(tmp_path / "runs" / "steps.csv", index=False)
    assert {r.item: r for r in seed000.controller_rows(tmp_path / "runs")}[item].verdict == \
        common.DOES_NOT_HOLD
