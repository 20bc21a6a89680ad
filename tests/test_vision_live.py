"""Live tracking through the same class as a camera: a video replayed at its frame rate (timing,
flushing, LED sync), an MJPEG stream opened by URL through ``cv2.VideoCapture`` like an IP
camera, and the closed loop on the pty virtual rig with frames rendered from the twin's state as
they are requested (``softact rig-sim --pty --frames-port``) against the twin's own camera."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time

import cv2
import numpy as np
import pandas as pd
import pytest

from softact import cli, paper, paths
from softact.hysteresis.models import save_model
from softact.rig import sync
from softact.rig.run_folder import load_run
from softact.vision import live, render
from softact.vision import track as tr

FPS = 30.0
SCENE, CAM = render.Scene(), render.CameraModel()


def config(**kw) -> tr.TrackConfig:
    return tr.TrackConfig(render.membrane_roi(SCENE, CAM), CAM.intrinsics, CAM.plane_scale(),
                          led_roi=render.led_roi(SCENE, CAM), **kw)


@pytest.fixture(scope="module")
def replay_video(tmp_path_factory):
    """150 frames (5 s): 15 undeformed, then a stroke; LED blinks with partial exposures."""
    n = 150
    h = np.concatenate([np.zeros(15), 9.0 - 9.0 * np.cos(np.linspace(0, 2 * np.pi, n - 15))])
    on_periods = [(20.4, 26.7), (40.2, 46.5), (60.6, 66.9), (120.3, 126.6)]   # in frames
    frac = np.zeros(n)
    for a, b in on_periods:
        frac += np.clip(np.minimum(np.arange(n) + 1, b) - np.maximum(np.arange(n), a), 0, 1)
    path = tmp_path_factory.mktemp("replay") / "run.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (CAM.width, CAM.height))
    rng = np.random.default_rng(41)
    for hi, fi in zip(h, frac):
        writer.write(render.render_frame(hi, fi, SCENE, CAM, rng))
    writer.release()
    return path, h, np.array([0.5 * (a + b) for a, b in on_periods]) / FPS


def test_replayed_video_is_tracked_live_at_its_frame_rate(replay_video, tmp_path):
    path, h, blinks = replay_video
    out = tmp_path / "live.csv"
    # a driver queue that holds the whole video: however late the tracker runs, no frame is lost
    camera = live.LiveCamera(live.ReplayCapture(path, buffers=len(h)), config())
    t0 = time.monotonic()
    camera.start(out)
    polled = []
    while not camera.wait(0.13):                       # a rig run polls at its sample rate
        polled.append(camera.poll())
        # flushed as tracked: every row handed to the run is in the file already
        assert len(out.read_text().splitlines()) - 1 >= sum(map(len, polled))
    polled.append(camera.close())
    rows = np.concatenate(polled)
    assert time.monotonic() - t0 >= 149 / FPS          # played at its frame rate, not faster
    table = tr.read_track(out)
    assert len(table) == 150 and (table["quality"] == "ok").all()
    err = np.abs(table["h_mm"].to_numpy() - h)
    assert np.median(err) <= 0.03 and err.max() <= 0.1
    # host-clock timestamps of capture (when the replayed camera released each frame, not when
    # it was tracked): one frame interval apart from the first, none missing
    stamps = table["t_s"].to_numpy()
    np.testing.assert_allclose(stamps - stamps[0], np.arange(150) / FPS, atol=2e-4)
    assert (table["frame"].diff().iloc[1:] == 1).all() and stamps[0] >= t0 - 1e-4
    # what the rig run got is the CSV, with the LED as 0/1
    np.testing.assert_allclose(rows[:, 0], table["t_s"], atol=1e-6)
    np.testing.assert_allclose(rows[:, 1], table["h_mm"], atol=1e-5)
    # LED sync as a recorded run does it: blink midpoints against the video's, one clock fit
    cam_blinks = sync.sampled_blink_times(rows[:, 0], rows[:, 2].astype(int))
    clock = sync.fit_clock(blinks, cam_blinks)
    assert clock.n == 4 and np.abs(clock.residuals_s).max() < 0.02      # within a frame
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["live"]["frames"] == 150 and meta["live"]["ended"] == "end of stream"
    assert meta["live"]["stamps"] == "capture" and meta["live"]["dropped"] == 0
    assert meta["live"]["dropped_by_capture"] == 0
    assert meta["baseline"]["source"] == "frames" and meta["device"]["kind"] == "replay"


class _Clock:
    """A host clock that moves only when slept on or when a frame is read (``read_s`` each)."""

    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += seconds


class _SlowReader(live.ReplayCapture):
    def read(self):
        self.clock.sleep(0.06)      # each read takes almost two frames' time
        return super().read()


def test_a_reader_far_behind_keeps_the_capture_stamps(replay_video, tmp_path):
    """Frames read later and later (each read takes 0.06 s of the clock: the last 4 s after its
    capture, within the driver's 150-frame queue) keep the stamps of a capture on the host clock:
    rows one frame interval apart, none stamped by arrival (a loaded machine's reader 1 s behind
    used to switch to arrival times)."""
    path, h, _ = replay_video
    clock = _Clock()
    cap = _SlowReader(path, buffers=len(h), clock=clock, sleep=clock.sleep)
    camera = live.LiveCamera(cap, config(), clock=clock)
    camera.start(tmp_path / "late.csv")
    while not camera.wait(0.13):
        pass
    camera.close()
    table = tr.read_track(tmp_path / "late.csv")
    assert len(table) == 150 and camera.late_s > 3 and cap.dropped == 0
    stamps = table["t_s"].to_numpy()
    np.testing.assert_allclose(stamps - stamps[0], np.arange(150) / FPS, atol=1e-9)
    assert json.loads((tmp_path / "late.json").read_text())["live"]["stamps"] == "capture"


def _shows(rows: np.ndarray, h: float, led: int) -> bool:
    """Six tracked rows, all at height ``h`` (to 0.05 mm) with the LED ``led``."""
    return len(rows) == 6 and bool(np.all(np.abs(rows[:, 1] - h) <= 0.05)
                                   and np.all(rows[:, 2] == led))


def test_mjpeg_stream_opens_through_the_device_path(tmp_path):
    state = {"h": 3.0, "led": False}
    scene = render.Scene(membrane_offset_mm=0.0)
    rng = np.random.default_rng(42)
    server = live.FrameServer(lambda: render.render_frame(state["h"], state["led"], scene, CAM, rng))
    try:
        cfg = tr.TrackConfig(render.membrane_roi(scene, CAM), CAM.intrinsics, CAM.plane_scale(),
                             led_roi=render.led_roi(scene, CAM))
        camera = live.LiveCamera(server.url, cfg)          # a URL, as --device takes it
        camera.start(tmp_path / "stream.csv")
        rows = []
        for h, led in ((3.0, False), (8.0, True), (8.0, False)):
            state["h"], state["led"] = h, led
            got = np.zeros((0, 3))
            # frames in flight show the old state first: wait for six in a row of the new one
            # (the bound only ends a broken program: a tracker that never sees it fails)
            end = time.monotonic() + 120.0
            while not _shows(got[-6:], h, led) and time.monotonic() < end:
                got = np.vstack([got, camera.poll()])
                camera.wait(0.05)
            rows.append(got[-6:])
        camera.close()
    finally:
        server.close()
    assert camera.describe()["live"]["frames"] >= 18
    for got, (h, led) in zip(rows, ((3.0, 0), (8.0, 1), (8.0, 0))):
        assert _shows(got, h, led), (h, led, got)
    meta = json.loads((tmp_path / "stream.json").read_text())
    assert meta["device"]["kind"] == "device" and meta["baseline"]["source"] == "clamp"


class _Copies:
    """A capture of ``n`` copies of one image, as fast as they are read."""

    def __init__(self, image, n):
        self.image, self.left, self.ended = image, n, False

    def read(self):
        self.left -= 1
        self.ended = self.left < 0
        return (False, None) if self.ended else (True, self.image)

    def release(self):
        pass


def test_live_setup_that_cannot_decide_stops_with_the_option(tmp_path):
    blank = np.full((CAM.height, CAM.width, 3), 128, np.uint8)
    camera = live.LiveCamera(_Copies(blank, 40), config())
    camera.start(tmp_path / "blank.csv")
    camera.wait(10.0)
    with pytest.raises(ValueError, match="--colour"):
        camera.poll()
    camera.close()
    assert "no membrane stands out" in camera.stats()["error"]


def test_device_specs_are_checked():
    for bad in ("camera0", "/dev/sda", "ftp://x"):
        with pytest.raises(ValueError, match="--device"):
            live.open_capture(bad)
    with pytest.raises(ValueError, match="--camera-settings"):
        live.LiveCamera.from_options("0", None)
    try:
        import pyrealsense2  # noqa: F401
    except ImportError:
        with pytest.raises(ValueError, match="pyrealsense2 package is not installed"):
            live.open_capture("realsense")


# ----------------------------------------------------------------------------- closed loop
#: steps below the constant-pressure plateau (about 10-13 mm, where a step's end height is set by
#: where on the plateau the membrane snaps, not by the feedback): there, the steady height is the
#: controller's doing, the same whichever camera feeds it back
TRAJ = (5.5, 8.0, 6.0)
DWELL_S, SETTLE_S = 4.0, 2.0


def _rig_sim(*extra):
    proc = subprocess.Popen([sys.executable, "-m", "softact", "rig-sim", "--pty", "--seed", "5",
                             "--duration", "120", *extra], cwd=paths.project_root(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = [proc.stdout.readline().strip()]
    if "--frames-port" in extra:
        lines.append(proc.stdout.readline().strip())
    if not lines[0].startswith("/dev/"):
        proc.kill()
        pytest.fail(f"rig-sim did not print a device path: {lines} {proc.stderr.read()}")
    return proc, lines


def _run(tmp, port, camera_args, codes):
    codes[tmp.name] = cli.main([
        "run-controller", "--port", port, "--trajectory", str(tmp / "traj.csv"), "--controller",
        "mpi+pid", "--trials", "1", "--mpi-model", str(tmp / "mpi.json"), "--poly-model",
        str(tmp / "poly.json"), "--settle-s", str(SETTLE_S), "--out",
        str(tmp / "runs"), "--no-progress", *camera_args])


def _twin_truth(run, twin_log):
    """The twin's own position (its camera log, synced to the rig by the LED blinks, as a run
    does) as a function of rig time."""
    ev = run.events[(run.events["source"] == "rig") & (run.events["kind"] == "LED")]
    rig_blinks = sync.event_blink_times(ev["t_s"].to_numpy(float), ev["value"].to_numpy(float))
    cam = pd.read_csv(twin_log)
    clock = sync.fit_clock(rig_blinks, sync.sampled_blink_times(cam["t_cam_s"], cam["led"]))
    return lambda t: np.interp(t, clock.to_rig(cam["t_cam_s"].to_numpy()), cam["h_mm"])


def _steady(folder, twin_log) -> tuple[np.ndarray, float, float]:
    """Over the last 2 s of each 4 s step: the mean true position per step; the median of
    (camera position, synced to the rig by the LED as the run does, - true position), the
    camera's bias (single frames' noise averages out, and the sync takes out the camera's
    latency, which the machine's load sets); and how far the farthest position fed back to the
    controller lies from every frame the camera measured (the controller got the camera's)."""
    run = load_run(folder)
    truth = _twin_truth(run, twin_log)
    merged = run.merged
    late = (merged["t_s"] - merged.groupby("step")["t_s"].transform("first") > SETTLE_S).to_numpy()
    t, seen = merged["t_s"].to_numpy()[late], merged["h_mm"].to_numpy()[late]
    heights = pd.Series(truth(t)).groupby(merged["step"].to_numpy()[late]).mean()
    measured = np.isfinite(seen)
    cmd = pd.read_csv(folder / "commands.csv")
    late_cmd = (cmd["t_s"] - cmd.groupby("step")["t_s"].transform("first") > SETTLE_S).to_numpy()
    fed = cmd["h_feedback_mm"].to_numpy()[late_cmd]
    frames = run.camera["h_mm"].to_numpy(float)
    off_frames = np.abs(fed[:, None] - frames[None, :]).min(axis=1).max()
    return heights.to_numpy(), float(np.median(seen[measured] - truth(t[measured]))), float(off_frames)


def test_closed_loop_through_the_live_camera_on_the_pty_rig(tmp_path):
    """``run-controller --controller mpi+pid`` on the pty virtual rig, fed back by the live
    camera (frames rendered from the twin as requested, streamed as MJPEG, tracked live), and
    the same run fed back by the twin's own position camera, side by side. Both sync by the LED;
    measured by the twin's own camera (which the simulator logs in the live run too), the
    positions each camera saw in each step's steady part are the true ones (their median
    difference within 0.05 mm: a live camera 0.1 mm or 2 % off is not), every position fed
    back is one the camera measured, and both loops follow the steps up and down. How stale a
    fed-back frame is, and so where each loop settles within a step, is the machine's (its
    frame rate and latency under load), so neither is compared."""
    (tmp_path / "traj.csv").write_text("h_target_mm,dwell_s\n" +
                                       "".join(f"{h},{DWELL_S}\n" for h in TRAJ))
    save_model(paper.hbma_mpi(), tmp_path / "mpi.json")
    save_model(paper.hbma_poly(), tmp_path / "poly.json")
    live_dir, pos_dir = tmp_path / "live", tmp_path / "pos"
    for d in (live_dir, pos_dir):
        d.mkdir()
        for f in ("mpi.json", "poly.json", "traj.csv"):
            (d / f).write_bytes((tmp_path / f).read_bytes())
    live_sim, (live_pty, url) = _rig_sim("--frames-port", "0", "--frames-settings",
                                         str(live_dir / "frames.json"), "--camera-csv",
                                         str(live_dir / "twin.csv"))
    pos_sim, (pos_pty,) = _rig_sim("--camera-csv", str(pos_dir / "twin.csv"))
    codes: dict = {}
    runs = [threading.Thread(target=_run, args=(live_dir, live_pty, [
                "--camera-device", url, "--camera-settings", str(live_dir / "frames.json")], codes)),
            threading.Thread(target=_run, args=(pos_dir, pos_pty, [
                "--camera", str(pos_dir / "twin.csv")], codes))]
    try:
        for t in runs:
            t.start()
        for t in runs:
            t.join(300)
    finally:
        for proc in (live_sim, pos_sim):
            proc.terminate()
            proc.wait(60)
    assert codes == {"live": 0, "pos": 0}
    folder = live_dir / "runs" / "traj" / "mpi_pid" / "trial_0"
    meta = json.loads((folder / "run.json").read_text())
    assert meta["camera"]["kind"] == "live" and meta["sync"]["n_blinks"] == 6
    assert meta["camera"]["baseline"]["source"] == "clamp"
    stats = meta["camera"]["live"]
    # the frame rate is the machine's (30 on an idle one, 9 with the cores shared five ways);
    # frames through the whole run show in the sync on all six blinks and the fed-back positions
    assert stats["rows_not_measured"] == 0 and stats["fps_measured"] > 0
    live_h, live_err, live_off = _steady(folder, live_dir / "twin.csv")
    pos_h, pos_err, pos_off = _steady(pos_dir / "runs" / "traj" / "mpi_pid" / "trial_0",
                                      pos_dir / "twin.csv")
    print(f"steady heights by the twin's camera: fed back live {np.round(live_h, 3)} mm, by the "
          f"twin's camera {np.round(pos_h, 3)} mm (targets {TRAJ}); camera - true: live "
          f"{live_err:+.4f} mm, twin's camera {pos_err:+.4f} mm")
    assert abs(live_err) <= 0.05 and abs(pos_err) <= 0.05, (live_err, pos_err)
    assert live_off <= 6e-4 and pos_off <= 6e-4, (live_off, pos_off)  # camera.csv: 3 decimals
    for h in (live_h, pos_h):     # TRAJ rises, then falls
        assert h[0] < h[1] > h[2], h


def test_track_device_command_writes_the_live_csv_and_its_settings(tmp_path, capsys):
    """``softact track --device URL --duration S``, then ``--settings`` from what it saved."""
    scene = render.Scene(membrane_offset_mm=0.0)
    rng = np.random.default_rng(43)
    server = live.FrameServer(lambda: render.render_frame(5.0, False, scene, CAM, rng))
    camera = tmp_path / "camera.json"
    from softact.vision import calibrate as cal

    cal.save_camera(camera, CAM.intrinsics, plane=CAM.plane_scale())
    try:
        out = tmp_path / "live.csv"
        rc = cli.main(["track", "--device", server.url, "--camera", str(camera), "--roi",
                       str(render.membrane_roi(scene, CAM)), "--out", str(out), "--duration", "2",
                       "--save-settings", str(tmp_path / "live.json"), "--no-progress"])
        text = capsys.readouterr().out
        assert rc == 0 and "baseline (clamp)" in text and "live: " in text
        table = tr.read_track(out)
        assert len(table) >= 1 and np.allclose(table["h_mm"], 5.0, atol=0.05)
        config = tr.load_settings(tmp_path / "live.json")
        assert config.roi == render.membrane_roi(scene, CAM) and config.segment == "auto"
        rc = cli.main(["track", "--device", server.url, "--settings", str(tmp_path / "live.json"),
                       "--out", str(tmp_path / "again.csv"), "--duration", "1", "--no-progress"])
        assert rc == 0 and len(tr.read_track(tmp_path / "again.csv")) >= 1
        rc = cli.main(["track", "--device", server.url, "--settings", str(tmp_path / "live.json"),
                       "--roi", "1,1,50,50", "--out", str(tmp_path / "x.csv"), "--no-progress"])
        assert rc == 1 and "--settings gives the tracking options; drop --roi" in capsys.readouterr().err
    finally:
        server.close()


def test_run_commands_check_the_camera_options(tmp_path, capsys):
    for cmd in (["characterise", "--out", str(tmp_path / "c")],
                ["run-controller", "--trajectory", "half", "--out", str(tmp_path / "r"),
                 "--mpi-model", "m.json", "--poly-model", "p.json"]):
        assert cli.main([*cmd, "--camera-device", "0"]) == 1
        assert "--camera-device needs --camera-settings" in capsys.readouterr().err
        assert cli.main([*cmd, "--camera-device", "cam0", "--camera-settings", "s.json"]) == 1
        assert "--camera-device 'cam0'" in capsys.readouterr().err
