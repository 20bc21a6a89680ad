"""``softact sbpsa-identify``: seed 001's SBPSA workspace and hysteresis models from two logs."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from softact.files import check_output_file
from softact.hysteresis.models import save_model
from softact.identify.workspace import identify_sbpsa
from softact.plants.sbpsa import read_tip_log

__all__ = ["cli_sbpsa_identify"]


def cli_sbpsa_identify(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``softact sbpsa-identify SWEEP.csv EXCITATION.csv -o MODEL.json``."""
    parser.add_argument("sweep", type=Path,
                        help="log of the quasi-static sweep (Eq. 11/17), columns t_s, p_cmd_bar, "
                             "p_meas_bar, x_mm, y_mm, z_mm")
    parser.add_argument("excitation", type=Path, help="log of the Eq. 12 excitation, same columns")
    parser.add_argument("-o", "--out", type=Path, required=True,
                        help="SBPSA model JSON to write (its folder is created if missing)")
    parser.add_argument("--degree", type=int, default=5, help="Eq. 2 degree per axis")
    parser.add_argument("--n-samples", type=int, default=1001, help="Eq. 3 sampled pairs")
    parser.add_argument("--skip-s", type=float, default=0.0,
                        help="leading seconds of the sweep left out (approach to its bias)")
    parser.add_argument("--n-play", type=int, default=6, help="Eq. 5 play operators")
    parser.add_argument("--n-poly", type=int, default=2, help="Eq. 9 polynomial degree")
    parser.add_argument("--r-max", type=float, default=0.3,
                        help="largest play threshold (normalised pressure)")
    parser.set_defaults(func=_run_identify)


def _run_identify(args: argparse.Namespace) -> int:
    check_output_file(args.out, option="--out")
    ident = identify_sbpsa(read_tip_log(args.sweep), read_tip_log(args.excitation), degree=args.degree,
                     n_samples=args.n_samples, skip_s=args.skip_s, n_play=args.n_play,
                     n_poly=args.n_poly, r_max=args.r_max)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_model(ident.model, args.out)
    ws = ident.model.workspace
    print(f"workspace: degree {ws.degree}, mu {ws.mu_min_bar:.3f}-{ws.mu_max_bar:.3f} bar, "
          f"RMSE per axis {np.round(ident.workspace_rmse_mm, 2).tolist()} mm")
    print(f"hysteresis: RMSE {ident.hysteresis_rmse_bar * 1000:.2f} mbar, tip RMSE per axis "
          f"{np.round(ident.hysteresis_rmse_mm, 2).tolist()} mm on {ident.mask.mean():.0%} of rows")
    gain = ident.max_loop_gain
    print(f"Eq. 10 loop gain {gain:.2f}: "
          + ("the feedback inverse contracts" if gain < 1 else
             "NOT below 1, the feedback inverse may not converge (try --n-poly 1)"))
    print(f"wrote {args.out}")
    return 0
