"""``softact run-controller``: seed 000's step trajectories with feedforward (and feedback)
controllers, N trials."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from softact.cli.rig import add_camera_options
from softact.control.feedforward import INVERSES
from softact.files import check_output_dir
from softact.protocols.seed000 import (CONTROLLERS, SETUP, fit_controller_models, get_trajectory,
                                       load_controller_models, make_controller, record_models,
                                       run_trials)
from softact.protocols.trials import Experiment
from softact.vision.live import run_camera

__all__ = ["cli_run_controller"]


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
    parser.add_argument("--dwell", type=float, default=SETUP.dwell_s, help="dwell per step for full/half, s")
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
    parser.add_argument("--eps", type=float, default=SETUP.eps_mm, help="bisection tolerance, mm")
    add_camera_options(parser, "each trial")
    parser.add_argument("--settle-s", type=float, default=2.5,
                        help="transient excluded after each step for the statistics, s")
    parser.add_argument("--out", required=True, help="folder for the trial run folders")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.set_defaults(func=_run_controller_cmd)
