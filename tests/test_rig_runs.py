"""Recorded runs on the virtual rig: fault injection, crash safety, sync, policies, loading."""

import json
import os
import re
import shutil
import signal
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from softact import cli, paths
from softact.identify.excitation import staircase
from softact.rig import protocol as P
from softact.rig.faults import HOLD_NOTICE
from softact.rig.client import Received, RigClient
from softact.rig.characterise import characterise
from softact.rig.record import FileCamera, Recorder
from softact.rig.run_folder import COLUMNS, load_run
from softact.rig.sequence import RunSequence, Schedule, run_sequence

SHORT = staircase(loops=(0.04,), step=0.01, dwell_s=1.0, peak_dwell_s=5.0)
FAST = {"blink": (200, 200, 2), "settle_s": 0.5, "progress": False}


def record(url, out, schedule=None, **kw):
    """Run a schedule through a fresh client; return the result and the virtual rig."""
    with RigClient(url) as client:
        rig = client.virtual_rig
        res = run_sequence(client, schedule or Schedule.from_staircase(SHORT), out,
                           **{**FAST, **kw})
    return res, rig


def truth_samples(rig):
    out = {}
    for raw in rig.truth:
        if raw.startswith(b"$S,"):
            s = P.parse_device_line(raw)
            out[s.seq] = s
    return out


def check_against_truth(res, rig):
    """No corrupt row in the CSV, and every lost sample inside a reported gap."""
    truth = truth_samples(rig)
    rows = res.pressure
    assert rows["seq"].is_monotonic_increasing and rows["seq"].is_unique
    for r in rows.itertuples():
        s = truth[r.seq]
        assert (r.t_dev_ms, P.bar_to_e4(r.p_cmd_bar), P.bar_to_e4(r.p_meas_bar), r.adc_counts,
                r.led, r.state) == (s.t_ms, s.p_cmd_e4, s.p_meas_e4, s.adc, s.led, s.state)
    lost = [g for g in res.meta["gaps"] if g["kind"] == "lost"]
    first, last = rows["seq"].iloc[0], rows["seq"].iloc[-1]
    missing = sorted(set(range(first, last + 1)) - set(rows["seq"]))
    covered = sorted(q for g in lost for q in range(g["after_seq"] + 1, g["after_seq"] + 1 + g["missing"]))
    assert missing == covered
    assert res.meta["counts"]["lost_samples"] == len(missing)
    return missing


def test_clean_run_records_everything(tmp_path):
    res, rig = record("sim://?seed=21", tmp_path / "run")
    assert res.status == "complete" and res.meta["vented"] is True
    assert check_against_truth(res, rig) == []
    assert set(res.merged.columns) == set(COLUMNS["merged.csv"]) | {"loop"}
    steps = res.merged.groupby("step")["p_cmd_bar"].first().round(4).tolist()
    assert steps == SHORT.p_bar.round(4).tolist()
    assert res.merged["h_mm"].notna().all()
    sync = res.meta["sync"]
    assert sync["n_blinks"] == 4 and sync["rig_blinks_from"] == "firmware LED events"
    assert sync["residual_max_s"] < 1 / 30
    assert res.clock.to_rig(rig.params.camera_offset_s) == pytest.approx(-res.pressure["t_dev_ms"].iloc[0] / 1000,
                                                                         abs=0.05)
    assert rig.firmware.setpoint_e4 == 0
    meta = json.loads((tmp_path / "run" / "run.json").read_text())
    assert meta["schema_version"] == 1 and meta["files"]["merged.csv"]["columns"]["h_mm"].endswith("mm")


class LaggingCamera:
    """The virtual rig's camera as a program logging it to a file would hand it over: the frames
    of the last ``lag_s`` (camera clock) not yet written, even when the run stops reading."""

    def __init__(self, client, lag_s):
        self.rig, self.lag_s, self._held = client.virtual_rig, lag_s, np.zeros((0, 3))

    def poll(self):
        rows = np.vstack([self._held, self.rig.poll_camera()])
        if not rows.size:
            return rows
        ready = rows[:, 0] <= rows[-1, 0] - self.lag_s
        self._held = rows[~ready]
        return rows[ready]

    close = poll

    def describe(self):
        return {"kind": "lagging", "lag_s": self.lag_s}


@pytest.mark.parametrize("lag_s", [0.2, 1.5, 4.0])
def test_a_camera_that_lags_the_rig_is_waited_for_until_it_shows_the_end_blinks(tmp_path, lag_s):
    """The end blinks are the last thing a run does (then 0.5 s more): a camera 1.5 s or 4 s
    behind has not shown them yet. The run records on until it has, and syncs on all four."""
    with RigClient("sim://?seed=21") as client:
        cam = LaggingCamera(client, lag_s)
        res = run_sequence(client, Schedule.from_staircase(SHORT), tmp_path / "run", camera=cam,
                           **FAST)
    assert res.status == "complete" and res.meta["sync"]["n_blinks"] == 4, res.meta["sync"]
    ends = res.events[res.events["kind"] == "PHASE"]
    after_blinks = res.pressure["t_s"].iloc[-1] - ends["t_s"].iloc[-1]
    assert after_blinks < 0.8 + 0.6 + lag_s + 0.5     # two blinks, the 0.5 s, the lag, a batch


@pytest.mark.parametrize("faults", ["garbage=0.03", "badsum=0.03", "drop=0.03", "split=1",
                                    "garbage=0.02&badsum=0.02&drop=0.02&split=1"])
@pytest.mark.parametrize("seed", [31, 32])
def test_faults_never_reach_the_csv(tmp_path, faults, seed):
    res, rig = record(f"sim://?seed={seed}&{faults}", tmp_path / "run")
    assert res.status in ("complete", "error")
    if res.status == "error":
        assert res.meta["message"]
    missing = check_against_truth(res, rig)
    c = res.meta["counts"]
    if "garbage" in faults or "badsum" in faults:
        assert c["lines_corrupt"] > 0
    if "badsum" in faults:
        assert res.meta["corrupt_reasons"].get("checksum mismatch", 0) > 0
    if "drop" in faults:
        assert missing and c["gaps"] >= 1
    assert rig.firmware.setpoint_e4 == 0


def test_short_stall_completes_with_a_time_gap(tmp_path):
    res, rig = record("sim://?seed=22&stall=4:2", tmp_path / "run")
    assert res.status == "complete"
    assert check_against_truth(res, rig) == []
    (gap,) = res.meta["gaps"]
    assert gap["kind"] == "stall" and gap["t_to_s"] - gap["t_from_s"] == pytest.approx(2.0, abs=0.3)


def test_long_stall_ends_with_an_error_and_a_vented_rig(tmp_path):
    res, rig = record("sim://?seed=23&stall=4:6", tmp_path / "run", stall_abort_s=2.0)
    assert res.status == "error"
    assert re.search(r"no samples for \d|no reply to SET after 3 attempt", res.meta["message"])
    check_against_truth(res, rig)
    assert rig.firmware.setpoint_e4 == 0 and rig.firmware.state == "V"


def test_disconnect_aborts_with_a_clear_error(tmp_path):
    res, rig = record("sim://?seed=24&disconnect=5:1.5", tmp_path / "run")
    assert res.status == "error" and "link lost at t =" in res.meta["message"]
    assert "reconnected, rig vented" in res.meta["message"] and res.meta["vented"] is True
    missing = check_against_truth(res, rig)
    assert len(missing) == pytest.approx(1.5 * 7.5, abs=2)
    assert res.meta["counts"]["reconnects"] == 1 and res.meta["counts"]["watchdog_events"] == 0
    assert rig.firmware.wdt_trips == 1 and rig.firmware.setpoint_e4 == 0


def test_disconnect_can_resume(tmp_path):
    res, rig = record("sim://?seed=24&disconnect=5:1.5", tmp_path / "run", on_disconnect="resume")
    assert res.status == "complete"
    missing = check_against_truth(res, rig)
    assert missing and res.merged["step"].max() == SHORT.p_bar.size - 1
    link = res.events[res.events["kind"] == "LINK"]
    assert len(link) == 1 and "reconnected" in link["value"].iloc[0]


def _states(url, out, **kw):
    """Drive a run state by state; the states it went through, the run and the rig."""
    with RigClient(url) as client:
        rig = client.virtual_rig
        seq = RunSequence(client, Schedule.from_staircase(SHORT), out, **{**FAST, **kw})
        states = [seq.state]
        while seq.state != RunSequence.DONE:
            states.append(seq.step())
        with pytest.raises(RuntimeError, match="nothing left to step"):
            seq.step()
    return states, seq, rig


def test_the_runner_steps_through_its_states(tmp_path):
    states, seq, _ = _states("sim://?seed=24", tmp_path / "ok")
    assert states == ["connecting", "running", "venting", "done"]
    assert seq.result.status == "complete" and seq.result.meta["schedule"]["end_s"] is not None
    # a lost link, resumed: back to running after the reconnection, the schedule finished
    states, seq, _ = _states("sim://?seed=24&disconnect=5:1.5", tmp_path / "resume",
                             on_disconnect="resume")
    assert states == ["connecting", "running", "reconnecting", "running", "venting", "done"]
    assert seq.result.status == "complete"
    assert seq.result.merged["step"].max() == SHORT.p_bar.size - 1
    # aborted: vented and stopped after the reconnection, no end blinks
    states, seq, rig = _states("sim://?seed=24&disconnect=5:1.5", tmp_path / "abort")
    assert states == ["connecting", "running", "reconnecting", "venting", "done"]
    assert seq.result.status == "error" and "reconnected, rig vented" in seq.message
    phases = seq.result.events[seq.result.events["kind"] == "PHASE"]["value"].tolist()
    assert "end blinks" not in phases and rig.firmware.setpoint_e4 == 0


def test_a_silent_rig_goes_from_connecting_to_venting(tmp_path):
    states, seq, _ = _states("sim://?seed=24&stall=0:30", tmp_path / "run", stall_abort_s=2.0)
    assert states == ["connecting", "venting", "done"]
    assert seq.result.status == "error" and "no samples" in seq.message


def test_policy_drives_the_set_point_each_sample(tmp_path):
    sched = Schedule(t_s=[0.0, 2.0, 4.0], duration_s=6.0,
                     labels={"h_target_mm": np.array([5.0, 8.0, 5.0])})
    ticks = []

    def feedforward(tick):
        ticks.append(tick)
        return 0.01 * tick.labels["h_target_mm"]

    res, rig = record("sim://?seed=25", tmp_path / "run", sched, policy=feedforward)
    assert res.status == "complete" and res.meta["runner"]["policy"] == "feedforward"
    sets = res.events[res.events["kind"] == "SET"]["value"].astype(float).tolist()
    assert sets == [0.05, 0.08, 0.05]
    by_step = res.merged.groupby("step")["h_target_mm"].first().tolist()
    assert by_step == [5.0, 8.0, 5.0]
    assert np.isfinite(ticks[-1].camera_h_mm) and ticks[-1].step == 2
    assert ticks[-1].t_s == pytest.approx(6.0, abs=0.2)
    late = res.merged[(res.merged["step"] == 1)]["p_cmd_bar"]
    assert (late.iloc[1:] == 0.08).all()


def test_a_crash_in_user_code_loses_nothing_and_vents(tmp_path):
    def broken(tick):
        if tick.step == 2:
            raise RuntimeError("controller bug")
        return 0.03

    sched = Schedule(t_s=[0.0, 1.0, 2.0], duration_s=3.0, labels={"k": np.arange(3)})
    with RigClient("sim://?seed=26") as client:
        rig = client.virtual_rig
        with pytest.raises(RuntimeError, match="controller bug"):
            run_sequence(client, sched, tmp_path / "run", policy=broken, **FAST)
        run = load_run(tmp_path / "run")
        assert run.status == "error" and "controller bug" in run.meta["message"]
        assert rig.firmware.setpoint_e4 == 0
    recorded = run.pressure["seq"].tolist()
    truth = sorted(truth_samples(rig))
    assert recorded == truth[:len(recorded)] and len(recorded) >= len(truth) - 1


def test_killed_run_keeps_every_flushed_row(tmp_path):
    """kill -9 in the middle of a run (held at rig time 60.05 s by the virtual rig until the
    signal): every row received until then is on disk, and load_run recounts the run."""
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "softact", "characterise", "--port",
                             "sim://?seed=27&hold=60.05", "--out", str(out), "--no-progress"],
                            cwd=paths.project_root(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stderr.readline() == HOLD_NOTICE.format(60.05)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(60)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stderr.close()
    on_disk = json.loads((out / "run.json").read_text())
    run = load_run(out)
    assert run.status == "running"
    assert len(run.pressure) > 300 and run.pressure["seq"].is_monotonic_increasing
    assert 60.05 - 1 / 7.5 <= run.pressure["t_s"].max() <= 60.05  # every sample until the kill
    assert (np.diff(run.pressure["seq"]) == 1).all()
    assert run.pressure["p_cmd_bar"].max() <= 0.2
    assert "counts" in on_disk  # written as the run went (at most a second old) ...
    assert run.meta["counts_from_files"] is True  # ... and recounted from the files on loading
    assert run.meta["counts"]["samples_recorded"] == len(run.pressure)
    assert run.meta["counts"]["camera_frames"] == len(run.camera)


def test_runs_are_reproducible(tmp_path):
    a = characterise("sim://", seed=28, loops=(0.03,), step=0.01, dwell_s=1.0,
                     out_dir=tmp_path / "a", **FAST)
    b = characterise("sim://?seed=28", loops=(0.03,), step=0.01, dwell_s=1.0,
                     out_dir=tmp_path / "b", **FAST)
    assert a.status == b.status == "complete"
    for name in ("pressure.csv", "camera.csv", "events.csv", "merged.csv", "run.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    with pytest.raises(ValueError, match="conflicts"):
        characterise("sim://?seed=1", seed=2, loops=(0.03,), step=0.01, dwell_s=1.0,
                     out_dir=tmp_path / "c")


def test_schedule_outside_the_safe_range_is_refused_before_anything_is_sent(tmp_path):
    sched = Schedule(t_s=[0.0, 1.0], duration_s=2.0, p_cmd_bar=[0.1, 0.3])
    with RigClient("sim://?seed=29") as client:
        with pytest.raises(ValueError, match="step 1: set point 0.3 bar outside"):
            run_sequence(client, sched, tmp_path / "run", **FAST)
        assert not (tmp_path / "run").exists()
    for bad in ({"t_s": [1.0], "duration_s": 2.0}, {"t_s": [0.0, 0.0], "duration_s": 2.0},
                {"t_s": [0.0], "duration_s": 0.0}, {"t_s": [0.0], "duration_s": 1.0, "p_cmd_bar": [0.1, 0.2]},
                {"t_s": [0.0], "duration_s": 1.0, "labels": {"seq": [1]}}):
        with pytest.raises(ValueError):
            Schedule(**bad)


def test_load_run_names_file_row_and_column(tmp_path):
    res = characterise("sim://?seed=30", loops=(0.02,), step=0.01, dwell_s=1.0,
                       out_dir=tmp_path / "good", **FAST)
    bad = tmp_path / "bad"
    shutil.copytree(res.path, bad)
    lines = (bad / "pressure.csv").read_text().splitlines()
    fields = lines[4].split(",")
    fields[4] = "0.1x"
    lines[4] = ",".join(fields)
    (bad / "pressure.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=r"pressure.csv: row 5, column 'p_meas_bar': not a number"):
        load_run(bad)
    (bad / "pressure.csv").write_text("t_s,seq\n1,2\n")
    with pytest.raises(ValueError, match=r"row 1 \(header\): missing column"):
        load_run(bad)
    shutil.copy(res.path / "pressure.csv", bad / "pressure.csv")
    merged = (bad / "merged.csv").read_text().splitlines()
    merged[3] = merged[3].replace(",", ",,", 1).rsplit(",", 1)[0]
    (bad / "merged.csv").write_text("\n".join(merged) + "\n")
    with pytest.raises(ValueError, match=r"merged.csv: row 4"):
        load_run(bad)
    meta = json.loads((bad / "run.json").read_text())
    meta["schema_version"] = 99
    (bad / "run.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="schema_version 99"):
        load_run(bad)
    (bad / "run.json").unlink()
    with pytest.raises(ValueError, match="not a run folder"):
        load_run(bad)


def test_file_camera_tails_a_growing_log(tmp_path):
    path = tmp_path / "cam.csv"
    cam = FileCamera(path)
    assert cam.poll().shape == (0, 3)
    with open(path, "w") as fh:
        fh.write("t_cam_s,h_mm,led\n10.0,3.3,0\n10.03")
        fh.flush()
        assert cam.poll().tolist() == [[10.0, 3.3, 0.0]]
        fh.write("3,3.4,1\nbroken,row\n10.07,3.5,0\n")
        fh.flush()
        assert cam.poll().tolist() == [[10.033, 3.4, 1.0], [10.07, 3.5, 0.0]]
    assert cam.bad_rows == 1 and cam.close().shape == (0, 3)
    other = tmp_path / "other.csv"
    other.write_text("time,pos\n1,2\n")
    with pytest.raises(ValueError, match="expected header"):
        FileCamera(other)


def test_file_camera_skips_the_frames_of_earlier_runs(tmp_path):
    """A camera log kept open across runs: what it held when the run set up its camera is an
    earlier run's (blinks included), and only what comes after is this run's."""
    path = tmp_path / "cam.csv"
    with open(path, "w") as fh:
        fh.write("t_cam_s,h_mm,led\n1.0,3.0,1\n1.03,3.0,0\n1.07,3.1,1\n1.1")
        fh.flush()
        cam = FileCamera(path)
        assert cam.skipped_rows == 3 and cam.rows == 0
        fh.write("0,3.1,0\n5.0,4.0,1\n")
        fh.flush()
        assert cam.poll().tolist() == [[1.1, 3.1, 0.0], [5.0, 4.0, 1.0]]
    assert cam.describe()["rows_before_run"] == 3 and cam.rows == 2


def test_cli_characterise(tmp_path, capsys):
    out = tmp_path / "cli"
    args = ["characterise", "--port", "sim://", "--seed", "33", "--loops", "0.02", "--step", "0.01",
            "--dwell", "1", "--out", str(out), "--no-progress"]
    assert cli.main(args) == 0
    assert "complete:" in capsys.readouterr().out
    assert cli.main(args) == 1
    assert "already holds a run" in capsys.readouterr().err
    assert load_run(out).meta["settings"]["loops"] == [0.02]


def test_rig_sim_cli_needs_pty(capsys):
    assert cli.main(["rig-sim"]) == 1
    assert "--pty" in capsys.readouterr().err


BUNDLED = paths.runs_dir() / "virtual_characterisation_seed7"


def steady_states(merged):
    t_end = merged.groupby("step")["t_s"].transform("max")
    return (merged[merged["t_s"] > t_end - 1.0].groupby("step")
            .agg(p=("p_cmd_bar", "first"), h=("h_mm", "mean"), loop=("loop", "first")))


def test_bundled_run_shows_seed000_fig4_and_fig5():
    run = load_run(BUNDLED)
    assert run.status == "complete" and run.meta["counts"]["lost_samples"] == 0
    assert sum(f.stat().st_size for f in BUNDLED.iterdir()) < 5e6
    assert set(run.meta["files"]["merged.csv"]["columns"]) == {"t_s", "p_cmd_bar", "p_meas_bar",
                                                               "h_mm", "led", "step", "loop"}
    ss = steady_states(run.merged)
    loop1 = ss[ss["loop"] == 1]
    k = loop1["p"].to_numpy().argmax()
    up, down = loop1.iloc[:k + 1].set_index("p")["h"], loop1.iloc[k:].set_index("p")["h"]
    assert loop1["h"].max() > 24 and loop1["p"].iloc[k] == 0.2          # bell, full inflation
    assert down.loc[0.1] - up.loc[0.1] > 5                                # distinct branches
    assert up.loc[0.125] - up.loc[0.115] > 5 > up.loc[0.115] - up.loc[0.095]  # the plateau in P(H)
    ends = ss.groupby("loop")["h"].last()
    assert ((ends > 3.1) & (ends < 3.5)).all()                            # residual after each loop
    peaks = ss.groupby("loop")["h"].max()
    assert peaks.is_monotonic_decreasing                                  # loops 1-6 shrink


def test_bundled_run_is_reproduced_by_the_command_in_its_readme(tmp_path):
    readme = (BUNDLED / "README.md").read_text()
    (command,) = [ln for ln in readme.splitlines() if "-m softact characterise" in ln]
    args = command.split("-m softact ", 1)[1].split()
    args[args.index("--out") + 1] = str(tmp_path / "again")
    assert "--seed" in args and cli.main(args + ["--no-progress"]) == 0
    for name in ("pressure.csv", "camera.csv", "events.csv", "merged.csv", "run.json"):
        assert (tmp_path / "again" / name).read_bytes() == (BUNDLED / name).read_bytes(), name



def test_a_registered_rig_with_a_frame_camera_records_through_sim_url(tmp_path):
    """The rendered-frames camera plugs in through sim://NAME: render each frame, measure it."""
    from softact.rig.transport import register_rig
    from softact.rig.virtual_rig import VirtualRig
    from softact.plants.hbma import FrameCamera, TwinParams

    def render(h_mm, led_on, scene, camera, rng):
        img = np.zeros((64, 4), np.uint8)
        img[:int(round(2 * h_mm)), 0] = 200  # a column as tall as the membrane
        img[0, 3] = 255 if led_on else 10
        return img

    def measure(img):
        return float((img[:, 0] > 100).sum()) / 2, int(img[0, 3] > 128)

    register_rig("framecam", lambda seed, faults: VirtualRig(
        TwinParams(camera_rate_hz=15.0), seed=seed, faults=faults, camera=FrameCamera(render, measure)))
    res, rig = record("sim://framecam?seed=35", tmp_path / "run")
    assert res.status == "complete" and res.meta["virtual_rig"]["camera"] == "FrameCamera"
    assert res.meta["sync"]["n_blinks"] == 4
    assert np.all(np.abs(res.camera["h_mm"] * 2 - np.round(res.camera["h_mm"] * 2)) < 1e-9)
    assert res.merged["h_mm"].max() > 3.3
    with pytest.raises(Exception, match="no virtual rig registered as 'nosuch'"):
        RigClient("sim://nosuch").open()


# ----------------------------------------------------------------------------- hardening
def test_overwrite_leaves_nothing_of_the_previous_run(tmp_path, capsys):
    """A second run into the same folder whose camera file never appears: no table of the
    first run survives, the warning is recorded and printed, and the command fails."""
    out = tmp_path / "run"
    base = ["characterise", "--port", "sim://", "--seed", "36", "--loops", "0.02", "--step",
            "0.01", "--dwell", "1", "--out", str(out), "--no-progress"]
    assert cli.main(base) == 0
    assert (out / "merged.csv").exists()
    capsys.readouterr()
    missing = tmp_path / "never_written.csv"
    assert cli.main(base + ["--overwrite", "--camera", str(missing)]) == 1
    err = capsys.readouterr().err
    assert f"warning: camera file {missing} never appeared" in err
    assert not (out / "merged.csv").exists()
    run = load_run(out)
    assert run.merged is None and run.camera.empty and "table" not in run.meta
    assert any("never appeared" in w for w in run.meta["warnings"])
    assert cli.main(["fit-poly", str(out), "--out", str(tmp_path / "p.json")]) == 1
    assert "no CSV file with columns" in capsys.readouterr().err


def test_a_table_run_json_does_not_name_is_refused(tmp_path):
    """A merged.csv left beside a run that has none (e.g. from an older softact) is not
    read as this run's."""
    res = characterise("sim://?seed=37", loops=(0.02,), step=0.01, dwell_s=1.0,
                       out_dir=tmp_path / "a", camera=None, **FAST)
    assert res.merged is None
    shutil.copy(BUNDLED / "merged.csv", tmp_path / "a" / "merged.csv")
    with pytest.raises(ValueError, match="merged.csv: not part of this run"):
        load_run(tmp_path / "a")


def test_the_host_limit_is_the_lower_of_p_max_and_the_firmwares(tmp_path, capsys):
    args = ["characterise", "--port", "sim://", "--seed", "38", "--step", "0.01", "--dwell",
            "0.5", "--no-progress"]
    assert cli.main(args + ["--p-max", "1.0", "--loops", "0.5", "--out", str(tmp_path / "a")]) == 1
    err = capsys.readouterr().err
    assert "set point 0.31 bar outside the range [0, 0.3] bar" in err
    assert "above the firmware's p_max 0.3 bar" in err and not (tmp_path / "a").exists()
    assert cli.main(args + ["--p-max", "0.29", "--loops", "0.03", "--out", str(tmp_path / "b")]) == 0
    assert "pressure limit 0.29 bar (--p-max 0.29, firmware p_max 0.3)" in capsys.readouterr().out
    assert cli.main(args + ["--p-max", "0.02", "--loops", "0.03", "--out", str(tmp_path / "c")]) == 1
    err = capsys.readouterr().err
    assert "set point 0.03 bar at t = 1.5 s is outside the pressure limits [0, 0.02] bar" in err
    assert "lower --loops" in err


def test_delayed_samples_keep_the_step_of_their_device_time(tmp_path):
    """Samples taken before a step began but arriving after it (a held-up link) are labelled
    with the step they were taken in; on time, a sample just after the step gets the new one."""
    rec = Recorder(tmp_path, label_names=["loop"])

    def sample(seq, t_dev, delay):
        msg = P.Sample(seq, int(round(t_dev * 1000)), 0, 0, 0, 0, "A")
        rec.on_received(Received(msg, t_dev, 100.0 + t_dev + delay))

    rec.set_step(0, {"loop": 1}, t_host_s=100.0)
    for k in range(8):
        sample(k, k * 0.133, 0.004)          # on time: 4 ms latency
    rec.set_step(1, {"loop": 2}, t_host_s=101.05)
    sample(8, 1.064, 0.5)                    # taken at 101.064 s: in step 1, arrives late
    rec.set_step(2, {"loop": 3}, t_host_s=101.25)
    sample(9, 1.197, 0.3)                    # taken at 101.197 s (step 1), arrives in step 2
    sample(10, 1.33, 0.004)
    sample(11, 1.463, 0.004)
    rec.close()
    rows = pd.read_csv(tmp_path / "pressure.csv")
    assert rows["step"].tolist() == [0] * 7 + [0, 1, 1, 2, 2]
    assert rows["loop"].tolist() == [1] * 8 + [2, 2, 3, 3]
