"""Apex of the membrane in a side-view frame: segmentation, sub-pixel topmost point, height in mm.

Seed 000 measures the actuator's position as the vertical displacement of the membrane apex
above the undeformed baseline, from RGB frames after segmenting the membrane. :func:`find_apex`
thresholds a score (:data:`COLOURS` or :mod:`softact.vision.segment`; Otsu's, or a learned
midpoint), takes the largest contour's topmost row, and places the edge sub-pixel by the area of
the step: with the background level ``b`` (rows 6-8 above the top) and the membrane level ``f``
(rows 3-5 below), ``sum((p - b) / (f - b))`` rows above the lower end of a 10-row window,
averaged over 5 columns; exact for any blur that conserves intensity within the window. Rows
below ``floor_px``, the rigid body's top edge, are left out.

Quality flags: ``ok``, ``no_contour`` (nothing stands out), ``border`` (too close to the ROI's
left, right or top edge), ``low_contrast`` (``f - b < min_contrast``); the tracker adds ``flat``
(nothing above the baseline, height 0) and ``unreadable``. Coordinates are NaN unless ``ok``.

>>> import numpy as np
>>> from softact.vision import render
>>> scene, cam = render.Scene(), render.CameraModel()
>>> frame = render.render_frame(10.0, False, scene, cam, np.random.default_rng(1))
>>> a = find_apex(frame, render.membrane_roi(scene, cam))
>>> a.quality, round(float(a.y_px - render.apex_px(10.0, scene, cam)[1]), 1)
('ok', 0.0)
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from softact.vision.calibrate import Intrinsics, PlaneScale

__all__ = ["Roi", "Apex", "Baseline", "find_apex", "find_baseline", "height_mm", "colour_score",
           "top_sagitta_px", "membrane_contour", "floor_rows", "COLOURS", "QUALITIES", "MEASURED"]

#: colour name -> (weights for B, G, R; offset) of the segmentation score
COLOURS: dict[str, tuple[float, float, float, float]] = {
    "red": (-0.5, -0.5, 1.0, 64.0),
    "green": (-0.5, 1.0, -0.5, 64.0),
    "blue": (1.0, -0.5, -0.5, 64.0),
    "dark": (-1.0 / 3, -1.0 / 3, -1.0 / 3, 255.0),
    "bright": (1.0 / 3, 1.0 / 3, 1.0 / 3, 0.0),
}

#: every quality flag the vision code writes (``track`` adds the frame-level ones)
QUALITIES = ("ok", "flat", "no_contour", "border", "low_contrast", "unreadable", "no_baseline")
#: flags whose rows carry a height (``flat``: 0 mm, nothing above the baseline)
MEASURED = ("ok", "flat")

_KERNEL = cv2.getStructuringElement(cv2.MORPH_RECT, (3, 3))
_BACKGROUND_SCORE = 64.0   # background level of a learned segmentation
_TOP_MARGIN = 8        # rows needed above the topmost row for the background level
_HALF_COLUMNS = 2      # columns either side of the apex column in the sub-pixel estimate


@dataclass(frozen=True)
class Roi:
    """Axis-aligned region of interest in pixels: columns ``x .. x+w-1``, rows ``y .. y+h-1``.

    >>> r = Roi.parse("10,20,100,50")
    >>> r, str(r)
    (Roi(x=10, y=20, w=100, h=50), '10,20,100,50')
    """

    x: int
    y: int
    w: int
    h: int

    def __post_init__(self) -> None:
        for name in ("x", "y", "w", "h"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool):
                raise ValueError(f"Roi.{name}: expected an integer, got {value!r}")
        if self.x < 0 or self.y < 0 or self.w < 1 or self.h < 1:
            raise ValueError(f"Roi: need x, y >= 0 and w, h >= 1, got {self}")

    @classmethod
    def parse(cls, text: str) -> Roi:
        """Parse ``"x,y,w,h"``."""
        try:
            x, y, w, h = (int(v) for v in text.split(","))
        except ValueError:
            raise ValueError(f"ROI {text!r}: expected four integers x,y,w,h") from None
        return cls(x, y, w, h)

    def __str__(self) -> str:
        return f"{self.x},{self.y},{self.w},{self.h}"

    def fits(self, width: int, height: int) -> bool:
        """Whether the ROI lies inside a ``width x height`` frame."""
        return self.x + self.w <= width and self.y + self.h <= height

    def crop(self, frame: np.ndarray) -> np.ndarray:
        """The ROI's view of ``frame``; ValueError if it does not fit inside."""
        if not self.fits(frame.shape[1], frame.shape[0]):
            raise ValueError(f"ROI {self} does not fit in a {frame.shape[1]}x{frame.shape[0]} frame")
        return frame[self.y:self.y + self.h, self.x:self.x + self.w]


@dataclass(frozen=True)
class Apex:
    """Membrane apex found in one frame (full-frame pixels, NaN unless ``ok``): sub-pixel
    ``x_px, y_px``, the quality flag, the membrane-minus-background ``contrast``, the contour's
    whole-pixel topmost row ``y_whole_px`` and its area."""

    x_px: float
    y_px: float
    quality: str
    contrast: float = float("nan")
    y_whole_px: float = float("nan")
    area_px: float = 0.0

    @property
    def ok(self) -> bool:
        """True when the quality is ``"ok"``."""
        return self.quality == "ok"


@dataclass(frozen=True)
class Baseline:
    """Apex of the undeformed membrane in the image.

    ``n`` frames measured it (0: not measured on frames), ``spread_px`` is the standard deviation
    of their ``y_px``; ``source`` is ``frames``, ``given`` (``--baseline-px``), ``plane`` (the
    calibrated plane's) or ``clamp`` (the rigid body's edge); ``uncertainty_px`` the 1-sigma
    uncertainty of ``y_px`` (NaN: not known); ``detail`` how it was measured, or why this source.
    """

    x_px: float
    y_px: float
    y_whole_px: float
    n: int
    spread_px: float
    source: str = "frames"
    uncertainty_px: float = float("nan")
    detail: str = ""

    @classmethod
    def from_apices(cls, apices: Sequence[Apex]) -> Baseline:
        """The median of ``ok`` apices (``spread_px``: the standard deviation of their rows)."""
        ys = np.array([a.y_px for a in apices])
        return cls(x_px=float(np.median([a.x_px for a in apices])), y_px=float(np.median(ys)),
                   y_whole_px=float(np.median([a.y_whole_px for a in apices])), n=len(apices),
                   spread_px=float(ys.std()))


def colour_score(frame_roi: np.ndarray, colour: str = "red") -> np.ndarray:
    """``uint8`` score of a BGR image for one of :data:`COLOURS`.

    >>> px = np.array([[[40, 50, 190], [200, 200, 200]]], dtype=np.uint8)   # red, grey (BGR)
    >>> colour_score(px, "red").tolist()
    [[209, 64]]
    """
    if colour not in COLOURS:
        raise ValueError(f"colour {colour!r}: expected one of {', '.join(COLOURS)}")
    if frame_roi.ndim != 3 or frame_roi.shape[2] != 3 or frame_roi.dtype != np.uint8:
        raise ValueError(f"expected a BGR uint8 image, got shape {frame_roi.shape} {frame_roi.dtype}")
    m = np.array([COLOURS[colour]], dtype=np.float32)
    return cv2.transform(frame_roi, m)


def _nan_apex(quality: str, contrast: float = float("nan"), area: float = 0.0) -> Apex:
    return Apex(float("nan"), float("nan"), quality, contrast, float("nan"), area)


def floor_rows(roi: Roi, floor_px: float | None) -> int:
    """Rows of the ROI whose centre lies at least half a pixel above ``floor_px`` (all without).

    >>> floor_rows(Roi(0, 100, 50, 80), 150.2), floor_rows(Roi(0, 100, 50, 80), None)
    (50, 80)
    """
    if floor_px is None:
        return roi.h
    return int(min(max(math.ceil(floor_px - roi.y - 0.5), 1), roi.h))


def _segmented(frame: np.ndarray, roi: Roi, colour: str, min_contrast: float, min_area: float,
               segmentation: Any, floor_px: float | None
               ) -> tuple[np.ndarray, np.ndarray | None, float]:
    """The score above the floor, its largest contour's points (None: nothing stands out), area.

    The threshold is Otsu's or a learned segmentation's midpoint (which also finds a small
    membrane in a large ROI). With a floor the mask continues below the last row for the
    opening, so that a dome a row or two high is not opened away.
    """
    crop = roi.crop(frame)
    score = colour_score(crop, colour) if segmentation is None else segmentation.score(crop)
    score = score[:floor_rows(roi, floor_px)]
    sep = min_contrast if segmentation is None else segmentation.min_separation(min_contrast)
    if segmentation is None or not math.isfinite(segmentation.contrast):
        _, raw = cv2.threshold(score, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    else:
        level = _BACKGROUND_SCORE + 0.5 * float(segmentation.contrast)
        _, raw = cv2.threshold(score, level, 255, cv2.THRESH_BINARY)
    n_fg = cv2.countNonZero(raw)
    if n_fg == 0 or n_fg == raw.size:
        return score, None, 0.0
    separation = cv2.mean(score, raw)[0] - cv2.mean(score, cv2.bitwise_not(raw))[0]
    if not separation >= sep:
        return score, None, 0.0
    if floor_px is not None:
        raw = np.vstack([raw, np.repeat(raw[-1:], 3, axis=0)])
    mask = cv2.morphologyEx(raw, cv2.MORPH_OPEN, _KERNEL)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return score, None, 0.0
    contour = max(contours, key=cv2.contourArea)
    area = float(cv2.contourArea(contour))
    pts = contour.reshape(-1, 2)
    pts = pts[pts[:, 1] < score.shape[0]]                # not the rows added below the floor
    if area < min_area or pts.size == 0:
        return score, None, area
    return score, pts, area


def _static_floor(segmentation: Any, floor_cols: np.ndarray | None) -> bool:
    return (floor_cols is not None and segmentation is not None and segmentation.static
            and math.isfinite(segmentation.contrast))


def _tiny_dome(score: np.ndarray, floor_cols: np.ndarray, contrast: float,
               min_px: float = 0.5) -> tuple[float, float] | None:
    """A dome too small to segment, just above the floor: ``(x, y)`` in ROI pixels, or None.

    Over a static background the score summed down each column across the floor, over the
    membrane's contrast, is the height the membrane shows there (a blur conserves it); the
    5-column band showing most in the middle third is the apex, if it shows ``min_px``.
    """
    h, w = score.shape
    rows = np.clip(np.round(floor_cols).astype(int)[None, :] + np.arange(-10, 4)[:, None], 0, h - 1)
    shown = ((score[rows, np.arange(w)[None, :]].astype(np.float32) - _BACKGROUND_SCORE)
             / contrast).sum(axis=0)
    band = np.convolve(shown, np.ones(5) / 5.0, mode="same")
    lo, hi = w // 3, max(w - w // 3, w // 3 + 1)
    best = lo + int(np.argmax(band[lo:hi]))
    if not band[best] >= min_px:
        return None
    c0, c1 = max(best - _HALF_COLUMNS, 0), min(best + _HALF_COLUMNS + 1, w)
    return float(best), float(np.mean(floor_cols[c0:c1] - shown[c0:c1]))


def find_apex(frame: np.ndarray, roi: Roi, colour: str = "red", min_contrast: float = 20.0,
              min_area: float = 30.0, *, segmentation: Any = None,
              floor_px: float | None = None, floor_cols: np.ndarray | None = None) -> Apex:
    """Apex of the membrane in ``frame`` (BGR ``uint8``) inside ``roi``.

    ``roi`` holds the membrane with background above and beside it; ``colour`` is a key of
    :data:`COLOURS` (unless a ``segmentation`` is given); ``min_contrast`` and ``min_area`` the
    smallest accepted membrane-minus-background score and contour area; ``floor_px`` the
    full-frame row of the rigid body's top edge, ``floor_cols`` its row in every ROI column. With
    those and a static segmentation nothing is cut: a dome near the floor is the floor minus the
    membrane shown above it, one too small to segment the score summed across the floor.
    """
    static = _static_floor(segmentation, floor_cols)
    score, pts, area = _segmented(frame, roi, colour, min_contrast, min_area, segmentation,
                                  None if static else floor_px)
    if pts is None:
        tiny = _tiny_dome(score, floor_cols, segmentation.contrast) if static else None
        if tiny is None:
            return _nan_apex("no_contour", area=area)
        return _ok(tiny[0], tiny[1], float(segmentation.contrast), round(tiny[1]), roi, area)
    top = int(pts[:, 1].min())
    h, w = score.shape
    if (top < _TOP_MARGIN or (floor_px is None and not static and top + 6 > h)
            or pts[:, 0].min() == 0 or pts[:, 0].max() == w - 1):
        return _nan_apex("border", area=area)
    x_med = float(np.median(pts[pts[:, 1] == top, 0]))
    xi = int(round(x_med))
    c0, c1 = max(xi - _HALF_COLUMNS, 0), min(xi + _HALF_COLUMNS + 1, w)
    if static and top + 6 > float(floor_cols[c0:c1].min()) - 1.0:   # a short dome, by the floor
        return _static_edge(score, top, x_med, c0, c1, floor_cols, segmentation, min_contrast,
                            roi, area)
    low = min(top + 4, h - 1)                                        # window rows top-5 .. low
    bg = float(score[top - _TOP_MARGIN:top - 5, c0:c1].mean())       # rows top-8 .. top-6
    learned = segmentation is not None and math.isfinite(segmentation.contrast)
    if top + 5 <= h - 1 or (top + 3 <= h - 1 and not learned):
        fg = float(score[top + 3:min(top + 6, h), c0:c1].mean())    # rows top+3 .. top+5
    elif learned:
        fg = _BACKGROUND_SCORE + float(segmentation.contrast)        # the learned membrane level
    else:
        return _nan_apex("border", area=area)
    contrast = fg - bg
    if not contrast >= min_contrast:
        return _nan_apex("low_contrast", contrast, area)
    # area of the step in rows top-5 .. low: the edge lies that many rows above the lower end
    step = score[top - 5:low + 1, c0:c1].astype(np.float32)
    frac = np.clip((step - bg) / contrast, 0.0, 1.0).sum(axis=0)
    return _ok(x_med, (low + 0.5) - float(frac.mean()), contrast, top, roi, area)


def _ok(x: float, y: float, contrast: float, top: int, roi: Roi, area: float) -> Apex:
    return Apex(x_px=x + roi.x, y_px=y + roi.y, quality="ok", contrast=contrast,
                y_whole_px=float(top + roi.y), area_px=area)


def _static_edge(score: np.ndarray, top: int, x_med: float, c0: int, c1: int,
                 floor_cols: np.ndarray, segmentation: Any, min_contrast: float, roi: Roi,
                 area: float) -> Apex:
    """Sub-pixel apex over a static background: the floor minus the membrane shown above it."""
    f = floor_cols[c0:c1]
    h = score.shape[0]
    bg = float(score[top - _TOP_MARGIN:top - 5, c0:c1].mean())       # rows top-8 .. top-6
    if top + 5 < f.min() - 1.5:                                      # rows top+3 .. top+5: membrane
        fg = float(score[top + 3:top + 6, c0:c1].mean())
    else:
        fg = _BACKGROUND_SCORE + float(segmentation.contrast)
    contrast = fg - bg
    if not contrast >= min_contrast:
        return _nan_apex("low_contrast", contrast, area)
    low = min(int(math.ceil(f.max())) + 3, h - 1)                    # 3 rows into the body
    step = score[top - 5:low + 1, c0:c1].astype(np.float32)
    shown = np.minimum((step - bg) / contrast, 1.0).sum(axis=0)      # unclipped below: unbiased
    return _ok(x_med, float(np.mean(f - shown)), contrast, top, roi, area)


def membrane_contour(frame: np.ndarray, roi: Roi, colour: str = "red", min_contrast: float = 20.0,
                     min_area: float = 30.0, *, segmentation: Any = None,
                     floor_px: float | None = None) -> np.ndarray | None:
    """The segmented membrane's outline in full-frame pixels, (N, 2), as :func:`find_apex` sees
    it (for figures); None when nothing stands out."""
    _, pts, _ = _segmented(frame, roi, colour, min_contrast, min_area, segmentation, floor_px)
    return None if pts is None else pts + (roi.x, roi.y)


def top_sagitta_px(frame: np.ndarray, roi: Roi, colour: str = "red", min_contrast: float = 20.0,
                   min_area: float = 30.0, *, segmentation: Any = None,
                   floor_px: float | None = None, span: float = 0.8) -> float:
    """How far the membrane's top edge bulges over its width, pixels; NaN if none is found.

    The top edge is found sub-pixel (as in :func:`find_apex`) in every column of the middle
    ``span`` of the membrane's width; a parabola through them gives the rise of its vertex above
    the span's ends (0 for a flat membrane, ``h span^2`` for a dome of height ``h``).

    >>> from softact.vision import render
    >>> scene, cam = render.Scene(noise_sigma=0.0), render.CameraModel()
    >>> roi = render.membrane_roi(scene, cam)
    >>> flat = render.render_frame(0.0, False, scene, cam, None)
    >>> dome = render.render_frame(1.0, False, scene, cam, None)
    >>> abs(top_sagitta_px(flat, roi)) < 0.1, round(top_sagitta_px(dome, roi), 1)
    (True, 5.0)
    """
    score, pts, _ = _segmented(frame, roi, colour, min_contrast, min_area, segmentation, floor_px)
    if pts is None:
        return float("nan")
    h, w = score.shape
    x0, x1 = int(pts[:, 0].min()), int(pts[:, 0].max())
    half = 0.5 * span * (x1 - x0)
    mid = 0.5 * (x0 + x1)
    cols = np.arange(int(math.ceil(mid - half)), int(math.floor(mid + half)) + 1)
    mask = np.zeros((h, w), np.uint8)
    cv2.drawContours(mask, [pts.reshape(-1, 1, 2)], -1, 1, thickness=cv2.FILLED)
    tops = np.argmax(mask[:, cols] > 0, axis=0)
    good = (tops >= _TOP_MARGIN) & (tops + 5 < h)
    cols, tops = cols[good], tops[good]
    if cols.size < 5:
        return float("nan")
    s = score.astype(np.float32)
    rows = tops[None, :] + np.arange(-8, 6)[:, None]                   # rows top-8 .. top+5
    win = s[rows, cols[None, :]]
    bg, fg = win[0:3].mean(axis=0), win[11:14].mean(axis=0)
    ok = fg - bg >= min_contrast
    if ok.sum() < 5:
        return float("nan")
    frac = np.clip((win[3:13] - bg) / (fg - bg), 0.0, 1.0).sum(axis=0)
    edge = (tops + 4 + 0.5) - frac
    x = cols[ok] - mid
    c2, _, c0 = np.polyfit(x, edge[ok], 2)
    return float(c2 * half * half)


def find_baseline(frames: Iterable[np.ndarray], roi: Roi, colour: str = "red",
                  **kwargs: Any) -> Baseline:
    """Baseline from undeformed frames: the median of their ``ok`` apices (ValueError if none)."""
    apices = [find_apex(f, roi, colour, **kwargs) for f in frames]
    good = [a for a in apices if a.ok]
    if not good:
        flags = {q: sum(a.quality == q for a in apices) for q in {a.quality for a in apices}}
        raise ValueError(f"baseline: no usable apex in {len(apices)} undeformed frames ({flags})")
    return Baseline.from_apices(good)


def height_mm(points_px: Any, baseline_px: Any, intrinsics: Intrinsics,
              plane: PlaneScale) -> np.ndarray:
    """Heights in mm above the baseline of (distorted) pixel points, shape (N,); NaN for NaN.

    Points and baseline are mapped into the membrane plane; the height is the displacement along
    the plane direction of one pixel up at the baseline.

    >>> from softact.vision.calibrate import plane_from_reference
    >>> cam = Intrinsics(dist=(0.0, 0.0, 0.0, 0.0, 0.0))
    >>> plane = plane_from_reference(cam, (100, 300), (500, 300), 50.0)   # 8 px/mm
    >>> height_mm([[320.0, 250.0], [320.0, np.nan]], (320.0, 330.0), cam, plane).tolist()
    [10.0, nan]
    """
    pts = np.asarray(points_px, dtype=np.float64).reshape(-1, 2)
    base = np.asarray(baseline_px, dtype=np.float64).reshape(2)
    if not np.isfinite(base).all():
        raise ValueError(f"height_mm: baseline {base.tolist()} is not finite")
    good = np.isfinite(pts).all(axis=1)
    out = np.full(len(pts), np.nan)
    xy = plane.to_plane_mm(intrinsics, np.vstack([base, base - (0.0, 1.0), pts[good]]))
    up = xy[1] - xy[0]
    up /= np.hypot(*up)
    out[good] = (xy[2:] - xy[0]) @ up
    return out
