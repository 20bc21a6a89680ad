"""Recorded runs: drive a command sequence through the client and record everything.

:func:`run_sequence` is the generic runner (:class:`RunSequence`, a small state machine a test
can drive step by step): it streams samples, blinks the sync LED, walks a
:class:`Schedule` of set points (or asks a per-sample ``policy`` for the set point, e.g. a
position controller), and records as it goes. :func:`characterise` records a characterisation
on top of it: seed 000's staircase protocol (II-B) or a continuous excitation (sine,
amplitude-modulated sine with nested minor loops, random walk; :mod:`softact.identify.excitation`);
it is also the ``softact characterise`` command.

A run folder holds

================  ================================================================================
``pressure.csv``  every sample, appended and flushed the moment it arrives;
``camera.csv``    every camera frame (camera clock), appended as frames come in;
``events.csv``    LED edges and watchdog vents reported by the firmware, host actions;
``merged.csv``    the synced table: each sample of the schedule with the camera position
                  interpolated at its time (camera clock mapped to rig time by the LED blinks);
``run.json``      settings, firmware identity, link counts (corrupt lines, lost samples, gaps),
                  the clock fit, warnings and how the run ended; rewritten (atomically) at
                  least once a second as the run goes; ``table`` names the synced table
                  (``merged.csv``) once it exists.
================  ================================================================================

A crash or kill loses nothing already received; ``run.json`` then still says ``"running"`` and
:func:`load_run` recounts the rows from the files. A new run in a folder first removes the files
of the one before (``run.json`` first), so nothing of an earlier run can be read as this one's.

Examples
--------
>>> import tempfile
>>> from softact.identify.excitation import staircase
>>> out = tempfile.mkdtemp()
>>> res = characterise("sim://?seed=3", loops=(0.02,), step=0.01, dwell_s=1.0,
...                    out_dir=out, progress=False, blink=(100, 100, 2), settle_s=0.5)
>>> res.status, list(res.merged.columns[:5])
('complete', ['t_s', 'p_cmd_bar', 'p_meas_bar', 'h_mm', 'led'])
>>> float(res.merged["p_cmd_bar"].max()), res.meta["counts"]["lost_samples"]
(0.02, 0)
"""

from __future__ import annotations

import collections
import io
import math
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable
from urllib.parse import parse_qs, urlsplit

import numpy as np
import pandas as pd
from tqdm import tqdm

import softact
from softact.files import check_output_dir, open_atomic, read_json, unusable, write_json
from softact.errors import DataError, MissingFileError, UsageError, show
from softact.identify.excitation import Staircase, Waveform, waveform
from softact.rig import protocol as P
from softact.rig import sync
from softact.rig.client import (Received, RigClient, RigDisconnected, RigError,
                               RigReconnectFailed, RigTimeout)
from softact.rig.sim import VirtualCamera, parse_sim_url

__all__ = ["Schedule", "Tick", "RecordedRun", "FileCamera", "Recorder", "RunSequence",
           "run_sequence", "characterise", "load_run", "find_run_csv", "COLUMNS", "RUN_FILES",
           "RUN_SCHEMA_VERSION"]

RUN_SCHEMA_VERSION = 1
#: The files a run writes into its folder (``run.json`` first: it is removed first).
RUN_FILES = ("run.json", "pressure.csv", "camera.csv", "events.csv", "merged.csv")

#: Column descriptions (with units) of the files in a run folder.
COLUMNS = {
    "pressure.csv": {
        "t_s": "rig time since the first recorded sample (device clock), s",
        "seq": "sample sequence number (gaps = lost samples)",
        "t_dev_ms": "device clock, ms since boot",
        "p_cmd_bar": "set point the firmware was applying, bar",
        "p_meas_bar": "measured pressure, bar",
        "adc_counts": "raw pressure-sensor reading, counts (16 bit)",
        "led": "sync LED, 0/1",
        "state": "I idle, A active, V vented by command, W vented by watchdog",
        "step": "schedule step (0-based); -1 outside the schedule",
    },
    "camera.csv": {
        "t_cam_s": "camera clock, s",
        "h_mm": "apex position, mm",
        "led": "LED seen by the camera, 0/1",
    },
    "events.csv": {
        "t_s": "rig time, s (host events: host clock aligned at the first sample)",
        "source": "rig (reported by the firmware) or host",
        "kind": "LED, WDT, HELLO (rig); SET, VENT, BLINK, PHASE, LINK, ERROR (host)",
        "value": "LED state, set point (bar), phase name or message",
    },
    "merged.csv": {
        "t_s": "rig time since the first recorded sample, s",
        "p_cmd_bar": "set point the firmware was applying, bar",
        "p_meas_bar": "measured pressure, bar",
        "h_mm": "camera apex position interpolated at t_s (camera clock mapped to rig time), mm",
        "led": "sync LED, 0/1",
        "step": "schedule step (0-based)",
    },
}
_PRESSURE_BASE = list(COLUMNS["pressure.csv"])
_MERGED_BASE = list(COLUMNS["merged.csv"])


# ----------------------------------------------------------------------------- schedules
@dataclass(frozen=True)
class Schedule:
    """A sample-and-hold command sequence: step ``k`` starts at ``t_s[k]`` (s from the start).

    Attributes
    ----------
    t_s : ndarray
        Step start times, ascending from 0 (s).
    duration_s : float
        End of the last step (s).
    p_cmd_bar : ndarray or None
        Set point per step (bar); ``None`` when a policy computes the set point per sample.
    labels : dict of str -> ndarray
        Per-step values recorded with every sample, e.g. ``loop`` or ``h_target_mm``.
    """

    t_s: np.ndarray
    duration_s: float
    p_cmd_bar: np.ndarray | None = None
    labels: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=float).reshape(-1)
        object.__setattr__(self, "t_s", t)
        if t.size == 0 or t[0] != 0 or np.any(np.diff(t) <= 0) or not np.isfinite(t).all():
            raise ValueError("Schedule.t_s: expected finite, strictly ascending times from 0")
        if not (math.isfinite(self.duration_s) and self.duration_s > t[-1]):
            raise ValueError(f"Schedule.duration_s = {self.duration_s} must exceed the last "
                             f"step start {t[-1]}")
        if self.p_cmd_bar is not None:
            p = np.asarray(self.p_cmd_bar, dtype=float).reshape(-1)
            if p.size != t.size or not np.isfinite(p).all():
                raise ValueError(f"Schedule.p_cmd_bar: expected {t.size} finite set points")
            object.__setattr__(self, "p_cmd_bar", p)
        labels = {}
        for name, values in self.labels.items():
            arr = np.asarray(values).reshape(-1)
            if arr.size != t.size:
                raise ValueError(f"Schedule.labels[{name!r}]: expected {t.size} values")
            if name in _PRESSURE_BASE or not name.replace("_", "").isalnum():
                raise ValueError(f"Schedule.labels: bad or reserved column name {name!r}")
            labels[name] = arr
        object.__setattr__(self, "labels", labels)

    @classmethod
    def from_staircase(cls, st: Staircase) -> "Schedule":
        """Seed 000's staircase protocol with the loop number as label."""
        return cls(st.t_s, st.duration_s, st.p_bar, {"loop": st.loop})

    @classmethod
    def from_waveform(cls, wf: Waveform) -> "Schedule":
        """Any waveform of :mod:`softact.identify.excitation`, with its loop (staircase) or cycle
        number as label."""
        return cls(wf.t_s, wf.duration_s, wf.p_bar,
                   {"loop" if wf.kind == "staircase" else "cycle": wf.cycle})

    @property
    def n_steps(self) -> int:
        return int(self.t_s.size)


@dataclass(frozen=True)
class Tick:
    """What a policy sees on each sample during the schedule.

    ``t_s`` is rig time since the schedule started; ``camera_t_cam_s``/``camera_h_mm`` the most
    recent camera frame received (camera clock, unsynced; NaN before the first).
    """

    step: int
    t_s: float
    sample: Received
    labels: dict
    camera_t_cam_s: float
    camera_h_mm: float


#: How long (s) a run records on after its end blinks while the camera has not yet shown them all
CAMERA_LAG_S = 5.0

#: A policy returns the set point (bar) to command now, or ``None`` to leave it.
Policy = Callable[[Tick], "float | None"]


# ----------------------------------------------------------------------------- camera sources
class FileCamera:
    """Camera source that tails a CSV ``t_cam_s,h_mm,led`` written by another program.

    Rows are taken as they are completed; malformed rows are counted in ``bad_rows`` and
    skipped (``load_run`` is strict about the recorded copy).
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

    def poll(self) -> np.ndarray:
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
                if len(parts) != 3 or led not in (0, 1) or not (math.isfinite(t) and math.isfinite(h)):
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
        return {"kind": "file", "path": str(self.path), "bad_rows": self.bad_rows}

    def warning(self) -> str:
        """What went wrong with the camera file, for ``run.json`` (``""`` when nothing did)."""
        if not self.appeared:
            return (f"camera file {self.path} never appeared: no camera frames were recorded, "
                    f"so there is no synced table (merged.csv)")
        if not self.rows:
            return f"camera file {self.path} held no camera frames"
        return ""


# ----------------------------------------------------------------------------- recorder
def _fmt(value) -> str:
    if isinstance(value, (bool, np.bool_)):
        return str(int(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return "" if math.isnan(value) else f"{float(value):.6g}"
    return str(value).replace(",", ";").replace("\n", " ")


class Recorder:
    """Writes a run folder as data arrives (flushed line by line).

    The client calls :meth:`on_received` from its reader thread for every sample and event;
    the runner sets the current step with :meth:`set_step` and adds camera rows and host events.
    The files of an earlier run in the folder (:data:`RUN_FILES`) are removed first.

    A sample is labelled with the step in force when it was taken, by its device time: the
    device clock is mapped to the host clock by the smallest recent arrival delay, so a sample
    that arrives late (a stalled link, a buffer) keeps the step of its own time.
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
        self._pressure.write(",".join(_PRESSURE_BASE + self.label_names) + "\n")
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
        """Step (and its labels) in force from host-clock time ``t_host_s`` on; -1 outside the
        schedule. Without ``t_host_s`` the step applies to the samples that arrive from now on."""
        labels = labels or {}
        text = "".join("," + _fmt(labels.get(n, "")) for n in self.label_names)
        self._step = (str(int(step)), text)
        self._steps.append((-math.inf if t_host_s is None else float(t_host_s), self._step))

    def _step_of(self, rx: Received) -> tuple[str, str]:
        """The step in force when the sample was taken (see the class docstring)."""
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
        self._events.write(f"{t_s:.3f},{source},{kind},{_fmt(value)}\n")
        self._events.flush()

    def host_event(self, t_host_s: float, kind: str, value) -> None:
        """A host action at client-clock time ``t_host_s``."""
        if self.t0_host_s is not None:
            self._event(t_host_s - self.t0_host_s, "host", kind, value)

    def camera(self, rows: np.ndarray) -> None:
        if rows.size:
            self._camera.write("".join(f"{t:.4f},{h:.3f},{int(led)}\n" for t, h, led in rows))
            self._camera.flush()
            self.camera_frames += len(rows)

    def close(self) -> None:
        for fh in (self._pressure, self._camera, self._events):
            fh.close()

    def write_meta(self, meta: dict) -> None:
        """Write ``run.json`` atomically (strict JSON: no NaN or infinity)."""
        write_json(self.out_dir / "run.json", meta)


# ----------------------------------------------------------------------------- results
@dataclass
class RecordedRun:
    """A run folder, loaded (:func:`load_run`) or as :func:`run_sequence` wrote it.

    ``clock`` is the camera-to-rig clock fit of the sync (``None`` when loaded, or when the run
    could not be synced).
    """

    path: Path
    meta: dict
    pressure: pd.DataFrame
    camera: pd.DataFrame
    events: pd.DataFrame
    merged: pd.DataFrame | None
    clock: sync.ClockMap | None = None

    @property
    def status(self) -> str:
        return self.meta["status"]


# ----------------------------------------------------------------------------- the runner
class _Stop(Exception):
    """Internal: end the schedule early with a status and message."""


def _resolve_camera(client: RigClient, camera):
    if camera == "auto":
        rig = client.virtual_rig
        return VirtualCamera(rig) if rig is not None and rig.camera is not None else None
    if camera is None or hasattr(camera, "poll"):
        return camera
    return FileCamera(camera)


class RunSequence:
    """One recorded run through an open client, as a small state machine.

    :meth:`step` moves the run on by one state and returns the new one; :meth:`run` steps until
    ``"done"`` and returns the :class:`RecordedRun`. The states:

    ``"connecting"``
        Stream on, wait for the first sample, vent, ``settle_s`` of baseline, start blinks.
    ``"running"``
        The schedule, from the next step not yet commanded (each step's set point at its start,
        or the ``policy`` asked on every sample).
    ``"reconnecting"``
        The link was lost during the schedule: reconnect (finding the port again), then vent and
        stop (``on_disconnect="abort"``, or a second loss) or resume the schedule.
    ``"venting"``
        After a complete schedule: vent, ``settle_s`` of baseline and the end blinks; after a
        failure: the rig is vented as it can be. Then the files are closed, the camera synced
        to the rig and ``run.json`` written.
    ``"done"``
        :attr:`result` holds the run folder as written.

    An expected failure (a lost link, a silent rig, a refused command) ends the run with status
    ``"error"`` and its message; Ctrl-C (``"interrupted"``) and any other exception (e.g. a
    failing policy) end it the same way and are then raised again. Parameters as in
    :func:`run_sequence`.

    Examples
    --------
    >>> import tempfile
    >>> from softact.identify.excitation import staircase
    >>> schedule = Schedule.from_staircase(staircase(loops=(0.01,), step=0.01, dwell_s=0.5,
    ...                                                  peak_dwell_s=0.5))
    >>> with RigClient("sim://?seed=5") as client:
    ...     seq = RunSequence(client, schedule, tempfile.mkdtemp(), rate_hz=7.5, settle_s=0.3,
    ...                       blink=(100, 100, 2), progress=False)
    ...     states = [seq.state] + [seq.step() for _ in range(3)]
    >>> states, seq.result.status
    (['connecting', 'running', 'venting', 'done'], 'complete')
    """

    CONNECTING, RUNNING, RECONNECTING, VENTING, DONE = (
        "connecting", "running", "reconnecting", "venting", "done")

    def __init__(self, client: RigClient, schedule: Schedule, out_dir: str | Path, *,
                 policy: Policy | None = None, camera="auto", rate_hz: float = 7.5,
                 blink: tuple[int, int, int] = (500, 500, 3), settle_s: float = 2.0,
                 stall_abort_s: float = 10.0, on_disconnect: str = "abort",
                 progress: bool = True, kind: str = "sequence",
                 settings: dict | None = None) -> None:
        if on_disconnect not in ("abort", "resume"):
            raise ValueError(f"on_disconnect: expected 'abort' or 'resume', got {on_disconnect!r}")
        if schedule.p_cmd_bar is None and policy is None:
            raise ValueError("schedule has no set points (p_cmd_bar) and no policy was given")
        lo, hi = client.p_range_bar
        if schedule.p_cmd_bar is not None:
            bad = np.flatnonzero((schedule.p_cmd_bar < lo) | (schedule.p_cmd_bar > hi))
            if bad.size:
                note = f" ({client.limit_note})" if client.limit_note else ""
                raise UsageError(f"schedule step {bad[0]}: set point "
                                 f"{show(schedule.p_cmd_bar[bad[0]])} bar outside the range "
                                 f"[{lo:g}, {hi:g}] bar{note}")
        self.client, self.schedule, self.policy = client, schedule, policy
        self.rate_hz, self.blink, self.settle_s = rate_hz, blink, settle_s
        self.stall_abort_s, self.on_disconnect = stall_abort_s, on_disconnect
        self.out_dir = check_output_dir(out_dir, option="out_dir")
        self.cam = _resolve_camera(client, camera)
        if self.cam is not None and hasattr(self.cam, "start"):  # a live camera: opened first
            self.out_dir.mkdir(parents=True, exist_ok=True)
            self.cam.start(self.out_dir / "camera_live.csv")
        self.rec = Recorder(self.out_dir, schedule.labels)
        self.meta = self._start_meta(kind, settings)
        self.notes = [client.limit_note] if client.limit_note else []
        if self.notes:
            self.meta["warnings"] = self.notes
        self.rec.write_meta(self.meta)
        self.bar = tqdm(total=round(schedule.duration_s), unit="s",
                        desc=f"{kind} {self.out_dir.name}", disable=not progress, leave=False)
        self.status, self.message = "complete", ""
        self.state = self.CONNECTING
        self.result: RecordedRun | None = None
        self._last_sample: float | None = None
        self._last_cmd: float | None = None
        self._cam_t = self._cam_h = math.nan
        self._cam_led, self._cam_blinks = 0, 0
        self._step = -1
        self._next_step = 0
        self._sched_t0: float | None = None
        self._next_meta = 0.0
        self._lost: tuple[float, BaseException] | None = None
        self._reconnected = False
        self._raise: BaseException | None = None
        client.add_listener(self.rec.on_received)

    def _start_meta(self, kind: str, settings: dict | None) -> dict:
        client, schedule, blink = self.client, self.schedule, self.blink
        return {
            "schema_version": RUN_SCHEMA_VERSION,
            "kind": kind,
            "status": "running",
            "message": "",
            "port": client.url,
            "virtual": client.is_virtual,
            "settings": dict(settings or {}),
            "runner": {"rate_hz": self.rate_hz, "blink_on_ms": blink[0], "blink_off_ms": blink[1],
                       "blink_count": blink[2], "settle_s": self.settle_s,
                       "stall_abort_s": self.stall_abort_s, "on_disconnect": self.on_disconnect,
                       "policy": None if self.policy is None else
                       getattr(self.policy, "__name__", type(self.policy).__name__)},
            "firmware": client.hello.as_dict() if client.hello else None,
            "virtual_rig": client.virtual_rig.describe() if client.virtual_rig is not None
            else None,
            "camera": self.cam.describe() if self.cam is not None else None,
            "schedule": {"steps": schedule.n_steps, "duration_s": schedule.duration_s,
                         "labels": list(schedule.labels), "start_s": None, "end_s": None},
            "software": {"softact": softact.__version__},
        }

    # ------------------------------------------------------------------ the states
    def run(self) -> RecordedRun:
        """Step until ``"done"``; the run folder as written."""
        while self.state != self.DONE:
            self.step()
        return self.result

    def step(self) -> str:
        """Move the run on by one state; returns the new state."""
        handlers = {self.CONNECTING: self._connecting, self.RUNNING: self._running,
                    self.RECONNECTING: self._reconnecting}
        if self.state == self.VENTING:
            self.state = self._venting()
            if self._raise is not None:
                raise self._raise
        elif self.state in handlers:
            try:
                self.state = handlers[self.state]()
            except BaseException as exc:  # noqa: BLE001 - every end is recorded, then vented
                self._record_failure(exc)
                self.state = self.VENTING
        else:
            raise RuntimeError(f"the run is {self.state}: nothing left to step")
        return self.state

    def _connecting(self) -> str:
        client, rec = self.client, self.rec
        client.stream(True, self.rate_hz)
        first = client.wait_sample(max(5.0 / self.rate_hz, 2.0))
        if first is None:
            raise _Stop("error", "no samples after STREAM: check the firmware")
        self._last_sample = client.clock()
        self._vent_event()
        rec.host_event(client.clock(), "PHASE", "baseline")
        self._pump(client.clock() + self.settle_s)
        self._blinks("start blinks")
        rec.host_event(client.clock(), "PHASE", "schedule")
        self._sched_t0 = client.clock()
        self.meta["schedule"]["start_s"] = rec.last_t_s
        return self.RUNNING

    def _running(self) -> str:
        try:
            self._schedule_steps()
        except RigDisconnected as exc:
            if self._reconnected:  # a second loss is not resumed
                raise
            self._lost = (self.rec.last_t_s, exc)
            return self.RECONNECTING
        return self.VENTING

    def _reconnecting(self) -> str:
        client, rec = self.client, self.rec
        lost_at, exc = self._lost
        client.reconnect()
        rec.clock_reset()
        rec.host_event(client.clock(), "LINK", f"lost at t = {lost_at:.3f} s and "
                                               f"reconnected: {exc}")
        self._last_sample = client.clock()
        self._reconnected = True
        if self.on_disconnect == "abort":
            self._after_reconnect()
            raise _Stop("error", f"link lost at t = {lost_at:.3f} s ({exc}); reconnected, rig "
                                 f"vented, run stopped")
        k = max(self._step, 0)
        if self.schedule.p_cmd_bar is not None:
            self._command(float(self.schedule.p_cmd_bar[k]))
        self._next_step = k + 1
        return self.RUNNING

    def _venting(self) -> str:
        if self.status == "complete":
            try:
                self._wind_down()
            except BaseException as exc:  # noqa: BLE001 - recorded like any other end
                self._record_failure(exc)
        self._finish()
        return self.DONE

    def _wind_down(self) -> None:
        """After the schedule: vent, baseline and the end blinks."""
        client, rec = self.client, self.rec
        self.meta["schedule"]["end_s"] = rec.last_t_s
        rec.set_step(-1, t_host_s=client.clock())
        self._step = -1
        self._vent_event()
        rec.host_event(client.clock(), "PHASE", "baseline")
        self._pump(client.clock() + self.settle_s)
        self._blinks("end blinks")
        self._await_camera()

    def _count_blinks(self, led: np.ndarray) -> None:
        """Count the blinks the camera has shown whole (LED on, then off again)."""
        if led.size:
            prev = np.concatenate(([self._cam_led], led[:-1]))
            self._cam_blinks += int(np.count_nonzero((prev == 1) & (led == 0)))
            self._cam_led = int(led[-1])

    def _await_camera(self) -> None:
        """Record on until the camera has shown every blink commanded (both sets, whole), for at
        most ``CAMERA_LAG_S`` more: a camera written by another program, or tracked live, lags
        the rig, and one that had not caught up with the end blinks would not sync. A camera
        that hands over its frames whole when closed (the virtual rig's) is not waited for."""
        if self.cam is None or not getattr(self.cam, "lags", True):
            return
        client = self.client
        until = client.clock() + CAMERA_LAG_S
        while self._cam_blinks < 2 * self.blink[2] and not client.reached(until):
            self._pump(min(client.clock() + 0.1, until))

    # ------------------------------------------------------------------ failures
    def _record_failure(self, exc: BaseException) -> None:
        lost_at = self.rec.last_t_s
        if isinstance(exc, _Stop):
            self.status, self.message = exc.args
        elif isinstance(exc, RigReconnectFailed):  # the deadline is spent: no second attempt
            self.status, self.message = "error", f"link lost at t = {lost_at:.3f} s: {exc}"
        elif isinstance(exc, RigDisconnected):
            try:
                self.client.reconnect()
                self.rec.clock_reset()
                self._after_reconnect()
                self.status, self.message = "error", (f"link lost at t = {lost_at:.3f} s "
                                                      f"({exc}); reconnected, rig vented, run "
                                                      f"stopped")
            except RigError as again:
                self.status, self.message = "error", f"link lost at t = {lost_at:.3f} s: {again}"
        elif isinstance(exc, (RigError, OSError, ValueError)):
            self.status, self.message = "error", f"{type(exc).__name__}: {exc}"
        elif isinstance(exc, KeyboardInterrupt):
            self.status, self.message = "interrupted", "interrupted by the user"
            self._raise = exc
        else:  # e.g. a failing policy: record, vent, then let it propagate
            self.status, self.message = "error", f"{type(exc).__name__}: {exc}"
            self._raise = exc

    # ------------------------------------------------------------------ the parts
    def _command(self, p: float) -> None:
        applied = self.client.set_pressure(p)
        self._last_cmd = applied
        self.rec.host_event(self.client.clock(), "SET", applied)

    def _vent_event(self) -> None:
        self.client.vent()
        self.rec.host_event(self.client.clock(), "VENT", 0.0)

    def _pump(self, until: float) -> None:
        """Process samples and camera frames until the client clock reaches ``until``."""
        client, rec, cam = self.client, self.rec, self.cam
        while not client.reached(until):
            rx = client.wait_sample(min(until - client.clock(), self.stall_abort_s))
            if cam is not None:
                rows = cam.poll()
                if rows.size:
                    rec.camera(rows)
                    self._cam_t, self._cam_h = float(rows[-1, 0]), float(rows[-1, 1])
                    self._count_blinks(rows[:, 2])
            now = client.clock()
            if rx is None:
                last = self._last_sample
                if last is not None and now - last >= self.stall_abort_s:
                    raise _Stop("error", f"no samples for {now - last:.1f} s: rig not responding")
                continue
            self._last_sample = now
            if self._sched_t0 is not None and self._step >= 0:
                self._on_sample(rx, now - self._sched_t0)
            if time.monotonic() >= self._next_meta:  # at most 1 s (wall) stale
                self._next_meta = time.monotonic() + 1.0
                self.meta["counts"] = _counts(client, rec, cam)
                rec.write_meta(self.meta)

    def _on_sample(self, rx: Received, t_sched: float) -> None:
        """During the schedule: move the progress bar, ask the policy."""
        self.bar.update(max(0, min(int(t_sched), self.bar.total) - self.bar.n))
        if self.policy is None:
            return
        k = self._step
        labels = {n: v[k] for n, v in self.schedule.labels.items()}
        p = self.policy(Tick(k, t_sched, rx, labels, self._cam_t, self._cam_h))
        if p is not None and (self._last_cmd is None or abs(p - self._last_cmd) >= 5e-5):
            self._command(p)

    def _blinks(self, phase: str) -> None:
        client, rec, blink = self.client, self.rec, self.blink
        rec.host_event(client.clock(), "PHASE", phase)
        rec.host_event(client.clock(), "BLINK", blink[2])
        try:
            client.blink(*blink)
        except RigTimeout as exc:  # not retried; whether it blinked shows in the sync
            rec.host_event(client.clock(), "ERROR", f"BLINK reply lost: {exc}")
        self._pump(client.clock() + blink[2] * (blink[0] + blink[1]) / 1000.0 + 0.5)

    def _schedule_steps(self) -> None:
        schedule, client = self.schedule, self.client
        for k in range(self._next_step, schedule.n_steps):
            self._pump(self._sched_t0 + schedule.t_s[k])
            labels = {n: v[k] for n, v in schedule.labels.items()}
            self.rec.set_step(k, labels, client.clock())
            self._step = k
            self._next_step = k + 1
            if schedule.p_cmd_bar is not None:
                self._command(float(schedule.p_cmd_bar[k]))
        self._pump(self._sched_t0 + schedule.duration_s)

    def _after_reconnect(self) -> None:
        """Vent, and record a little so the samples lost meanwhile show as a gap."""
        self.rec.set_step(-1, t_host_s=self.client.clock())
        self._step = -1
        self._vent_event()
        self._pump(self.client.clock() + 3.0 / self.rate_hz)

    def _finish(self) -> None:
        """Vent (quietly), close the files, sync the camera, write ``run.json``; the result."""
        client, rec, cam, meta = self.client, self.rec, self.cam, self.meta
        self.bar.close()
        rec.set_step(-1, t_host_s=client.clock())
        if self.status != "complete":
            rec.host_event(client.clock(), "ERROR", self.message)
        vented = _vent_quietly(client)
        if vented and self.status != "complete":
            rec.host_event(client.clock(), "VENT", 0.0)
        client.remove_listener(rec.on_received)
        if cam is not None:
            rec.camera(cam.close())
        rec.close()
        meta.update(status=self.status, message=self.message)
        meta["vented"] = vented if vented else (
            "not confirmed (link down); the firmware watchdog vents after "
            f"{client.hello.wdt_ms if client.hello else 1000} ms without commands")
        meta["counts"] = _counts(client, rec, cam)
        meta["corrupt_reasons"] = dict(client.stats.corrupt_reasons)
        meta["gaps"] = [asdict(g) for g in client.stats.gaps]
        if cam is not None:
            meta["camera"] = cam.describe()
            warning = cam.warning() if hasattr(cam, "warning") else ""
            if warning:
                self.notes.append(warning)
                meta["warnings"] = self.notes
        try:
            clock = _finalise(self.out_dir, meta, self.schedule)
        except ValueError as exc:
            clock = None
            meta["sync"] = {"error": f"could not merge: {exc}"}
        rec.write_meta(meta)
        self.result = load_run(self.out_dir)
        self.result.clock = clock


def run_sequence(client: RigClient, schedule: Schedule, out_dir: str | Path, *,
                 policy: Policy | None = None, camera="auto", rate_hz: float = 7.5,
                 blink: tuple[int, int, int] = (500, 500, 3), settle_s: float = 2.0,
                 stall_abort_s: float = 10.0, on_disconnect: str = "abort",
                 progress: bool = True, kind: str = "sequence",
                 settings: dict | None = None) -> RecordedRun:
    """Drive ``schedule`` through an open ``client`` and record everything into ``out_dir``.

    Order: stream on, vent, ``settle_s`` of baseline, start blinks, the schedule, vent,
    ``settle_s``, end blinks. Each step's set point is commanded at its start; with a
    ``policy`` the policy is asked on every sample instead (a returned set point is sent if it
    differs from the last one).

    Parameters
    ----------
    client : RigClient
        Open client (``sim://``, a pty or a real port).
    schedule : Schedule
    out_dir : path
        Run folder (created).
    policy : callable, optional
        ``policy(tick) -> float | None`` (see :class:`Tick`).
    camera : "auto", None, path or camera source
        ``"auto"``: the virtual rig's camera on ``sim://``, none otherwise; a path: a CSV being
        written by a camera program (:class:`FileCamera`); or any object with ``poll()``
        (new rows ``(t_cam_s, h_mm, led)``) and ``close()`` (the remaining rows); one with
        ``start(path)`` too (a live camera, :class:`softact.vision.live.LiveCamera`) is started
        with ``out_dir/camera_live.csv`` for its own full log. After the end blinks the run
        records on until the camera has shown them (at most :data:`CAMERA_LAG_S` more), unless
        the source says ``lags = False`` (it hands over every frame when closed).
    rate_hz : float
        Sample rate asked of the firmware.
    blink : (on_ms, off_ms, count)
        Sync blinks at the start and at the end.
    settle_s : float
        Vented baseline before the start blinks and after the schedule.
    stall_abort_s : float
        End the run with an error after this long without a sample.
    on_disconnect : "abort" or "resume"
        After a lost link the client reconnects; then either vent and end the run with an
        error, or resume the schedule (the lost samples show as a gap).
    progress : bool
        tqdm progress bar over the schedule.
    kind, settings : str, dict
        Recorded in ``run.json``.
    """
    return RunSequence(client, schedule, out_dir, policy=policy, camera=camera, rate_hz=rate_hz,
                       blink=blink, settle_s=settle_s, stall_abort_s=stall_abort_s,
                       on_disconnect=on_disconnect, progress=progress, kind=kind,
                       settings=settings).run()


def _vent_quietly(client: RigClient) -> bool:
    """Vent, trying for a few seconds (a stalled firmware may answer late)."""
    if not client.connected:
        return False
    try:
        client.command("VENT", timeout_s=1.0, retries=4)
        return True
    except RigError:
        return False


def _counts(client: RigClient, rec: Recorder, cam) -> dict:
    s = client.stats
    return {"samples_recorded": rec.samples, "camera_frames": rec.camera_frames,
            "camera_bad_rows": getattr(cam, "bad_rows", 0), "lines_ok": s.lines_ok,
            "lines_corrupt": s.lines_corrupt, "garbage_bytes": s.garbage_bytes,
            "overlong_lines": s.overflows, "lost_samples": s.lost_samples, "gaps": len(s.gaps),
            "timeouts": s.timeouts, "retries": s.retries, "late_replies": s.late_replies,
            "refused": s.refused, "reconnects": s.reconnects,
            "unsolicited_hello": s.unsolicited_hello, "watchdog_events": rec.watchdog_events}


def _finalise(out_dir: Path, meta: dict, schedule: Schedule) -> sync.ClockMap | None:
    """Sync the camera to the rig and write ``merged.csv``; results go into ``meta``."""
    pressure = _read_csv(out_dir / "pressure.csv", _PRESSURE_BASE + list(schedule.labels))
    camera = _read_csv(out_dir / "camera.csv", list(COLUMNS["camera.csv"]))
    events = _read_csv(out_dir / "events.csv", list(COLUMNS["events.csv"]))
    files = {"pressure.csv": {"rows": len(pressure), "columns": _columns("pressure.csv", schedule)},
             "camera.csv": {"rows": len(camera), "columns": COLUMNS["camera.csv"]},
             "events.csv": {"rows": len(events), "columns": COLUMNS["events.csv"]}}
    meta["files"] = files
    if camera.empty:
        meta["sync"] = {"error": "no camera frames"}
        return None
    led_ev = events[(events["source"] == "rig") & (events["kind"] == "LED")]
    rig_blinks = sync.event_blink_times(led_ev["t_s"].to_numpy(float),
                                        led_ev["value"].to_numpy(float))
    blink_cmds = events[(events["source"] == "host") & (events["kind"] == "BLINK")]
    expected = int(pd.to_numeric(blink_cmds["value"]).sum())
    source = "firmware LED events"
    if rig_blinks.size != expected:  # an event line was lost: try the samples' LED column
        sampled = sync.sampled_blink_times(pressure["t_s"].to_numpy(float),
                                           pressure["led"].to_numpy())
        if sampled.size == expected:
            rig_blinks, source = sampled, "samples (an LED event line was lost)"
    cam_blinks = sync.sampled_blink_times(camera["t_cam_s"].to_numpy(float), camera["led"].to_numpy())
    try:
        clock = sync.fit_clock(rig_blinks, cam_blinks)
    except ValueError as exc:
        meta["sync"] = {"error": str(exc)}
        return None
    meta["sync"] = {**clock.as_dict(), "rig_blinks_from": source}
    in_run = pressure[pressure["step"] >= 0]
    t_cam_rig = clock.to_rig(camera["t_cam_s"].to_numpy(float))
    order = np.argsort(t_cam_rig)
    t_cam_rig, h_cam = t_cam_rig[order], camera["h_mm"].to_numpy(float)[order]
    t = in_run["t_s"].to_numpy(float)
    h = np.interp(t, t_cam_rig, h_cam)
    idx = np.clip(np.searchsorted(t_cam_rig, t), 1, t_cam_rig.size - 1)
    nearest = np.minimum(np.abs(t - t_cam_rig[idx - 1]), np.abs(t_cam_rig[idx] - t))
    h[(nearest > 0.2) | (t < t_cam_rig[0]) | (t > t_cam_rig[-1])] = np.nan
    merged = pd.DataFrame({"t_s": t, "p_cmd_bar": in_run["p_cmd_bar"].to_numpy(float),
                           "p_meas_bar": in_run["p_meas_bar"].to_numpy(float), "h_mm": h,
                           "led": in_run["led"].to_numpy(int), "step": in_run["step"].to_numpy(int)})
    for name in schedule.labels:
        merged[name] = in_run[name].to_numpy()
    with open_atomic(out_dir / "merged.csv", "w", encoding="ascii", newline="") as fh:
        fh.write(",".join(merged.columns) + "\n")
        for row in merged.itertuples(index=False):
            t_s, p_cmd, p_meas, h_mm, led, step, *labels = row
            fh.write(f"{t_s:.3f},{p_cmd:.4f},{p_meas:.4f},{'' if math.isnan(h_mm) else f'{h_mm:.3f}'},"
                     f"{led},{step}" + "".join("," + _fmt(v) for v in labels) + "\n")
    files["merged.csv"] = {"rows": len(merged), "columns": _columns("merged.csv", schedule),
                           "h_mm_missing": int(np.isnan(h).sum())}
    meta["table"] = "merged.csv"
    return clock


def _columns(name: str, schedule: Schedule) -> dict:
    cols = dict(COLUMNS[name])
    for label in schedule.labels:
        cols[label] = "schedule label of the step"
    return cols


# ----------------------------------------------------------------------------- loading
_INT_COLS = {"seq", "t_dev_ms", "adc_counts", "led", "step"}
_TEXT_COLS = {"state", "source", "kind", "value"}
_FLOAT_COLS = {"t_s", "p_cmd_bar", "p_meas_bar", "h_mm", "t_cam_s"}
#: Allowed ranges of the integer columns, and allowed values of the coded text columns.
_INT_RANGE = {"seq": (0, 2**32 - 1), "t_dev_ms": (0, 2**32 - 1), "adc_counts": (0, 65535),
              "led": (0, 1), "step": (-1, 2**31 - 1)}
_CODES = {"state": set(P.STATES), "source": {"rig", "host"}}
_STATUSES = ("running", "complete", "error", "interrupted")


def _read_csv(path: Path, required: list[str]) -> pd.DataFrame:
    """Read a run CSV with typed columns; on any problem name the file, row and column.

    Rows are counted as file lines (the header is row 1). Floats must be finite and not so
    large that a sum of squares overflows (``h_mm`` and schedule labels may be empty); integers
    and codes must be in their ranges.
    """
    if not path.is_file():
        raise DataError(f"{path}: file missing (the run folder is incomplete)")
    with open(path, encoding="ascii", errors="replace") as fh:
        header = fh.readline().rstrip("\r\n").split(",")
    missing = [c for c in required if c not in header]
    if missing:
        raise DataError(f"{path}: row 1 (header): missing column(s) {missing}")
    doubled = sorted({c for c in header if header.count(c) > 1})
    if doubled:
        raise DataError(f"{path}: row 1 (header): column(s) {doubled} more than once")
    dtypes = {c: "int64" if c in _INT_COLS else str if c in _TEXT_COLS else "float64"
              for c in header if c in _INT_COLS | _TEXT_COLS | _FLOAT_COLS}
    nullable = [c for c in header if c not in _INT_COLS | _TEXT_COLS | _FLOAT_COLS] + ["h_mm"]
    raw = path.read_bytes()
    if raw and not raw.endswith(b"\n"):  # cut off by a crash mid-line: drop the fragment
        raw = raw[:raw.rfind(b"\n") + 1]
    try:  # fast path: the C parser with the expected types (pandas warns on some casts;
        # the checks below report them)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            frame = pd.read_csv(io.BytesIO(raw), dtype=dtypes, keep_default_na=False,
                                na_values={c: [""] for c in nullable})
        floats = [c for c in frame.columns if c in _FLOAT_COLS and c not in nullable]
        if list(frame.columns) != header or not frame[floats].notna().all().all():
            raise ValueError("empty number")
        for col in frame.columns:  # integer-valued labels (e.g. `loop`) as integers
            if (col not in dtypes and frame[col].notna().all()
                    and np.isfinite(frame[col]).all() and (frame[col] == frame[col].round()).all()
                    and (frame[col].abs() < 2**53).all()):
                frame[col] = frame[col].astype(np.int64)
    except (ValueError, TypeError, OverflowError, pd.errors.ParserError, UnicodeDecodeError):
        try:
            frame = pd.read_csv(io.BytesIO(raw), dtype=str, keep_default_na=False)
        except (ValueError, pd.errors.ParserError, UnicodeDecodeError) as exc:
            raise DataError(f"{path}: not a readable CSV: {' '.join(str(exc).split())}") from None
        frame = _typed(frame, path)
    _check_values(frame, path, nullable)
    return frame


def _row_of(mask) -> int:
    return int(np.argmax(np.asarray(mask))) + 2


def _typed(frame: pd.DataFrame, path: Path) -> pd.DataFrame:
    out = {}
    for col in frame.columns:
        values = frame[col]
        if col in _TEXT_COLS:
            out[col] = values
            continue
        empty = (values.str.strip() == "").to_numpy()
        num = pd.to_numeric(values.where(~empty, "nan"), errors="coerce").astype(float)
        bad = num.isna().to_numpy() & ~empty
        if bad.any():
            raise DataError(f"{path}: row {_row_of(bad)}, column {col!r}: not a number: "
                            f"{values.iloc[_row_of(bad) - 2]!r}")
        if (col in _FLOAT_COLS and col != "h_mm" or col in _INT_COLS) and empty.any():
            raise DataError(f"{path}: row {_row_of(empty)}, column {col!r}: empty")
        integral = bool(np.all(np.isfinite(num) & (num == np.round(num)) & (np.abs(num) < 2**53)))
        if col in _INT_COLS:
            if not integral:
                bad = ~(np.isfinite(num) & (num == np.round(num)) & (np.abs(num) < 2**53))
                raise DataError(f"{path}: row {_row_of(bad)}, column {col!r}: not an integer: "
                                f"{values.iloc[_row_of(bad) - 2]!r}")
            out[col] = num.astype(np.int64)
        elif col not in _FLOAT_COLS and integral:
            out[col] = num.astype(np.int64)  # an integer schedule label such as `loop`
        else:
            out[col] = num
    return pd.DataFrame(out, index=frame.index)


def _check_values(frame: pd.DataFrame, path: Path, nullable: list[str]) -> None:
    for col in frame.columns:
        values = frame[col]
        if col in _CODES:
            bad = ~values.isin(_CODES[col]).to_numpy()
            if bad.any():
                raise DataError(f"{path}: row {_row_of(bad)}, column {col!r}: expected one of "
                                f"{sorted(_CODES[col])}, got {values.iloc[_row_of(bad) - 2]!r}")
        elif col in _INT_RANGE:
            lo, hi = _INT_RANGE[col]
            bad = ((values < lo) | (values > hi)).to_numpy()
            if bad.any():
                raise DataError(f"{path}: row {_row_of(bad)}, column {col!r}: "
                                f"{show(values.iloc[_row_of(bad) - 2])} outside {lo}..{hi}")
        elif col not in _TEXT_COLS:
            found = unusable(values.to_numpy(float), allow_nan=col in nullable)
            if found:
                i, why = found
                raise DataError(f"{path}: row {i + 2}, column {col!r}: {why} "
                                f"({show(values.iloc[i])})")


def _read_meta(meta_path: Path) -> dict:
    """``run.json``, checked for the keys and types :func:`load_run` relies on."""
    if not meta_path.is_file():
        raise DataError(f"{meta_path}: file missing (not a run folder)")
    meta = read_json(meta_path, "run.json")
    if not isinstance(meta, dict):
        raise DataError(f"{meta_path}: expected a JSON object, got {type(meta).__name__}")
    for key in ("schema_version", "status", "schedule"):
        if key not in meta:
            raise DataError(f"{meta_path}: missing key {key!r}")
    if meta["schema_version"] != RUN_SCHEMA_VERSION:
        raise DataError(f"{meta_path}: schema_version {show(meta['schema_version'])} not "
                        f"supported (expected {RUN_SCHEMA_VERSION})")
    if meta["status"] not in _STATUSES:
        raise DataError(f"{meta_path}: status: expected one of {list(_STATUSES)}, got "
                        f"{show(meta['status'])}")
    sched = meta["schedule"]
    labels = sched.get("labels", []) if isinstance(sched, dict) else None
    if (not isinstance(labels, list)
            or not all(isinstance(n, str) and n.replace("_", "").isalnum() and n not in
                       _PRESSURE_BASE for n in labels) or len(set(labels)) != len(labels)):
        raise DataError(f"{meta_path}: schedule.labels: expected a list of distinct column "
                        f"names, got {show(labels if labels is not None else sched)}")
    for key in ("counts", "message", "table"):
        want = {"counts": dict, "message": str, "table": str}[key]
        if key in meta and not isinstance(meta[key], want):
            raise DataError(f"{meta_path}: {key}: expected a JSON "
                            f"{'object' if want is dict else 'string'}")
    if meta.get("table") not in (None, "merged.csv"):
        raise DataError(f"{meta_path}: table: expected 'merged.csv', got {show(meta['table'])}")
    return meta


def load_run(path: str | Path) -> RecordedRun:
    """Load and validate a run folder (``run.json`` plus its CSV files).

    Raises :class:`~softact.errors.DataError` naming the file, row, column and reason for
    anything malformed (:class:`~softact.errors.MissingFileError` for a missing file). A
    ``merged.csv`` that ``run.json`` does not name is refused: it would be another run's. For
    a run that never finished (``"running"``: killed or crashed) the sample and frame counts are
    taken from the files, which hold everything received.
    """
    path = Path(path)
    meta_path = path / "run.json"
    if not path.is_dir():
        raise MissingFileError(f"{path}: no such run folder")
    meta = _read_meta(meta_path)
    labels = list(meta["schedule"].get("labels", []))
    pressure = _read_csv(path / "pressure.csv", _PRESSURE_BASE + labels)
    camera = _read_csv(path / "camera.csv", list(COLUMNS["camera.csv"]))
    events = _read_csv(path / "events.csv", list(COLUMNS["events.csv"]))
    merged = None
    if meta.get("table") == "merged.csv":
        merged = _read_csv(path / "merged.csv", _MERGED_BASE + labels)
    elif (path / "merged.csv").exists():
        raise DataError(f"{path / 'merged.csv'}: not part of this run (run.json names no table): "
                        f"left from an earlier run? remove it, or record the run again")
    if meta["status"] == "running":
        meta["counts"] = {**meta.get("counts", {}), "samples_recorded": len(pressure),
                          "camera_frames": len(camera)}
        meta["counts_from_files"] = True
    return RecordedRun(path, meta, pressure, camera, events, merged)


def find_run_csv(path: str | Path, columns: tuple[str, ...] = ("t_s", "p_meas_bar", "h_mm")
                 ) -> Path:
    """The CSV to identify from: ``path`` itself, or the file in a run folder with ``columns``.

    In a run folder, a CSV named in ``run.json`` (any string value ending in ``.csv``) comes
    first, then the folder's other CSV files; the first whose header has all ``columns`` wins.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        If no CSV in the folder has the columns, its ``run.json`` is not valid JSON, or it is
        a recorded run (``run.json`` with a ``status``) that :func:`load_run`
        refuses.
    """
    path = Path(path)
    if path.is_file():
        return path
    if not path.is_dir():
        raise MissingFileError(f"{path}: no such file or run folder")
    named: list[Path] = []
    meta = path / "run.json"
    if meta.is_file():
        doc = read_json(meta, "run.json")
        if isinstance(doc, dict) and "status" in doc:  # a recorded run: validate it whole
            doc = load_run(path).meta

        def walk(node):
            if isinstance(node, dict):
                for value in node.values():
                    walk(value)
            elif isinstance(node, list):
                for value in node:
                    walk(value)
            elif isinstance(node, str) and node.endswith(".csv") and (path / node).is_file():
                named.append(path / node)
        walk(doc)
    candidates = named + sorted(p for p in path.glob("*.csv") if p not in named)
    for csv in candidates:
        with csv.open(encoding="utf-8", errors="replace") as fh:
            header = fh.readline().strip().split(",")
        if all(c in header for c in columns):
            return csv
    raise DataError(f"{path}: no CSV file with columns {list(columns)} "
                    f"(looked at {[c.name for c in candidates]})")


# ----------------------------------------------------------------------------- characterisation
def _with_seed(port: str, seed: int | None) -> str:
    parts = urlsplit(port)
    if parts.scheme.lower() != "sim" or seed is None:
        return port
    query = parse_qs(parts.query, keep_blank_values=True)
    if "seed" in query and int(query["seed"][-1]) != seed:
        raise ValueError(f"seed {seed} conflicts with the seed in {port!r}")
    if "seed" in query:
        return port
    q = f"seed={seed}" + (f"&{parts.query}" if parts.query else "")
    return f"{parts.scheme}://{parts.netloc}{parts.path}?{q}"


def characterise(port: str, *, loops=None, step: float | None = None, dwell_s: float | None = None,
                 peak_dwell_s: float | None = None, out_dir: str | Path, seed: int | None = None,
                 camera="auto", progress: bool = True, p_max_bar: float = 0.25,
                 wave: str | Waveform = "staircase", wave_params: dict | None = None,
                 **runner) -> RecordedRun:
    """A characterisation through ``port``, recorded into ``out_dir``.

    ``wave="staircase"`` (default) is a staircase (seed 000's protocol, II-B): ``loops``,
    ``step``, ``dwell_s`` (all three given; seed 000's: ``softact.protocols.seed000.SETUP``) and
    ``peak_dwell_s`` (default: ``dwell_s``) as in :func:`softact.identify.excitation.staircase`. ``"sine"``, ``"am-sine"`` and ``"random"`` are the
    continuous excitations of :mod:`softact.identify.excitation` with ``wave_params`` (or pass a
    :class:`~softact.identify.excitation.Waveform`). Every set point must lie within
    ``[0, p_max_bar]``. ``seed`` goes into a ``sim://`` URL that has none. Further keyword
    arguments go to :func:`run_sequence` (e.g. ``rate_hz``, up to the firmware's 50 Hz).

    Examples
    --------
    >>> import tempfile
    >>> res = characterise("sim://?seed=4", wave="sine", out_dir=tempfile.mkdtemp(),
    ...                    wave_params={"high": 0.1, "freq_hz": 0.5, "cycles": 2},
    ...                    rate_hz=20.0, progress=False, blink=(100, 100, 2), settle_s=0.5)
    >>> res.status, res.meta["settings"]["waveform"], int(res.merged["cycle"].max())
    ('complete', 'sine', 2)
    """
    if isinstance(wave, Waveform):
        wf = wave
        wf.check_limits(0.0, p_max_bar)
    elif wave == "staircase":
        if loops is None or step is None or dwell_s is None:
            raise ValueError("a staircase needs loops, step and dwell_s (seed 000's: "
                             "softact.protocols.seed000.SETUP)")
        peak = dwell_s if peak_dwell_s is None else peak_dwell_s
        wf = waveform("staircase", p_max=p_max_bar, loops=tuple(loops), step=step,
                      dwell_s=dwell_s, peak_dwell_s=peak)
    else:
        wf = waveform(wave, p_max=p_max_bar, **(wave_params or {}))
    url = _with_seed(port, seed)
    if urlsplit(url).scheme.lower() == "sim":
        seed = parse_sim_url(url)[0]
    if wf.kind == "staircase":  # the keys (and their order) of seed 000's runs
        settings = {"loops": wf.settings["loops"], "step_bar": wf.settings["step"],
                    "dwell_s": wf.settings["dwell_s"], "peak_dwell_s": wf.settings["peak_dwell_s"]}
    else:
        settings = {"waveform": wf.kind, **wf.settings}
    settings.update(seed=seed, p_max_bar=p_max_bar)
    with RigClient(url, p_range_bar=(0.0, p_max_bar)) as client:
        return run_sequence(client, Schedule.from_waveform(wf), out_dir, camera=camera,
                            progress=progress, kind="characterisation", settings=settings,
                            **runner)
