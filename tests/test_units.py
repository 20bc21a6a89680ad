"""Units of a lab's own logs: given with --input-unit/--output-unit, or read from a column name
only when it says one (``angle_deg``, ``P1 [kPa]``, ``Angle (deg)``), never a fragment of it
(``meas_pres_DF`` is not in "DF"). Each naming style runs through the real commands on a small
continuous log written here: the report's text and the model JSON's fields."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest

from softact.cli import main
from softact.hysteresis.models import MPIModel, Scaling
from softact.identify.units import column_unit

FIT = ["--np", "4", "--nd", "1", "--starts", "1"]
#: "WORD number UNIT number UNIT" of the inverse report's sweep lines (e.g. "jump 0.01 at 3 deg,")
NUM = r"{} [-+0-9.e]+{} [-+0-9.e]+{}"


def write_log(path, time_col: str, input_col: str, output_col: str):
    """A McKibben-like wrist: pressure 0.02-0.38 (MPa) in a shrinking sine, angle -20..40 (deg)."""
    t = np.arange(400) / 20.0
    x = 0.2 + 0.18 * np.sin(2 * np.pi * 0.25 * t) * np.linspace(1.0, 0.4, t.size)
    model = MPIModel(r=[0.0, 0.15, 0.4], w=[0.6, 0.3, 0.2], scaling=Scaling(0.0, 0.4, -20.0, 40.0))
    y = model.predict(x)[0] + 0.05 * np.random.default_rng(0).standard_normal(t.size)
    pd.DataFrame({time_col: t, input_col: x, output_col: y}).to_csv(path, index=False)
    return path


def run(args, capsys) -> str:
    assert main([str(a) for a in args]) == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("column, name, unit", [
    ("p_meas_bar", "p_meas", "bar"), ("angle_deg", "angle", "deg"), ("meas_pres_DF", "meas_pres_DF", ""),
    ("pressure", "pressure", ""), ("P1 [kPa]", "P1", "kPa"), ("Angle (deg)", "Angle", "deg"),
    ("x_mPa", "x_mPa", ""), ("F [ ]", "F [ ]", "")])
def test_a_column_name_gives_a_unit_only_when_it_says_one(column, name, unit):
    found = column_unit(column)
    assert (found.name, found.unit) == (name, unit)


def test_suffix_names_unit_known_or_not_given(tmp_path, capsys):
    """``meas_pres_DF`` (MPa, not said) and ``angle_deg``: deg where the name says it, the
    "unit not given" note for the input, never "DF"."""
    log = write_log(tmp_path / "wrist.csv", "t_s", "meas_pres_DF", "angle_deg")
    model = tmp_path / "m.json"
    text = run(["fit-mpi", log, "--input-col", "meas_pres_DF", "--output-col", "angle_deg",
                "--excitation", "continuous", "--out", model, *FIT], capsys)
    assert ("units: input 'meas_pres_DF' (unit not given: --input-unit), output 'angle_deg' in "
            "deg (column name)") in text
    assert " deg over 400 rows" in text
    data = json.loads(model.read_text())["provenance"]["data"]
    assert (data["input_unit"], data["output_unit"]) == (None, "deg")
    report = run(["export-c", model, "--out", tmp_path / "c"], capsys)
    assert "input 'meas_pres_DF' (unit not given: --input-unit)" in report
    assert "bisection tolerance 0.05 deg" in report
    jumps = [line for line in report.splitlines() if "jump " in line]
    assert len(jumps) == 4 and all(re.search(NUM.format("jump", " at", " deg,"), line)
                                   for line in jumps)
    for out in (text, report):
        assert " DF" not in out
    header = (tmp_path / "c" / "softact_model.h").read_text()
    assert "input X in (unit not given), output Y in deg" in header


def test_bracketed_units_are_read(tmp_path, capsys):
    """``P1 [kPa]`` and ``Angle (deg)``: both units, in the report, the JSON and export-c."""
    log = write_log(tmp_path / "lab.csv", "t_s", "P1 [kPa]", "Angle (deg)")
    out = tmp_path / "grid"
    text = run(["grid-search", log, "--input-col", "P1 [kPa]", "--output-col", "Angle (deg)",
                "--out", out, "--np", "4", "--nd", "1", "--starts", "1", "--no-progress"], capsys)
    assert "units: input 'P1 [kPa]' in kPa (column name), output 'Angle (deg)' in deg" in text
    assert "bisection tolerance 0.05 deg" in text and " deg (0." in text
    data = json.loads((out / "best_model.json").read_text())["provenance"]["data"]
    assert (data["input_unit"], data["output_unit"]) == ("kPa", "deg")
    report = run(["export-c", out / "best_model.json", "--out", tmp_path / "c"], capsys)
    assert "input 'P1 [kPa]' in kPa (model file)" in report
    jumps = [line for line in report.splitlines() if "jump " in line]
    assert len(jumps) == 4 and all(re.search(NUM.format("jump", " kPa at", " deg,"), line)
                                   for line in jumps)


def test_the_options_override_the_names(tmp_path, capsys):
    """--input-unit MPa gives the unit the name lacks; --output-unit rad overrides ``_deg``;
    export-c's options override what the model file records."""
    log = write_log(tmp_path / "wrist.csv", "t_s", "meas_pres_DF", "angle_deg")
    poly = tmp_path / "p.json"
    text = run(["fit-poly", log, "--input-col", "meas_pres_DF", "--output-col", "angle_deg",
                "--input-unit", "MPa", "--output-unit", "rad", "--out", poly], capsys)
    assert "units: input 'meas_pres_DF' in MPa (given), output 'angle_deg' in rad (given)" in text
    assert "RMSE 0.01" in text and " MPa over 400 rows" in text
    doc = json.loads(poly.read_text())
    assert (doc["input_name"], doc["input_unit"], doc["output_unit"]) == ("angle", "rad", "MPa")
    model = tmp_path / "m.json"
    run(["fit-mpi", log, "--input-col", "meas_pres_DF", "--output-col", "angle_deg",
         "--input-unit", "MPa", "--out", model, *FIT], capsys)
    assert json.loads(model.read_text())["provenance"]["data"]["input_unit"] == "MPa"
    report = run(["export-c", model, "--out", tmp_path / "c", "--input-unit", "bar"], capsys)
    assert "input 'meas_pres_DF' in bar (given), output 'angle_deg' in deg (model file)" in report
    assert " MPa" not in report


def test_plain_names_have_no_unit_and_the_report_says_which_option_gives_it(tmp_path, capsys):
    log = write_log(tmp_path / "logger.csv", "t_s", "pressure", "Angle")
    text = run(["fit-poly", log, "--input-col", "pressure", "--output-col", "Angle",
                "--out", tmp_path / "p.json"], capsys)
    assert ("units: input 'pressure' (unit not given: --input-unit), output 'Angle' (unit not "
            "given: --output-unit)") in text
    assert re.search(r"RMSE [0-9.e-]+ over 400 rows; raw samples: RMSE [0-9.e-]+, max [0-9.e-]+ "
                     r"over 400 samples", text)
    doc = json.loads((tmp_path / "p.json").read_text())
    assert (doc["input_unit"], doc["output_unit"]) == ("", "")


def test_a_blank_unit_is_refused_naming_the_option(tmp_path, capsys):
    log = write_log(tmp_path / "wrist.csv", "t_s", "meas_pres_DF", "angle_deg")
    assert main(["fit-poly", str(log), "--input-col", "meas_pres_DF", "--output-col",
                 "angle_deg", "--input-unit", " ", "--out", str(tmp_path / "p.json")]) == 1
    assert "--input-unit: expected a unit" in capsys.readouterr().err
