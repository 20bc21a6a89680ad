"""Footage the workbook did not render: an orange dome on grey with a green LED, drawn here by a
second, independent renderer (plain numpy: supersampled shapes, its own shading, blur and
signal-dependent noise) through an ideal pinhole camera, truth known. The first frames show no
dome at all (h = 0 draws nothing above the base), then a deformed one; 30 frames are at h = 0.

``softact track`` with default options must find the baseline itself (the base's edge) or stop
with a message naming the option to give; never silently offset. Arguments that do not fit the
footage are refused first, naming the argument."""

from __future__ import annotations

import fcntl
import functools
import json
import math

import cv2
import numpy as np
import pytest

from softact import cli
from softact.vision import calibrate as cal
from softact.vision import led as ld
from softact.vision import track as tr

W, H = 640, 480
S = 8.5                      # px per mm in the membrane plane: fx = 850 px at 100 mm
AXIS_X, BASE_TOP = 318.0, 330.0
ORANGE = np.array([20.0, 120.0, 230.0])          # BGR
LED_C, LED_R = (60.0, 200.0), 10.0
FPS = 30.0
ROI = "165,126,306,220"
LED_ROI = "55,195,11,11"


def heights() -> np.ndarray:
    up = np.linspace(0.15, 20.0, 90)
    parts = [np.zeros(8), up, np.full(10, 20.0), up[::-1], np.zeros(22), np.linspace(0.3, 8.0, 40),
             np.linspace(8.0, 2.0, 32), np.full(8, 2.0)]
    return np.concatenate(parts)


def led_fraction(n: int) -> np.ndarray:
    """LED on-fraction of each frame's exposure: on at frame 20.4 to 28.7, 40.1 to 45.6, ..."""
    t0 = np.arange(n)
    out = np.zeros(n)
    for a, b in ((20.4, 28.7), (40.1, 45.6), (250.3, 260.5)):
        out += np.clip(np.minimum(t0 + 1, b) - np.maximum(t0, a), 0.0, 1.0)
    return out


def _coverage_1d(coord: np.ndarray, edge: float) -> np.ndarray:
    """Share of each pixel (centres ``coord``) lying at or beyond ``edge``."""
    return np.clip(coord + 0.5 - edge, 0.0, 1.0)


@functools.cache
def _backdrop() -> np.ndarray:
    """What every frame shows before the dome and the LED: the graded backdrop and the base."""
    v = np.arange(H, dtype=np.float64)[:, None]
    u = np.arange(W, dtype=np.float64)[None, :]
    img = np.empty((H, W, 3))
    img[:] = (150.0 + 30.0 * (v / H - 0.5) - 10.0 * (u / W))[..., None] * np.array([1.0, 1.02, 0.97])
    # the base: a slate block from the top edge down, 58 mm wide
    x0, x1 = AXIS_X - 29 * S, AXIS_X + 29 * S
    body = (_coverage_1d(v, BASE_TOP) * _coverage_1d(u, x0) * (1.0 - _coverage_1d(u, x1 + 1.0)))
    img = img * (1 - body[..., None]) + body[..., None] * np.array([85.0, 92.0, 100.0])
    img.flags.writeable = False
    return img


def draw(h_mm: float, led_on: float, rng: np.random.Generator) -> np.ndarray:
    """The second renderer: one BGR frame with the apex ``h_mm`` above the base's top edge."""
    img = _backdrop().copy()
    if h_mm > 0:
        a = 10.0 * S
        hp = h_mm * S
        r = (a * a + hp * hp) / (2 * hp)
        yc = BASE_TOP + r - hp                       # circle centre (rows grow downwards)
        half = min(r, a if hp <= r else r)
        c0, c1 = int(math.floor(AXIS_X - max(half, a) - 2)), int(math.ceil(AXIS_X + max(half, a) + 2))
        r0, r1 = int(math.floor(BASE_TOP - hp - 2)), int(math.ceil(BASE_TOP))
        ss = 8
        sub = (np.arange(ss) + 0.5) / ss - 0.5
        vv = (np.arange(r0, r1)[:, None] + sub[None, :]).reshape(-1)[:, None]
        uu = (np.arange(c0, c1)[:, None] + sub[None, :]).reshape(-1)[None, :]
        inside = ((uu - AXIS_X) ** 2 + (vv - yc) ** 2 <= r * r) & (vv < BASE_TOP)
        cover = inside.reshape(r1 - r0, ss, c1 - c0, ss).mean(axis=(1, 3))
        shade = 1.08 - 0.22 * np.clip((np.arange(r0, r1)[:, None] - (BASE_TOP - hp)) / (hp + 1.0), 0, 1)
        colour = shade[..., None] * ORANGE
        patch = img[r0:r1, c0:c1]
        img[r0:r1, c0:c1] = patch * (1 - cover[..., None]) + cover[..., None] * colour
    # the green LED, a supersampled disc
    ss = 8
    lr0, lc0 = int(LED_C[1] - LED_R - 2), int(LED_C[0] - LED_R - 2)
    n = int(2 * LED_R + 4)
    sub = (np.arange(n * ss) + 0.5) / ss - 0.5
    disc = ((lc0 + sub[None, :] - LED_C[0]) ** 2 + (lr0 + sub[:, None] - LED_C[1]) ** 2
            <= LED_R ** 2).reshape(n, ss, n, ss).mean(axis=(1, 3))
    led_colour = np.array([40.0, 70.0, 45.0]) + led_on * np.array([0.0, 165.0, 15.0])
    sl = (slice(lr0, lr0 + n), slice(lc0, lc0 + n))
    img[sl] = img[sl] * (1 - disc[..., None]) + disc[..., None] * led_colour
    img = cv2.GaussianBlur(img, (0, 0), 1.0)
    img += rng.standard_normal(img.shape) * np.sqrt(np.clip(img, 1.0, None)) * 0.35
    return np.clip(img + 0.5, 0, 255).astype(np.uint8)


@pytest.fixture(scope="session")
def footage(tmp_path_factory, worker_id):
    """The footage, drawn once per test run: the first test worker to need it draws it into the
    run's temporary folder under a lock, the others read it there."""
    run_tmp = tmp_path_factory.getbasetemp()   # under pytest-xdist, one per worker in the run's
    d = (run_tmp if worker_id == "master" else run_tmp.parent) / "footage"
    d.mkdir(exist_ok=True)
    h = heights()
    led = led_fraction(h.size)
    with open(d / "lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (d / "done").exists():
            rng = np.random.default_rng(160)
            frames = [draw(hi, li, rng) for hi, li in zip(h, led)]
            write_video(d / "orange.avi", frames)
            write_video(d / "late.avi", frames[60:120])      # starts deformed
            cal.save_camera(d / "pinhole.json",
                            cal.Intrinsics(fx=850.0, fy=850.0, cx=320.0, cy=240.0, dist=(0.0,) * 5),
                            plane=cal.PlaneScale((math.pi, 0.0, 0.0), (0.0, 0.0, 100.0),
                                                 "reference", 0.0, "ideal pinhole"))
            (d / "done").touch()
    return {"video": d / "orange.avi", "late": d / "late.avi",
            "camera": d / "pinhole.json", "h": h, "led": led}


def track(footage, tmp_path, *extra, source=None):
    out = tmp_path / "position.csv"
    rc = cli.main(["track", str(source or footage["video"]), "--camera", str(footage["camera"]),
                   "--out", str(out), "--no-progress", *extra])
    return rc, out


def test_default_options_find_the_baseline_on_the_base_edge(footage, tmp_path, capsys):
    rc, out = track(footage, tmp_path, "--roi", ROI, "--led-roi", LED_ROI)
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "baseline (clamp)" in text and "segmentation: auto: colour" in text
    table = tr.read_track(out)
    h = footage["h"]
    assert len(table) == h.size == 300
    q = table["quality"].to_numpy()
    # the 30 frames at h = 0 are flat, with height 0; so may be a dome below 1.5 px (0.18 mm),
    # the detection floor above the clamp edge; every other frame is measured
    flat = q == "flat"
    assert np.all(flat[h == 0]) and np.all(h[flat] < 0.18)
    assert np.all(table["h_mm"].to_numpy()[flat] == 0.0)
    ok = q == "ok"
    assert np.all(ok | flat)
    err = np.abs(table["h_mm"].to_numpy()[ok] - h[ok])
    assert np.median(err) <= 0.03 and err.max() <= 0.1
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["baseline"]["source"] == "clamp" and meta["baseline"]["uncertainty_mm"] < 0.02
    assert meta["segmentation"]["method"] == "colour"
    assert abs(meta["baseline"]["y_px"] - BASE_TOP) < 0.1
    # the LED edges: rising where the on-fraction crosses one half
    events = ld.led_events(table["t_s"], table["led_level"])
    frac = footage["led"]
    k = np.flatnonzero((frac[:-1] < 0.5) & (frac[1:] >= 0.5))
    truth = (k + (0.5 - frac[k]) / (frac[k + 1] - frac[k])) / FPS
    np.testing.assert_allclose(events, truth, atol=0.004)


def test_named_colour_and_hsv_ranges_track_the_same(footage, tmp_path, capsys):
    base = None
    for colour in ("orange", "5-22,120-255,80-255"):
        rc, out = track(footage, tmp_path, "--roi", ROI, "--colour", colour)
        assert rc == 0, capsys.readouterr()
        table = tr.read_track(out)
        if base is None:
            base = table["h_mm"].to_numpy()
            h = footage["h"]
            ok = table["quality"].to_numpy() == "ok"
            assert np.median(np.abs(base[ok] - h[ok])) <= 0.03
        else:
            np.testing.assert_allclose(table["h_mm"].to_numpy(), base, atol=0.02, equal_nan=True)


def write_video(path, frames):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (W, H))
    for f in frames:
        writer.write(f)
    writer.release()
    return path


ABOVE_BASE = "165,126,306,200"     # bottom row 325: the base's edge is not in it


def test_deformed_first_frames_without_the_base_edge_are_refused(footage, tmp_path, capsys):
    video = footage["late"]                                                  # starts deformed
    rc, out = track(footage, tmp_path, "--roi", ABOVE_BASE, source=video)
    err = capsys.readouterr().err
    assert rc == 1 and not out.exists()
    assert "first 15 frames disagree" in err or "do not show a flat membrane" in err
    for option in ("--baseline-px", "--plane-baseline-mm", "--clamp-offset-mm"):
        assert option in err
    # given the baseline, the same footage is tracked
    rc, out = track(footage, tmp_path, "--roi", ABOVE_BASE, "--baseline-px",
                    f"{AXIS_X},{BASE_TOP}", source=video)
    assert rc == 0
    table = tr.read_track(out)
    h = footage["h"][60:120]
    ok = table["quality"].to_numpy() == "ok"
    assert ok.all() and np.abs(table["h_mm"].to_numpy() - h).max() <= 0.1


def test_empty_first_frames_without_the_base_edge_are_refused(footage, tmp_path, capsys):
    rc, out = track(footage, tmp_path, "--roi", ABOVE_BASE, "--colour", "orange")
    err = capsys.readouterr().err
    assert rc == 1 and not out.exists()
    assert "baseline not measured" in err and "show no usable membrane" in err


def test_arguments_are_checked_against_the_footage_first(footage, tmp_path, capsys):
    def error(*args, camera=None):
        out = tmp_path / "x.csv"
        argv = ["track", str(footage["video"]), "--camera", str(camera or footage["camera"]),
                "--out", str(out), "--no-progress", *args]
        assert cli.main(argv) == 1
        assert not out.exists()
        return capsys.readouterr().err

    assert "--roi 600,400,100,100 does not fit in the 640x480 frames" in error(
        "--roi", "600,400,100,100")
    assert "--led-roi 630,10,20,20 does not fit" in error("--roi", ROI, "--led-roi", "630,10,20,20")
    assert "--colour 'orange-ish'" in error("--roi", ROI, "--colour", "orange-ish")
    assert "S range '300-255' outside 0-255" in error("--roi", ROI, "--colour", "5-25,300-255,80-255")
    big = cal.save_camera(tmp_path / "hd.json", cal.Intrinsics(width=1280, height=720),
                          plane=cal.load_camera(footage["camera"]).plane)
    assert "--camera: the camera file is for 1280x720 frames, the source's are 640x480" in error(
        "--roi", ROI, camera=big)
    assert "--baseline-px 'x,3': expected X,Y" in error("--roi", ROI, "--baseline-px", "x,3")
