"""Seed 000 (Sowaruth and Herzig): settings, trajectories, models, controllers and studies.

:data:`SETUP` holds the paper's settings (II-B to II-E); the controllers are built from fitted
models (:func:`fit_controller_models`, :func:`load_controller_models`). The published model's
studies (:func:`published`...) and the summaries of notebooks 02 and 03 (:func:`trial_full`...)
give the reproduction rows their numbers.

>>> SETUP.eps_mm, SETUP.max_iter, SETUP.rate_hz, seed000_half().range_mm
(0.05, 64, 7.5, (3.5, 10.5))
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from softact import metrics, paper, paths
from softact.control.feedforward import FeedforwardPID, MPIFeedforward, PolyFeedforward
from softact.control.pid import PID
from softact.hysteresis.models import MPIModel, PolyModel, load_model, save_model
from softact.hysteresis.operators import dead_zone
from softact.identify import excitation
from softact.identify.fit import MPIConfig, fit_mpi, fit_poly
from softact.identify.fitdata import FitData
from softact.identify.logs import file_sha256, read_log
from softact.identify.preprocess import PreprocessConfig, preprocess
from softact.protocols import trials as _trials
from softact.protocols.trials import (Experiment, Trajectory, _base_seed, read_trajectory,
                                      step_trajectory, trial_url)
from softact.rig.characterise import characterise
from softact.rig.run_folder import find_run_csv

__all__ = ["Seed000Setup", "SETUP", "seed000_full", "seed000_half", "get_trajectory",
           "CONTROLLERS", "ControllerModels", "DEFAULT_MPI_CANDIDATES", "fit_controller_models",
           "load_controller_models", "resolve_models", "record_models",
           "make_controller", "run_trials", "published_model_log", "bundled_runs",
           "characterisation_csv", "branch", "inverse_study", "published", "plateau", "offset",
           "poly_deviation", "bisection", "fit", "trial_phase", "trial_full", "trial_iterations",
           "trial_half", "run_plan", "trials_summary", "SteadyTables", "steady_tables", "step_table",
           "improvements", "improvement_lines", "mpi_comparison"]


@dataclass(frozen=True)
class Seed000Setup:
    """Seed 000's settings: bisection tolerance (mm) and cap, set-point range (bar), the full
    trajectory's range (mm), sample rate (Hz), characterisation loops' peaks and step (bar), hold (s)."""

    eps_mm: float = 0.05
    max_iter: int = 64
    p_range_bar: tuple = (0.0, 0.25)
    h_range_mm: tuple = (3.5, 20.5)
    rate_hz: float = 7.5
    loops_bar: tuple = (0.20, 0.15, 0.13, 0.12, 0.11, 0.08)
    step_bar: float = 0.005
    dwell_s: float = 5.0

    def staircase(self) -> excitation.Staircase:
        """The characterisation protocol (II-B), the peak of every loop held twice as long.

        >>> SETUP.staircase().duration_s
        1640.0
        """
        return excitation.staircase(self.loops_bar, self.step_bar, self.dwell_s, self.dwell_s)


SETUP = Seed000Setup()

#: The controller kinds of :func:`make_controller`.
CONTROLLERS = ("poly", "mpi", "mpi+pid")


def seed000_full(dwell_s: float = SETUP.dwell_s) -> Trajectory:
    """Seed 000's full inflation: 3.5 -> 20.5 -> 3.5 mm in 1 mm steps held 5 s (II-E)."""
    return step_trajectory(*SETUP.h_range_mm, 1.0, dwell_s, name="full")


def seed000_half(dwell_s: float = SETUP.dwell_s) -> Trajectory:
    """Seed 000's half inflation: 3.5 -> 10.5 -> 3.5 mm in 1 mm steps held 5 s (II-E)."""
    return step_trajectory(SETUP.h_range_mm[0], 10.5, 1.0, dwell_s, name="half")


def get_trajectory(spec: str, dwell_s: float = SETUP.dwell_s) -> Trajectory:
    """``"full"``, ``"half"`` (seed 000) or the path of a trajectory CSV."""
    if spec == "full":
        return seed000_full(dwell_s)
    if spec == "half":
        return seed000_half(dwell_s)
    return read_trajectory(spec)


# ----------------------------------------------------------------------------- models
@dataclass(frozen=True)
class ControllerModels:
    """The models the controllers are built from: MPI (bar -> mm), ``P(H)`` (mm -> bar), the
    positions they were identified on (mm; targets outside are clamped), their source, fit details."""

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


#: ``(n_p, n_d, lambda)`` tried by :func:`fit_controller_models`, most detailed first.
DEFAULT_MPI_CANDIDATES = ((28, 30, 1e-4), (28, 30, 1e-3), (28, 30, 1e-2), (20, 15, 1e-3),
                          (15, 10, 1e-3), (12, 8, 1e-3), (10, 5, 1e-3), (10, 5, 1e-2))


def _dips_mm(model: MPIModel, eps: float) -> tuple[float, int]:
    """Deepest dip (mm) and most roots of a target, from a quick invertibility report."""
    rep = model.invertibility(eps=eps, max_iter=SETUP.max_iter, n_grid=20, n_random=0)
    return rep.max_depth * model.scaling.y_span, rep.max_roots


def fit_controller_models(log_path: str | Path, *, eps: float = SETUP.eps_mm,
                          candidates=DEFAULT_MPI_CANDIDATES, degree: int = 6,
                          preprocess_config=None, progress: bool = False) -> ControllerModels:
    """Identify both controllers' models from a characterisation log (seed 000 II-C, II-D).

    The MPI model is the lowest-RMSE successful fit among ``candidates``; their dips are reported,
    not held against them: both inverses meet every reachable target.
    """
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
    """Read the two models from JSON; the position range is the MPI model's output range."""
    mpi, poly = load_model(mpi_path), load_model(poly_path)
    if not isinstance(mpi, MPIModel):
        raise ValueError(f"{mpi_path}: expected an MPI or PI model, got {type(mpi).__name__}")
    if not isinstance(poly, PolyModel):
        raise ValueError(f"{poly_path}: expected a polynomial model, got {type(poly).__name__}")
    sc = mpi.scaling
    return ControllerModels(mpi, poly, (float(sc.y_min), float(sc.y_max)),
                            f"loaded from {mpi_path} and {poly_path}")


_SOURCES = ("auto", "files", "bundled", "characterise")


def resolve_models(source: str = "auto", *, folder: str | Path, port: str = "sim://",
                   characterisation_seed: int = 100, bundled_run: str = "", eps: float = SETUP.eps_mm,
                   mpi_file: str | Path = "", poly_file: str | Path = "",
                   candidates=DEFAULT_MPI_CANDIDATES, progress: bool = False) -> ControllerModels:
    """The controllers' models from ``source``.

    ``"files"``: ``mpi_file`` and ``poly_file``; ``"bundled"``: identified from a run of ``data/runs/``;
    ``"characterise"``: seed 000's characterisation recorded through ``port`` and identified;
    ``"auto"``: the files when both are given, else bundled, else characterise.
    """
    if source not in _SOURCES:
        raise ValueError(f"model source: expected one of {_SOURCES}, got {source!r}")
    if source == "files" or (source == "auto" and mpi_file and poly_file):
        if not (mpi_file and poly_file):
            raise ValueError("model source 'files' needs mpi_file and poly_file")
        return load_controller_models(mpi_file, poly_file)
    why = "no model files given; " if source == "auto" else ""
    fit = {"eps": eps, "candidates": candidates, "progress": progress}
    if source in ("auto", "bundled"):
        try:
            csv, origin = characterisation_csv("bundled", bundled_run)
        except ValueError:
            if source == "bundled":
                raise
        else:
            return replace(fit_controller_models(csv, **fit), source=f"{why}identified from the {origin}")
        why += "no bundled characterisation run; "
    out = Path(folder) / "characterisation"
    res = characterise(trial_url(port, characterisation_seed if _base_seed(port, None) is not None
                                 else None), loops=SETUP.loops_bar, step=SETUP.step_bar,
                       dwell_s=SETUP.dwell_s, out_dir=out, progress=progress)
    if res.status != "complete":
        raise RuntimeError(f"characterisation on {port} ended with {res.status}: "
                           f"{res.meta.get('message', '')} (log kept in {out})")
    return replace(fit_controller_models(out, **fit),
                   source=f"{why}identified from a characterisation recorded on {res.meta['port']}")


def _file_record(path: Path) -> dict:
    return {"file": str(Path(path).resolve()),
            "sha256": file_sha256(path)}


def record_models(models: ControllerModels, folder: str | Path, *,
                  eps: float = SETUP.eps_mm) -> dict:
    """Save the models into ``folder`` and describe them in ``models.json``, so that runs are traceable.

    The record: ``source``; per model its file, ``sha256``, size and fit RMSE (``None`` for a
    published model); ``h_range_mm``; the MPI model's ``invertibility``; ``record``: its own path.

    >>> import tempfile
    >>> from softact import paper
    >>> m = ControllerModels(paper.hbma_mpi(), paper.hbma_poly(), (3.5, 25.7), "seed 000")
    >>> rec = record_models(m, tempfile.mkdtemp())
    >>> rec["mpi"]["n_p"], rec["mpi"]["rmse_mm"], round(rec["invertibility"]["deepest_dip_mm"], 2)
    (28, None, 0.45)
    """
    folder = Path(folder)
    mpi_path, poly_path = models.save(folder)
    rep = models.mpi.invertibility(eps=eps, max_iter=SETUP.max_iter)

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
                    inverse: str = "exact", eps: float = SETUP.eps_mm,
                    max_iter: int = SETUP.max_iter, pid_gains=(0.001, 0.0005, 0.0),
                    p_range=SETUP.p_range_bar, dt: float = 1 / SETUP.rate_hz):
    """Build a ``"poly"``, ``"mpi"`` or ``"mpi+pid"`` controller from ``models``.

    The MPI feedforward clamps and counts unreachable targets; the PID acts on the camera position
    with ``pid_gains`` (bar/mm, bar/(mm s), bar s/mm), its correction within +-0.05 bar: gentle, as
    more integral action overshoots by millimetres near the snap-through.

    >>> from softact import paper
    >>> m = ControllerModels(paper.hbma_mpi(), paper.hbma_poly(), (3.5, 25.7), "published")
    >>> ctrl = make_controller("mpi", m, inverse="bisection")
    >>> type(ctrl).__name__, ctrl.inverse
    ('MPIFeedforward', 'bisection')
    """
    if kind == "poly":
        return PolyFeedforward(models.poly, h_range=tuple(models.h_range), p_range=p_range)
    if kind in ("mpi", "mpi+pid"):
        ff = MPIFeedforward(models.mpi, inverse=inverse, eps=eps, max_iter=max_iter,
                            target_range=target_range)
        if kind == "mpi":
            return ff
        kp, ki, kd = (float(g) for g in pid_gains)
        return FeedforwardPID(ff, PID(kp, ki, kd, dt=dt, u_min=-0.05, u_max=0.05), p_range)
    raise ValueError(f"controller kind: expected one of {CONTROLLERS}, got {kind!r}")


def run_trials(controller, trajectory: Trajectory, port: str = "sim://", *,
               setup: Seed000Setup = SETUP, **kwargs) -> Experiment:
    """:func:`softact.protocols.trials.run_trials` with ``setup``'s set-point range and rate."""
    return _trials.run_trials(controller, trajectory, port, p_range_bar=setup.p_range_bar,
                              rate_hz=setup.rate_hz, **kwargs)


# ----------------------------------------------------------------------------- data
def published_model_log(model: MPIModel | None = None, *, rate_hz: float = SETUP.rate_hz,
                        noise_p_bar: float = 0.0005, noise_h_mm: float = 0.1, seed: int = 0,
                        loops=SETUP.loops_bar, step: float = SETUP.step_bar,
                        dwell_s: float = SETUP.dwell_s) -> pd.DataFrame:
    """A log of a known MPI model (default the published one) through seed 000's protocol, with seeded noise.

    >>> frame = published_model_log(seed=1)
    >>> len(frame), round(float(frame.h_mm.max()), 1)
    (12300, 25.8)
    """
    if not (noise_p_bar >= 0 and noise_h_mm >= 0):
        raise ValueError(f"noise levels must be >= 0, got {noise_p_bar!r} and {noise_h_mm!r}")
    model = paper.hbma_mpi() if model is None else model
    stairs = excitation.staircase(loops, step, dwell_s, dwell_s)
    t, p, loop = stairs.sample(rate_hz)
    h, _ = model.predict(p)
    rng = np.random.default_rng(seed)
    return pd.DataFrame({"t_s": t, "p_cmd_bar": p,
                         "p_meas_bar": p + noise_p_bar * rng.standard_normal(t.size),
                         "h_mm": h + noise_h_mm * rng.standard_normal(t.size),
                         "loop": loop})


def bundled_runs() -> list[Path]:
    """Run folders under ``data/runs/`` that hold a ``run.json``, sorted by name."""
    root = paths.runs_dir()
    return sorted(p for p in root.iterdir() if (p / "run.json").is_file()) if root.is_dir() else []


def characterisation_csv(source: str = "auto", run: str = "", *, folder: str | Path | None = None,
                         columns: tuple[str, ...] = ("t_s", "p_meas_bar", "h_mm"),
                         **generate) -> tuple[Path, str]:
    """The characterisation log to identify from, and a sentence saying where it came from.

    ``source``: ``"bundled"``, a run of ``data/runs/`` (``run``, or the first with ``columns``);
    ``"generated"``, :func:`published_model_log` (``generate``) written into ``folder`` (default
    ``build/identify``); ``"auto"``, bundled when there is such a run, else generated.

    >>> import tempfile
    >>> path, origin = characterisation_csv("generated", folder=tempfile.mkdtemp(), seed=4)
    >>> path.name, origin.startswith("generated")
    ('published_model_characterisation.csv', True)
    """
    if source not in ("auto", "bundled", "generated"):
        raise ValueError(f"source: expected 'auto', 'bundled' or 'generated', got {source!r}")
    if source in ("auto", "bundled"):
        runs = [paths.runs_dir() / run] if run else bundled_runs()
        problems = []
        for folder_run in runs:
            try:
                return find_run_csv(folder_run, columns), f"bundled run {folder_run.name}"
            except (ValueError, FileNotFoundError) as exc:
                problems.append(str(exc))
        if source == "bundled":
            detail = f": {'; '.join(problems)}" if problems else ""
            raise ValueError(f"no bundled run with columns {list(columns)} in {paths.runs_dir()}{detail}")
    out = Path(folder) if folder is not None else paths.build_dir() / "identify"
    out.mkdir(parents=True, exist_ok=True)
    path = out / "published_model_characterisation.csv"
    published_model_log(**generate).to_csv(path, index=False)
    settings = ", ".join(f"{k}={v}" for k, v in sorted(generate.items()))
    return path, ("generated from the published model (seed 000 Tables II-III) through the "
                  "seed 000 protocol" + (f" ({settings})" if settings else ""))


# ----------------------------------------------------------------------------- studies
def branch(model, state, x_bar) -> np.ndarray:
    """Model output (mm) at each ``x_bar`` from the fixed ``state``, as the bisection's trials see it.

    >>> m = paper.hbma_mpi()
    >>> y, s = m.predict([0.05, 0.12])
    >>> bool(np.isclose(branch(m, m.predict([0.05])[1], [0.12])[0], y[1]))
    True
    """
    xn = np.asarray(model.scaling.x_to_n(np.asarray(x_bar, dtype=float)), dtype=float)
    plays = np.clip(np.asarray(state, dtype=float)[None, :], xn[:, None] - model.r[None, :],
                    xn[:, None] + model.r[None, :])
    z = plays @ model.w
    yn = z + (dead_zone(z, model.d) @ model.v if model.n_d else 0.0)
    return model.scaling.y_from_n(yn)


def inverse_study(model=None, eps_mm: float = SETUP.eps_mm, max_iter: int = SETUP.max_iter,
                  sweep_step_mm: float = 0.01, n_grid: int = 2001) -> dict:
    """The paper's stateful bisection (Eq. 6-8) along the full-inflation trajectory and a slow
    rising sweep: per command whether the target is bracketed, converged, its iterations and roots
    (on ``n_grid`` pressures); on the sweep also the command's reversals and largest jump."""
    model = model if model is not None else paper.hbma_mpi()
    xs = np.linspace(model.scaling.x_min, model.scaling.x_max, n_grid)
    out = {}
    for name, targets in (("trajectory", seed000_full().targets),
                          ("sweep", np.arange(3.5, 20.5 + 1e-9, sweep_step_mm))):
        state = model.initial_state() if hasattr(model, "initial_state") else np.zeros(model.n_p)
        rec = {"bracketed": [], "converged": [], "iterations": [], "roots": [], "x": []}
        for t in targets:
            y = branch(model, state, xs)
            lo, hi = min(y[0], y[-1]) - eps_mm, max(y[0], y[-1]) + eps_mm
            rec["bracketed"].append(bool(lo <= t <= hi))
            rec["roots"].append(int(np.sum(np.diff(np.sign(y - t)) != 0)))
            res = model.invert(np.array([t]), state, eps=eps_mm, max_iter=max_iter,
                               method="bisection")
            rec["converged"].append(bool(res.converged[0]))
            rec["iterations"].append(int(res.iterations[0]))
            rec["x"].append(float(res.x[0]))
            state = res.state
        out[name] = {k: np.asarray(v) for k, v in rec.items()} | {"targets": np.asarray(targets)}
    sw = out["sweep"]
    dx = np.diff(sw["x"])
    for name in ("trajectory", "sweep"):
        out[name]["cap_hits"] = int((out[name]["iterations"] >= max_iter).sum())
    out["sweep"]["reversals"] = int((dx < -1e-12).sum())
    out["sweep"]["largest_jump_bar"] = float(np.abs(dx).max())
    return out


@lru_cache(maxsize=None)
def _models() -> tuple:
    """The published MPI model and P(H); loop 1's pressures, inflation and deflation branches."""
    mpi, poly = paper.hbma_mpi(), paper.hbma_poly()
    x = np.linspace(mpi.scaling.x_min, mpi.scaling.x_max, 4001)
    up, s_top = mpi.predict(x)
    down_rev, _ = mpi.predict(x[::-1], s_top)
    return mpi, poly, x, up, down_rev[::-1]                  # deflation branch, by pressure


@lru_cache(maxsize=None)
def published() -> dict:
    """The published models' numbers: P(H)'s RMSE against the MPI model on the staircase and
    where it falls, Tables II-III's counts, decimals and near-zero weights, loop 1's peak and ends.

    >>> r = published()
    >>> round(r["poly_rmse_bar"], 4), round(r["fall_from"], 2), r["zero"]
    (0.0159, 9.97, 2)
    """
    mpi, poly, x, up, _ = _models()
    st = SETUP.staircase()
    h_st, _ = mpi.predict(st.p_bar)
    h = np.linspace(3.5, 20.5, 17001)
    neg = h[np.gradient(poly(h), h) < 0]
    t1 = paper.table("seed000_table1")
    raw = [v for f in ("seed000_table2", "seed000_table3")
           for v in paper.strings(f).iloc[:, 1:].to_numpy().ravel()]
    weights = np.concatenate([mpi.w, mpi.v])
    zero = int((np.abs(weights) <= 1e-3).sum())
    p_from, p_to = float(poly(neg.min())), float(poly(neg.max()))
    rmse = float(np.sqrt(np.mean((poly(h_st) - st.p_bar) ** 2)))
    return {"poly_rmse_bar": rmse, "poly_bottom": int(t1.power.min()),
            "poly_top": int(t1.power.max()), "fall_from": float(neg.min()),
            "fall_to": float(neg.max()), "p_from": p_from, "p_to": p_to,
            "poly_fall": p_from - p_to, "fall_share": (p_from - p_to) / float(rmse),
            "plays": mpi.n_p, "y_span": mpi.scaling.y_span, "dead_zones": mpi.n_d,
            "three_decimals": sum(len(v.split(".")[1]) == 3 for v in raw if "." in v),
            "printed_values": len(raw), "zero": zero, "weights": weights.size,
            "zero_pct": zero / weights.size * 100, "loop1_peak": float(up.max()),
            "loop1_peak_bar": float(x[np.argmax(up)]),
            "loop1_at_019": float(np.interp(0.19, x, up)),
            "at_zero": float(mpi.predict([0.0])[0][0]),
            "after_loop1": float(mpi.predict(st.p_bar[st.loop == 1])[0][-1])}


def plateau(low: float, high: float) -> dict:
    """The pressures (bar) at which loop 1's branches of the published model cross ``low``-``high`` mm.

    >>> r = plateau(8.5, 14)
    >>> round(r["up_lo"], 3), round(r["down_lo"], 3)
    (0.119, 0.083)
    """
    _, _, x, up, down = _models()
    band_up = x[(up >= float(low)) & (up <= float(high))]
    band_dn = x[(down >= float(low)) & (down <= float(high))]
    return {"up_lo": float(band_up.min()), "up_hi": float(band_up.max()),
            "up_mean": float(band_up.mean()), "down_lo": float(band_dn.min()),
            "down_hi": float(band_dn.max())}


def offset(low: float, high: float) -> dict:
    """Where loop 1's branches of the published model are farthest apart, and how far from ``low``, ``high``.

    >>> r = offset(7, 20)
    >>> round(r["at_bar"], 3), round(r["up"], 1), round(r["down"], 1)
    (0.113, 6.6, 20.3)
    """
    _, _, x, up, down = _models()
    i = int(np.argmax(down - up))
    return {"at_bar": float(x[i]), "up": float(up[i]), "down": float(down[i]),
            "off_low": abs(float(up[i]) - float(low)),
            "off_high": abs(float(down[i]) - float(high))}


def poly_deviation(floor: float) -> dict:
    """Where Table I's P(H) is farthest (mm, at equal pressure) from loop 1's branches, H >= ``floor``.

    >>> round(poly_deviation(3.5)["at_mm"], 1)
    16.9
    """
    _, poly, x, up, down = _models()
    H = np.linspace(float(floor), 25.5, 2201)
    P = poly(H)
    dev = np.maximum(np.abs(H - np.interp(P, x, up)), np.abs(H - np.interp(P, x, down)))
    j = int(np.argmax(dev))
    return {"at_mm": float(H[j]), "deviation": float(dev[j])}


@lru_cache(maxsize=None)
def bisection() -> dict:
    """:func:`inverse_study` of the published model, counted: iterations, failures to converge,
    cap hits, the sweep's roots and reversals."""
    study = inverse_study(_models()[0])
    tr, sw = study["trajectory"], study["sweep"]
    brk, conv = tr["bracketed"], tr["converged"]
    cap_hits = tr["cap_hits"] + sw["cap_hits"]
    return {"median": float(np.median(tr["iterations"])), "max": int(tr["iterations"].max()),
            "ten_or_more": int((tr["iterations"] >= 10).sum()), "steps": tr["iterations"].size,
            "traj_ok": int((brk & conv).sum()), "clamped": int((~brk).sum()),
            "sweep_ok": int((sw["bracketed"] & sw["converged"]).sum()),
            "sweep_bracketed": int(sw["bracketed"].sum()), "cap_hits": cap_hits,
            "failures": int((brk & ~conv).sum() + (sw["bracketed"] & ~sw["converged"]).sum()
                            + cap_hits),
            "multi": int((sw["roots"] > 1).sum()), "sweep_targets": sw["targets"].size,
            "reversals": sw["reversals"], "largest_jump": sw["largest_jump_bar"]}


# ----------------------------------------------------------------------------- notebook 03
def run_plan(controllers, inverses, models: ControllerModels,
             published: ControllerModels | None = None) -> list[tuple]:
    """Notebook 03's runs ``(label, kind, models, inverse)``: an MPI kind once per inverse (label
    `` exact`` for the exact one), and with ``published`` the published model as ``"published mpi"``.

    >>> [label for label, *_ in run_plan(["poly", "mpi"], ["bisection", "exact"], None)]
    ['poly', 'mpi', 'mpi exact']
    """
    def label(name, inverse):
        return name + ("" if inverse == "bisection" else " exact")

    plan = []
    for kind in controllers:
        if kind == "poly":
            plan.append(("poly", kind, models, None))
        else:
            plan += [(label(kind, inverse), kind, models, inverse) for inverse in inverses]
    if published is not None and "mpi" in controllers:
        plan += [(label("published mpi", inverse), "mpi", published, inverse) for inverse in inverses]
    return plan


def trials_summary(trajectory: str, label: str, exp: Experiment, inverse: str | None) -> str:
    """One controller's trials: complete, clamped, the inverse's work per command, failures."""
    its = np.concatenate([t.iterations for t in exp.trials])
    what = "bisection iterations" if inverse == "bisection" else "pieces walked"
    extra = f"; {what} per command: median {np.median(its):.0f}, max {its.max()}" if its.size else ""
    lines = [f"{trajectory:>5} {label:20s}: {len(exp.complete)}/{len(exp.trials)} complete, "
             f"{sum(t.clamped for t in exp.trials)} clamped{extra}"]
    lines += [f"      trial {t.index}: {t.status}: {t.message} (log kept in {t.path})"
              for t in exp.trials if not t.complete]
    return "\n".join(lines)


@dataclass(frozen=True)
class SteadyTables:
    """Notebook 03's steady-state results by ``(trajectory, label)``: per trial, per run (summary),
    and its ``summary.csv`` (``tidy``) and ``steps.csv`` tables."""

    steady: dict
    summary: dict
    tidy: pd.DataFrame
    steps: pd.DataFrame


def steady_tables(runs: dict, settle_s: float, folder: str | Path | None = None) -> SteadyTables:
    """:class:`SteadyTables` of ``{(trajectory, label): Experiment}``, written to ``folder`` if given."""
    steady = {key: exp.steady(settle_s) for key, exp in runs.items()}
    summary = {key: metrics.steady_state_summary(res) for key, res in steady.items() if res}
    tidy = pd.concat([s.reset_index().assign(trajectory=k[0], controller=k[1])
                      for k, s in summary.items()], ignore_index=True)
    steps = pd.concat([r.table().assign(trajectory=k[0], controller=k[1], trial=i)
                       for k, res in steady.items() for i, r in enumerate(res)], ignore_index=True)
    if folder is not None:
        tidy.to_csv(Path(folder) / "summary.csv", index=False)
        steps.to_csv(Path(folder) / "steps.csv", index=False)
    return SteadyTables(steady, summary, tidy, steps)


def step_table(steps: pd.DataFrame, trajectory: str, controller: str) -> pd.DataFrame:
    """Per step of one run over its trials: target, phase, the mean of the step means
    (``mean_abs``, ``mean_error``) and the largest error of any trial (``max_abs``)."""
    tb = steps[(steps.trajectory == trajectory) & (steps.controller == controller)]
    return tb.groupby("index").agg(target=("target", "first"), phase=("phase", "first"),
                                   mean_abs=("mean_abs", "mean"), max_abs=("max_abs", "max"),
                                   mean_error=("mean_error", "mean"))


def improvements(steady: dict, trajectory: str, better: str = "mpi",
                 reference: str = "poly") -> dict:
    """Per phase, the improvement (:func:`~softact.metrics.improvement_pct`) of ``better`` over
    ``reference`` trial by trial (same noise seeds); empty when either has no trial."""
    a, b = steady.get((trajectory, reference), []), steady.get((trajectory, better), [])
    n = min(len(a), len(b))
    return {ph: np.array([metrics.improvement_pct(a[i].phases[ph].mean_abs, b[i].phases[ph].mean_abs)
                          for i in range(n)]) for ph in metrics.PHASES} if n else {}


def improvement_lines(steady: dict, trajectories, labels) -> list[str]:
    """Every controller's improvement over ``poly`` per trajectory and phase, over the trials."""
    lines = []
    for tname in trajectories:
        for kind in [label for label in labels if label != "poly"]:
            for ph, vals in improvements(steady, tname, kind).items():
                sd = f", sd {vals.std(ddof=1):.1f}" if vals.size > 1 else ""
                lines.append(f"{tname} {kind} over poly, {ph}: mean {vals.mean():.1f} % over "
                             f"{vals.size} trial(s) (min {vals.min():.1f}, max {vals.max():.1f}{sd})")
    return lines


def mpi_comparison(tables: SteadyTables, runs: dict, labels) -> str:
    """The MPI controllers' mean errors and improvements per phase, and targets clamped."""
    def g3(v):
        return "n/a" if v is None or not np.isfinite(v) else f"{v:.3g}"

    def cell(tname, kind):
        s = tables.summary.get((tname, kind))
        if s is None:
            return "n/a"
        imp = improvements(tables.steady, tname, kind)
        means = " / ".join(g3(float(s.loc[ph, "mean_abs_mm"])) for ph in metrics.PHASES)
        gains = " / ".join(g3(imp[ph].mean()) if imp else "n/a" for ph in metrics.PHASES)
        return f"{means} ({gains} %)"

    lines = [f"{'MPI controller':22s} {'full: mean |e| infl / defl mm (vs poly %)':>42s} "
             f"{'half: same':>30s} {'clamped':>8s}"]
    for kind in [label for label in labels if label.split()[0] != "poly"]:
        clamped = sum(t.clamped for (_, k), e in runs.items() if k == kind for t in e.trials)
        lines.append(f"{kind:22s} {cell('full', kind):>42s} {cell('half', kind):>30s} {clamped:>8d}")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- notebooks 02, 03
def _json(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.is_file() else None


def fit(fit: str, grid: Path) -> dict | None:
    """Notebook 02's ``mpi`` (grid-selected) or ``poly`` fit in ``grid``: RMSE, unit, configuration, data.

    >>> fit("mpi", Path("/nonexistent")) is None
    True
    """
    folder = Path(grid)
    best = _json(folder / "grid" / "best_model.json")
    doc = best if fit == "mpi" else _json(folder / "poly_p_of_h.json")
    if best is None or doc is None:
        return None
    data = best.get("provenance", {}).get("data", {}).get("data_file", "")
    prov = doc.get("provenance", {})
    config = prov.get("config", {})
    return {"fit_rmse": prov.get("rmse", math.nan), "fit_unit": prov.get("rmse_unit", ""),
            "fit_np": config.get("n_p"), "fit_nd": config.get("n_d"),
            "data": ("the bundled virtual-rig characterisation" if "virtual" in data
                     else f"data generated from the published model ({Path(data).name})" if data
                     else "notebook 02's data")}


def _trial_tables(trials: Path, mpi_name: str, poly_name: str, trajectory: str) -> dict | None:
    """Notebook 03's ``steps.csv`` and ``summary.csv`` when they hold ``trajectory`` for both
    controllers (MPI alone for ``half``), and the twin's parameters from a trial's ``run.json``."""
    folder = Path(trials)
    if not ((folder / "steps.csv").is_file() and (folder / "summary.csv").is_file()):
        return None
    steps, summary = pd.read_csv(folder / "steps.csv"), pd.read_csv(folder / "summary.csv")
    need = {mpi_name, poly_name} if trajectory == "full" else {mpi_name}
    if not need <= set(steps.controller) or trajectory not in set(steps.trajectory):
        return None
    runs = sorted((folder / trajectory / mpi_name.replace("+", "_")).glob("trial_*/run.json"))
    doc = json.loads(runs[0].read_text()) if runs else {}
    twin = doc.get("virtual_rig", {}).get("twin", {}) if doc.get("virtual") else {}
    s = steps[steps.n > 0].assign(total=lambda d: d.n * d.mean_abs)
    g = s.groupby(["trajectory", "controller", "trial", "phase"])
    summ = summary.set_index(["trajectory", "controller", "phase"])

    def val(ctrl, phase, col):
        return float(summ.loc[(trajectory, ctrl, phase), col])

    n = int(summ.loc[(trajectory, mpi_name, "all"), "trials"]) if "trials" in summ else 0
    r = val(mpi_name, "all", "repeatability_mm")
    per = (f" ({val(mpi_name, 'inflation', 'repeatability_mm'):.3f}, "
           f"{val(mpi_name, 'deflation', 'repeatability_mm'):.3f})" if trajectory == "full" else "")
    trials_text = f"{n} trial" + ("" if n == 1 else "s")
    rig = {} if twin else {"twin": "measured on the rig of notebook 03's port"}
    keys = ("reg_tau_s", "p_deadband_bar", "h_residual_mm", "creep_tau_s", "sensor_noise_bar",
            "camera_noise_mm")
    return rig | {k: twin.get(k, "n/a") for k in keys} | {
        "creep_fraction": twin.get("creep_fraction", 0), "steps": steps, "val": val,
        "phases": pd.DataFrame({"mean_abs": g.total.sum() / g.n.sum()}),
        "repeatability": (f"{r:.3f} mm{per} over {trials_text}" if math.isfinite(r) else
                          f"none from {trials_text} (needs at least 2)")}


def trial_phase(phase: str, trials: Path, mpi_name: str = "mpi",
                poly_name: str = "poly") -> dict | None:
    """Full inflation, one ``phase``: both controllers' errors, the trials where MPI's is not below P(H)'s."""
    tr, phase = _trial_tables(trials, mpi_name, poly_name, "full"), str(phase)
    if tr is None:
        return None
    by = tr["phases"].xs("full", level="trajectory").xs(phase, level="phase").mean_abs
    a, b = by.xs(mpi_name, level="controller"), by.xs(poly_name, level="controller")
    both = a.index.intersection(b.index)
    val = tr["val"]
    return tr | {f"{m}_{c}": val(name, phase, f"{m}_abs_mm") for m in ("mean", "max")
                 for c, name in (("mpi", mpi_name), ("poly", poly_name))} | {
                 "not_lower": int((a[both] >= b[both]).sum()),
                 "improvements": np.array([metrics.improvement_pct(b.loc[i], a.loc[i]) for i in both]),
                 "trials_text": f"{len(both)} trial" + ("" if len(both) == 1 else "s")}


def trial_full(trials: Path, mpi_name: str = "mpi", poly_name: str = "poly") -> dict | None:
    """Full inflation over both phases: the improvement per phase, the largest errors, P(H)'s signed
    error below and above 8.5 mm, and each controller's difference between the phases."""
    ph = {p: trial_phase(p, trials, mpi_name, poly_name) for p in ("inflation", "deflation")}
    if ph["inflation"] is None:
        return None
    tr = ph["inflation"]
    per = step_table(tr["steps"], "full", poly_name)
    up = per.phase == "inflation"
    spread = ", ".join(f"{p} {v.mean():.1f} % " + (f"(trials {v.min():.1f}-{v.max():.1f} %)"
                                                   if v.size > 1 else "(1 trial)")
                       for p, v in ((p, ph[p]["improvements"]) for p in ph))
    return tr | {f"max_{c}_{p}": ph[p][f"max_{c}"] for c in ("mpi", "poly") for p in ph} | {
        "spread": spread, "lag": float(per.mean_error[up & (per.target <= 8.5)].mean()),
        "over": float(per.mean_error[up & (per.target > 8.5)].max()),
        **{f"asym_{c}": abs(ph["inflation"][f"mean_{c}"] - ph["deflation"][f"mean_{c}"])
           for c in ("mpi", "poly")}}


def trial_iterations(trials: Path, mpi_name: str = "mpi", poly_name: str = "poly") -> dict | None:
    """Median, largest and count of the MPI controller's bisection iterations on full inflation."""
    tr = _trial_tables(trials, mpi_name, poly_name, "full")
    if tr is None:
        return None
    folder = Path(trials)
    its = [pd.to_numeric(c.iterations, errors="coerce").dropna().to_numpy()
           for c in (pd.read_csv(f) for f in sorted((folder / "full" / mpi_name)
                                                    .glob("trial_*/commands.csv")))
           if "iterations" in c]
    its = np.concatenate(its) if its else np.array([])
    if not its.size:
        return None
    return tr | {"median": float(np.median(its)), "most": int(its.max()), "commands": its.size}


def trial_half(trials: Path, mpi_name: str = "mpi") -> dict | None:
    """Half inflation: the MPI controller's mean and largest errors per phase, its repeatability."""
    tr = _trial_tables(trials, mpi_name, mpi_name, "half")
    if tr is None:
        return None
    return tr | {f"{m}_{p}": tr["val"](mpi_name, p, f"{m}_abs_mm")
                 for m in ("mean", "max") for p in ("inflation", "deflation")}
