"""Tracking: a video or a folder of frames -> a position log ``t_s, h_mm, quality, led_level``.

Every frame gives one row, written as it is produced: the apex height in mm above the baseline,
its quality flag and the LED region's brightness; timestamps are per frame (a video's own, a
folder's ``timestamps.csv``, or the number in each file name over ``fps``), so dropped frames
stay visible. :class:`Tracker` first looks at ``baseline_frames`` frames to check the arguments,
find the clamp edge, decide the segmentation and measure the baseline. A JSON sidecar records
the choices made and why, the flag counts and the settings (:func:`load_settings`).

>>> import numpy as np
>>> from softact.vision import render
>>> scene, cam = render.Scene(), render.CameraModel()
>>> rng = np.random.default_rng(0)
>>> frames = [Frame(i, i / 30, render.render_frame(h, i == 3, scene, cam, rng), f"f{i}")
...           for i, h in enumerate([0, 0, 0, 5, 10])]
>>> cfg = TrackConfig(render.membrane_roi(scene, cam), cam.intrinsics, cam.plane_scale(),
...                   led_roi=render.led_roi(scene, cam), baseline_frames=3)
>>> res = track_frames(frames, cfg)
>>> (res.table["h_mm"].round(1) + 0.0).tolist(), res.table["quality"].tolist()[-1], res.baseline.source
([0.0, 0.0, 0.0, 5.0, 10.0], 'ok', 'frames')
"""

from __future__ import annotations

import csv
import itertools
import math
import re
from collections.abc import Iterable, Iterator
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
from tqdm import tqdm

from softact.errors import DataError
from softact.files import check_kind, read_json, write_json
from softact.vision.apex import (MEASURED, QUALITIES, Apex, Baseline, Roi, find_apex, floor_rows,
                                 top_sagitta_px)
from softact.vision.baseline import ClampEdge, choose_baseline, find_clamp_edge, frames_baseline
from softact.vision.calibrate import Intrinsics, PlaneScale, camera_from_dict
from softact.vision.led import led_level
from softact.vision.segment import (METHODS, Segmentation, difference, from_colour, learn,
                                    parse_colour)

__all__ = ["Frame", "FrameSource", "TrackConfig", "Tracker", "TrackSetup", "TrackResult", "Row",
           "track_frames", "read_track", "read_timestamps", "format_row", "sidecar", "settings_of",
           "save_settings", "load_settings", "COLUMNS", "IMAGE_SUFFIXES", "TRACK_SCHEMA_VERSION",
           "SETTINGS_SCHEMA_VERSION"]

#: Version of a tracked CSV's sidecar (``softact.track``).
TRACK_SCHEMA_VERSION = 1
#: Version of a tracking settings file (``softact.track_settings``).
SETTINGS_SCHEMA_VERSION = 1
#: columns of a tracked CSV
COLUMNS = ("t_s", "h_mm", "quality", "led_level", "frame")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


@dataclass(frozen=True)
class Frame:
    """One frame: its index in the source, timestamp, image (None if unreadable) and name."""

    index: int
    t_s: float
    image: np.ndarray | None
    name: str


def read_timestamps(path: str | Path, key: str) -> dict[Any, float]:
    """Read a timestamps CSV with columns ``key`` (``file`` or ``frame``) and increasing ``t_s``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: timestamps file not found")
    out: dict[Any, float] = {}
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        header = reader.fieldnames or []
        for col in (key, "t_s"):
            if col not in header:
                raise ValueError(f"{path}: missing column {col!r} (header {header})")
        last = -math.inf
        for row_no, row in enumerate(reader, start=2):
            try:
                t = float(row["t_s"])
            except (TypeError, ValueError):
                raise ValueError(f"{path}: row {row_no}, column t_s: not a number "
                                 f"({row['t_s']!r})") from None
            if not math.isfinite(t) or t <= last:
                raise ValueError(f"{path}: row {row_no}, column t_s: {t} is not finite or not "
                                 f"increasing")
            last = t
            name: Any = row[key]
            if key == "frame":
                try:
                    name = int(name)
                except (TypeError, ValueError):
                    raise ValueError(f"{path}: row {row_no}, column frame: not an integer "
                                     f"({row[key]!r})") from None
            out[name] = t
    if not out:
        raise ValueError(f"{path}: no rows")
    return out


def _natural_key(name: str) -> list[Any]:
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name)]


class FrameSource:
    """Frames of a video file or of a folder of images (:data:`IMAGE_SUFFIXES`, in natural name
    order), with per-frame timestamps (see the module notes; ``fps`` 30 is seed 000's camera)."""

    def __init__(self, path: str | Path, fps: float = 30.0, timestamps: str | Path | None = None):
        self.path = Path(path)
        if not self.path.exists():
            raise FileNotFoundError(f"{self.path}: no such video or folder")
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be > 0, got {fps}")
        self.fps = float(fps)
        self.kind = "folder" if self.path.is_dir() else "video"
        if self.kind == "folder":
            self.files = sorted((p for p in self.path.iterdir()
                                 if p.suffix.lower() in IMAGE_SUFFIXES), key=lambda p: _natural_key(p.name))
            if not self.files:
                raise ValueError(f"{self.path}: no images ({', '.join(IMAGE_SUFFIXES)}) in the folder")
            ts_path = Path(timestamps) if timestamps else self.path / "timestamps.csv"
            if ts_path.is_file() or timestamps:
                table = read_timestamps(ts_path, "file")
                missing = [p.name for p in self.files if p.name not in table]
                if missing:
                    raise ValueError(f"{ts_path}: no timestamp for {missing[0]} "
                                     f"({len(missing)} files missing)")
                self.times = [table[p.name] for p in self.files]
            else:
                self.times = []
                for p in self.files:
                    nums = re.findall(r"\d+", p.stem)
                    if not nums:
                        raise ValueError(f"{p}: no frame number in the name and no timestamps.csv; "
                                         f"give timestamps")
                    self.times.append(int(nums[-1]) / self.fps)
            self.count = len(self.files)
        else:
            cap = cv2.VideoCapture(str(self.path))
            ok = cap.isOpened()
            self.count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if ok else 0
            cap.release()
            if not ok:
                raise ValueError(f"{self.path}: OpenCV cannot open this video (unknown format, "
                                 f"missing codec or corrupt file)")
            self.video_times = read_timestamps(timestamps, "frame") if timestamps else None
            if self.video_times is not None:
                missing = [i for i in range(self.count) if i not in self.video_times]
                if missing:
                    raise ValueError(f"{timestamps}: no timestamp for video frame {missing[0]} "
                                     f"({len(missing)} of {self.count} frames missing)")

    def __len__(self) -> int:
        return self.count

    def __iter__(self) -> Iterator[Frame]:
        if self.kind == "folder":
            for i, (p, t) in enumerate(zip(self.files, self.times)):
                yield Frame(i, t, cv2.imread(str(p), cv2.IMREAD_COLOR), p.name)
            return
        cap = cv2.VideoCapture(str(self.path))
        try:
            for i in itertools.count():
                ok, image = cap.read()
                if not ok:
                    break
                if self.video_times is not None and i not in self.video_times:
                    raise ValueError(f"timestamps: no row for video frame {i}")
                t = (cap.get(cv2.CAP_PROP_POS_MSEC) / 1000.0 if self.video_times is None
                     else self.video_times[i])
                yield Frame(i, t, image, f"{self.path.name}#{i}")
        finally:
            cap.release()


@dataclass(frozen=True, eq=False)
class TrackConfig:
    """What :class:`Tracker` needs to turn frames into heights: the options of ``softact track``.

    ``roi`` holds the membrane (with the rigid body's top edge across its lower part, the clamp
    edge is used); ``led_roi`` the LED (``led_level`` NaN without it); ``baseline`` is
    ``--baseline-px``; ``baseline_frames`` the frames looked at first, ``setup_max_frames`` those
    looked at to learn the look if they do not show it; ``reference`` a frame of the undeformed
    membrane (``--segment difference``); ``clamp_offset_mm`` the undeformed membrane's top above
    the clamp edge (None: 0, checked); ``baseline_spread_px`` and ``flat_tol_px`` the largest
    spread of the first frames' apex rows and bulge of their top for a first-frames baseline.
    """

    roi: Roi
    intrinsics: Intrinsics
    plane: PlaneScale
    led_roi: Roi | None = None
    baseline: Baseline | None = None
    baseline_frames: int = 15
    colour: str | None = None
    segment: str = "auto"
    reference: np.ndarray | None = None
    clamp_offset_mm: float | None = None
    baseline_spread_px: float = 0.5
    flat_tol_px: float = 0.3
    min_contrast: float = 20.0
    setup_max_frames: int = 300

    def __post_init__(self) -> None:
        if int(self.baseline_frames) != self.baseline_frames or self.baseline_frames < 1:
            raise ValueError(f"--baseline-frames must be an integer >= 1, got {self.baseline_frames}")
        if self.segment not in METHODS:
            raise ValueError(f"--segment {self.segment!r}: expected one of {', '.join(METHODS)}")
        if self.colour is not None:
            spec = parse_colour(self.colour)
            if self.segment in ("colour", "brightness") and spec.method != self.segment:
                raise ValueError(f"--colour {self.colour} is a {spec.method} look but --segment is "
                                 f"{self.segment}")
        if self.segment == "difference" and self.colour is not None:
            raise ValueError("--colour does not apply to --segment difference")
        for name in ("baseline_spread_px", "flat_tol_px", "min_contrast"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"--{name.replace('_', '-')} must be > 0, got {value}")
        if self.clamp_offset_mm is not None and not math.isfinite(self.clamp_offset_mm):
            raise ValueError(f"--clamp-offset-mm must be finite, got {self.clamp_offset_mm}")
        if self.setup_max_frames < self.baseline_frames:
            raise ValueError("setup_max_frames must be >= baseline_frames")

    def check_frame(self, image: np.ndarray) -> None:
        """Check the arguments against a frame of the source; ValueError naming the argument."""
        h, w = image.shape[:2]
        k = self.intrinsics
        if (w, h) != (k.width, k.height):
            raise ValueError(f"--camera: the camera file is for {k.width}x{k.height} frames, the "
                             f"source's are {w}x{h} (calibrate at the resolution you record)")
        for name, roi in (("--roi", self.roi), ("--led-roi", self.led_roi)):
            if roi is not None and not roi.fits(w, h):
                raise ValueError(f"{name} {roi} does not fit in the {w}x{h} frames (x + w <= {w}, "
                                 f"y + h <= {h})")
        if self.reference is not None and self.reference.shape[:2] != (h, w):
            raise ValueError(f"--reference is {self.reference.shape[1]}x{self.reference.shape[0]}, "
                             f"the source's frames are {w}x{h}")
        if self.roi.h < 20 or self.roi.w < 20:
            raise ValueError(f"--roi {self.roi} is too small (at least 20 x 20 pixels)")


@dataclass(frozen=True, eq=False)
class TrackSetup:
    """What the first frames decided: the look, the baseline, the floor and the scene check."""

    segmentation: Segmentation
    baseline: Baseline
    floor_px: float | None
    clamp: ClampEdge | str
    scene: "_SceneCheck"
    notes: tuple[str, ...] = ()
    floor_cols: np.ndarray | None = None

    def describe(self, config: TrackConfig) -> dict[str, Any]:
        b = self.baseline
        mm = b.uncertainty_px / config.plane.px_per_mm(config.intrinsics)
        return {"segmentation": self.segmentation.describe(),
                "baseline": {**asdict(b), "uncertainty_mm": None if not math.isfinite(mm) else mm,
                             "uncertainty_px": None if not math.isfinite(b.uncertainty_px)
                             else b.uncertainty_px},
                "clamp_edge": self.clamp.describe() if isinstance(self.clamp, ClampEdge)
                else {"not_used": self.clamp},
                "floor_px": self.floor_px, "notes": list(self.notes)}


@dataclass(frozen=True)
class TrackResult:
    """Tracked table (columns :data:`COLUMNS`), the baseline used and the quality counts."""

    table: pd.DataFrame
    baseline: Baseline | None
    counts: dict[str, int]
    setup: TrackSetup | None = None


class _Heights:
    """Pixel -> mm above the baseline, with the baseline's plane point and up vector cached."""

    def __init__(self, config: TrackConfig, baseline: Baseline):
        self.intr, self.plane = config.intrinsics, config.plane
        self.origin, self.up = self.plane.up_at(self.intr, (baseline.x_px, baseline.y_px))

    def __call__(self, apex: Apex) -> float:
        xy = self.plane.to_plane_mm(self.intr, [[apex.x_px, apex.y_px]])[0]
        return float((xy - self.origin) @ self.up)


class _SceneCheck:
    """Is the membrane's region seen, in a frame where nothing stands out (flat, or not seen)?

    Seen: the region above the floor looks like the first frames' median, still shows their
    noise (not a blank frame), and the clamp edge, if any, is still there.
    """

    def __init__(self, crops: list[np.ndarray], rows: int, clamp: ClampEdge | str, roi: Roi):
        small = [c[:rows:4, ::4].astype(np.float32) for c in crops]
        self.reference = np.median(np.stack(small), axis=0)
        self.rows, self.roi, self.clamp = rows, roi, clamp
        self.noise = float(np.median([self._noise(c[:rows]) for c in crops]))
        self.spread = float(np.median(np.abs(small[0] - self.reference)))

    @staticmethod
    def _noise(region: np.ndarray) -> float:
        grey = region[::2, ::2].mean(axis=2, dtype=np.float32)
        return 1.4826 * float(np.median(np.abs(np.diff(grey, axis=1)))) / math.sqrt(2.0)

    def seen(self, crop: np.ndarray) -> bool:
        small = crop[:self.rows:4, ::4].astype(np.float32)
        diff = float(np.median(np.abs(small - self.reference).max(axis=2)))
        if diff > max(20.0, 5.0 * self.noise + self.spread):
            return False
        if self.noise >= 0.5 and self._noise(crop[:self.rows]) < 0.3 * self.noise:
            return False
        if isinstance(self.clamp, ClampEdge):
            edge = find_clamp_edge([crop], self.roi, max_spread_px=math.inf)
            if isinstance(edge, str) or edge.contrast < 0.5 * self.clamp.contrast:
                return False
            return abs(edge.left_px[1] - self.clamp.left_px[1]) < 1.5
        return True


def _clamp_line(clamp: ClampEdge, config: TrackConfig, s: np.ndarray) -> np.ndarray:
    """Image points of the clamp edge (a straight line in the plane) at fractions ``s`` from its
    left to its right end."""
    xy = config.plane.to_plane_mm(config.intrinsics, [clamp.left_px, clamp.right_px])
    return config.plane.to_px(config.intrinsics, xy[0] + s[:, None] * (xy[1] - xy[0]))


def _floor_cols(clamp: ClampEdge, config: TrackConfig) -> np.ndarray:
    """The clamp edge's row in every ROI column, ROI rows."""
    line = _clamp_line(clamp, config, np.linspace(-0.5, 1.5, 201))
    order = np.argsort(line[:, 0])
    cols = config.roi.x + np.arange(config.roi.w)
    return np.interp(cols, line[order, 0], line[order, 1]) - config.roi.y


def _floor_of(clamp: ClampEdge, config: TrackConfig) -> float:
    """Highest row of the clamp edge across the ROI."""
    line = _clamp_line(clamp, config, np.linspace(-0.2, 1.2, 29))
    inside = (line[:, 0] >= config.roi.x) & (line[:, 0] <= config.roi.x + config.roi.w - 1)
    return float(line[inside, 1].min() if inside.any() else min(clamp.left_px[1], clamp.right_px[1]))


def _shifted(apex: Apex, roi: Roi) -> Apex:
    return replace(apex, x_px=apex.x_px + roi.x, y_px=apex.y_px + roi.y,
                   y_whole_px=apex.y_whole_px + roi.y) if apex.ok else apex


#: a tracked row: t_s, h_mm, quality, led_level, frame
Row = tuple[float, float, str, float, int]


class Tracker:
    """Frames in, rows out: the setup on the first frames, then one row per frame.

    :meth:`push` takes frames one at a time (a file's or a live camera's) and returns the rows
    ready: none while the first frames are looked at, then theirs at once, then one per frame;
    :meth:`finish` settles the setup with the frames there are. A setup that cannot be completed
    raises ``ValueError`` naming the option to give. A frame where nothing rises above the floor
    is ``flat`` (0 mm) if its region is seen, else ``no_contour``.
    """

    def __init__(self, config: TrackConfig):
        self.config = config
        self.colour = parse_colour(config.colour) if config.colour else None
        self.setup: TrackSetup | None = None
        self._pending: list[tuple[Frame, np.ndarray | None, float]] = []
        self._checked = False
        self._look: Segmentation | None = None
        self._look_from = 0
        self._heights: _Heights | None = None

    def _readable(self, image: np.ndarray | None) -> bool:
        k = self.config.intrinsics
        return image is not None and image.ndim == 3 and image.shape[:2] == (k.height, k.width)

    def push(self, frame: Frame) -> list[Row]:
        """Take one frame; return the rows now ready (in frame order)."""
        image = frame.image
        if not self._checked and image is not None and image.ndim == 3:
            self.config.check_frame(image)
            self._checked = True
        crop, led = None, float("nan")
        if self._readable(image):
            crop = self.config.roi.crop(image)
            if self.config.led_roi is not None:
                led = led_level(image, self.config.led_roi)
        if self.setup is not None:
            return [self._row(frame, crop, led)]
        self._pending.append((frame, None if crop is None else crop.copy(), led))
        return self._try_setup(final=False)

    def finish(self) -> list[Row]:
        """End of the source: settle the setup with the frames seen; the remaining rows."""
        if self.setup is not None or not self._pending:
            return []
        return self._try_setup(final=True)

    # -- setup
    def _try_setup(self, final: bool) -> list[Row]:
        cfg = self.config
        crops = [c for _, c, _ in self._pending if c is not None]
        if not crops:
            if final:
                raise ValueError("no readable frame in the source (all unreadable or of the wrong size)")
            return []
        if len(crops) < cfg.baseline_frames and not final:
            return []
        first = crops[:cfg.baseline_frames]
        notes: list[str] = []
        clamp = find_clamp_edge(first, cfg.roi, cfg.baseline_spread_px, cfg.intrinsics, cfg.plane)
        floor_px = _floor_of(clamp, cfg) if isinstance(clamp, ClampEdge) else None
        rows = floor_rows(cfg.roi, floor_px)
        seg = self._segmentation(crops, first, rows, floor_px, final, notes)
        if seg is None:
            return []
        apices, from_frames = self._first_apices(first, seg, floor_px, shift=True)
        base = choose_baseline(intrinsics=cfg.intrinsics, plane=cfg.plane, given=cfg.baseline,
                               clamp=clamp, clamp_offset_mm=cfg.clamp_offset_mm, frames=from_frames)
        if all(a.quality == "no_contour" for a in apices) and seg.method != "difference":
            # nothing above the floor in the first frames: they are the background, pixel by
            # pixel (the body's blurred edge included, where a dome emerges)
            seg = seg.relative_to(np.median(np.stack(first), axis=0),
                                  f"background: the first {len(first)} frames (no membrane)")
        if floor_px is not None:
            allowed = (abs(cfg.clamp_offset_mm or 0.0) + 1.0) * cfg.plane.px_per_mm(cfg.intrinsics)
            if floor_px < base.y_px - allowed:
                notes.append(f"clamp edge at row {floor_px:.1f} lies more than {allowed:.0f} px "
                             f"above the baseline: not used as the floor")
                floor_px = None
                rows = cfg.roi.h
        cols = _floor_cols(clamp, cfg) if floor_px is not None and seg.static else None
        scene = _SceneCheck(first, rows, clamp, cfg.roi)
        self.setup = TrackSetup(seg, base, floor_px, clamp, scene, tuple(notes), cols)
        self._heights = _Heights(cfg, base)
        out = [self._row(f, c, led) for f, c, led in self._pending]
        self._pending.clear()
        return out

    def _segmentation(self, crops: list[np.ndarray], first: list[np.ndarray], rows: int,
                      floor_px: float | None, final: bool, notes: list[str]) -> Segmentation | None:
        cfg = self.config
        floor = rows if floor_px is not None else None
        if cfg.reference is not None and cfg.segment in ("auto", "difference"):
            return difference(cfg.roi.crop(cfg.reference).copy(),
                              ("auto: " if cfg.segment == "auto" else "") +
                              "difference from --reference")
        hint = self.colour
        method = (hint.method if hint is not None else
                  "auto" if cfg.segment in ("auto", "difference") else cfg.segment)
        if self._look is None:
            self._look = learn(crops[self._look_from:], floor, hint, method, self._look_from)
            self._look_from = len(crops)
        look = self._look
        if look is None:
            if not final and len(crops) < cfg.setup_max_frames:
                return None
            if hint is not None:
                notes.append(f"no frame of the first {len(crops)} showed pixels in --colour "
                             f"{hint.text}: its hue's own direction is used")
                return from_colour(hint, first[0], floor)
            what = ("no membrane stands out from the background" if method == "auto" else
                    f"no membrane {'colour' if method == 'colour' else 'brightness'} stands out")
            raise ValueError(f"--segment {cfg.segment}: {what} in the first {len(crops)} frames; "
                             f"give --colour NAME or H0-H1,S0-S1,V0-V1 (e.g. --colour orange), or "
                             f"--segment difference with --reference IMAGE of the undeformed "
                             f"membrane, or check --roi")
        if cfg.segment != "difference":
            if cfg.segment == "auto":
                look = replace(look, source=f"auto: {look.method} ({look.source})")
            return look
        # difference without --reference: the first frames must show the undeformed membrane
        apices, verdict = self._first_apices(first, look, floor_px, shift=False)
        visible = any(a.ok for a in apices)
        if visible and isinstance(verdict, str):
            raise ValueError(f"--segment difference needs a reference of the undeformed membrane: "
                             f"{verdict}; give --reference IMAGE")
        ref = np.median(np.stack(first), axis=0).astype(np.uint8)
        notes.append("difference reference: median of the first frames")
        return difference(ref, f"difference from the median of the first {len(first)} frames "
                               f"({'flat membrane' if visible else 'no membrane above the floor'})")

    def _first_apices(self, first: list[np.ndarray], seg: Segmentation, floor_px: float | None,
                      shift: bool) -> tuple[list[Apex], Baseline | str]:
        """The first frames' apices (full-frame when ``shift``) and their baseline, or why not."""
        cfg = self.config
        floor_c = None if floor_px is None else floor_px - cfg.roi.y
        kw = dict(min_contrast=cfg.min_contrast, segmentation=seg, floor_px=floor_c)
        apices = [find_apex(c, _whole(c), **kw) for c in first]
        if shift:
            apices = [_shifted(a, cfg.roi) for a in apices]
        sags = [top_sagitta_px(c, _whole(c), **kw) for c in first]
        return apices, frames_baseline(apices, sags, cfg.baseline_spread_px, cfg.flat_tol_px)

    # -- rows
    def _row(self, frame: Frame, crop: np.ndarray | None, led: float) -> Row:
        setup = self.setup
        if crop is None:
            return (frame.t_s, float("nan"), "unreadable", float("nan"), frame.index)
        try:
            floor = None if setup.floor_px is None else setup.floor_px - self.config.roi.y
            apex = _shifted(find_apex(crop, _whole(crop), min_contrast=self.config.min_contrast,
                                      segmentation=setup.segmentation, floor_px=floor,
                                      floor_cols=setup.floor_cols), self.config.roi)
        except (cv2.error, ValueError):
            return (frame.t_s, float("nan"), "unreadable", float("nan"), frame.index)
        if apex.ok:
            return (frame.t_s, self._heights(apex), "ok", led, frame.index)
        if apex.quality == "no_contour" and setup.scene.seen(crop):
            return (frame.t_s, 0.0, "flat", led, frame.index)
        return (frame.t_s, float("nan"), apex.quality, led, frame.index)


def _whole(crop: np.ndarray) -> Roi:
    return Roi(0, 0, crop.shape[1], crop.shape[0])


def format_row(row: Row) -> str:
    """A tracked row as a CSV line (without the newline)."""
    t, h, q, led, frame = row
    return (f"{t!r},{'nan' if math.isnan(h) else f'{h:.5f}'},{q},"
            f"{'nan' if math.isnan(led) else f'{led:.2f}'},{frame}")


def sidecar(config: TrackConfig, setup: TrackSetup | None, counts: dict[str, int], frames: int,
            source: str, **extra: Any) -> dict[str, Any]:
    """The JSON written beside a tracked CSV (``schema_version`` 1, ``kind: softact.track``)."""
    settings = settings_of(config)
    return {"schema_version": TRACK_SCHEMA_VERSION, "kind": "softact.track", "source": source,
            **{k: settings[k] for k in ("roi", "led_roi", "colour", "segment", "plane", "intrinsics")},
            "frames": frames, "counts": counts, "settings": settings,
            **(setup.describe(config) if setup is not None else {"baseline": None}), **extra}


def track_frames(frames: Iterable[Frame], config: TrackConfig, out: str | Path | None = None,
                 progress: bool = False, total: int | None = None, source: str = "",
                 flush_every: int = 200) -> TrackResult:
    """Track every frame; optionally write the CSV (and its JSON sidecar) while doing so.

    ``out`` (``NAME.csv``, sidecar ``NAME.json``) is created with the first rows, after the
    setup: a setup that fails (``ValueError``) writes nothing. ``total`` is the progress bar's
    frame count, ``source`` the description in the sidecar, ``flush_every`` the rows between
    flushes of the CSV.
    """
    if total is None and hasattr(frames, "__len__"):
        total = len(frames)  # type: ignore[arg-type]
    tracker = Tracker(config)
    rows: list[Row] = []
    out_path = Path(out) if out is not None else None
    fh = None

    def emit(new: list[Row]) -> None:
        nonlocal fh
        if not new:
            return
        if out_path is not None and fh is None:
            fh = out_path.open("w", newline="")
            fh.write(",".join(COLUMNS) + "\n")
        for row in new:
            rows.append(row)
            if fh is not None:
                fh.write(format_row(row) + "\n")
                if len(rows) % flush_every == 0:
                    fh.flush()

    try:
        for frame in tqdm(frames, total=total, desc="track", unit="frame", disable=not progress):
            emit(tracker.push(frame))
        emit(tracker.finish())
    finally:
        if fh is not None:
            fh.close()
    table = pd.DataFrame(rows, columns=list(COLUMNS))
    table["frame"] = table["frame"].astype(np.int64)
    counts = {q: int(n) for q, n in table["quality"].value_counts().items()}
    if out_path is not None:
        write_json(out_path.with_suffix(".json"), sidecar(config, tracker.setup, counts, len(table),
                                                          source))
    setup = tracker.setup
    return TrackResult(table=table, baseline=setup.baseline if setup else None, counts=counts,
                       setup=setup)


# ----------------------------------------------------------------------------- settings
def settings_of(config: TrackConfig, reference: str | None = None) -> dict[str, Any]:
    """The options of ``config`` as JSON (what :func:`load_settings` reads back)."""
    b = config.baseline
    return {"schema_version": SETTINGS_SCHEMA_VERSION, "kind": "softact.track_settings",
            "intrinsics": config.intrinsics.to_dict(), "plane": config.plane.to_dict(),
            "roi": str(config.roi), "led_roi": str(config.led_roi) if config.led_roi else None,
            "colour": config.colour, "segment": config.segment, "reference": reference,
            "baseline_px": None if b is None else [b.x_px, b.y_px],
            "baseline_frames": config.baseline_frames, "clamp_offset_mm": config.clamp_offset_mm,
            "baseline_spread_px": config.baseline_spread_px, "flat_tol_px": config.flat_tol_px,
            "min_contrast": config.min_contrast}


def save_settings(path: str | Path, config: TrackConfig, reference: str | None = None) -> Path:
    """Write :func:`settings_of` to ``path``."""
    return write_json(path, settings_of(config, reference))


def load_settings(path: str | Path) -> TrackConfig:
    """Read tracking settings: a settings file or a tracked CSV's sidecar (its ``settings``);
    ``DataError`` naming the file, the key and the reason."""
    path = Path(path)
    doc = read_json(path, "settings file")
    if isinstance(doc, dict) and doc.get("kind") == "softact.track":
        doc = doc.get("settings")
    doc = check_kind(doc, path, "softact.track_settings", SETTINGS_SCHEMA_VERSION,
                     expected="'softact.track_settings' (or a tracked CSV's sidecar 'softact.track')")
    cam = camera_from_dict({"intrinsics": doc.get("intrinsics"), "plane": doc.get("plane")}, path)
    if cam.plane is None:
        raise DataError(f"{path}: plane: missing (the pixel-to-mm scale)")

    def roi(key: str, required: bool) -> Roi | None:
        value = doc.get(key)
        if value is None and not required:
            return None
        try:
            return Roi.parse(str(value))
        except ValueError as exc:
            raise DataError(f"{path}: {key}: {exc}") from None

    def number(key: str) -> Any:
        value = doc.get(key, TrackConfig.__dataclass_fields__[key].default)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise DataError(f"{path}: {key}: expected a number, got {value!r}")
        return value

    base = doc.get("baseline_px")
    baseline = None
    if base is not None:
        if (not isinstance(base, list) or len(base) != 2
                or not all(isinstance(v, (int, float)) for v in base)):
            raise DataError(f"{path}: baseline_px: expected [x, y], got {base!r}")
        baseline = Baseline(float(base[0]), float(base[1]), float(round(base[1])), 0, 0.0, "given")
    reference = None
    if doc.get("reference"):
        reference = cv2.imread(str(doc["reference"]), cv2.IMREAD_COLOR)
        if reference is None:
            raise DataError(f"{path}: reference: cannot read image {doc['reference']!r}")
    try:
        return TrackConfig(roi=roi("roi", True), intrinsics=cam.intrinsics, plane=cam.plane,
                           led_roi=roi("led_roi", False), baseline=baseline,
                           baseline_frames=int(number("baseline_frames")),
                           colour=doc.get("colour"), segment=str(doc.get("segment", "auto")),
                           reference=reference, clamp_offset_mm=number("clamp_offset_mm"),
                           baseline_spread_px=float(number("baseline_spread_px")),
                           flat_tol_px=float(number("flat_tol_px")),
                           min_contrast=float(number("min_contrast")))
    except ValueError as exc:
        raise DataError(f"{path}: {exc}") from None


def read_track(path: str | Path) -> pd.DataFrame:
    """Read and validate a tracked CSV: the columns ``t_s, h_mm, quality``, finite increasing
    ``t_s``, known flags, ``h_mm`` finite exactly on :data:`~softact.vision.apex.MEASURED` rows."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: tracked CSV not found")
    try:
        table = pd.read_csv(path, keep_default_na=True)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a readable CSV ({exc})") from None
    for col in ("t_s", "h_mm", "quality"):
        if col not in table.columns:
            raise ValueError(f"{path}: missing column {col!r} (columns {list(table.columns)})")
    for col in ("t_s", "h_mm") + (("led_level",) if "led_level" in table.columns else ()):
        values = pd.to_numeric(table[col], errors="coerce")
        bad = np.flatnonzero(values.isna() & table[col].notna())
        if bad.size:
            raise ValueError(f"{path}: row {bad[0] + 2}, column {col}: not a number "
                             f"({table[col].iloc[bad[0]]!r})")
        table[col] = values.astype(float)
    t = table["t_s"].to_numpy()
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise ValueError(f"{path}: row {bad[0] + 2}, column t_s: not finite")
    dec = np.flatnonzero(np.diff(t) <= 0)
    if dec.size:
        raise ValueError(f"{path}: row {dec[0] + 3}, column t_s: not increasing "
                         f"({t[dec[0]]} then {t[dec[0] + 1]})")
    unknown = np.flatnonzero(~table["quality"].isin(QUALITIES))
    if unknown.size:
        raise ValueError(f"{path}: row {unknown[0] + 2}, column quality: unknown flag "
                         f"{table['quality'].iloc[unknown[0]]!r}")
    ok = table["quality"].isin(MEASURED).to_numpy()
    finite = np.isfinite(table["h_mm"].to_numpy())
    mismatch = np.flatnonzero(ok != finite)
    if mismatch.size:
        i = mismatch[0]
        why = (f"NaN on an {table['quality'].iloc[i]} row" if ok[i] else "a value on a flagged row")
        raise ValueError(f"{path}: row {i + 2}, column h_mm: {why}")
    return table
