"""The grid search of seed 000 II-D: n_p x n_d x thresholds x regularisation x starts.

Every fit is flushed as a row of ``results.csv``, so ``resume=True`` carries on after a killed
run. A *candidate* converged, is *bounded* (normalised output within ``[-band, 1 + band]`` on the
data and :func:`probe_sequence`) and *sparse*; the candidate of lowest RMSE is selected.

Examples
--------
>>> import numpy as np, tempfile
>>> from softact import hysteresis as ops
>>> from softact.identify.fitdata import FitData
>>> x = np.repeat([0.0, 0.4, 0.8, 1.0, 0.6, 0.2, 0.0, 0.5, 0.3], 4)
>>> y, _ = ops.mpi(x, [0.0, 0.5], [0.7, 0.3], [0.0, 0.5], [0.05, 0.4])
>>> spec = GridSpec(n_p=(1, 3), n_d=(0, 2), r_schemes=("uniform",), d_schemes=("power:0.5",),
...                 lam_play=(1e-6,), lam_dz=(1e-6,))
>>> res = grid_search(FitData.from_arrays(x, y), spec, tempfile.mkdtemp(), progress=False)
>>> len(res.table), int(res.table.candidate.sum()), int(res.best.n_p), round(float(res.best.rmse), 3)
(8, 5, 3, 0.027)
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import multiprocessing
import os
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from softact.files import read_json, write_json
from softact.identify.fit import (MAX_NFEV, RANDOM_FACTOR, MPIConfig, _pieces_for, fit_mpi,
                                  parse_scheme, random_start_cap)
from softact.identify.fitdata import FitData
from softact.identify.scoring import RawSamples, _score_outputs, score
from softact.hysteresis.models import MPIModel, save_model

__all__ = ["GridSpec", "GridResult", "COLUMNS", "probe_sequence", "grid_search", "read_results",
           "select_best", "model_from_row", "parse_range"]

GRID_SCHEMA_VERSION = 2

#: columns of ``results.csv``, in order
COLUMNS = ["fit_id", "n_p", "n_d", "r_scheme", "d_scheme", "lam_play", "lam_dz", "start_index",
           "start", "seed", "max_nfev", "status", "message", "rmse", "rmse_n", "raw_rmse",
           "raw_max", "val_rmse", "val_max", "objective", "nfev", "njev", "time_s", "method",
           "excursion", "bounded", "zero_frac", "sparse", "candidate", "w", "v"]

#: selection rules: column minimised among candidates
SELECT = {"train": "rmse", "validation": "val_rmse"}


def parse_range(text: str) -> tuple[int, ...]:
    """Integers from ``"A:B"`` (inclusive), ``"A:B:STEP"`` or ``"1,2,5"``.

    Examples
    --------
    >>> parse_range("0:3"), parse_range("1:9:4"), parse_range("2,5")
    ((0, 1, 2, 3), (1, 5, 9), (2, 5))
    """
    text = str(text).strip()
    try:
        if ":" in text:
            parts = [int(p) for p in text.split(":")]
            if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] < 1):
                raise ValueError
            step = parts[2] if len(parts) == 3 else 1
            values = tuple(range(parts[0], parts[1] + 1, step))
        else:
            values = tuple(int(p) for p in text.split(","))
    except ValueError:
        raise ValueError(f"range {text!r}: expected 'A:B', 'A:B:STEP' or a comma list of "
                         f"integers") from None
    if not values:
        raise ValueError(f"range {text!r} is empty")
    return values


def probe_sequence(step: float = 0.01) -> np.ndarray:
    """A normalised input with nested minor loops over [0, 1], to test boundedness."""
    turns = [0.0, 1.0, 0.2, 0.8, 0.4, 0.6, 0.0, 0.5, 0.1, 0.9, 0.3, 1.0, 0.0]
    parts = [np.array([turns[0]])]
    for a, b in zip(turns[:-1], turns[1:]):
        n = max(int(round(abs(b - a) / step)), 1)
        parts.append(np.linspace(a, b, n + 1)[1:])
    return np.concatenate(parts)


@dataclass(frozen=True)
class GridSpec:
    """The grid: every combination of the settings below, ``starts`` fits each.

    The default n_p axis is 1..31: seed 000's 0..30 includes ``n_p = 0``, a model that outputs
    0 whatever its input. Start 0 is convex, the others random with seed ``1000 * seed + k``.
    ``band`` is the boundedness band, ``zero_tol`` and ``max_zero_frac`` the sparsity test.
    """

    n_p: tuple = tuple(range(1, 32))
    n_d: tuple = tuple(range(0, 31))
    r_schemes: tuple = ("power:1.4",)
    d_schemes: tuple = ("power:1.25",)
    lam_play: tuple = (1e-4,)
    lam_dz: tuple = (1e-4,)
    starts: int = 2
    seed: int = 0
    band: float = 0.25
    zero_tol: float = 1e-3
    max_zero_frac: float = 0.2
    ftol: float = 1e-6
    xtol: float = 1e-6
    gtol: float = 1e-6
    max_nfev: int | None = MAX_NFEV
    random_factor: float = RANDOM_FACTOR

    def __post_init__(self) -> None:
        for name in ("n_p", "n_d", "r_schemes", "d_schemes", "lam_play", "lam_dz"):
            value = getattr(self, name)
            value = (value,) if isinstance(value, (int, float, str)) else tuple(value)
            if not value:
                raise ValueError(f"GridSpec.{name}: needs at least one value")
            object.__setattr__(self, name, value)
        if min(self.n_p) < 1:
            raise ValueError(f"GridSpec.n_p: an MPI model needs n_p >= 1, got {min(self.n_p)} "
                             f"(with no play operator the model outputs 0 for every input)")
        if min(self.n_d) < 0:
            raise ValueError(f"GridSpec.n_d: expected counts >= 0, got {min(self.n_d)}")
        for scheme in self.r_schemes + self.d_schemes:
            parse_scheme(scheme)
        for lam in self.lam_play + self.lam_dz:
            if not (np.isfinite(lam) and lam >= 0):
                raise ValueError(f"GridSpec: regularisation weights must be finite and >= 0, "
                                 f"got {lam!r}")
        if self.starts < 1:
            raise ValueError(f"GridSpec.starts: expected >= 1, got {self.starts!r}")
        if not (self.band >= 0 and self.zero_tol >= 0 and 0 <= self.max_zero_frac <= 1):
            raise ValueError("GridSpec: band and zero_tol must be >= 0, max_zero_frac in [0, 1]")
        if not self.random_factor > 0:
            raise ValueError(f"GridSpec.random_factor: expected > 0, got {self.random_factor!r}")

    @property
    def n_configs(self) -> int:
        """Number of configurations."""
        return len(self.tasks())

    @property
    def n_fits(self) -> int:
        """Number of fits in the grid."""
        return self.n_configs * self.starts

    def configs(self, n_p: int, n_d: int, r_scheme: str, d_scheme: str, lam_play: float,
                lam_dz: float) -> list[tuple[str, MPIConfig]]:
        """``(fit_id, MPIConfig)`` of every start of one configuration."""
        out = []
        for k in range(self.starts):
            cfg = MPIConfig(n_p=n_p, n_d=n_d, r_scheme=r_scheme, d_scheme=d_scheme,
                            lam_play=float(lam_play), lam_dz=float(lam_dz),
                            start="convex" if k == 0 else "random", seed=1000 * self.seed + k,
                            ftol=self.ftol, xtol=self.xtol, gtol=self.gtol,
                            max_nfev=self.max_nfev)
            out.append((fit_id(cfg, k), cfg))
        return out

    def tasks(self) -> list[tuple]:
        """One ``(n_p, n_d, r_scheme, d_scheme, lam_play, lam_dz)`` per configuration."""
        return list(itertools.product(self.n_p, self.n_d, self.r_schemes, self.d_schemes,
                                      self.lam_play, self.lam_dz))

    def to_dict(self) -> dict:
        """Plain JSON-ready values."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


def fit_id(config: MPIConfig, start_index: int) -> str:
    """Key of one fit in the table: all settings that define it."""
    return (f"np{config.n_p}_nd{config.n_d}_r{config.r_scheme}_d{config.d_scheme}"
            f"_lp{config.lam_play!r}_ld{config.lam_dz!r}_s{start_index}")


def _scores(model: MPIModel, data: FitData, validation: RawSamples | None):
    """Errors on the raw and held-out samples, and the normalised outputs on the data rows when
    the same run of the model gives them."""
    raw = val = rows_n = None
    if data.raw is not None:
        y = model.predict(data.raw.x)[0]
        raw = _score_outputs(y, data.raw)
        if data.rows_raw:
            rows_n = model.scaling.y_to_n(y[data.raw.mask])
        if validation is not None and validation.x.shape == data.raw.x.shape and np.array_equal(
                validation.x, data.raw.x):
            val = _score_outputs(y, validation)
    if validation is not None and val is None:
        val = score(model, validation)
    return raw, val, rows_n


def _assess(model: MPIModel, data: FitData, spec: GridSpec, rows_n=None) -> tuple[float, float]:
    """Largest excursion beyond [0, 1] (data rows and probe) and the near-zero weight share."""
    yd = model.predict_n(data.x, data.play_state(model.r))[0] if rows_n is None else rows_n
    yp, _ = model.predict_n(probe_sequence())
    both = np.concatenate([yd, yp])
    excursion = float(np.max(np.maximum(-both, both - 1.0))) if np.isfinite(both).all() else np.inf
    theta = np.concatenate([model.w, model.v])
    return max(excursion, 0.0) + 0.0, float(np.mean(np.abs(theta) < spec.zero_tol))


def _iter_task(data: FitData, spec: GridSpec, task: tuple, skip: frozenset = frozenset(),
               convex_nfev: int | None = None, validation: RawSamples | None = None,
               cache: dict | None = None):
    """Fit every start of one configuration, yielding a row per fit (failures with their
    reason); ``convex_nfev`` of a convex start done before caps the random ones."""
    n_p, n_d, r_scheme, d_scheme, lam_play, lam_dz = task
    cache = {} if cache is None else cache
    nfev0 = convex_nfev
    for k, (fid, cfg) in enumerate(spec.configs(*task)):
        if k and nfev0 is not None:
            cfg = replace(cfg, max_nfev=random_start_cap(nfev0, spec.max_nfev,
                                                         spec.random_factor))
        if fid in skip:
            continue
        row = {"fit_id": fid, "n_p": n_p, "n_d": n_d, "r_scheme": r_scheme,
               "d_scheme": d_scheme, "lam_play": float(lam_play), "lam_dz": float(lam_dz),
               "start_index": k, "start": cfg.start, "seed": cfg.seed,
               "max_nfev": -1 if cfg.max_nfev is None else int(cfg.max_nfev)}
        t0 = time.perf_counter()
        try:
            key = (n_p, r_scheme)
            if key not in cache:
                cache.clear()
                P = data.play_matrix(cfg.play_thresholds())
                cache[key] = (P, *_pieces_for("auto", data, cfg, P))
            P, groups, method = cache[key]
            fit = fit_mpi(data, cfg, play_matrix=P, groups=groups, method=method,
                          raw_errors=False)
            if k == 0:
                nfev0 = fit.nfev
            raw, val, rows_n = _scores(fit.model, data, validation)
            excursion, zero_frac = _assess(fit.model, data, spec, rows_n)
            bounded = excursion <= spec.band
            sparse = zero_frac <= spec.max_zero_frac
            row.update(status=fit.status, message=fit.message, rmse=fit.rmse, rmse_n=fit.rmse_n,
                       raw_rmse=raw.rmse if raw else np.nan, raw_max=raw.max_abs if raw else np.nan,
                       val_rmse=val.rmse if val else np.nan, val_max=val.max_abs if val else np.nan,
                       objective=fit.objective, nfev=fit.nfev, njev=fit.njev,
                       time_s=time.perf_counter() - t0, method=fit.method, excursion=excursion,
                       bounded=bounded, zero_frac=zero_frac, sparse=sparse,
                       candidate=bool(fit.success and bounded and sparse),
                       w=json.dumps(fit.model.w.tolist()), v=json.dumps(fit.model.v.tolist()))
        except Exception as exc:  # noqa: BLE001 - a failed fit is recorded and the grid goes on
            row.update({c: np.nan for c in COLUMNS if c not in row}, status="failed",
                       message=f"{type(exc).__name__}: {exc}", nfev=0, njev=0,
                       time_s=time.perf_counter() - t0, method="", bounded=False, sparse=False,
                       candidate=False, w="[]", v="[]")
        yield row


def _run_batch(data: FitData, spec: GridSpec, batch: list, validation: RawSamples | None = None
               ) -> list[dict]:
    """All rows of a batch of ``(task, skip, convex_nfev)`` (a worker's unit of work)."""
    cache: dict = {}
    return [row for task, skip, nfev in batch
            for row in _iter_task(data, spec, task, skip, nfev, validation, cache)]


_WORKER: dict = {}


def _init_worker(data: FitData, spec: GridSpec, validation: RawSamples | None,
                 parent: int | None = None) -> None:
    _WORKER.update(data=data, spec=spec, validation=validation)
    if parent is not None:  # end with the grid search, even when it is killed (kill -9)
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _watch_parent(parent: int, period_s: float = 0.5) -> None:
    """Exit this worker process once its parent is gone (it is then re-parented)."""
    while os.getppid() == parent:
        time.sleep(period_s)
    os._exit(1)


def _run_batch_in_worker(batch: list) -> list[dict]:
    return _run_batch(_WORKER["data"], _WORKER["spec"], batch, _WORKER["validation"])


def _format(value) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if np.isfinite(value) else ("" if np.isnan(value) else repr(value))
    return str(value)


class _Writer:
    """Append rows to ``results.csv``, flushing after each, header on a new file."""

    def __init__(self, path: Path):
        new = not path.exists() or path.stat().st_size == 0
        self.fh = path.open("a", newline="")
        self.writer = csv.writer(self.fh, lineterminator="\n")
        if new:
            self.writer.writerow(COLUMNS)
            self.fh.flush()

    def write(self, row: dict) -> None:
        self.writer.writerow([_format(row[c]) for c in COLUMNS])
        self.fh.flush()

    def close(self) -> None:
        self.fh.close()


def _repair(path: Path) -> None:
    """Cut a torn last line (a run killed mid-write) off ``results.csv``."""
    if not path.exists():
        return
    raw = path.read_bytes()
    if raw and not raw.endswith(b"\n"):
        with path.open("r+b") as fh:
            fh.truncate(raw.rfind(b"\n") + 1)


_BOOL = {"true": True, "false": False}


def read_results(path: str | Path) -> pd.DataFrame:
    """Read ``results.csv`` into a DataFrame (a torn last line is ignored)."""
    path = Path(path)
    text = path.read_text()
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        return pd.DataFrame(columns=COLUMNS)
    if rows[0] != COLUMNS:
        raise ValueError(f"{path}: row 0 (header): expected columns {COLUMNS}, got {rows[0]}")
    for i, row in enumerate(rows[1:], start=1):
        if len(row) != len(COLUMNS):
            raise ValueError(f"{path}: row {i} (line {i + 1}): {len(row)} fields, expected "
                             f"{len(COLUMNS)}")
    frame = pd.DataFrame(rows[1:], columns=COLUMNS)
    for col in ("n_p", "n_d", "start_index", "seed", "max_nfev", "nfev", "njev"):
        frame[col] = frame[col].astype(int)
    for col in ("lam_play", "lam_dz", "rmse", "rmse_n", "raw_rmse", "raw_max", "val_rmse",
                "val_max", "objective", "time_s", "excursion", "zero_frac"):
        frame[col] = pd.to_numeric(frame[col].replace("", "nan"), errors="coerce")
    for col in ("bounded", "sparse", "candidate"):
        frame[col] = frame[col].map(_BOOL).astype(bool)
    return frame


def select_best(table: pd.DataFrame, by: str = "train") -> pd.Series | None:
    """The candidate row with the lowest RMSE on the fitted rows (``by="train"``, seed 000's
    rule) or the held-out samples (``"validation"``); ``None`` if there is none."""
    if by not in SELECT:
        raise ValueError(f"by: expected one of {list(SELECT)}, got {by!r}")
    col = SELECT[by]
    cand = table[table["candidate"].astype(bool)]
    cand = cand[np.isfinite(cand[col].astype(float))]
    if cand.empty:
        return None
    return cand.loc[cand[col].astype(float).idxmin()]


def model_from_row(row: pd.Series, data: FitData, provenance: dict | None = None) -> MPIModel:
    """Rebuild the MPI model of a table row (thresholds from its schemes, weights from JSON)."""
    cfg = MPIConfig(n_p=int(row["n_p"]), n_d=int(row["n_d"]), r_scheme=str(row["r_scheme"]),
                    d_scheme=str(row["d_scheme"]), lam_play=float(row["lam_play"]),
                    lam_dz=float(row["lam_dz"]), start=str(row["start"]), seed=int(row["seed"]))
    errors = {"rows": {"rmse": float(row["rmse"]), "rmse_n": float(row["rmse_n"]),
                       "rows": int(data.x.size), "samples": data.n_rows}}
    if data.raw is not None:
        errors["raw"] = {"rmse": float(row["raw_rmse"]), "max": float(row["raw_max"]),
                         **data.raw.describe()}
    if np.isfinite(float(row["val_rmse"])):
        errors["validation"] = {"rmse": float(row["val_rmse"]), "max": float(row["val_max"])}
    prov = {"fit": "mpi (grid search)", "config": cfg.to_dict(), "data": data.provenance,
            "rmse": float(row["rmse"]), "rmse_n": float(row["rmse_n"]),
            "status": str(row["status"]), "fit_id": str(row["fit_id"]), "errors": errors,
            **(provenance or {})}
    return MPIModel(r=cfg.play_thresholds(), w=json.loads(row["w"]), d=cfg.dz_thresholds(),
                    v=json.loads(row["v"]), scaling=data.scaling, provenance=prov)


@dataclass
class GridResult:
    """Outcome of :func:`grid_search`: every fit (earlier runs included) in grid order, the
    selected row and model, the fits run now and found done, where they ran, the selection rule
    and the row seed 000's rule (train RMSE) selects."""

    table: pd.DataFrame
    best: pd.Series | None
    model: MPIModel | None
    out_dir: Path
    n_new: int
    n_skipped: int
    time_s: float
    workers: str = field(default="")
    by: str = field(default="train")
    best_train: pd.Series | None = None


def _check_meta(meta_path: Path, meta: dict, resume: bool) -> None:
    if not meta_path.exists():
        return
    old = read_json(meta_path, "grid.json")
    for key in ("spec", "data_fingerprint", "validation_fingerprint"):
        if old.get(key) != meta[key]:
            what = {"spec": "grid settings", "data_fingerprint": "data"}.get(key,
                                                                           "validation samples")
            raise ValueError(f"{meta_path}: the results there were computed with other {what}; "
                             f"use another output folder" + ("" if resume else
                                                             " or resume the same grid"))


#: tasks per worker the pending configurations are batched into (by default)
TASKS_PER_WORKER = 16


def _batches(pending: list, size: int) -> list[list]:
    """Batches of ``size`` configurations, most play operators first (the last tasks are then
    short); those with the same play operators stay together and share their play bank."""
    ordered = sorted(pending, key=lambda item: -item[0][0])
    return [ordered[i: i + size] for i in range(0, len(ordered), size)]


def grid_search(data: FitData, spec: GridSpec = GridSpec(), out_dir: str | Path = "grid", *,
                resume: bool = False, jobs: int = 1, scheduler=None, progress: bool = True,
                max_in_flight: int | None = None, validation: RawSamples | None = None,
                batch: int | None = None) -> GridResult:
    """Run the MPI grid search, writing ``results.csv`` as it goes.

    Parameters
    ----------
    out_dir : path
        ``results.csv``, ``grid.json``, ``best_model.json`` (and ``best_train_model.json``,
        seed 000's selection, with ``validation``).
    resume : bool
        Skip the fits already in ``results.csv``; without it, existing results are refused.
    jobs : int
        Local worker processes, spawned: a script calling this with ``jobs > 1`` must guard
        its entry point with ``if __name__ == "__main__":``.
    scheduler : str or distributed.Client, optional
        Run on this dask.distributed scheduler instead.
    validation : RawSamples, optional
        Held-out raw samples: every fit is scored on them, and they select the model.
    max_in_flight, batch : int, optional
        Tasks submitted ahead (default four per worker) and configurations per task.
    """
    if jobs < 1:
        raise ValueError(f"jobs: expected >= 1, got {jobs!r}")
    if batch is not None and batch < 1:
        raise ValueError(f"batch: expected >= 1, got {batch!r}")
    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results = out / "results.csv"
    done, pending = _pending(out, data, spec, validation, resume)
    n_new, workers = _execute(data, spec, validation, pending, results, jobs=jobs,
                              scheduler=scheduler, progress=progress,
                              max_in_flight=max_in_flight, batch=batch)
    table, by, best, model, best_train = _select(read_results(results), data, spec, validation,
                                                 out)
    return GridResult(table, best, model, out, n_new, len(done), time.perf_counter() - t0,
                      workers, by, best_train)


def _pending(out: Path, data: FitData, spec: GridSpec, validation: RawSamples | None,
             resume: bool) -> tuple[set, list]:
    """Check or write ``grid.json``; the fit ids done and the tasks still to run ``(task, ids
    done, convex start's nfev)``."""
    results, meta_path = out / "results.csv", out / "grid.json"
    meta = {"schema_version": GRID_SCHEMA_VERSION, "spec": spec.to_dict(),
            "data_fingerprint": data.fingerprint(), "data": data.provenance,
            "validation_fingerprint": validation.fingerprint() if validation else None,
            "validation": validation.describe() if validation else None, "columns": COLUMNS}
    _check_meta(meta_path, meta, resume)
    if results.exists() and results.stat().st_size and not resume:
        raise ValueError(f"{results}: results exist; pass resume=True (--resume) to continue "
                         f"that grid, or choose another output folder")
    _repair(results)
    previous = read_results(results) if results.exists() else pd.DataFrame(columns=COLUMNS)
    done = set(previous["fit_id"])
    convex_nfev = dict(zip(previous["fit_id"], previous["nfev"]))
    write_json(meta_path, meta)
    pending = []
    for task in spec.tasks():
        configs = spec.configs(*task)
        ids = {fid for fid, _ in configs}
        if not ids <= done:
            nfev = convex_nfev.get(configs[0][0])
            pending.append((task, frozenset(ids & done), None if nfev is None else int(nfev)))
    return done, pending


def _execute(data: FitData, spec: GridSpec, validation: RawSamples | None, pending: list,
             results: Path, *, jobs: int, scheduler, progress: bool, max_in_flight: int | None,
             batch: int | None) -> tuple[int, str]:
    """Run the pending tasks, appending every row to ``results``: (new rows, where they ran)."""
    n_todo = sum(spec.starts - len(skip) for _, skip, _ in pending)
    writer = _Writer(results)
    bar = tqdm(total=n_todo, disable=not progress, unit="fit", desc="grid search",
               dynamic_ncols=True)
    n_new = 0
    workers = "this process"

    def record(rows):
        nonlocal n_new
        for row in rows:
            writer.write(row)
        n_new += len(rows)
        bar.update(len(rows))

    def size(n_workers: int) -> int:
        return batch or max(1, -(-len(pending) // (TASKS_PER_WORKER * n_workers)))

    try:
        if scheduler is not None:
            workers = _run_dask(data, spec, validation, pending, scheduler, record,
                                max_in_flight, size)
        elif jobs == 1:
            cache: dict = {}
            for task, skip, nfev in pending:
                for row in _iter_task(data, spec, task, skip, nfev, validation, cache):
                    record([row])
        else:
            workers = f"{jobs} processes"
            _run_pool(data, spec, validation, _batches(pending, size(jobs)), jobs, record,
                      max_in_flight or 4 * jobs)
    finally:
        writer.close()
        bar.close()
    return n_new, workers


def _select(table: pd.DataFrame, data: FitData, spec: GridSpec, validation: RawSamples | None,
            out: Path) -> tuple:
    """The table in grid order, the rule, the best row and model (saved), and seed 000's
    train-error selection (saved too when held-out samples chose the best)."""
    order = {fid: i for i, fid in enumerate(fid for task in spec.tasks()
                                             for fid, _ in spec.configs(*task))}
    table = table.assign(_order=table["fit_id"].map(order)).sort_values("_order").drop(
        columns="_order").reset_index(drop=True)
    by = "validation" if validation is not None else "train"
    best, best_train = select_best(table, by), select_best(table, "train")
    model = None
    extra = {"grid": spec.to_dict(), "selected_by": by}
    if validation is not None:
        extra["validation"] = validation.describe()
    if best is not None:
        model = model_from_row(best, data, extra)
        save_model(model, out / "best_model.json")
    if validation is not None and best_train is not None:
        save_model(model_from_row(best_train, data, {**extra, "selected_by": "train"}),
                   out / "best_train_model.json")
    return table, by, best, model, best_train


def _run_pool(data, spec, validation, batches, jobs, record, window) -> None:
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_init_worker,
                               initargs=(data, spec, validation, os.getpid()))
    try:
        queue = iter(batches)
        running = {pool.submit(_run_batch_in_worker, b) for b in itertools.islice(queue, window)}
        while running:
            finished, running = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                record(fut.result())
            for b in itertools.islice(queue, len(finished)):
                running.add(pool.submit(_run_batch_in_worker, b))
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _run_dask(data, spec, validation, pending, scheduler, record, window, size) -> str:
    from distributed import Client, as_completed

    own = not isinstance(scheduler, Client)
    client = Client(scheduler) if own else scheduler
    try:
        n_workers = max(len(client.scheduler_info().get("workers", {})), 1)
        window = window or 4 * n_workers
        data_f = client.scatter(data, broadcast=True)
        spec_f = client.scatter(spec, broadcast=True)
        val_f = client.scatter(validation, broadcast=True) if validation is not None else None
        queue = iter(_batches(pending, size(n_workers)))
        futures = as_completed([client.submit(_run_batch, data_f, spec_f, b, val_f, pure=False)
                                for b in itertools.islice(queue, window)])
        for fut in futures:
            record(fut.result())
            for b in itertools.islice(queue, 1):
                futures.add(client.submit(_run_batch, data_f, spec_f, b, val_f, pure=False))
        return f"dask ({n_workers} workers at {client.scheduler.address})"
    finally:
        if own:
            client.close()
