"""Tests of softact.identify.grid: the table, selection, kill-and-resume, processes and dask."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from softact.identify import (COLUMNS, FitData, GridSpec, grid_search, model_from_row, parse_range,
                              probe_sequence, read_results, select_best)
from softact.protocols.seed000 import published_model_log
from softact.identify import grid as grid_module
from softact.hysteresis.models import load_model
from softact.identify.preprocess import PreprocessConfig, preprocess, read_log

SMALL = GridSpec(n_p=(1, 3, 6), n_d=(0, 2, 5), seed=1)


@pytest.fixture(scope="module")
def csv_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("grid") / "run.csv"
    published_model_log(seed=2, loops=(0.2, 0.12, 0.08)).to_csv(path, index=False)
    return path


@pytest.fixture(scope="module")
def data(csv_path):
    return FitData.from_prepared(preprocess(read_log(csv_path), PreprocessConfig(settle_s=1.0)))


@pytest.fixture(scope="module")
def reference(data, tmp_path_factory):
    """The small grid run in this process: what every other way of running it must give."""
    return grid_search(data, SMALL, tmp_path_factory.mktemp("ref"), progress=False)


def _same_numbers(a, b):
    a = a.set_index("fit_id").sort_index()
    b = b.set_index("fit_id").sort_index()
    assert list(a.index) == list(b.index)
    np.testing.assert_allclose(a["rmse"], b["rmse"], rtol=1e-12)
    assert (a["w"] == b["w"]).all() and (a["candidate"] == b["candidate"]).all()


def test_table_has_one_row_per_fit_with_all_settings(reference):
    table = reference.table
    assert list(table.columns) == COLUMNS
    assert len(table) == SMALL.n_fits == 18 and table["fit_id"].is_unique
    assert set(table["start"]) == {"convex", "random"}
    assert (table["status"] == "converged").all()
    assert set(zip(table.n_p, table.n_d)) == {(p, d) for p in SMALL.n_p for d in SMALL.n_d}
    assert table["time_s"].gt(0).all()


def test_flags_and_selection_recomputed_independently(reference, data):
    table, spec = reference.table, SMALL
    probe = probe_sequence()
    for _, row in table.iterrows():
        model = model_from_row(row, data)
        y = np.concatenate([model.predict_n(data.x)[0], model.predict_n(probe)[0]])
        excursion = max(0.0, float(np.max(np.maximum(-y, y - 1))))
        theta = np.concatenate([model.w, model.v])
        zero_frac = float(np.mean(np.abs(theta) < spec.zero_tol))
        assert row.excursion == pytest.approx(excursion, abs=1e-12)
        assert row.zero_frac == pytest.approx(zero_frac)
        assert row.candidate == (row.status == "converged" and excursion <= spec.band
                                 and zero_frac <= spec.max_zero_frac)
        # the row's RMSE is the model's RMSE over the uncompressed rows
        e = data.weight * (model.predict_n(data.x)[0] - data.y)
        rmse = np.sqrt((e @ e + data.offset) / data.n_rows) * data.scaling.y_span
        assert row.rmse == pytest.approx(rmse, rel=1e-9)
    cands = table[table.candidate]
    assert reference.best.fit_id == cands.loc[cands.rmse.idxmin(), "fit_id"]
    assert load_model(reference.out_dir / "best_model.json") == reference.model
    assert reference.model.provenance["data"]["data_sha256"]


def test_kill_and_resume_loses_nothing(csv_path, data, tmp_path, held_grid):
    """kill -9 after the 21st of 128 fits (the script holds there until killed), a torn line,
    then resume: the same table as a straight run."""
    spec = GridSpec(n_p=tuple(range(1, 9)), n_d=tuple(range(0, 8)), seed=1)
    out = tmp_path / "killed"
    script = held_grid(21, f"""
        from softact.identify import FitData, GridSpec, grid_search
        from softact.identify.preprocess import PreprocessConfig, preprocess, read_log
        prep = preprocess(read_log({str(csv_path)!r}), PreprocessConfig(settle_s=1.0))
        spec = GridSpec(n_p=tuple(range(1, 9)), n_d=tuple(range(0, 8)), seed=1)
        grid_search(FitData.from_prepared(prep), spec, {str(out)!r}, progress=False)
    """)
    proc = subprocess.Popen([sys.executable, str(script)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline() == "held after row 21\n"
        proc.kill()
    finally:
        proc.wait()
        proc.stdout.close()
        proc.stdin.close()
    results = out / "results.csv"
    lines = results.read_text().count("\n") - 1
    assert lines == 21 < spec.n_fits
    with results.open("a") as fh:  # a kill in the middle of a write leaves a torn line
        fh.write("np8_nd7_rpower:1.4_dpower:1.25_lp0.0001_ld0.0001_s0,8,7,power:1.4")
    res = grid_search(data, spec, out, resume=True, progress=False)
    assert res.n_skipped == lines and res.n_new == spec.n_fits - lines
    assert len(res.table) == spec.n_fits and res.table["fit_id"].is_unique
    assert results.read_text().endswith("\n")
    again = grid_search(data, spec, out, resume=True, progress=False)
    assert again.n_new == 0 and again.best.fit_id == res.best.fit_id
    straight = grid_search(data, spec, tmp_path / "straight", progress=False)
    _same_numbers(res.table, straight.table)


def test_resume_refuses_other_settings_and_overwrite(data, reference, tmp_path):
    with pytest.raises(ValueError, match="results exist; pass resume=True"):
        grid_search(data, SMALL, reference.out_dir, progress=False)
    other = GridSpec(n_p=(1, 3, 6), n_d=(0, 2, 5), seed=2)
    with pytest.raises(ValueError, match="computed with other grid settings"):
        grid_search(data, other, reference.out_dir, resume=True, progress=False)
    shifted = FitData(data.x, data.y * 0.5, data.weight, data.count, data.offset, data.scaling)
    with pytest.raises(ValueError, match="computed with other data"):
        grid_search(shifted, SMALL, reference.out_dir, resume=True, progress=False)


def test_failed_and_unconverged_fits_are_recorded_and_the_grid_goes_on(data, tmp_path,
                                                                       monkeypatch):
    real_fit = grid_module.fit_mpi

    def flaky(d, cfg, **kw):
        if cfg.n_p == 3 and cfg.start == "convex":
            raise np.linalg.LinAlgError("SVD did not converge")
        return real_fit(d, cfg, **kw)

    monkeypatch.setattr(grid_module, "fit_mpi", flaky)
    res = grid_search(data, SMALL, tmp_path / "flaky", progress=False)
    failed = res.table[res.table.status == "failed"]
    assert len(failed) == 3 and (failed.n_p == 3).all()
    assert failed.message.str.contains("LinAlgError: SVD did not converge").all()
    assert not failed.candidate.any() and len(res.table) == SMALL.n_fits
    monkeypatch.undo()
    capped = grid_search(data, GridSpec(n_p=(6,), n_d=(5,), max_nfev=2), tmp_path / "capped",
                         progress=False)
    assert (capped.table.status == "max_nfev").all() and not capped.table.candidate.any()
    assert capped.best is None and capped.table.message.str.contains("maximum number").all()


def test_process_pool_gives_the_same_table(data, reference, tmp_path):
    res = grid_search(data, SMALL, tmp_path / "pool", jobs=2, progress=False)
    assert res.workers == "2 processes"
    _same_numbers(res.table, reference.table)


def test_dask_local_cluster_gives_the_same_table(data, reference, tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                      dashboard_address=None) as cluster:
        res = grid_search(data, SMALL, tmp_path / "dask", scheduler=cluster.scheduler_address,
                          progress=False)
    assert res.workers.startswith("dask (1 workers")
    _same_numbers(res.table, reference.table)


def test_read_results_validates(reference, tmp_path):
    text = (reference.out_dir / "results.csv").read_text().splitlines()
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join([text[0], text[1], "np1,1", text[2]]) + "\n")
    with pytest.raises(ValueError, match=r"bad\.csv: row 2 \(line 3\): 2 fields"):
        read_results(bad)
    bad.write_text("fit_id,rmse\n")
    with pytest.raises(ValueError, match="row 0 .header.: expected columns"):
        read_results(bad)
    assert select_best(reference.table.assign(candidate=False)) is None
    assert json.loads(reference.table.w.iloc[0])


def test_parse_range_and_spec_validation():
    assert parse_range("0:30") == tuple(range(31))
    assert parse_range("28") == (28,)
    for bad in ("a:b", "3:1", "1:5:0", ""):
        with pytest.raises(ValueError, match="range"):
            parse_range(bad)
    assert GridSpec().n_fits == 1922
    with pytest.raises(ValueError, match="n_p >= 1"):
        GridSpec(n_p=(0, 1))
    with pytest.raises(ValueError, match="threshold scheme"):
        GridSpec(r_schemes=("power:x",))
