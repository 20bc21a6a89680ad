"""Shared timing helper of the benchmarks (run as scripts from bench/)."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def median_time(fn: Callable[[], object], repeats: int, warmup: bool = True) -> float:
    """Median wall time (s) of ``repeats`` calls of ``fn``, after one untimed warm-up call
    (numba compilation, caches) unless ``warmup`` is False."""
    if warmup:
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))
