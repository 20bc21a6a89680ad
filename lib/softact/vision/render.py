"""Synthetic camera frames with ground truth: the actuator in side view, and checkerboards.

The actuator of seed 000 (base and cover 58 mm wide and 23.5 mm tall, a 20 mm orifice) is a flat
silhouette in the *membrane plane* (mm, ``X`` right, ``Y`` up, origin at the undeformed
membrane's top: the apex at ``(0, h_mm)``), the membrane a spherical cap over the orifice. Every
pixel is traced back through the camera's distortion into the plane, edges anti-aliased, then
lit (gradient, vignetting), blurred and noised. The undeformed membrane shows
``Scene.membrane_offset_mm`` above the cover (seed 000's hides under it: ``-2``); no parallax.
Frames are ``(H, W, 3) uint8`` BGR; :func:`position_only` gives long runs' values unrendered.

>>> import numpy as np
>>> scene, cam = Scene(), CameraModel()
>>> frame = render_frame(12.0, True, scene, cam, np.random.default_rng(0))
>>> frame.shape, frame.dtype, cam.px_per_mm >= 8
((480, 640, 3), dtype('uint8'), True)
>>> [round(float(v), 1) for v in apex_px(12.0, scene, cam)]
[320.0, 231.6]
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import cv2
import numpy as np

from softact.vision.apex import Roi
from softact.vision.calibrate import Intrinsics, PlaneScale, rays_to_plane

__all__ = ["Scene", "LOOKS", "look", "CameraModel", "Board", "render_frame", "apex_px", "membrane_roi",
           "led_roi", "position_only", "checkerboard_views", "render_checkerboard",
           "render_plane_board"]


@dataclass(frozen=True)
class Scene:
    """Geometry (seed 000, Sec. II-A; mm in the membrane plane), colours and imaging conditions.

    ``h_max_mm`` is the largest apex height the membrane ROI holds (seed 000's model range ends
    at 25.7 mm); ``membrane_offset_mm`` the undeformed membrane's top above the cover's (negative
    hides it). Colours are BGR 0-255 (a red TPE membrane by default); ``membrane_alpha`` the
    membrane's opacity, ``membrane_shading`` ``s`` scales its colour by ``1 - s + s max(n .
    light_dir, 0)`` (``n`` the cap's normal). ``noise_sigma`` is in grey levels (3: the accuracy
    figures' "default noise"); ``gradient`` the brightness change across the image, weighted
    ``light_xy`` across width and height; ``vignetting`` the darkening at the corners.
    """

    cover_diameter_mm: float = 58.0
    orifice_diameter_mm: float = 20.0
    height_mm: float = 23.5
    cover_thickness_mm: float = 2.0
    membrane_offset_mm: float = 1.0
    h_max_mm: float = 26.0
    led_xy_mm: tuple[float, float] = (-35.0, 10.0)
    led_diameter_mm: float = 4.0
    background_bgr: tuple[float, float, float] = (205.0, 200.0, 195.0)
    base_bgr: tuple[float, float, float] = (135.0, 128.0, 118.0)
    cover_bgr: tuple[float, float, float] = (160.0, 152.0, 142.0)
    membrane_bgr: tuple[float, float, float] = (50.0, 55.0, 185.0)
    membrane_alpha: float = 1.0
    membrane_shading: float = 0.0
    light_dir: tuple[float, float, float] = (-0.3, 0.5, 0.81)
    led_on_bgr: tuple[float, float, float] = (225.0, 250.0, 255.0)
    led_off_bgr: tuple[float, float, float] = (60.0, 70.0, 95.0)
    noise_sigma: float = 3.0
    blur_sigma_px: float = 0.8
    gradient: float = 0.15
    light_xy: tuple[float, float] = (1.0, 0.5)
    vignetting: float = 0.10
    exposure: float = 1.0

    def __post_init__(self) -> None:
        for name in ("cover_diameter_mm", "orifice_diameter_mm", "height_mm", "h_max_mm",
                     "led_diameter_mm"):
            if not getattr(self, name) > 0:
                raise ValueError(f"Scene.{name} must be > 0, got {getattr(self, name)}")
        if self.orifice_diameter_mm >= self.cover_diameter_mm:
            raise ValueError("Scene: the orifice must be narrower than the cover")
        for name in ("noise_sigma", "blur_sigma_px", "gradient", "vignetting", "exposure"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"Scene.{name} must be finite and >= 0, got {value}")
        for name in ("membrane_alpha", "membrane_shading"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"Scene.{name} must lie in [0, 1], got {getattr(self, name)}")
        if not np.linalg.norm(self.light_dir) > 0:
            raise ValueError("Scene.light_dir must not be zero")


#: Named membrane looks: Scene colours and lighting (geometry and noise as the default scene).
LOOKS: dict[str, dict[str, Any]] = {
    "red on light": {},
    "red on dark": dict(background_bgr=(48.0, 46.0, 44.0), base_bgr=(105.0, 102.0, 98.0),
                        cover_bgr=(130.0, 126.0, 120.0), membrane_bgr=(45.0, 45.0, 175.0),
                        membrane_shading=0.3, vignetting=0.25, led_off_bgr=(35.0, 38.0, 45.0)),
    "orange on light": dict(background_bgr=(192.0, 191.0, 188.0), membrane_bgr=(35.0, 125.0, 235.0),
                            membrane_shading=0.25, light_xy=(0.6, -0.8),
                            led_on_bgr=(120.0, 255.0, 130.0), led_off_bgr=(50.0, 70.0, 50.0)),
    "orange on dark": dict(background_bgr=(40.0, 42.0, 45.0), base_bgr=(95.0, 95.0, 95.0),
                           cover_bgr=(115.0, 115.0, 115.0), membrane_bgr=(30.0, 110.0, 220.0),
                           membrane_shading=0.35, gradient=0.25, light_xy=(-0.6, 0.8),
                           vignetting=0.2, led_off_bgr=(30.0, 35.0, 40.0)),
    "white translucent on light": dict(background_bgr=(175.0, 172.0, 168.0),
                                       base_bgr=(95.0, 92.0, 88.0), cover_bgr=(120.0, 117.0, 113.0),
                                       membrane_bgr=(250.0, 250.0, 250.0), membrane_alpha=0.75,
                                       membrane_shading=0.15),
    "white translucent on dark": dict(background_bgr=(35.0, 35.0, 38.0), base_bgr=(90.0, 88.0, 85.0),
                                      cover_bgr=(110.0, 108.0, 105.0),
                                      membrane_bgr=(245.0, 245.0, 245.0), membrane_alpha=0.6,
                                      membrane_shading=0.2, vignetting=0.2,
                                      led_off_bgr=(30.0, 32.0, 36.0)),
    "black on light": dict(background_bgr=(215.0, 215.0, 212.0), base_bgr=(150.0, 150.0, 150.0),
                           cover_bgr=(175.0, 175.0, 175.0), membrane_bgr=(22.0, 22.0, 25.0),
                           membrane_shading=0.2, gradient=0.2),
    "black on dark": dict(background_bgr=(75.0, 75.0, 78.0), base_bgr=(125.0, 122.0, 118.0),
                          cover_bgr=(145.0, 142.0, 138.0), membrane_bgr=(15.0, 15.0, 17.0),
                          membrane_shading=0.1, exposure=0.9, vignetting=0.2,
                          led_off_bgr=(40.0, 42.0, 46.0)),
}


def look(name: str, **overrides: Any) -> Scene:
    """The :class:`Scene` of a named look (:data:`LOOKS`), with any field overridden.

    >>> look("orange on dark").background_bgr, look("black on light", noise_sigma=0.0).noise_sigma
    ((40.0, 42.0, 45.0), 0.0)
    """
    if name not in LOOKS:
        raise ValueError(f"look {name!r}: expected one of {', '.join(LOOKS)}")
    return Scene(**{**LOOKS[name], **overrides})


@dataclass(frozen=True)
class CameraModel:
    """A camera looking at the membrane plane: intrinsics, distortion, image size and pose.

    ``px_per_mm`` is the scale at the plane origin without pitch and distortion (the plane lies
    ``fx / px_per_mm`` mm away), ``origin_px`` where the origin projects without distortion,
    ``pitch_deg`` and ``roll_deg`` the plane's rotation about the camera's x and optical axes.

    >>> cam = CameraModel()
    >>> cam.width, cam.height, round(cam.distance_mm, 1)
    (640, 480, 97.6)
    """

    intrinsics: Intrinsics = Intrinsics()
    px_per_mm: float = 8.2
    origin_px: tuple[float, float] = (320.0, 330.0)
    pitch_deg: float = 0.0
    roll_deg: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.px_per_mm) and self.px_per_mm > 0):
            raise ValueError(f"CameraModel.px_per_mm must be > 0, got {self.px_per_mm}")

    @property
    def width(self) -> int:
        return self.intrinsics.width

    @property
    def height(self) -> int:
        return self.intrinsics.height

    @property
    def distance_mm(self) -> float:
        """Distance of the plane origin along the optical axis."""
        return self.intrinsics.fx / self.px_per_mm

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Rotation (3, 3) and translation (3,) taking plane ``(X, Y, 0)`` to the camera frame."""
        r0 = np.diag([1.0, -1.0, -1.0])            # X right, Y up, Z towards the camera
        a, b = math.radians(self.pitch_deg), math.radians(self.roll_deg)
        rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
        rz = np.array([[math.cos(b), -math.sin(b), 0], [math.sin(b), math.cos(b), 0], [0, 0, 1]])
        k = self.intrinsics
        z = self.distance_mm
        t = np.array([(self.origin_px[0] - k.cx) / k.fx * z, (self.origin_px[1] - k.cy) / k.fy * z, z])
        return rz @ rx @ r0, t

    def plane_scale(self, with_baseline: bool = False) -> PlaneScale:
        """The exact plane pose (``with_baseline``: and the plane's origin as its baseline)."""
        rot, t = self.pose()
        rvec = cv2.Rodrigues(rot)[0].ravel()
        return PlaneScale(rvec=tuple(map(float, rvec)), tvec=tuple(map(float, t)), method="model",
                          rel_uncertainty=0.0, source="render.CameraModel",
                          baseline_mm=(0.0, 0.0) if with_baseline else None)

    def project(self, points_mm: Any) -> np.ndarray:
        """Plane points ``(X, Y)`` in mm -> distorted pixel coordinates, (N, 2)."""
        pts = np.asarray(points_mm, dtype=np.float64).reshape(-1, 2)
        rot, t = self.pose()
        obj = np.column_stack([pts, np.zeros(len(pts))])
        img, _ = cv2.projectPoints(obj, cv2.Rodrigues(rot)[0], t, self.intrinsics.matrix(),
                                   self.intrinsics.dist_array())
        return img.reshape(-1, 2)


@dataclass(frozen=True)
class Board:
    """A printed checkerboard: ``pattern`` inner corners (columns, rows), squares, white margin."""

    pattern: tuple[int, int] = (9, 6)
    square_mm: float = 5.0
    margin_mm: float = 2.5

    @property
    def size_mm(self) -> tuple[float, float]:
        """Outer width and height of the board, mm."""
        cols, rows = self.pattern
        return ((cols + 1) * self.square_mm + 2 * self.margin_mm,
                (rows + 1) * self.square_mm + 2 * self.margin_mm)


# ----------------------------------------------------------------------------- geometry
@lru_cache(maxsize=4)
def _rays(intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Undistorted normalised ray of every pixel centre, two (H, W) arrays."""
    v, u = np.mgrid[0:intr.height, 0:intr.width].astype(np.float64)
    xy = intr.normalize(np.column_stack([u.ravel(), v.ravel()]))
    return (xy[:, 0].reshape(intr.height, intr.width), xy[:, 1].reshape(intr.height, intr.width))


def _plane_maps(intr: Intrinsics, rot: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """Plane coordinates of every pixel and the pixel's footprint (mm) there."""
    xn, yn = _rays(intr)
    xy = rays_to_plane(xn, yn, rot, t)
    X, Y = xy[..., 0], xy[..., 1]
    Xu, Xv = np.gradient(X, axis=1), np.gradient(X, axis=0)
    Yu, Yv = np.gradient(Y, axis=1), np.gradient(Y, axis=0)
    foot = np.sqrt(np.abs(Xu * Yv - Xv * Yu))
    return X, Y, foot


def _coverage(sd: np.ndarray, foot: np.ndarray) -> np.ndarray:
    """Anti-aliased area coverage from a signed distance (mm, negative inside)."""
    return np.clip(0.5 - sd / foot, 0.0, 1.0)


def _box_sd(X: np.ndarray, Y: np.ndarray, x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
    qx = np.abs(X - 0.5 * (x0 + x1)) - 0.5 * (x1 - x0)
    qy = np.abs(Y - 0.5 * (y0 + y1)) - 0.5 * (y1 - y0)
    return np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0)) + np.minimum(np.maximum(qx, qy), 0.0)


def _membrane_sd(h: float, X: np.ndarray, Y: np.ndarray, scene: Scene) -> np.ndarray:
    """Signed distance to the membrane's silhouette (cap over the orifice, plus the offset strip)."""
    a = 0.5 * scene.orifice_diameter_mm
    if h > 1e-9:
        R = (a * a + h * h) / (2.0 * h)
        disk = np.hypot(X, Y - (h - R)) - R
        sd = np.maximum(disk, -Y)
        lid = np.minimum(Y, disk)
    else:
        sd = np.full(X.shape, np.inf)
        lid = Y
    off = scene.membrane_offset_mm
    if off > 0:
        # the strip reaches 0.5 mm into the cap where the cap covers it: no seam at Y = 0
        sd = np.minimum(sd, np.maximum(_box_sd(X, Y, -a, a, -off, 0.5), lid))
    return sd


def _bbox(mask: np.ndarray, margin: int) -> tuple[int, int, int, int]:
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        raise ValueError("render: the region lies outside the image; check CameraModel.origin_px")
    h, w = mask.shape
    return (max(int(rows[0]) - margin, 0), min(int(rows[-1]) + margin + 1, h),
            max(int(cols[0]) - margin, 0), min(int(cols[-1]) + margin + 1, w))


def _blur(img: np.ndarray, sigma: float) -> np.ndarray:
    return cv2.GaussianBlur(img, (0, 0), sigma) if sigma > 0 else img


@dataclass(frozen=True)
class _Prepared:
    static: np.ndarray          # (H, W, 3) float32, blurred, membrane absent, LED off
    band: tuple[int, int, int, int]
    X: np.ndarray               # plane coordinates and footprint over the band
    Y: np.ndarray
    foot: np.ndarray
    gain: np.ndarray            # (h, w, 3) float32: membrane colour minus what it covers
    seen: np.ndarray            # (h, w, 1) float32: alpha * illumination where no body hides it
    led_box: tuple[int, int, int, int]
    led_delta: np.ndarray       # (h, w, 3) float32, blurred: LED on minus LED off
    led_levels: tuple[float, float]   # LED ROI level (off, on), noise-free


@lru_cache(maxsize=4)
def _prepare(scene: Scene, camera: CameraModel) -> _Prepared:
    intr = camera.intrinsics
    rot, t = camera.pose()
    X, Y, foot = _plane_maps(intr, rot, t)
    H, W = X.shape
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    r2 = ((u - W / 2) ** 2 + (v - H / 2) ** 2) / ((W / 2) ** 2 + (H / 2) ** 2)
    gx, gy = scene.light_xy
    illum = (scene.exposure * (1.0 + scene.gradient * (gx * (u - W / 2) / W + gy * (v - H / 2) / H))
             * (1.0 - scene.vignetting * r2))[..., None]
    off, half = scene.membrane_offset_mm, 0.5 * scene.cover_diameter_mm
    top = -off
    cover = _coverage(_box_sd(X, Y, -half, half, top - scene.cover_thickness_mm, top), foot)
    base = _coverage(_box_sd(X, Y, -half, half, top - scene.height_mm,
                             top - scene.cover_thickness_mm), foot)
    body = np.clip(cover + base, 0.0, 1.0)[..., None]
    lx, ly = scene.led_xy_mm
    led = _coverage(np.hypot(X - lx, Y - ly) - 0.5 * scene.led_diameter_mm, foot)[..., None]
    bg = np.asarray(scene.background_bgr)
    body_col = (cover[..., None] * np.asarray(scene.cover_bgr)
                + base[..., None] * np.asarray(scene.base_bgr))
    under_led = bg * (1 - body) + body_col
    img = (under_led * (1 - led) + led * np.asarray(scene.led_off_bgr)) * illum
    static = _blur(img.astype(np.float32), scene.blur_sigma_px)
    margin = int(math.ceil(4 * scene.blur_sigma_px)) + 2
    a = 0.5 * scene.orifice_diameter_mm
    h = scene.h_max_mm
    half_w = max(a, (a * a + h * h) / (2 * h)) + 1.0
    r0, r1, c0, c1 = _bbox((np.abs(X) <= half_w) & (Y >= min(top, 0.0) - 1.0) & (Y <= h + 1.0),
                           margin)
    sl = (slice(r0, r1), slice(c0, c1))
    seen = (scene.membrane_alpha * (1 - body[sl]) * illum[sl]).astype(np.float32)
    gain = ((np.asarray(scene.membrane_bgr) - bg) * seen).astype(np.float32)
    lr0, lr1, lc0, lc1 = _bbox(led[..., 0] > 0, margin)
    lsl = (slice(lr0, lr1), slice(lc0, lc1))
    delta = (led[lsl] * (np.asarray(scene.led_on_bgr) - np.asarray(scene.led_off_bgr))
             * illum[lsl]).astype(np.float32)
    delta = _blur(delta, scene.blur_sigma_px)
    roi = led_roi(scene, camera)
    off_img = static[roi.y:roi.y + roi.h, roi.x:roi.x + roi.w]
    on_img = off_img + delta[roi.y - lr0:roi.y - lr0 + roi.h, roi.x - lc0:roi.x - lc0 + roi.w]
    levels = (float(off_img.reshape(-1, 3).mean(axis=0).max()),
              float(on_img.reshape(-1, 3).mean(axis=0).max()))
    return _Prepared(static=static, band=(r0, r1, c0, c1), X=X[sl].copy(), Y=Y[sl].copy(),
                     foot=foot[sl].copy(), gain=gain, seen=seen, led_box=(lr0, lr1, lc0, lc1),
                     led_delta=delta, led_levels=levels)


def _shaded_gain(h: float, prep: _Prepared, scene: Scene) -> np.ndarray:
    """Membrane colour minus background over the band, with the dome's shading."""
    light = np.asarray(scene.light_dir, dtype=np.float64)
    light = light / np.linalg.norm(light)
    s = scene.membrane_shading
    flat = 1.0 - s + s * max(light[2], 0.0)
    factor = np.full(prep.X.shape, flat)
    if h > 1e-9:
        a = 0.5 * scene.orifice_diameter_mm
        R = (a * a + h * h) / (2.0 * h)
        nx, ny = prep.X / R, (prep.Y - (h - R)) / R
        r2 = nx * nx + ny * ny
        cap = (r2 <= 1.0) & (prep.Y >= 0.0)
        nz = np.sqrt(np.clip(1.0 - r2, 0.0, 1.0))
        lit = 1.0 - s + s * np.maximum(nx * light[0] + ny * light[1] + nz * light[2], 0.0)
        factor = np.where(cap, lit, factor)
    colour = factor[..., None] * np.asarray(scene.membrane_bgr)
    return ((colour - np.asarray(scene.background_bgr)) * prep.seen).astype(np.float32)


def _check_h(h_mm: float, scene: Scene) -> float:
    h = float(h_mm)
    if not (math.isfinite(h) and 0.0 <= h <= scene.h_max_mm):
        raise ValueError(f"h_mm = {h_mm}: expected 0 <= h_mm <= Scene.h_max_mm = {scene.h_max_mm}")
    return h


def _check_led(led_on: float | bool) -> float:
    level = float(led_on)
    if not (0.0 <= level <= 1.0):
        raise ValueError(f"led_on = {led_on}: expected a bool or an on-fraction in [0, 1]")
    return level


#: how many equiprobable values the sensor noise takes (one 16-bit integer per sample)
_NOISE_LEVELS = 1 << 16


@lru_cache(maxsize=8)
def _noise_levels(sigma: float) -> np.ndarray:
    """The sensor noise's values: ``sigma`` times the standard normal's quantiles at the midpoints
    of ``_NOISE_LEVELS`` bins of equal probability (float32)."""
    inv_cdf = statistics.NormalDist().inv_cdf
    return np.array([sigma * inv_cdf((k + 0.5) / _NOISE_LEVELS) for k in range(_NOISE_LEVELS)],
                    dtype=np.float32)


def _add_noise(img: np.ndarray, sigma: float, rng: np.random.Generator) -> None:
    """Add zero-mean Gaussian sensor noise of ``sigma`` grey levels to ``img`` (float32), in place.

    Each sample is one of the ``_NOISE_LEVELS`` equiprobable quantiles of the Gaussian (it reaches
    +-4.3 sigma, far beyond what a grey level of 0-255 resolves), picked by a uniform 16-bit
    integer: a third of the time of drawing normal deviates, most of a frame's rendering time.

    >>> img = np.zeros((200, 300), np.float32)
    >>> _add_noise(img, 3.0, np.random.default_rng(0))
    >>> round(float(img.mean()), 2), round(float(img.std()), 2)
    (0.0, 3.0)
    """
    img += _noise_levels(float(sigma)).take(rng.integers(0, _NOISE_LEVELS, img.shape, dtype=np.uint16))


def render_frame(h_mm: float, led_on: float | bool, scene: Scene, camera: CameraModel,
                 rng: np.random.Generator | None) -> np.ndarray:
    """One BGR side-view frame of the actuator with its apex ``h_mm`` above the baseline.

    ``led_on``: the LED's state or the fraction of the exposure it was on; ``rng`` the noise
    source (None only without noise).
    """
    h = _check_h(h_mm, scene)
    led = _check_led(led_on)
    if rng is None and scene.noise_sigma > 0:
        raise ValueError("render_frame: rng is required when scene.noise_sigma > 0")
    prep = _prepare(scene, camera)
    img = prep.static.copy()
    r0, r1, c0, c1 = prep.band
    cov = _coverage(_membrane_sd(h, prep.X, prep.Y, scene), prep.foot).astype(np.float32)
    gain = prep.gain if scene.membrane_shading == 0 else _shaded_gain(h, prep, scene)
    img[r0:r1, c0:c1] += _blur(cov[..., None] * gain, scene.blur_sigma_px)
    if led > 0:
        lr0, lr1, lc0, lc1 = prep.led_box
        img[lr0:lr1, lc0:lc1] += np.float32(led) * prep.led_delta
    if scene.noise_sigma > 0:
        _add_noise(img, scene.noise_sigma, rng)
    img += np.float32(0.5)
    np.clip(img, 0.0, 255.0, out=img)
    return img.astype(np.uint8)


def apex_px(h_mm: float, scene: Scene, camera: CameraModel) -> np.ndarray:
    """Ground truth: the distorted pixel coordinates ``(x, y)`` of the apex at ``h_mm``."""
    return camera.project([[0.0, _check_h(h_mm, scene)]])[0]


def _plane_rect_roi(camera: CameraModel, x0: float, x1: float, y0: float, y1: float) -> Roi:
    s = np.linspace(0.0, 1.0, 41)
    edge = np.concatenate([np.column_stack([x0 + (x1 - x0) * s, np.full_like(s, y0)]),
                           np.column_stack([x0 + (x1 - x0) * s, np.full_like(s, y1)]),
                           np.column_stack([np.full_like(s, x0), y0 + (y1 - y0) * s]),
                           np.column_stack([np.full_like(s, x1), y0 + (y1 - y0) * s])])
    px = camera.project(edge)
    u0 = int(max(math.floor(px[:, 0].min()), 0))
    v0 = int(max(math.floor(px[:, 1].min()), 0))
    u1 = int(min(math.ceil(px[:, 0].max()), camera.width - 1))
    v1 = int(min(math.ceil(px[:, 1].max()), camera.height - 1))
    if u1 <= u0 or v1 <= v0:
        raise ValueError(f"region {x0}..{x1} x {y0}..{y1} mm lies outside the image")
    return Roi(u0, v0, u1 - u0 + 1, v1 - v0 + 1)


def membrane_roi(scene: Scene, camera: CameraModel) -> Roi:
    """The ROI holding the membrane up to ``scene.h_max_mm``: 18 mm either side of the axis,
    from 1.5 mm below the undeformed membrane into the cover to 2.5 mm above ``h_max_mm``.

    >>> membrane_roi(Scene(), CameraModel())
    Roi(x=172, y=96, w=297, h=256)
    """
    low = -max(scene.membrane_offset_mm, 0.0) - 1.5
    return _plane_rect_roi(camera, -18.0, 18.0, low, scene.h_max_mm + 2.5)


def led_roi(scene: Scene, camera: CameraModel) -> Roi:
    """A square inside the LED disc (half its diameter across).

    >>> led_roi(Scene(), CameraModel())
    Roi(x=29, y=239, w=18, h=19)
    """
    lx, ly = scene.led_xy_mm
    q = 0.25 * scene.led_diameter_mm
    return _plane_rect_roi(camera, lx - q, lx + q, ly - q, ly + q)


def position_only(h_mm: Any, led_on: Any, scene: Scene, camera: CameraModel,
                  rng: np.random.Generator, noise_mm: float = 0.005) -> tuple[np.ndarray, np.ndarray]:
    """What tracking rendered frames would report (``h_mm``, ``led_level``), without rendering.

    Heights get Gaussian noise of ``noise_mm`` (about the tracker's error under the default
    noise, ``bench/vision.py``); the LED level goes from its noise-free off to on level linearly
    in the on-fraction.

    >>> rng = np.random.default_rng(0)
    >>> h, led = position_only([0.0, 10.0], [False, True], Scene(), CameraModel(), rng)
    >>> h.round(2).tolist(), led.round(0).tolist()
    ([0.0, 10.0], [84.0, 227.0])
    """
    h = np.atleast_1d(np.asarray(h_mm, dtype=np.float64))
    led = np.broadcast_to(np.atleast_1d(np.asarray(led_on, dtype=np.float64)), h.shape)
    for i, v in enumerate(h):
        _check_h(v, scene)
    if np.any((led < 0) | (led > 1)):
        raise ValueError("position_only: led_on must lie in [0, 1]")
    off, on = _prepare(scene, camera).led_levels
    return h + noise_mm * rng.standard_normal(h.shape), off + led * (on - off)


# ----------------------------------------------------------------------------- checkerboards
def checkerboard_views(intrinsics: Intrinsics, n: int, rng: np.random.Generator,
                       board: Board = Board(), distance_mm: tuple[float, float] = (80.0, 130.0),
                       tilt_deg: float = 40.0) -> list[tuple[np.ndarray, np.ndarray]]:
    """Random board poses ``(rvec, tvec)`` that keep the whole board inside the image: tilts
    uniform in ``+-tilt_deg``, a spin of ``+-20`` degrees, the centre in the middle 70 % of the
    image at ``distance_mm`` along the line of sight."""
    if n < 1:
        raise ValueError(f"checkerboard_views: n must be >= 1, got {n}")
    cols, rows = board.pattern
    s, m = board.square_mm, board.margin_mm
    centre = np.array([(cols - 1) * s / 2, (rows - 1) * s / 2, 0.0])
    corners = np.array([[-s - m, -s - m, 0], [cols * s + m, -s - m, 0],
                        [-s - m, rows * s + m, 0], [cols * s + m, rows * s + m, 0]], dtype=float)
    K, dist = intrinsics.matrix(), intrinsics.dist_array()
    views: list[tuple[np.ndarray, np.ndarray]] = []
    for _ in range(200 * n):
        ax, ay = np.radians(rng.uniform(-tilt_deg, tilt_deg, 2))
        az = math.radians(rng.uniform(-20, 20))
        rvec0 = np.array([ax, ay, 0.0])
        rot = cv2.Rodrigues(rvec0)[0] @ cv2.Rodrigues(np.array([0.0, 0.0, az]))[0]
        u = rng.uniform(0.15, 0.85) * intrinsics.width
        v = rng.uniform(0.15, 0.85) * intrinsics.height
        z = rng.uniform(*distance_mm)
        ray = np.array([(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy, 1.0])
        t = z * ray - rot @ centre
        rvec = cv2.Rodrigues(rot)[0].ravel()
        img, _ = cv2.projectPoints(corners, rvec, t, K, dist)
        img = img.reshape(-1, 2)
        if (img[:, 0].min() > 5 and img[:, 1].min() > 5 and img[:, 0].max() < intrinsics.width - 6
                and img[:, 1].max() < intrinsics.height - 6):
            views.append((rvec, t))
            if len(views) == n:
                return views
    raise ValueError(f"checkerboard_views: could not place {n} boards of {board.size_mm} mm in view; "
                     f"widen distance_mm")


def _board_image(intrinsics: Intrinsics, rot: np.ndarray, t: np.ndarray, board: Board,
                 background: float) -> np.ndarray:
    xn, yn = _rays(intrinsics)
    xy = rays_to_plane(xn, yn, rot, t)
    bu, bv = xy[..., 0], xy[..., 1]
    foot = np.sqrt(np.abs(np.gradient(bu, axis=1) * np.gradient(bv, axis=0)
                          - np.gradient(bu, axis=0) * np.gradient(bv, axis=1)))
    s = board.square_mm
    cols, rows = board.pattern

    def signed(c: np.ndarray) -> np.ndarray:
        k = np.round(c / s)
        parity = 1.0 - 2.0 * (np.mod(k, 2.0))            # (-1)^k
        return parity * np.clip((c - k * s) / foot, -0.5, 0.5) * 2.0

    # clamped into the outer squares so that the pattern's outline is drawn by `inside` alone
    cu = np.clip(bu, -0.75 * s, (cols - 0.25) * s)
    cv = np.clip(bv, -0.75 * s, (rows - 0.25) * s)
    checker = 0.5 - 0.5 * signed(cu) * signed(cv)         # square (i, j) black when i + j even
    inside = _coverage(_box_sd(bu, bv, -s, cols * s, -s, rows * s), foot)
    m = board.margin_mm
    paper = _coverage(_box_sd(bu, bv, -s - m, cols * s + m, -s - m, rows * s + m), foot)
    white, black = 225.0, 25.0
    value = white + (black - white) * (1.0 - checker) * inside
    return background + (value - background) * paper


def render_checkerboard(intrinsics: Intrinsics, pose: tuple[Any, Any], rng: np.random.Generator,
                        board: Board = Board(), noise_sigma: float = 2.0,
                        blur_sigma_px: float = 0.7) -> np.ndarray:
    """A grey checkerboard view (BGR ``uint8``); ``pose = (rvec, tvec)`` takes the inner
    corners' board coordinates (OpenCV's object points) to the camera frame."""
    rot = cv2.Rodrigues(np.asarray(pose[0], dtype=np.float64))[0]
    t = np.asarray(pose[1], dtype=np.float64).ravel()
    if t[2] <= 0:
        raise ValueError("render_checkerboard: the board must lie in front of the camera (tz > 0)")
    img = _board_image(intrinsics, rot, t, board, background=110.0).astype(np.float32)
    img = _blur(img, blur_sigma_px)
    if noise_sigma > 0:
        _add_noise(img, noise_sigma, rng)
    gray = np.clip(img + 0.5, 0, 255).astype(np.uint8)
    return cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)


def render_plane_board(camera: CameraModel, rng: np.random.Generator, board: Board = Board(),
                       centre_mm: tuple[float, float] = (0.0, 10.0), **kwargs: Any) -> np.ndarray:
    """A checkerboard in the membrane plane, rows horizontal, centred at ``centre_mm``: the image
    for :func:`softact.vision.calibrate.plane_from_checkerboard`."""
    rot, t = camera.pose()
    cols, rows = board.pattern
    s = board.square_mm
    # board (i, j) -> plane (X, Y) = (cx - w/2 + i s, cy + h/2 - j s): flip Y, keep X
    flip = np.diag([1.0, -1.0, -1.0])
    offset = np.array([centre_mm[0] - (cols - 1) * s / 2, centre_mm[1] + (rows - 1) * s / 2, 0.0])
    rot_b = rot @ flip
    t_b = rot @ offset + t
    return render_checkerboard(camera.intrinsics, (cv2.Rodrigues(rot_b)[0].ravel(), t_b), rng,
                               board, **kwargs)

