"""Benchmark: the full seed 000 grid (31 x 31 configurations x 2 starts = 1,922 MPI fits).

Figures, each the median of several runs, against a baseline measured in the same run:

1. wall time of the whole default grid with 2 worker processes (target: <= 60 s);
2. per-fit time of the naive fit (raw uncompressed rows, finite-difference Jacobian, model
   re-run at every evaluation) over the fast fit (compressed rows, analytic Jacobian) on the
   same configurations (target: >= 100x), both for the plain-Python naive port and for the
   naive fit on the project's compiled kernel;
3. the largest difference in final normalised RMSE between the two ways (target: <= 1e-6);
4. the grid through an external dask.distributed scheduler with 2 local worker processes
   (``--scheduler ADDRESS``), configurations batched per task, against ``--jobs 2`` on the same
   cores (target: within 1.3x); the same with one configuration per task (``batch=1``), the way
   tasks were sent before batching, for reference.

Data: the first bundled run in ``data/runs/`` with a characterisation CSV, else a log made
from the published model (``softact.protocols.seed000.published_model_log``). The machine's load
average is printed with every figure, since the grid runs on shared cores.

Usage: ``.venv/bin/python bench/grid_search.py [--repeats 3] [--quick] [--no-dask]``
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import tempfile
from pathlib import Path

from softact import paths
from softact.identify import FitData, GridSpec, MPIConfig, fit_mpi, fit_mpi_reference, grid_search
from softact.protocols.seed000 import characterisation_csv
from softact.identify.preprocess import preprocess, read_log

#: the naive fits: a spread over the grid, from tiny to the published configuration
NAIVE_CONFIGS = [(1, 0), (3, 2), (5, 5), (8, 4), (10, 10), (12, 6), (16, 16), (20, 10),
                 (24, 20), (28, 30)]
QUICK_CONFIGS = [(1, 0), (2, 1), (3, 2), (4, 2), (4, 4), (5, 3), (6, 2), (6, 6), (8, 4),
                 (8, 8)]


def _load() -> str:
    return "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="grid runs (default 3)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--quick", action="store_true",
                        help="one grid run, naive fits on small configurations only")
    parser.add_argument("--no-dask", action="store_true", help="skip the dask comparison")
    args = parser.parse_args()
    repeats = 1 if args.quick else args.repeats

    path, origin = characterisation_csv(folder=paths.build_dir() / "bench", seed=0)
    prep = preprocess(read_log(path))
    data = FitData.from_prepared(prep)
    raw = FitData.from_prepared(prep, compress_rows=False)
    print(f"data: {path} ({origin})")
    print(f"rows: {raw.x.size} preprocessed samples -> {data.x.size} compressed rows "
          f"({raw.x.size / data.x.size:.1f}x); machine: {os.cpu_count()} cores")

    spec = GridSpec()
    walls, cpus, result = [], [], None
    for k in range(repeats):
        before = _load()
        cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        with tempfile.TemporaryDirectory() as out:
            result = grid_search(data, spec, Path(out), jobs=args.jobs, progress=False)
        cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)  # the workers, reaped at shutdown
        cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
        walls.append(result.time_s)
        cpus.append(cpu)
        print(f"grid run {k + 1}: {spec.n_fits} fits in {result.time_s:.1f} s on "
              f"{result.workers}, workers' CPU {cpu:.1f} s ({before} before, {_load()} after)",
              flush=True)
    table = result.table
    wall = statistics.median(walls)
    print(f"grid: best {result.best.fit_id}, RMSE {result.best.rmse:.4f} mm; "
          f"{int(table.candidate.sum())} candidates, "
          f"{int((table.status != 'converged').sum())} not converged")

    configs = QUICK_CONFIGS if args.quick else NAIVE_CONFIGS
    print(f"\nnaive vs fast on {len(configs)} configurations (convex start), {_load()}")
    print(f"{'n_p':>4} {'n_d':>4} {'fast ms':>9} {'numba-naive s':>14} {'python-naive s':>15} "
          f"{'ratio numba':>12} {'ratio python':>13} {'|dRMSE_n|':>10}")
    ratios_py, ratios_nb, diffs, fast_times = [], [], [], []
    for n_p, n_d in configs:
        cfg = MPIConfig(n_p=n_p, n_d=n_d, start="convex")
        fast_runs = [fit_mpi(data, cfg) for _ in range(5)]
        fast = statistics.median(f.time_s for f in fast_runs)
        nb_runs = [fit_mpi_reference(raw, cfg, kernel="numba") for _ in range(3)]
        nb = statistics.median(f.time_s for f in nb_runs)
        py_fit = fit_mpi_reference(raw, cfg, kernel="python")
        diff = max(abs(fast_runs[0].rmse_n - nb_runs[0].rmse_n),
                   abs(fast_runs[0].rmse_n - py_fit.rmse_n))
        ratios_nb.append(nb / fast)
        ratios_py.append(py_fit.time_s / fast)
        diffs.append(diff)
        fast_times.append(fast)
        print(f"{n_p:>4} {n_d:>4} {fast * 1e3:>9.2f} {nb:>14.3f} {py_fit.time_s:>15.2f} "
              f"{nb / fast:>11.0f}x {py_fit.time_s / fast:>12.0f}x {diff:>10.1e}", flush=True)

    print(f"\n{_load()}")
    print(f"1. full grid wall time, {args.jobs} workers: median {wall:.1f} s of {repeats} runs "
          f"({', '.join(f'{w:.1f}' for w in walls)}); target <= 60 s: "
          f"{'met' if wall <= 60 else 'NOT met'}")
    cpu = statistics.median(cpus)
    print(f"   ({wall / spec.n_fits * 1e3:.1f} ms of wall time per fit; the workers used "
          f"{cpu:.1f} s of CPU (median), {cpu / args.jobs:.1f} s each: the wall time on "
          f"{args.jobs} otherwise idle cores)")
    print(f"2. per-fit time ratio, naive plain-Python port / fast: median "
          f"{statistics.median(ratios_py):.0f}x, smallest {min(ratios_py):.0f}x; target >= 100x: "
          f"{'met' if min(ratios_py) >= 100 else 'NOT met'}")
    print(f"   naive on the compiled kernel / fast: median {statistics.median(ratios_nb):.0f}x, "
          f"smallest {min(ratios_nb):.0f}x (compression and the analytic Jacobian alone)")
    print(f"3. largest |RMSE_n(naive) - RMSE_n(fast)|: {max(diffs):.1e}; target <= 1e-6: "
          f"{'met' if max(diffs) <= 1e-6 else 'NOT met'}")
    if not args.no_dask:
        dask_vs_processes(data, spec, repeats, args.jobs)
    return 0


def dask_vs_processes(data, spec, repeats: int, jobs: int) -> None:
    """Figure 4: an external scheduler with 2 local workers against ``--jobs 2``, the runs
    interleaved so that a change of the machine's load hits both alike."""
    from distributed import LocalCluster

    runs = {"processes": [], "batched": [], "single": []}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        for k in range(repeats):
            for name, kw in (("processes", {"jobs": jobs}), ("batched", {"scheduler": address}),
                             ("single", {"scheduler": address, "batch": 1})):
                with tempfile.TemporaryDirectory() as out:
                    res = grid_search(data, spec, Path(out), progress=False, **kw)
                runs[name].append(res.time_s)
                print(f"run {k + 1}, {name}: {res.time_s:.1f} s on {res.workers} ({_load()})",
                      flush=True)
    pool, b, s = (statistics.median(runs[n]) for n in ("processes", "batched", "single"))
    print(f"4. external scheduler, 2 local workers, configurations batched per task: median "
          f"{b:.1f} s against {pool:.1f} s with --jobs {jobs} ({b / pool:.2f}x); target <= 1.3x: "
          f"{'met' if b <= 1.3 * pool else 'NOT met'}")
    print(f"   one configuration per task: {s:.1f} s ({s / pool:.2f}x)")


if __name__ == "__main__":
    raise SystemExit(main())
