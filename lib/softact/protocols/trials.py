"""The trial runners the protocols share: a controller over a step trajectory on a rig, N trials
(:func:`run_trials`), and the sampled loop around a plant in this process (:func:`sampled_loop`).

A controller has ``command(target, measurement, dt)`` and ``reset()``; every trial is a run folder
plus the controller's ``commands.csv``. A lost link ends the trials with the rig vented and the
log kept. The runner knows no paper: protocols pass their settings.

>>> import tempfile
>>> from softact import paper
>>> from softact.control.feedforward import PolyFeedforward
>>> ctrl = PolyFeedforward(paper.hbma_poly(), h_range=(3.5, 25.7), p_range=(0.0, 0.25))
>>> exp = run_trials(ctrl, step_trajectory(3.5, 5.5, dwell_s=2.0), "sim://", trials=1, seed=5,
...                  out_dir=tempfile.mkdtemp(), p_range_bar=(0.0, 0.25), rate_hz=7.5, progress=False)
>>> trial = exp.trials[0]
>>> trial.status, len(trial.commands), trial.commands.p_cmd_bar.round(4).tolist()[:2]
('complete', 5, [0.0111, 0.0412])
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import parse_qs, urlencode, urlsplit

import numpy as np
import pandas as pd
from tqdm import tqdm

from softact import metrics
from softact.control.feedforward import MPIFeedforward, PolyFeedforward
from softact.errors import DataError
from softact.files import unusable
from softact.identify.logs import read_csv_text
from softact.rig.client import RigClient
from softact.rig.record import FileCamera
from softact.rig.run_folder import load_run
from softact.rig.sequence import Schedule, run_sequence

__all__ = ["Trajectory", "step_trajectory", "read_trajectory", "write_trajectory", "Trial",
           "Experiment", "run_trials", "trial_url", "COMMAND_COLUMNS", "sampled_loop"]

#: Columns of ``commands.csv``: ``h_feedback_mm`` is NaN for feedforward, ``iterations`` the MPI
#: inverse's (or pieces walked), ``clamped`` the targets clamped so far.
COMMAND_COLUMNS = ("t_s", "seq", "step", "h_target_mm", "h_feedback_mm", "p_cmd_bar",
                   "iterations", "converged", "clamped")

_TRAJ_HEADER = ("h_target_mm", "dwell_s")

# ----------------------------------------------------------------------------- trajectories
@dataclass(frozen=True)
class Trajectory:
    """Target positions (mm) held for their dwell times (s); ``name`` goes into folder and figure names."""

    targets: np.ndarray
    dwell_s: np.ndarray
    name: str = "trajectory"

    def __post_init__(self) -> None:
        h = np.asarray(self.targets, dtype=float).reshape(-1)
        d = np.broadcast_to(np.asarray(self.dwell_s, dtype=float), h.shape).copy()
        if h.size == 0:
            raise ValueError("Trajectory: no steps")
        for name, arr in (("targets", h), ("dwell_s", d)):
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                raise ValueError(f"Trajectory {self.name!r}: {name}[{bad[0]}] is not finite")
        bad = np.flatnonzero(d <= 0)
        if bad.size:
            raise ValueError(f"Trajectory {self.name!r}: dwell_s[{bad[0]}] = {d[bad[0]]} must be > 0")
        if not self.name or not self.name.replace("_", "").replace("-", "").isalnum():
            raise ValueError(f"Trajectory: name {self.name!r} must be letters, digits, - or _")
        object.__setattr__(self, "targets", h)
        object.__setattr__(self, "dwell_s", d)

    @property
    def n_steps(self) -> int:
        return int(self.targets.size)

    @property
    def t_start_s(self) -> np.ndarray:
        """Start time of every step (s from the start)."""
        return np.concatenate([[0.0], np.cumsum(self.dwell_s)[:-1]])

    @property
    def duration_s(self) -> float:
        return float(self.dwell_s.sum())

    @property
    def phases(self) -> np.ndarray:
        """Inflation or deflation per step (:func:`softact.metrics.step_phases`)."""
        return metrics.step_phases(self.targets)

    @property
    def range_mm(self) -> tuple[float, float]:
        """Lowest and highest target."""
        return float(self.targets.min()), float(self.targets.max())

    def target_at(self, t) -> np.ndarray:
        """Target position at times ``t`` (s from the start; the last step holds on)."""
        k = np.searchsorted(self.t_start_s, np.asarray(t, dtype=float), side="right") - 1
        return self.targets[np.clip(k, 0, self.n_steps - 1)]

    def to_schedule(self):
        """The rig schedule (no set points: a controller computes them)."""
        return Schedule(self.t_start_s, self.duration_s, None,
                        {"h_target_mm": self.targets, "phase_up": (self.phases == "inflation")
                         .astype(int)})


def step_trajectory(start: float, peak: float, step: float = 1.0, dwell_s: float = 5.0,
                    name: str | None = None) -> Trajectory:
    """Up from ``start`` to ``peak`` in ``step`` increments, then back down to ``start``.

    >>> step_trajectory(3.5, 6.5).targets.tolist()
    [3.5, 4.5, 5.5, 6.5, 5.5, 4.5, 3.5]
    """
    if not (math.isfinite(start) and math.isfinite(peak) and peak > start):
        raise ValueError(f"step_trajectory: need finite start < peak, got {start!r}, {peak!r}")
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"step_trajectory: step must be > 0, got {step!r}")
    n = int(round((peak - start) / step))
    if not math.isclose(start + n * step, peak, abs_tol=1e-9):
        raise ValueError(f"step_trajectory: ({peak} - {start}) is not a multiple of {step}")
    up = start + step * np.arange(n + 1)
    targets = np.concatenate([up, up[-2::-1]])
    return Trajectory(targets, dwell_s, name or f"steps_{start:g}_{peak:g}".replace(".", "p"))


def read_trajectory(path: str | Path, name: str | None = None) -> Trajectory:
    r"""Read a trajectory CSV: header ``h_target_mm,dwell_s``, one row per step.

    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "ramp.csv"
    >>> _ = p.write_text("h_target_mm,dwell_s\n4,5\n6,5\n4,2.5\n")
    >>> traj = read_trajectory(p)
    >>> traj.name, traj.targets.tolist(), traj.duration_s
    ('ramp', [4.0, 6.0, 4.0], 12.5)
    """
    path = Path(path)
    frame = read_csv_text(path, "trajectory file")
    missing = [c for c in _TRAJ_HEADER if c not in frame.columns]
    if missing:
        raise DataError(f"{path}: line 1 (header): missing column(s) {missing}; have "
                        f"{list(frame.columns)}")
    if frame.empty:
        raise DataError(f"{path}: no steps after the header")
    values = {}
    for col in _TRAJ_HEADER:
        raw = frame[col].str.strip()
        num = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float, na_value=np.nan)
        found = unusable(num)  # not finite, or too large for any sum over the steps
        if found:
            i, why = found
            what = "empty" if raw.iloc[i] == "" else f"{why}: {raw.iloc[i]!r}"
            raise DataError(f"{path}: line {i + 2}, column {col!r}: {what}")
        values[col] = num
    bad = np.flatnonzero(values["dwell_s"] <= 0)
    if bad.size:
        raise DataError(f"{path}: line {bad[0] + 2}, column 'dwell_s': dwell must be > 0, got "
                        f"{values['dwell_s'][bad[0]]:g}")
    if not np.isfinite(values["dwell_s"].sum()):
        raise DataError(f"{path}: column 'dwell_s': the total duration is not finite")
    stem = "".join(c if c.isalnum() or c in "-_" else "_" for c in path.stem) or "trajectory"
    return Trajectory(values["h_target_mm"], values["dwell_s"], name or stem)


def write_trajectory(traj: Trajectory, path: str | Path) -> Path:
    """Write ``traj`` as a trajectory CSV (:func:`read_trajectory` reads it back)."""
    path = Path(path)
    rows = "".join(f"{h:.6g},{d:.6g}\n" for h, d in zip(traj.targets, traj.dwell_s))
    path.write_text(",".join(_TRAJ_HEADER) + "\n" + rows, encoding="ascii")
    return path


# ----------------------------------------------------------------------------- running
def trial_url(port: str, seed: int | None) -> str:
    """``port`` with the trial's noise seed (``sim://`` only; other URLs are returned as is).

    >>> trial_url("sim://?drop=0.01", 7)
    'sim://?drop=0.01&seed=7'
    """
    parts = urlsplit(port)
    if parts.scheme.lower() != "sim" or seed is None:
        return port
    query = {k: v[-1] for k, v in parse_qs(parts.query, keep_blank_values=True).items()}
    query["seed"] = str(int(seed))
    return f"{parts.scheme}://{parts.netloc}{parts.path}?{urlencode(query, safe=':')}"


def _base_seed(port: str, seed: int | None) -> int | None:
    parts = urlsplit(port)
    if parts.scheme.lower() != "sim":
        return None
    query = parse_qs(parts.query)
    if "seed" in query:
        in_url = int(query["seed"][-1])
        if seed is not None and seed != in_url:
            raise ValueError(f"seed {seed} conflicts with the seed in {port!r}")
        return in_url
    return 0 if seed is None else int(seed)


def _is_feedforward(controller) -> bool:
    return isinstance(controller, (PolyFeedforward, MPIFeedforward))


class _ControllerPolicy:
    """Turns rig samples into set points from the controller, logging every command."""

    def __init__(self, controller, path: Path, per_sample: bool, dt: float):
        self.controller, self.per_sample, self.dt_default = controller, per_sample, dt
        self.__name__ = type(controller).__name__
        self._fh = open(path, "w", encoding="ascii", newline="")
        self._fh.write(",".join(COMMAND_COLUMNS) + "\n")
        self._fh.flush()
        self._step, self._t_last = -1, None

    def __call__(self, tick) -> float | None:
        new_step = tick.step != self._step
        if not (new_step or self.per_sample):
            return None
        h_fb = tick.camera_h_mm
        if self.per_sample and not math.isfinite(h_fb):
            return None  # no camera frame yet: keep what was commanded
        target = float(tick.labels["h_target_mm"])
        dt = self.dt_default if self._t_last is None else max(tick.t_s - self._t_last, 1e-3)
        p = float(self.controller.command(target, h_fb if self.per_sample else None, dt))
        self._step, self._t_last = tick.step, tick.t_s
        inner = getattr(self.controller, "feedforward", self.controller)
        it = getattr(inner, "last_iterations", None) if isinstance(inner, MPIFeedforward) else None
        conv = getattr(inner, "last_converged", None) if it is not None else None
        seq = getattr(tick.sample.msg, "seq", -1)
        fb = f"{h_fb:.3f}" if self.per_sample else ""
        self._fh.write(f"{tick.t_s:.3f},{seq},{tick.step},{target:.6g},{fb},{p:.6f},"
                       f"{'' if it is None else it},{'' if conv is None else int(conv)},"
                       f"{getattr(inner, 'clamped', 0)}\n")
        self._fh.flush()
        return p

    def close(self) -> None:
        self._fh.close()


@dataclass
class Trial:
    """One controller run over a trajectory: ``seed`` is ``None`` on a real port; ``status``
    ``"complete"``, ``"error"`` (e.g. the link lost) or ``"interrupted"``; ``log`` the samples during
    the trajectory (camera position synced to the rig clock, NaN where no frame is near)."""

    controller: str
    trajectory: Trajectory
    index: int
    seed: int | None
    port: str
    path: Path
    status: str
    message: str
    log: pd.DataFrame
    commands: pd.DataFrame
    clamped: int

    @property
    def complete(self) -> bool:
        return self.status == "complete"

    @property
    def iterations(self) -> np.ndarray:
        """Bisection iterations per command (empty for controllers without an inverse)."""
        it = self.commands["iterations"]
        return it.dropna().to_numpy(dtype=int)

    def steady(self, settle_s: float = 2.5, window_s: float | None = None
               ) -> metrics.SteadyStateErrors:
        """Steady-state errors, phases from the trajectory (a trial cut short keeps them)."""
        log = self.log
        steps = log["step"].to_numpy(int)
        if log.empty:
            raise ValueError(f"{self.path}: the trial recorded no samples during the trajectory")
        first, last = int(steps[0]), int(steps[-1])
        phases = self.trajectory.phases[first:last + 1]
        # each distinct step value becomes one plateau unless neighbours share the target
        targets = self.trajectory.targets[first:last + 1]
        keep = np.concatenate([[True], np.abs(np.diff(targets)) > 1e-9])
        return metrics.steady_state_errors(log["t_s"], log["h_target_mm"], log["h_mm"],
                                           settle_s=settle_s, window_s=window_s,
                                           phases=phases[keep])


@dataclass
class Experiment:
    """Trials of one controller on one trajectory (:func:`run_trials`)."""

    controller: str
    trajectory: Trajectory
    trials: list

    @property
    def complete(self) -> list:
        """The trials that ran to the end."""
        return [t for t in self.trials if t.complete]

    def steady(self, settle_s: float = 2.5, window_s: float | None = None) -> list:
        """Steady-state errors of every complete trial."""
        return [t.steady(settle_s, window_s) for t in self.complete]

    def summary(self, settle_s: float = 2.5, window_s: float | None = None) -> pd.DataFrame:
        """:func:`softact.metrics.steady_state_summary` over the complete trials."""
        results = self.steady(settle_s, window_s)
        if not results:
            raise ValueError(f"{self.controller} on {self.trajectory.name}: no complete trial")
        return metrics.steady_state_summary(results)


def _read_commands(path: Path) -> pd.DataFrame:
    frame = pd.read_csv(path, dtype=float, keep_default_na=True)
    for col in ("seq", "step", "clamped"):
        frame[col] = frame[col].astype(int)
    return frame


def _trial_log(run, schedule_start: float | None) -> pd.DataFrame:
    cols = ["t_s", "step", "h_target_mm", "p_cmd_bar", "p_meas_bar", "h_mm"]
    if run.merged is not None:
        frame = run.merged
    else:  # no sync (crash before the end blinks, no camera): pressures only
        frame = run.pressure[run.pressure["step"] >= 0].assign(h_mm=math.nan)
    if frame.empty:
        return pd.DataFrame({c: pd.Series(dtype=float) for c in cols})
    t0 = schedule_start if schedule_start is not None else float(frame["t_s"].iloc[0])
    out = frame[cols].copy()
    out["t_s"] = out["t_s"] - t0
    return out.reset_index(drop=True)


def _run_trial(controller, trajectory: Trajectory, schedule: Schedule, port: str, i: int,
               trial_seed: int | None, folder: Path, *, label: str, per_sample: bool,
               p_range_bar, rate_hz: float, settle_s: float, blink, camera, progress: bool,
               settings: dict | None) -> Trial:
    """One trial: its own client and run folder, the controller's command log beside it."""
    url = trial_url(port, trial_seed)
    folder.mkdir(parents=True, exist_ok=True)
    controller.reset()
    policy = _ControllerPolicy(controller, folder / "commands.csv", per_sample, 1 / rate_hz)
    info = {"controller": label, "trajectory": trajectory.name, "trial": i,
            "seed": trial_seed, "update": "sample" if per_sample else "step",
            **(settings or {})}
    cam = camera
    if isinstance(camera, (str, Path)) and camera != "auto":
        cam = FileCamera(camera)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # per command; one warning per trial (run_trials)
            with RigClient(url, p_range_bar=p_range_bar) as client:
                res = run_sequence(client, schedule, folder, policy=policy, camera=cam,
                                   rate_hz=rate_hz, settle_s=settle_s, blink=blink,
                                   progress=progress, kind="controller run", settings=info)
    finally:
        policy.close()
    run = load_run(folder)
    commands = _read_commands(folder / "commands.csv")
    clamped = int(commands["clamped"].iloc[-1]) if len(commands) else 0
    return Trial(label, trajectory, i, trial_seed, url, folder, res.status,
                 res.meta.get("message", ""), _trial_log(run, run.meta["schedule"]["start_s"]),
                 commands, clamped)


def run_trials(controller, trajectory: Trajectory, port: str = "sim://", *, trials: int = 3,
               seed: int | None = None, out_dir: str | Path, label: str | None = None,
               p_range_bar: tuple[float, float], rate_hz: float, update: str = "auto",
               settle_s: float = 2.0, blink=(500, 500, 3), camera="auto",
               progress: bool = True, settings: dict | None = None) -> Experiment:
    """Run ``controller`` over ``trajectory`` ``trials`` times, each into ``out_dir/trial_<i>``.

    On ``sim://`` trial ``i`` has noise seed ``seed + i`` (default: the URL's seed or 0).
    ``update``: ask the controller once per step (feedforward) or on every sample with the camera
    position (feedback; ``"auto"``: by its type). ``settle_s``, ``blink`` and ``camera`` as in
    :func:`~softact.rig.sequence.run_sequence`. A trial that does not complete is the last.
    """
    if int(trials) != trials or trials < 1:
        raise ValueError(f"trials: expected a count >= 1, got {trials!r}")
    if update not in ("auto", "step", "sample"):
        raise ValueError(f"update: expected 'auto', 'step' or 'sample', got {update!r}")
    per_sample = (not _is_feedforward(controller)) if update == "auto" else update == "sample"
    base = _base_seed(port, seed)
    label = label or type(controller).__name__
    out_dir = Path(out_dir)
    schedule = trajectory.to_schedule()
    # one command before any link opens: a first call that compiles the model's kernels (a cold
    # numba cache) would stall the host past the firmware's 1 s watchdog, which vents the rig
    target = float(trajectory.targets[0])
    controller.reset()
    controller.command(target, measurement=target if per_sample else None, dt=1 / rate_hz)
    done: list[Trial] = []
    for i in range(int(trials)):
        trial_seed = None if base is None else base + i
        trial = _run_trial(controller, trajectory, schedule, port, i, trial_seed,
                           out_dir / f"trial_{i}", label=label, per_sample=per_sample,
                           p_range_bar=p_range_bar, rate_hz=rate_hz, settle_s=settle_s,
                           blink=blink, camera=camera, progress=progress, settings=settings)
        done.append(trial)
        if trial.clamped:
            warnings.warn(f"{label} trial {i}: {trial.clamped} target(s) clamped, outside the "
                          f"model's range or out of its reach from its state (see "
                          f"{trial.path / 'commands.csv'})", stacklevel=2)
        if not trial.complete:
            break
    return Experiment(label, trajectory, done)


# ----------------------------------------------------------------------------- in-process loop
def sampled_loop(plant, decide: Callable[[int, object], float], n: int, *,
                 progress: bool = False, desc: str = "loop") -> None:
    """The sampled loop around a plant in this process: ``n`` times, ``plant.measure()``,
    ``decide(k, measurement)`` (which records what the protocol keeps), ``plant.apply(command)``.

    >>> from types import SimpleNamespace
    >>> sent = []
    >>> sampled_loop(SimpleNamespace(measure=lambda: len(sent), apply=sent.append),
    ...              lambda k, y: 10 * y + k, 3)
    >>> sent
    [0, 11, 22]
    """
    measure, apply = plant.measure, plant.apply
    for k in tqdm(range(int(n)), disable=not progress, desc=desc, leave=False, mininterval=0.5):
        apply(decide(k, measure()))
