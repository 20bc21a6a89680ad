"""Position-control experiments of seed 000 (II-E, III-B, III-C) on the rig or the virtual rig.

A :class:`Trajectory` is data: a list of target positions with their dwell times. Seed 000's two
are :func:`seed000_full` (3.5 -> 20.5 -> 3.5 mm in 1 mm steps, 5 s each) and
:func:`seed000_half` (3.5 -> 10.5 -> 3.5 mm); any other comes from a CSV file
(:func:`read_trajectory`).

:func:`run_trials` drives a controller (``command(target, measurement, dt)`` / ``reset()``, see
:mod:`softact.control`) through :func:`softact.rig.runs.run_sequence` on any serial URL: the
virtual rig ``sim://`` by default (each trial with its own noise seed) or a real port. Every trial
is a run folder (``pressure.csv``, ``camera.csv``, ``merged.csv``, ``run.json``) plus
``commands.csv``, the controller's own log written as it commands::

    t_s            schedule time of the sample that triggered the command, s
    seq            that sample's sequence number (joins pressure.csv)
    step           trajectory step (0-based)
    h_target_mm    target position, mm
    h_feedback_mm  camera position the controller saw (NaN for feedforward), mm
    p_cmd_bar      pressure the controller asked for, bar
    iterations     bisection iterations, or linear pieces the exact inverse walked (MPI; empty
                   otherwise)
    converged      1 when the inverse met the target (MPI; empty otherwise)
    clamped        targets clamped so far: outside the model's range, or (MPI) not reachable
                   from the state the model was in

A lost link ends the trial (and the remaining trials) with the rig vented and the log kept;
the trial's ``status`` says so.

The controllers are built from fitted models only (:func:`fit_controller_models` identifies
them from a characterisation log; :func:`load_controller_models` reads model JSON files):
nothing here knows the twin's parameters.

Examples
--------
>>> import tempfile
>>> traj = step_trajectory(3.5, 5.5, dwell_s=2.0)
>>> traj.targets.tolist(), traj.phases.tolist()[-1]
([3.5, 4.5, 5.5, 4.5, 3.5], 'deflation')
>>> from softact import paper
>>> ctrl = PolyFeedforward(paper.hbma_poly(), h_range=(3.5, 25.7))
>>> exp = run_trials(ctrl, traj, "sim://", trials=1, seed=5, out_dir=tempfile.mkdtemp(),
...                  progress=False)
>>> trial = exp.trials[0]
>>> trial.status, list(trial.log.columns)
('complete', ['t_s', 'step', 'h_target_mm', 'p_cmd_bar', 'p_meas_bar', 'h_mm'])
>>> len(trial.commands), trial.commands.p_cmd_bar.round(4).tolist()[:2]
(5, [0.0111, 0.0412])
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import parse_qs, urlencode, urlsplit

import numpy as np
import pandas as pd

from softact import metrics
from softact.control.feedforward import INVERSES, FeedforwardPID, MPIFeedforward, PolyFeedforward
from softact.control.pid import PID
from softact.errors import DataError
from softact.files import check_output_dir, unusable
from softact.models import MPIModel, PolyModel, load_model, save_model
from softact.preprocess import read_csv_text

__all__ = [
    "Trajectory",
    "step_trajectory",
    "seed000_full",
    "seed000_half",
    "read_trajectory",
    "write_trajectory",
    "get_trajectory",
    "CONTROLLERS",
    "ControllerModels",
    "fit_controller_models",
    "load_controller_models",
    "notebook02_model_files",
    "resolve_models",
    "record_models",
    "make_controller",
    "Trial",
    "Experiment",
    "run_trials",
    "trial_url",
    "COMMAND_COLUMNS",
    "cli_run_controller",
]

#: Columns of ``commands.csv``.
COMMAND_COLUMNS = ("t_s", "seq", "step", "h_target_mm", "h_feedback_mm", "p_cmd_bar",
                   "iterations", "converged", "clamped")

#: Controller kinds :func:`make_controller` builds.
CONTROLLERS = ("poly", "mpi", "mpi+pid")


# ----------------------------------------------------------------------------- trajectories
@dataclass(frozen=True)
class Trajectory:
    """A step trajectory: target positions held one after another.

    Attributes
    ----------
    targets : ndarray
        Target position of each step (mm).
    dwell_s : ndarray
        How long each step is held (s).
    name : str
        Short name (used in folder and figure names).
    """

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
        """The :class:`softact.rig.runs.Schedule` (no set points: a controller computes them)."""
        from softact.rig.runs import Schedule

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


def seed000_full(dwell_s: float = 5.0) -> Trajectory:
    """Seed 000's full inflation: 3.5 -> 20.5 -> 3.5 mm in 1 mm steps held 5 s (II-E)."""
    return step_trajectory(3.5, 20.5, 1.0, dwell_s, name="full")


def seed000_half(dwell_s: float = 5.0) -> Trajectory:
    """Seed 000's half inflation: 3.5 -> 10.5 -> 3.5 mm in 1 mm steps held 5 s (II-E)."""
    return step_trajectory(3.5, 10.5, 1.0, dwell_s, name="half")


_TRAJ_HEADER = ("h_target_mm", "dwell_s")


def read_trajectory(path: str | Path, name: str | None = None) -> Trajectory:
    """Read a trajectory CSV: header ``h_target_mm,dwell_s``, one row per step.

    Raises ``ValueError`` naming the file, row (file line) and column for a missing column, an
    empty or non-numeric cell, a non-finite value or a dwell that is not positive.

    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "ramp.csv"
    >>> _ = p.write_text("h_target_mm,dwell_s\\n4,5\\n6,5\\n4,2.5\\n")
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


def get_trajectory(spec: str, dwell_s: float = 5.0) -> Trajectory:
    """``"full"``, ``"half"`` (seed 000) or the path of a trajectory CSV."""
    if spec == "full":
        return seed000_full(dwell_s)
    if spec == "half":
        return seed000_half(dwell_s)
    return read_trajectory(spec)


# ----------------------------------------------------------------------------- models
@dataclass(frozen=True)
class ControllerModels:
    """The fitted models the controllers are built from.

    Attributes
    ----------
    mpi : MPIModel
        Pressure (bar) -> position (mm), inverted by :class:`MPIFeedforward`.
    poly : PolyModel
        ``P(H)``: pressure (bar) from position (mm), used by :class:`PolyFeedforward`.
    h_range : (float, float)
        Positions the models were identified on (mm); targets outside are clamped.
    source : str
        Where the models came from.
    details : dict
        Fit statistics and the candidates tried (for the notebook).
    """

    mpi: MPIModel
    poly: PolyModel
    h_range: tuple
    source: str
    details: dict = field(default_factory=dict)

    def save(self, folder: str | Path) -> tuple[Path, Path]:
        """Write ``mpi_model.json`` and ``poly_model.json`` into ``folder``."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        paths = folder / "mpi_model.json", folder / "poly_model.json"
        save_model(self.mpi, paths[0])
        save_model(self.poly, paths[1])
        return paths


#: MPI configurations tried by :func:`fit_controller_models`, most detailed first:
#: (n_p, n_d, lambda) with seed 000's power-law threshold schemes.
DEFAULT_MPI_CANDIDATES = ((28, 30, 1e-4), (28, 30, 1e-3), (28, 30, 1e-2), (20, 15, 1e-3),
                          (15, 10, 1e-3), (12, 8, 1e-3), (10, 5, 1e-3), (10, 5, 1e-2))


def _dips_mm(model: MPIModel, eps: float) -> tuple[float, int]:
    """Deepest dip (mm) and most roots of a target, from a quick invertibility report."""
    rep = model.invertibility(eps=eps, n_grid=20, n_random=0)
    return rep.max_depth * model.scaling.y_span, rep.max_roots


def fit_controller_models(log_path: str | Path, *, eps: float = 0.05,
                          candidates=DEFAULT_MPI_CANDIDATES, degree: int = 6,
                          preprocess_config=None, progress: bool = False) -> ControllerModels:
    """Identify both controllers' models from a characterisation log (seed 000 II-C, II-D).

    The log is preprocessed (:func:`softact.preprocess.preprocess`: transients out, smoothing,
    resampling, input hold); ``P(H)`` is the degree-``degree`` polynomial of the measured
    pressure against position (:func:`softact.identify.fit_poly`); the MPI model is the
    lowest-RMSE successful fit (:func:`softact.identify.fit_mpi`, convex start) among
    ``candidates``. Dips in a candidate's branches are reported (its deepest dip and the most
    roots a target has, from a quick :func:`~softact.operators.invertibility` report), not held
    against it: both inverses meet every target the model can reach.

    Parameters
    ----------
    log_path : path
        CSV with ``t_s``, ``p_meas_bar``, ``h_mm`` (and ``p_cmd_bar`` for the settle test), or a
        run folder holding one.
    eps : float
        Bisection tolerance (mm) for the candidates' reports.
    candidates : sequence of (n_p, n_d, lambda)
        MPI configurations to try.
    degree : int
        Degree of ``P(H)``.
    preprocess_config : PreprocessConfig, optional
    progress : bool
        tqdm bar over the candidates.

    Raises
    ------
    ValueError
        If no candidate fit succeeds (the message lists the statuses).
    """
    from tqdm import tqdm

    from softact.identify import FitData, MPIConfig, find_run_csv, fit_mpi, fit_poly
    from softact.preprocess import PreprocessConfig, preprocess, read_log

    csv = find_run_csv(log_path)
    prep = preprocess(read_log(csv), preprocess_config or PreprocessConfig())
    poly_fit = fit_poly(prep.y, prep.x, degree, input_col=prep.log.output_col,
                        output_col=prep.log.input_col, provenance=prep.provenance())
    data = FitData.from_prepared(prep)
    rows, best = [], None
    for n_p, n_d, lam in tqdm(candidates, desc="MPI fits", disable=not progress, leave=False):
        fit = fit_mpi(data, MPIConfig(n_p=int(n_p), n_d=int(n_d), lam_play=lam, lam_dz=lam))
        dip_mm, max_roots = _dips_mm(fit.model, eps) if fit.success else (math.nan, 0)
        rows.append({"n_p": int(n_p), "n_d": int(n_d), "lam": float(lam), "rmse_mm": fit.rmse,
                     "status": fit.status, "success": bool(fit.success), "dip_mm": dip_mm,
                     "max_roots": max_roots})
        if fit.success and (best is None or fit.rmse < best.rmse):
            best = fit
    table = pd.DataFrame(rows)
    if best is None:
        raise ValueError(f"{csv}: none of the {len(rows)} MPI candidate fits succeeded: "
                         + "; ".join(f"{r['n_p']}x{r['n_d']}: {r['status']}" for r in rows))
    details = {"log": str(csv), "rows": prep.n, "poly_rmse_bar": poly_fit.rmse,
               "mpi_rmse_mm": best.rmse, "mpi_n_p": best.model.n_p, "mpi_n_d": best.model.n_d,
               "candidates": table}
    h_range = (float(prep.y.min()), float(prep.y.max()))
    return ControllerModels(best.model, poly_fit.model, h_range, f"fitted to {csv}", details)


def load_controller_models(mpi_path: str | Path, poly_path: str | Path) -> ControllerModels:
    """Read the two models from JSON (:func:`softact.models.load_model`).

    The position range is the MPI model's output range (its scaling).
    """
    mpi, poly = load_model(mpi_path), load_model(poly_path)
    if not isinstance(mpi, MPIModel):
        raise ValueError(f"{mpi_path}: expected an MPI or PI model, got {type(mpi).__name__}")
    if not isinstance(poly, PolyModel):
        raise ValueError(f"{poly_path}: expected a polynomial model, got {type(poly).__name__}")
    sc = mpi.scaling
    return ControllerModels(mpi, poly, (float(sc.y_min), float(sc.y_max)),
                            f"loaded from {mpi_path} and {poly_path}")


def notebook02_model_files() -> tuple[Path, Path] | None:
    """The models notebook 02 selected, if it has run: ``(MPI JSON, P(H) JSON)`` or ``None``.

    Looked for in ``02_mpi_grid_search/`` under :func:`softact.paths.results_dir`
    (``grid/best_model.json`` and ``poly_p_of_h.json``).
    """
    from softact import paths

    folder = paths.results_dir() / "02_mpi_grid_search"
    mpi, poly = folder / "grid" / "best_model.json", folder / "poly_p_of_h.json"
    return (mpi, poly) if mpi.is_file() and poly.is_file() else None


_SOURCES = ("auto", "notebook02", "bundled", "characterise", "files")


def resolve_models(source: str = "auto", *, folder: str | Path, port: str = "sim://",
                   characterisation_seed: int = 100, bundled_run: str = "", eps: float = 0.05,
                   mpi_file: str | Path = "", poly_file: str | Path = "",
                   candidates=DEFAULT_MPI_CANDIDATES, progress: bool = False) -> ControllerModels:
    """The controllers' models from the chosen source.

    ``"files"``: ``mpi_file`` and ``poly_file``; ``"notebook02"``: the models notebook 02 saved
    (:func:`notebook02_model_files`); ``"bundled"``: identified (:func:`fit_controller_models`)
    from a characterisation run bundled in ``data/runs/`` (``bundled_run``, or the first one);
    ``"characterise"``: record seed 000's characterisation (:func:`softact.rig.runs.characterise`)
    through ``port`` into ``folder/characterisation`` (on ``sim://`` with noise seed
    ``characterisation_seed``) and identify both models from it; ``"auto"``: notebook 02's
    models when they exist, else ``"bundled"`` when there is a bundled run, else
    ``"characterise"``. No source is refused for dips in its MPI model (the controllers handle
    them). The returned ``source`` says which was used and why.
    """
    if source not in _SOURCES:
        raise ValueError(f"model source: expected one of {_SOURCES}, got {source!r}")
    if source == "files":
        if not (mpi_file and poly_file):
            raise ValueError("model source 'files' needs mpi_file and poly_file")
        return load_controller_models(mpi_file, poly_file)
    why = ""
    if source in ("auto", "notebook02"):
        found = notebook02_model_files()
        if found is None and source == "notebook02":
            raise ValueError("notebook 02 has saved no models (run notebooks/02_mpi_grid_search)")
        if found is not None:
            models = load_controller_models(*found)
            return ControllerModels(models.mpi, models.poly, models.h_range,
                                    f"notebook 02: {models.source}")
        why = "notebook 02 has saved no models; "
    fit = {"eps": eps, "candidates": candidates, "progress": progress}
    if source in ("auto", "bundled"):
        from softact.identify import characterisation_csv

        try:
            csv, origin = characterisation_csv("bundled", bundled_run)
        except ValueError:
            if source == "bundled":
                raise
        else:
            models = fit_controller_models(csv, **fit)
            return ControllerModels(models.mpi, models.poly, models.h_range,
                                    f"{why}identified from the {origin}", models.details)
        why += "no bundled characterisation run; "
    from softact.rig.runs import characterise

    out = Path(folder) / "characterisation"
    res = characterise(trial_url(port, characterisation_seed if _base_seed(port, None) is not None
                                 else None), out_dir=out, progress=progress)
    if res.status != "complete":
        raise RuntimeError(f"characterisation on {port} ended with {res.status}: "
                           f"{res.meta.get('message', '')} (log kept in {out})")
    models = fit_controller_models(out, **fit)
    return ControllerModels(models.mpi, models.poly, models.h_range,
                            f"{why}identified from a characterisation recorded on {res.meta['port']}",
                            models.details)


def _file_record(path: Path) -> dict:
    return {"file": str(Path(path).resolve()),
            "sha256": hashlib.sha256(Path(path).read_bytes()).hexdigest()}


def record_models(models: ControllerModels, folder: str | Path, *, eps: float = 0.05) -> dict:
    """Save the controllers' models into ``folder`` and describe them, so that runs are traceable.

    Writes ``mpi_model.json`` and ``poly_model.json`` (:meth:`ControllerModels.save`) and
    ``models.json`` (``schema_version`` 1) holding the returned record.

    Returns
    -------
    dict
        ``source`` (where the models came from); ``mpi``: ``file`` (absolute path), ``sha256``,
        ``kind``, ``n_p``, ``n_d`` and the fit's ``rmse_mm``; ``poly``: ``file``, ``sha256``,
        ``degree`` and ``rmse_bar`` (RMSEs as the models' provenance records them, ``None``
        where it does not, e.g. for a published model); ``h_range_mm``; ``invertibility``: the
        MPI model's report (:meth:`~softact.models.MPIModel.invertibility`, tolerance ``eps``
        mm): ``monotone``, ``deepest_dip_mm``, ``max_roots`` and its ``summary`` text;
        ``record``: the path of ``models.json``.

    Examples
    --------
    >>> import json, tempfile
    >>> from softact import paper
    >>> m = ControllerModels(paper.hbma_mpi(), paper.hbma_poly(), (3.5, 25.7), "seed 000")
    >>> rec = record_models(m, tempfile.mkdtemp())
    >>> rec["mpi"]["n_p"], rec["mpi"]["rmse_mm"], round(rec["invertibility"]["deepest_dip_mm"], 2)
    (28, None, 0.45)
    >>> json.load(open(rec["record"]))["mpi"]["sha256"] == rec["mpi"]["sha256"]
    True
    """
    folder = Path(folder)
    mpi_path, poly_path = models.save(folder)
    rep = models.mpi.invertibility(eps=eps)

    def rmse(model):
        value = model.provenance.get("rmse")
        return None if value is None else float(value)

    record = {
        "schema_version": 1,
        "source": models.source,
        "mpi": {**_file_record(mpi_path), "kind": models.mpi.kind, "n_p": models.mpi.n_p,
                "n_d": models.mpi.n_d, "rmse_mm": rmse(models.mpi)},
        "poly": {**_file_record(poly_path), "degree": models.poly.degree,
                 "rmse_bar": rmse(models.poly)},
        "h_range_mm": [float(models.h_range[0]), float(models.h_range[1])],
        "invertibility": {"eps_mm": float(eps), "monotone": bool(rep.monotone),
                          "deepest_dip_mm": float(rep.max_depth * models.mpi.scaling.y_span),
                          "max_roots": int(rep.max_roots), "summary": rep.summary("bar", "mm")},
    }
    path = folder / "models.json"
    path.write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
    return {**record, "record": str(path.resolve())}


def make_controller(kind: str, models: ControllerModels, *, target_range=None,
                    inverse: str = "exact", eps: float = 0.05, max_iter: int = 64,
                    pid_gains=(0.001, 0.0005, 0.0), p_range=(0.0, 0.25), dt: float = 1 / 7.5):
    """Build a controller: ``"poly"``, ``"mpi"`` or ``"mpi+pid"`` (MPI feedforward + PID).

    The MPI feedforward uses ``inverse`` (``"exact"`` or seed 000's ``"bisection"`` with
    ``eps``, ``max_iter``; :class:`MPIFeedforward`) and accepts any MPI model: targets it cannot
    reach from its state are clamped and counted, dips are reported. ``pid_gains`` are
    ``(kp, ki, kd)`` of the PID on the camera position (bar per mm, bar per mm s, bar s per mm);
    its correction is limited to +-0.05 bar. The default is gentle: near the snap-through (where
    a fraction of a millibar moves the apex by millimetres) more integral action overshoots by
    several millimetres.

    >>> from softact import paper
    >>> m = ControllerModels(paper.hbma_mpi(), paper.hbma_poly(), (3.5, 25.7), "published")
    >>> ctrl = make_controller("mpi", m, inverse="bisection")
    >>> type(ctrl).__name__, ctrl.inverse
    ('MPIFeedforward', 'bisection')
    """
    lo, hi = models.h_range
    if kind == "poly":
        return PolyFeedforward(models.poly, h_range=(lo, hi), p_range=p_range)
    if kind in ("mpi", "mpi+pid"):
        ff = MPIFeedforward(models.mpi, inverse=inverse, eps=eps, max_iter=max_iter,
                            target_range=target_range)
        if kind == "mpi":
            return ff
        kp, ki, kd = (float(g) for g in pid_gains)
        return FeedforwardPID(ff, PID(kp, ki, kd, dt=dt, u_min=-0.05, u_max=0.05), p_range)
    raise ValueError(f"controller kind: expected one of {CONTROLLERS}, got {kind!r}")


# ----------------------------------------------------------------------------- running
def trial_url(port: str, seed: int | None) -> str:
    """``port`` with the trial's noise seed (``sim://`` only; other URLs are returned as is).

    >>> trial_url("sim://?drop=0.01", 7)
    'sim://?drop=0.01&seed=7'
    >>> trial_url("/dev/ttyACM0", 7)
    '/dev/ttyACM0'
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
        self.last_p: float | None = None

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
        self._step, self._t_last, self.last_p = tick.step, tick.t_s, p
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
    """One controller run over a trajectory.

    Attributes
    ----------
    controller : str
        Controller label.
    trajectory : Trajectory
    index : int
        Trial number (0-based).
    seed : int or None
        Noise seed of the virtual rig (``None`` on a real port).
    port : str
        URL the trial ran on.
    path : Path
        Run folder.
    status, message : str
        ``"complete"``, ``"error"`` (e.g. the link was lost: rig vented, log kept) or
        ``"interrupted"``, and what happened.
    log : pandas.DataFrame
        Per sample during the trajectory: ``t_s`` (s since the trajectory started), ``step``,
        ``h_target_mm``, ``p_cmd_bar`` (set point the rig applied), ``p_meas_bar``, ``h_mm``
        (camera position synced to the rig clock; NaN where no frame is near).
    commands : pandas.DataFrame
        ``commands.csv`` (see the module docstring).
    clamped : int
        Targets clamped into the model's range.
    """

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
        """Steady-state errors of this trial (:func:`softact.metrics.steady_state_errors`).

        Phases come from the trajectory, so a trial cut short keeps the right labels.
        """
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


def run_trials(controller, trajectory: Trajectory, port: str = "sim://", *, trials: int = 3,
               seed: int | None = None, out_dir: str | Path, label: str | None = None,
               update: str = "auto", p_range_bar=(0.0, 0.25), rate_hz: float = 7.5,
               settle_s: float = 2.0, blink=(500, 500, 3), camera="auto",
               progress: bool = True, settings: dict | None = None) -> Experiment:
    """Run ``controller`` over ``trajectory`` ``trials`` times and record each trial.

    Parameters
    ----------
    controller
        Any controller of :mod:`softact.control` (reset before every trial).
    trajectory : Trajectory
    port : str
        Serial URL: ``sim://`` (default; the virtual rig with its default twin) or a real port.
    trials : int
        Number of trials; on ``sim://`` trial ``i`` uses noise seed ``seed + i``.
    seed : int, optional
        Base noise seed (default: the URL's ``seed`` or 0). Ignored for real ports.
    out_dir : path
        Trials go into ``out_dir/trial_0``, ``trial_1``, ...
    label : str, optional
        Controller label (default: its class name).
    update : {"auto", "step", "sample"}
        When the controller is asked: once per step (feedforward) or on every sample with the
        camera position as measurement (feedback); ``"auto"`` picks by the controller's type.
    p_range_bar : (float, float)
        Set points the host accepts.
    rate_hz : float
        Sample rate of the rig.
    settle_s : float
        Vented baseline before and after each trial (s).
    blink : (on_ms, off_ms, count)
        Sync blinks of the LED before and after each trial.
    camera : "auto", None, path or camera source
        As in :func:`softact.rig.runs.run_sequence`; a path (a camera program's CSV, e.g.
        ``softact rig-sim --pty --camera-csv FILE``) is read from where it stands when each
        trial starts, so one log kept open across the trials serves them all.
    progress : bool
        Progress bars.
    settings : dict, optional
        Extra settings recorded in every ``run.json``.

    Returns
    -------
    Experiment
        The trials run; when one does not complete (e.g. the link was lost), it is the last
        one: the rig was vented and its log kept.
    """
    from softact.rig.client import RigClient
    from softact.rig.runs import FileCamera, load_run, run_sequence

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
        url = trial_url(port, trial_seed)
        folder = out_dir / f"trial_{i}"
        folder.mkdir(parents=True, exist_ok=True)
        controller.reset()
        policy = _ControllerPolicy(controller, folder / "commands.csv", per_sample, 1 / rate_hz)
        info = {"controller": label, "trajectory": trajectory.name, "trial": i,
                "seed": trial_seed, "update": "sample" if per_sample else "step",
                **(settings or {})}
        cam = camera
        if isinstance(camera, (str, Path)) and camera != "auto":
            cam = FileCamera(camera)
            cam.poll()   # frames of earlier trials (or before) stay out of this one
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # per command; one warning per trial below
                with RigClient(url, p_range_bar=p_range_bar) as client:
                    res = run_sequence(client, schedule, folder, policy=policy, camera=cam,
                                       rate_hz=rate_hz, settle_s=settle_s, blink=blink,
                                       progress=progress,
                                       kind="controller run", settings=info)
        finally:
            policy.close()
        run = load_run(folder)
        commands = _read_commands(folder / "commands.csv")
        clamped = int(commands["clamped"].iloc[-1]) if len(commands) else 0
        trial = Trial(label, trajectory, i, trial_seed, url, folder, res.status,
                      res.meta.get("message", ""), _trial_log(run, run.meta["schedule"]["start_s"]),
                      commands, clamped)
        done.append(trial)
        if clamped:
            warnings.warn(f"{label} trial {i}: {clamped} target(s) clamped, outside the model's "
                          f"range or out of its reach from its state (see "
                          f"{folder / 'commands.csv'})", stacklevel=2)
        if not trial.complete:
            break
    return Experiment(label, trajectory, done)


# ----------------------------------------------------------------------------- CLI
def _print_summary(exp: Experiment, settle_s: float) -> None:
    """The steady-state table; with fewer than two complete trials there is no repeatability."""
    table = exp.summary(settle_s)
    n = len(exp.complete)
    if n >= 2:
        print(table.round(4).to_string())
        return
    print(table[["trials", "mean_abs_mm", "max_abs_mm"]].round(4).to_string())
    print(f"repeatability: none from {n} complete trial (the scatter across trials needs at "
          "least 2: --trials 2 or more)")


def _run_controller_cmd(args) -> int:
    check_output_dir(args.out, option="--out")
    from softact.vision.live import run_camera

    camera = run_camera(args.camera, args.camera_device, args.camera_settings)
    traj = get_trajectory(args.trajectory, args.dwell)
    if args.mpi_model and args.poly_model:
        models = load_controller_models(args.mpi_model, args.poly_model)
    elif args.characterisation:
        models = fit_controller_models(args.characterisation, eps=args.eps)
    else:
        raise ValueError("give --mpi-model and --poly-model, or --characterisation LOG")
    out = Path(args.out)
    record = record_models(models, out / "models", eps=args.eps)
    mpi, poly = record["mpi"], record["poly"]
    fmt = (lambda v, unit: "n/a" if v is None else f"{v:.4g} {unit}")
    print(f"models: {models.source}")
    if "candidates" in models.details:
        cand = models.details["candidates"]
        print(cand[["n_p", "n_d", "lam", "rmse_mm", "status", "dip_mm", "max_roots"]].to_string(
            index=False, float_format=lambda v: f"{v:.3g}"))
    print(f"MPI: n_p = {mpi['n_p']}, n_d = {mpi['n_d']}, RMSE {fmt(mpi['rmse_mm'], 'mm')}; "
          f"P(H): degree {poly['degree']}, RMSE {fmt(poly['rmse_bar'], 'bar')}; positions "
          f"{record['h_range_mm'][0]:.2f}-{record['h_range_mm'][1]:.2f} mm")
    print(f"MPI inverse report (tolerance {args.eps:g} mm):")
    print(record["invertibility"]["summary"])
    print(f"models saved to {out / 'models'} (models.json: files, SHA-256, fit statistics)")
    in_runs = {**record, "invertibility": {k: v for k, v in record["invertibility"].items()
                                           if k != "summary"}}
    worst = 0
    for kind in args.controller:
        ctrl = make_controller(kind, models, target_range=traj.range_mm, inverse=args.inverse,
                               eps=args.eps)
        exp = run_trials(ctrl, traj, args.port, trials=args.trials, seed=args.seed,
                         out_dir=out / traj.name / kind.replace("+", "_"), label=kind,
                         progress=not args.no_progress, camera=camera,
                         settings={"inverse": args.inverse if kind != "poly" else None,
                                   "models": in_runs})
        for t in exp.trials:
            print(f"{kind} trial {t.index}: {t.status}" + (f" ({t.message})" if t.message else "")
                  + f", {t.clamped} clamped, {t.path}")
        seen = [t for t in exp.complete if np.isfinite(t.log["h_mm"]).any()]
        blind = [t for t in exp.complete if t not in seen]
        if blind:
            sync = json.loads((blind[0].path / "run.json").read_text()).get("sync", {})
            print(f"no camera position in {len(blind)} trial(s) "
                  f"({sync.get('error', 'no frame near the samples')}): the errors need the "
                  "camera. " + (f"Is the camera program writing {args.camera}?" if args.camera
                                else "On a serial port pass --camera FILE (the CSV t_cam_s,"
                                "h_mm,led a camera program writes; rig-sim --pty --camera-csv "
                                "FILE)"))
            worst = 1
        if seen:
            _print_summary(Experiment(exp.controller, exp.trajectory, seen), args.settle_s)
        worst = max(worst, 0 if len(exp.complete) == args.trials else 1)
    return worst


def cli_run_controller(parser: argparse.ArgumentParser) -> None:
    """``softact run-controller``: seed 000 step trajectories with a controller, N trials."""
    parser.add_argument("--port", default="sim://", help="serial URL: sim:// (default), a pty "
                        "path or /dev/ttyACM0")
    parser.add_argument("--trajectory", default="full",
                        help="'full', 'half' (seed 000) or a CSV with h_target_mm,dwell_s")
    parser.add_argument("--dwell", type=float, default=5.0, help="dwell per step for full/half, s")
    parser.add_argument("--controller", nargs="+", choices=CONTROLLERS, default=["poly", "mpi"],
                        help="controllers to run (default poly mpi)")
    parser.add_argument("--mpi-model", help="MPI model JSON")
    parser.add_argument("--poly-model", help="polynomial P(H) JSON")
    parser.add_argument("--characterisation", help="characterisation log (CSV or run folder) "
                        "to fit both models from, instead of model files")
    parser.add_argument("--trials", type=int, default=3, help="trials per controller (default 3)")
    parser.add_argument("--seed", type=int, default=None, help="base noise seed on sim://")
    parser.add_argument("--inverse", choices=INVERSES, default="exact",
                        help="MPI inverse: exact (continuous commands, default) or bisection "
                        "(seed 000's, tolerance --eps)")
    parser.add_argument("--eps", type=float, default=0.05, help="bisection tolerance, mm")
    parser.add_argument("--camera", default=None, help="camera CSV (t_cam_s,h_mm,led) a camera "
                        "program writes during the trials, e.g. rig-sim --pty --camera-csv FILE "
                        "(default: the virtual camera on sim://, none on a serial port)")
    parser.add_argument("--settle-s", type=float, default=2.5,
                        help="transient excluded after each step for the statistics, s")
    parser.add_argument("--camera-device", default=None, help="live camera tracked during each "
                        "trial (feedback for mpi+pid): index, /dev/videoN, URL or realsense[:SERIAL]")
    parser.add_argument("--camera-settings", default=None, help="tracking settings for "
                        "--camera-device (softact track --save-settings, or a tracked CSV's .json)")
    parser.add_argument("--out", required=True, help="folder for the trial run folders")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.set_defaults(func=_run_controller_cmd)
