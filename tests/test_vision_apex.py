"""Apex estimator: exact on hand-built sub-pixel edges, accurate against the renderer's ground
truth, better than the whole-pixel topmost point, and honest quality flags."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from softact.vision import apex as ap
from softact.vision import render
from softact.vision.calibrate import Intrinsics, plane_from_reference

BG = np.array([200.0, 200.0, 200.0])
RED = np.array([50.0, 55.0, 185.0])


def edge_image(y_edge: float, cols=(100, 140), bottom=200, blur=0.0, shape=(240, 260)) -> np.ndarray:
    """Background with a red block whose top edge lies at row coordinate ``y_edge`` (pixel
    centres at integers): rows below are covered, the row holding the edge partly."""
    rows = np.arange(shape[0], dtype=float)
    cover = np.clip(rows + 0.5 - y_edge, 0.0, 1.0) * (rows <= bottom)
    alpha = np.zeros(shape)
    alpha[:, cols[0]:cols[1] + 1] = cover[:, None]
    img = BG * (1 - alpha[..., None]) + RED * alpha[..., None]
    if blur:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    return np.clip(img + 0.5, 0, 255).astype(np.uint8)


ROI = ap.Roi(20, 20, 220, 200)


@pytest.mark.parametrize("y_edge", [60.0, 60.25, 60.5, 60.8, 61.37])
@pytest.mark.parametrize("blur, tol", [(0.0, 0.01), (1.2, 0.03)])
def test_flat_top_edge_is_found_to_hundredths_of_a_pixel(y_edge, blur, tol):
    """Exact up to uint8 rounding when sharp; the blur's tails reach the level rows at 1.2 px."""
    a = ap.find_apex(edge_image(y_edge, blur=blur), ROI)
    assert a.ok
    assert a.y_px == pytest.approx(y_edge, abs=tol)
    assert a.x_px == pytest.approx(120.0)          # median of the tied top points
    assert a.y_whole_px in (math.floor(y_edge), math.ceil(y_edge))


def test_accuracy_against_rendered_ground_truth_and_the_whole_pixel_baseline():
    scene, cam = render.Scene(), render.CameraModel()
    roi = render.membrane_roi(scene, cam)
    rng = np.random.default_rng(11)
    sub, whole = [], []
    for h in np.linspace(0.0, 22.0, 45):
        a = ap.find_apex(render.render_frame(h, False, scene, cam, rng), roi)
        assert a.ok, (h, a)
        v = render.apex_px(h, scene, cam)[1]
        sub.append(a.y_px - v)
        whole.append(a.y_whole_px - v)
    sub, whole = np.abs(sub), np.abs(whole)
    # pixels; at 8.2 px/mm, 0.15 px is 0.018 mm
    assert np.median(sub) < 0.05 and sub.max() < 0.15
    assert np.median(whole) > 3 * np.median(sub)


def test_baseline_is_the_median_of_undeformed_frames():
    scene, cam = render.Scene(), render.CameraModel()
    roi = render.membrane_roi(scene, cam)
    rng = np.random.default_rng(12)
    frames = [render.render_frame(0.0, False, scene, cam, rng) for _ in range(7)]
    base = ap.find_baseline(frames, roi)
    ys = [ap.find_apex(f, roi).y_px for f in frames]
    assert base.n == 7 and base.y_px == pytest.approx(np.median(ys))
    assert base.y_px == pytest.approx(render.apex_px(0.0, scene, cam)[1], abs=0.05)
    assert base.spread_px < 0.05
    blank = np.full((480, 640, 3), 200, np.uint8)
    with pytest.raises(ValueError, match="no usable apex in 2"):
        ap.find_baseline([blank, blank], roi)


def test_heights_from_pixels_through_the_camera_and_plane():
    cam = render.CameraModel()
    hs = np.array([0.0, 0.5, 7.25, 22.0])
    px = cam.project(np.column_stack([np.zeros_like(hs), hs]))
    got = ap.height_mm(px, px[0], cam.intrinsics, cam.plane_scale())
    np.testing.assert_allclose(got, hs, atol=1e-6)


def test_heights_assume_a_level_camera():
    """Heights are measured along the image's vertical: a camera rolled by 4 degrees reads h cos 4."""
    cam = render.CameraModel(roll_deg=4.0)
    px = cam.project([[0.0, 0.0], [0.0, 20.0]])
    got = ap.height_mm(px[1], px[0], cam.intrinsics, cam.plane_scale())[0]
    assert got == pytest.approx(20.0 * math.cos(math.radians(4.0)), rel=1e-6)


def test_reference_plane_gives_heights_from_a_known_length():
    intr = Intrinsics(dist=(0.0, 0.0, 0.0, 0.0, 0.0))
    plane = plane_from_reference(intr, (100.0, 400.0), (564.0, 400.0), length_mm=58.0)   # 8 px/mm
    got = ap.height_mm([[320.0, 330.0 - 80.0]], (320.0, 330.0), intr, plane)
    assert got[0] == pytest.approx(10.0)


def test_empty_roi_gives_no_contour():
    rng = np.random.default_rng(0)
    blank = np.clip(200 + 3 * rng.standard_normal((240, 260, 3)), 0, 255).astype(np.uint8)
    a = ap.find_apex(blank, ROI)
    assert a.quality == "no_contour" and math.isnan(a.y_px)


def test_membrane_leaving_the_roi_is_flagged_border():
    img = edge_image(60.0)
    assert ap.find_apex(img, ap.Roi(20, 55, 220, 150)).quality == "border"      # top too close
    assert ap.find_apex(img, ap.Roi(110, 20, 120, 200)).quality == "border"     # cut on the left
    assert ap.find_apex(img, ap.Roi(20, 20, 110, 200)).quality == "border"      # cut on the right


def test_smeared_top_is_flagged_low_contrast():
    """A membrane whose colour fades in over 100 rows has no edge to measure."""
    shape = (240, 260)
    rows = np.arange(shape[0], dtype=float)
    alpha = np.zeros(shape)
    alpha[:, 100:141] = np.clip((rows - 40) / 100.0, 0, 1)[:, None] * (rows < 225)[:, None]
    img = np.clip(BG * (1 - alpha[..., None]) + RED * alpha[..., None] + 0.5, 0, 255).astype(np.uint8)
    a = ap.find_apex(img, ROI)
    assert a.quality == "low_contrast" and a.contrast < 20 and math.isnan(a.y_px)


def test_bad_input_is_refused():
    img = edge_image(60.0)
    with pytest.raises(ValueError, match="does not fit"):
        ap.find_apex(img, ap.Roi(200, 20, 220, 200))
    with pytest.raises(ValueError, match="BGR uint8"):
        ap.find_apex(img.astype(np.float32), ROI)
    with pytest.raises(ValueError, match="colour"):
        ap.find_apex(img, ROI, colour="purple")
    with pytest.raises(ValueError, match="four integers"):
        ap.Roi.parse("1,2,3")
    with pytest.raises(ValueError, match="w, h >= 1"):
        ap.Roi(0, 0, 0, 5)
