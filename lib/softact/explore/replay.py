"""The trial replay explorer (notebook 03): a recorded controller trial replayed in time.

:func:`find_trials` lists the trials under a folder, :func:`load_replay` loads one,
:func:`replay_at` gives its state at a moment, :func:`plot_replay` and :func:`describe_replay` show it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

__all__ = ["find_trials", "pick_trial", "Replay", "ReplayPoint", "load_replay", "replay_at",
           "describe_replay", "plot_replay", "replay_renderer"]


def find_trials(folder: str | Path) -> pd.DataFrame:
    """Every controller trial under ``folder`` (trajectory, controller, trial, status, duration, path)."""
    folder = Path(folder)
    rows = []
    for meta_path in sorted(folder.rglob("run.json")):
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ValueError(f"{meta_path}: row {exc.lineno}: not valid JSON: {exc.msg}") from None
        if meta.get("kind") != "controller run":
            continue
        info = meta.get("settings", {})
        missing = [k for k in ("controller", "trajectory", "trial") if k not in info]
        if missing:
            raise ValueError(f"{meta_path}: settings lack {missing} (not written by run_trials?)")
        rows.append({"trajectory": str(info["trajectory"]), "controller": str(info["controller"]),
                     "trial": int(info["trial"]), "status": meta.get("status", ""),
                     "duration_s": float(meta.get("schedule", {}).get("duration_s", np.nan)),
                     "path": meta_path.parent})
    if not rows:
        raise ValueError(f"{folder}: no controller trial found (no run.json of kind "
                         "'controller run' below it); run the trials first")
    return pd.DataFrame(rows).sort_values(["trajectory", "controller", "trial"],
                                          ignore_index=True)


def pick_trial(trials: pd.DataFrame, controller: str = "mpi") -> pd.Series:
    """The first complete trial of ``controller`` in a :func:`find_trials` table, else of any, else the first.

    >>> t = pd.DataFrame({"controller": ["mpi", "mpi", "poly"], "trial": [0, 1, 0],
    ...                   "status": ["error", "complete", "complete"]})
    >>> int(pick_trial(t).trial), pick_trial(t, "pid").controller
    (1, 'mpi')
    """
    done = trials[trials.status == "complete"]
    for sel in (done[done.controller == controller], done, trials):
        if len(sel):
            return sel.iloc[0]
    raise ValueError("pick_trial: the trial table is empty")


@dataclass(frozen=True, eq=False)
class Replay:
    """One recorded trial (:func:`load_replay`): the ``log`` of a
    :class:`~softact.protocols.trials.Trial` plus ``error_mm``, and ``commands.csv`` on its clock."""

    controller: str
    trajectory: str
    trial: int
    status: str
    path: Path
    log: pd.DataFrame
    commands: pd.DataFrame

    @property
    def duration_s(self) -> float:
        """Time of the last sample (s since the trajectory started)."""
        return float(self.log["t_s"].iloc[-1]) if len(self.log) else 0.0

    @property
    def t_worst_s(self) -> float:
        """Time of the largest absolute position error (the first sample if none is known)."""
        err = self.log["error_mm"].abs().to_numpy()
        if not np.isfinite(err).any():
            return float(self.log["t_s"].iloc[0]) if len(self.log) else 0.0
        return float(self.log["t_s"].iloc[int(np.nanargmax(err))])

    @property
    def label(self) -> str:
        return f"{self.trajectory} / {self.controller}, trial {self.trial}"


def load_replay(path: str | Path) -> Replay:
    """Load a trial folder written by :func:`softact.protocols.trials.run_trials`."""
    from softact.protocols.trials import _read_commands, _trial_log
    from softact.rig.run_folder import load_run

    path = Path(path)
    run = load_run(path)
    if run.meta.get("kind") != "controller run":
        raise ValueError(f"{path / 'run.json'}: kind {run.meta.get('kind')!r}, expected "
                         "'controller run'")
    if not (path / "commands.csv").is_file():
        raise ValueError(f"{path / 'commands.csv'}: file missing (not a controller trial)")
    log = _trial_log(run, run.meta["schedule"].get("start_s"))
    if log.empty:
        raise ValueError(f"{path}: the trial recorded no samples during the trajectory")
    log = log.assign(error_mm=log["h_mm"] - log["h_target_mm"])
    info = run.meta.get("settings", {})
    return Replay(str(info.get("controller", "")), str(info.get("trajectory", "")),
                  int(info.get("trial", 0)), run.status, path, log, _read_commands(path /
                                                                                  "commands.csv"))


@dataclass(frozen=True)
class ReplayPoint:
    """A trial at one moment: the last sample at or before ``t_s`` and the command in force
    (``iterations`` and ``converged`` NaN without an inverse)."""

    t_s: float
    step: int
    target_mm: float
    h_mm: float
    p_cmd_bar: float
    p_meas_bar: float
    error_mm: float
    command_t_s: float
    iterations: float
    converged: float
    clamped: int


def replay_at(replay: Replay, t_s: float) -> ReplayPoint:
    """The trial's sample at time ``t_s`` (the last at or before it, else the first) and the
    last command given by then."""
    t = replay.log["t_s"].to_numpy()
    k = max(int(np.searchsorted(t, t_s, side="right")) - 1, 0)
    row = replay.log.iloc[k]
    cmds = replay.commands
    j = int(np.searchsorted(cmds["t_s"].to_numpy(), row["t_s"], side="right")) - 1
    cmd = cmds.iloc[j] if j >= 0 else None
    nan = float("nan")
    return ReplayPoint(float(row["t_s"]), int(row["step"]), float(row["h_target_mm"]),
                       float(row["h_mm"]), float(row["p_cmd_bar"]), float(row["p_meas_bar"]),
                       float(row["error_mm"]), nan if cmd is None else float(cmd["t_s"]),
                       nan if cmd is None else float(cmd["iterations"]),
                       nan if cmd is None else float(cmd["converged"]),
                       0 if cmd is None else int(cmd["clamped"]))


def describe_replay(replay: Replay, t_s: float) -> str:
    """One line: the trial and its sample at ``t_s`` (:func:`replay_at`)."""
    pt = replay_at(replay, t_s)
    text = (f"{replay.label} at {pt.t_s:.1f} s (step {pt.step}): target {pt.target_mm:.2f} mm, "
            f"measured {pt.h_mm:.2f} mm, error {pt.error_mm:+.2f} mm, command "
            f"{pt.p_cmd_bar:.4f} bar, measured {pt.p_meas_bar:.4f} bar")
    if np.isfinite(pt.iterations):
        met = "met" if pt.converged == 1 else "not met"
        text += f"; inverse {pt.iterations:.0f} iteration(s)/pieces, {met}, {pt.clamped} clamped"
    return text


def plot_replay(replay: Replay, t_s: float) -> Figure:
    """Position, pressure and position error against time, solid up to a cursor at ``t_s``."""
    log, pt = replay.log, replay_at(replay, t_s)
    t = log["t_s"].to_numpy()
    past = t <= pt.t_s
    fig = Figure(figsize=(8.0, 5.6), layout="constrained")
    ax_h, ax_p, ax_e = fig.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": [2, 1, 1]})
    ax_h.step(t, log["h_target_mm"], where="post", color="black", lw=1.0, label="target")
    for ax, col, colour, lw, name in ((ax_h, "h_mm", "tab:blue", 1.0, "measured position"),
                                      (ax_p, "p_meas_bar", "tab:green", 1.6, "measured pressure"),
                                      (ax_p, "p_cmd_bar", "tab:purple", 0.9, "command"),
                                      (ax_e, "error_mm", "tab:red", 1.0, "position error")):
        y = log[col].to_numpy()
        ax.plot(t, np.where(past, np.nan, y), color=colour, lw=0.8, alpha=0.25)
        ax.plot(t, np.where(past, y, np.nan), color=colour, lw=lw, label=name)
    ax_e.axhline(0.0, color="black", lw=0.6)
    for ax, value in ((ax_h, pt.h_mm), (ax_p, pt.p_cmd_bar), (ax_e, pt.error_mm)):
        ax.axvline(pt.t_s, color="0.3", lw=0.8, ls=":")
        ax.plot([pt.t_s], [value], "o", color="black", ms=4)
    ax_h.set_ylabel("position (mm)")
    ax_p.set_ylabel("pressure (bar)")
    ax_e.set_ylabel("error (mm)")
    ax_e.set_xlabel("time since the trajectory started (s)")
    ax_h.legend(fontsize=7, loc="upper left")
    ax_p.legend(fontsize=7, loc="upper left")
    ax_h.set_title(f"{replay.label} ({replay.status}) at {pt.t_s:.1f} s: target "
                   f"{pt.target_mm:.2f} mm, measured {pt.h_mm:.2f} mm, command "
                   f"{pt.p_cmd_bar:.4f} bar, error {pt.error_mm:+.2f} mm", fontsize=9)
    return fig


def replay_renderer(trials: pd.DataFrame) -> Callable[..., tuple[Figure, str]]:
    """``render(trajectory, controller, trial, t_s) -> (figure, text)`` over a :func:`find_trials` table."""
    cache: dict = {}

    def render(trajectory: str, controller: str, trial: int, t_s: float):
        sel = trials[(trials.trajectory == trajectory) & (trials.controller == controller)
                     & (trials.trial == int(trial))]
        if sel.empty:
            have = trials[(trials.trajectory == trajectory) & (trials.controller == controller)]
            raise ValueError(f"no trial {trial} of {controller!r} on {trajectory!r}; recorded: "
                             f"{have.trial.tolist() or 'none'}")
        path = sel.path.iloc[0]
        if path not in cache:
            cache[path] = load_replay(path)
        return plot_replay(cache[path], t_s), describe_replay(cache[path], t_s)

    return render
