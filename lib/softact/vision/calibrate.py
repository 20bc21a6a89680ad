"""Camera calibration from checkerboard images and the pixel-to-millimetre scale of the membrane plane.

Seed 002 (Sec. 6.1.1) calibrates its camera with a checkerboard, undistorts the frames and
converts pixels to millimetres with a reference of known size: :func:`calibrate_camera`,
:class:`PlaneScale` (from a board in the plane or a known length in it) and the camera JSON file
(:func:`save_camera`, :func:`load_camera`). OpenCV's pinhole model and distortion
``(k1, k2, p1, p2, k3)``; ``pattern`` counts the *inner* corners as ``(columns, rows)``.

>>> cam = Intrinsics()                       # the workbook's default 640 x 480 camera
>>> plane = plane_from_reference(cam, (100.0, 400.0), (540.0, 400.0), length_mm=58.0)
>>> xy = plane.to_plane_mm(cam, [[100.0, 400.0], [540.0, 400.0]])
>>> round(float(np.hypot(*(xy[1] - xy[0]))), 6)
58.0
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from tqdm import tqdm

from softact.errors import DataError
from softact.files import check_kind, read_json, unusable, write_json

__all__ = ["Intrinsics", "Calibration", "PlaneScale", "CameraFile", "find_corners", "board_points",
           "calibrate_camera", "plane_from_checkerboard", "plane_from_reference", "reference_edges",
           "rays_to_plane", "distortion_difference_px", "save_camera", "load_camera",
           "camera_from_dict", "parse_pattern", "CAMERA_SCHEMA_VERSION"]

CAMERA_SCHEMA_VERSION = 1

#: point undistortion iterated to convergence (OpenCV's default: 5 fixed iterations)
_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-4)


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics (pixels), OpenCV distortion coefficients and image size of a camera.

    The defaults are the workbook's synthetic 640 x 480 camera with a moderate barrel distortion.
    """

    fx: float = 800.0
    fy: float = 800.0
    cx: float = 322.0
    cy: float = 238.5
    dist: tuple[float, ...] = (-0.12, 0.06, 0.0005, -0.0003, 0.0)
    width: int = 640
    height: int = 480

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "cx", "cy"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"Intrinsics.{name}: not finite ({value})")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"Intrinsics: focal lengths must be > 0, got fx={self.fx}, fy={self.fy}")
        if len(self.dist) not in (4, 5, 8, 12, 14) or not all(math.isfinite(d) for d in self.dist):
            raise ValueError(f"Intrinsics.dist: expected 4, 5, 8, 12 or 14 finite coefficients, "
                             f"got {self.dist}")
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"Intrinsics: image size must be positive, got {self.width}x{self.height}")

    def matrix(self) -> np.ndarray:
        """The 3 x 3 camera matrix ``K``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def dist_array(self) -> np.ndarray:
        """The distortion coefficients as a float64 array."""
        return np.asarray(self.dist, dtype=np.float64)

    def normalize(self, points_px: Any) -> np.ndarray:
        """Undistorted normalised coordinates ``(x/z, y/z)`` of distorted pixel points, (N, 2)."""
        pts = _points(points_px, "points_px")
        out = cv2.undistortPoints(pts.reshape(-1, 1, 2), self.matrix(), self.dist_array(),
                                  criteria=_UNDISTORT_CRITERIA)
        return out.reshape(-1, 2)

    def undistort_image(self, image: np.ndarray) -> np.ndarray:
        """The undistorted image, same size and camera matrix (``cv2.undistort``)."""
        if image.shape[:2] != (self.height, self.width):
            raise ValueError(f"undistort_image: image is {image.shape[1]}x{image.shape[0]}, "
                             f"camera is {self.width}x{self.height}")
        return cv2.undistort(image, self.matrix(), self.dist_array())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping."""
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy,
                "dist": list(self.dist), "width": self.width, "height": self.height}


@dataclass(frozen=True)
class Calibration:
    """Result of :func:`calibrate_camera`: the camera, the reprojection RMS over all used images
    and of each (pixels), the images ``skipped`` and why, OpenCV's 1-sigma ``std`` of ``fx, fy,
    cx, cy, k1, k2, p1, p2, k3``, the box ``(x0, y0, x1, y1)`` around all corners (where the
    distortion is measured) and the board's ``poses`` ``(rvec, tvec)`` in the used images."""

    intrinsics: Intrinsics
    rms_px: float
    per_image_rms_px: tuple[tuple[str, float], ...]
    skipped: tuple[tuple[str, str], ...]
    pattern: tuple[int, int]
    square_mm: float
    std: dict[str, float] = field(default_factory=dict)
    corner_box_px: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    poses: tuple[tuple[tuple[float, ...], tuple[float, ...]], ...] = ()

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary (everything but the poses)."""
        return {"rms_px": self.rms_px,
                "per_image_rms_px": {name: rms for name, rms in self.per_image_rms_px},
                "skipped": {name: why for name, why in self.skipped},
                "pattern": list(self.pattern), "square_mm": self.square_mm, "std": dict(self.std),
                "corner_box_px": list(self.corner_box_px)}


@dataclass(frozen=True)
class PlaneScale:
    """Pose of the membrane plane in the camera frame: how pixels map to millimetres in it.

    ``rvec, tvec`` take plane points ``(X, Y, 0)`` (mm, arbitrary axes) to the camera frame;
    ``method`` is ``checkerboard`` (a board in the plane), ``reference`` (a known length,
    fronto-parallel view) or ``model``; ``rel_uncertainty`` the scale's relative 1-sigma
    uncertainty; ``baseline_mm`` the undeformed apex in the plane, when calibrated
    (``--plane-baseline-mm``), with its 1-sigma ``baseline_tol_mm``.
    """

    rvec: tuple[float, float, float]
    tvec: tuple[float, float, float]
    method: str
    rel_uncertainty: float
    source: str = ""
    baseline_mm: tuple[float, float] | None = None
    baseline_tol_mm: float = 0.0

    def __post_init__(self) -> None:
        if self.method not in ("checkerboard", "reference", "model"):
            raise ValueError(f"PlaneScale.method: unknown method {self.method!r}")
        if len(self.rvec) != 3 or len(self.tvec) != 3:
            raise ValueError("PlaneScale: rvec and tvec need 3 components each")
        if not all(math.isfinite(v) for v in (*self.rvec, *self.tvec, self.rel_uncertainty)):
            raise ValueError("PlaneScale: rvec, tvec and rel_uncertainty must be finite")
        if self.baseline_mm is not None and (len(self.baseline_mm) != 2 or not all(
                math.isfinite(v) for v in self.baseline_mm)):
            raise ValueError(f"PlaneScale.baseline_mm: expected two finite numbers, got "
                             f"{self.baseline_mm}")
        if not (math.isfinite(self.baseline_tol_mm) and self.baseline_tol_mm >= 0):
            raise ValueError(f"PlaneScale.baseline_tol_mm must be >= 0, got {self.baseline_tol_mm}")

    def rotation(self) -> np.ndarray:
        """The 3 x 3 rotation plane -> camera."""
        return cv2.Rodrigues(np.asarray(self.rvec, dtype=np.float64))[0]

    def to_plane_mm(self, intrinsics: Intrinsics, points_px: Any) -> np.ndarray:
        """Distorted pixel points -> plane coordinates ``(X, Y)`` in mm, (N, 2); NaN where a
        ray is parallel to the plane."""
        xy = intrinsics.normalize(points_px)
        return rays_to_plane(xy[:, 0], xy[:, 1], self.rotation(), np.asarray(self.tvec, float))

    def to_px(self, intrinsics: Intrinsics, points_mm: Any) -> np.ndarray:
        """Plane points ``(X, Y)`` in mm -> distorted pixel coordinates, shape (N, 2).

        >>> cam = Intrinsics(dist=(0.0, 0.0, 0.0, 0.0, 0.0))
        >>> plane = plane_from_reference(cam, (100, 300), (500, 300), 50.0)
        >>> xy = plane.to_plane_mm(cam, [[320.0, 250.0]])
        >>> plane.to_px(cam, xy).round(6).tolist()
        [[320.0, 250.0]]
        """
        pts = _points(points_mm, "points_mm")
        obj = np.column_stack([pts, np.zeros(len(pts))])
        img, _ = cv2.projectPoints(obj, np.asarray(self.rvec, float), np.asarray(self.tvec, float),
                                   intrinsics.matrix(), intrinsics.dist_array())
        return img.reshape(-1, 2)

    def up_at(self, intrinsics: Intrinsics, at_px: Any) -> tuple[np.ndarray, np.ndarray]:
        """The plane point (mm) of the pixel ``at_px`` and the unit plane direction of one pixel
        up there: the direction heights are measured along."""
        p = np.asarray(at_px, dtype=float)
        xy = self.to_plane_mm(intrinsics, np.vstack([p, p - (0.0, 1.0)]))
        up = xy[1] - xy[0]
        return xy[0], up / np.hypot(*up)

    def baseline_px(self, intrinsics: Intrinsics) -> np.ndarray | None:
        """:attr:`baseline_mm` projected into the (distorted) image, or None."""
        return None if self.baseline_mm is None else self.to_px(intrinsics, [self.baseline_mm])[0]

    def px_per_mm(self, intrinsics: Intrinsics) -> float:
        """Mean image length (undistorted pixels) of 1 mm at the plane origin."""
        pts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        img, _ = cv2.projectPoints(pts, np.asarray(self.rvec, float), np.asarray(self.tvec, float),
                                   intrinsics.matrix(), None)
        img = img.reshape(-1, 2)
        return float(0.5 * (np.hypot(*(img[1] - img[0])) + np.hypot(*(img[2] - img[0]))))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping."""
        out = {"rvec": list(self.rvec), "tvec": list(self.tvec), "method": self.method,
               "rel_uncertainty": self.rel_uncertainty, "source": self.source}
        if self.baseline_mm is not None:
            out.update(baseline_mm=list(self.baseline_mm), baseline_tol_mm=self.baseline_tol_mm)
        return out


@dataclass(frozen=True)
class CameraFile:
    """Contents of a camera JSON file (:func:`load_camera`)."""

    intrinsics: Intrinsics
    calibration: dict[str, Any] | None = None
    plane: PlaneScale | None = None


# ----------------------------------------------------------------------------- helpers
def _points(points: Any, name: str) -> np.ndarray:
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim == 1 and arr.size == 2:
        arr = arr.reshape(1, 2)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name}: expected points of shape (N, 2), got {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr).all(axis=1))
    if bad.size:
        raise ValueError(f"{name}: point {int(bad[0])} is not finite ({arr[bad[0]].tolist()})")
    return np.ascontiguousarray(arr)


def rays_to_plane(xn: np.ndarray, yn: np.ndarray, rotation: np.ndarray,
                  tvec: np.ndarray) -> np.ndarray:
    """Intersect camera rays ``(xn, yn, 1)`` with the plane ``R (X, Y, 0) + t``; (..., 2) in mm.

    >>> import numpy as np
    >>> R = np.diag([1.0, -1.0, -1.0])          # plane facing the camera, Y up
    >>> rays_to_plane(np.array([0.1]), np.array([-0.2]), R, np.array([0.0, 0.0, 100.0])).tolist()
    [[10.0, 20.0]]
    """
    normal = rotation[:, 2]
    denom = normal[0] * xn + normal[1] * yn + normal[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = float(normal @ tvec) / denom
    s = np.where(np.abs(denom) > 1e-12, s, np.nan)
    px, py, pz = s * xn - tvec[0], s * yn - tvec[1], s - tvec[2]
    return np.stack([rotation[0, 0] * px + rotation[1, 0] * py + rotation[2, 0] * pz,
                     rotation[0, 1] * px + rotation[1, 1] * py + rotation[2, 1] * pz], axis=-1)


def parse_pattern(text: str) -> tuple[int, int]:
    """``"9x6"`` -> ``(9, 6)`` inner corners (columns, rows)."""
    parts = text.lower().replace("*", "x").split("x")
    try:
        cols, rows = (int(p) for p in parts)
    except ValueError:
        raise ValueError(f"pattern {text!r}: expected COLUMNSxROWS of inner corners, e.g. 9x6") from None
    if cols < 2 or rows < 2:
        raise ValueError(f"pattern {text!r}: need at least 2 x 2 inner corners")
    return cols, rows


def board_points(pattern: tuple[int, int], square_mm: float) -> np.ndarray:
    """Corner coordinates ``(i * s, j * s, 0)`` in OpenCV's row-major order, shape (N, 3).

    >>> board_points((3, 2), 5.0)[:4].tolist()
    [[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 5.0, 0.0]]
    """
    cols, rows = pattern
    if not square_mm > 0:
        raise ValueError(f"square_mm must be > 0, got {square_mm}")
    jj, ii = np.mgrid[0:rows, 0:cols]
    return np.column_stack([ii.ravel() * square_mm, jj.ravel() * square_mm,
                            np.zeros(cols * rows)]).astype(np.float64)


def _gray(image: np.ndarray) -> np.ndarray:
    if image.ndim == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.ndim == 2:
        return image
    raise ValueError(f"expected a grey or BGR image, got shape {image.shape}")


def find_corners(image: np.ndarray, pattern: tuple[int, int]) -> np.ndarray | None:
    """Checkerboard inner corners, (N, 2), or None: ``findChessboardCorners`` (adaptive
    threshold, normalised image), then ``cornerSubPix`` in an 11 x 11 window."""
    gray = _gray(image)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(gray, tuple(pattern), flags=flags)
    if not found:
        return None
    corners = cv2.cornerSubPix(gray, corners.astype(np.float32), (5, 5), (-1, -1), _SUBPIX_CRITERIA)
    return corners.reshape(-1, 2).astype(np.float64)


def _load_image(item: Any) -> np.ndarray | None:
    if isinstance(item, np.ndarray):
        return item
    return cv2.imread(str(item), cv2.IMREAD_COLOR) if Path(item).is_file() else None


def _board_corners(images: Sequence[Any], labels: list[str], pattern: tuple[int, int],
                   progress: bool) -> tuple[list, list[str], list[tuple[str, str]], tuple | None]:
    """Corners of every usable image, the labels used, the skipped ones and why, image size."""
    cols, rows = pattern
    size: tuple[int, int] | None = None
    img_list, used = [], []
    skipped: list[tuple[str, str]] = []
    for item, label in tqdm(list(zip(images, labels)), desc="corners", disable=not progress):
        image = _load_image(item)
        if image is None or image.size == 0:
            missing = not isinstance(item, np.ndarray) and not Path(item).exists()
            skipped.append((label, "missing (no such file)" if missing else "unreadable"))
            continue
        hw = (image.shape[1], image.shape[0])
        if size is None:
            size = hw
        elif hw != size:
            skipped.append((label, f"size {hw[0]}x{hw[1]} differs from {size[0]}x{size[1]}"))
            continue
        corners = find_corners(image, (cols, rows))
        if corners is None:
            skipped.append((label, f"{cols}x{rows} checkerboard not found"))
            continue
        img_list.append(corners.astype(np.float32).reshape(-1, 1, 2))
        used.append(label)
    return img_list, used, skipped, size


def calibrate_camera(images: Sequence[Any], pattern: tuple[int, int] = (9, 6),
                     square_mm: float = 5.0, names: Sequence[str] | None = None,
                     k3: bool = False, progress: bool = False) -> Calibration:
    """Calibrate a camera from checkerboard views (image files or BGR/grey arrays of one size).

    ``k3`` stays 0 unless ``k3=True`` (as in MATLAB's Camera Calibrator, which seed 002 used): a
    board that fits whole in the image never reaches the corners, where a free ``k3`` fits noise
    (``bench/vision.py``). ``names`` labels arrays (default: the file name, or ``image<i>``).
    Fewer than 3 images showing the board is a ``DataError`` listing every skipped image.

    >>> from softact.vision import render
    >>> rng, cam = np.random.default_rng(0), Intrinsics()
    >>> cal = calibrate_camera([render.render_checkerboard(cam, p, rng)
    ...                         for p in render.checkerboard_views(cam, 8, rng)])
    >>> abs(cal.intrinsics.fx / cam.fx - 1) < 0.005, cal.rms_px < 0.2
    (True, True)
    """
    cols, rows = (int(v) for v in pattern)
    objp = board_points((cols, rows), square_mm).astype(np.float32)
    labels = list(names) if names is not None else [
        Path(im).name if not isinstance(im, np.ndarray) else f"image{i}" for i, im in enumerate(images)]
    if len(labels) != len(images):
        raise ValueError(f"names: {len(labels)} labels for {len(images)} images")
    img_list, used, skipped, size = _board_corners(images, labels, (cols, rows), progress)
    obj_list = [objp] * len(img_list)
    if len(used) < 3 or size is None:
        why = "; ".join(f"{n}: {r}" for n, r in skipped)
        found = f"found it in {len(used)} of {len(labels)}" if labels else "no images given"
        raise DataError(f"calibration needs the {cols}x{rows} board (inner corners) in at least 3 "
                        f"images, {found}" + (f" ({why})" if why else ""))
    flags = 0 if k3 else cv2.CALIB_FIX_K3
    out = cv2.calibrateCameraExtended(obj_list, img_list, size, None, None, flags=flags)
    rms, K, dist, rvecs, tvecs, std_in, _std_ex, per_view = out
    dist = dist.ravel()[:5]
    intr = Intrinsics(fx=float(K[0, 0]), fy=float(K[1, 1]), cx=float(K[0, 2]), cy=float(K[1, 2]),
                      dist=tuple(float(d) for d in dist), width=size[0], height=size[1])
    std = {n: float(s) for n, s in zip(("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"),
                                       np.asarray(std_in).ravel())}
    every = np.concatenate(img_list).reshape(-1, 2)
    box = (*map(float, every.min(axis=0)), *map(float, every.max(axis=0)))
    return Calibration(
        intrinsics=intr, rms_px=float(rms),
        per_image_rms_px=tuple((n, float(e)) for n, e in zip(used, np.asarray(per_view).ravel())),
        skipped=tuple(skipped), pattern=(cols, rows), square_mm=float(square_mm), std=std,
        corner_box_px=box, poses=tuple((tuple(map(float, r.ravel())), tuple(map(float, t.ravel())))
                    for r, t in zip(rvecs, tvecs)))


def plane_from_checkerboard(image: np.ndarray, intrinsics: Intrinsics, pattern: tuple[int, int],
                            square_mm: float, source: str = "") -> PlaneScale:
    """Pose of a checkerboard lying in the membrane plane (``solvePnP``, planar IPPE).

    The relative uncertainty is the pose covariance ``rms^2 (J^T J)^-1`` propagated to the
    plane's distance (the intrinsics taken as exact). ValueError if the board is not found.
    """
    corners = find_corners(image, pattern)
    if corners is None:
        raise ValueError(f"{source or 'plane image'}: {pattern[0]}x{pattern[1]} checkerboard not found")
    obj = board_points(pattern, square_mm)
    K, dist = intrinsics.matrix(), intrinsics.dist_array()
    ok, rvec, tvec = cv2.solvePnP(obj, corners, K, dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        raise ValueError(f"{source or 'plane image'}: solvePnP failed")
    rvec, tvec = cv2.solvePnPRefineLM(obj, corners, K, dist, rvec, tvec)
    proj, jac = cv2.projectPoints(obj, rvec, tvec, K, dist)
    resid = proj.reshape(-1, 2) - corners
    dof = max(resid.size - 6, 1)
    sigma2 = float((resid ** 2).sum() / dof)
    J = jac[:, :6]
    cov = sigma2 * np.linalg.pinv(J.T @ J)
    t = tvec.ravel()
    u = t / np.linalg.norm(t)
    rel = float(math.sqrt(max(u @ cov[3:6, 3:6] @ u, 0.0)) / np.linalg.norm(t))
    return PlaneScale(rvec=tuple(map(float, rvec.ravel())), tvec=tuple(map(float, t)),
                      method="checkerboard", rel_uncertainty=rel, source=source)


def plane_from_reference(intrinsics: Intrinsics, p0_px: Any, p1_px: Any, length_mm: float,
                         length_tol_mm: float = 0.0, edge_sigma_px: float = 0.1,
                         source: str = "") -> PlaneScale:
    """Plane scale from two points ``length_mm`` apart in the membrane plane (fronto-parallel).

    The relative uncertainty combines the edge localisation (``edge_sigma_px`` per point) and
    the reference's tolerance ``length_tol_mm``.

    >>> cam = Intrinsics(dist=(0.0, 0.0, 0.0, 0.0, 0.0))
    >>> p = plane_from_reference(cam, (100, 300), (500, 300), 50.0, length_tol_mm=0.05)
    >>> round(p.px_per_mm(cam), 3), round(p.rel_uncertainty, 5)
    (8.0, 0.00106)
    """
    if not length_mm > 0:
        raise ValueError(f"length_mm must be > 0, got {length_mm}")
    xy = intrinsics.normalize(np.vstack([_points(p0_px, "p0_px"), _points(p1_px, "p1_px")]))
    dn = float(np.hypot(*(xy[1] - xy[0])))
    if dn <= 0:
        raise ValueError("plane_from_reference: the two points coincide")
    z = length_mm / dn
    span_px = dn * 0.5 * (intrinsics.fx + intrinsics.fy)
    rel = math.hypot(math.sqrt(2.0) * edge_sigma_px / span_px, length_tol_mm / length_mm)
    return PlaneScale(rvec=(math.pi, 0.0, 0.0), tvec=(0.0, 0.0, z), method="reference",
                      rel_uncertainty=rel, source=source or f"reference {length_mm:g} mm")


def reference_edges(image: np.ndarray, rows: tuple[int, int],
                    cols: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel ``(x, y)`` of the left and right edge of an object in one row band.

    The band ``image[rows[0]:rows[1], cols[0]:cols[1]]`` is averaged down the rows; each edge is
    first found at the midpoint of the object (middle third) and background (outer tenths)
    levels, then refined by the area of the step between its own levels 7-13 pixels either side,
    as in :func:`softact.vision.apex.find_apex`. On the actuator's cover (58 mm in seed 000) it
    gives the two points of :func:`plane_from_reference`; ``y`` is the band's middle row.
    """
    gray = _gray(image).astype(np.float64)
    r0, r1 = rows
    c0, c1 = cols
    if not (0 <= r0 < r1 <= gray.shape[0] and 0 <= c0 < c1 <= gray.shape[1]):
        raise ValueError(f"reference_edges: band rows {rows}, cols {cols} outside the "
                         f"{gray.shape[1]}x{gray.shape[0]} image")
    prof = gray[r0:r1, c0:c1].mean(axis=0)
    n = prof.size
    if n < 40:
        raise ValueError("reference_edges: band narrower than 40 pixels")
    tenth, third = max(n // 10, 2), n // 3
    bg = float(np.median(np.r_[prof[:tenth], prof[-tenth:]]))
    obj = float(np.median(prof[third:2 * third]))
    if abs(bg - obj) < 10:
        raise ValueError(f"reference_edges: low contrast between object ({obj:.0f}) and "
                         f"background ({bg:.0f})")
    inside = (prof < 0.5 * (bg + obj)) if obj < bg else (prof > 0.5 * (bg + obj))
    idx = np.flatnonzero(inside)
    if idx.size == 0 or idx[0] < 13 or idx[-1] > n - 14:
        raise ValueError("reference_edges: an edge lies within 13 pixels of the band's ends; "
                         "widen cols")
    i, j = int(idx[0]), int(idx[-1])

    def cover(window: np.ndarray, out: np.ndarray, ins: np.ndarray) -> float:
        b, o = float(np.median(out)), float(np.median(ins))
        return float(np.clip((window - b) / (o - b), 0.0, 1.0).sum())

    # left edge: object on pixels >= e, window i-6 .. i+5
    left = i + 5.5 - cover(prof[i - 6:i + 6], prof[i - 13:i - 6], prof[i + 6:i + 13])
    # right edge: object on pixels <= e, window j-5 .. j+6
    right = j - 5.5 + cover(prof[j - 5:j + 7], prof[j + 7:j + 14], prof[j - 12:j - 5])
    y = 0.5 * (r0 + r1 - 1)
    return np.array([c0 + left, y]), np.array([c0 + right, y])


def distortion_difference_px(a: Intrinsics, b: Intrinsics, step_px: int = 4,
                             region: tuple[float, float, float, float] | None = None) -> float:
    """Largest difference, in pixels, between two cameras' distortion over ``a``'s image.

    Points covering ``a``'s image (or ``region = (x0, y0, x1, y1)``) are distorted with each
    camera's coefficients at ``a``'s focal lengths: the mapping's error, which the workbook
    states, where the coefficients themselves are correlated (``k1`` against ``k2``).
    """
    x0, y0, x1, y1 = region if region is not None else (0, 0, a.width - 1, a.height - 1)
    u, v = np.meshgrid(np.arange(x0, x1 + 1e-9, step_px, dtype=float),
                       np.arange(y0, y1 + 1e-9, step_px, dtype=float))
    pix = np.column_stack([u.ravel(), v.ravel()])
    xy = a.normalize(pix)
    pts = np.column_stack([xy, np.ones(len(xy))])
    K = np.array([[a.fx, 0.0, 0.0], [0.0, a.fy, 0.0], [0.0, 0.0, 1.0]])
    zero = np.zeros(3)
    da, _ = cv2.projectPoints(pts, zero, zero, K, a.dist_array())
    db, _ = cv2.projectPoints(pts, zero, zero, K, b.dist_array())
    return float(np.hypot(*(da - db).reshape(-1, 2).T).max())


# ----------------------------------------------------------------------------- JSON
def save_camera(path: str | Path, intrinsics: Intrinsics, calibration: Calibration | None = None,
                plane: PlaneScale | None = None) -> Path:
    """Write a camera JSON file (``schema_version`` 1, ``kind: softact.camera``).

    >>> import tempfile, pathlib
    >>> p = save_camera(pathlib.Path(tempfile.mkdtemp()) / "camera.json", Intrinsics())
    >>> load_camera(p).intrinsics == Intrinsics()
    True
    """
    doc = {"schema_version": CAMERA_SCHEMA_VERSION, "kind": "softact.camera",
           "intrinsics": intrinsics.to_dict(),
           "calibration": calibration.summary() if calibration is not None else None,
           "plane": plane.to_dict() if plane is not None else None}
    return write_json(path, doc)


def _finite(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)


def _num(doc: dict, key: str, where: str, path: Path) -> float:
    if key not in doc:
        raise DataError(f"{path}: {where}: missing key {key!r}")
    if not _finite(doc[key]):
        raise DataError(f"{path}: {where}.{key}: expected a finite number, got {doc[key]!r}")
    return float(doc[key])


def _vector(doc: dict, key: str, where: str, path: Path, lengths: tuple[int, ...]) -> tuple[float, ...]:
    value = doc.get(key)
    if not isinstance(value, list) or len(value) not in lengths:
        raise DataError(f"{path}: {where}.{key}: expected a list of {' or '.join(map(str, lengths))} "
                         f"numbers, got {value!r}")
    for i, v in enumerate(value):
        if not _finite(v):
            raise DataError(f"{path}: {where}.{key}[{i}]: expected a finite number, got {v!r}")
    return tuple(float(v) for v in value)


def load_camera(path: str | Path) -> CameraFile:
    """Read and validate a camera JSON file (``DataError`` naming the file, the key, the reason)."""
    path = Path(path)
    doc = check_kind(read_json(path, "camera file"), path, "softact.camera", CAMERA_SCHEMA_VERSION)
    return camera_from_dict(doc, path)


def camera_from_dict(doc: dict, path: str | Path = "camera") -> CameraFile:
    """Validate the ``intrinsics``, ``calibration`` and ``plane`` of a camera mapping."""
    intr = doc.get("intrinsics")
    if not isinstance(intr, dict):
        raise DataError(f"{path}: intrinsics: missing or not an object")
    keys = ("fx", "fy", "cx", "cy", "width", "height")
    vals = {k: _num(intr, k, "intrinsics", path) for k in keys}
    for k in ("width", "height"):
        if vals[k] != int(vals[k]) or vals[k] <= 0:
            raise DataError(f"{path}: intrinsics.{k}: expected a positive integer, got {intr[k]!r}")
    if vals["fx"] <= 0 or vals["fy"] <= 0:
        raise DataError(f"{path}: intrinsics: focal lengths must be > 0")
    dist = _vector(intr, "dist", "intrinsics", path, (4, 5, 8, 12, 14))
    found = unusable([vals[k] for k in keys] + list(dist))
    if found:
        key = [*keys, *(f"dist[{i}]" for i in range(len(dist)))][found[0]]
        raise DataError(f"{path}: intrinsics.{key}: {found[1]}")
    try:
        intrinsics = Intrinsics(fx=vals["fx"], fy=vals["fy"], cx=vals["cx"], cy=vals["cy"],
                                dist=dist, width=int(vals["width"]), height=int(vals["height"]))
    except ValueError as exc:
        raise DataError(f"{path}: {exc}") from None
    cal = doc.get("calibration")
    if cal is not None and not isinstance(cal, dict):
        raise DataError(f"{path}: calibration: expected an object or null")
    plane = None
    pl = doc.get("plane")
    if pl is not None:
        if not isinstance(pl, dict):
            raise DataError(f"{path}: plane: expected an object or null")
        method = pl.get("method")
        if method not in ("checkerboard", "reference", "model"):
            raise DataError(f"{path}: plane.method: unknown method {method!r}")
        base = (_vector(pl, "baseline_mm", "plane", path, (2,))
                if pl.get("baseline_mm") is not None else None)
        tol = _num(pl, "baseline_tol_mm", "plane", path) if "baseline_tol_mm" in pl else 0.0
        if tol < 0:
            raise DataError(f"{path}: plane.baseline_tol_mm: expected >= 0, got {tol}")
        try:
            plane = PlaneScale(rvec=_vector(pl, "rvec", "plane", path, (3,)),  # type: ignore[arg-type]
                               tvec=_vector(pl, "tvec", "plane", path, (3,)),  # type: ignore[arg-type]
                               method=method,
                               rel_uncertainty=_num(pl, "rel_uncertainty", "plane", path),
                               source=str(pl.get("source", "")),
                               baseline_mm=base, baseline_tol_mm=tol)  # type: ignore[arg-type]
            with np.errstate(all="ignore"):
                scale = plane.px_per_mm(intrinsics)
        except (ValueError, cv2.error) as exc:
            raise DataError(f"{path}: plane: {' '.join(str(exc).split())}") from None
        if not (math.isfinite(scale) and scale > 0):
            raise DataError(f"{path}: plane: its pixel-to-mm scale is not a finite positive "
                            f"number ({scale})")
    return CameraFile(intrinsics=intrinsics, calibration=cal, plane=plane)
