"""A pale cover against a pale backdrop: the clamp edge is a step relative to the image's noise.

A black membrane on a pale cover, the cover's top edge 10 grey levels (per channel) above the
backdrop, sensor noise 2 levels, the membrane flat in the first frames (so invisible edge-on:
the clamp edge is the only baseline) and the dark base below the ROI. ``softact track`` with
default options finds the edge and tracks to the accuracy of the other looks (median <= 0.03
mm, max <= 0.1 mm); at 4 grey levels the edge is within the noise and the command still refuses,
naming ``--baseline-px``."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from softact import cli
from softact.vision import calibrate as cal
from softact.vision import render
from softact.vision import track as tr

BACKDROP = (198.0, 200.0, 196.0)
HEIGHTS = np.concatenate([np.zeros(15), [0.3, 1.3, 3.3, 6.3, 10.3, 15.3, 21.3, 0.0]])
CAMERA = render.CameraModel()


def pale_scene(step: float) -> render.Scene:
    return render.Scene(background_bgr=BACKDROP, cover_bgr=tuple(v + step for v in BACKDROP),
                        base_bgr=(70.0, 70.0, 72.0), membrane_bgr=(22.0, 22.0, 25.0),
                        membrane_shading=0.2, noise_sigma=2.0, membrane_offset_mm=0.0)


@pytest.fixture(scope="module")
def camera(tmp_path_factory):
    return cal.save_camera(tmp_path_factory.mktemp("camera") / "camera.json", CAMERA.intrinsics,
                           plane=CAMERA.plane_scale())


def track(step: float, camera, tmp_path, capsys) -> tuple[int, str, str]:
    """``softact track`` with default options on a folder of the scene's frames."""
    scene, rng = pale_scene(step), np.random.default_rng(12)
    frames = tmp_path / "frames"
    frames.mkdir()
    for i, h in enumerate(HEIGHTS):
        cv2.imwrite(str(frames / f"{i:03d}.png"), render.render_frame(h, False, scene, CAMERA, rng),
                    [cv2.IMWRITE_PNG_COMPRESSION, 1])
    roi = render.membrane_roi(scene, CAMERA)
    rc = cli.main(["track", str(frames), "--camera", str(camera), "--roi",
                   f"{roi.x},{roi.y},{roi.w},{roi.h}", "--out", str(tmp_path / "position.csv"),
                   "--no-progress"])
    out, err = capsys.readouterr()
    return rc, out, err


def test_pale_cover_edge_ten_levels_above_the_backdrop_is_found(camera, tmp_path, capsys):
    rc, out, err = track(10.0, camera, tmp_path, capsys)
    assert rc == 0, err
    assert "baseline (clamp)" in out and "sigma of the noise" in out
    table = tr.read_track(tmp_path / "position.csv")
    q, h = table["quality"].to_numpy(), table["h_mm"].to_numpy()
    assert np.all(q[HEIGHTS == 0] == "flat") and np.all(q[HEIGHTS > 0] == "ok")
    err_mm = np.abs(h - HEIGHTS)
    assert np.median(err_mm) <= 0.03 and err_mm.max() <= 0.1, (np.median(err_mm), err_mm.max())
    edge = json.loads((tmp_path / "position.json").read_text())["clamp_edge"]
    assert 1.5 < edge["noise"] < 2.5 and 5 < edge["contrast"] / edge["noise"] < 12


def test_four_levels_are_within_the_noise_and_refused(camera, tmp_path, capsys):
    rc, out, err = track(4.0, camera, tmp_path, capsys)
    assert rc == 1 and not (tmp_path / "position.csv").exists()
    assert "no clamp edge (no step of at least 5 sigma of the pixel noise across" in err
    assert "--baseline-px" in err


def test_a_frame_whose_clamp_edge_fades_is_not_taken_for_flat():
    """After the setup, a frame at h = 0 is ``flat`` only while the clamp edge keeps at least
    half its contrast: with the cover's edge faded to a third (a shadow over it), the region
    above it looks as before but the frame is not seen (``no_contour``)."""
    scene, rng = render.Scene(membrane_offset_mm=0.0), np.random.default_rng(3)
    shadowed = render.Scene(membrane_offset_mm=0.0, cover_bgr=tuple(
        b - (b - c) / 3 for b, c in zip(scene.background_bgr, scene.cover_bgr)))
    images = [render.render_frame(0.0, False, scene, CAMERA, rng) for _ in range(16)]
    images.append(render.render_frame(0.0, False, shadowed, CAMERA, rng))
    config = tr.TrackConfig(render.membrane_roi(scene, CAMERA), CAMERA.intrinsics,
                            CAMERA.plane_scale(), colour="red")
    res = tr.track_frames([tr.Frame(i, i / 30, im, "") for i, im in enumerate(images)], config)
    assert res.setup.baseline.source == "clamp"
    assert res.table["quality"].tolist() == ["flat"] * 16 + ["no_contour"]
