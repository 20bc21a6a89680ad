"""The baseline - the undeformed membrane's apex - measured, or refused with the option to give.

Heights are displacements of the apex above the undeformed membrane (seed 000, II-B).
:func:`choose_baseline` takes the first source that applies: ``given`` (``--baseline-px``),
``plane`` (the calibrated plane's baseline), ``clamp`` (the rigid body's top edge in the ROI,
:func:`find_clamp_edge`, plus ``--clamp-offset-mm``; without it, offset 0 unless the flat first
frames show the membrane clear of the edge) or ``frames`` (first frames that agree and are flat);
else :class:`BaselineError` says what each lacked and which option to give.

The clamp edge is the strongest vertical step of the mean colour in a strip at each end of the
ROI, refined sub-pixel by the area of the step; its contrast must be :data:`CLAMP_MIN_SNR` times
the strip's pixel noise, and both ends must agree in the membrane plane and hold still.

>>> import numpy as np
>>> from softact.vision import render
>>> scene, cam = render.Scene(membrane_offset_mm=0.0), render.CameraModel()
>>> roi = render.membrane_roi(scene, cam)
>>> rng = np.random.default_rng(0)
>>> crops = [roi.crop(render.render_frame(5.0, False, scene, cam, rng)) for _ in range(5)]
>>> edge = find_clamp_edge(crops, roi)
>>> base = clamp_baseline(edge, cam.intrinsics, cam.plane_scale(), 0.0)
>>> truth = render.apex_px(0.0, scene, cam)
>>> base.source, bool(abs(base.y_px - truth[1]) < 0.1)
('clamp', True)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from softact.errors import DataError
from softact.vision.apex import Apex, Baseline, Roi
from softact.vision.calibrate import Intrinsics, PlaneScale

__all__ = ["ClampEdge", "BaselineError", "find_clamp_edge", "clamp_baseline", "plane_baseline",
           "frames_baseline", "choose_baseline", "OPTIONS_HINT", "CLAMP_MIN_SNR", "NOISE_FLOOR"]

#: k: a clamp edge's contrast is at least k standard deviations of the pixel noise
CLAMP_MIN_SNR = 5.0
#: smallest pixel noise assumed (grey levels): the rounding of 8-bit values, 1 / sqrt(12)
NOISE_FLOOR = 1.0 / math.sqrt(12.0)

#: what to give when no baseline can be measured
OPTIONS_HINT = ("give --baseline-px X,Y; or calibrate the membrane plane with softact calibrate "
                "--plane-image IMAGE --plane-baseline-mm X,Y; or include the rigid cover/base edge "
                "in --roi (with --clamp-offset-mm if the undeformed membrane is not flush with "
                "it); or start the footage with the membrane undeformed")


class BaselineError(DataError):
    """No source gave a baseline; the message says why and which option to give."""


@dataclass(frozen=True)
class ClampEdge:
    """The rigid body's top edge in the ROI: its points in the left and right strips (centre
    column, median sub-pixel row; full-frame pixels), the step across it and one pixel's noise
    (grey levels along the step's colour), and either end's largest row spread over ``n`` frames."""

    left_px: tuple[float, float]
    right_px: tuple[float, float]
    contrast: float
    noise: float
    spread_px: float
    n: int

    def describe(self) -> dict:
        return {"left_px": list(self.left_px), "right_px": list(self.right_px),
                "contrast": self.contrast, "noise": self.noise, "spread_px": self.spread_px,
                "frames": self.n}


def _noise(strip: np.ndarray, colour: np.ndarray) -> float:
    """Pixel noise along a unit ``colour`` (grey levels), at least :data:`NOISE_FLOOR`: from the
    differences of neighbouring pixels along the rows, which a horizontal edge does not change."""
    values = strip.reshape(strip.shape[0], -1, 3).astype(np.float64) @ colour
    d = np.diff(values, axis=1)
    mad = float(np.median(np.abs(d - np.median(d))))
    return max(1.4826 * mad / math.sqrt(2.0), NOISE_FLOOR)


def _strip_edge(strip: np.ndarray) -> tuple[float, float, float] | None:
    """Sub-pixel row of the strongest vertical step in a strip, its contrast and the noise
    along its colour (:func:`_noise`); ``None`` for a strip under 24 rows."""
    prof = strip.reshape(strip.shape[0], -1, 3).mean(axis=1)            # (rows, 3)
    n = prof.shape[0]
    if n < 24:
        return None
    grad = np.abs(prof[2:] - prof[:-2]).sum(axis=1)                     # centred, rows 1..n-2
    grad = np.convolve(grad, np.ones(3) / 3.0, mode="same")
    lo, hi = 10, n - 7                                                  # candidate rows
    e = lo + int(np.argmax(grad[lo - 1:hi - 1]))
    above = prof[max(e - 10, 0):e - 4].mean(axis=0)
    below = prof[e + 5:min(e + 11, n)].mean(axis=0)
    d = below - above
    contrast = float(np.linalg.norm(d))
    if contrast == 0.0:
        return math.nan, 0.0, _noise(strip, np.ones(3) / math.sqrt(3.0))
    colour = d / contrast
    s = prof @ colour                                                   # along the step's colour
    a, b = float(s[max(e - 10, 0):e - 4].mean()), float(s[e + 5:min(e + 11, n)].mean())
    window = s[e - 4:e + 5]                                             # rows e-4 .. e+4
    covered = float(np.clip((window - a) / (b - a), 0.0, 1.0).sum())    # body below the edge
    return (e + 4 + 0.5) - covered, contrast, _noise(strip, colour)


def find_clamp_edge(crops: Sequence[np.ndarray], roi: Roi, max_spread_px: float = 0.5,
                    intrinsics: Intrinsics | None = None,
                    plane: PlaneScale | None = None) -> ClampEdge | str:
    """The rigid body's top edge in ROI crops of the first frames, or why not (a sentence).

    ``intrinsics`` and ``plane``, when given, check that the two ends agree in the membrane plane
    (otherwise in pixels). A pale cover 10 grey levels above a pale backdrop is an edge under
    noise of 2 levels, 4 levels is not (``tests/test_vision_clamp_edge.py``).
    """
    if not crops:
        return "no frames"
    h, w = crops[0].shape[:2]
    m = max(w // 8, 6)
    ends = []
    for k, crop in enumerate(crops):
        found = []
        for side, strip in (("left", crop[:, :m]), ("right", crop[:, w - m:])):
            edge = _strip_edge(strip)
            if edge is None or not edge[1] >= CLAMP_MIN_SNR * edge[2]:
                seen = ("the ROI is under 24 rows high" if edge is None else
                        f"the strongest is {edge[1]:.1f} grey levels, the noise sigma "
                        f"{edge[2]:.2f}")
                return (f"no step of at least {CLAMP_MIN_SNR:g} sigma of the pixel noise across "
                        f"the ROI's {side} end in frame {k}: {seen}")
            found.append(edge)
        (yl, cl, nl), (yr, cr, nr) = found
        ends.append((yl, yr, min(cl, cr), max(nl, nr)))
    arr = np.asarray(ends)
    spread = float(np.ptp(arr[:, :2], axis=0).max())
    if spread > max_spread_px:
        return f"the edge moves between frames (spread {spread:.2f} px > {max_spread_px:g} px)"
    yl, yr = float(np.median(arr[:, 0])), float(np.median(arr[:, 1]))
    left_px = (roi.x + 0.5 * (m - 1), roi.y + yl)
    right_px = (roi.x + w - m + 0.5 * (m - 1), roi.y + yr)
    if intrinsics is not None and plane is not None:
        xy = plane.to_plane_mm(intrinsics, [left_px, right_px])
        _, up = plane.up_at(intrinsics, np.mean([left_px, right_px], axis=0))
        gap = abs(float((xy[1] - xy[0]) @ up))
        tol = max(0.25, 2.0 / plane.px_per_mm(intrinsics))
        if gap > tol:
            return (f"the left and right ends are {gap:.2f} mm apart in height (> {tol:.2f} mm): "
                    f"not one straight edge")
    elif abs(yl - yr) > 2.0:
        return f"the left and right ends differ by {abs(yl - yr):.1f} px"
    return ClampEdge(left_px, right_px, float(np.median(arr[:, 2])), float(np.median(arr[:, 3])),
                     spread, len(crops))


def _at(px: np.ndarray, n: int, spread_px: float, source: str, uncertainty_px: float,
        detail: str) -> Baseline:
    return Baseline(x_px=float(px[0]), y_px=float(px[1]), y_whole_px=float(round(px[1])), n=n,
                    spread_px=spread_px, source=source, uncertainty_px=uncertainty_px, detail=detail)


def clamp_baseline(edge: ClampEdge, intrinsics: Intrinsics, plane: PlaneScale,
                   offset_mm: float, detail: str = "") -> Baseline:
    """Baseline ``offset_mm`` above the clamp edge's middle (in the membrane plane)."""
    mid_px = 0.5 * (np.asarray(edge.left_px) + np.asarray(edge.right_px))
    xy = plane.to_plane_mm(intrinsics, [edge.left_px, edge.right_px]).mean(axis=0)
    _, up = plane.up_at(intrinsics, mid_px)
    px = plane.to_px(intrinsics, [xy + offset_mm * up])[0]
    text = (f"clamp edge at rows {edge.left_px[1]:.2f} / {edge.right_px[1]:.2f} px (left / right, "
            f"contrast {edge.contrast:.0f}, {edge.contrast / edge.noise:.0f} sigma of the noise) + "
            f"{offset_mm:g} mm")
    return _at(px, edge.n, edge.spread_px, "clamp", math.hypot(edge.spread_px / 2.0, 0.05),
               text + (f"; {detail}" if detail else ""))


def plane_baseline(intrinsics: Intrinsics, plane: PlaneScale) -> Baseline | None:
    """The plane's :attr:`~softact.vision.calibrate.PlaneScale.baseline_mm` in the image."""
    px = plane.baseline_px(intrinsics)
    if px is None:
        return None
    return _at(px, 0, 0.0, "plane", plane.baseline_tol_mm * plane.px_per_mm(intrinsics),
               f"plane baseline {list(plane.baseline_mm)} mm ({plane.source or plane.method}) "
               f"+- {plane.baseline_tol_mm:g} mm")


def frames_baseline(apices: Sequence[Apex], sagittas: Sequence[float], max_spread_px: float = 0.5,
                    flat_tol_px: float = 0.3) -> Baseline | str:
    """Baseline from the first frames' apices if they agree and are flat, else the reason."""
    n = len(apices)
    if n == 0:
        return "no frames"
    bad = [q for q in (a.quality for a in apices) if q != "ok"]
    if bad:
        flags = {q: bad.count(q) for q in sorted(set(bad))}
        return f"{len(bad)} of the first {n} frames show no usable membrane ({flags})"
    ys = np.array([a.y_px for a in apices])
    spread = float(np.ptp(ys))
    if spread > max_spread_px:
        return (f"the first {n} frames disagree (apex rows spread {spread:.2f} px > "
                f"{max_spread_px:g} px): the membrane moves or is deformed")
    sag = np.asarray(sagittas, dtype=float)
    med = float(np.median(sag)) if np.isfinite(sag).all() else float("nan")
    if not (abs(med) <= flat_tol_px and np.nanmax(np.abs(sag)) <= 4 * max(flat_tol_px, 0.25)):
        return (f"the first {n} frames do not show a flat membrane (top bulges {med:.2f} px over "
                f"its width, > {flat_tol_px:g} px)")
    base = Baseline.from_apices(apices)
    return replace(base, uncertainty_px=math.hypot(base.spread_px / math.sqrt(n), abs(med)),
                   detail=f"first {n} frames agree (spread {spread:.2f} px) and are flat "
                          f"(top bulge {med:.2f} px)")


def choose_baseline(*, intrinsics: Intrinsics, plane: PlaneScale, given: Baseline | None = None,
                    clamp: ClampEdge | str | None = None, clamp_offset_mm: float | None = None,
                    frames: Baseline | str | None = None) -> Baseline:
    """The baseline from the first source that applies (see the module notes).

    ``given`` is ``--baseline-px``, ``clamp`` and ``frames`` the results of
    :func:`find_clamp_edge` and :func:`frames_baseline` (a string: why there is none),
    ``clamp_offset_mm`` ``--clamp-offset-mm`` (``None``: 0, checked against the first frames).
    """
    if given is not None:
        return replace(given, n=0, spread_px=0.0, source="given", detail="--baseline-px")
    from_plane = plane_baseline(intrinsics, plane)
    if from_plane is not None:
        return from_plane
    fb = frames if isinstance(frames, Baseline) else None
    if clamp_offset_mm is not None and not isinstance(clamp, ClampEdge):
        raise BaselineError(f"--clamp-offset-mm given, but no clamp edge in --roi: "
                            f"{clamp or 'not looked for'}. To fix it, {OPTIONS_HINT}")
    if isinstance(clamp, ClampEdge):
        if clamp_offset_mm is not None:
            return clamp_baseline(clamp, intrinsics, plane, clamp_offset_mm, "--clamp-offset-mm")
        cb = clamp_baseline(clamp, intrinsics, plane, 0.0)
        if fb is None:
            why = frames if isinstance(frames, str) else "no frames"
            return clamp_baseline(clamp, intrinsics, plane, 0.0,
                                  f"offset 0 (membrane flush with the edge; --clamp-offset-mm "
                                  f"to change it); the first frames give none: {why}")
        gap = cb.y_px - fb.y_px
        if abs(gap) > max(1.0, 3.0 * math.hypot(cb.uncertainty_px, fb.uncertainty_px)):
            return replace(fb, detail=fb.detail + f"; the flat membrane stands {gap:.1f} px above "
                                                  f"the clamp edge, so the edge's default offset 0 "
                                                  f"does not hold (give --clamp-offset-mm to "
                                                  f"measure from the edge)")
        return clamp_baseline(clamp, intrinsics, plane, 0.0,
                              f"offset 0, confirmed by the flat first frames ({gap:+.2f} px)")
    if fb is not None:
        return fb
    raise BaselineError(f"baseline not measured: no --baseline-px, no plane baseline in the "
                        f"camera file, no clamp edge "
                        f"({clamp if isinstance(clamp, str) else 'not looked for'}); first frames: "
                        f"{frames if isinstance(frames, str) else 'none'}. To fix it, {OPTIONS_HINT}")
