"""``softact fit-yeoh``: Yeoh coefficients from tensile, biaxial and planar test data."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from softact.files import check_output_file, write_json
from softact.materials.yeoh import MODES, Specimen, fit_yeoh, read_test

__all__ = ["cli_fit_yeoh"]


def cli_fit_yeoh(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``softact fit-yeoh DATA... [--mode MODE...] --terms 2|3``."""
    parser.add_argument("data", nargs="+", type=Path,
                        help="CSV/TSV with stretch,nominal_stress_MPa or force_N,displacement_mm")
    parser.add_argument("--mode", nargs="+", choices=MODES, default=["uniaxial"],
                        help="test of each file (one mode for all files, or one per file)")
    parser.add_argument("--terms", type=int, choices=(2, 3), default=2)
    parser.add_argument("--weighting", choices=("absolute", "relative"), default="absolute")
    parser.add_argument("--gauge-length-mm", type=float, default=Specimen.gauge_length_mm)
    parser.add_argument("--width-mm", type=float, default=Specimen.width_mm)
    parser.add_argument("--thickness-mm", type=float, default=Specimen.thickness_mm)
    parser.add_argument("--json", type=Path, help="write the fit summary to this JSON file")
    parser.set_defaults(func=_run_fit_yeoh)


def _run_fit_yeoh(args: argparse.Namespace) -> int:
    files: Sequence[Path] = args.data
    modes = list(args.mode)
    if len(modes) == 1:
        modes = modes * len(files)
    if len(modes) != len(files):
        raise ValueError(f"{len(files)} data files but {len(modes)} modes; give one mode or one per file")
    if len(set(modes)) != len(modes):
        raise ValueError(f"each mode may appear once, got {modes}")
    if args.json is not None:
        check_output_file(args.json, option="--json")
    specimen = Specimen(args.gauge_length_mm, args.width_mm, args.thickness_mm)
    data = {mode: read_test(path, specimen) for mode, path in zip(modes, files)}
    fit = fit_yeoh(**data, terms=args.terms, weighting=args.weighting)
    for i, (ci, si) in enumerate(zip(fit.c, fit.stderr), start=1):
        print(f"C{i}0 = {ci:.6g} MPa  +- {si:.2g}")
    print(f"modes {', '.join(fit.modes)}; n = {fit.n_points}; R^2 = {fit.r2:.5f}; "
          f"RMSE = {fit.rmse:.4g} MPa; max |error| = {fit.max_abs_error:.4g} MPa")
    for mode, (lo, hi) in fit.stretch_range.items():
        print(f"{mode}: stretch {lo:.3g}..{hi:.3g}, min dP/dstretch = {fit.min_slope[mode]:.4g} MPa")
    print("stable over the fitted range" if fit.stable else "NOT stable: dP/dstretch <= 0 in range")
    if args.json is not None:
        summary = fit.to_dict() | {"sources": {m: str(p) for m, p in zip(modes, files)}}
        write_json(args.json, summary)
    return 0
