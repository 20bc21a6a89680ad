"""Identifying from any log: excitation detection, raw-sample errors, fit windows with history,
held-out selection and bounded starts, on logs of the virtual rig (sim://) and on a piezo-like
log from a Bouc-Wen model (a hysteresis the twin does not make)."""

from __future__ import annotations

import itertools
import json
import re

import numpy as np
import pandas as pd
import pytest

from softact.identify import excitation
from softact.cli import main
from softact.identify import (FitData, GridSpec, MPIConfig, RawSamples, fit_mpi, fit_mpi_reference,
                              fit_mpi_starts, fit_pi, grid_search, prepare_fits, random_start_cap,
                              validation_cut)
from softact.rig.virtual_rig import twin_log
from softact.hysteresis.models import load_model
from softact.identify.preprocess import (PreprocessConfig, detect_excitation, log_from_arrays,
                                         preprocess, read_log)
from softact.rig.characterise import characterise
from softact.plants.hbma import TwinParams

FAST = {"blink": (200, 200, 2), "settle_s": 0.5, "progress": False}
KINDS = {
    "staircase": {"loops": (0.2, 0.1), "step": 0.005, "dwell_s": 4.0, "rate_hz": 7.5},
    "sine": {"wave": "sine", "wave_params": {"high": 0.2, "freq_hz": 0.1, "cycles": 3},
             "rate_hz": 20.0},
    "am-sine": {"wave": "am-sine", "wave_params": {"low": 0.01, "high": 0.2, "freq_hz": 0.2,
                                                   "cycles": 12, "envelopes": 1},
                "rate_hz": 20.0},
}


@pytest.fixture(scope="module")
def twin_runs(tmp_path_factory):
    """One run of each kind, recorded through the virtual rig on sim://."""
    root = tmp_path_factory.mktemp("twin")
    out = {}
    for name, kw in KINDS.items():
        res = characterise("sim://?seed=11", out_dir=root / name, **kw, **FAST)
        assert res.status == "complete"
        out[name] = root / name / "merged.csv"
    return out


def bouc_wen_log(rate_hz: float = 2000.0, seconds: float = 5.0, seed: int = 0) -> pd.DataFrame:
    """A piezo-like log from a Bouc-Wen model (plain numpy, rate-independent form) with an
    asymmetric static term: a modulated 1 Hz sine of +-150 V, output in micrometres."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(rate_hz * seconds)) / rate_hz
    u = 150.0 * np.sin(2 * np.pi * t) * (0.75 + 0.25 * np.cos(2 * np.pi * t / seconds))
    un = u / 150.0
    z = np.zeros(t.size)
    for k in range(1, t.size):
        du, zk = un[k] - un[k - 1], z[k - 1]
        for _ in range(4):
            zk += du / 4 * (1.0 - (1.2 * np.sign(du * zk) + 0.4) * abs(zk))
        z[k] = zk
    y = 8.0 * un + 3.0 * z + 1.5 * un**2
    return pd.DataFrame({"t_s": t, "u_V": u + 0.3 * rng.standard_normal(t.size),
                         "y_um": y + 0.05 * rng.standard_normal(t.size)})


def plain_mpi(model, x):
    """The model over a physical input from the demagnetised state, sample by sample."""
    xn = (np.asarray(x) - model.scaling.x_min) / (model.scaling.x_max - model.scaling.x_min)
    s = np.zeros(model.n_p)
    out = np.empty(xn.size)
    for k, xk in enumerate(xn):
        s = np.minimum(np.maximum(s, xk - model.r), xk + model.r)
        z = s @ model.w
        dz = np.where(model.d > 0, np.maximum(z - model.d, 0),
                      np.where(model.d < 0, np.minimum(z - model.d, 0), z))
        out[k] = z + dz @ model.v
    return model.scaling.y_from_n(out)


RAW_LINE = re.compile(r"wrote .*\n  raw samples: RMSE ([0-9.e+-]+) ")


def _fit_cli(path, out, *flags, model=("--np", "16", "--nd", "12")):
    args = ["fit-mpi", str(path), "--out", str(out), *model, *flags]
    return main(args)


# ----------------------------------------------------------------------------- detection
def test_detection_tells_staircases_from_continuous_excitation(twin_runs):
    for name, path in twin_runs.items():
        found = detect_excitation(read_log(path))
        assert found.kind == ("staircase" if name == "staircase" else "continuous"), found.reason
        assert found.reason.startswith("dwell staircase" if name == "staircase" else
                                       "continuous excitation")
        # the same without the command column: from the measured input alone
        alone = detect_excitation(read_log(path, step_col=None))
        assert alone.kind == found.kind, alone.reason
    walk = excitation.random_walk(duration_s=60, step_bar=0.004, seed=2)
    frame = twin_log(walk, rate_hz=20.0, seed=1)
    log = log_from_arrays(frame.t_s, frame.p_meas_bar, frame.h_mm)
    assert detect_excitation(log).kind == "continuous"
    bw = bouc_wen_log()
    assert detect_excitation(log_from_arrays(bw.t_s, bw.u_V, bw.y_um)).kind == "continuous"


def test_failures_name_the_flags_that_fit(twin_runs, tmp_path, capsys):
    sine = twin_runs["sine"]
    assert _fit_cli(sine, tmp_path / "m.json", "--excitation", "staircase") == 1
    err = capsys.readouterr().err
    assert "--transient settle" in err and "--excitation continuous" in err
    assert _fit_cli(sine, tmp_path / "m.json", "--transient", "none",
                    "--excitation", "staircase") == 1
    err = capsys.readouterr().err
    assert "--no-hold" in err and "--excitation continuous" in err
    with pytest.raises(ValueError, match="--validate-last 0.2: the input has no turning point"):
        validation_cut(np.arange(50.0), np.linspace(0, 1, 50), 0.2)


# ----------------------------------------------------------------------------- default fit
def test_default_preprocessing_is_within_5_percent_of_the_best(twin_runs, tmp_path, capsys):
    """fit-mpi with no preprocessing flags against every combination of them, on the raw
    samples, and against an independent plain fit on the raw rows."""
    combos = [f for tr, sm, rate, hold in itertools.product(
        ("settle", "variance", "none"), ("mean", "median", "none"), ("7.5", "0"), (True, False))
        if not (tr == "none" and hold)
        for f in [["--transient", tr, "--smooth", sm, "--rate-hz", rate]
                  + ([] if hold else ["--no-hold"])]]
    for name, path in twin_runs.items():
        out = tmp_path / f"{name}.json"
        assert _fit_cli(path, out) == 0
        text = capsys.readouterr().out
        auto = float(RAW_LINE.search(text).group(1))
        log = read_log(path)
        model = load_model(out)
        # the printed number is the model's error over every raw sample, recomputed here
        rmse = np.sqrt(np.mean((plain_mpi(model, log.x) - log.y) ** 2))
        assert auto == pytest.approx(rmse, rel=1e-3)
        prov = model.provenance
        assert prov["errors"]["raw"]["samples"] == log.n and "preprocessing_choice" in prov
        assert prov["data"]["preprocess"] and prov["data"]["window"] == {"fit_from_s": None,
                                                                         "fit_to_s": None}
        best = np.inf
        for flags in combos:
            if _fit_cli(path, tmp_path / "c.json", *flags) == 0:
                best = min(best, float(RAW_LINE.search(capsys.readouterr().out).group(1)))
            else:
                capsys.readouterr()
        assert auto <= 1.05 * best, (name, auto, best)
        raw = FitData.from_prepared(preprocess(log, PreprocessConfig.continuous()))
        plain = fit_mpi_reference(raw, MPIConfig(n_p=16, n_d=12), kernel="numba")
        assert auto <= 1.05 * plain.raw_rmse, (name, auto, plain.raw_rmse)


# ----------------------------------------------------------------------------- history
def test_fit_from_mid_cycle_runs_the_history_in(twin_runs, tmp_path, capsys):
    log = read_log(twin_runs["am-sine"])
    prep = preprocess(log, PreprocessConfig.continuous())
    t_cut = float(log.t[0] + 0.37 * (log.t[-1] - log.t[0]))  # mid-cycle, not a reversal
    cfg = MPIConfig(n_p=12, n_d=8)
    window = FitData.from_prepared(prep, window=(t_cut, None), compress_rows=False)
    whole = FitData.from_arrays(window.scaling.x_to_n(prep.x), window.scaling.y_to_n(prep.y),
                                window.scaling, mask=prep.t >= t_cut, compress_rows=False)
    a, b = fit_mpi(window, cfg, method="rows"), fit_mpi(whole, cfg, method="rows")
    assert window.history.size > 100 and window.n_rows == whole.n_rows
    assert a.rmse == pytest.approx(b.rmse, rel=1e-6)
    cut = FitData.from_arrays(window.x, window.y, window.scaling, compress_rows=False)
    demagnetised = fit_mpi(cut, cfg, method="rows")
    assert abs(demagnetised.rmse - a.rmse) > 1e-3 * a.rmse
    assert not np.allclose(demagnetised.model.w, a.model.w, atol=1e-3)
    # the command line: the window, the history and the raw-sample error of the window
    assert _fit_cli(twin_runs["am-sine"], tmp_path / "w.json", "--fit-from", str(t_cut)) == 0
    text = capsys.readouterr().out
    assert f"fit window: {t_cut:g} s to end (operators run in from the first sample" in text
    prov = load_model(tmp_path / "w.json").provenance
    assert prov["data"]["window"]["fit_from_s"] == t_cut
    assert prov["errors"]["raw"]["samples"] == int((log.t >= t_cut).sum())


# ----------------------------------------------------------------------------- validation
def test_validation_selects_a_smaller_model_with_a_lower_held_out_error(tmp_path):
    wave = excitation.am_sine(low=0.01, high=0.2, freq_hz=0.5, cycles=8, depth=0.7,
                              envelopes=1.5, update_hz=20)
    frame = twin_log(wave, rate_hz=25.0, seed=4, params=TwinParams(camera_noise_mm=0.5))
    log = log_from_arrays(frame.t_s, frame.p_meas_bar, frame.h_mm, frame.p_cmd_bar,
                          step_col="p_cmd_bar")
    setup = prepare_fits(log, validate_last=0.4)
    assert setup.validation.span_s[0] == setup.cut_s and setup.window[1] < setup.cut_s
    spec = GridSpec(n_p=(2, 4, 8, 16, 31), n_d=(0, 5, 10, 30))
    res = grid_search(setup.options[0].data, spec, tmp_path / "g", progress=False,
                      validation=setup.validation)
    by_val, by_train = res.best, res.best_train
    assert res.by == "validation" and by_val.fit_id != by_train.fit_id
    assert by_val.n_p + by_val.n_d < by_train.n_p + by_train.n_d
    assert by_val.val_rmse < by_train.val_rmse and by_val.rmse > by_train.rmse
    table = res.table
    assert table.val_rmse.notna().all() and table.raw_rmse.notna().all()
    assert load_model(tmp_path / "g" / "best_model.json").provenance["selected_by"] == "validation"
    assert (tmp_path / "g" / "best_train_model.json").is_file()


# ----------------------------------------------------------------------------- starts
def test_starts_are_bounded_and_a_capped_start_is_reported(twin_runs, tmp_path, capsys):
    data = FitData.from_prepared(preprocess(read_log(twin_runs["am-sine"]),
                                            PreprocessConfig.continuous()))
    fits = fit_mpi_starts(data, MPIConfig(n_p=16, n_d=12), 4, continuation=True, restarts=True)
    cap = random_start_cap(fits[0].nfev)
    assert [f.start for f in fits] == ["convex", "continuation", "random", "random", "restarted"]
    assert all(f.nfev <= cap for f in fits[1:])
    assert _fit_cli(twin_runs["am-sine"], tmp_path / "m.json", "--max-nfev", "3") == 1
    text = capsys.readouterr()
    assert "max_nfev (stopped by its cap of 3 evaluations)" in text.out
    assert "no start converged" in text.err


# ----------------------------------------------------------------------------- another model
def test_a_bouc_wen_log_from_another_lab(tmp_path, capsys):
    """A piezo-like log the twin could not have made: continuous, no command column, other
    units; the exact moment sums, and a fit that beats a plain least-squares PI model on the
    held-out part."""
    path = tmp_path / "piezo.csv"
    bouc_wen_log().to_csv(path, index=False)
    assert main(["fit-mpi", str(path), "--input-col", "u_V", "--output-col", "y_um", "--np",
                 "20", "--nd", "4", "--validate-last", "0.4", "--out",
                 str(tmp_path / "m.json")]) == 0
    text = capsys.readouterr().out
    assert "continuous excitation" in text and "um" in text
    model = load_model(tmp_path / "m.json")
    held = model.provenance["errors"]["validation"]
    log = read_log(path, input_col="u_V", output_col="y_um")
    setup = prepare_fits(log, validate_last=0.4)
    data = setup.options[0].data
    pi = fit_pi(data, 20, lam=1e-4)
    pi_held = np.sqrt(np.mean((pi.model.predict(log.x)[0] - log.y)[setup.validation.mask] ** 2))
    assert held["rmse"] < pi_held
    rows = fit_mpi(data, MPIConfig(n_p=20, n_d=4), method="rows")
    moments = fit_mpi(data, MPIConfig(n_p=20, n_d=4), method="moments")
    assert moments.rmse == pytest.approx(rows.rmse, rel=1e-9)
    assert json.loads(json.dumps(model.provenance))["data"]["input_col"] == "u_V"
    assert isinstance(setup.validation, RawSamples)
