"""LED levels and rising edges, against a plain loop and against known switch instants."""

from __future__ import annotations

import numpy as np
import pytest

from softact.vision import led as ld
from softact.vision import render


def events_reference(t, level, threshold, rising=True):
    """Plain-python edges with linear interpolation, skipping NaN readings."""
    pts = [(ti, li) for ti, li in zip(t, level) if li == li]
    out = []
    for (t0, l0), (t1, l1) in zip(pts, pts[1:]):
        if (l0 < threshold <= l1) if rising else (l1 < threshold <= l0):
            out.append(t0 + (threshold - l0) / (l1 - l0) * (t1 - t0))
    return out


def blinks_reference(t, level, threshold):
    rises = events_reference(t, level, threshold, True)
    falls = events_reference(t, level, threshold, False)
    return [(r + min(f for f in falls if f > r)) / 2 for r in rises if any(f > r for f in falls)]


def test_events_match_the_plain_reference_on_random_levels():
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.02, 0.05, 500))
    level = np.where(rng.random(500) < 0.5, 80.0, 240.0) + rng.normal(0, 3, 500)
    level[rng.integers(0, 500, 20)] = np.nan
    thr = ld.led_threshold(level)
    assert thr == pytest.approx(160.0, abs=2.0)
    np.testing.assert_allclose(ld.led_events(t, level), events_reference(t, level, thr))
    np.testing.assert_allclose(ld.led_events(t, level, edge="falling"),
                               events_reference(t, level, thr, rising=False))
    np.testing.assert_allclose(ld.led_blinks(t, level), blinks_reference(t, level, thr))


def test_on_off_edges_fall_midway_between_frames():
    t = np.arange(10) / 30.0
    on = np.array([0, 0, 0, 1, 1, 0, 0, 1, 1, 1], dtype=bool)
    np.testing.assert_allclose(ld.led_events(t, on), [2.5 / 30, 6.5 / 30])


def test_partial_exposure_moves_the_edge_towards_the_true_instant():
    """Frames integrate the LED over 1/30 s ending at their timestamp, so the level reaches 50 %
    dt/2 after the switch. Interpolated levels find that instant within 0.09 dt (the sampled
    ramp is not linear between frames); on/off states only within dt/2."""
    dt = 1 / 30.0
    t = np.arange(40) * dt
    truth = np.array([0.2037, 0.6551, 1.0])
    frac = np.zeros_like(t)
    for ton in truth:
        frac = np.maximum(frac, np.clip((t - ton) / dt, 0, 1) * (t < ton + 0.2))
    level = 80 + 160 * frac
    from_levels = ld.led_events(t, level, threshold=160.0)
    from_states = ld.led_events(t, frac >= 0.5)
    err_levels = np.abs(from_levels - (truth + dt / 2))
    err_states = np.abs(from_states - (truth + dt / 2))
    assert err_levels.max() < 0.09 * dt
    assert err_states.max() <= dt / 2 + 1e-12 and err_states.max() > err_levels.max()
    np.testing.assert_allclose(ld.led_events(t, level), from_levels, atol=0.05 * dt)


def test_rendered_led_is_read_from_its_region():
    scene, cam = render.Scene(), render.CameraModel()
    roi = render.led_roi(scene, cam)
    rng = np.random.default_rng(1)
    off = ld.led_level(render.render_frame(3.0, False, scene, cam, rng), roi)
    half = ld.led_level(render.render_frame(3.0, 0.5, scene, cam, rng), roi)
    on = ld.led_level(render.render_frame(3.0, True, scene, cam, rng), roi)
    assert on - off > 100
    assert half == pytest.approx(0.5 * (on + off), abs=2.0)


def test_bad_series_are_refused():
    with pytest.raises(ValueError, match="not increasing at index 2"):
        ld.led_events([0.0, 0.1, 0.1], [0, 1, 0])
    with pytest.raises(ValueError, match="3 timestamps for 2"):
        ld.led_events([0.0, 0.1, 0.2], [0, 1])
    with pytest.raises(ValueError, match="no on/off switching"):
        ld.led_events(np.arange(5.0), [80.0, 81.0, 80.5, 79.0, 80.2])
    with pytest.raises(ValueError, match="timestamp 1 is not finite"):
        ld.led_events([0.0, np.nan], [0, 1])
    with pytest.raises(ValueError, match="edge must be"):
        ld.led_events([0.0, 1.0], [0, 1], edge="both")
