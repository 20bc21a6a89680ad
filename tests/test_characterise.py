"""``softact characterise`` with continuous excitation: on sim:// and over a real pseudo-terminal."""

from __future__ import annotations

import json

import numpy as np
import pytest

from softact import cli
from softact.identify.excitation import waveform
from softact.identify.preprocess import detect_excitation, read_log
from softact.rig.characterise import characterise
from softact.rig.run_folder import load_run

FAST = {"blink": (200, 200, 2), "settle_s": 0.5, "progress": False}


@pytest.mark.parametrize("wave, params", [
    ("sine", {"low": 0.0, "high": 0.12, "freq_hz": 0.5, "cycles": 3}),
    ("am-sine", {"low": 0.01, "high": 0.15, "freq_hz": 0.5, "cycles": 6, "envelopes": 1}),
    ("random", {"low": 0.01, "high": 0.1, "duration_s": 20, "step_bar": 0.004, "seed": 3}),
])
def test_continuous_waveforms_are_recorded_on_sim(tmp_path, wave, params):
    res = characterise("sim://?seed=9", wave=wave, wave_params=params, out_dir=tmp_path / wave,
                       rate_hz=25.0, **FAST)
    assert res.status == "complete" and res.meta["settings"]["waveform"] == wave
    assert res.meta["settings"]["high_bar"] == params["high"]
    merged = res.merged
    assert "cycle" in merged.columns and merged["h_mm"].notna().all()
    assert merged["p_cmd_bar"].max() <= params["high"] + 1e-4
    changes = np.diff(merged["p_cmd_bar"].to_numpy()) != 0
    assert changes.mean() > 0.6  # updated 20 times a second: no dwells
    period = np.median(np.diff(res.pressure["t_dev_ms"]))
    assert period == 40
    log = read_log(tmp_path / wave / "merged.csv")
    assert detect_excitation(log).kind == "continuous"
    assert load_run(tmp_path / wave).meta["schedule"]["labels"] == ["cycle"]


def test_the_command_line_takes_waveform_parameters_and_checks_them(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["characterise", "--port", "sim://?seed=2", "--waveform", "am-sine", "--low", "0.01",
            "--high", "0.12", "--freq", "0.5", "--cycles", "4", "--rate-hz", "20", "--out",
            str(out), "--no-progress"]
    assert cli.main(args) == 0
    assert "complete:" in capsys.readouterr().out
    meta = json.loads((out / "run.json").read_text())
    assert meta["settings"]["waveform"] == "am-sine" and meta["settings"]["cycles"] == 4
    assert meta["runner"]["rate_hz"] == 20.0
    assert cli.main(args[:-3] + ["--out", str(tmp_path / "b"), "--high", "0.3"]) == 1
    assert "outside the pressure limits [0, 0.25] bar" in capsys.readouterr().err
    assert cli.main(["characterise", "--waveform", "sine", "--duration", "5", "--out",
                     str(tmp_path / "c")]) == 1
    assert "--duration does not apply to --waveform sine" in capsys.readouterr().err


def test_a_sine_over_a_real_pseudo_terminal(pty_rig, tmp_path):
    path, camera = pty_rig
    sine = {"high": 0.1, "freq_hz": 0.5, "cycles": 2, "update_hz": 10}
    res = characterise(path, wave="sine", wave_params=sine, out_dir=tmp_path / "run",
                       camera=camera, rate_hz=10.0,
                       blink=(300, 300, 2), settle_s=0.3, progress=False)
    assert res.status == "complete", res.meta["message"]
    assert res.meta["virtual"] is False and res.meta["settings"]["waveform"] == "sine"
    c = res.meta["counts"]
    assert c["lines_corrupt"] == 0 and c["lost_samples"] == 0 and c["watchdog_events"] == 0
    merged = res.merged
    assert merged["h_mm"].notna().mean() > 0.95
    # the whole sine streamed in order: the host's set points are the waveform's 40 ticks, and
    # the firmware applied only those, in that order (which ticks its 10 Hz samples catch is the
    # scheduler's: two cadences of one rate on one machine), and the pressure followed
    wave = waveform("sine", **sine).p_bar
    events = load_run(tmp_path / "run").events
    sent = events.query("source == 'host' and kind == 'SET'")["value"].astype(float).to_numpy()
    np.testing.assert_allclose(sent, wave, atol=5e-5)
    applied = merged.loc[merged["step"] >= 0, "p_cmd_bar"].to_numpy()
    applied = applied[np.r_[True, np.diff(applied) != 0]]
    at = 0
    for p in applied:                # each one a set point sent at or after the one before it
        later = np.flatnonzero(np.abs(sent[at:] - p) <= 5e-5)
        assert later.size, f"set point {p} applied out of order or never sent"
        at += int(later[0])
    assert merged["p_meas_bar"].max() > 0.05
