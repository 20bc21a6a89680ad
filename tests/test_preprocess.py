"""Tests of softact.identify.preprocess: validated logs, transient exclusion, smoothing, resampling,
normalisation and the exactness of steady-state compression."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from softact.identify import excitation
from softact import hysteresis as ops, paper
from softact.identify.preprocess import (PreprocessConfig, compress, file_sha256, log_from_arrays,
                                         noise_level, preprocess, read_log, transient_mask)


def _staircase_log(noise_p=0.0005, noise_h=0.1, seed=0, tau_s=0.0):
    """Published model through the seed 000 protocol; optional first-order lag on the output."""
    st = excitation.staircase(loops=(0.1, 0.06), step=0.005, dwell_s=5.0, peak_dwell_s=5.0)
    t, p, _ = st.sample(7.5)
    h, _ = paper.hbma_mpi().predict(p)
    if tau_s > 0:  # the position creeps to its static value after each step
        lagged = np.empty_like(h)
        a = np.exp(-1 / (7.5 * tau_s))
        lagged[0] = h[0]
        for k in range(1, h.size):
            lagged[k] = a * lagged[k - 1] + (1 - a) * h[k]
        h = lagged
    rng = np.random.default_rng(seed)
    return pd.DataFrame({"t_s": t, "p_cmd_bar": p,
                         "p_meas_bar": p + noise_p * rng.standard_normal(t.size),
                         "h_mm": h + noise_h * rng.standard_normal(t.size)})


@pytest.fixture
def csv_path(tmp_path):
    path = tmp_path / "run.csv"
    _staircase_log().to_csv(path, index=False)
    return path


# ----------------------------------------------------------------------------- reading
def test_read_log_columns_hash_and_step_signal(csv_path):
    log = read_log(csv_path)
    frame = pd.read_csv(csv_path)
    assert log.n == len(frame)
    np.testing.assert_array_equal(log.x, frame.p_meas_bar.to_numpy())
    np.testing.assert_array_equal(log.step, frame.p_cmd_bar.to_numpy())
    assert log.step_col == "p_cmd_bar"
    assert log.sha256 == file_sha256(csv_path)
    assert read_log(csv_path, step_col=None).step is None


def _write(tmp_path, text):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    return path


def _rows(n=12, t=None, p=None, h=None):
    t = np.arange(n) / 7.5 if t is None else t
    p = np.linspace(0, 0.2, n) if p is None else p
    h = np.linspace(3, 25, n) if h is None else h
    return [f"{float(a)!r},{float(b)!r},{float(c)!r}" for a, b, c in zip(t, p, h)]


@pytest.mark.parametrize("cell, reason", [("nan", "nan"), ("", "''"), ("abc", "abc"),
                                          ("inf", "inf")])
def test_read_log_bad_cell_names_file_row_and_column(tmp_path, cell, reason):
    rows = _rows()
    parts = rows[4].split(",")
    parts[2] = cell
    rows[4] = ",".join(parts)
    path = _write(tmp_path, "t_s,p_meas_bar,h_mm\n" + "\n".join(rows) + "\n")
    with pytest.raises(ValueError) as err:
        read_log(path)
    msg = str(err.value)
    assert str(path) in msg and "row 5 (line 6)" in msg and "'h_mm'" in msg and reason in msg


def test_read_log_missing_column(tmp_path):
    path = _write(tmp_path, "t_s,p_meas_bar\n" + "\n".join(r.rsplit(",", 1)[0] for r in _rows()))
    with pytest.raises(ValueError, match=r"bad\.csv: row 0 \(line 1, header\), missing "
                                         r"column\(s\) 'h_mm'"):
        read_log(path)


def test_read_log_time_not_increasing(tmp_path):
    t = np.arange(12) / 7.5
    t[7] = t[6]
    path = _write(tmp_path, "t_s,p_meas_bar,h_mm\n" + "\n".join(_rows(t=t)) + "\n")
    with pytest.raises(ValueError, match=r"row 8 \(line 9\), column 't_s': time not increasing"):
        read_log(path)


def test_read_log_too_few_rows_and_constant_input(tmp_path):
    path = _write(tmp_path, "t_s,p_meas_bar,h_mm\n" + "\n".join(_rows(n=5)) + "\n")
    with pytest.raises(ValueError, match=r"only 5 rows, need at least 10"):
        read_log(path)
    path = _write(tmp_path, "t_s,p_meas_bar,h_mm\n" + "\n".join(_rows(p=np.full(12, 0.1))) + "\n")
    with pytest.raises(ValueError, match=r"column 'p_meas_bar' is constant"):
        read_log(path)


def test_read_log_missing_file_and_not_csv(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.csv"):
        read_log(tmp_path / "nope.csv")
    path = tmp_path / "empty.csv"
    path.write_text("")
    with pytest.raises(ValueError, match="not a readable CSV"):
        read_log(path)


def test_log_from_arrays_validates_like_read_log():
    t = np.arange(12) / 7.5
    x = np.linspace(0, 1, 12)
    y = x.copy()
    y[3] = np.nan
    with pytest.raises(ValueError, match=r"<arrays>: row 4 \(line 5\), column 'h_mm'"):
        log_from_arrays(t, x, y)
    with pytest.raises(ValueError, match="has 11 values for 12 times"):
        log_from_arrays(t, x[:-1], x)


# ----------------------------------------------------------------------------- transients
def test_settle_mask_matches_plain_reference():
    frame = _staircase_log()
    log = log_from_arrays(frame.t_s, frame.p_meas_bar, frame.h_mm, frame.p_cmd_bar)
    cfg = PreprocessConfig(settle_s=1.5)
    keep = transient_mask(log, cfg)
    t, step = log.t, log.step
    step_times = [t[k] for k in range(1, t.size) if step[k] != step[k - 1]]
    expected = np.array([not any(ts <= tk < ts + 1.5 for ts in step_times) for tk in t])
    np.testing.assert_array_equal(keep, expected)


def test_settle_without_a_command_column_finds_every_step_of_a_lagged_pressure():
    st = excitation.staircase(loops=(0.1, 0.06), step=0.005, dwell_s=5.0, peak_dwell_s=5.0)
    t, p_cmd, _ = st.sample(7.5)
    p_true = np.empty_like(p_cmd)  # the regulator follows the command with a 0.3 s lag
    a = np.exp(-1 / (7.5 * 0.3))
    p_true[0] = p_cmd[0]
    for k in range(1, t.size):
        p_true[k] = a * p_true[k - 1] + (1 - a) * p_cmd[k]
    rng = np.random.default_rng(5)
    h, _ = paper.hbma_mpi().predict(p_true)
    log = log_from_arrays(t, p_true + 0.0005 * rng.standard_normal(t.size),
                          h + 0.05 * rng.standard_normal(t.size))
    prep = preprocess(log)
    levels = st.p_bar[np.searchsorted(st.t_s, prep.t, side="right") - 1]
    dwells = 1 + np.count_nonzero(np.diff(st.p_bar))  # consecutive equal levels: one dwell
    assert prep.segment.max() + 1 == dwells
    assert np.abs(prep.x - levels).max() < 3 * 0.0005 / np.sqrt(10)


def test_variance_mask_drops_the_creep_after_each_step():
    frame = _staircase_log(noise_h=0.02, tau_s=0.6)
    log = log_from_arrays(frame.t_s, frame.p_meas_bar, frame.h_mm)
    keep = transient_mask(log, PreprocessConfig(transient="variance", window_s=1.5))
    static, _ = paper.hbma_mpi().predict(frame.p_cmd_bar.to_numpy())
    lag = np.abs(frame.h_mm.to_numpy() - static)
    # kept samples have settled (error a few noise sigmas), and most of each dwell is kept
    assert np.percentile(lag[keep], 99) < 0.12
    assert np.median(lag[~keep]) > np.median(lag[keep])
    assert 0.4 < keep.mean() < 0.9


def test_noise_level_estimate():
    rng = np.random.default_rng(3)
    signal = np.repeat(np.arange(50) * 1.0, 40) + 0.05 * rng.standard_normal(2000)
    assert noise_level(signal) == pytest.approx(0.05, rel=0.1)


# ----------------------------------------------------------------------------- preprocess
def test_preprocess_segments_smoothing_and_hold():
    frame = _staircase_log()
    log = log_from_arrays(frame.t_s, frame.p_meas_bar, frame.h_mm, frame.p_cmd_bar)
    cfg = PreprocessConfig(settle_s=1.0, smooth_window=5, rate_hz=None)
    prep = preprocess(log, cfg)
    keep = transient_mask(log, cfg)
    # reference: per run of kept samples between steps, a centred mean truncated at the ends
    y_ref, x_ref = [], []
    idx = np.flatnonzero(keep)
    breaks = np.flatnonzero((np.diff(idx) > 1) | (np.diff(log.step[idx]) != 0)) + 1
    for seg in np.split(idx, breaks):
        ys = log.y[seg]
        y_ref += [ys[max(k - 2, 0): k + 3].mean() for k in range(ys.size)]
        x_ref += [log.x[seg].mean()] * seg.size
    np.testing.assert_allclose(prep.y, y_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(prep.x, x_ref, rtol=0, atol=1e-12)
    assert prep.segment.max() + 1 == len(np.split(idx, breaks))


def test_preprocess_resamples_onto_one_uniform_clock():
    frame = _staircase_log()
    rng = np.random.default_rng(1)
    t = frame.t_s.to_numpy() + rng.uniform(-0.02, 0.02, len(frame))  # logger jitter
    log = log_from_arrays(t, frame.p_meas_bar, frame.h_mm, frame.p_cmd_bar)
    prep = preprocess(log, PreprocessConfig(settle_s=1.0, rate_hz=5.0, smooth="none",
                                            hold_input=False))
    k = (prep.t - t[0]) * 5.0
    np.testing.assert_allclose(k, np.round(k), atol=1e-9)
    # values are linear interpolation within the segment
    seg0 = prep.segment == 3
    raw = (t >= prep.t[seg0][0] - 0.2) & (t <= prep.t[seg0][-1] + 0.2)
    np.testing.assert_allclose(prep.y[seg0], np.interp(prep.t[seg0], t[raw], log.y[raw]))


def test_preprocess_normalises_and_keeps_the_ranges():
    frame = _staircase_log()
    prep = preprocess(log_from_arrays(frame.t_s, frame.p_meas_bar, frame.h_mm, frame.p_cmd_bar))
    assert prep.xn.min() == 0.0 and prep.xn.max() == 1.0
    assert prep.yn.min() == 0.0 and prep.yn.max() == 1.0
    np.testing.assert_allclose(prep.scaling.y_from_n(prep.yn), prep.y)
    np.testing.assert_allclose(prep.scaling.x_from_n(prep.xn), prep.x)
    assert prep.scaling.x_max == pytest.approx(0.1, abs=3e-4)


def test_preprocess_bad_settings_and_too_little_data():
    frame = _staircase_log()
    log = log_from_arrays(frame.t_s, frame.p_meas_bar, frame.h_mm, frame.p_cmd_bar)
    with pytest.raises(ValueError, match="only 0 samples left after transient exclusion"):
        preprocess(log, PreprocessConfig(min_segment=10_000))
    with pytest.raises(ValueError, match="'p_meas_bar' is constant over the 38 samples kept"):
        preprocess(log, PreprocessConfig(settle_s=10.0))
    with pytest.raises(ValueError, match="transient"):
        PreprocessConfig(transient="magic")
    with pytest.raises(ValueError, match="smooth_window"):
        PreprocessConfig(smooth_window=4)
    with pytest.raises(ValueError, match="hold_input"):
        PreprocessConfig(transient="none")
    flat = log_from_arrays(frame.t_s, frame.p_meas_bar, np.full(len(frame), 3.3),
                           frame.p_cmd_bar)
    with pytest.raises(ValueError, match="'h_mm' is constant"):
        preprocess(flat)


# ----------------------------------------------------------------------------- compression
def _mpi_objective(x, y, weight, params, offset=0.0):
    r, w, d, v = params
    yhat, _ = ops.mpi(x, r, w, d, v)
    return float(np.sum((weight * (yhat - y)) ** 2)) + offset


def test_compressed_and_full_objectives_agree_for_any_parameters():
    frame = _staircase_log()
    prep = preprocess(log_from_arrays(frame.t_s, frame.p_meas_bar, frame.h_mm, frame.p_cmd_bar))
    c = compress(prep.xn, prep.yn)
    assert c.n_rows / c.x.size > 20 and c.n_rows == prep.n
    rng = np.random.default_rng(7)
    r = np.sort(rng.uniform(0, 1, 6))
    r[0] = 0.0
    d = np.sort(rng.uniform(-0.3, 1.0, 5))
    for _ in range(25):
        w, v = rng.normal(0, 2, r.size), rng.normal(0, 2, d.size)
        full = _mpi_objective(prep.xn, prep.yn, 1.0, (r, w, d, v))
        comp = _mpi_objective(c.x, c.y, c.weight, (r, w, d, v), c.offset)
        assert abs(full - comp) <= 1e-9 * max(1.0, full)
        # and the model outputs on the runs are the full outputs, run by run
        y_full, _ = ops.mpi(prep.xn, r, w, d, v)
        y_comp, _ = ops.mpi(c.x, r, w, d, v)
        np.testing.assert_allclose(np.repeat(y_comp, c.count), y_full, rtol=0, atol=1e-12)


def test_compress_offset_is_the_within_run_sum_of_squares():
    x = np.array([0.0, 0.0, 0.0, 0.4, 0.4, 0.0])
    y = np.array([1.0, 2.0, 6.0, 5.0, 7.0, 9.0])
    c = compress(x, y)
    assert c.count.tolist() == [3, 2, 1]
    assert c.y.tolist() == [3.0, 6.0, 9.0]
    assert c.offset == pytest.approx((4 + 1 + 9) + (1 + 1) + 0)
    with pytest.raises(ValueError, match="non-finite value at index 1"):
        compress([0.0, np.nan], [1.0, 2.0])

