"""Every membrane look the renderer offers - red, orange, white translucent and black membranes,
on light and dark backgrounds, with shading and other lighting - tracked with default options
(automatic segmentation and baseline) to the accuracy targets: median apex error <= 0.03 mm and
max <= 0.1 mm at 8-9 px/mm. Each look runs once with the undeformed membrane showing above the
cover (baseline from the flat first frames) and once flush with the cover's edge (nothing above
the base at h = 0: baseline from the clamp edge, h = 0 frames flat)."""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from softact.vision import render
from softact.vision import track as tr

HEIGHTS = np.concatenate([np.zeros(15), np.round(np.arange(0.0, 22.0 + 1e-9, 1.0) + 0.3, 2), [0.0]])
EXPECTED = {"red": "colour", "orange": "colour", "white": "brightness", "black": "brightness"}


@pytest.mark.parametrize("offset_mm, px_per_mm", [(1.0, 8.2), (0.0, 8.8)])
@pytest.mark.parametrize("name", list(render.LOOKS))
def test_look_tracked_to_the_targets_with_the_automatic_baseline(name, offset_mm, px_per_mm):
    scene = render.look(name, membrane_offset_mm=offset_mm)
    cam = render.CameraModel(px_per_mm=px_per_mm)
    # the same noise in every run: hash() of a str changes from one interpreter to the next
    rng = np.random.default_rng(zlib.crc32(f"{name} {offset_mm}".encode()))
    frames = [tr.Frame(i, i / 30, render.render_frame(h, False, scene, cam, rng), "")
              for i, h in enumerate(HEIGHTS)]
    config = tr.TrackConfig(render.membrane_roi(scene, cam), cam.intrinsics, cam.plane_scale(),
                            led_roi=render.led_roi(scene, cam))
    res = tr.track_frames(frames, config)
    setup = res.setup
    assert setup.segmentation.method == EXPECTED[name.split()[0]]
    assert setup.segmentation.source.startswith("auto: ")
    assert setup.baseline.source == ("frames" if offset_mm > 0 else "clamp")
    q = res.table["quality"].to_numpy()
    h = res.table["h_mm"].to_numpy()
    if offset_mm > 0:
        assert np.all(q == "ok")
    else:
        assert np.all(q[HEIGHTS == 0] == "flat") and np.all(q[HEIGHTS > 0] == "ok")
    err = np.abs(h - HEIGHTS)
    assert np.median(err) <= 0.03 and err.max() <= 0.1, (np.median(err), err.max())


def test_hidden_membrane_needs_the_clamp_offset(tmp_path):
    """Seed 000's membrane hides 2 mm under the cover's top edge: only the user knows that.
    With ``--clamp-offset-mm -2`` the heights are right; the frames below the cover read flat."""
    scene, cam = render.look("orange on light", membrane_offset_mm=-2.0), render.CameraModel()
    rng = np.random.default_rng(5)
    hs = np.concatenate([np.zeros(15), [1.0, 2.5, 4.0, 8.0, 15.0]])
    frames = [tr.Frame(i, i / 30, render.render_frame(h, False, scene, cam, rng), "")
              for i, h in enumerate(hs)]
    config = tr.TrackConfig(render.membrane_roi(scene, cam), cam.intrinsics, cam.plane_scale(),
                            colour="orange", clamp_offset_mm=-2.0)
    res = tr.track_frames(frames, config)
    assert res.setup.baseline.source == "clamp" and "--clamp-offset-mm" in res.setup.baseline.detail
    t = res.table
    assert list(t["quality"].iloc[14:17]) == ["flat", "flat", "ok"]
    np.testing.assert_allclose(t["h_mm"].to_numpy()[16:], hs[16:], atol=0.05)
