"""Clock sync between the rig and the camera from LED blinks (offset and drift).

The rig blinks its LED at the start and end of a run, seen by the firmware (edge events) and the
camera (frames). A blink's time is the middle of its on-period (unbiased by a detector equally
late to see both edges); :func:`fit_clock` fits a straight line through the matched blinks.

Examples
--------
>>> import numpy as np
>>> rig = np.array([1.0, 2.0, 3.0, 901.0, 902.0, 903.0])
>>> cam = 12.5 + (1 + 2e-4) * rig
>>> cm = fit_clock(rig, cam)
>>> round(cm.drift * 1e6, 3), bool(np.allclose(cm.to_rig(cam), rig))
(-199.96, True)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ClockMap", "fit_clock", "sampled_blink_times", "event_blink_times"]


@dataclass(frozen=True)
class ClockMap:
    """``t_rig = offset_s + (1 + drift) * t_cam`` with the residuals per blink (rig minus mapped
    camera time, s)."""

    offset_s: float
    drift: float
    residuals_s: np.ndarray

    @property
    def n(self) -> int:
        return int(self.residuals_s.size)

    @property
    def rms_s(self) -> float:
        return float(np.sqrt(np.mean(self.residuals_s**2))) if self.n else 0.0

    def to_rig(self, t_cam):
        return self.offset_s + (1.0 + self.drift) * np.asarray(t_cam, dtype=float)

    def to_cam(self, t_rig):
        return (np.asarray(t_rig, dtype=float) - self.offset_s) / (1.0 + self.drift)

    def as_dict(self) -> dict:
        return {"offset_s": self.offset_s, "drift": self.drift, "n_blinks": self.n,
                "residual_rms_s": self.rms_s,
                "residual_max_s": float(np.max(np.abs(self.residuals_s))) if self.n else 0.0}


def _as_times(t, name: str) -> np.ndarray:
    arr = np.asarray(t, dtype=float).reshape(-1)
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ValueError(f"{name}[{bad[0]}] is not a finite time: {arr[bad[0]]}")
    if np.any(np.diff(arr) <= 0):
        k = int(np.flatnonzero(np.diff(arr) <= 0)[0])
        raise ValueError(f"{name}: blink times must increase; {name}[{k + 1}] = {arr[k + 1]} "
                         f"follows {arr[k]}")
    return arr


def fit_clock(rig_blink_times_s, cam_blink_times_s, *, tolerance_s: float = 0.1) -> ClockMap:
    """Fit the camera-to-rig clock map through the same blinks, in order, on each clock.

    Raises ``ValueError`` for fewer than two blinks, different numbers of them (the message lists
    both interval patterns) or a residual above ``tolerance_s`` (the blinks do not pair up).
    """
    rig = _as_times(rig_blink_times_s, "rig_blink_times_s")
    cam = _as_times(cam_blink_times_s, "cam_blink_times_s")
    if rig.size != cam.size:
        raise ValueError(
            f"blink missing: the rig saw {rig.size} blinks and the camera {cam.size}; intervals "
            f"between blinks (s): rig {np.round(np.diff(rig), 3).tolist()}, camera "
            f"{np.round(np.diff(cam), 3).tolist()}")
    if rig.size < 2:
        raise ValueError(f"need at least two blinks in each stream to fit offset and drift, "
                         f"got {rig.size}")
    c0 = cam.mean()
    slope, intercept = np.polyfit(cam - c0, rig, 1)
    offset = float(intercept - slope * c0)
    drift = float(slope - 1.0)
    resid = rig - (offset + slope * cam)
    worst = int(np.argmax(np.abs(resid)))
    if abs(resid[worst]) > tolerance_s:
        raise ValueError(
            f"blinks do not line up: blink {worst} is {resid[worst]:+.3f} s off the clock fit "
            f"(tolerance {tolerance_s} s); a blink missing in one stream and an extra one in "
            f"the other? rig {np.round(rig, 3).tolist()}, camera {np.round(cam, 3).tolist()}")
    return ClockMap(offset, drift, resid)


def sampled_blink_times(t_s, led_on, *, min_on_s: float = 0.0) -> np.ndarray:
    """Blink times from a sampled LED signal at ascending times ``t_s``: the middle of each
    complete on-period, each edge midway between the samples around it. On-periods cut off by the
    record's ends, or shorter than ``min_on_s`` (detector glitches), are left out.

    Examples
    --------
    >>> t = np.arange(10) * 0.1
    >>> sampled_blink_times(t, [0, 0, 1, 1, 1, 0, 0, 1, 1, 0]).round(3).tolist()
    [0.3, 0.75]
    """
    t = np.asarray(t_s, dtype=float).reshape(-1)
    on = np.asarray(led_on).reshape(-1).astype(bool)
    if t.size != on.size:
        raise ValueError(f"t_s and led_on differ in length: {t.size} vs {on.size}")
    if t.size and np.any(np.diff(t) < 0):
        raise ValueError("t_s must ascend")
    d = np.diff(on.astype(np.int8))
    rises = np.flatnonzero(d == 1) + 1   # first index seen on
    falls = np.flatnonzero(d == -1) + 1  # first index seen off
    out = []
    for r in rises:
        after = falls[falls > r]
        if after.size == 0:
            continue
        f = after[0]
        t_on, t_off = 0.5 * (t[r - 1] + t[r]), 0.5 * (t[f - 1] + t[f])
        if t_off - t_on >= min_on_s:
            out.append(0.5 * (t_on + t_off))
    return np.asarray(out)


def event_blink_times(t_s, led) -> np.ndarray:
    """Blink times from the firmware's LED edge events (``$EV,t_ms,LED,0|1``); an on-edge without
    its off-edge (or the reverse: a lost line) is left out.

    Examples
    --------
    >>> event_blink_times([1.0, 1.5, 2.0, 3.0, 3.5], [1, 0, 1, 1, 0]).tolist()
    [1.25, 3.25]
    """
    t = np.asarray(t_s, dtype=float).reshape(-1)
    v = np.asarray(led).reshape(-1).astype(int)
    times = []
    for k in range(t.size - 1):
        if v[k] == 1 and v[k + 1] == 0:
            times.append(0.5 * (t[k] + t[k + 1]))
    return np.asarray(times)
