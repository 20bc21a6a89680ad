"""Command-line entries: ``softact fit-mpi``, ``softact fit-poly``, ``softact grid-search``.

All three read a log (a CSV file, or a run folder holding one), preprocess it with the same
options and write JSON. Column names are options, so any measured input-output hysteresis
log can be fitted, not only pressure and position.

Examples
--------
>>> import argparse
>>> parser = argparse.ArgumentParser()
>>> cli_grid_search(parser)
>>> args = parser.parse_args(["run.csv", "--out", "grid", "--np", "1:3", "--nd", "0"])
>>> args.np, args.nd, args.jobs
((1, 2, 3), (0,), 1)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from softact.errors import UsageError
from softact.files import check_output_dir, check_output_file
from softact.identify.data import find_run_csv
from softact.identify.fit import FitData, MPIConfig, fit_mpi, fit_poly, split_unit
from softact.identify.grid import GridSpec, grid_search, parse_range
from softact.models import save_model
from softact.preprocess import PreprocessConfig, Prepared, preprocess, read_log

__all__ = ["cli_fit_mpi", "cli_fit_poly", "cli_grid_search", "load_prepared"]


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}")


def _range(text: str) -> tuple[int, ...]:
    try:
        return parse_range(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc))


def _data_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("data", metavar="DATA", help="log CSV file, or a run folder holding one")
    g = parser.add_argument_group("columns")
    g.add_argument("--input-col", default="p_meas_bar", help="model input (default p_meas_bar)")
    g.add_argument("--output-col", default="h_mm", help="model output (default h_mm)")
    g.add_argument("--time-col", default="t_s", help="time in seconds (default t_s)")
    g.add_argument("--step-col", default="auto",
                   help="step (command) signal for the settle test: a column, 'auto' (p_cmd_bar "
                        "if present) or 'none' (use the input)")
    p = parser.add_argument_group("preprocessing (seed 000 II-D)")
    d = PreprocessConfig()
    p.add_argument("--transient", choices=("settle", "variance", "none"), default=d.transient,
                   help="transient exclusion (default settle)")
    p.add_argument("--settle-s", type=float, default=d.settle_s,
                   help=f"seconds dropped after each step (default {d.settle_s})")
    p.add_argument("--step-min", type=float, default=d.step_min,
                   help="smallest step-signal change counted as a step (default: any change "
                        "of a command column, else 4 sqrt(2) x the input's noise)")
    p.add_argument("--window-s", type=float, default=d.window_s,
                   help=f"rolling-variance window in seconds (default {d.window_s})")
    p.add_argument("--smooth", choices=("mean", "median", "none"), default=d.smooth,
                   help="moving filter within steady segments (default mean)")
    p.add_argument("--smooth-window", type=int, default=d.smooth_window,
                   help=f"filter length in samples, odd (default {d.smooth_window})")
    p.add_argument("--rate-hz", type=float, default=d.rate_hz,
                   help=f"uniform resampling rate, 0 to keep the samples (default {d.rate_hz})")
    p.add_argument("--no-hold", action="store_true",
                   help="keep the measured input within steady segments (no compression)")


def load_prepared(args: argparse.Namespace) -> Prepared:
    """Read and preprocess the log named by parsed command-line arguments."""
    columns = (args.time_col, args.input_col, args.output_col)
    path = find_run_csv(args.data, columns)
    step_col = None if args.step_col == "none" else args.step_col
    log = read_log(path, input_col=args.input_col, output_col=args.output_col,
                   time_col=args.time_col, step_col=step_col)
    config = PreprocessConfig(transient=args.transient, settle_s=args.settle_s,
                              step_min=args.step_min, window_s=args.window_s, smooth=args.smooth,
                              smooth_window=args.smooth_window,
                              rate_hz=args.rate_hz if args.rate_hz else None,
                              hold_input=not args.no_hold)
    return preprocess(log, config)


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
    g.add_argument("--starts", type=int, default=2,
                   help="starts per configuration: convex, then random (default 2)")
    g.add_argument("--seed", type=int, default=0, help="seed of the random starts (default 0)")
    g.add_argument("--max-nfev", type=int, default=None, help="solver iteration cap per fit")


def _fmt_mm(value: float, unit: str) -> str:
    return f"{value:.4g} {unit}".strip()


def _run_fit_mpi(args: argparse.Namespace) -> int:
    check_output_file(args.out, option="--out")
    prep = load_prepared(args)
    data = FitData.from_prepared(prep)
    unit = split_unit(prep.log.output_col)[1]
    best = None
    for k in range(args.starts):
        cfg = MPIConfig(n_p=args.np, n_d=args.nd, r_scheme=args.r_scheme,
                        d_scheme=args.d_scheme, r=args.r, d=args.d, lam_play=args.lam_play,
                        lam_dz=args.lam_dz, start="convex" if k == 0 else "random",
                        seed=1000 * args.seed + k, max_nfev=args.max_nfev)
        fit = fit_mpi(data, cfg)
        print(f"start {k} ({cfg.start}): RMSE {_fmt_mm(fit.rmse, unit)} "
              f"({fit.rmse_n:.4g} normalised), {fit.status}, {fit.nfev} evaluations, "
              f"{fit.time_s:.3f} s")
        better = best is None or (fit.success, -fit.rmse) > (best.success, -best.rmse)
        best = fit if better else best
    save_model(best.model, args.out)
    print(f"wrote {args.out}: n_p={best.model.n_p}, n_d={best.model.n_d}, RMSE "
          f"{_fmt_mm(best.rmse, unit)} over {data.n_rows} rows ({data.x.size} compressed), "
          f"data sha256 {prep.log.sha256[:12]}")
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
    prep = load_prepared(args)
    if args.forward:
        x, y, xc, yc = prep.x, prep.y, prep.log.input_col, prep.log.output_col
    else:
        x, y, xc, yc = prep.y, prep.x, prep.log.output_col, prep.log.input_col
    fit = fit_poly(x, y, args.degree, input_col=xc, output_col=yc, provenance=prep.provenance())
    save_model(fit.model, args.out)
    coef = ", ".join(f"{c:.4g}" for c in fit.model.coef)
    print(f"wrote {args.out}: {yc} = P({xc}), degree {args.degree}, coefficients a_0..a_n "
          f"[{coef}], RMSE {fit.rmse:.4g} {fit.model.output_unit} over {x.size} rows")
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
        raise UsageError(f"{results}: results exist; pass resume=True (--resume) to continue "
                         f"that grid, or choose another output folder")
    prep = load_prepared(args)
    data = FitData.from_prepared(prep)
    spec = GridSpec(n_p=args.np, n_d=args.nd, r_schemes=tuple(args.r_scheme),
                    d_schemes=tuple(args.d_scheme), lam_play=tuple(args.lam_play),
                    lam_dz=tuple(args.lam_dz), starts=args.starts, seed=args.seed,
                    band=args.band, zero_tol=args.zero_tol, max_zero_frac=args.max_zero_frac,
                    max_nfev=args.max_nfev)
    print(f"{spec.n_fits} fits ({spec.n_configs} configurations x {spec.starts} starts) on "
          f"{data.x.size} compressed rows ({data.n_rows} samples) of {prep.log.source}")
    res = grid_search(data, spec, args.out, resume=args.resume, jobs=args.jobs,
                      scheduler=args.scheduler, progress=not args.no_progress)
    table = res.table
    print(f"{res.n_new} fits run, {res.n_skipped} already done, {res.time_s:.1f} s on "
          f"{res.workers}; {int(table['candidate'].sum())} candidates, "
          f"{int((table['status'] == 'failed').sum())} failed, "
          f"{int((table['status'] == 'max_nfev').sum())} not converged")
    print(f"results: {res.out_dir / 'results.csv'}")
    if res.best is None:
        print("softact grid-search: no candidate passed the boundedness and sparsity tests",
              file=sys.stderr)
        return 1
    b = res.best
    print(f"best: n_p={int(b.n_p)}, n_d={int(b.n_d)}, {b.r_scheme}/{b.d_scheme}, "
          f"lambda {b.lam_play:g}/{b.lam_dz:g}, start {b.start}: RMSE {b.rmse:.4g} "
          f"({b.rmse_n:.4g} normalised) -> {res.out_dir / 'best_model.json'}")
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
    r = parser.add_argument_group("execution")
    r.add_argument("--jobs", type=int, default=1, help="local worker processes (default 1)")
    r.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="dask.distributed scheduler address (e.g. tcp://host:8786)")
    r.add_argument("--resume", action="store_true", help="continue the grid in --out")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=_run_grid_search)

