"""Segmentation of any look: colour names and HSV ranges (checked, naming --colour), a learned
score that is linear in the pixels (so the sub-pixel edge stays exact under blur), any hue,
difference from a reference frame over clutter, and the calibrated plane's baseline."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from softact import cli
from softact.vision import render
from softact.vision import segment as sg
from softact.vision import track as tr


def test_colour_names_and_ranges():
    assert sg.parse_colour("Orange").hsv == sg.COLOUR_NAMES["orange"][1]
    assert sg.parse_colour("white").method == "brightness"
    spec = sg.parse_colour("170-10,80-255,50-255")             # red, wrapping through 0
    img = np.uint8([[[30, 30, 220], [200, 40, 40], [128, 128, 128]]])   # red, blue, grey (BGR)
    assert spec.mask(img).ravel().tolist() == [255, 0, 0]
    assert sg.parse_colour("0-179,0-40,200-255").method == "brightness"   # low saturation: white
    for bad, why in (("orangey", "expected a name"), ("5-25,100-255", "expected a name"),
                     ("5-25,100-300,0-255", "S range '100-300' outside 0-255"),
                     ("5-200,100-255,0-255", "H range '5-200' outside 0-179"),
                     ("5-25,200-100,0-255", "S range '200-100' is empty"),
                     ("a-b,0-1,0-1", "H range 'a-b' is not LO-HI")):
        with pytest.raises(ValueError, match=f"--colour {bad!r}.*{why}"):
            sg.parse_colour(bad)


def test_learned_score_is_linear_in_the_pixels():
    """A blend of membrane and background scores the same blend of their scores: what makes the
    area-of-step edge exact under blur."""
    scene, cam = render.look("orange on dark", membrane_shading=0.0, noise_sigma=0.0), render.CameraModel()
    roi = render.membrane_roi(scene, cam)
    crop = roi.crop(render.render_frame(12.0, False, scene, cam, None))
    seg = sg.learn([crop])
    assert seg.method == "colour" and seg.contrast == pytest.approx(120.0, abs=1.0)
    bg, mem = crop[10, 10].astype(float), crop[200, crop.shape[1] // 2].astype(float)

    def score_of(a):
        mix = crop.copy()
        mix[10, 10] = np.round(a * mem + (1 - a) * bg).astype(np.uint8)
        return float(seg.score(mix)[10, 10])

    s0, s1 = score_of(0.0), score_of(1.0)
    assert s0 == pytest.approx(64, abs=3) and s1 - s0 > 100 and s1 < 255     # no clipping
    for a in (0.25, 0.5, 0.75):
        assert score_of(a) == pytest.approx(s0 + a * (s1 - s0), abs=1.5)


def test_background_surface_is_the_lighting_under_a_membrane():
    """Uneven lighting (a quadratic per channel) behind a membrane that covers 30 % of the
    region: the surface is the lighting, the residual the membrane alone."""
    h, w = 240, 320
    yy, xx = np.mgrid[0:h, 0:w] / np.array([h - 1, w - 1])[:, None, None]
    light = np.stack([80 + 20 * xx + 15 * yy - 12 * xx * yy,     # 20-30 grey levels across
                      95 - 10 * xx + 25 * yy * yy,
                      110 + 18 * xx * xx - 15 * yy], axis=-1)
    membrane = (yy - 0.75) ** 2 + ((xx - 0.5) / 1.6) ** 2 < 0.06
    region = light + np.where(membrane[..., None], [80.0, -50.0, 60.0], 0.0)
    region += np.random.default_rng(3).normal(0, 1.0, region.shape)
    region = np.clip(np.round(region), 0, 255).astype(np.uint8)
    assert 0.25 < membrane.mean() < 0.45
    surface, residual, sigma = sg.background_surface(region)
    assert sigma < 2.0
    np.testing.assert_allclose(surface, light, atol=0.6)
    assert np.abs(residual[~membrane]).max() < 6.0
    np.testing.assert_allclose(np.median(residual[membrane], axis=0), [80, -50, 60], atol=1.0)


def test_a_hint_learns_a_membrane_too_faint_for_the_quick_look():
    """A white membrane 9 grey levels above its backdrop: below what the automatic quick look
    takes for a membrane (12 levels), but its pixels are in --colour white's ranges and the
    backdrop's are not, so the hint learns it."""
    h, w = 200, 260
    yy, xx = np.mgrid[0:h, 0:w]
    membrane = (yy - 200) ** 2 + (xx - 130) ** 2 < 60 ** 2
    img = np.where(membrane[..., None], 150.0, 141.0)
    img = np.clip(np.round(img + np.random.default_rng(1).normal(0, 0.5, (h, w, 3))), 0, 255)
    img = img.astype(np.uint8)
    assert sg.learn([img]) is None
    seg = sg.learn([img], hint=sg.parse_colour("white"))
    assert seg is not None and seg.method == "brightness"
    assert "(150, 150, 150) against background (141, 141, 141)" in seg.source


@pytest.mark.parametrize("hue", [0, 30, 60, 90, 120, 150])
def test_any_hue_is_learned_and_tracked(hue):
    bgr = cv2.cvtColor(np.uint8([[[hue, 200, 210]]]), cv2.COLOR_HSV2BGR)[0, 0].astype(float)
    scene = render.Scene(membrane_bgr=tuple(bgr), background_bgr=(175.0, 175.0, 175.0))
    cam = render.CameraModel()
    rng = np.random.default_rng(hue)
    hs = np.concatenate([np.zeros(15), [0.7, 4.0, 9.0, 15.0, 21.0]])
    frames = [tr.Frame(i, i / 30, render.render_frame(h, False, scene, cam, rng), "")
              for i, h in enumerate(hs)]
    res = tr.track_frames(frames, tr.TrackConfig(render.membrane_roi(scene, cam), cam.intrinsics,
                                                 cam.plane_scale()))
    assert res.setup.segmentation.method == "colour"
    np.testing.assert_allclose(res.table["h_mm"], hs, atol=0.05)


def test_difference_from_a_reference_frame_over_clutter():
    """A background full of coloured blobs (static): ``--reference`` makes auto pick the
    difference, which sees only what changed."""
    scene, cam = render.look("black on light"), render.CameraModel()
    rng = np.random.default_rng(3)
    clutter = np.zeros((cam.height, cam.width, 3), np.float32)
    for _ in range(60):
        c = (int(rng.integers(0, cam.width)), int(rng.integers(0, 300)))
        cv2.circle(clutter, c, int(rng.integers(4, 14)), rng.uniform(-60, 40, 3).tolist(), -1)
    clutter = cv2.GaussianBlur(clutter, (0, 0), 1.5)

    def frame(h):
        img = render.render_frame(h, False, scene, cam, rng).astype(np.float32)
        return np.clip(img + clutter, 0, 255).astype(np.uint8)

    reference = np.median([frame(0.0) for _ in range(5)], axis=0).astype(np.uint8)
    hs = np.array([0.5, 3.0, 8.0, 14.0, 20.0])
    frames = [tr.Frame(i, i / 30, frame(h), "") for i, h in enumerate(hs)]
    cfg = tr.TrackConfig(render.membrane_roi(scene, cam), cam.intrinsics, cam.plane_scale(),
                         reference=reference, baseline_frames=1,
                         baseline=_truth_baseline(scene, cam))
    res = tr.track_frames(frames, cfg)
    assert res.setup.segmentation.method == "difference"
    assert res.setup.segmentation.source == "auto: difference from --reference"
    err = np.abs(res.table["h_mm"].to_numpy() - hs)
    assert np.median(err) <= 0.03 and err.max() <= 0.1


def _truth_baseline(scene, cam):
    from softact.vision.apex import Baseline

    x, y = render.apex_px(0.0, scene, cam)
    return Baseline(float(x), float(y), float(round(y)), 0, 0.0, "given")


def test_calibrated_plane_baseline_is_projected(tmp_path, capsys):
    """``softact calibrate --plane-baseline-mm`` stores where the undeformed apex lies on the
    board held in the membrane plane; ``softact track`` projects it (before any other source),
    even when the footage starts deformed."""
    scene, cam = render.Scene(membrane_offset_mm=0.0), render.CameraModel()
    rng = np.random.default_rng(21)
    files = []
    for i, pose in enumerate(render.checkerboard_views(cam.intrinsics, 6, rng)):
        files.append(str(tmp_path / f"board_{i}.png"))
        cv2.imwrite(files[-1], render.render_checkerboard(cam.intrinsics, pose, rng))
    cv2.imwrite(str(tmp_path / "plane.png"), render.render_plane_board(cam, rng))
    camera = tmp_path / "camera.json"
    # the board's centre is 10 mm above the apex: in board coordinates the apex is at (20, 22.5)
    assert cli.main(["calibrate", *files, "--square-mm", "5", "--out", str(camera),
                     "--plane-image", str(tmp_path / "plane.png"), "--plane-baseline-mm", "20,22.5",
                     "--no-progress"]) == 0
    assert "plane baseline [20.0, 22.5] mm" in capsys.readouterr().out
    folder = tmp_path / "frames"
    folder.mkdir()
    hs = np.linspace(5.0, 12.0, 20)
    for i, h in enumerate(hs):
        cv2.imwrite(str(folder / f"f_{i:03d}.png"), render.render_frame(h, False, scene, cam, rng))
    out = tmp_path / "p.csv"
    assert cli.main(["track", str(folder), "--camera", str(camera), "--roi",
                     str(render.membrane_roi(scene, cam)), "--out", str(out), "--no-progress"]) == 0
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["baseline"]["source"] == "plane" and meta["baseline"]["uncertainty_mm"] == 0.1
    truth = render.apex_px(0.0, scene, cam)
    assert abs(meta["baseline"]["y_px"] - truth[1]) < 0.3
    np.testing.assert_allclose(tr.read_track(out)["h_mm"], hs, atol=0.06)
    assert cli.main(["calibrate", *files, "--square-mm", "5", "--out", str(tmp_path / "x.json"),
                     "--plane-baseline-mm", "1,2", "--no-progress"]) == 1
    assert "--plane-baseline-mm needs --plane-image" in capsys.readouterr().err
