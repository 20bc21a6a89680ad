"""Operator benchmarks: play bank throughput and the MPI bisection inverse.

Run: ``.venv/bin/python bench/operators.py``. Prints medians over repeated runs and the ratio to a
baseline measured in the same run (a plain-numpy loop), with the targets of the core issue.
"""

from __future__ import annotations


import numpy as np

from softact import hysteresis as ops
from softact import paper
from _timing import median_time


def numpy_play_bank(x: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Baseline: a Python loop over samples, numpy across the thresholds."""
    out = np.empty((x.size, r.size))
    s = np.zeros(r.size)
    for k, xk in enumerate(x):
        s = np.minimum(np.maximum(s, xk - r), xk + r)
        out[k] = s
    return out


def numpy_mpi_inverse(targets, m, eps):
    """Baseline: the same bisection with numpy evaluations in a Python loop."""
    s = np.zeros(m.n_p)
    xs = np.empty(targets.size)
    def f(x, s):
        z = float(np.dot(m.w, np.minimum(np.maximum(s, x - m.r), x + m.r)))
        return z + float(ops.dead_zone([z], m.d)[0] @ m.v)
    for k, t in enumerate(targets):
        a, b = 0.0, 1.0
        fa, fb = f(a, s) - t, f(b, s) - t
        if abs(fa) < eps or fa > 0:
            x = a
        elif abs(fb) < eps or fb < 0:
            x = b
        else:
            for _ in range(64):
                x = 0.5 * (a + b)
                fm = f(x, s) - t
                if abs(fm) < eps:
                    break
                a, b = (x, b) if fm < 0 else (a, x)
        xs[k] = x
        s = np.minimum(np.maximum(s, x - m.r), x + m.r)
    return xs


def main() -> None:
    rng = np.random.default_rng(0)
    n, m_ops = 100_000, 28
    x = np.clip(np.cumsum(rng.normal(0, 0.02, n)), 0, 1)
    r = paper.hbma_mpi().r
    assert r.size == m_ops
    t_fast = median_time(lambda: ops.play_bank(x, r), repeats=21)
    t_base = median_time(lambda: numpy_play_bank(x, r), repeats=3)
    np.testing.assert_allclose(ops.play_bank(x, r)[0], numpy_play_bank(x, r))
    ns = t_fast / (n * m_ops) * 1e9
    print(f"play bank {m_ops} x {n:,}: {ns:.3f} ns per operator-sample (target <= 1.0); "
          f"numpy loop {t_base / (n * m_ops) * 1e9:.1f} ns; speed-up {t_base / t_fast:.0f}x "
          f"(target >= 100x)")

    model = paper.hbma_mpi()
    targets = rng.uniform(0.0, 1.0, 10_000)
    eps = 0.05 / model.scaling.y_span
    call = lambda: ops.mpi_inverse(targets, model.r, model.w, model.d, model.v, eps=eps,
                                     max_iter=64)
    t_inv = median_time(call, repeats=21)
    res = call()
    sub = targets[:1000]
    t_inv_base = median_time(lambda: numpy_mpi_inverse(sub, model, eps), repeats=3) * 10
    np.testing.assert_allclose(numpy_mpi_inverse(sub, model, eps), res.x[:1000])
    print(f"MPI bisection inverse (28 play + 30 dead-zone), 10,000 random targets: "
          f"{targets.size / t_inv:,.0f} commands/s (target >= 500,000); numpy loop "
          f"{targets.size / t_inv_base:,.0f} commands/s; speed-up {t_inv_base / t_inv:.0f}x; "
          f"iterations median {np.median(res.iterations):.0f}, max {res.iterations.max()}")


if __name__ == "__main__":
    main()
