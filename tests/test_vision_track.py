"""Tracking end to end: rendered video and frame folders through ``softact calibrate`` and
``softact track``, against the heights and LED switches they were rendered with; bad input
gives flagged rows or clear errors, never a crash mid-video."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pandas as pd
import pytest

from softact import cli
from softact.vision import calibrate as cal
from softact.vision import led as ld
from softact.vision import render
from softact.vision import track as tr

SCENE, CAM = render.Scene(), render.CameraModel()
ROI, LED_ROI = render.membrane_roi(SCENE, CAM), render.led_roi(SCENE, CAM)
FPS = 30.0


def heights(n: int) -> np.ndarray:
    """15 undeformed frames, then a ramp to 20 mm and back down."""
    ramp = np.concatenate([np.linspace(0, 20, (n - 15) // 2), np.linspace(20, 2, n - 15 - (n - 15) // 2)])
    return np.concatenate([np.zeros(15), ramp])


def led_pattern(n: int) -> np.ndarray:
    on = np.zeros(n, bool)
    on[20:26] = on[40:43] = on[55:59] = True
    return on


@pytest.fixture(scope="module")
def camera_json(tmp_path_factory):
    """``softact calibrate`` on rendered boards, with a board in the membrane plane."""
    d = tmp_path_factory.mktemp("calib")
    rng = np.random.default_rng(30)
    files = []
    for i, pose in enumerate(render.checkerboard_views(CAM.intrinsics, 10, rng)):
        files.append(str(d / f"board_{i:02d}.png"))
        cv2.imwrite(files[-1], render.render_checkerboard(CAM.intrinsics, pose, rng))
    cv2.imwrite(str(d / "plane.png"), render.render_plane_board(CAM, rng))
    out = d / "camera.json"
    rc = cli.main(["calibrate", *files, "--pattern", "9x6", "--square-mm", "5", "--out", str(out),
                   "--plane-image", str(d / "plane.png"), "--no-progress"])
    assert rc == 0
    return out


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    n = 66
    h, on = heights(n), led_pattern(n)
    path = tmp_path_factory.mktemp("video") / "run.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (CAM.width, CAM.height))
    rng = np.random.default_rng(31)
    for hi, oi in zip(h, on):
        writer.write(render.render_frame(hi, oi, SCENE, CAM, rng))
    writer.release()
    return path, h, on


def test_calibrate_command_writes_a_usable_camera(camera_json, capsys):
    cam = cal.load_camera(camera_json)
    for name in ("fx", "fy", "cx", "cy"):
        assert abs(getattr(cam.intrinsics, name) / getattr(CAM.intrinsics, name) - 1) < 0.005
    assert cam.plane.method == "checkerboard" and cam.plane.source == "plane.png"
    assert cam.calibration["rms_px"] < 0.1


def test_tracked_video_reproduces_rendered_heights_and_led(video, camera_json, tmp_path, capsys):
    path, h, on = video
    out = tmp_path / "position.csv"
    rc = cli.main(["track", str(path), "--camera", str(camera_json), "--roi", str(ROI),
                   "--led-roi", str(LED_ROI), "--out", str(out), "--no-progress"])
    assert rc == 0
    assert "66 frames: ok 66" in capsys.readouterr().out
    table = tr.read_track(out)
    assert list(table.columns[:3]) == ["t_s", "h_mm", "quality"]
    np.testing.assert_allclose(table["t_s"], np.arange(66) / FPS, atol=1e-6)
    err = np.abs(table["h_mm"].to_numpy() - h)
    # calibrated camera and checkerboard plane: the whole measuring chain
    assert np.median(err) < 0.02 and err.max() < 0.06
    events = ld.led_events(table["t_s"], table["led_level"])
    rising = np.flatnonzero(~on[:-1] & on[1:])
    np.testing.assert_allclose(events, (rising + 0.5) / FPS, atol=1e-4)
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["counts"] == {"ok": 66} and meta["plane"]["method"] == "checkerboard"
    assert meta["baseline"]["n"] == 15


def write_folder(folder, n=14, drop=(5,), corrupt=(7,), blank=(9,)):
    rng = np.random.default_rng(32)
    folder.mkdir()
    for i in range(n):
        if i in drop:
            continue
        name = folder / f"frame_{i:04d}.png"
        if i in corrupt:
            name.write_bytes(b"\x89PNG garbage")
        elif i in blank:
            cv2.imwrite(str(name), np.full((CAM.height, CAM.width, 3), 200, np.uint8))
        else:
            cv2.imwrite(str(name), render.render_frame(0.0 if i < 4 else 6.0, False, SCENE, CAM, rng))
    return folder


def config(**kw):
    kw.setdefault("baseline_frames", 3)
    return tr.TrackConfig(ROI, CAM.intrinsics, CAM.plane_scale(), led_roi=LED_ROI, **kw)


def test_frame_folder_keeps_dropped_bad_and_empty_frames_visible(tmp_path):
    folder = write_folder(tmp_path / "frames")
    res = tr.track_frames(tr.FrameSource(folder, fps=FPS), config(), out=tmp_path / "p.csv")
    t = res.table
    assert len(t) == 13                                          # every file, one row each
    gaps = np.diff(t["t_s"].to_numpy())
    assert gaps.max() == pytest.approx(2 / FPS) and gaps.min() == pytest.approx(1 / FPS)
    q = dict(zip(t["frame"], t["quality"]))
    by_name = dict(zip(t["t_s"].round(4), t["quality"]))
    assert by_name[round(7 / FPS, 4)] == "unreadable" and by_name[round(9 / FPS, 4)] == "no_contour"
    assert sum(v == "ok" for v in q.values()) == 11
    ok = t["quality"] == "ok"
    assert t.loc[~ok, "h_mm"].isna().all()
    np.testing.assert_allclose(t.loc[ok & (t["t_s"] > 4.5 / FPS), "h_mm"], 6.0, atol=0.03)
    assert res.counts == {"ok": 11, "unreadable": 1, "no_contour": 1}
    pd.testing.assert_frame_equal(tr.read_track(tmp_path / "p.csv")[["t_s", "quality"]],
                                  t[["t_s", "quality"]])


def test_folder_timestamps_file_wins_over_names(tmp_path):
    folder = write_folder(tmp_path / "frames", n=6, drop=(), corrupt=(), blank=())
    times = [0.0, 0.031, 0.07, 0.1, 0.5, 0.53]
    pd.DataFrame({"file": [f"frame_{i:04d}.png" for i in range(6)], "t_s": times}).to_csv(
        folder / "timestamps.csv", index=False)
    res = tr.track_frames(tr.FrameSource(folder), config())
    np.testing.assert_allclose(res.table["t_s"], times)
    (folder / "timestamps.csv").write_text("file,t_s\nframe_0000.png,0.0\nframe_0001.png,abc\n")
    with pytest.raises(ValueError, match=r"timestamps.csv: row 3, column t_s: not a number"):
        tr.FrameSource(folder)


def test_video_timestamps_file_gives_the_frame_times(tmp_path):
    path = tmp_path / "short.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (CAM.width, CAM.height))
    rng = np.random.default_rng(35)
    for h in (0.0, 0.0, 3.0, 5.0):
        writer.write(render.render_frame(h, False, SCENE, CAM, rng))
    writer.release()
    times = tmp_path / "times.csv"
    times.write_text("frame,t_s\n0,10.0\n1,10.04\n2,10.2\n3,10.23\n")
    res = tr.track_frames(tr.FrameSource(path, timestamps=times), config(baseline_frames=2))
    np.testing.assert_allclose(res.table["t_s"], [10.0, 10.04, 10.2, 10.23])
    np.testing.assert_allclose(res.table["h_mm"], [0.0, 0.0, 3.0, 5.0], atol=0.05)
    times.write_text("frame,t_s\n0,10.0\n1,10.04\n")
    with pytest.raises(ValueError, match="no timestamp for video frame 2"):
        tr.FrameSource(path, timestamps=times)


def test_video_source_errors_are_clear(tmp_path, camera_json, capsys):
    with pytest.raises(FileNotFoundError, match="no such video"):
        tr.FrameSource(tmp_path / "missing.avi")
    bad = tmp_path / "bad.avi"
    bad.write_bytes(b"this is not a video")
    with pytest.raises(ValueError, match="cannot open this video"):
        tr.FrameSource(bad)
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no images"):
        tr.FrameSource(tmp_path / "empty")
    rc = cli.main(["track", str(bad), "--camera", str(camera_json), "--roi", str(ROI),
                   "--out", str(tmp_path / "x.csv"), "--no-progress"])
    assert rc == 1 and "cannot open this video" in capsys.readouterr().err
    nocam = cal.save_camera(tmp_path / "noplane.json", CAM.intrinsics)
    rc = cli.main(["track", str(bad), "--camera", str(nocam), "--roi", str(ROI),
                   "--out", str(tmp_path / "x.csv"), "--no-progress"])
    assert rc == 1 and "no plane scale" in capsys.readouterr().err


def test_video_without_membrane_reports_instead_of_crashing(tmp_path, camera_json, capsys):
    path = tmp_path / "blank.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (CAM.width, CAM.height))
    for _ in range(5):
        writer.write(np.full((CAM.height, CAM.width, 3), 200, np.uint8))
    writer.release()
    out = tmp_path / "blank.csv"
    rc = cli.main(["track", str(path), "--camera", str(camera_json), "--roi", str(ROI),
                   "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 1 and "no membrane stands out" in err and "--colour" in err
    assert not out.exists()                       # the setup failed: nothing half-written
    rc = cli.main(["track", str(path), "--camera", str(camera_json), "--roi", str(ROI),
                   "--colour", "red", "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 1 and "baseline not measured" in err and "--baseline-px" in err


def test_interrupted_run_keeps_the_rows_already_written(tmp_path):
    rng = np.random.default_rng(33)
    frames_done = []

    def frames():
        for i in range(40):
            if i == 25:
                raise RuntimeError("camera unplugged")
            frames_done.append(i)
            yield tr.Frame(i, i / FPS, render.render_frame(0.0 if i < 3 else 4.0, False, SCENE, CAM, rng),
                           f"f{i}")

    with pytest.raises(RuntimeError, match="unplugged"):
        tr.track_frames(frames(), config(), out=tmp_path / "cut.csv")
    table = tr.read_track(tmp_path / "cut.csv")
    assert len(table) == 25 and (table["quality"] == "ok").all()


def test_read_track_names_file_row_and_column(tmp_path):
    p = tmp_path / "t.csv"

    def check(text, match):
        p.write_text(text)
        with pytest.raises(ValueError, match=match):
            tr.read_track(p)

    check("t_s,h_mm\n0.0,1.0\n", "missing column 'quality'")
    check("t_s,h_mm,quality\n0.0,1.0,ok\n0.0,1.1,ok\n", r"t.csv: row 3, column t_s: not increasing")
    check("t_s,h_mm,quality\n0.0,1.0,ok\n0.1,1.1,great\n", r"row 3, column quality: unknown flag")
    check("t_s,h_mm,quality\n0.0,nan,ok\n", r"row 2, column h_mm: NaN on an ok row")
    check("t_s,h_mm,quality\n0.0,x,ok\n", r"row 2, column h_mm: not a number")



def test_tracked_led_syncs_with_the_rig_log(tmp_path, camera_json):
    """Frames rendered with the LED the rig switched, on a camera clock with an offset and a
    drift, tracked by ``softact track``; the CSV's blink times against the rig's LED events give
    back the clock through ``softact.rig.sync.fit_clock``."""
    sync = pytest.importorskip("softact.rig.sync")
    offset, drift, dt = 3.25, 250e-6, 1 / FPS            # t_rig = offset + (1 + drift) t_cam
    on_periods = [(4.0, 4.2), (4.4, 4.6), (299.0, 299.2), (299.4, 299.6)]   # rig clock, s
    rig_t = np.array([t for period in on_periods for t in period])
    rig_blinks = sync.event_blink_times(rig_t, [1, 0] * len(on_periods))

    def cam(t_rig):
        return (t_rig - offset) / (1 + drift)

    folder = tmp_path / "frames"
    folder.mkdir()
    rng = np.random.default_rng(34)
    # frames only around the blinks (a long run's camera file, cut): index k at t_cam = k / 30
    windows = [(cam(3.9), cam(4.7)), (cam(298.9), cam(299.7))]
    for w, (c0, c1) in enumerate(windows):
        for k in range(int(np.ceil(c0 * FPS)), int(c1 * FPS) + 1):
            t1 = k / FPS                                   # exposure (t1 - dt, t1], camera clock
            r0, r1 = offset + (1 + drift) * (t1 - dt), offset + (1 + drift) * t1
            lit = sum(max(0.0, min(r1, b) - max(r0, a)) for a, b in on_periods) / (r1 - r0)
            frame = render.render_frame(0.0 if w == 0 else 12.0, min(lit, 1.0), SCENE, CAM, rng)
            cv2.imwrite(str(folder / f"frame_{k:06d}.png"), frame, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    out = tmp_path / "position.csv"
    rc = cli.main(["track", str(folder), "--camera", str(camera_json), "--roi", str(ROI),
                   "--led-roi", str(LED_ROI), "--out", str(out), "--no-progress"])
    assert rc == 0
    table = tr.read_track(out)
    assert (table["quality"] == "ok").all()
    cam_blinks = ld.led_blinks(table["t_s"], table["led_level"])
    clock = sync.fit_clock(rig_blinks, cam_blinks)
    # the level reaches 50 % half an exposure after each switch: a constant lag in the offset
    assert clock.offset_s == pytest.approx(offset - (1 + drift) * dt / 2, abs=2e-3)
    assert clock.drift == pytest.approx(drift, abs=10e-6)
    assert clock.rms_s < 2e-3
    np.testing.assert_allclose(clock.to_rig(cam_blinks), rig_blinks, atol=2e-3)
