"""A recorded run: a :class:`Schedule` of set points (or a per-sample policy) driven through the
client into a run folder (:func:`run_sequence`; :class:`RunSequence` is the same run as a state
machine a test can step).

Examples
--------
>>> import tempfile
>>> from softact.identify.excitation import staircase
>>> schedule = Schedule.from_staircase(staircase(loops=(0.02,), step=0.01, dwell_s=1.0,
...                                                  peak_dwell_s=1.0))
>>> with RigClient("sim://?seed=3") as client:
...     res = run_sequence(client, schedule, tempfile.mkdtemp(), settle_s=0.5,
...                        blink=(100, 100, 2), progress=False)
>>> res.status, float(res.merged["p_cmd_bar"].max()), res.meta["counts"]["lost_samples"]
('complete', 0.02, 0)
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
from tqdm import tqdm

import softact
from softact.errors import UsageError, show
from softact.files import check_output_dir
from softact.identify.excitation import Staircase, Waveform
from softact.rig.client import (Received, RigClient, RigDisconnected, RigError,
                                RigReconnectFailed, RigTimeout)
from softact.rig.record import FileCamera, Recorder
from softact.rig.run_folder import (PRESSURE_BASE, RUN_SCHEMA_VERSION, RecordedRun, load_run,
                                    write_merged)
from softact.rig.virtual_rig import VirtualCamera

__all__ = ["Schedule", "Tick", "Policy", "RunSequence", "run_sequence"]


@dataclass(frozen=True)
class Schedule:
    """A sample-and-hold command sequence: step ``k`` starts at ``t_s[k]`` (s from the start).

    ``p_cmd_bar`` is ``None`` when a policy computes the set point per sample; ``labels`` are
    per-step values recorded with every sample, e.g. ``loop`` or ``h_target_mm``.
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
            if name in PRESSURE_BASE or not name.replace("_", "").isalnum():
                raise ValueError(f"Schedule.labels: bad or reserved column name {name!r}")
            labels[name] = arr
        object.__setattr__(self, "labels", labels)

    @classmethod
    def from_staircase(cls, st: Staircase) -> "Schedule":
        return cls(st.t_s, st.duration_s, st.p_bar, {"loop": st.loop})

    @classmethod
    def from_waveform(cls, wf: Waveform) -> "Schedule":
        return cls(wf.t_s, wf.duration_s, wf.p_bar,
                   {"loop" if wf.kind == "staircase" else "cycle": wf.cycle})

    @property
    def n_steps(self) -> int:
        return int(self.t_s.size)


@dataclass(frozen=True)
class Tick:
    """What a policy sees on each sample: ``t_s`` since the schedule started (rig time) and the
    latest camera frame received (camera clock, unsynced; NaN before the first)."""

    step: int
    t_s: float
    sample: Received
    labels: dict
    camera_t_cam_s: float
    camera_h_mm: float


#: How long (s) a run records on after its end blinks while the camera has not shown them all.
CAMERA_LAG_S = 5.0

#: A policy returns the set point (bar) to command now, or ``None`` to leave it.
Policy = Callable[[Tick], "float | None"]


class _Stop(Exception):
    """End the run early with a status and message."""


def _resolve_camera(client: RigClient, camera):
    if camera == "auto":
        rig = client.virtual_rig
        return VirtualCamera(rig) if rig is not None and rig.camera is not None else None
    if camera is None or hasattr(camera, "poll"):
        return camera
    return FileCamera(camera)


class RunSequence:
    """One recorded run through an open client, as a state machine (parameters as in
    :func:`run_sequence`); after ``"done"`` :attr:`result` holds the run folder as written.

    ``"connecting"`` (stream, vent, baseline, start blinks), ``"running"`` (the schedule from the
    next step not yet commanded), ``"reconnecting"`` (after a lost link: reconnect, then stop or
    resume), ``"venting"`` (vent, baseline, end blinks, close and sync; after a failure: vent as
    it can). An expected failure (a lost link, a silent rig, a refused command) ends the run with
    status ``"error"``; Ctrl-C and any other exception end it the same way and are raised again.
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

    def run(self) -> RecordedRun:
        while self.state != self.DONE:
            self.step()
        return self.result

    def step(self) -> str:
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
        self._vent_and_blink("start blinks")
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
        client = self.client
        lost_at, exc = self._lost
        self._reconnect()
        self.rec.host_event(client.clock(), "LINK", f"lost at t = {lost_at:.3f} s and "
                                                    f"reconnected: {exc}")
        self._last_sample = client.clock()
        self._reconnected = True
        if self.on_disconnect == "abort":
            raise _Stop("error", self._stop_vented(lost_at, exc))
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
        self.meta["schedule"]["end_s"] = self.rec.last_t_s
        self._leave_schedule()
        self._vent_and_blink("end blinks")
        self._await_camera()

    def _count_blinks(self, led: np.ndarray) -> None:
        if led.size:
            prev = np.concatenate(([self._cam_led], led[:-1]))
            self._cam_blinks += int(np.count_nonzero((prev == 1) & (led == 0)))
            self._cam_led = int(led[-1])

    def _await_camera(self) -> None:
        """Record on (at most ``CAMERA_LAG_S``) until a lagging camera has shown every blink."""
        if self.cam is None or not getattr(self.cam, "lags", True):
            return
        client = self.client
        until = client.clock() + CAMERA_LAG_S
        while self._cam_blinks < 2 * self.blink[2] and not client.reached(until):
            self._pump(min(client.clock() + 0.1, until))

    def _record_failure(self, exc: BaseException) -> None:
        lost_at = self.rec.last_t_s
        if isinstance(exc, _Stop):
            self.status, self.message = exc.args
        elif isinstance(exc, RigReconnectFailed):  # the deadline is spent: no second attempt
            self.status, self.message = "error", f"link lost at t = {lost_at:.3f} s: {exc}"
        elif isinstance(exc, RigDisconnected):
            try:
                self._reconnect()
                self.status, self.message = "error", self._stop_vented(lost_at, exc)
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

    def _command(self, p: float) -> None:
        applied = self.client.set_pressure(p)
        self._last_cmd = applied
        self.rec.host_event(self.client.clock(), "SET", applied)

    def _vent_event(self) -> None:
        self.client.vent()
        self.rec.host_event(self.client.clock(), "VENT", 0.0)

    def _pump(self, until: float) -> None:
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

    def _reconnect(self) -> None:
        self.client.reconnect()
        self.rec.clock_reset()

    def _leave_schedule(self) -> None:
        self.rec.set_step(-1, t_host_s=self.client.clock())
        self._step = -1

    def _vent_and_blink(self, phase: str) -> None:
        self._vent_event()
        self.rec.host_event(self.client.clock(), "PHASE", "baseline")
        self._pump(self.client.clock() + self.settle_s)
        self._blinks(phase)

    def _stop_vented(self, lost_at: float, exc: BaseException) -> str:
        """After a reconnection: vent and record a little; the run's end message."""
        self._leave_schedule()
        self._vent_event()
        self._pump(self.client.clock() + 3.0 / self.rate_hz)
        return f"link lost at t = {lost_at:.3f} s ({exc}); reconnected, rig vented, run stopped"

    def _finish(self) -> None:
        client, rec, cam, meta = self.client, self.rec, self.cam, self.meta
        self.bar.close()
        self._leave_schedule()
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
            clock = write_merged(self.out_dir, meta, list(self.schedule.labels))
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
    ``settle_s``, end blinks. Each step's set point is commanded at its start; a ``policy`` is
    asked on every sample instead (a set point it returns is sent if it differs from the last).

    Parameters
    ----------
    camera : "auto", None, path or camera source
        ``"auto"``: the virtual rig's camera on ``sim://``, none otherwise; a path: a CSV a
        camera program writes (:class:`FileCamera`); or a camera source (:mod:`softact.rig.record`),
        started with ``start(out_dir/camera_live.csv)`` if it has that method (a live camera).
    blink : (on_ms, off_ms, count)
        Sync blinks at the start and at the end.
    stall_abort_s : float
        End the run with an error after this long without a sample.
    on_disconnect : "abort" or "resume"
        After a reconnection: vent and end with an error, or resume the schedule (with a gap).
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

