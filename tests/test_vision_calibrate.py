"""Calibration on rendered checkerboards against the true camera, skipped images, the plane scale
(checkerboard and reference object) and the camera JSON file."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from softact.vision import apex as ap
from softact.vision import calibrate as cal
from softact.vision import render

TRUE = cal.Intrinsics()


def distort_reference(xy: np.ndarray, dist) -> np.ndarray:
    """Plain numpy Brown-Conrady distortion of normalised points."""
    k1, k2, p1, p2, k3 = dist
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3
    return np.column_stack([x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
                            y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y])


@pytest.fixture(scope="module")
def boards():
    rng = np.random.default_rng(20)
    views = render.checkerboard_views(TRUE, 12, rng)
    return [render.render_checkerboard(TRUE, pose, rng) for pose in views]


@pytest.fixture(scope="module")
def calibration(boards):
    return cal.calibrate_camera(boards, (9, 6), 5.0)


def test_calibration_recovers_the_true_camera(calibration):
    k = calibration.intrinsics
    for name in ("fx", "fy", "cx", "cy"):
        assert abs(getattr(k, name) / getattr(TRUE, name) - 1) < 0.005, name
    # stated tolerance for the distortion: its mapping within 0.25 px where the boards were
    # seen, within 0.1 px over the membrane's ROI (the image corners are extrapolated)
    assert cal.distortion_difference_px(TRUE, k, region=calibration.corner_box_px) < 0.25
    roi = render.membrane_roi(render.Scene(), render.CameraModel())
    assert cal.distortion_difference_px(TRUE, k, region=(roi.x, roi.y, roi.x + roi.w - 1,
                                                         roi.y + roi.h - 1)) < 0.1
    assert calibration.rms_px < 0.1
    assert len(calibration.per_image_rms_px) == 12 and not calibration.skipped
    assert (k.width, k.height) == (640, 480)


def test_unusable_images_are_listed_and_skipped(boards, tmp_path):
    bad = tmp_path / "broken.png"
    bad.write_bytes(b"not an image")
    blank = np.full((480, 640, 3), 128, np.uint8)
    small = cv2.resize(boards[0], (320, 240))
    res = cal.calibrate_camera([boards[0], bad, blank, small, boards[1], boards[2]], (9, 6), 5.0,
                               names=["b0", "broken", "blank", "small", "b1", "b2"])
    reasons = dict(res.skipped)
    assert reasons["broken"] == "unreadable"
    assert "not found" in reasons["blank"]
    assert "differs" in reasons["small"]
    assert [n for n, _ in res.per_image_rms_px] == ["b0", "b1", "b2"]


def test_wrong_pattern_or_too_few_images_is_a_clear_error(boards):
    with pytest.raises(ValueError, match=r"10x7 board .* found it in 0 of 3"):
        cal.calibrate_camera(boards[:3], (10, 7), 5.0)
    with pytest.raises(ValueError, match="at least 3"):
        cal.calibrate_camera(boards[:2], (9, 6), 5.0)
    with pytest.raises(ValueError, match="COLUMNSxROWS"):
        cal.parse_pattern("nine by six")


def test_undistortion_inverts_the_distortion_model():
    rng = np.random.default_rng(1)
    xy = np.column_stack([rng.uniform(-0.4, 0.4, 200), rng.uniform(-0.3, 0.3, 200)])
    d = distort_reference(xy, TRUE.dist)
    px = np.column_stack([TRUE.fx * d[:, 0] + TRUE.cx, TRUE.fy * d[:, 1] + TRUE.cy])
    np.testing.assert_allclose(TRUE.normalize(px), xy, atol=1e-9)
    img = render.render_checkerboard(TRUE, render.checkerboard_views(TRUE, 1, rng)[0], rng)
    assert TRUE.undistort_image(img).shape == img.shape


def test_distortion_difference_matches_the_reference_formula():
    other = cal.Intrinsics(dist=(-0.10, 0.06, 0.0005, -0.0003, 0.0))
    u, v = np.meshgrid(np.arange(0, 640, 4.0), np.arange(0, 480, 4.0))
    xy = TRUE.normalize(np.column_stack([u.ravel(), v.ravel()]))
    diff = (distort_reference(xy, TRUE.dist) - distort_reference(xy, other.dist)) * [TRUE.fx, TRUE.fy]
    assert cal.distortion_difference_px(TRUE, other) == pytest.approx(np.hypot(*diff.T).max())


def test_plane_from_a_board_in_the_membrane_plane_gives_true_heights(calibration):
    cam = render.CameraModel()
    rng = np.random.default_rng(21)
    img = render.render_plane_board(cam, rng)
    plane = cal.plane_from_checkerboard(img, calibration.intrinsics, (9, 6), 5.0, source="plane.png")
    assert plane.method == "checkerboard" and 0 < plane.rel_uncertainty < 1e-3
    hs = np.array([0.0, 5.0, 22.0])
    px = cam.project(np.column_stack([np.zeros(3), hs]))
    got = ap.height_mm(px, px[0], calibration.intrinsics, plane)
    np.testing.assert_allclose(got, hs, rtol=2e-3, atol=1e-9)
    assert plane.px_per_mm(calibration.intrinsics) == pytest.approx(cam.px_per_mm, rel=0.01)


def test_plane_from_the_cover_width_gives_true_heights():
    """Seed 002's way: a reference of known size (here the 58 mm cover) in the plane."""
    scene, cam = render.Scene(), render.CameraModel()
    frame = render.render_frame(0.0, False, scene, cam, np.random.default_rng(22))
    v = int(round(cam.project([[0.0, -scene.membrane_offset_mm - 8.0]])[0, 1]))
    left, right = cal.reference_edges(frame, (v - 4, v + 5), (40, 600))
    truth = cam.project([[-29.0, -scene.membrane_offset_mm - 8.0], [29.0, -scene.membrane_offset_mm - 8.0]])
    np.testing.assert_allclose([left[0], right[0]], truth[:, 0], atol=0.1)
    plane = cal.plane_from_reference(cam.intrinsics, left, right, 58.0, length_tol_mm=0.05)
    hs = np.array([0.0, 10.0, 22.0])
    px = cam.project(np.column_stack([np.zeros(3), hs]))
    got = ap.height_mm(px, px[0], cam.intrinsics, plane)
    # fronto-parallel view: the reference is exact up to its edge localisation
    np.testing.assert_allclose(got, hs, rtol=1e-3, atol=1e-9)
    assert plane.rel_uncertainty == pytest.approx(np.hypot(0.1 * 2 ** 0.5 / (right[0] - left[0]),
                                                           0.05 / 58.0), rel=0.05)
    with pytest.raises(ValueError, match="low contrast"):
        cal.reference_edges(np.full((100, 200, 3), 90, np.uint8), (10, 20), (0, 200))


def test_camera_file_round_trip_and_validation(calibration, tmp_path):
    plane = render.CameraModel().plane_scale()
    path = cal.save_camera(tmp_path / "camera.json", calibration.intrinsics, calibration, plane)
    back = cal.load_camera(path)
    assert back.intrinsics == calibration.intrinsics and back.plane == plane
    assert back.calibration["rms_px"] == pytest.approx(calibration.rms_px)
    doc = json.loads(path.read_text())

    def broken(change, match):
        bad = json.loads(json.dumps(doc))
        change(bad)
        p = tmp_path / "bad.json"
        p.write_text(json.dumps(bad))
        with pytest.raises(ValueError, match=match):
            cal.load_camera(p)

    broken(lambda d: d.update(schema_version=7), "schema_version")
    broken(lambda d: d["intrinsics"].pop("fx"), r"bad.json: intrinsics: missing key 'fx'")
    broken(lambda d: d["intrinsics"].update(fy="800"), r"intrinsics.fy: expected a finite number")
    broken(lambda d: d["intrinsics"].update(dist=[0.1, 0.2]), r"intrinsics.dist")
    broken(lambda d: d["plane"].update(method="guess"), r"plane.method")
    (tmp_path / "garbage.json").write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        cal.load_camera(tmp_path / "garbage.json")
    with pytest.raises(FileNotFoundError):
        cal.load_camera(tmp_path / "missing.json")
