"""Command-line entries: ``softact fit-mpi``, ``softact fit-poly``, ``softact grid-search``.

All three read a log (a CSV file or a run folder), choose its preprocessing from its excitation
(:mod:`softact.identify.pipeline`), fit within a window, score every model on the raw and the
held-out samples, and write JSON. Column names and units are options: any input-output
hysteresis log can be fitted.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from softact.cli import argument_type
from softact.errors import UsageError
from softact.files import check_output_dir, check_output_file
from softact.rig.run_folder import find_run_csv
from softact.identify.fit import (MAX_NFEV, METHODS, MIN_CONVEX_NFEV, RANDOM_FACTOR,
                                  RESTART_TOL, FitData, MPIConfig, fit_mpi, fit_mpi_starts,
                                  fit_poly)
from softact.identify.grid import GridSpec, grid_search, parse_range
from softact.identify.pipeline import FitPlan, choose_preprocessing, prepare_fits
from softact.identify.scoring import RawSamples, score, window_mask
from softact.hysteresis.models import save_model
from softact.identify.logs import Log, read_log
from softact.identify.preprocess import EXCITATIONS, PreprocessConfig
from softact.protocols.seed000 import SETUP

__all__ = ["cli_fit_mpi", "cli_fit_poly", "cli_grid_search", "load_setup", "preprocess_settings"]


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}")


_range = argument_type(parse_range)


def _data_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("data", metavar="DATA", help="log CSV file, or a run folder holding one")
    g = parser.add_argument_group("columns")
    g.add_argument("--input-col", default="p_meas_bar", help="model input (default p_meas_bar)")
    g.add_argument("--output-col", default="h_mm", help="model output (default h_mm)")
    g.add_argument("--time-col", default="t_s", help="time in seconds (default t_s)")
    for end in ("input", "output"):
        g.add_argument(f"--{end}-unit", default=None, metavar="UNIT",
                       help=f"unit of the {end} column (e.g. kPa, deg); default: from its name "
                            f"when it carries a known unit (h_mm, 'P1 [kPa]', 'Angle (deg)'), "
                            f"else none")
    g.add_argument("--step-col", default="auto",
                   help="step (command) signal for the settle test: a column, 'auto' (p_cmd_bar "
                        "if present) or 'none' (use the input)")
    e = parser.add_argument_group("excitation, window and held-out samples")
    e.add_argument("--excitation", choices=EXCITATIONS, default="auto",
                   help="auto (default): detect a dwell staircase or continuous excitation and "
                        "pick the preprocessing (for a staircase, seed 000's is checked against "
                        "every raw sample on the raw samples); staircase: seed 000's "
                        "preprocessing; continuous: every raw sample as it is")
    e.add_argument("--fit-from", type=float, default=None, metavar="SECONDS",
                   help="fit from this time on; the operators' history still runs in from the "
                        "first sample")
    e.add_argument("--fit-to", type=float, default=None, metavar="SECONDS",
                   help="fit up to this time")
    v = e.add_mutually_exclusive_group()
    v.add_argument("--validate", type=Path, default=None, metavar="LOG",
                   help="score every model on a second log (same columns)")
    v.add_argument("--validate-last", type=float, default=None, metavar="FRACTION",
                   help="hold out the last FRACTION of the window, cut at a turning point of "
                        "the input")
    p = parser.add_argument_group("preprocessing (seed 000 II-D; given flags override what "
                                  "--excitation picks)")
    d = PreprocessConfig()
    p.add_argument("--transient", choices=("settle", "variance", "none"), default=None,
                   help=f"transient exclusion (staircase: {d.transient}; continuous: none)")
    p.add_argument("--settle-s", type=float, default=None,
                   help=f"seconds dropped after each step (default {d.settle_s})")
    p.add_argument("--step-min", type=float, default=None,
                   help="smallest step-signal change counted as a step (default: any change "
                        "of a command column, else 4 sqrt(2) x the input's noise)")
    p.add_argument("--window-s", type=float, default=None,
                   help=f"rolling-variance window in seconds (default {d.window_s})")
    p.add_argument("--smooth", choices=("mean", "median", "none"), default=None,
                   help=f"moving filter within steady segments (staircase: {d.smooth}; "
                        f"continuous: none)")
    p.add_argument("--smooth-window", type=int, default=None,
                   help=f"filter length in samples, odd (default {d.smooth_window})")
    p.add_argument("--rate-hz", type=float, default=None,
                   help=f"uniform resampling rate, 0 to keep the samples (staircase: "
                        f"{d.rate_hz}; continuous: 0)")
    p.add_argument("--no-hold", action="store_const", const=True, default=None,
                   help="keep the measured input within steady segments (staircase holds it "
                        "at each segment's mean; continuous never does)")


def preprocess_settings(args: argparse.Namespace) -> dict:
    """The ``PreprocessConfig`` fields set by flags."""
    names = ("transient", "settle_s", "step_min", "window_s", "smooth", "smooth_window")
    out = {name: getattr(args, name) for name in names if getattr(args, name) is not None}
    if args.rate_hz is not None:
        out["rate_hz"] = args.rate_hz if args.rate_hz else None
    if args.no_hold:
        out["hold_input"] = False
    return out


def _read(args: argparse.Namespace, path) -> Log:
    columns = (args.time_col, args.input_col, args.output_col)
    step_col = None if args.step_col == "none" else args.step_col
    return read_log(find_run_csv(path, columns), input_col=args.input_col,
                    output_col=args.output_col, time_col=args.time_col, step_col=step_col,
                    input_unit=args.input_unit, output_unit=args.output_unit)


def load_setup(args: argparse.Namespace) -> FitPlan:
    """Read the log(s) named by parsed command-line arguments and prepare the fits."""
    log = _read(args, args.data)
    validate = _read(args, args.validate) if args.validate is not None else None
    return prepare_fits(log, excitation=args.excitation, settings=preprocess_settings(args),
                        fit_from=args.fit_from, fit_to=args.fit_to, validate=validate,
                        validate_last=args.validate_last)


def _print_setup(setup: FitPlan) -> None:
    log = setup.log
    print(f"units: input {log.input_unit.describe()}, output {log.output_unit.describe()}")
    if setup.excitation is not None:
        print(f"excitation: {setup.excitation.reason}")
    w = setup.window
    if w != (None, None) or setup.validation is not None:
        print(f"fit window: {'start' if w[0] is None else f'{w[0]:g} s'} to "
              f"{'end' if w[1] is None else f'{w[1]:g} s'} (operators run in from the first "
              f"sample at {setup.log.t[0]:g} s)")
    if setup.validation is not None:
        print(f"held out: {setup.validation.label} ({setup.validation.n} samples)")
    for o in setup.options:
        if not o.usable:
            print(f"  {o.describe()}: not usable: {o.error}")


def _model_options(parser: argparse.ArgumentParser, grid: bool) -> None:
    g = parser.add_argument_group("model")
    many = {"nargs": "+"} if grid else {}
    d = MPIConfig()
    if grid:
        g.add_argument("--np", type=_range, default=tuple(range(1, 32)),
                       help="play counts, 'A:B' inclusive, 'A:B:STEP' or '1,2,5' (default 1:31)")
        g.add_argument("--nd", type=_range, default=tuple(range(0, 31)),
                       help="dead-zone counts (default 0:30)")
    else:
        g.add_argument("--np", type=int, default=d.n_p, help=f"play operators ({d.n_p})")
        g.add_argument("--nd", type=int, default=d.n_d, help=f"dead-zone operators ({d.n_d})")
        g.add_argument("--r", type=_floats, default=None,
                       help="user-given play thresholds (normalised, comma-separated)")
        g.add_argument("--d", type=_floats, default=None,
                       help="user-given dead-zone thresholds (normalised, comma-separated)")
    g.add_argument("--r-scheme", default=[d.r_scheme] if grid else d.r_scheme, **many,
                   help=f"play thresholds: 'uniform' or 'power:GAMMA' (default {d.r_scheme})")
    g.add_argument("--d-scheme", default=[d.d_scheme] if grid else d.d_scheme, **many,
                   help=f"dead-zone thresholds (default {d.d_scheme})")
    g.add_argument("--lam-play", type=float, default=[d.lam_play] if grid else d.lam_play,
                   **many, help=f"Tikhonov weight on the play weights (default {d.lam_play:g})")
    g.add_argument("--lam-dz", type=float, default=[d.lam_dz] if grid else d.lam_dz, **many,
                   help=f"Tikhonov weight on the dead-zone weights (default {d.lam_dz:g})")
    if grid:
        g.add_argument("--starts", type=int, default=2,
                       help="starts per configuration: convex, then random (default 2, as seed "
                            "000)")
    else:
        g.add_argument("--starts", type=int, default=3,
                       help="starts: convex, continuation (the convex start of a heavily "
                            "regularised fit, relaxed tenfold per stage), then random (default "
                            "3)")
    g.add_argument("--seed", type=int, default=0, help="seed of the random starts (default 0)")
    g.add_argument("--max-nfev", type=int, default=MAX_NFEV,
                   help=f"evaluation cap of every start (default {MAX_NFEV}); a random start "
                        f"also stops after {RANDOM_FACTOR}x the evaluations of the convex one "
                        f"(counted as at least {MIN_CONVEX_NFEV}); a start stopped by its cap "
                        f"is reported as max_nfev")
    if not grid:
        g.add_argument("--no-restarts", action="store_true",
                       help="do not restart the trust region from the best start (by default "
                            "it is restarted while a restart lowers the objective by more than "
                            f"{RESTART_TOL:g}, within the random starts' cap)")
        g.add_argument("--method", choices=METHODS, default="auto",
                       help="how the least-squares sums are formed: rows, or moments per "
                            "piece of the play bank (exact, fast on long logs); auto (default) "
                            "uses moments from 2,000 rows on")


def _fmt(value: float, unit: str) -> str:
    return f"{value:.4g} {unit}".strip()


def _mpi_config(args: argparse.Namespace) -> MPIConfig:
    return MPIConfig(n_p=args.np, n_d=args.nd, r_scheme=args.r_scheme, d_scheme=args.d_scheme,
                     r=args.r, d=args.d, lam_play=args.lam_play, lam_dz=args.lam_dz,
                     max_nfev=args.max_nfev)


def _best(fits: list):
    return max(fits, key=lambda fit: (fit.success, -fit.rmse), default=None)


def _with_validation(model, setup: FitPlan, reason: str):
    prov = {**model.provenance, "preprocessing_choice": reason}
    if setup.validation is not None:
        val = score(model, setup.validation)
        prov["errors"] = {**prov.get("errors", {}),
                          "validation": {**val.to_dict(), **setup.validation.describe()}}
    return replace(model, provenance=prov)


def _raw_text(fit, unit: str) -> str:
    if fit.raw is None:
        return ""
    return (f"raw samples: RMSE {_fmt(fit.raw.rmse, unit)}, max {_fmt(fit.raw.max_abs, unit)} "
            f"over {fit.raw.n} samples")


def _run_fit_mpi(args: argparse.Namespace) -> int:
    check_output_file(args.out, option="--out")
    setup = load_setup(args)
    _print_setup(setup)
    unit = setup.log.output_unit.unit
    config = _mpi_config(args)
    tried = {}

    def fit(data: FitData):
        fits = fit_mpi_starts(data, config, args.starts, seed=args.seed, method=args.method,
                              continuation=True, restarts=not args.no_restarts)
        tried[id(data)] = fits
        return _best(fits)

    def show(label, f) -> None:
        cap = (f" (stopped by its cap of {f.model.provenance['config']['max_nfev']} "
               f"evaluations)" if f.status == "max_nfev" else "")
        print(f"  {label}: RMSE {_fmt(f.rmse, unit)} on the rows "
              f"({f.rmse_n:.4g} normalised), {_raw_text(f, unit)}; {f.status}{cap}, "
              f"{f.nfev} evaluations, {f.time_s:.3f} s, {f.method}")

    option, results, why = choose_preprocessing(setup, fit)
    for o, final in results:
        print(f"{o.describe()}:")
        for k, f in enumerate(tried[id(o.data)]):
            show(f"start {k} ({f.start})" if f.start != "restarted" else
                 "restarts from the best start", f)
    best = next(f for o, f in results if o is option)
    print(f"chose {why}")
    model = _with_validation(best.model, setup, why)
    save_model(model, args.out)
    data = option.data
    rows = (f"{data.n_rows} rows ({data.x.size} compressed)" if data.x.size != data.n_rows
            else f"{data.n_rows} rows")
    print(f"wrote {args.out}: n_p={model.n_p}, n_d={model.n_d}, RMSE {_fmt(best.rmse, unit)} "
          f"over {rows} ({best.method}), data sha256 {setup.log.sha256[:12]}")
    print(f"  {_raw_text(best, unit)} of the window")
    if setup.validation is not None:
        val = model.provenance["errors"]["validation"]
        print(f"  held out: RMSE {_fmt(val['rmse'], unit)}, max {_fmt(val['max'], unit)} over "
              f"{val['samples']} samples")
    if not best.success:
        print("softact fit-mpi: no start converged; the model saved is the best last iterate",
              file=sys.stderr)
        return 1
    return 0


def cli_fit_mpi(parser: argparse.ArgumentParser) -> None:
    """``softact fit-mpi DATA --out model.json``: one MPI fit (best of ``--starts``)."""
    _data_options(parser)
    parser.add_argument("--out", required=True, type=Path, help="model JSON to write")
    _model_options(parser, grid=False)
    parser.set_defaults(func=_run_fit_mpi)


def _run_fit_poly(args: argparse.Namespace) -> int:
    check_output_file(args.out, option="--out")
    setup = load_setup(args)
    _print_setup(setup)

    def fit(data: FitData):
        prep = next(o.prep for o in setup.options if o.data is data)
        inside = window_mask(prep.t, setup.window)
        xu, yu = prep.log.input_unit, prep.log.output_unit
        x, y, raw_x, raw_y = prep.x[inside], prep.y[inside], data.raw.x, data.raw.y
        if not args.forward:
            x, y, xu, yu, raw_x, raw_y = y, x, yu, xu, raw_y, raw_x
        raw = RawSamples(data.raw.t, raw_x, raw_y, data.raw.mask, data.raw.label)
        result = fit_poly(x, y, args.degree, input_col=xu.column, output_col=yu.column,
                          input_unit=xu.unit or None, output_unit=yu.unit or None,
                          provenance=data.provenance)
        raw_score = score(result.model, raw)
        model = replace(result.model, provenance={
            **result.model.provenance,
            "errors": {"rows": {"rmse": result.rmse, "rows": int(x.size)},
                       "raw": {**raw_score.to_dict(), **raw.describe()}}})
        return replace(result, model=model, raw=raw_score)

    option, results, why = choose_preprocessing(setup, fit)
    best = next(f for o, f in results if o is option)
    unit = best.model.output_unit
    for o, f in results:
        print(f"{o.describe()}: RMSE {_fmt(f.rmse, unit)} on {o.data.n_rows} rows, "
              f"{_raw_text(f, unit)}")
    print(f"chose {why}")
    save_model(replace(best.model, provenance={**best.model.provenance,
                                               "preprocessing_choice": why}), args.out)
    coef = ", ".join(f"{c:.4g}" for c in best.model.coef)
    cols = (setup.log.input_col, setup.log.output_col)
    xc, yc = cols if args.forward else cols[::-1]
    print(f"wrote {args.out}: {yc} = P({xc}), degree {args.degree}, coefficients a_0..a_n "
          f"[{coef}], RMSE {_fmt(best.rmse, unit)} over {option.data.n_rows} rows; "
          f"{_raw_text(best, unit)}")
    return 0


def cli_fit_poly(parser: argparse.ArgumentParser) -> None:
    """``softact fit-poly DATA --out poly.json``: the single polynomial of seed 000 Eq. 1."""
    _data_options(parser)
    parser.add_argument("--out", required=True, type=Path, help="model JSON to write")
    parser.add_argument("--degree", type=int, default=6, help="polynomial degree (default 6)")
    parser.add_argument("--forward", action="store_true",
                        help="fit output = P(input) instead of seed 000's input = P(output)")
    parser.set_defaults(func=_run_fit_poly)


def _run_grid_search(args: argparse.Namespace) -> int:
    out = check_output_dir(args.out, option="--out")
    results = out / "results.csv"
    if results.is_file() and results.stat().st_size and not args.resume:
        raise UsageError(f"{results}: results exist; pass --resume to continue that grid, or "
                         f"choose another output folder")
    setup = load_setup(args)
    _print_setup(setup)
    spec = GridSpec(n_p=args.np, n_d=args.nd, r_schemes=tuple(args.r_scheme),
                    d_schemes=tuple(args.d_scheme), lam_play=tuple(args.lam_play),
                    lam_dz=tuple(args.lam_dz), starts=args.starts, seed=args.seed,
                    band=args.band, zero_tol=args.zero_tol, max_zero_frac=args.max_zero_frac,
                    max_nfev=args.max_nfev)
    unit = setup.log.output_unit.unit
    if len(setup.usable()) > 1:
        ref = MPIConfig(n_p=max(spec.n_p), n_d=max(spec.n_d), r_scheme=spec.r_schemes[0],
                        d_scheme=spec.d_schemes[0], lam_play=spec.lam_play[0],
                        lam_dz=spec.lam_dz[0], max_nfev=spec.max_nfev)
        print(f"checking the preprocessing with MPI({ref.n_p}, {ref.n_d}), convex start:")
        option, results, why = choose_preprocessing(setup, lambda data: fit_mpi(data, ref))
        for o, f in results:
            print(f"  {o.describe()}: RMSE {_fmt(f.rmse, unit)} on the rows, {_raw_text(f, unit)}")
    else:
        option, _, why = choose_preprocessing(setup, lambda data: None)
    print(f"preprocessing: {why}")
    data = option.data
    print(f"{spec.n_fits} fits ({spec.n_configs} configurations x {spec.starts} starts) on "
          f"{data.x.size} rows ({data.n_rows} samples) of {setup.log.source}")
    res = grid_search(data, spec, args.out, resume=args.resume, jobs=args.jobs,
                      scheduler=args.scheduler, progress=not args.no_progress,
                      validation=setup.validation)
    table = res.table
    print(f"{res.n_new} fits run, {res.n_skipped} already done, {res.time_s:.1f} s on "
          f"{res.workers}; {int(table['candidate'].sum())} candidates, "
          f"{int((table['status'] == 'failed').sum())} failed, "
          f"{int((table['status'] == 'max_nfev').sum())} stopped by their evaluation cap")
    print(f"results: {res.out_dir / 'results.csv'} (errors on the rows, the raw samples"
          + (" and the held-out samples" if setup.validation is not None else "") + ")")
    if res.best is None:
        print("softact grid-search: no candidate passed the boundedness and sparsity tests",
              file=sys.stderr)
        return 1

    def line(b) -> str:
        val = (f", held out {_fmt(b.val_rmse, unit)}" if np.isfinite(b.val_rmse) else "")
        return (f"n_p={int(b.n_p)}, n_d={int(b.n_d)}, {b.r_scheme}/{b.d_scheme}, "
                f"lambda {b.lam_play:g}/{b.lam_dz:g}, start {b.start}: RMSE "
                f"{_fmt(b.rmse, unit)} ({b.rmse_n:.4g} normalised), raw samples "
                f"{_fmt(b.raw_rmse, unit)}{val}")

    if res.by == "validation":
        print(f"best on the held-out samples: {line(res.best)} -> "
              f"{res.out_dir / 'best_model.json'}")
        if res.best_train is not None:
            print(f"best on the fitted rows (seed 000's rule): {line(res.best_train)} -> "
                  f"{res.out_dir / 'best_train_model.json'}")
    else:
        print(f"best: {line(res.best)} -> {res.out_dir / 'best_model.json'}")
    print(f"its inverse report (softact.hysteresis.invertibility, bisection tolerance "
          f"{args.eps:g}{' ' + unit if unit else ''}): both inverses meet every target the model "
          "can reach from its state; where a target has several roots, the chosen root can jump")
    report = res.model.invertibility(eps=args.eps, max_iter=SETUP.max_iter)
    print(report.summary(setup.log.input_unit.unit, unit))
    return 0


def cli_grid_search(parser: argparse.ArgumentParser) -> None:
    """``softact grid-search DATA --out DIR``: the seed 000 grid, resumable, parallel."""
    _data_options(parser)
    parser.add_argument("--out", required=True, type=Path,
                        help="output folder (results.csv, grid.json, best_model.json)")
    _model_options(parser, grid=True)
    s = parser.add_argument_group("selection")
    d = GridSpec()
    s.add_argument("--band", type=float, default=d.band,
                   help=f"boundedness band beyond [0, 1] normalised (default {d.band})")
    s.add_argument("--zero-tol", type=float, default=d.zero_tol,
                   help=f"a weight below this is near zero (default {d.zero_tol:g})")
    s.add_argument("--max-zero-frac", type=float, default=d.max_zero_frac,
                   help=f"largest share of near-zero weights (default {d.max_zero_frac})")
    s.add_argument("--eps", type=float, default=SETUP.eps_mm,
                   help="bisection tolerance for the best model's printed inverse report, in "
                        "the output's units (default 0.05)")
    r = parser.add_argument_group("execution")
    r.add_argument("--jobs", type=int, default=1, help="local worker processes (default 1)")
    r.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="dask.distributed scheduler address (e.g. tcp://host:8786)")
    r.add_argument("--resume", action="store_true", help="continue the grid in --out")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=_run_grid_search)
