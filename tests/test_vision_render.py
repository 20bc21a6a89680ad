"""Renderer: projection against an independent pinhole + Brown-Conrady implementation, the
membrane's rendered area against the circular-segment formula, checkerboard corners against
their projections, and the frame contract the virtual rig relies on."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from softact.vision import apex as ap
from softact.vision import calibrate as cal
from softact.vision import render

NO_DIST = cal.Intrinsics(dist=(0.0, 0.0, 0.0, 0.0, 0.0))


def project_reference(K: np.ndarray, dist, R: np.ndarray, t: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Plain numpy pinhole projection with OpenCV's 5-coefficient distortion."""
    k1, k2, p1, p2, k3 = dist
    P = np.column_stack([xy, np.zeros(len(xy))]) @ R.T + t
    x, y = P[:, 0] / P[:, 2], P[:, 1] / P[:, 2]
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.column_stack([K[0, 0] * xd + K[0, 2], K[1, 1] * yd + K[1, 2]])


def segment_area(a: float, h: float) -> float:
    """Area of the circular segment of chord 2a and height h (any h > 0), by the formula."""
    R = (a * a + h * h) / (2 * h)
    return R * R * math.acos((R - h) / R) - (R - h) * math.sqrt(2 * R * h - h * h)


def test_default_camera_meets_the_rig_contract():
    cam, scene = render.CameraModel(), render.Scene()
    frame = render.render_frame(10.0, True, scene, cam, np.random.default_rng(0))
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    assert cam.px_per_mm >= 8.0
    # the scale really is >= 8 px/mm around the apex's travel, distortion included
    top, bottom = cam.project([[0.0, 22.0], [0.0, 0.0]])
    assert (bottom[1] - top[1]) / 22.0 >= 8.0


def test_projection_matches_analytic_pinhole_without_distortion():
    cam = render.CameraModel(intrinsics=NO_DIST)
    px = cam.project([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    np.testing.assert_allclose(px, [[320.0, 330.0], [402.0, 330.0], [320.0, 248.0]], atol=1e-9)


@pytest.mark.parametrize("pitch, roll", [(0.0, 0.0), (8.0, -3.0)])
def test_projection_matches_independent_reference(pitch, roll):
    cam = render.CameraModel(pitch_deg=pitch, roll_deg=roll)
    rng = np.random.default_rng(1)
    xy = np.column_stack([rng.uniform(-30, 30, 50), rng.uniform(-20, 25, 50)])
    R, t = cam.pose()
    assert np.allclose(R @ R.T, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
    ref = project_reference(cam.intrinsics.matrix(), cam.intrinsics.dist, R, t, xy)
    np.testing.assert_allclose(cam.project(xy), ref, atol=1e-6)
    # and back: pixels -> plane through the exact plane pose
    back = cam.plane_scale().to_plane_mm(cam.intrinsics, ref)
    np.testing.assert_allclose(back, xy, atol=1e-6)


@pytest.mark.parametrize("h", [0.7, 6.0, 10.0, 18.0, 25.0])
def test_rendered_membrane_area_matches_segment_formula(h):
    scene = render.Scene(membrane_offset_mm=0.0, noise_sigma=0.0, blur_sigma_px=0.0,
                         gradient=0.0, vignetting=0.0)
    cam = render.CameraModel(intrinsics=NO_DIST)
    empty = render.render_frame(0.0, False, scene, cam, None).astype(float)
    frame = render.render_frame(h, False, scene, cam, None).astype(float)
    contrast = scene.background_bgr[1] - scene.membrane_bgr[1]          # green channel
    # rows above the boundary v = 327.5 (Y = 2.5 px / 8.2 px/mm), clear of the cover's edge
    cut = 2.5 / cam.px_per_mm
    area_px = ((empty[:328, :, 1] - frame[:328, :, 1]) / contrast).sum()
    R = (100.0 + h * h) / (2 * h)
    expected = segment_area(math.sqrt(R * R - (cut - (h - R)) ** 2), h - cut) * cam.px_per_mm ** 2
    assert area_px == pytest.approx(expected, rel=2e-3)


def test_apex_edge_lies_at_the_true_apex_pixel():
    """Noise-free, unblurred: the membrane coverage in the apex column reaches 1/2 at apex_px."""
    scene = render.Scene(noise_sigma=0.0, blur_sigma_px=0.0)
    cam = render.CameraModel()
    for h in (3.0, 12.5, 21.0):
        frame = render.render_frame(h, False, scene, cam, None)
        u, v = render.apex_px(h, scene, cam)
        col = frame[:, int(round(u)), 1].astype(float)
        bg, fg = col[int(v) - 6], col[int(v) + 6]
        cover = np.clip((bg - col) / (bg - fg), 0, 1)
        rows = np.arange(int(v) - 6, int(v) + 7)
        edge = (rows[-1] + 0.5) - cover[rows].sum()
        assert edge == pytest.approx(v, abs=0.03)


def test_frames_are_reproducible_and_led_changes_only_its_region():
    scene, cam = render.Scene(), render.CameraModel()
    a = render.render_frame(8.0, False, scene, cam, np.random.default_rng(5))
    b = render.render_frame(8.0, False, scene, cam, np.random.default_rng(5))
    assert np.array_equal(a, b)
    quiet = render.Scene(noise_sigma=0.0)
    off = render.render_frame(8.0, False, quiet, cam, None).astype(int)
    on = render.render_frame(8.0, True, quiet, cam, None).astype(int)
    changed = np.argwhere(np.abs(on - off).max(axis=2) > 0)
    roi = render.led_roi(quiet, cam)
    centre = np.array([roi.y + roi.h / 2, roi.x + roi.w / 2])
    assert len(changed) > 0
    assert np.abs(changed - centre).max() < 0.5 * scene.led_diameter_mm * cam.px_per_mm + 6


def test_rois_hold_the_membrane_and_the_led():
    scene, cam = render.Scene(), render.CameraModel()
    roi = render.membrane_roi(scene, cam)
    for h in (0.0, scene.h_max_mm):
        u, v = render.apex_px(h, scene, cam)
        assert roi.x < u < roi.x + roi.w and roi.y + 7 < v < roi.y + roi.h
    frame = render.render_frame(5.0, True, scene, cam, np.random.default_rng(0))
    on = frame[render.led_roi(scene, cam).y, render.led_roi(scene, cam).x].max()
    assert on > 200


def test_recessed_membrane_is_hidden_by_the_cover():
    """Seed 000's rig: the membrane under a 2 mm cover shows only above 2 mm."""
    scene, cam = render.Scene(membrane_offset_mm=-2.0), render.CameraModel()
    roi = render.membrane_roi(scene, cam)
    rng = np.random.default_rng(2)
    assert ap.find_apex(render.render_frame(1.0, False, scene, cam, rng), roi).quality == "no_contour"
    seen = ap.find_apex(render.render_frame(6.0, False, scene, cam, rng), roi)
    assert seen.ok and seen.y_px == pytest.approx(render.apex_px(6.0, scene, cam)[1], abs=0.2)


def test_bad_arguments_are_refused():
    scene, cam = render.Scene(), render.CameraModel()
    with pytest.raises(ValueError, match="h_mm"):
        render.render_frame(-1.0, False, scene, cam, np.random.default_rng(0))
    with pytest.raises(ValueError, match="h_mm"):
        render.render_frame(float("nan"), False, scene, cam, np.random.default_rng(0))
    with pytest.raises(ValueError, match="rng"):
        render.render_frame(1.0, False, scene, cam, None)
    with pytest.raises(ValueError, match="led_on"):
        render.render_frame(1.0, 2.0, scene, cam, np.random.default_rng(0))
    with pytest.raises(ValueError, match="noise_sigma"):
        render.Scene(noise_sigma=-1.0)


def test_position_only_matches_rendered_led_levels():
    scene, cam = render.Scene(), render.CameraModel()
    rng = np.random.default_rng(3)
    h, led = render.position_only(np.full(4000, 7.0), np.tile([0.0, 1.0], 2000), scene, cam, rng,
                                  noise_mm=0.01)
    assert h.std() == pytest.approx(0.01, rel=0.05) and h.mean() == pytest.approx(7.0, abs=1e-3)
    roi = render.led_roi(scene, cam)
    for state, level in ((False, led[0]), (True, led[1])):
        frame = render.render_frame(7.0, state, scene, cam, rng)
        assert float(np.max(cv2.mean(roi.crop(frame))[:3])) == pytest.approx(level, abs=1.0)


def test_checkerboard_corners_are_where_the_camera_projects_them():
    intr = cal.Intrinsics()
    rng = np.random.default_rng(4)
    board = render.Board()
    obj = cal.board_points(board.pattern, board.square_mm)
    for rvec, tvec in render.checkerboard_views(intr, 3, rng, board):
        img = render.render_checkerboard(intr, (rvec, tvec), rng, board)
        corners = cal.find_corners(img, board.pattern)
        truth, _ = cv2.projectPoints(obj, rvec, tvec, intr.matrix(), intr.dist_array())
        err = corners - truth.reshape(-1, 2)
        assert np.sqrt((err ** 2).sum(axis=1).mean()) < 0.06
