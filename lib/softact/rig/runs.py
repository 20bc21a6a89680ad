"""Recorded runs: drive a command sequence through the client and record everything.

:func:`run_sequence` is the generic runner: it streams samples, blinks the sync LED, walks a
:class:`Schedule` of set points (or asks a per-sample ``policy`` for the set point, e.g. a
position controller), and records as it goes. :func:`characterise` is seed 000's
characterisation protocol (II-B) on top of it, also the ``softact characterise`` command.

A run folder holds

``pressure.csv``  every sample, appended and flushed the moment it arrives;
``camera.csv``    every camera frame (camera clock), appended as frames come in;
``events.csv``    LED edges and watchdog vents reported by the firmware, host actions;
``merged.csv``    the synced table: each sample of the schedule with the camera position
                  interpolated at its time (camera clock mapped to rig time by the LED blinks);
``run.json``      settings, firmware identity, link counts (corrupt lines, lost samples, gaps),
                  the clock fit and how the run ended; rewritten as the run goes; ``table``
                  names the synced table (``merged.csv``) once it exists.

A crash or kill loses nothing already received; ``run.json`` then still says ``"running"``.

Examples
--------
>>> import tempfile
>>> from softact.excitation import staircase
>>> out = tempfile.mkdtemp()
>>> res = characterise("sim://?seed=3", loops=(0.02,), step=0.01, dwell_s=1.0,
...                    out_dir=out, progress=False, blink=(100, 100, 2), settle_s=0.5)
>>> res.status, list(res.merged.columns[:5])
('complete', ['t_s', 'p_cmd_bar', 'p_meas_bar', 'h_mm', 'led'])
>>> float(res.merged["p_cmd_bar"].max()), res.meta["counts"]["lost_samples"]
(0.02, 0)
"""

from __future__ import annotations

import io
import json
import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable
from urllib.parse import parse_qs, urlsplit

import numpy as np
import pandas as pd
from tqdm import tqdm

import softact
from softact.excitation import SEED000_LOOPS, Staircase, staircase
from softact.rig import protocol as P
from softact.rig import sync
from softact.rig.client import Received, RigClient, RigDisconnected, RigError, RigTimeout
from softact.rig.sim import VirtualCamera, parse_sim_url

__all__ = ["Schedule", "Tick", "RunResult", "Run", "FileCamera", "Recorder", "run_sequence",
           "characterise", "load_run", "COLUMNS", "SCHEMA_VERSION", "cli_characterise"]

SCHEMA_VERSION = 1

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

    def poll(self) -> np.ndarray:
        if self._fh is None:
            if not self.path.exists():
                return np.zeros((0, 3))
            self._fh = open(self.path, "rb")
        self._buf += self._fh.read()
        *lines, self._buf = self._buf.split(b"\n")
        rows = []
        for raw in lines:
            text = raw.decode("ascii", "replace").strip()
            if not self._header_seen:
                if text != self.header:
                    raise ValueError(f"{self.path}: row 1: expected header {self.header!r}, "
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
    """

    def __init__(self, out_dir: str | Path, label_names=()):
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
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
        self.t0_dev_s: float | None = None
        self.t0_host_s: float | None = None
        self.samples = 0
        self.camera_frames = 0
        self.watchdog_events = 0
        self.last_t_s = 0.0

    def set_step(self, step: int, labels: dict | None = None) -> None:
        """Step (and its labels) recorded with the samples that follow; -1 outside the schedule."""
        labels = labels or {}
        text = "".join("," + _fmt(labels.get(n, "")) for n in self.label_names)
        self._step = (str(int(step)), text)

    def on_received(self, rx: Received) -> None:
        msg = rx.msg
        if isinstance(msg, P.Sample):
            if self.t0_dev_s is None:
                self.t0_dev_s, self.t0_host_s = rx.t_dev_s, rx.t_host_s
            step, labels = self._step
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
                self._event(self.last_t_s, "rig", "HELLO", f"boot {msg.boot_id}")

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
        """Write ``run.json`` atomically."""
        tmp = self.out_dir / "run.json.tmp"
        tmp.write_text(json.dumps(meta, indent=2, sort_keys=False, default=_json_default) + "\n",
                       encoding="utf-8")
        os.replace(tmp, self.out_dir / "run.json")


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


# ----------------------------------------------------------------------------- results
@dataclass
class Run:
    """A loaded run folder."""

    path: Path
    meta: dict
    pressure: pd.DataFrame
    camera: pd.DataFrame
    events: pd.DataFrame
    merged: pd.DataFrame | None

    @property
    def status(self) -> str:
        return self.meta["status"]


@dataclass
class RunResult(Run):
    """What :func:`run_sequence` returns: the run as written, plus the clock fit."""

    clock: sync.ClockMap | None = None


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


def run_sequence(client: RigClient, schedule: Schedule, out_dir: str | Path, *,
                 policy: Policy | None = None, camera="auto", rate_hz: float = 7.5,
                 blink: tuple[int, int, int] = (500, 500, 3), settle_s: float = 2.0,
                 stall_abort_s: float = 10.0, on_disconnect: str = "abort",
                 progress: bool = True, kind: str = "sequence",
                 settings: dict | None = None) -> RunResult:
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
        with ``out_dir/camera_live.csv`` for its own full log.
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
    if on_disconnect not in ("abort", "resume"):
        raise ValueError(f"on_disconnect: expected 'abort' or 'resume', got {on_disconnect!r}")
    if schedule.p_cmd_bar is None and policy is None:
        raise ValueError("schedule has no set points (p_cmd_bar) and no policy was given")
    lo, hi = client.p_range_bar
    if schedule.p_cmd_bar is not None:
        bad = np.flatnonzero((schedule.p_cmd_bar < lo) | (schedule.p_cmd_bar > hi))
        if bad.size:
            raise ValueError(f"schedule step {bad[0]}: set point {schedule.p_cmd_bar[bad[0]]} bar "
                             f"outside the configured range [{lo:g}, {hi:g}] bar")
    out_dir = Path(out_dir)
    cam = _resolve_camera(client, camera)
    if cam is not None and hasattr(cam, "start"):  # a live camera: opened before recording
        out_dir.mkdir(parents=True, exist_ok=True)
        cam.start(out_dir / "camera_live.csv")
    rec = Recorder(out_dir, schedule.labels)
    meta = {
        "schema_version": SCHEMA_VERSION,
        "kind": kind,
        "status": "running",
        "message": "",
        "port": client.url,
        "virtual": client.is_virtual,
        "settings": dict(settings or {}),
        "runner": {"rate_hz": rate_hz, "blink_on_ms": blink[0], "blink_off_ms": blink[1],
                   "blink_count": blink[2], "settle_s": settle_s, "stall_abort_s": stall_abort_s,
                   "on_disconnect": on_disconnect, "policy": None if policy is None else
                   getattr(policy, "__name__", type(policy).__name__)},
        "firmware": client.hello.as_dict() if client.hello else None,
        "virtual_rig": client.virtual_rig.describe() if client.virtual_rig is not None else None,
        "camera": cam.describe() if cam is not None else None,
        "schedule": {"steps": schedule.n_steps, "duration_s": schedule.duration_s,
                     "labels": list(schedule.labels), "start_s": None, "end_s": None},
        "software": {"softact": softact.__version__},
    }
    rec.write_meta(meta)
    state = {"last_sample": None, "last_cmd": None, "cam_t": math.nan, "cam_h": math.nan,
             "step": -1, "sched_t0": None, "next_meta": 0.0, "vented": False}
    bar = tqdm(total=round(schedule.duration_s), unit="s", desc=f"{kind} {out_dir.name}",
               disable=not progress, leave=False)

    def command_set(p: float) -> None:
        applied = client.set_pressure(p)
        state["last_cmd"] = applied
        rec.host_event(client.clock(), "SET", applied)

    def pump(until: float) -> None:
        """Process samples and camera frames until the client clock reaches ``until``."""
        while True:
            if client.reached(until):
                return
            rx = client.wait_sample(min(until - client.clock(), stall_abort_s))
            if cam is not None:
                rows = cam.poll()
                if rows.size:
                    rec.camera(rows)
                    state["cam_t"], state["cam_h"] = float(rows[-1, 0]), float(rows[-1, 1])
            now = client.clock()
            if rx is None:
                last = state["last_sample"]
                if last is not None and now - last >= stall_abort_s:
                    raise _Stop("error", f"no samples for {now - last:.1f} s: rig not responding")
                continue
            state["last_sample"] = now
            if state["sched_t0"] is not None and state["step"] >= 0:
                t_sched = now - state["sched_t0"]
                bar.update(max(0, min(int(t_sched), bar.total) - bar.n))
                if policy is not None:
                    k = state["step"]
                    labels = {n: v[k] for n, v in schedule.labels.items()}
                    p = policy(Tick(k, t_sched, rx, labels, state["cam_t"], state["cam_h"]))
                    if p is not None and (state["last_cmd"] is None
                                          or abs(p - state["last_cmd"]) >= 5e-5):
                        command_set(p)
            if now >= state["next_meta"]:
                state["next_meta"] = now + 30.0
                meta["counts"] = _counts(client, rec, cam)
                rec.write_meta(meta)

    def blinks(phase: str) -> None:
        rec.host_event(client.clock(), "PHASE", phase)
        rec.host_event(client.clock(), "BLINK", blink[2])
        try:
            client.blink(*blink)
        except RigTimeout as exc:  # not retried; whether it blinked shows in the sync
            rec.host_event(client.clock(), "ERROR", f"BLINK reply lost: {exc}")
        pump(client.clock() + blink[2] * (blink[0] + blink[1]) / 1000.0 + 0.5)

    def schedule_steps(first: int) -> None:
        for k in range(first, schedule.n_steps):
            pump(state["sched_t0"] + schedule.t_s[k])
            labels = {n: v[k] for n, v in schedule.labels.items()}
            rec.set_step(k, labels)
            state["step"] = k
            if schedule.p_cmd_bar is not None:
                command_set(float(schedule.p_cmd_bar[k]))
        pump(state["sched_t0"] + schedule.duration_s)

    def after_reconnect() -> None:
        """Vent, and record a little so the samples lost meanwhile show as a gap."""
        rec.set_step(-1)
        state["step"] = -1
        client.vent()
        rec.host_event(client.clock(), "VENT", 0.0)
        pump(client.clock() + 3.0 / rate_hz)

    status, message = "complete", ""
    client.add_listener(rec.on_received)
    try:
        try:
            client.stream(True, rate_hz)
            first = client.wait_sample(max(5.0 / rate_hz, 2.0))
            if first is None:
                raise _Stop("error", "no samples after STREAM: check the firmware")
            state["last_sample"] = client.clock()
            client.vent()
            rec.host_event(client.clock(), "VENT", 0.0)
            rec.host_event(client.clock(), "PHASE", "baseline")
            pump(client.clock() + settle_s)
            blinks("start blinks")
            rec.host_event(client.clock(), "PHASE", "schedule")
            state["sched_t0"] = client.clock()
            meta["schedule"]["start_s"] = rec.last_t_s
            try:
                schedule_steps(0)
            except RigDisconnected as exc:
                lost_at = rec.last_t_s
                client.reconnect()
                rec.host_event(client.clock(), "LINK", f"lost at t = {lost_at:.3f} s and "
                                                        f"reconnected: {exc}")
                state["last_sample"] = client.clock()
                if on_disconnect == "abort":
                    after_reconnect()
                    raise _Stop("error", f"link lost at t = {lost_at:.3f} s ({exc}); reconnected, "
                                         f"rig vented, run stopped") from None
                k = max(state["step"], 0)
                if schedule.p_cmd_bar is not None:
                    command_set(float(schedule.p_cmd_bar[k]))
                schedule_steps(k + 1)
            meta["schedule"]["end_s"] = rec.last_t_s
            rec.set_step(-1)
            state["step"] = -1
            client.vent()
            rec.host_event(client.clock(), "VENT", 0.0)
            rec.host_event(client.clock(), "PHASE", "baseline")
            pump(client.clock() + settle_s)
            blinks("end blinks")
        except _Stop as stop:
            status, message = stop.args
        except RigDisconnected as exc:
            lost_at = rec.last_t_s
            try:
                client.reconnect()
                after_reconnect()
                status, message = "error", (f"link lost at t = {lost_at:.3f} s ({exc}); "
                                            f"reconnected, rig vented, run stopped")
            except RigError as again:
                status, message = "error", f"link lost at t = {lost_at:.3f} s: {again}"
        except (RigError, OSError, ValueError) as exc:
            status, message = "error", f"{type(exc).__name__}: {exc}"
        except KeyboardInterrupt:
            status, message = "interrupted", "interrupted by the user"
            raise
        except Exception as exc:  # e.g. a failing policy: record, vent, then let it propagate
            status, message = "error", f"{type(exc).__name__}: {exc}"
            raise
    finally:
        bar.close()
        rec.set_step(-1)
        if status != "complete":
            rec.host_event(client.clock(), "ERROR", message)
        state["vented"] = _vent_quietly(client)
        if state["vented"] and status != "complete":
            rec.host_event(client.clock(), "VENT", 0.0)
        client.remove_listener(rec.on_received)
        if cam is not None:
            rec.camera(cam.close())
        rec.close()
        meta.update(status=status, message=message)
        meta["vented"] = state["vented"] if state["vented"] else (
            "not confirmed (link down); the firmware watchdog vents after "
            f"{client.hello.wdt_ms if client.hello else 1000} ms without commands")
        meta["counts"] = _counts(client, rec, cam)
        meta["corrupt_reasons"] = dict(client.stats.corrupt_reasons)
        meta["gaps"] = [asdict(g) for g in client.stats.gaps]
        if cam is not None:
            meta["camera"] = cam.describe()
        try:
            clock = _finalise(out_dir, meta, schedule)
        except ValueError as exc:
            clock = None
            meta["sync"] = {"error": f"could not merge: {exc}"}
        rec.write_meta(meta)
    run = load_run(out_dir)
    return RunResult(run.path, run.meta, run.pressure, run.camera, run.events, run.merged, clock)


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
    with open(out_dir / "merged.csv", "w", encoding="ascii", newline="") as fh:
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
def _read_csv(path: Path, required: list[str]) -> pd.DataFrame:
    """Read a run CSV with typed columns; on any problem name the file, row and column."""
    if not path.is_file():
        raise ValueError(f"{path}: file missing")
    with open(path, encoding="ascii", errors="replace") as fh:
        header = fh.readline().rstrip("\r\n").split(",")
    missing = [c for c in required if c not in header]
    if missing:
        raise ValueError(f"{path}: row 1 (header): missing column(s) {missing}")
    dtypes = {c: "int64" if c in _INT_COLS else str if c in _TEXT_COLS else "float64"
              for c in header if c in _INT_COLS | _TEXT_COLS | _FLOAT_COLS}
    nullable = [c for c in header if c not in _INT_COLS | _TEXT_COLS | _FLOAT_COLS] + ["h_mm"]
    raw = path.read_bytes()
    if raw and not raw.endswith(b"\n"):  # cut off by a crash mid-line: drop the fragment
        raw = raw[:raw.rfind(b"\n") + 1]
    try:  # fast path: the C parser with the expected types
        frame = pd.read_csv(io.BytesIO(raw), dtype=dtypes, keep_default_na=False,
                            na_values={c: [""] for c in nullable})
        floats = [c for c in frame.columns if c in _FLOAT_COLS and c not in nullable]
        if not frame[floats].notna().all().all():
            raise ValueError("empty number")
    except (ValueError, TypeError, OverflowError, pd.errors.ParserError, UnicodeDecodeError):
        try:
            frame = pd.read_csv(io.BytesIO(raw), dtype=str, keep_default_na=False)
        except (pd.errors.ParserError, UnicodeDecodeError) as exc:
            raise ValueError(f"{path}: not a readable CSV: {exc}") from None
        return _typed(frame, path)
    for col in frame.columns:  # integer-valued labels (e.g. `loop`) as integers
        if col not in dtypes and frame[col].notna().all() and (frame[col] == frame[col].round()).all():
            frame[col] = frame[col].astype(np.int64)
    return frame


_INT_COLS = {"seq", "t_dev_ms", "adc_counts", "led", "step"}
_TEXT_COLS = {"state", "source", "kind", "value"}
_FLOAT_COLS = {"t_s", "p_cmd_bar", "p_meas_bar", "h_mm", "t_cam_s"}


def _typed(frame: pd.DataFrame, path: Path) -> pd.DataFrame:
    out = {}
    for col in frame.columns:
        values = frame[col]
        if col in _TEXT_COLS:
            out[col] = values
            continue
        num = pd.to_numeric(values.where(values != "", "nan"), errors="coerce")
        bad = np.flatnonzero(num.isna().to_numpy() & (values != "").to_numpy())
        if bad.size:
            raise ValueError(f"{path}: row {bad[0] + 2}, column {col!r}: not a number: "
                             f"{values.iloc[bad[0]]!r}")
        if col in _FLOAT_COLS and col != "h_mm" and (values == "").any():
            row = int(np.flatnonzero((values == "").to_numpy())[0])
            raise ValueError(f"{path}: row {row + 2}, column {col!r}: empty")
        if col in _INT_COLS:
            if (values == "").any():
                row = int(np.flatnonzero((values == "").to_numpy())[0])
                raise ValueError(f"{path}: row {row + 2}, column {col!r}: empty")
            out[col] = num.astype(np.int64)
        elif col not in _FLOAT_COLS and num.notna().all() and (num == num.round()).all():
            out[col] = num.astype(np.int64)  # an integer schedule label such as `loop`
        else:
            out[col] = num.astype(float)
    return pd.DataFrame(out)


def load_run(path: str | Path) -> Run:
    """Load and validate a run folder (``run.json`` plus its CSV files).

    Raises ``ValueError`` naming the file, row, column and reason for anything malformed.
    """
    path = Path(path)
    meta_path = path / "run.json"
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ValueError(f"{meta_path}: file missing (not a run folder)") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{meta_path}: row {exc.lineno}: not valid JSON: {exc.msg}") from None
    for key in ("schema_version", "status", "schedule"):
        if key not in meta:
            raise ValueError(f"{meta_path}: missing key {key!r}")
    if meta["schema_version"] != SCHEMA_VERSION:
        raise ValueError(f"{meta_path}: schema_version {meta['schema_version']} not supported "
                         f"(expected {SCHEMA_VERSION})")
    labels = list(meta["schedule"].get("labels", []))
    pressure = _read_csv(path / "pressure.csv", _PRESSURE_BASE + labels)
    camera = _read_csv(path / "camera.csv", list(COLUMNS["camera.csv"]))
    events = _read_csv(path / "events.csv", list(COLUMNS["events.csv"]))
    for name, frame, col in (("pressure.csv", pressure, "led"), ("camera.csv", camera, "led")):
        bad = np.flatnonzero(~frame[col].isin([0, 1]).to_numpy())
        if bad.size:
            raise ValueError(f"{path / name}: row {bad[0] + 2}, column 'led': expected 0 or 1")
    merged = None
    if (path / "merged.csv").is_file():
        merged = _read_csv(path / "merged.csv", _MERGED_BASE + labels)
    return Run(path, meta, pressure, camera, events, merged)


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


def characterise(port: str, *, loops=SEED000_LOOPS, step: float = 0.005, dwell_s: float = 5.0,
                 peak_dwell_s: float | None = None, out_dir: str | Path, seed: int | None = None,
                 camera="auto", progress: bool = True, p_max_bar: float = 0.25,
                 **runner) -> RunResult:
    """Seed 000's characterisation (II-B) through ``port``, recorded into ``out_dir``.

    ``loops``, ``step``, ``dwell_s`` and ``peak_dwell_s`` (default: ``dwell_s``) as in
    :func:`softact.excitation.staircase`. ``seed`` goes into a ``sim://`` URL that has none.
    Further keyword arguments go to :func:`run_sequence`.
    """
    peak = dwell_s if peak_dwell_s is None else peak_dwell_s
    st = staircase(loops=tuple(loops), step=step, dwell_s=dwell_s, peak_dwell_s=peak)
    url = _with_seed(port, seed)
    if urlsplit(url).scheme.lower() == "sim":
        seed = parse_sim_url(url)[0]
    settings = {"loops": [float(x) for x in loops], "step_bar": step, "dwell_s": dwell_s,
                "peak_dwell_s": peak, "seed": seed, "p_max_bar": p_max_bar}
    with RigClient(url, p_range_bar=(0.0, p_max_bar)) as client:
        return run_sequence(client, Schedule.from_staircase(st), out_dir, camera=camera,
                            progress=progress, kind="characterisation", settings=settings,
                            **runner)


def _characterise_cmd(args) -> int:
    out = Path(args.out)
    if (out / "run.json").exists() and not args.overwrite:
        raise ValueError(f"{out} already holds a run (run.json); use --overwrite to replace it")
    loops = [float(x) for x in args.loops.split(",") if x.strip()]
    from softact.vision.live import run_camera

    camera = run_camera(args.camera, args.camera_device, args.camera_settings)
    res = characterise(args.port, loops=loops, step=args.step, dwell_s=args.dwell,
                       peak_dwell_s=args.peak_dwell, out_dir=out, seed=args.seed,
                       camera=camera, progress=not args.no_progress, p_max_bar=args.p_max)
    c = res.meta["counts"]
    print(f"{res.status}: {out} - {c['samples_recorded']} samples, {c['camera_frames']} camera "
          f"frames, {c['lost_samples']} lost, {c['lines_corrupt']} corrupt lines"
          + (f"; {res.meta['message']}" if res.meta["message"] else ""))
    if "error" in res.meta.get("sync", {}):
        print(f"sync: {res.meta['sync']['error']}")
    return 0 if res.status == "complete" else 1


def cli_characterise(parser) -> None:
    """``softact characterise``: record seed 000's characterisation protocol."""
    parser.add_argument("--port", default="sim://", help="serial URL: sim:// (default), a pty "
                        "path or /dev/ttyACM0")
    parser.add_argument("--loops", default=",".join(f"{x:g}" for x in SEED000_LOOPS),
                        help="peak pressures of the loops, bar (comma-separated)")
    parser.add_argument("--step", type=float, default=0.005, help="pressure step, bar")
    parser.add_argument("--dwell", type=float, default=5.0, help="hold per step, s")
    parser.add_argument("--peak-dwell", type=float, default=None, help="extra hold at the peak, "
                        "s (default: --dwell)")
    parser.add_argument("--seed", type=int, default=None, help="seed for a sim:// port")
    parser.add_argument("--camera", default=None, help="camera CSV written by a camera program "
                        "(default: the virtual camera on sim://)")
    parser.add_argument("--camera-device", default=None, help="live camera tracked during the run: "
                        "index, /dev/videoN, URL or realsense[:SERIAL] (with --camera-settings)")
    parser.add_argument("--camera-settings", default=None, help="tracking settings for "
                        "--camera-device (softact track --save-settings, or a tracked CSV's .json)")
    parser.add_argument("--p-max", type=float, default=0.25, help="host pressure limit, bar")
    parser.add_argument("--out", required=True, help="run folder to write")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing run")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=_characterise_cmd)
