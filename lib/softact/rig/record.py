"""Recording a run as it happens: :class:`Recorder` writes a run folder's CSV files
(:mod:`softact.rig.run_folder`), each line flushed, so a crash loses nothing received.

A camera source has ``poll()`` (new rows ``(t_cam_s, h_mm, led)``) and ``close()`` (the rest):
:class:`FileCamera` tails a CSV another program writes; others are the virtual rig's
(:class:`~softact.rig.virtual_rig.VirtualCamera`) and :class:`softact.vision.live.LiveCamera`.

Examples
--------
>>> import tempfile
>>> rec = Recorder(tempfile.mkdtemp(), label_names=["loop"])
>>> rec.camera(np.array([[0.0, 3.3, 0.0], [0.1, 3.4, 1.0]]))
>>> rec.close()
>>> (rec.out_dir / "camera.csv").read_text().splitlines()
['t_cam_s,h_mm,led', '0.0000,3.300,0', '0.1000,3.400,1']
"""

from __future__ import annotations

import collections
import math
from pathlib import Path

import numpy as np

from softact.errors import DataError
from softact.files import write_json
from softact.rig import protocol as P
from softact.rig.client import Received
from softact.rig.run_folder import COLUMNS, PRESSURE_BASE, RUN_FILES, format_cell

__all__ = ["Recorder", "FileCamera"]


class Recorder:
    """Writes a run folder as data arrives, first removing the files of an earlier run in it.

    A sample is labelled with the step in force when it was taken (its device time mapped to the
    host clock by the smallest recent arrival delay), so a sample that arrives late keeps its step.
    """

    #: Samples over which the smallest arrival delay is taken (about 30 s at 7.5 Hz).
    DELAY_WINDOW = 256
    #: A sample counts as taken before a step began when its mapped time is this much earlier (s).
    STEP_TOLERANCE_S = 0.002

    def __init__(self, out_dir: str | Path, label_names=()):
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        for name in RUN_FILES:
            (self.out_dir / name).unlink(missing_ok=True)
        self.label_names = list(label_names)
        self._pressure = open(self.out_dir / "pressure.csv", "w", encoding="ascii", newline="")
        self._camera = open(self.out_dir / "camera.csv", "w", encoding="ascii", newline="")
        self._events = open(self.out_dir / "events.csv", "w", encoding="ascii", newline="")
        self._pressure.write(",".join(PRESSURE_BASE + self.label_names) + "\n")
        self._camera.write(",".join(COLUMNS["camera.csv"]) + "\n")
        self._events.write(",".join(COLUMNS["events.csv"]) + "\n")
        for fh in (self._pressure, self._camera, self._events):
            fh.flush()
        self._step = ("-1", "," * len(self.label_names))
        self._steps: collections.deque = collections.deque([(-math.inf, self._step)], maxlen=64)
        self._delays: collections.deque = collections.deque()  # (index, delay), increasing delay
        self._n_rx = 0
        self.t0_dev_s: float | None = None
        self.t0_host_s: float | None = None
        self.samples = 0
        self.camera_frames = 0
        self.watchdog_events = 0
        self.last_t_s = 0.0

    def set_step(self, step: int, labels: dict | None = None,
                 t_host_s: float | None = None) -> None:
        """Step (-1 outside the schedule) in force from host-clock time ``t_host_s`` on (default:
        for the samples that arrive from now on)."""
        labels = labels or {}
        text = "".join("," + format_cell(labels.get(n, "")) for n in self.label_names)
        self._step = (str(int(step)), text)
        self._steps.append((-math.inf if t_host_s is None else float(t_host_s), self._step))

    def _step_of(self, rx: Received) -> tuple[str, str]:
        delay = rx.t_host_s - rx.t_dev_s
        q, i = self._delays, self._n_rx
        self._n_rx += 1
        while q and q[-1][1] >= delay:
            q.pop()
        q.append((i, delay))
        if q[0][0] <= i - self.DELAY_WINDOW:
            q.popleft()
        t_taken = rx.t_dev_s + q[0][1]
        for t_from, step in reversed(self._steps):
            if t_taken >= t_from - self.STEP_TOLERANCE_S:
                return step
        return self._steps[0][1]

    def on_received(self, rx: Received) -> None:
        """A sample or event from the client's reader thread: appended to its file."""
        msg = rx.msg
        if isinstance(msg, P.Sample):
            if self.t0_dev_s is None:
                self.t0_dev_s, self.t0_host_s = rx.t_dev_s, rx.t_host_s
            step, labels = self._step_of(rx)
            t = rx.t_dev_s - self.t0_dev_s
            self.last_t_s = t
            self._pressure.write(
                f"{t:.3f},{msg.seq},{msg.t_ms},{P.format_e4(msg.p_cmd_e4)},"
                f"{P.format_e4(msg.p_meas_e4)},{msg.adc},{msg.led},{msg.state},{step}{labels}\n")
            self._pressure.flush()
            self.samples += 1
        elif self.t0_dev_s is not None:
            if isinstance(msg, P.Event):
                value = "" if msg.value is None else str(msg.value)
                self.watchdog_events += msg.kind == "WDT"
                self._event(rx.t_dev_s - self.t0_dev_s, "rig", msg.kind, value)
            elif isinstance(msg, P.Hello):
                self.clock_reset()
                self._event(self.last_t_s, "rig", "HELLO", f"boot {msg.boot_id}")

    def clock_reset(self) -> None:
        """The device clock may have jumped (a reboot, a reconnect): map it afresh."""
        self._delays.clear()

    def _event(self, t_s: float, source: str, kind: str, value) -> None:
        self._events.write(f"{t_s:.3f},{source},{kind},{format_cell(value)}\n")
        self._events.flush()

    def host_event(self, t_host_s: float, kind: str, value) -> None:
        """A host action at client-clock time ``t_host_s``."""
        if self.t0_host_s is not None:
            self._event(t_host_s - self.t0_host_s, "host", kind, value)

    def camera(self, rows: np.ndarray) -> None:
        """Camera rows ``(t_cam_s, h_mm, led)``, appended to ``camera.csv``."""
        if rows.size:
            self._camera.write("".join(f"{t:.4f},{h:.3f},{int(led)}\n" for t, h, led in rows))
            self._camera.flush()
            self.camera_frames += len(rows)

    def close(self) -> None:
        for fh in (self._pressure, self._camera, self._events):
            fh.close()

    def write_meta(self, meta: dict) -> None:
        """Write ``run.json`` atomically (strict JSON)."""
        write_json(self.out_dir / "run.json", meta)


class FileCamera:
    """Camera source that tails a CSV ``t_cam_s,h_mm,led`` written by another program.

    Malformed rows are skipped (``bad_rows``), and so are the rows already in the file when the
    camera is created: an earlier run's, whose blinks would not sync.
    """

    header = "t_cam_s,h_mm,led"

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._fh = None
        self._buf = b""
        self._header_seen = False
        self.bad_rows = 0
        self.appeared = False
        self.rows = 0
        self.skipped_rows = len(self.poll())
        self.rows = self.bad_rows = 0

    def poll(self) -> np.ndarray:
        """The rows completed since the last call, shape (n, 3)."""
        if self._fh is None:
            if not self.path.is_file():
                return np.zeros((0, 3))
            self._fh = open(self.path, "rb")
            self.appeared = True
        self._buf += self._fh.read()
        *lines, self._buf = self._buf.split(b"\n")
        rows = []
        for raw in lines:
            text = raw.decode("ascii", "replace").strip()
            if not self._header_seen:
                if text != self.header:
                    raise DataError(f"{self.path}: row 1: expected header {self.header!r}, "
                                    f"got {text!r}")
                self._header_seen = True
                continue
            parts = text.split(",")
            try:
                t, h, led = float(parts[0]), float(parts[1]), int(parts[2])
                if (len(parts) != 3 or led not in (0, 1)
                        or not (math.isfinite(t) and math.isfinite(h))):
                    raise ValueError(text)
            except (ValueError, IndexError):
                self.bad_rows += 1
                continue
            rows.append((t, h, led))
        self.rows += len(rows)
        return np.asarray(rows, dtype=float).reshape(-1, 3)

    def close(self) -> np.ndarray:
        """Read what is left, stop tailing; returns the last rows."""
        rows = self.poll()
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        return rows

    def describe(self) -> dict:
        return {"kind": "file", "path": str(self.path), "bad_rows": self.bad_rows,
                "rows_before_run": self.skipped_rows}

    def warning(self) -> str:
        """What went wrong with the camera file, for ``run.json`` (``""`` when nothing did)."""
        if not self.appeared:
            return (f"camera file {self.path} never appeared: no camera frames were recorded, "
                    f"so there is no synced table (merged.csv)")
        if not self.rows:
            return f"camera file {self.path} held no camera frames"
        return ""
