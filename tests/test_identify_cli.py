"""Tests of the fit-mpi, fit-poly and grid-search commands (through softact.cli.main)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from softact.cli import main
from softact.protocols.seed000 import published_model_log
from softact.hysteresis.models import MPIModel, PolyModel, load_model
from softact.identify.preprocess import file_sha256


@pytest.fixture(scope="module")
def csv_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "characterisation.csv"
    published_model_log(seed=3, loops=(0.2, 0.1)).to_csv(path, index=False)
    return path


def test_fit_mpi_writes_a_model_with_provenance(csv_path, tmp_path, capsys):
    out = tmp_path / "model.json"
    assert main(["fit-mpi", str(csv_path), "--out", str(out), "--np", "12", "--nd", "6"]) == 0
    text = capsys.readouterr().out
    assert "start 0 (convex)" in text and "start 1 (continuation)" in text and "mm" in text
    assert "start 2 (random)" in text and "restarts from the best start" in text
    model = load_model(out)
    assert isinstance(model, MPIModel) and (model.n_p, model.n_d) == (12, 6)
    assert model.provenance["data"]["data_sha256"] == file_sha256(csv_path)
    assert model.provenance["rmse"] < 0.6


def test_fit_mpi_user_given_thresholds(csv_path, tmp_path):
    out = tmp_path / "model.json"
    assert main(["fit-mpi", str(csv_path), "--out", str(out), "--r", "0,0.1,0.3,0.6",
                 "--d", "0,0.5", "--starts", "1"]) == 0
    model = load_model(out)
    assert model.r.tolist() == [0.0, 0.1, 0.3, 0.6] and model.d.tolist() == [0.0, 0.5]


def test_fit_poly_writes_p_of_h_in_bar(csv_path, tmp_path, capsys):
    out = tmp_path / "poly.json"
    assert main(["fit-poly", str(csv_path), "--out", str(out)]) == 0
    assert "p_meas_bar = P(h_mm), degree 6" in capsys.readouterr().out
    poly = load_model(out)
    assert isinstance(poly, PolyModel) and poly.degree == 6 and poly.output_unit == "bar"
    frame = pd.read_csv(csv_path)
    assert np.sqrt(np.mean((poly(frame.h_mm) - frame.p_meas_bar) ** 2)) < 0.03


def test_grid_search_and_resume(csv_path, tmp_path, capsys):
    args = ["grid-search", str(csv_path), "--out", str(tmp_path / "g"), "--np", "1:4:3",
            "--nd", "0,3", "--no-progress"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "8 fits (4 configurations x 2 starts)" in text and "best: n_p=" in text
    assert main(args) == 1
    assert "results exist; pass --resume" in capsys.readouterr().err
    assert main(args + ["--resume"]) == 0
    assert "0 fits run, 8 already done" in capsys.readouterr().out
    assert len(pd.read_csv(tmp_path / "g" / "results.csv")) == 8


def test_grid_search_prints_the_best_models_inverse_report(csv_path, tmp_path, capsys):
    out = tmp_path / "g"
    assert main(["grid-search", str(csv_path), "--out", str(out), "--np", "8,12", "--nd", "0,4",
                 "--starts", "1", "--eps", "0.1", "--no-progress"]) == 0
    text = capsys.readouterr().out
    best = load_model(out / "best_model.json")
    report = best.invertibility(eps=0.1, max_iter=64)
    assert "its inverse report (softact.hysteresis.invertibility, bisection tolerance 0.1 mm)" \
        in text
    # the report export-c prints, of the model named best, in the log's units, after its line
    assert text.rstrip().endswith(report.summary("bar", "mm").rstrip())
    assert text.index("best: n_p=") < text.index("its inverse report")


def test_any_columns_and_a_run_folder(csv_path, tmp_path):
    run = tmp_path / "run_001"
    run.mkdir()
    frame = pd.read_csv(csv_path).rename(columns={"t_s": "time_s", "p_meas_bar": "u_V",
                                                  "h_mm": "y_um", "p_cmd_bar": "u_cmd_V"})
    frame["y_um"] *= 1000
    frame.to_csv(run / "log.csv", index=False)
    (run / "run.json").write_text(json.dumps({"schema_version": 1, "files": {"log": "log.csv"}}))
    out = tmp_path / "m.json"
    assert main(["fit-mpi", str(run), "--out", str(out), "--np", "6", "--nd", "2",
                 "--input-col", "u_V", "--output-col", "y_um", "--time-col", "time_s",
                 "--step-col", "u_cmd_V", "--starts", "1"]) == 0
    model = load_model(out)
    assert model.provenance["data"]["input_col"] == "u_V"
    assert model.scaling.y_max > 10_000  # micrometres


@pytest.mark.parametrize("edit, match", [
    (lambda f: f.drop(columns="h_mm"), "missing column(s) 'h_mm'"),
    (lambda f: f.assign(h_mm=f.h_mm.where(f.index != 40)), "row 41 (line 42), column 'h_mm'"),
    (lambda f: f.assign(t_s=f.t_s.where(f.index != 9, 0.0)),
     "row 10 (line 11), column 't_s': time not increasing"),
    (lambda f: f.head(6), "only 6 rows, need at least 10"),
    (lambda f: f.assign(p_meas_bar=0.05), "column 'p_meas_bar' is constant"),
])
def test_bad_input_is_reported_with_file_row_and_column(csv_path, tmp_path, capsys, edit, match):
    bad = tmp_path / "bad.csv"
    edit(pd.read_csv(csv_path)).to_csv(bad, index=False)
    assert main(["fit-mpi", str(bad), "--out", str(tmp_path / "m.json")]) == 1
    err = capsys.readouterr().err
    assert "softact fit-mpi: error:" in err and str(bad) in err and match in err


def test_characterisation_source_prefers_a_bundled_run(tmp_path, monkeypatch, csv_path):
    import shutil

    from softact import paths
    from softact.protocols.seed000 import characterisation_csv

    root = tmp_path / "project"
    shutil.copytree(paths.paper_dir(), root / "data" / "paper")  # the published model's tables
    run = root / "data" / "runs" / "virtual_rig_001"
    run.mkdir(parents=True)
    monkeypatch.setenv("SOFTACT_ROOT", str(root))
    with pytest.raises(ValueError, match="no bundled run with columns"):
        characterisation_csv("bundled")
    path, origin = characterisation_csv("auto", folder=tmp_path / "gen", seed=1)
    assert origin.startswith("generated") and path.parent == tmp_path / "gen"
    (run / "run.json").write_text(json.dumps({"schema_version": 1, "csv": "pressure.csv"}))
    pd.read_csv(csv_path).to_csv(run / "pressure.csv", index=False)
    path, origin = characterisation_csv("auto", folder=tmp_path / "gen")
    assert path == run / "pressure.csv" and origin == "bundled run virtual_rig_001"
