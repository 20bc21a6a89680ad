"""Live cameras: track frames as they arrive, write the CSV as they come, feed a rig run.

Seed 000 computed the apex in real time from an Intel RealSense D435i at 30 fps and synchronised
camera and rig by an LED. :class:`LiveCamera` does so with any capture (:func:`open_capture`): a
reader thread stamps each frame on the host clock (the driver's stamp when it is on that clock,
else the arrival time), a tracking thread runs :class:`softact.vision.track.Tracker` and writes
and flushes each row, and :meth:`LiveCamera.poll` hands a rig run the measured rows as
``(t_cam_s, h_mm, led)``, the LED as 0/1 for the clock sync. :class:`FrameServer` serves rendered
frames as an MJPEG stream, as IP cameras do (the virtual rig's camera: :func:`serve_rig_frames`).
Its use is shown in ``tests/test_vision_live.py``.
"""

from __future__ import annotations

import json
import math
import queue
import re
import threading
import time
from collections.abc import Callable
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from softact.vision.apex import MEASURED
from softact.vision.track import (COLUMNS, Frame, TrackConfig, Tracker, format_row, load_settings,
                                  save_settings, sidecar)

__all__ = ["open_capture", "open_capture_check", "DeviceCapture", "RealSenseCapture",
           "ReplayCapture", "LiveCamera", "run_camera", "FrameServer", "serve_rig_frames"]

_URL = re.compile(r"^(rtsp|rtsps|http|https)://", re.IGNORECASE)


# ----------------------------------------------------------------------------- captures
class DeviceCapture:
    """A ``cv2.VideoCapture`` device (index, ``/dev/videoN``) or stream (URL): ``read() -> (ok,
    image)``; ``size`` and ``fps`` are asked of the device."""

    def __init__(self, spec: int | str, size: tuple[int, int] | None = None,
                 fps: float | None = None):
        self.spec = spec
        url = isinstance(spec, str) and _URL.match(spec)
        cap = cv2.VideoCapture(spec, cv2.CAP_FFMPEG if url else cv2.CAP_ANY if isinstance(spec, int)
                               else cv2.CAP_V4L2)
        if not cap.isOpened():
            cap.release()
            raise ValueError(f"--device {spec}: OpenCV cannot open this camera or stream "
                             f"(not connected, busy, or an unknown URL)")
        if size is not None:
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, size[0])
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, size[1])
        if fps is not None:
            cap.set(cv2.CAP_PROP_FPS, fps)
        self._cap = cap
        self.backend = cap.getBackendName()
        self.ended = False
        self.stamp = math.nan
        self._driver_clock = not url

    def read(self) -> tuple[bool, np.ndarray | None]:
        ok, image = self._cap.read()
        self.stamp = math.nan
        if ok and self._driver_clock:
            # V4L2 stamps its buffers with CLOCK_MONOTONIC, time.monotonic()'s clock
            self.stamp = self._cap.get(cv2.CAP_PROP_POS_MSEC) / 1000.0
        return bool(ok), image if ok else None

    def release(self) -> None:
        self._cap.release()

    def describe(self) -> dict[str, Any]:
        return {"kind": "device", "device": str(self.spec), "backend": self.backend,
                "fps_reported": float(self._cap.get(cv2.CAP_PROP_FPS)),
                "size": [int(self._cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
                         int(self._cap.get(cv2.CAP_PROP_FRAME_HEIGHT))]}


class RealSenseCapture:
    """The colour stream of an Intel RealSense camera (seed 000's D435i); imports
    ``pyrealsense2``."""

    def __init__(self, serial: str | None = None, size: tuple[int, int] = (640, 480),
                 fps: int = 30):
        try:
            import pyrealsense2 as rs
        except ImportError:
            raise ValueError("--device realsense: the pyrealsense2 package is not installed "
                             "(pip install pyrealsense2)") from None
        self._rs = rs
        self._pipe = rs.pipeline()
        cfg = rs.config()
        if serial:
            cfg.enable_device(serial)
        cfg.enable_stream(rs.stream.color, size[0], size[1], rs.format.bgr8, int(fps))
        try:
            self._pipe.start(cfg)
        except RuntimeError as exc:
            raise ValueError(f"--device realsense{':' + serial if serial else ''}: {exc}") from None
        self.serial, self.size, self.fps = serial, size, fps
        self.ended = False

    def read(self) -> tuple[bool, np.ndarray | None]:
        try:
            frames = self._pipe.wait_for_frames(1000)
        except RuntimeError:
            return False, None
        colour = frames.get_color_frame()
        if not colour:
            return False, None
        return True, np.asanyarray(colour.get_data()).copy()

    def release(self) -> None:
        self._pipe.stop()

    def describe(self) -> dict[str, Any]:
        return {"kind": "realsense", "serial": self.serial, "size": list(self.size), "fps": self.fps}


class ReplayCapture:
    """A video file played at its frame rate (default: the file's), as a camera delivers it.

    Frame ``k`` is captured ``k / fps`` after the first and held in a driver queue of ``buffers``
    frames; :attr:`stamp` is its capture time on ``clock``, however late it is read. A reader
    more than ``buffers`` frames behind loses the oldest ones (counted in :attr:`dropped`).
    """

    #: :attr:`stamp` is on the reader's clock however late the frame is read
    host_clock_stamps = True

    def __init__(self, path: str | Path, fps: float | None = None, buffers: int = 4,
                 clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep):
        self.path = Path(path)
        self._cap = cv2.VideoCapture(str(self.path))
        if not self._cap.isOpened():
            raise ValueError(f"{self.path}: OpenCV cannot open this video")
        rate = fps if fps is not None else self._cap.get(cv2.CAP_PROP_FPS)
        if not (rate and math.isfinite(rate) and rate > 0):
            raise ValueError(f"{self.path}: no frame rate in the file; give fps")
        self.fps, self.buffers = float(rate), int(buffers)
        self.clock, self.sleep = clock, sleep
        self._t0: float | None = None
        self._k = 0
        self.ended = False
        self.stamp = math.nan
        self.dropped = 0

    def read(self) -> tuple[bool, np.ndarray | None]:
        if self._t0 is None:
            self._t0 = self.clock()
        # frames captured more than `buffers` frames ago were overwritten in the driver queue
        newest = math.floor((self.clock() - self._t0) * self.fps)
        while self._k < newest - self.buffers + 1:
            if not self._cap.grab():
                self.ended = True
                return False, None
            self._k += 1
            self.dropped += 1
        ok, image = self._cap.read()
        if not ok:
            self.ended = True
            return False, None
        due = self._t0 + self._k / self.fps
        self._k += 1
        wait = due - self.clock()
        if wait > 0:
            self.sleep(wait)
        self.stamp = due
        return True, image

    def release(self) -> None:
        self._cap.release()

    def describe(self) -> dict[str, Any]:
        return {"kind": "replay", "path": str(self.path), "fps": self.fps,
                "buffers": self.buffers, "dropped_by_driver": self.dropped}


def _device_kind(text: str, option: str) -> str:
    """``index``, ``realsense`` or ``stream`` (a URL or ``/dev/videoN``); ValueError naming
    ``option`` for anything else."""
    if text.isdigit():
        return "index"
    if text.lower().startswith("realsense"):
        return "realsense"
    if _URL.match(text) or re.match(r"^/dev/video\d+$", text):
        return "stream"
    raise ValueError(f"{option} {text!r}: expected a camera index (0), /dev/videoN, an rtsp:// or "
                     f"http(s):// URL, or realsense[:SERIAL]")


def open_capture(spec: int | str, size: tuple[int, int] | None = None, fps: float | None = None):
    """A capture for ``--device``: an index, ``/dev/videoN``, a URL or ``realsense[:SERIAL]``."""
    text = str(spec).strip()
    kind = "index" if isinstance(spec, int) else _device_kind(text, "--device")
    if kind == "index":
        return DeviceCapture(int(spec), size, fps)
    if kind == "realsense":
        _, _, serial = text.partition(":")
        return RealSenseCapture(serial or None, size or (640, 480), int(fps or 30))
    return DeviceCapture(text, size, fps)


# ----------------------------------------------------------------------------- live camera
class _LedSwitch:
    """LED level -> 0/1: fixed threshold, or the midpoint of the extreme levels seen so far."""

    def __init__(self, threshold: float | None, min_separation: float):
        self.threshold, self.min_separation = threshold, min_separation
        self.lo, self.hi = math.inf, -math.inf

    def __call__(self, level: float) -> int:
        if not math.isfinite(level):
            return 0
        if self.threshold is not None:
            return int(level >= self.threshold)
        self.lo, self.hi = min(self.lo, level), max(self.hi, level)
        if self.hi - self.lo < self.min_separation:
            return 0
        return int(level >= 0.5 * (self.lo + self.hi))


class LiveCamera:
    """A capture tracked in real time, for ``softact track --device`` and rig runs.

    ``source`` is a capture (``read() -> (ok, image)``, ``release()``) or a ``--device`` spec
    (opened by :meth:`start`). The LED is on above ``led_threshold``, or, without one, above the
    midpoint of the extreme levels seen once they differ by ``led_min_separation`` (the LED off
    when the camera starts). ``max_failures`` reads failed in a row end a device;
    ``buffer_frames`` are held for a tracker falling behind, then the oldest are dropped.
    """

    def __init__(self, source: Any, config: TrackConfig, *, led_threshold: float | None = None,
                 led_min_separation: float = 20.0, clock: Callable[[], float] = time.monotonic,
                 max_failures: int = 60, buffer_frames: int = 120):
        self.source, self.config = source, config
        self.buffer_frames = int(buffer_frames)
        self.led_threshold, self.led_min_separation = led_threshold, led_min_separation
        self.clock, self.max_failures = clock, max_failures
        self.path: Path | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._ready: list[tuple[float, float, int]] = []
        self._error: BaseException | None = None
        self._reset()

    def _reset(self) -> None:
        self.frames = self.rows = self.bad_rows = self.read_failures = self.dropped = 0
        self.late_s = 0.0
        self.stamped_by = ""
        self.process_s: list[float] = []
        self.counts: dict[str, int] = {}
        self.t_first = self.t_last = math.nan
        self.max_gap_s = 0.0
        self.tracker: Tracker | None = None
        self._capture = None
        self.ended = ""
        self.error = ""

    @classmethod
    def from_options(cls, device: str, settings: str | None, **kwargs: Any) -> "LiveCamera":
        """From ``--camera-device`` and ``--camera-settings`` (ValueError naming them)."""
        if not settings:
            raise ValueError("--camera-device needs --camera-settings FILE (written by softact "
                             "track --save-settings, or a tracked CSV's .json)")
        open_capture_check(device)
        return cls(device, load_settings(settings), **kwargs)

    # -- running
    def start(self, out_csv: str | Path) -> None:
        """Open the source, start tracking into ``out_csv`` (and ``.json`` when closed)."""
        if self._thread is not None:
            raise RuntimeError("LiveCamera already started; close() it first")
        self._reset()
        self._stop.clear()
        self._error = None
        self._ready = []
        self.path = Path(out_csv)
        cap = self.source if hasattr(self.source, "read") else open_capture(self.source)
        self._capture = cap
        self.tracker = Tracker(self.config)
        self._switch = _LedSwitch(self.led_threshold, self.led_min_separation)
        self._fh = self.path.open("w", newline="")
        self._fh.write(",".join(COLUMNS) + "\n")
        self._fh.flush()
        self.started_at = {"monotonic_s": self.clock(), "unix_s": time.time()}
        self._queue: queue.Queue = queue.Queue(maxsize=self.buffer_frames)
        self._reader = threading.Thread(target=self._read, name="live-camera-read", daemon=True)
        self._thread = threading.Thread(target=self._run, name="live-camera-track", daemon=True)
        self._reader.start()
        self._thread.start()

    def _emit(self, rows) -> None:
        """Write and flush the rows, then hand them to :meth:`poll`: a row a run has is on disk."""
        ready = []
        for row in rows:
            self._fh.write(format_row(row) + "\n")
            t, h, q, led, _ = row
            self.counts[q] = self.counts.get(q, 0) + 1
            self.rows += 1
            if q in MEASURED:
                ready.append((t, h, self._switch(led)))
            else:
                self.bad_rows += 1
                self._switch(led)
        self._fh.flush()
        with self._lock:
            self._ready.extend(ready)

    def _read(self) -> None:
        """Reader thread: take each frame the moment it arrives and stamp it."""
        cap, failures = self._capture, 0
        trusted = getattr(cap, "host_clock_stamps", False)
        try:
            while not self._stop.is_set():
                ok, image = cap.read()
                arrived = self.clock()
                stamp = getattr(cap, "stamp", math.nan)
                t = stamp if (abs(arrived - stamp) < 1.0 or trusted and stamp <= arrived) \
                    else arrived
                if not ok:
                    self.read_failures += 1
                    failures += 1
                    if getattr(cap, "ended", False) or failures >= self.max_failures:
                        self.ended = ("end of stream" if getattr(cap, "ended", False) else
                                      f"{failures} reads failed in a row")
                        break
                    continue
                failures = 0
                if self.frames and t - self.t_last > self.max_gap_s:
                    self.max_gap_s = t - self.t_last
                self.late_s = max(self.late_s, arrived - t)
                self.stamped_by = "capture" if t == stamp else "arrival"
                self.t_first = t if self.frames == 0 else self.t_first
                self.t_last = t
                try:
                    self._queue.put_nowait(Frame(self.frames, t, image, ""))
                except queue.Full:          # tracking far behind: the oldest frame is lost
                    self.dropped += 1
                    self._queue.get_nowait()
                    self._queue.put_nowait(Frame(self.frames, t, image, ""))
                self.frames += 1
        except Exception as exc:
            self._error = exc
            self.error = f"{type(exc).__name__}: {exc}"
        finally:
            self._queue.put(None)

    def _run(self) -> None:
        """Tracking thread: track the frames in order, write and flush each row."""
        done = False
        try:
            while True:
                frame = self._queue.get()
                if frame is None:
                    done = True
                    break
                t0 = time.perf_counter()
                self._emit(self.tracker.push(frame))
                self.process_s.append(time.perf_counter() - t0)
            if self.tracker.setup is None and self.frames:
                self._emit(self.tracker.finish())
        except Exception as exc:  # reported by poll() in the caller's thread, and recorded
            self._error = exc
            self.error = f"{type(exc).__name__}: {exc}"
            self._stop.set()
            while not done:                        # let the reader finish
                done = self._queue.get() is None

    def poll(self) -> np.ndarray:
        """New measured rows ``(t_cam_s, h_mm, led)``, shape (n, 3).

        Raises the tracking thread's error (e.g. a setup that found no baseline).
        """
        if self._error is not None:
            err, self._error = self._error, None
            raise err
        with self._lock:
            rows, self._ready = self._ready, []
        return np.asarray(rows, dtype=float).reshape(-1, 3)

    def wait(self, timeout_s: float | None = None) -> bool:
        """Wait until the source ends (a finite capture); whether it did."""
        if self._thread is None:
            return True
        self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def close(self) -> np.ndarray:
        """Stop, release the source, write the sidecar JSON; the rows not yet polled."""
        if self._thread is None:
            return np.zeros((0, 3))
        self._stop.set()
        self._reader.join(10.0)
        self._thread.join(30.0)
        self._thread = None
        cap = self._capture
        device = cap.describe() if cap is not None and hasattr(cap, "describe") else {}
        try:
            cap.release()
        finally:
            self._fh.close()
            setup = self.tracker.setup if self.tracker is not None else None
            meta = sidecar(self.config, setup, dict(self.counts), self.rows, str(self.source_label),
                           live=self.stats(), device=device)
            self.path.with_suffix(".json").write_text(json.dumps(meta, indent=2, default=float) + "\n")
        with self._lock:
            rows, self._ready = self._ready, []
        self._error = None
        return np.asarray(rows, dtype=float).reshape(-1, 3)

    # -- reports
    @property
    def source_label(self) -> str:
        return self.source if isinstance(self.source, (str, int)) else type(self.source).__name__

    def stats(self) -> dict[str, Any]:
        """Frames, rows, read failures, host-clock span and largest gap, tracking time per frame."""
        p = np.asarray(self.process_s) * 1e3
        span = self.t_last - self.t_first if self.frames > 1 else math.nan
        return {"frames": self.frames, "rows": self.rows, "rows_not_measured": self.bad_rows,
                "read_failures": self.read_failures, "dropped": self.dropped,
                "dropped_by_capture": int(getattr(self._capture, "dropped", 0) or 0),
                "ended": self.ended or "closed",
                "fps_measured": (self.frames - 1) / span if span and span > 0 else None,
                "max_gap_s": self.max_gap_s, "stamps": self.stamped_by,
                "max_read_delay_s": self.late_s, "error": self.error or None,
                "process_ms_median": float(np.median(p)) if p.size else None,
                "process_ms_max": float(p.max()) if p.size else None,
                "started_at": getattr(self, "started_at", None)}

    def describe(self) -> dict[str, Any]:
        """For ``run.json``: the device, the settings' ROIs and segmentation, the live counts."""
        out = {"kind": "live", "device": str(self.source_label),
               "csv": str(self.path) if self.path else None, "roi": str(self.config.roi),
               "led_roi": str(self.config.led_roi) if self.config.led_roi else None,
               "segment": self.config.segment, "colour": self.config.colour, "bad_rows": self.bad_rows}
        if self.frames:
            out["live"] = self.stats()
        setup = self.tracker.setup if self.tracker is not None else None
        if setup is not None:
            b = setup.baseline
            out["baseline"] = {"source": b.source, "y_px": b.y_px, "detail": b.detail}
            out["segmentation"] = setup.segmentation.describe()
        return out


def run_camera(camera_csv: str | None, device: str | None, settings: str | None):
    """The ``camera`` of a rig run from ``--camera``, ``--camera-device`` and
    ``--camera-settings``: a live camera, a camera program's CSV, or ``"auto"``."""
    if device is None:
        return camera_csv or "auto"
    if camera_csv:
        raise ValueError("give --camera (a camera program's CSV) or --camera-device, not both")
    return LiveCamera.from_options(device, settings)


def open_capture_check(device: str) -> None:
    """Check a ``--camera-device`` spec's form without opening it (ValueError naming it)."""
    _device_kind(str(device).strip(), "--camera-device")


# ----------------------------------------------------------------------------- frame server
class FrameServer:
    """Frames from ``render()`` as an MJPEG stream (``multipart/x-mixed-replace``) over HTTP.

    Every client of :attr:`url` gets its own stream at ``fps``, each frame rendered when it is
    due; ``port`` 0 takes any free port, ``quality`` is the JPEG quality (0-100).
    """

    def __init__(self, render: Callable[[], np.ndarray], fps: float = 30.0,
                 host: str = "127.0.0.1", port: int = 0, quality: int = 95):
        self.render, self.fps, self.quality = render, float(fps), int(quality)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args: Any) -> None:
                """Quiet."""

            def do_GET(self) -> None:
                if self.path.split("?")[0] != "/frames.mjpg":
                    self.send_error(404, "the stream is /frames.mjpg")
                    return
                self.send_response(200)
                self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
                self.send_header("Cache-Control", "no-cache")
                self.end_headers()
                server._stream(self.wfile)

        self._http = ThreadingHTTPServer((host, port), Handler)
        self._http.daemon_threads = True
        self.host, self.port = host, int(self._http.server_address[1])
        self._thread = threading.Thread(target=self._http.serve_forever, name="frame-server",
                                        daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/frames.mjpg"

    def _stream(self, out) -> None:
        t0, k = time.monotonic(), 0
        while not self._stop.is_set():
            with self._lock:
                image = self.render()
            ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.quality])
            data = buf.tobytes()
            try:
                out.write(b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n"
                          % len(data) + data + b"\r\n")
                out.flush()
            except (BrokenPipeError, ConnectionResetError, OSError):
                return
            k += 1
            wait = t0 + k / self.fps - time.monotonic()
            if wait > 0:
                self._stop.wait(wait)
            elif wait < -1.0:        # far behind (a slow machine): drop the backlog
                t0, k = time.monotonic(), 0

    def close(self) -> None:
        self._stop.set()
        self._http.shutdown()
        self._http.server_close()


def serve_rig_frames(rig: Any, port: int = 0, settings: str | Path | None = None,
                     seed: int = 0, fps: float = 30.0, host: str = "127.0.0.1") -> FrameServer:
    """Serve the virtual rig's camera: frames rendered from ``rig.twin.h_mm`` and ``rig.led``.

    The default look with the undeformed membrane flush with the cover (the clamp edge gives the
    baseline); the rig's owner keeps its twin up to date (``PtyServer(flush_s=...)``).
    ``settings``: where to write the tracking settings of these frames (``--camera-settings``).
    """
    from softact.vision import render

    scene, camera = render.Scene(membrane_offset_mm=0.0), render.CameraModel()
    rng = np.random.default_rng(seed)

    def frame() -> np.ndarray:
        h = min(max(float(rig.twin.h_mm), 0.0), scene.h_max_mm)
        return render.render_frame(h, bool(rig.led), scene, camera, rng)

    if settings is not None:
        save_settings(settings, TrackConfig(render.membrane_roi(scene, camera), camera.intrinsics,
                                            camera.plane_scale(), led_roi=render.led_roi(scene, camera)))
    return FrameServer(frame, fps=fps, host=host, port=port)
