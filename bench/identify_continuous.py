"""Benchmark: exact MPI fits on a long continuous log, from per-piece moments of the play bank.

Data: a 50,000-sample log of the virtual rig's twin (:func:`softact.rig.virtual_rig.twin_log`:
the published membrane behind the regulator lag, deadband, creep, pressure-sensor and camera
noise) driven by an amplitude-modulated 1 Hz sine with nested minor loops (ten cycles, the swing
shrinking to a fifth and back), sampled at 5 kHz like the 50,000-row piezo log of a 1 Hz sine
that motivated the method. Fitted as recorded: every raw sample (``--excitation continuous``).
The cost of the moment sums grows with the number of pieces (operator onsets, about
``2 n_p`` per cycle) and of threshold crossings, not with the number of samples: ``--rate-hz``
changes the sampling (e.g. 500 Hz: 100 cycles in the same 50,000 samples).

Figures, medians of repeated runs, against a baseline measured in the same run:

1. MPI(28, 30) fit time with the exact moment sums (``method="moments"``), target <= 0.2 s;
2. the same fit on the raw rows (``method="rows"``: residuals and analytic Jacobian row by row),
   target: moments at least 20x faster;
3. the optimum: relative difference of the two RMSEs, target <= 1e-9 (same iterations);
4. the full 31 x 31 x 2 grid (1,922 fits) on that log with 2 worker processes, target <= 60 s;
   the workers' CPU time over 2 is printed too: the wall time on two otherwise idle cores.

The machine's load average is printed with every figure, since the cores may be shared.

Usage: ``.venv/bin/python bench/identify_continuous.py [--repeats 5] [--quick]``
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import tempfile
import time
from pathlib import Path

from softact.identify import excitation
from softact.identify import FitData, GridSpec, MPIConfig, fit_mpi, grid_search
from softact.rig.virtual_rig import twin_log
from softact.identify.moments import play_groups
from softact.identify.preprocess import PreprocessConfig, log_from_arrays, preprocess


def _load() -> str:
    return "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def make_log(samples: int = 50_000, rate_hz: float = 5000.0, seed: int = 3):
    """The benchmark's log: AM 1 Hz sine with nested minor loops through the twin."""
    cycles = samples / rate_hz
    wave = excitation.am_sine(low=0.01, high=0.2, freq_hz=1.0, cycles=cycles, depth=0.8,
                              envelopes=max(1, round(cycles / 10)), update_hz=100.0)
    frame = twin_log(wave, rate_hz=rate_hz, seed=seed)
    return log_from_arrays(frame.t_s, frame.p_meas_bar, frame.h_mm, frame.p_cmd_bar,
                           step_col="p_cmd_bar", source="twin AM-sine log")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="fits per method (default 5)")
    parser.add_argument("--raw-repeats", type=int, default=3,
                        help="raw-row fits (default 3; each takes seconds)")
    parser.add_argument("--jobs", type=int, default=2, help="grid worker processes (default 2)")
    parser.add_argument("--rate-hz", type=float, default=5000.0,
                        help="sampling rate of the 50,000 samples (default 5000)")
    parser.add_argument("--quick", action="store_true",
                        help="a quarter of the grid (n_p, n_d every other value), one raw fit")
    args = parser.parse_args()

    t0 = time.perf_counter()
    log = make_log(rate_hz=args.rate_hz)
    data = FitData.from_prepared(preprocess(log, PreprocessConfig.continuous()))
    cfg = MPIConfig(n_p=28, n_d=30)
    r = cfg.play_thresholds()
    groups = play_groups(data.play_matrix(r), data.x, data.y, data.weight, r)
    print(f"log: {log.n} samples at {args.rate_hz:g} Hz ({log.t[-1]:.0f} s of an AM 1 Hz sine "
          f"through the twin), made in {time.perf_counter() - t0:.1f} s; {data.x.size} rows (equal "
          f"consecutive inputs merged), {groups.n_pieces} pieces, {groups.n_parts} parts; "
          f"{os.cpu_count()} cores")

    moments, rows = [], []
    fit_mpi(data, cfg, method="moments")  # compile and warm the caches
    for _ in range(args.repeats):
        fit = fit_mpi(data, cfg, method="moments")  # includes cutting the rows into pieces
        moments.append(fit)
    print(f"moments: {', '.join(f'{f.time_s:.3f}' for f in moments)} s ({_load()})", flush=True)
    for _ in range(1 if args.quick else args.raw_repeats):
        rows.append(fit_mpi(data, cfg, method="rows"))
        print(f"rows: {rows[-1].time_s:.2f} s ({_load()})", flush=True)
    t_m = statistics.median(f.time_s for f in moments)
    t_r = statistics.median(f.time_s for f in rows)
    diff = abs(moments[0].rmse - rows[0].rmse) / rows[0].rmse

    spec = GridSpec() if not args.quick else GridSpec(n_p=tuple(range(1, 32, 2)),
                                                       n_d=tuple(range(0, 31, 2)))
    before = _load()
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    with tempfile.TemporaryDirectory() as out:
        grid = grid_search(data, spec, Path(out), jobs=args.jobs, progress=False)
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    table = grid.table
    print(f"grid: {spec.n_fits} fits in {grid.time_s:.1f} s on {grid.workers} ({before} before, "
          f"{_load()} after); methods {table.method.value_counts().to_dict()}, "
          f"{int((table.status == 'max_nfev').sum())} stopped by their cap; best "
          f"{grid.best.fit_id}, RMSE {grid.best.rmse:.4f} mm")

    print(f"\n{_load()}")
    print(f"1. MPI(28, 30) fit, exact moment sums: median {t_m:.3f} s of {len(moments)} "
          f"({moments[0].nfev} evaluations); target <= 0.2 s: "
          f"{'met' if t_m <= 0.2 else 'NOT met'}")
    print(f"2. on the raw rows: median {t_r:.2f} s of {len(rows)}: {t_r / t_m:.0f}x the moment "
          f"sums; target >= 20x: {'met' if t_r / t_m >= 20 else 'NOT met'}")
    print(f"3. RMSE {moments[0].rmse:.10g} mm (moments) and {rows[0].rmse:.10g} mm (rows), "
          f"relative difference {diff:.1e}, {moments[0].nfev} and {rows[0].nfev} evaluations; "
          f"target <= 1e-9: {'met' if diff <= 1e-9 else 'NOT met'}")
    print(f"4. {'quarter' if args.quick else 'full'} grid ({spec.n_fits} fits), {args.jobs} "
          f"workers: {grid.time_s:.1f} s wall; the workers used {cpu:.1f} s of CPU, "
          f"{cpu / args.jobs:.1f} s each (the wall time on {args.jobs} otherwise idle cores); "
          f"target <= 60 s: {'met' if grid.time_s <= 60 else 'NOT met'} (wall), "
          f"{'met' if cpu / args.jobs <= 60 else 'NOT met'} (idle cores)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
