"""Segmentation of the membrane: a per-pixel ``uint8`` score, high on the membrane, low around it.

The apex's sub-pixel edge is exact when the score is linear in the pixel values, so every method
is: ``colour`` (``w . BGR + offset(x, y)``, ``w`` along the membrane's chroma, so grey things
score alike), ``brightness`` (``+-g (B + G + R) / 3 + offset(x, y)``) and ``difference``
(``sum_c |BGR_c - reference_c| / 3``, change from a frame of the undeformed membrane).
``offset(x, y)`` removes the background's own score (a robust quadratic surface), so lighting
gradients do not move the threshold; a learned look puts background and membrane at 64 and 184.
The weights come from a colour name or HSV ranges (:func:`parse_colour`) or are learned from the
largest region that differs from the background (:func:`learn`).

>>> import numpy as np
>>> img = np.full((60, 80, 3), (200, 200, 200), np.uint8)      # grey background (BGR)
>>> img[30:, 25:55] = (40, 130, 240)                           # an orange patch
>>> seg = learn([img])
>>> seg.method, seg.score(img)[[5, 45], [40, 40]].tolist()
('colour', [64, 184])
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

__all__ = ["ColourSpec", "Segmentation", "parse_colour", "learn", "from_colour", "difference",
           "background_surface", "COLOUR_NAMES", "METHODS", "MIN_CHROMA", "MIN_LUMA"]

#: segmentation methods (``--segment``); ``auto`` picks one
METHODS = ("auto", "colour", "brightness", "difference")

#: colour name -> HSV ranges (OpenCV: H 0-179, S and V 0-255) and the method it implies
COLOUR_NAMES: dict[str, tuple[str, tuple[tuple[int, int], ...]]] = {
    "red": ("colour", ((170, 10), (70, 255), (40, 255))),
    "orange": ("colour", ((5, 22), (90, 255), (60, 255))),
    "yellow": ("colour", ((22, 38), (70, 255), (60, 255))),
    "green": ("colour", ((38, 85), (60, 255), (40, 255))),
    "cyan": ("colour", ((85, 100), (60, 255), (40, 255))),
    "blue": ("colour", ((100, 130), (60, 255), (40, 255))),
    "magenta": ("colour", ((130, 170), (60, 255), (40, 255))),
    "white": ("brightness", ((0, 179), (0, 60), (150, 255))),
    "bright": ("brightness", ((0, 179), (0, 60), (150, 255))),
    "black": ("brightness", ((0, 179), (0, 255), (0, 70))),
    "dark": ("brightness", ((0, 179), (0, 255), (0, 70))),
}

#: smallest chroma difference (grey levels) between membrane and background for ``colour``
MIN_CHROMA = 30.0
#: smallest mean brightness difference (grey levels) for ``brightness``
MIN_LUMA = 12.0
_BACKGROUND_LEVEL = 64.0
_LEARNED_CONTRAST = 120.0
_MIN_AREA = 120
_MIN_INTERIOR = 400      # pixels of the membrane away from its edge, to learn its colour


@dataclass(frozen=True)
class ColourSpec:
    """A membrane colour as given on the command line (``text``): a name or HSV ranges.

    ``method`` is ``"colour"`` (a hue) or ``"brightness"`` (white or black); ``hsv`` the ranges
    of H (0-179; ``lo > hi`` wraps through 0), S and V (0-255).
    """

    text: str
    method: str
    hsv: tuple[tuple[int, int], tuple[int, int], tuple[int, int]]

    def mask(self, image: np.ndarray) -> np.ndarray:
        """``uint8`` mask (255 inside the ranges) of a BGR image."""
        hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
        (h0, h1), (s0, s1), (v0, v1) = self.hsv
        if h0 <= h1:
            return cv2.inRange(hsv, (h0, s0, v0), (h1, s1, v1))
        return cv2.bitwise_or(cv2.inRange(hsv, (h0, s0, v0), (179, s1, v1)),
                              cv2.inRange(hsv, (0, s0, v0), (h1, s1, v1)))

    def direction(self) -> np.ndarray:
        """Unit BGR direction of the ranges' central colour: its chroma, or +-grey (light or
        dark) for brightness."""
        (h0, h1), (s0, s1), (v0, v1) = self.hsv
        if self.method == "brightness":
            sign = 1.0 if 0.5 * (v0 + v1) >= 128 else -1.0
            return sign * np.full(3, 1.0 / math.sqrt(3.0))
        hue = 0.5 * (h0 + h1 + (180 if h0 > h1 else 0)) % 180
        px = np.uint8([[[round(hue), 255, 255]]])
        bgr = cv2.cvtColor(px, cv2.COLOR_HSV2BGR)[0, 0].astype(float)
        chroma = bgr - bgr.mean()
        return chroma / np.linalg.norm(chroma)


def parse_colour(text: str) -> ColourSpec:
    """A colour name (:data:`COLOUR_NAMES`) or ``H0-H1,S0-S1,V0-V1`` ranges (in OpenCV's HSV).

    >>> parse_colour("orange").method, parse_colour("black").method
    ('colour', 'brightness')
    >>> parse_colour("170-10,80-255,50-255").hsv[0]
    (170, 10)
    """
    name = text.strip().lower()
    if name in COLOUR_NAMES:
        method, hsv = COLOUR_NAMES[name]
        return ColourSpec(name, method, hsv)  # type: ignore[arg-type]
    expected = (f"expected a name ({', '.join(COLOUR_NAMES)}) or HSV ranges H0-H1,S0-S1,V0-V1 "
                f"(H 0-179, S and V 0-255), e.g. 5-25,100-255,80-255")
    parts = name.split(",")
    if len(parts) != 3:
        raise ValueError(f"--colour {text!r}: {expected}")
    ranges = []
    for part, top, label in zip(parts, (179, 255, 255), "HSV"):
        bounds = part.split("-")
        try:
            lo, hi = (int(b) for b in bounds)
        except ValueError:
            raise ValueError(f"--colour {text!r}: {label} range {part!r} is not LO-HI; "
                             f"{expected}") from None
        if not (0 <= lo <= top and 0 <= hi <= top):
            raise ValueError(f"--colour {text!r}: {label} range {part!r} outside 0-{top}")
        if label != "H" and lo > hi:
            raise ValueError(f"--colour {text!r}: {label} range {part!r} is empty (LO > HI)")
        ranges.append((lo, hi))
    s0, s1 = ranges[1]
    method = "brightness" if s1 <= 60 else "colour"
    return ColourSpec(text.strip(), method, tuple(ranges))  # type: ignore[arg-type]


@dataclass(frozen=True, eq=False)
class Segmentation:
    """How a ROI crop becomes a ``uint8`` score: ``weights . BGR + offset`` (``difference``: of
    ``|BGR - reference|``), ``offset`` a constant or a per-pixel map.

    ``contrast`` is the expected membrane-minus-background score (NaN when not learned),
    ``source`` how the look was chosen; ``static``: the background is a frame of the undeformed
    scene pixel by pixel (:meth:`relative_to`, :func:`difference`), so what does not change
    scores as background.
    """

    method: str
    weights: tuple[float, float, float]
    offset: Any = _BACKGROUND_LEVEL
    contrast: float = float("nan")
    reference: np.ndarray | None = None
    source: str = ""
    static: bool = False
    _matrix: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.method not in METHODS[1:]:
            raise ValueError(f"Segmentation.method: expected one of {METHODS[1:]}, got {self.method!r}")
        if self.method == "difference" and self.reference is None:
            raise ValueError("Segmentation: the difference method needs a reference crop")
        w = np.asarray(self.weights, dtype=np.float32).reshape(1, 3)
        const = 0.0 if isinstance(self.offset, np.ndarray) else float(self.offset)
        object.__setattr__(self, "_matrix", np.hstack([w, [[const]]]).astype(np.float32))

    def score(self, crop: np.ndarray) -> np.ndarray:
        """``uint8`` score of a BGR ``uint8`` crop (same shape as the learning crop)."""
        if crop.ndim != 3 or crop.shape[2] != 3 or crop.dtype != np.uint8:
            raise ValueError(f"expected a BGR uint8 image, got shape {crop.shape} {crop.dtype}")
        src = crop
        if self.method == "difference":
            if self.reference.shape != crop.shape:
                raise ValueError(f"difference: reference {self.reference.shape} and crop "
                                 f"{crop.shape} differ in size")
            src = cv2.absdiff(crop, self.reference)
        if not isinstance(self.offset, np.ndarray):
            return cv2.transform(src, self._matrix)
        if self.offset.shape != crop.shape[:2]:
            raise ValueError(f"segmentation learned on a {self.offset.shape} crop, got {crop.shape[:2]}")
        out = cv2.transform(src.astype(np.float32), self._matrix)
        out += self.offset
        return np.clip(out + 0.5, 0.0, 255.0).astype(np.uint8)

    def relative_to(self, reference: np.ndarray, note: str) -> "Segmentation":
        """The same weights with the background taken pixel by pixel from ``reference`` (a crop
        of the undeformed scene): ``w . (BGR - reference) + 64``."""
        if self.method == "difference":
            return self
        w = np.asarray(self.weights, dtype=np.float32)
        offset = (_BACKGROUND_LEVEL - reference.astype(np.float32) @ w).astype(np.float32)
        return Segmentation(self.method, self.weights, offset, self.contrast, None,
                            f"{self.source}; {note}", static=True)

    def min_separation(self, floor: float) -> float:
        """Smallest accepted membrane-minus-background score: ``floor`` or a quarter of the
        learned contrast."""
        return max(floor, 0.25 * self.contrast) if math.isfinite(self.contrast) else floor

    def describe(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {"method": self.method, "weights": [round(float(w), 5) for w in self.weights],
                "contrast": None if not math.isfinite(self.contrast) else self.contrast,
                "source": self.source}


# ----------------------------------------------------------------------------- background
def _fit_background(region: np.ndarray, step: int, iterations: int
                    ) -> tuple[np.ndarray, np.ndarray, float]:
    """The quadratic background's coefficients, the samples' largest-channel residuals (on their
    grid) and the robust sigma."""
    h, w = region.shape[:2]
    ys, xs = np.mgrid[0:h:step, 0:w:step]
    xn, yn = xs.ravel() / max(w - 1, 1) - 0.5, ys.ravel() / max(h - 1, 1) - 0.5
    design = np.column_stack([np.ones_like(xn), xn, yn, xn * xn, xn * yn, yn * yn])
    samples = region[::step, ::step].reshape(-1, 3).astype(np.float64)
    res = np.abs(samples - np.median(samples, axis=0)).max(axis=1)    # start: a constant
    keep = res <= 3.0 * max(1.4826 * float(np.median(res)), 0.5) + 2.0
    sigma = math.inf
    for _ in range(iterations):
        coef, *_ = np.linalg.lstsq(design[keep], samples[keep], rcond=None)
        res = np.abs(samples - design @ coef).max(axis=1)
        sigma = max(1.4826 * float(np.median(res[keep])), 0.5)
        keep = res <= 3.0 * sigma + 2.0
    return coef, res.reshape(ys.shape), sigma


def background_surface(region: np.ndarray, step: int = 4, iterations: int = 4
                       ) -> tuple[np.ndarray, np.ndarray, float]:
    """Robust quadratic fit of the background of a BGR region, channel by channel.

    Each iteration refits ``a + b x + c y + d x^2 + e xy + f y^2`` to the samples (every
    ``step`` pixels) within 3 robust sigma, so a membrane covering less than half the region is
    left out. Returns the surface, ``region - surface`` (float32) and the robust sigma.
    """
    coef, _, sigma = _fit_background(region, step, iterations)
    return (*_surface(region, coef), sigma)


def _surface(region: np.ndarray, coef: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The quadratic background of coefficients ``coef`` over ``region`` and ``region - surface``
    (float32)."""
    h, w = region.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    xf, yf = xx / max(w - 1, 1) - 0.5, yy / max(h - 1, 1) - 0.5
    full = np.stack([np.ones_like(xf), xf, yf, xf * xf, xf * yf, yf * yf], axis=-1)
    surface = (full @ coef).astype(np.float32)
    return surface, region.astype(np.float32) - surface


def _membrane_region(residual: np.ndarray, sigma: float, mask: np.ndarray | None = None
                     ) -> np.ndarray | None:
    """Largest connected region that differs from the background (or lies in ``mask``)."""
    if mask is None:
        mask = (np.abs(residual).max(axis=2) > max(12.0, 5.0 * sigma)).astype(np.uint8) * 255
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=4)
    if n < 2:
        return None
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[best, cv2.CC_STAT_AREA] < _MIN_AREA:
        return None
    region = (labels == best).astype(np.uint8)
    inner = cv2.erode(region, np.ones((5, 5), np.uint8))     # away from its blurred edge
    return inner.astype(bool) if inner.sum() >= _MIN_INTERIOR else None


def _linear(direction: np.ndarray, gain: float, surface: np.ndarray, method: str,
            source: str, contrast: float, shape: tuple[int, int]) -> Segmentation:
    """``gain * direction`` over the background ``surface``, its offset extended from the rows
    above the floor down to the crop's ``shape``."""
    w = direction * gain
    offset = (_BACKGROUND_LEVEL - surface @ w.astype(np.float32)).astype(np.float32)
    if offset.shape != shape:
        rows = offset.shape[0]
        offset, above = np.empty(shape, np.float32), offset
        offset[:rows] = above
        offset[rows:] = above[-1]
    return Segmentation(method, tuple(float(v) for v in w), offset, contrast, None, source)


def learn(crops: Sequence[np.ndarray], floor: int | None = None, hint: ColourSpec | None = None,
          method: str = "auto", first_index: int = 0) -> Segmentation | None:
    """Learn the membrane's look from the first crop that shows it.

    Rows from ``floor`` down (the rigid body) are left out. With a ``hint`` the membrane's
    pixels are those in its HSV ranges, else what differs from the background. ``method``
    (``auto``, ``colour``, ``brightness``) restricts the choice; ``first_index`` is the frame
    number of ``crops[0]``, for the record. ``None`` when no crop shows a membrane that stands
    out (with a ``hint``: no pixels in its ranges; :func:`from_colour` then).
    """
    if method not in ("auto", "colour", "brightness"):
        raise ValueError(f"learn: method must be auto, colour or brightness, got {method!r}")
    for k, crop in enumerate(crops):
        region = crop if floor is None else crop[:max(int(floor), 1)]
        if hint is not None and cv2.countNonZero(hint.mask(region[::4, ::4])) * 16 < _MIN_AREA:
            continue
        coef, res, sigma = _fit_background(region, 4, 4)    # background_surface(region)'s fit
        # without a hint, a quick look on the fit's samples first: anything standing out?
        if hint is None and np.count_nonzero(res > max(12.0, 5.0 * sigma)) * 16 < _MIN_AREA:
            continue
        surface, residual = _surface(region, coef)
        mask = hint.mask(region) if hint is not None else None
        member = _membrane_region(residual, sigma, mask)
        if member is None:
            continue
        d = residual[member].mean(axis=0).astype(np.float64)
        chroma = d - d.mean()
        c_norm, luma = float(np.linalg.norm(chroma)), float(d.mean())
        use = method if method != "auto" else (hint.method if hint is not None else None)
        if use is None:
            use = "colour" if c_norm >= MIN_CHROMA else "brightness" if abs(luma) >= MIN_LUMA else None
        if use is None:
            continue
        m = region[member].reshape(-1, 3).mean(axis=0)
        b = (region[member].reshape(-1, 3).astype(np.float64) - residual[member]).mean(axis=0)
        how = (f"membrane BGR ({', '.join(f'{v:.0f}' for v in m)}) against background "
               f"({', '.join(f'{v:.0f}' for v in b)}), learned from frame {first_index + k}"
               + (f" (pixels in --colour {hint.text})" if hint is not None else ""))
        if use == "colour":
            if c_norm < 0.5 * MIN_CHROMA:
                continue
            unit = chroma / c_norm
        else:
            if abs(luma) < 0.5 * MIN_LUMA:
                continue
            unit = np.full(3, 1.0 / math.sqrt(3.0)) * math.copysign(1.0, luma)
            how = ("light on dark, " if luma > 0 else "dark on light, ") + how
        # the membrane's mean at 64 + 120 and its brightest part (shading) at most 64 + 170
        mean = float(d @ unit)
        top = float(np.percentile(residual[member] @ unit.astype(np.float32), 99))
        gain = min(_LEARNED_CONTRAST / mean, 170.0 / max(top, mean))
        return _linear(unit, gain, surface, use, how, gain * mean, crop.shape[:2])
    return None


def from_colour(spec: ColourSpec, crop: np.ndarray, floor: int | None = None) -> Segmentation:
    """Segmentation from a colour's own direction over ``crop``'s background (above ``floor``);
    the membrane's contrast is not known (NaN)."""
    region = crop if floor is None else crop[:max(int(floor), 1)]
    surface, _, _ = background_surface(region)
    d = spec.direction()
    # unknown contrast: gains that keep a fully saturated membrane (chroma up to ~200 grey
    # levels, or black on white) below the score's clipping level
    gain = 0.75 if spec.method == "colour" else 0.6 / math.sqrt(3.0)   # brightness: 0.6 mean
    return _linear(d, gain, surface, spec.method, f"--colour {spec.text} (its hue's direction; "
                   f"no frame of the setup showed the membrane)", float("nan"), crop.shape[:2])


def difference(reference: np.ndarray, source: str) -> Segmentation:
    """Difference from a reference crop of the undeformed membrane: the channels' mean absolute
    difference (never clips).

    >>> ref = np.full((4, 4, 3), 100, np.uint8)
    >>> img = ref.copy(); img[2:] = (160, 100, 100)
    >>> difference(ref, "example").score(img)[:, 0].tolist()
    [0, 0, 20, 20]
    """
    return Segmentation("difference", (1.0 / 3.0,) * 3, 0.0, float("nan"),
                        np.ascontiguousarray(reference, dtype=np.uint8), source, static=True)
