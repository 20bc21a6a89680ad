"""The notebooks' interactive explorers: plain view, plot and description functions.

Every explorer is three functions: a *view* from the explorer's inputs to a small frozen result,
a *plot* from that result to a matplotlib figure, and a one-line *description* of it. The
notebooks call them once with their default inputs and show the figure (that is all a batch run
under papermill or nbval does: no widget ever runs), and in JupyterLab :func:`explorer` wires the
same functions to ipywidgets controls, so a slider only changes the inputs.

MPI model from a reversal history (notebook 00)
    :func:`reversal_memory`, :func:`mpi_view`, :func:`plot_mpi_view`, :func:`describe_mpi_view`.
Recorded controller trial replayed in time (notebook 03)
    :func:`find_trials`, :func:`pick_trial`, :func:`load_replay`, :func:`replay_at`,
    :func:`plot_replay`, :func:`describe_replay`, :func:`replay_renderer`.
One fit of an MPI grid search against the data (notebook 02)
    :func:`grid_heat`, :func:`grid_cell_view`, :func:`plot_grid_cell`, :func:`describe_grid_cell`,
    :class:`GridSource`, :func:`grid_renderer`, :func:`grid_explorer`.
Widget wiring
    :func:`explorer`, :func:`figure_digest`.

Examples
--------
>>> from softact import paper
>>> view = mpi_view(paper.hbma_mpi(), [0.12, 0.0], target_mm=6.0)
>>> view.history_bar, view.roots_bar.size >= 1, bool(view.exact_met)
((0.12, 0.0), True, True)
"""

from __future__ import annotations

import hashlib
import io
import html
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from softact import hysteresis as ops
from softact.hysteresis.models import MPIModel
from softact.protocols.seed000 import SETUP

__all__ = [
    "reversal_memory",
    "MPIView",
    "mpi_view",
    "plot_mpi_view",
    "describe_mpi_view",
    "find_trials",
    "pick_trial",
    "Replay",
    "ReplayPoint",
    "load_replay",
    "replay_at",
    "plot_replay",
    "describe_replay",
    "replay_renderer",
    "GridCellView",
    "grid_heat",
    "grid_cell_view",
    "describe_grid_cell",
    "plot_grid_cell",
    "GridSource",
    "grid_renderer",
    "grid_explorer",
    "figure_digest",
    "figure_png",
    "explorer",
    "STATE_CLASS",
]

#: CSS class of the element in which :func:`explorer` writes its current state (a browser test
#: reads it).
STATE_CLASS = "softact-explorer-state"


# ----------------------------------------------------------------------------- MPI explorer
def reversal_memory(path, start: float = 0.0) -> tuple[float, ...]:
    """The turning points a play-operator memory keeps after an input path from ``start``.

    Consecutive points going the same way merge into one segment (the last one counts), and a
    point that passes the turning point two back wipes out the loop between them (the
    wiping-out property of play and PI models: the state after the path depends only on the
    points kept). The start is not a turning point and is never wiped out.

    Parameters
    ----------
    path : sequence of float
        The inputs visited after ``start``, in order (e.g. peaks and troughs set by sliders).
    start : float
        Input of the demagnetised state the path starts from.

    Examples
    --------
    >>> reversal_memory([0.15, 0.05, 0.12, 0.08])
    (0.15, 0.05, 0.12, 0.08)
    >>> reversal_memory([0.15, 0.05, 0.18, 0.10])     # 0.18 passes 0.15: 0.15 and 0.05 wiped out
    (0.18, 0.1)
    >>> reversal_memory([0.10, 0.15, 0.15, 0.02])     # 0.10 -> 0.15 is one rising segment
    (0.15, 0.02)
    """
    pts = [float(start)]
    for u in (float(p) for p in path):
        if not np.isfinite(u):
            raise ValueError(f"path: non-finite input {u!r}")
        if u == pts[-1]:
            continue
        if len(pts) >= 2 and (u - pts[-1]) * (pts[-1] - pts[-2]) > 0:
            pts[-1] = u                               # continues the last segment
        else:
            pts.append(u)
        while len(pts) >= 4 and (pts[-1] - pts[-3]) * (pts[-3] - pts[-2]) >= 0:
            del pts[-3:-1]                            # the loop pts[-3] -> pts[-2] is closed
    return tuple(pts[1:])


@dataclass(frozen=True, eq=False)
class MPIView:
    """The published (or any) MPI model from one reversal history: :func:`mpi_view`.

    Physical units (the model's input and output, e.g. bar and mm) except ``dips``.

    Attributes
    ----------
    model : MPIModel
    history_bar : tuple of float
        Turning points kept (:func:`reversal_memory`) from the demagnetised state.
    x0_bar : float
        The input the state was left at (the last turning point, or the input range's start).
    state : ndarray
        Play states after the history.
    path_bar, path_mm : ndarray
        The history as slow ramps through its turning points, and the model's output along them.
    branch_bar, branch_mm : ndarray
        Vertices of the output for every input from that state
        (:func:`softact.hysteresis.invertibility.mpi_branch`), ascending: the unloading branch below ``x0_bar``,
        the loading branch above.
    dips : tuple of softact.hysteresis.invertibility.Dip
        Every stretch of either branch along which the output runs back, in normalised units
        (``history`` normalised too), as in :func:`softact.hysteresis.invertibility.invertibility`.
    target_mm : float
    roots_bar : ndarray
        Every input that gives the target from the state, ascending.
    exact_bar, exact_mm : float
        The exact inverse's command and the output it gives; ``exact_met``: the target is
        reachable (``exact_mm`` equals it to rounding).
    bisection_bar, bisection_mm : float
        Seed 000's bisection's command and output; ``bisection_met``: within ``eps_mm``;
        ``bisection_iterations``.
    eps_mm : float
        The bisection's tolerance.
    """

    model: MPIModel
    history_bar: tuple
    x0_bar: float
    state: np.ndarray
    path_bar: np.ndarray
    path_mm: np.ndarray
    branch_bar: np.ndarray
    branch_mm: np.ndarray
    dips: tuple
    target_mm: float
    roots_bar: np.ndarray
    exact_bar: float
    exact_mm: float
    exact_met: bool
    bisection_bar: float
    bisection_mm: float
    bisection_met: bool
    bisection_iterations: int
    eps_mm: float

    @property
    def floor_mm(self) -> float:
        """Lowest output the state can reach (targets below are clamped)."""
        return float(self.branch_mm.min())

    @property
    def ceiling_mm(self) -> float:
        """Highest output the state can reach."""
        return float(self.branch_mm.max())


def _dips_on_side(x, y, history, direction: str) -> list:
    """Every dip along one side's vertices in walk order (x0 first), as operators.Dip."""
    run = np.maximum.accumulate(y) if direction == "inflation" else np.minimum.accumulate(y)
    lag = np.abs(run - y)
    inside = lag > 1e-12
    out, j = [], 1
    while j < y.size:
        if not inside[j]:
            j += 1
            continue
        top, k = j - 1, j
        while k < y.size and inside[k]:
            k += 1
        level, deep = run[top], top + 1 + int(np.argmax(lag[top + 1:k]))
        if k < y.size:                                # regains the level between k-1 and k
            frac = (level - y[k - 1]) / (y[k] - y[k - 1])
            x_end = float(x[k - 1] + frac * (x[k] - x[k - 1]))
        else:
            x_end = float(x[-1])
        xa, xb = sorted((float(x[top]), x_end))
        depth = float(lag[deep])
        out.append(ops.Dip(history, direction, xa, xb, float(x[deep]), depth,
                           float(min(y[deep], level)), float(max(y[deep], level))))
        j = k
    return out


def mpi_view(model: MPIModel, history_bar, target_mm: float, eps_mm: float = SETUP.eps_mm,
             max_iter: int = SETUP.max_iter, ramp_step_bar: float | None = None) -> MPIView:
    """The branch from the state a reversal history leaves, its dips, the roots of a target and
    the command each inverse picks.

    Parameters
    ----------
    model : MPIModel
        E.g. :func:`softact.paper.hbma_mpi`.
    history_bar : sequence of float
        Inputs visited from the demagnetised state (e.g. peak, trough, peak, ...); clipped into
        the model's input range and reduced to the turning points kept (:func:`reversal_memory`).
    target_mm : float
        Target output.
    eps_mm, max_iter : float, int
        The bisection's tolerance (output units) and iteration cap (seed 000: 0.05 mm, 64).
    ramp_step_bar : float, optional
        Input step of the drawn history path (default 1/400 of the input range).

    Returns
    -------
    MPIView

    Examples
    --------
    >>> from softact import paper
    >>> v = mpi_view(paper.hbma_mpi(), [0.2], target_mm=10.0)
    >>> v.x0_bar, round(v.floor_mm, 2), round(v.ceiling_mm, 2), bool(v.bisection_met)
    (0.2, 4.0, 25.56, True)
    >>> bool(abs(v.exact_mm - 10.0) < 1e-9), v.exact_bar <= 0.2     # falling target: unloading
    (True, True)
    """
    sc = model.scaling
    if not np.isfinite(target_mm):
        raise ValueError(f"target_mm: expected a finite target, got {target_mm!r}")
    hist = reversal_memory(np.clip(np.asarray(history_bar, dtype=float).reshape(-1),
                                  sc.x_min, sc.x_max), start=sc.x_min)
    if hist:
        _, state = model.predict(np.array(hist))
    else:
        state = model.initial_state()
    x0 = hist[-1] if hist else sc.x_min
    x0n = float(sc.x_to_n(x0))
    xn, yn = ops.mpi_branch(model.r, model.w, model.d, model.v, state, x_prev=x0n)
    hist_n = tuple(float(sc.x_to_n(h)) for h in hist)
    up, down = xn >= x0n, xn <= x0n
    dips = (_dips_on_side(xn[up], yn[up], hist_n, "inflation")
            + _dips_on_side(xn[down][::-1], yn[down][::-1], hist_n, "deflation"))
    step = ramp_step_bar or (sc.x_max - sc.x_min) / 400
    ramps = [np.array([sc.x_min])]
    for a, b in zip((sc.x_min, *hist[:-1]), hist):
        ramps.append(np.linspace(a, b, max(int(np.ceil(abs(b - a) / step)), 1) + 1)[1:])
    path = np.concatenate(ramps)
    path_mm, _ = model.predict(path)
    exact = model.invert([target_mm], state, method="exact", x_prev=x0)
    bis = model.invert([target_mm], state, eps=eps_mm, max_iter=max_iter, method="bisection")
    return MPIView(model, hist, float(x0), state, path, path_mm, sc.x_from_n(xn), sc.y_from_n(yn),
                   tuple(sorted(dips, key=lambda d: d.x_start)), float(target_mm),
                   model.roots(target_mm, state, x_prev=x0), float(exact.x[0]),
                   float(exact.y[0]), bool(exact.reachable[0]), float(bis.x[0]), float(bis.y[0]),
                   bool(bis.converged[0]), int(bis.iterations[0]), float(eps_mm))


def _history_text(view: MPIView) -> str:
    return " -> ".join(f"{x:.4g}" for x in (view.model.scaling.x_min, *view.history_bar))


def describe_mpi_view(view: MPIView, x_unit: str = "bar", y_unit: str = "mm") -> str:
    """One line: the state, its reach and dips, the target's roots and both commands.

    Examples
    --------
    >>> from softact import paper
    >>> print(describe_mpi_view(mpi_view(paper.hbma_mpi(), [], target_mm=30.0)))
    ... # doctest: +NORMALIZE_WHITESPACE
    after 0 bar: reach 3.3-25.56 mm, 3 dip(s), deepest 0.299 mm; target 30 mm: out of reach,
    no root; exact 0.2000 bar (clamped, 25.56 mm), bisection 0.2000 bar (clamped, 25.56 mm,
    0 iterations)
    """
    span = view.model.scaling.y_span
    dips = (f"{len(view.dips)} dip(s), deepest {max(d.depth for d in view.dips) * span:.3g} "
            f"{y_unit}" if view.dips else "no dip")
    roots = (f"{view.roots_bar.size} root(s) at " + ", ".join(f"{x:.4f}" for x in view.roots_bar)
             + f" {x_unit}" if view.roots_bar.size else "out of reach, no root")
    ex = "met" if view.exact_met else f"clamped, {view.exact_mm:.4g} {y_unit}"
    bi = ("met" if view.bisection_met else "clamped" if not (
        view.floor_mm - 1e-9 <= view.target_mm <= view.ceiling_mm + 1e-9) else "missed")
    bi = bi if bi == "met" else f"{bi}, {view.bisection_mm:.4g} {y_unit}"
    return (f"after {_history_text(view)} {x_unit}: reach {view.floor_mm:.4g}-"
            f"{view.ceiling_mm:.4g} {y_unit}, {dips}; target {view.target_mm:.4g} {y_unit}: "
            f"{roots}; exact {view.exact_bar:.4f} {x_unit} ({ex}), bisection "
            f"{view.bisection_bar:.4f} {x_unit} ({bi}, {view.bisection_iterations} iterations)")


def plot_mpi_view(view: MPIView, x_label: str = "pressure (bar)",
                  y_label: str = "apex position (mm)") -> Figure:
    """(A) the history and the branch from its state with the dips shaded, the target, its roots
    and both commands; (B) the same around the target's roots.

    Examples
    --------
    >>> from softact import paper
    >>> fig = plot_mpi_view(mpi_view(paper.hbma_mpi(), [0.192, 0.0], target_mm=6.1))
    >>> [ax.get_title()[:3] for ax in fig.axes]
    ['(A)', '(B)']
    """
    sc = view.model.scaling
    fig = Figure(figsize=(9.4, 4.0), layout="constrained")
    ax_a, ax_b = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.5, 1]})
    x0 = view.x0_bar
    up, down = view.branch_bar >= x0, view.branch_bar <= x0
    roots_bar = view.roots_bar
    for ax in (ax_a, ax_b):
        ax.plot(view.path_bar, view.path_mm, color="0.6", lw=0.9, label="history")
        ax.plot(view.branch_bar[up], view.branch_mm[up], color="tab:blue", lw=1.4,
                label="loading branch (inflate from the state)")
        ax.plot(view.branch_bar[down], view.branch_mm[down], color="tab:red", lw=1.4,
                label="unloading branch (deflate from the state)")
        for n, dip in enumerate(view.dips):
            colour = "tab:blue" if dip.direction == "inflation" else "tab:red"
            ax.axvspan(sc.x_from_n(dip.x_start), sc.x_from_n(dip.x_end), color=colour,
                       alpha=0.12, lw=0, label="dips (output runs back)" if n == 0 else None)
        ax.axhline(view.target_mm, color="black", lw=0.8, ls="--",
                   label=f"target {view.target_mm:.2f} mm")
        ax.plot(roots_bar, np.full(roots_bar.size, view.target_mm), "o", mfc="white",
                mec="black", ms=6, label=f"{roots_bar.size} root(s)")
        ax.plot([view.exact_bar], [view.exact_mm], "o", color="black", ms=4,
                label=f"exact inverse: {view.exact_bar:.4f} bar")
        ax.plot([view.bisection_bar], [view.bisection_mm], "x", color="tab:orange", ms=8, mew=2,
                label=f"bisection: {view.bisection_bar:.4f} bar")
        ax.plot([x0], [view.branch_mm[np.argmin(np.abs(view.branch_bar - x0))]], "s",
                color="0.3", ms=4)
        ax.set_xlabel(x_label)
        ax.set_ylabel(y_label)
    ax_a.set_title(f"(A) after {_history_text(view)} bar (state: square)", fontsize=9)
    ax_a.legend(fontsize=6.5, loc="upper left")
    picks = np.concatenate([roots_bar, [view.exact_bar, view.bisection_bar]])
    width = max(float(np.ptp(picks)), 0.004 * (sc.x_max - sc.x_min))
    xa, xb = picks.min() - 0.35 * width, picks.max() + 0.35 * width
    near = (view.branch_bar >= xa) & (view.branch_bar <= xb)
    seen = np.concatenate([np.interp([xa, xb], view.branch_bar, view.branch_mm),
                           view.branch_mm[near], [view.target_mm]])
    pad = 0.1 * max(float(np.ptp(seen)), 4 * view.eps_mm)
    ax_b.axhspan(view.target_mm - view.eps_mm, view.target_mm + view.eps_mm, color="tab:orange",
                 alpha=0.15, lw=0)
    ax_b.set_xlim(xa, xb)
    ax_b.set_ylim(seen.min() - pad, seen.max() + pad)
    ax_b.set_title(f"(B) near the roots; band: the bisection's ±{view.eps_mm:g} mm",
                   fontsize=9)
    return fig


# ----------------------------------------------------------------------------- trial replay
def find_trials(folder: str | Path) -> pd.DataFrame:
    """Every recorded controller trial under ``folder`` (run folders with ``run.json`` of kind
    ``"controller run"``, as :func:`softact.protocols.seed000.run_trials` writes them).

    Returns
    -------
    pandas.DataFrame
        Columns ``trajectory``, ``controller``, ``trial``, ``status``, ``duration_s`` (of the
        trajectory as scheduled) and ``path``, sorted.

    Raises
    ------
    ValueError
        When ``folder`` holds no controller trial.
    """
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
    """The first complete trial of ``controller`` in a :func:`find_trials` table; else the first
    complete trial of any controller; else the first trial.

    Examples
    --------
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
    """One recorded trial, ready to replay (:func:`load_replay`).

    Attributes
    ----------
    controller, trajectory : str
    trial : int
    status : str
        How the run ended (``"complete"``, ``"error"``, ...).
    path : Path
    log : pandas.DataFrame
        Per sample: ``t_s`` (s since the trajectory started), ``step``, ``h_target_mm``,
        ``p_cmd_bar``, ``p_meas_bar``, ``h_mm`` and ``error_mm`` (``h_mm - h_target_mm``).
    commands : pandas.DataFrame
        The controller's ``commands.csv`` (``t_s`` on the same clock).
    """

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
    """Load a trial folder written by :func:`softact.protocols.seed000.run_trials`.

    Raises ``ValueError`` naming the file for a folder that is not a controller trial.
    """
    from softact.protocols.trials import _read_commands, _trial_log
    from softact.rig.runs import load_run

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
    """A trial at one moment: the last sample at or before ``t_s`` and the command in force.

    ``iterations``, ``converged`` are the command's inverse's (NaN for a controller without an
    inverse); ``clamped`` counts the targets clamped so far.
    """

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
    """The trial's sample at time ``t_s`` (the last one at or before it; the first before the
    first sample) and the last command the controller gave by then.

    Examples
    --------
    >>> log = pd.DataFrame({"t_s": [0.0, 0.5, 1.0], "step": [0, 0, 1],
    ...                     "h_target_mm": [3.5, 3.5, 4.5], "p_cmd_bar": [0.02, 0.02, 0.04],
    ...                     "p_meas_bar": [0.0, 0.02, 0.03], "h_mm": [3.3, 3.6, 3.9],
    ...                     "error_mm": [-0.2, 0.1, -0.6]})
    >>> cmds = pd.DataFrame({"t_s": [0.0, 1.0], "iterations": [9.0, 2.0],
    ...                      "converged": [1.0, 1.0], "clamped": [0, 0]})
    >>> rp = Replay("mpi", "full", 0, "complete", Path("."), log, cmds)
    >>> pt = replay_at(rp, 0.7)
    >>> pt.t_s, pt.target_mm, pt.error_mm, pt.iterations
    (0.5, 3.5, 0.1, 9.0)
    """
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
    """One line: the trial and its sample at ``t_s``.

    Examples
    --------
    >>> log = pd.DataFrame({"t_s": [0.0, 1.0], "step": [0, 1], "h_target_mm": [3.5, 4.5],
    ...                     "p_cmd_bar": [0.02, 0.04], "p_meas_bar": [0.0, 0.03],
    ...                     "h_mm": [3.3, 3.9], "error_mm": [-0.2, -0.6]})
    >>> cmds = pd.DataFrame({"t_s": [0.0], "iterations": [float("nan")],
    ...                      "converged": [float("nan")], "clamped": [0]})
    >>> print(describe_replay(Replay("poly", "full", 0, "complete", Path("."), log, cmds), 5))
    full / poly, trial 0 at 1.0 s (step 1): target 4.50 mm, measured 3.90 mm, error -0.60 mm,
    command 0.0400 bar, measured 0.0300 bar
    """
    pt = replay_at(replay, t_s)
    text = (f"{replay.label} at {pt.t_s:.1f} s (step {pt.step}): target {pt.target_mm:.2f} mm, "
            f"measured {pt.h_mm:.2f} mm, error {pt.error_mm:+.2f} mm, command "
            f"{pt.p_cmd_bar:.4f} bar, measured {pt.p_meas_bar:.4f} bar")
    if np.isfinite(pt.iterations):
        met = "met" if pt.converged == 1 else "not met"
        text += f"; inverse {pt.iterations:.0f} iteration(s)/pieces, {met}, {pt.clamped} clamped"
    return text


def plot_replay(replay: Replay, t_s: float) -> Figure:
    """Target and measured position, commanded and measured pressure, and the position error
    against time, drawn solid up to ``t_s`` (faint after), with a cursor at ``t_s``.

    Examples
    --------
    >>> log = pd.DataFrame({"t_s": [0.0, 1.0, 2.0], "step": [0, 1, 1],
    ...                     "h_target_mm": [3.5, 4.5, 4.5], "p_cmd_bar": [0.02, 0.04, 0.04],
    ...                     "p_meas_bar": [0.0, 0.03, 0.04], "h_mm": [3.3, 3.9, 4.4],
    ...                     "error_mm": [-0.2, -0.6, -0.1]})
    >>> cmds = pd.DataFrame({"t_s": [0.0], "iterations": [1.0], "converged": [1.0], "clamped": [0]})
    >>> fig = plot_replay(Replay("mpi", "full", 0, "complete", Path("."), log, cmds), 1.0)
    >>> [ax.get_ylabel().split()[0] for ax in fig.axes]
    ['position', 'pressure', 'error']
    """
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
    """``render(trajectory, controller, trial, t_s) -> (figure, text)`` over a
    :func:`find_trials` table, each trial folder loaded once.

    A combination that was not recorded raises ``ValueError`` naming what was.
    """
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


# ----------------------------------------------------------------------------- grid cell
def _scored(samples) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(t, x, y, mask)`` of a data set: a ``(t, x, y)`` or ``(t, x, y, mask)`` tuple, or
    anything with ``t``, ``x``, ``y`` and ``mask`` (a :class:`~softact.identify.RawSamples`)."""
    if hasattr(samples, "mask"):
        parts = (samples.t, samples.x, samples.y, samples.mask)
    else:
        parts = tuple(samples)
        if len(parts) not in (3, 4):
            raise ValueError(f"a data set is (t, x, y) or (t, x, y, mask), got {len(parts)} "
                             "arrays")
    t, x, y = (np.asarray(a, dtype=float).ravel() for a in parts[:3])
    mask = np.ones(t.size, dtype=bool) if len(parts) == 3 else np.asarray(parts[3], bool).ravel()
    if not t.size == x.size == y.size == mask.size:
        raise ValueError(f"a data set's t, x, y and mask differ in length: {t.size}, {x.size}, "
                         f"{y.size}, {mask.size}")
    if not mask.any():
        raise ValueError("a data set scores no sample (its mask is all False)")
    return t, x, y, mask


@dataclass(frozen=True, eq=False)
class GridCellView:
    """One fit of an MPI grid search against the data: :func:`grid_cell_view`.

    Attributes
    ----------
    row : pandas.Series
        The fit's row of the grid table (``results.csv``).
    model : MPIModel
        Its model (:func:`softact.identify.grid.model_from_row`).
    heat : pandas.DataFrame
        The grid's lowest ``heat_by`` per (``n_p`` rows, ``n_d`` columns) over its candidate
        fits, NaN where a cell has none (:func:`grid_heat`).
    heat_by : str
        The table column of ``heat``: ``"rmse"`` (fitted rows), ``"raw_rmse"`` or ``"val_rmse"``.
    series : dict of str to pandas.DataFrame
        Per data set (e.g. ``"fitted"``, ``"held out"``): ``t_s``, ``x``, ``y``, ``y_model`` and
        ``residual`` (``y_model - y``) of its scored samples, in the data's physical units; the
        model runs over all of the set's samples from the demagnetised state at its first.
    rmse : dict of str to float
        RMSE of each set over its scored samples (output units).
    """

    row: pd.Series
    model: MPIModel
    heat: pd.DataFrame
    heat_by: str
    series: dict
    rmse: dict


def grid_heat(table: pd.DataFrame, by: str = "rmse", candidates: bool = False) -> pd.DataFrame:
    """Lowest finite ``by`` per (n_p, n_d) over every other setting and start of a grid table
    (``candidates``: of its candidate fits only, NaN in a cell without one).

    Examples
    --------
    >>> t = pd.DataFrame({"n_p": [1, 1, 2], "n_d": [0, 0, 1], "rmse": [0.5, 0.2, float("nan")],
    ...                   "candidate": [True, False, False]})
    >>> h = grid_heat(t)
    >>> h.index.tolist(), h.columns.tolist(), float(h.loc[1, 0]), bool(np.isnan(h.loc[2, 1]))
    ([1, 2], [0, 1], 0.2, True)
    >>> float(grid_heat(t, candidates=True).loc[1, 0])
    0.5
    """
    cells = {"index": sorted(table["n_p"].unique()), "columns": sorted(table["n_d"].unique())}
    if by not in table:
        raise ValueError(f"grid_heat: no column {by!r} in the grid table")
    sel = table[table["candidate"].astype(bool)] if candidates else table
    value = sel[by].astype(float)
    if not np.isfinite(value).any():
        return pd.DataFrame(np.nan, **cells)
    heat = sel[np.isfinite(value)].groupby(["n_p", "n_d"])[by].min().unstack("n_d")
    return heat.reindex(**cells).astype(float)


def grid_cell_view(table: pd.DataFrame, n_p: int, n_d: int, start_index: int, series: dict,
                   scaling, *, heat_by: str = "rmse", **settings) -> GridCellView:
    """A grid cell's fit against the data sets it is judged on.

    Parameters
    ----------
    table : pandas.DataFrame
        A grid table (:func:`softact.identify.grid.read_results` of ``results.csv``).
    n_p, n_d, start_index : int
        The cell and the start. When the table holds several fits of it (other threshold schemes
        or regularisation weights), ``settings`` (e.g. ``lam_play=1e-4``) narrow them down and the
        lowest RMSE among the rest is taken.
    series : dict of str to data set
        Data sets in physical units: ``(t_s, x, y)``, ``(t_s, x, y, mask)`` or a
        :class:`~softact.identify.RawSamples`. The model runs over every sample of a set from
        the demagnetised state at its first, and is scored on the masked ones, so a window or a
        held-out part of a log keeps the history before it (as the grid search scores them).
    scaling : Scaling
        The data's normalisation (the grid's ``FitData.scaling``).
    heat_by : str
        Table column the heat map shows (``"val_rmse"`` for a grid selected on held-out samples).

    Raises
    ------
    ValueError
        No fit of that cell in the table (naming the cells there), or the fit failed (its reason).
    """
    from softact.identify.fit import FitData
    from softact.identify.grid import model_from_row

    sel = table[(table.n_p == int(n_p)) & (table.n_d == int(n_d))
                & (table.start_index == int(start_index))]
    for key, value in settings.items():
        sel = sel[sel[key] == value]
    if sel.empty:
        cells = sorted({(int(a), int(b)) for a, b in zip(table.n_p, table.n_d)})
        raise ValueError(f"no fit with n_p = {n_p}, n_d = {n_d}, start {start_index} "
                         f"{settings or ''} in the grid table; its cells (n_p, n_d): {cells}")
    ok = sel[np.isfinite(sel["rmse"].astype(float))]
    if ok.empty:
        raise ValueError(f"fit {sel.fit_id.iloc[0]} failed: {sel.message.iloc[0]}")
    row = ok.loc[ok["rmse"].astype(float).idxmin()]
    sets = {name: _scored(samples) for name, samples in series.items()}
    _, x0, y0, _ = next(iter(sets.values()))
    data = FitData.from_arrays(scaling.x_to_n(x0), scaling.y_to_n(y0), scaling)
    model = model_from_row(row, data)
    frames, rmse = {}, {}
    for name, (t, x, y, mask) in sets.items():
        y_model = model.predict(x)[0][mask]
        frames[name] = pd.DataFrame({"t_s": t[mask], "x": x[mask], "y": y[mask],
                                     "y_model": y_model, "residual": y_model - y[mask]})
        rmse[name] = float(np.sqrt(np.mean((y_model - y[mask]) ** 2)))
    return GridCellView(row, model, grid_heat(table, heat_by, candidates=True), heat_by, frames,
                        rmse)


def describe_grid_cell(view: GridCellView, y_unit: str = "mm") -> str:
    """One line: the fit, its status and the RMSE of every data set."""
    row = view.row
    flags = "candidate" if row["candidate"] else ", ".join(
        f for f, ok in (("not converged", row["status"] == "converged"),
                        ("unbounded", row["bounded"]), ("not sparse", row["sparse"])) if not ok)
    scores = ", ".join(f"{name} RMSE {value:.4g} {y_unit}" for name, value in view.rmse.items())
    return (f"n_p = {row['n_p']}, n_d = {row['n_d']}, start {row['start_index']} "
            f"({row['start']}): {row['status']}, {flags}; {scores}")


_HEAT_LABELS = {"rmse": "RMSE on the fitted rows", "raw_rmse": "RMSE on the raw samples",
                "val_rmse": "RMSE on the held-out samples"}


def plot_grid_cell(view: GridCellView, x_label: str = "pressure (bar)",
                   y_label: str = "position (mm)") -> Figure:
    """(A) the loops: data and model output against the input; (B) residuals against time;
    (C) residuals against the input; (D) the grid's heat map (``n_p`` across, ``n_d`` up, as
    notebook 02 draws it) with this cell boxed.

    Examples
    --------
    >>> from softact.hysteresis.models import Scaling
    >>> table = pd.DataFrame({"n_p": [1, 2], "n_d": [0, 0], "start_index": [0, 0],
    ...     "rmse": [0.5, 0.2], "r_scheme": "uniform", "d_scheme": "uniform", "lam_play": 0.0,
    ...     "lam_dz": 0.0, "start": "convex", "seed": 0, "rmse_n": [0.1, 0.04],
    ...     "raw_rmse": np.nan, "raw_max": np.nan, "val_rmse": np.nan, "val_max": np.nan,
    ...     "status": "converged", "fit_id": ["a", "b"], "w": ["[1.0]", "[0.5, 0.5]"], "v": "[]",
    ...     "candidate": True, "bounded": True, "sparse": True})
    >>> data = (np.arange(4.0), np.array([0.0, 0.1, 0.2, 0.1]), np.array([3.3, 5.0, 8.0, 6.0]))
    >>> view = grid_cell_view(table, 2, 0, 0, {"fitted": data}, Scaling(0.0, 0.2, 3.3, 25.7))
    >>> fig = plot_grid_cell(view)
    >>> [ax.get_title()[:3] for ax in fig.axes[:4]], fig.axes[1].patches[-1].get_xy()
    (['(A)', '(D)', '(B)', '(C)'], (0.5, -0.5))
    """
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Rectangle

    fig = Figure(figsize=(9.6, 6.6), layout="constrained")
    (ax_a, ax_d), (ax_b, ax_c) = fig.subplots(2, 2)
    colours = dict(zip(view.series, ("tab:blue", "tab:green", "tab:purple", "tab:brown")))
    for k, (name, frame) in enumerate(view.series.items()):
        c, z = colours[name], 2 + len(view.series) - k      # the first set drawn on top
        ax_a.plot(frame.x, frame.y, ".", ms=2, color=c, alpha=0.35, label=f"{name}: data",
                  zorder=z)
        ax_a.plot(frame.x, frame.y_model, lw=0.9, color=c, label=f"{name}: model", zorder=z)
        ax_b.plot(frame.t_s, frame.residual, lw=0.7, color=c,
                  label=f"{name}: RMSE {view.rmse[name]:.3g}", zorder=z)
        ax_c.plot(frame.x, frame.residual, ".", ms=2, color=c, zorder=z)
    ax_a.set(xlabel=x_label, ylabel=y_label)
    ax_a.set_title(f"(A) loops, n_p = {view.row['n_p']}, n_d = {view.row['n_d']}, start "
                   f"{view.row['start_index']} ({view.row['start']})", fontsize=9)
    ax_a.legend(fontsize=6.5, loc="upper left")
    for ax in (ax_b, ax_c):
        ax.axhline(0.0, color="black", lw=0.6)
        ax.set_ylabel(f"model - data ({y_label.split('(')[-1].rstrip(')')})")
    ax_b.set(xlabel="time (s)")
    ax_b.set_title("(B) residuals against time", fontsize=9)
    ax_b.legend(fontsize=6.5, loc="upper left")
    ax_c.set(xlabel=x_label)
    ax_c.set_title("(C) residuals against the input", fontsize=9)
    heat = view.heat
    values = heat.to_numpy(dtype=float).T                    # rows n_d, columns n_p
    finite = values[np.isfinite(values) & (values > 0)]
    norm = LogNorm(finite.min(), finite.max()) if finite.size and finite.min() < finite.max() \
        else None
    ax_d.set_facecolor("0.85")
    mesh = ax_d.imshow(values, origin="lower", aspect="auto", cmap="viridis", norm=norm,
                       extent=(-0.5, heat.shape[0] - 0.5, -0.5, heat.shape[1] - 0.5))
    fig.colorbar(mesh, ax=ax_d, label=f"lowest {_HEAT_LABELS.get(view.heat_by, view.heat_by)}")
    i = list(heat.index).index(view.row["n_p"])
    j = list(heat.columns).index(view.row["n_d"])
    ax_d.add_patch(Rectangle((i - 0.5, j - 0.5), 1, 1, fill=False, ec="red", lw=2))
    step_p = max(1, heat.shape[0] // 12)
    step_d = max(1, heat.shape[1] // 12)
    ax_d.set_xticks(range(0, heat.shape[0], step_p), [str(c) for c in heat.index[::step_p]],
                    fontsize=7)
    ax_d.set_yticks(range(0, heat.shape[1], step_d), [str(c) for c in heat.columns[::step_d]],
                    fontsize=7)
    ax_d.set(xlabel="play operators n_p", ylabel="dead-zone operators n_d")
    ax_d.grid(False)
    ax_d.set_title("(D) the grid's candidates, this cell boxed; grey: no candidate", fontsize=9)
    return fig


@dataclass(frozen=True, eq=False)
class GridSource:
    """A grid table and the data sets its cells are judged on, for :func:`grid_renderer`.

    Attributes
    ----------
    table : pandas.DataFrame
        The grid table (``results.csv``).
    series : dict
        Data sets by name, as :func:`grid_cell_view` takes them.
    scaling : Scaling
        The grid data's normalisation.
    heat_by : str
        Table column of the heat map, and of :meth:`best`.
    """

    table: pd.DataFrame
    series: dict
    scaling: object
    heat_by: str = "rmse"

    def values(self, column: str) -> list:
        """The grid's distinct values of ``n_p``, ``n_d`` or ``start_index``, ascending."""
        return sorted(int(v) for v in self.table[column].unique())

    def best(self) -> tuple[int, int, int]:
        """``(n_p, n_d, start_index)`` of the candidate with the lowest ``heat_by`` (the grid
        search's selection by the same errors), or of the first fit when there is none."""
        cand = self.table[self.table["candidate"].astype(bool)]
        value = cand[self.heat_by].astype(float)
        row = cand.loc[value.idxmin()] if np.isfinite(value).any() else self.table.iloc[0]
        return int(row["n_p"]), int(row["n_d"]), int(row["start_index"])


def grid_renderer(grids: dict) -> Callable[..., tuple[Figure, str]]:
    """``render(grid, n_p, n_d, start) -> (figure, text)`` over named :class:`GridSource`\\ s,
    each cell's view computed once. A cell the grid does not hold raises ``ValueError`` naming
    the cells it has.
    """
    cache: dict = {}

    def render(grid: str, n_p: int, n_d: int, start: int):
        if grid not in grids:
            raise ValueError(f"no grid {grid!r}; the grids: {list(grids)}")
        key = (grid, int(n_p), int(n_d), int(start))
        if key not in cache:
            src = grids[grid]
            cache[key] = grid_cell_view(src.table, n_p, n_d, start, src.series, src.scaling,
                                        heat_by=src.heat_by)
        view = cache[key]
        return plot_grid_cell(view), f"{grid}: {describe_grid_cell(view)}"

    return render


def grid_explorer(grids: dict, grid: str | None = None, cell: tuple | None = None,
                  name: str = "grid"):
    """The grid explorer in JupyterLab: a dropdown of the grids, and for the chosen one sliders
    over its ``n_p`` and ``n_d`` and a dropdown of its starts (:func:`explorer` over
    :func:`grid_renderer`).

    Each grid has its own controls (only the chosen grid's are shown), so a cell on the screen
    is always one the grid holds and choosing another grid redraws once, at the cell last shown
    there (at first its :meth:`GridSource.best`).

    Parameters
    ----------
    grids : dict of str to GridSource
    grid : str, optional
        The grid shown first (default: the first).
    cell : (n_p, n_d, start_index), optional
        Its cell shown first (default: its :meth:`GridSource.best`).
    name : str
        The explorer's name (:func:`explorer`).
    """
    import ipywidgets as widgets

    grid = grid if grid is not None else next(iter(grids))
    base = grid_renderer(grids)
    controls = {"grid": widgets.Dropdown(options=list(grids), value=grid, description="grid")}
    own = {}
    for key, src in grids.items():
        n_p, n_d, start = cell if (key == grid and cell is not None) else src.best()
        names = src.table.drop_duplicates("start_index").set_index("start_index")["start"]
        own[key] = {
            "n_p": widgets.SelectionSlider(options=src.values("n_p"), value=int(n_p),
                                           description="n_p", continuous_update=False),
            "n_d": widgets.SelectionSlider(options=src.values("n_d"), value=int(n_d),
                                           description="n_d", continuous_update=False),
            "start": widgets.Dropdown(options=[(f"{int(i)} ({names[i]})", int(i))
                                               for i in sorted(names.index)],
                                      value=int(start), description="start")}
        controls.update({f"{key}/{k}": w for k, w in own[key].items()})

    def show(change=None) -> None:
        chosen = controls["grid"].value
        for key, ws in own.items():
            for w in ws.values():
                w.layout.display = None if key == chosen else "none"

    def render(grid: str, **values):
        return base(grid, *(values[f"{grid}/{k}"] for k in ("n_p", "n_d", "start")))

    controls["grid"].observe(show, names="value")
    show()
    rows = [["grid", *(f"{key}/start" for key in grids)],
            [f"{key}/{k}" for key in grids for k in ("n_p", "n_d")]]
    return explorer(render, controls, name=name, rows=rows)


# ----------------------------------------------------------------------------- widget wiring
def figure_digest(fig: Figure) -> str:
    """Short hash of the data a figure draws: every line's points and every patch's path.

    Examples
    --------
    >>> fig = Figure()
    >>> ax = fig.subplots()
    >>> _ = ax.plot([0, 1], [0, 1])
    >>> a = figure_digest(fig)
    >>> _ = ax.lines[0].set_ydata([0, 2])
    >>> a == figure_digest(fig), len(a)
    (False, 12)
    """
    h = hashlib.sha1()
    for ax in fig.axes:
        for line in ax.lines:
            h.update(np.ascontiguousarray(line.get_xydata(), dtype=np.float64).tobytes())
        for patch in ax.patches:
            xy = patch.get_patch_transform().transform(patch.get_path().vertices)
            h.update(np.ascontiguousarray(xy, dtype=np.float64).tobytes())
    return h.hexdigest()[:12]


def figure_png(fig: Figure) -> bytes:
    """The figure as PNG bytes, cropped to what it draws, as a notebook shows a figure; a
    figure made with pyplot is closed (an explorer makes one per redraw).

    Examples
    --------
    >>> fig = Figure()
    >>> _ = fig.subplots().plot([0, 1], [0, 1])
    >>> figure_png(fig)[:8]
    b'\\x89PNG\\r\\n\\x1a\\n'
    """
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def explorer(render: Callable[..., tuple[Figure, str]], controls: dict, *, name: str,
             rows: list | None = None):
    """Wire ipywidgets controls to a render function: every change of a value redraws.

    Parameters
    ----------
    render : callable
        ``render(**values) -> (figure, text)``, called with every control's current value under
        its key; a ``ValueError`` it raises is shown instead of the figure.
    controls : dict of str to ipywidgets widget
        The controls (anything with a ``value`` trait).
    name : str
        The explorer's name, written with its state (``data-explorer``) for a browser test.
    rows : list of list, optional
        Layout of the controls by key, one list per row (default: one row); a row may also hold
        other widgets (e.g. a ``Play`` button driving a slider).

    Returns
    -------
    ipywidgets.VBox
        Of class ``softact-explorer-NAME``: the controls, a state line (an HTML element of class
        :data:`STATE_CLASS` with the text, and attributes ``data-count`` counting redraws and
        ``data-digest``, :func:`figure_digest` of the figure) and the figure as a PNG image
        widget. Its ``draw()`` attribute redraws; ``last`` holds the last values drawn,
        ``digest`` their figure's digest.

    Notes
    -----
    The figure is an ``ipywidgets.Image``, not an ``Output`` widget: a batch client (papermill,
    nbclient) mimics an ``Output`` widget by writing its state back to the kernel on the shell
    channel while it waits on that channel for the cell's reply, and now and then never sees
    the reply (the cell then hangs with the kernel idle). An image is state the kernel sends;
    no client writes anything back, so a batch run with widgets cannot block.
    """
    import ipywidgets as widgets

    image = widgets.Image(format="png")
    state = widgets.HTML()
    state.add_class(STATE_CLASS)
    layout = rows or [list(controls)]
    box = widgets.VBox([*(widgets.HBox([controls[k] if isinstance(k, str) else k for k in row])
                          for row in layout), state, image])
    box.add_class(f"softact-explorer-{name}")
    box.count, box.last, box.digest = 0, None, ""

    def draw(_change=None) -> None:
        values = {key: ctrl.value for key, ctrl in controls.items()}
        box.count += 1
        try:
            fig, text = render(**values)
        except ValueError as exc:
            fig, text = None, f"cannot draw: {exc}"
        box.digest = "" if fig is None else figure_digest(fig)
        image.value = b"" if fig is None else figure_png(fig)
        box.last = values
        state.value = (f'<div data-explorer="{html.escape(name)}" data-count="{box.count}" '
                       f'data-digest="{box.digest}">{html.escape(text)}</div>')

    for ctrl in controls.values():
        ctrl.observe(draw, names="value")
    box.draw = draw
    draw()
    return box
