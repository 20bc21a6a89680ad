"""LED state from a frame region and its switch times, for synchronising camera and rig clocks.

Seed 000 synchronises its logs with an LED blinking at the start and end of an experiment.
:func:`led_level` gives one brightness per frame, :func:`led_events` the switch times (where the
level crosses the threshold, interpolated between frames: a partly exposed frame places the edge
within ``0.09 dt``, an on/off series within ``dt / sqrt(12)``), :func:`led_blinks` the middle of
each on-period, for ``softact.rig.sync.fit_clock``.

>>> import numpy as np
>>> t = np.arange(8) / 30.0
>>> led_events(t, [0, 0, 1, 1, 0, 0, 1, 1]).round(4).tolist()
[0.05, 0.1833]
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from softact.vision.apex import Roi

__all__ = ["led_level", "led_threshold", "led_events", "led_blinks"]


def led_level(frame: np.ndarray, roi: Roi) -> float:
    """Brightness of the LED region: the largest of its per-channel means (0-255).

    >>> frame = np.zeros((10, 10, 3), np.uint8); frame[2:5, 2:5] = (10, 200, 90)
    >>> led_level(frame, Roi(2, 2, 3, 3))
    200.0
    """
    means = cv2.mean(roi.crop(frame))
    channels = frame.shape[2] if frame.ndim == 3 else 1
    return float(max(means[:channels]))


def led_threshold(levels: Any, min_separation: float = 20.0) -> float:
    """Threshold between the LED's off and on levels: the midpoint of Otsu's two classes' means.

    ValueError with fewer than two finite levels or classes closer than ``min_separation`` (the
    LED never switched).

    >>> round(led_threshold([80, 82, 79, 250, 251, 81]), 2)
    165.5
    """
    x = np.sort(np.asarray(levels, dtype=np.float64).ravel())
    x = x[np.isfinite(x)]
    if x.size < 2:
        raise ValueError(f"LED levels: need at least 2 finite values, got {x.size}")
    n = x.size
    csum = np.cumsum(x)
    k = np.arange(1, n)                          # split after k values
    m0 = csum[:-1] / k
    m1 = (csum[-1] - csum[:-1]) / (n - k)
    between = k * (n - k) * (m1 - m0) ** 2
    best = int(np.argmax(between))
    lo, hi = float(m0[best]), float(m1[best])
    if hi - lo < min_separation:
        raise ValueError(f"LED levels: no on/off switching found (levels {x[0]:.1f}..{x[-1]:.1f}, "
                         f"classes {lo:.1f} and {hi:.1f} closer than {min_separation})")
    return 0.5 * (lo + hi)


def led_events(t_s: Any, led_on_or_brightness: Any, threshold: float | None = None,
               edge: str = "rising") -> np.ndarray:
    """Times the LED switched on (``edge="rising"``) or off (``"falling"``), seconds.

    ``led_on_or_brightness``: booleans or levels at the increasing timestamps ``t_s``; NaN
    frames are skipped. ``threshold``: default 0.5 for booleans, :func:`led_threshold` for levels.
    """
    if edge not in ("rising", "falling"):
        raise ValueError(f"edge must be 'rising' or 'falling', got {edge!r}")
    t, lev, threshold = _series(t_s, led_on_or_brightness, threshold)
    on = lev >= threshold
    idx = np.flatnonzero(~on[:-1] & on[1:]) if edge == "rising" else np.flatnonzero(on[:-1] & ~on[1:])
    l0, l1 = lev[idx], lev[idx + 1]
    return t[idx] + (threshold - l0) / (l1 - l0) * (t[idx + 1] - t[idx])


def led_blinks(t_s: Any, led_on_or_brightness: Any, threshold: float | None = None) -> np.ndarray:
    """Blink times: the middle of each complete on-period, between its two interpolated edges
    (unbiased by a detector that sees both edges equally late).

    >>> t = np.arange(10) * 0.1
    >>> led_blinks(t, [0, 0, 1, 1, 1, 0, 0, 1, 1, 0]).round(3).tolist()
    [0.3, 0.75]
    """
    t, lev, threshold = _series(t_s, led_on_or_brightness, threshold)
    rises = led_events(t, lev, threshold, "rising")
    falls = led_events(t, lev, threshold, "falling")
    out = []
    for r in rises:
        after = falls[falls > r]
        if after.size:
            out.append(0.5 * (r + after[0]))
    return np.asarray(out)


def _series(t_s: Any, led: Any, threshold: float | None) -> tuple[np.ndarray, np.ndarray, float]:
    t = np.asarray(t_s, dtype=np.float64).ravel()
    raw = np.asarray(led)
    lev = raw.astype(np.float64).ravel()
    if t.shape != lev.shape:
        raise ValueError(f"led_events: {t.size} timestamps for {lev.size} LED values")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise ValueError(f"led_events: timestamp {int(bad[0])} is not finite")
    if t.size > 1 and np.any(np.diff(t) <= 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise ValueError(f"led_events: timestamps not increasing at index {i + 1} "
                         f"({t[i]} then {t[i + 1]})")
    good = np.isfinite(lev)
    t, lev = t[good], lev[good]
    if threshold is None:
        threshold = 0.5 if raw.dtype == bool or np.isin(lev, (0.0, 1.0)).all() else led_threshold(lev)
    return t, lev, float(threshold)
