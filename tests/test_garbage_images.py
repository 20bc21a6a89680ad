"""Generated garbage through the image loaders: a frame folder tracked, checkerboards calibrated.

Valid rendered PNG/JPEG images are damaged (truncated, bit-flipped, spliced, replaced by random
bytes or by another format's bytes under the same name). Tracking must still give one row per
frame, each with a known quality and a finite height when the quality is ``ok``; calibration
must succeed or raise a SoftactError whose message names every image it could not use.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from softact.errors import SoftactError
from softact.vision import render
from softact.vision import track as tr
from softact.vision.apex import QUALITIES
from softact.vision.calibrate import calibrate_camera

SCENE, CAM = render.Scene(), render.CameraModel()
ROI, LED_ROI = render.membrane_roi(SCENE, CAM), render.led_roi(SCENE, CAM)


def _encode(image: np.ndarray, ext: str) -> bytes:
    ok, buf = cv2.imencode(ext, image)
    assert ok
    return buf.tobytes()


@pytest.fixture(scope="module")
def frames():
    rng = np.random.default_rng(50)
    images = [render.render_frame(h, False, SCENE, CAM, rng) for h in (0.0, 0.0, 5.0, 9.0)]
    return {ext: [_encode(im, ext) for im in images] for ext in (".png", ".jpg")}


@pytest.fixture(scope="module")
def boards():
    rng = np.random.default_rng(51)
    views = render.checkerboard_views(CAM.intrinsics, 4, rng)
    return [_encode(render.render_checkerboard(CAM.intrinsics, p, rng), ".png") for p in views]


@st.composite
def damaged_image(draw, valid: bytes, other: bytes) -> bytes:
    how = draw(st.sampled_from(["truncate", "flip", "splice", "random", "other", "empty"]))
    if how == "truncate":
        return valid[:draw(st.integers(0, len(valid) - 1))]
    if how == "flip":
        data = bytearray(valid)
        for _ in range(draw(st.integers(1, 8))):
            data[draw(st.integers(0, len(data) - 1))] ^= 1 << draw(st.integers(0, 7))
        return bytes(data)
    if how == "splice":
        i = draw(st.integers(0, len(valid)))
        return valid[:i] + draw(st.binary(min_size=1, max_size=64)) + valid[i:]
    if how == "random":
        return draw(st.binary(max_size=2000))
    return other if how == "other" else b""


@settings(max_examples=40)
@given(data=st.data())
def test_frame_folder_with_damaged_frames(tmp_path, frames, data):
    ext = data.draw(st.sampled_from([".png", ".jpg"]))
    valid = frames[ext]
    bad = data.draw(st.integers(0, len(valid) - 1))
    folder = tmp_path / "frames"
    folder.mkdir(exist_ok=True)
    for old in folder.iterdir():
        old.unlink()
    for i, raw in enumerate(valid):
        if i == bad:
            raw = data.draw(damaged_image(raw, frames[".jpg" if ext == ".png" else ".png"][i]))
        (folder / f"frame_{i:04d}{ext}").write_bytes(raw)
    config = tr.TrackConfig(ROI, CAM.intrinsics, CAM.plane_scale(), led_roi=LED_ROI,
                            baseline_frames=2)
    try:
        res = tr.track_frames(tr.FrameSource(folder, fps=30.0), config, out=tmp_path / "p.csv")
    except SoftactError as exc:
        assert str(exc).strip() and "\n" not in str(exc)
        return
    table = res.table
    assert len(table) == len(valid) and set(table["quality"]) <= set(QUALITIES) | {"no_baseline"}
    ok = table["quality"] == "ok"
    assert np.isfinite(table.loc[ok, "h_mm"]).all()
    assert tr.read_track(tmp_path / "p.csv")["frame"].tolist() == table["frame"].tolist()


@settings(max_examples=25)
@given(data=st.data())
def test_calibration_with_a_damaged_board(tmp_path, boards, data):
    bad = data.draw(st.integers(0, len(boards) - 1))
    files = []
    for i, raw in enumerate(boards):
        if i == bad:
            raw = data.draw(damaged_image(raw, boards[(i + 1) % len(boards)]))
        files.append(tmp_path / f"board_{i}.png")
        files[-1].write_bytes(raw)
    try:
        cal = calibrate_camera([str(f) for f in files], (9, 6), 5.0)
    except SoftactError as exc:
        text = str(exc)
        assert "\n" not in text and f"board_{bad}.png" in text and "np.float64" not in text
        return
    k = cal.intrinsics
    assert all(math.isfinite(v) and v > 0 for v in (k.fx, k.fy)) and math.isfinite(cal.rms_px)
    assert len(cal.per_image_rms_px) + len(cal.skipped) == len(boards)
