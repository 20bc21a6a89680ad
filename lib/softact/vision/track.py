"""Tracking: a video or a folder of frames -> a position log ``t_s, h_mm, quality, led_level``.

Every frame gives one row, whatever happens to it: the apex height in mm above the baseline
(:mod:`softact.vision.apex`), its quality flag, and the LED region's brightness
(:mod:`softact.vision.led`). A frame that cannot be decoded or processed gives a NaN row flagged
``unreadable``; a frame without a usable membrane a NaN row with the apex's own flag; nothing
stops the run. Rows are written to the CSV as they are produced, so an interrupted run keeps what
it did.

Timestamps are per frame, so dropped frames stay visible as gaps in ``t_s``:

* video: the container's presentation time of each frame (``CAP_PROP_POS_MSEC``), or a
  ``frame,t_s`` CSV given as ``timestamps``;
* folder of images (``png, jpg, jpeg, bmp, tif, tiff``, in natural name order): a
  ``timestamps.csv`` in the folder (or given) with columns ``file,t_s``, else the last number in
  each file name divided by ``fps`` (frame_000123.png at 30 fps -> 4.1 s).

The baseline is the median apex of the first ``baseline_frames`` frames with an ``ok`` apex
(the membrane is undeformed at the start of a characterisation), unless given. Beside the CSV a
JSON file (``schema_version`` 1) records the source, ROIs, baseline, the scale's method and
relative uncertainty, and the count of each quality flag.

Examples
--------
>>> import numpy as np, tempfile, pathlib
>>> from softact.vision import render
>>> scene, cam = render.Scene(), render.CameraModel()
>>> rng = np.random.default_rng(0)
>>> frames = [Frame(i, i / 30, render.render_frame(h, i == 3, scene, cam, rng), f"f{i}")
...           for i, h in enumerate([0, 0, 0, 5, 10])]
>>> cfg = TrackConfig(render.membrane_roi(scene, cam), cam.intrinsics, cam.plane_scale(),
...                   led_roi=render.led_roi(scene, cam), baseline_frames=3)
>>> res = track_frames(frames, cfg)
>>> res.table["h_mm"].round(2).tolist(), res.table["quality"].tolist()[-1]
([0.0, 0.0, 0.0, 5.0, 10.0], 'ok')
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Iterable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
from tqdm import tqdm

from softact.files import write_json
from softact.vision.apex import QUALITIES, Apex, Baseline, Roi, find_apex
from softact.vision.calibrate import Intrinsics, PlaneScale
from softact.vision.led import led_level

__all__ = ["Frame", "FrameSource", "TrackConfig", "TrackResult", "track_frames", "read_track",
           "read_timestamps", "COLUMNS", "IMAGE_SUFFIXES", "SCHEMA_VERSION"]

SCHEMA_VERSION = 1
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
    """Read a timestamps CSV with columns ``key`` (``file`` or ``frame``) and ``t_s``.

    Raises
    ------
    ValueError
        Naming the file, the row and the reason (missing column, not a number, not increasing).
    """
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
    """Frames of a video file or of a folder of images, with per-frame timestamps.

    Parameters
    ----------
    path : str or Path
        A video readable by ``cv2.VideoCapture`` or a folder of images.
    fps : float
        Frame rate for folders without a ``timestamps.csv`` (seed 000's camera: 30).
    timestamps : path, optional
        ``frame,t_s`` CSV for a video, ``file,t_s`` CSV for a folder.

    Raises
    ------
    ValueError, FileNotFoundError
        Missing path, a video OpenCV cannot open, an empty folder, or file names without numbers
        when no timestamps are available.
    """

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
            i = 0
            while True:
                ok, image = cap.read()
                if not ok:
                    break
                if self.video_times is not None:
                    if i not in self.video_times:
                        raise ValueError(f"timestamps: no row for video frame {i}")
                    t = self.video_times[i]
                else:
                    t = cap.get(cv2.CAP_PROP_POS_MSEC) / 1000.0
                yield Frame(i, t, image, f"{self.path.name}#{i}")
                i += 1
        finally:
            cap.release()


@dataclass(frozen=True)
class TrackConfig:
    """What :func:`track_frames` needs to turn frames into heights.

    Attributes
    ----------
    roi : Roi
        Membrane region (see :func:`softact.vision.apex.find_apex`).
    intrinsics : Intrinsics
        Camera (from ``softact calibrate``).
    plane : PlaneScale
        Pose of the membrane plane (the pixel-to-mm scale).
    led_roi : Roi, optional
        LED region; ``led_level`` is NaN without it.
    baseline : Baseline, optional
        Known baseline apex; default: measured from the first ``baseline_frames`` ok frames.
    baseline_frames : int
        Frames averaged (median) for the baseline.
    colour : str
        Membrane colour (:data:`softact.vision.apex.COLOURS`).
    min_contrast : float
        Passed to :func:`~softact.vision.apex.find_apex`.
    """

    roi: Roi
    intrinsics: Intrinsics
    plane: PlaneScale
    led_roi: Roi | None = None
    baseline: Baseline | None = None
    baseline_frames: int = 15
    colour: str = "red"
    min_contrast: float = 20.0


@dataclass(frozen=True)
class TrackResult:
    """Tracked table (columns :data:`COLUMNS`), the baseline used and the quality counts."""

    table: pd.DataFrame
    baseline: Baseline | None
    counts: dict[str, int]


class _Heights:
    """Pixel -> mm above the baseline, with the baseline's plane point and up vector cached."""

    def __init__(self, config: TrackConfig, baseline: Baseline):
        self.intr, self.plane = config.intrinsics, config.plane
        base = np.array([baseline.x_px, baseline.y_px])
        xy = self.plane.to_plane_mm(self.intr, np.vstack([base, base - (0.0, 1.0)]))
        self.origin = xy[0]
        up = xy[1] - xy[0]
        self.up = up / np.hypot(*up)

    def __call__(self, apex: Apex) -> float:
        if not apex.ok:
            return float("nan")
        xy = self.plane.to_plane_mm(self.intr, [[apex.x_px, apex.y_px]])[0]
        return float((xy - self.origin) @ self.up)


def _baseline_of(apices: list[Apex]) -> Baseline:
    ys = np.array([a.y_px for a in apices])
    return Baseline(x_px=float(np.median([a.x_px for a in apices])), y_px=float(np.median(ys)),
                    y_whole_px=float(np.median([a.y_whole_px for a in apices])), n=len(apices),
                    spread_px=float(ys.std()))


def track_frames(frames: Iterable[Frame], config: TrackConfig, out: str | Path | None = None,
                 progress: bool = False, total: int | None = None,
                 source: str = "") -> TrackResult:
    """Track every frame; optionally write the CSV (and its JSON sidecar) while doing so.

    Parameters
    ----------
    frames : iterable of Frame
        E.g. a :class:`FrameSource`, or frames rendered in memory.
    config : TrackConfig
    out : path, optional
        CSV to write (``NAME.csv``; the sidecar is ``NAME.json``).
    progress : bool
        Show a progress bar.
    total : int, optional
        Frame count for the progress bar (default ``len(frames)`` when available).
    source : str
        Description recorded in the sidecar.

    Returns
    -------
    TrackResult
    """
    if config.baseline_frames < 1:
        raise ValueError(f"baseline_frames must be >= 1, got {config.baseline_frames}")
    if total is None and hasattr(frames, "__len__"):
        total = len(frames)  # type: ignore[arg-type]
    rows: list[tuple] = []
    pending: list[tuple[Frame, Apex, float]] = []
    baseline = config.baseline
    heights = _Heights(config, baseline) if baseline is not None else None
    size = (config.intrinsics.height, config.intrinsics.width)
    fh = writer = None
    out_path = Path(out) if out is not None else None
    if out_path is not None:
        fh = out_path.open("w", newline="")
        writer = csv.writer(fh)
        writer.writerow(COLUMNS)

    def emit(frame: Frame, apex: Apex, led: float) -> None:
        if heights is None:
            h, q = float("nan"), ("no_baseline" if apex.ok else apex.quality)
        else:
            h, q = heights(apex), apex.quality
        row = (frame.t_s, h, q, led, frame.index)
        rows.append(row)
        if writer is not None:
            writer.writerow((repr(frame.t_s), "nan" if math.isnan(h) else f"{h:.5f}", q,
                             "nan" if math.isnan(led) else f"{led:.2f}", frame.index))

    try:
        for frame in tqdm(frames, total=total, desc="track", unit="frame", disable=not progress):
            apex, led = Apex(float("nan"), float("nan"), "unreadable"), float("nan")
            image = frame.image
            if image is not None and image.ndim == 3 and image.shape[:2] == size:
                try:
                    apex = find_apex(image, config.roi, config.colour, config.min_contrast)
                    if config.led_roi is not None:
                        led = led_level(image, config.led_roi)
                except (cv2.error, ValueError):
                    apex, led = Apex(float("nan"), float("nan"), "unreadable"), float("nan")
            if heights is None:
                pending.append((frame, apex, led))
                good = [a for _, a, _ in pending if a.ok]
                if len(good) >= config.baseline_frames:
                    baseline = _baseline_of(good)
                    heights = _Heights(config, baseline)
                    for item in pending:
                        emit(*item)
                    pending.clear()
            else:
                emit(frame, apex, led)
            if fh is not None and len(rows) % 200 == 0:
                fh.flush()
        if pending:
            good = [a for _, a, _ in pending if a.ok]
            if good:
                baseline = _baseline_of(good)
                heights = _Heights(config, baseline)
            for item in pending:
                emit(*item)
    finally:
        if fh is not None:
            fh.close()
    table = pd.DataFrame(rows, columns=list(COLUMNS))
    table["frame"] = table["frame"].astype(np.int64)
    counts = {q: int(n) for q, n in table["quality"].value_counts().items()}
    if out_path is not None:
        meta = {"schema_version": SCHEMA_VERSION, "kind": "softact.track", "source": source,
                "roi": str(config.roi), "led_roi": str(config.led_roi) if config.led_roi else None,
                "colour": config.colour,
                "baseline": asdict(baseline) if baseline is not None else None,
                "plane": config.plane.to_dict(), "intrinsics": config.intrinsics.to_dict(),
                "frames": len(table), "counts": counts}
        write_json(out_path.with_suffix(".json"), meta)
    return TrackResult(table=table, baseline=baseline, counts=counts)


def read_track(path: str | Path) -> pd.DataFrame:
    """Read and validate a tracked CSV.

    Checks the columns ``t_s, h_mm, quality``, finite strictly increasing ``t_s``, known quality
    flags, and ``h_mm`` finite exactly on ``ok`` rows.

    Raises
    ------
    ValueError
        Naming the file, the row (1-based, header is row 1), the column and the reason.
    """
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
    ok = (table["quality"] == "ok").to_numpy()
    finite = np.isfinite(table["h_mm"].to_numpy())
    mismatch = np.flatnonzero(ok != finite)
    if mismatch.size:
        i = mismatch[0]
        why = "NaN on an ok row" if ok[i] else "a value on a flagged row"
        raise ValueError(f"{path}: row {i + 2}, column h_mm: {why}")
    return table
