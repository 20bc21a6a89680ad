"""The exact moment sums of softact.identify.moments against a plain row-by-row computation.

The reference here is independent of the library: play operators, dead-zones, the MPI output and
its Jacobian written out in numpy, sample by sample. The inputs are of every shape the pieces
must cope with: noisy modulated sines (dips below the running extremum), staircases with noisy
dwells, random walks, a Bouc-Wen-like oscillation, inputs outside [0, 1], a history that leaves
the operators in a non-demagnetised state, rows weighing nothing, and dead-zone thresholds below,
at and above zero.
"""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from softact.identify import FitData, MPIConfig, fit_mpi, thresholds
from softact.identify.moments import MomentProblem, moment_sums, play_groups


def plain_play_bank(x, r, state=None):
    s = np.zeros(r.size) if state is None else np.array(state, dtype=float)
    out = np.empty((x.size, r.size))
    for k, xk in enumerate(x):
        s = np.minimum(np.maximum(s, xk - r), xk + r)
        out[k] = s
    return out, s


def reconstruct(groups):
    """The play bank rebuilt from the pieces, in fit-row order."""
    out = np.empty((groups.n_rows, groups.r.size))
    for pc in range(groups.n_pieces):
        s, e = groups.start[groups.first[pc]], groups.start[groups.first[pc + 1]]
        phi = np.column_stack([np.ones(e - s), groups.xc[s:e], groups.uc[s:e]])
        out[groups.order[s:e]] = phi @ groups.Q[pc].T
    return out


def plain_sums(P, t, weight, d, w, v):
    """F, J^T f and J^T J of the rows omega_k (y_k - t_k), computed sample by sample."""
    z = P @ w
    S = np.empty((z.size, d.size))
    D = np.empty((z.size, d.size))
    for j, dj in enumerate(d):
        if dj > 0:
            S[:, j], D[:, j] = np.maximum(z - dj, 0.0), z > dj
        elif dj < 0:
            S[:, j], D[:, j] = np.minimum(z - dj, 0.0), z < dj
        else:
            S[:, j], D[:, j] = z, 1.0
    y = z + S @ v
    J = np.hstack([(1.0 + D @ v)[:, None] * P, S]) * weight[:, None]
    f = (y - t) * weight
    return float(f @ f), J.T @ f, J.T @ J


def _inputs(rng):
    n = 6000
    t = np.arange(n) / 1000.0
    am = 0.5 + 0.45 * np.sin(2 * np.pi * t) * (0.6 + 0.4 * np.cos(2 * np.pi * t / 3))
    stairs = np.repeat(rng.uniform(0, 1, n // 200), 200)
    walk = np.cumsum(rng.normal(0, 0.01, n))
    walk = 0.5 + 0.45 * walk / np.abs(walk).max()
    # a Bouc-Wen-like loop: the input of a lightly damped oscillator, overshooting [0, 1]
    osc = 0.5 + 0.6 * np.sin(2 * np.pi * 0.7 * t) * np.exp(-t / 8) + 0.1 * np.sin(2 * np.pi * 3 * t)
    return {"am-sine": am + 0.002 * rng.standard_normal(n),
            "noisy staircase": stairs + 0.003 * rng.standard_normal(n),
            "random walk": walk, "oscillator": osc}


@pytest.mark.parametrize("name", ["am-sine", "noisy staircase", "random walk", "oscillator"])
def test_moment_sums_equal_the_row_sums(name):
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    x = _inputs(rng)[name]
    r = thresholds(14, "power:1.4")
    d = np.array([-0.3, -0.05, 0.0, 0.04, 0.1, 0.25, 0.5, 0.7, 0.9])
    history = np.linspace(0.0, 0.8, 50)  # leaves the operators in a magnetised state
    _, state = plain_play_bank(history, r)
    P, _ = plain_play_bank(x, r, state)
    target = rng.normal(0.5, 0.2, x.size)
    weight = np.where(rng.uniform(size=x.size) < 0.1, 0.0, rng.uniform(0.5, 2.0, x.size))
    groups = play_groups(P, x, target, weight, r)
    assert groups.n_pieces < x.size / 4
    np.testing.assert_allclose(reconstruct(groups), P, rtol=0, atol=1e-13)
    for _ in range(4):
        w, v = rng.normal(0, 0.3, r.size), rng.normal(0, 0.5, d.size)
        F, g, G = moment_sums(groups, d, w, v)
        F0, g0, G0 = plain_sums(P, target, weight, d, w, v)
        assert F == pytest.approx(F0, rel=1e-11)
        np.testing.assert_allclose(g, g0, rtol=0, atol=1e-10 * np.abs(g0).max())
        np.testing.assert_allclose(G, G0, rtol=0, atol=1e-10 * np.abs(G0).max())
        assert moment_sums(groups, d, w, v, need_jac=False) == pytest.approx(F0, rel=1e-11)


def test_compact_rows_carry_the_whole_objective():
    """The n + 1 rows handed to the solver: |f|^2, J^T f and J^T J of data and Tikhonov terms."""
    rng = np.random.default_rng(5)
    x = _inputs(rng)["am-sine"]
    r, d = thresholds(8, "power:1.4"), thresholds(6, "power:1.25")
    P, _ = plain_play_bank(x, r)
    target = rng.normal(0.5, 0.2, x.size)
    problem = MomentProblem(play_groups(P, x, target, np.ones(x.size), r), d, 1e-3, 2e-3)
    theta = rng.normal(0, 0.3, r.size + d.size)
    f, J = problem.fun(theta), problem.jac(theta)
    F0, g0, G0 = plain_sums(P, target, np.ones(x.size), d, theta[:8], theta[8:])
    reg = np.concatenate([np.full(8, 1e-3), np.full(6, 2e-3)])
    assert f @ f == pytest.approx(F0 + reg @ theta**2, rel=1e-11)
    np.testing.assert_allclose(J.T @ f, g0 + reg * theta, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(J.T @ J, G0 + np.diag(reg), rtol=1e-8, atol=1e-8)


def test_moments_reach_the_raw_row_optimum():
    """A fit summed from moments ends where the row-by-row fit ends (same steps, same tests)."""
    rng = np.random.default_rng(8)
    x = _inputs(rng)["am-sine"]
    truth = MPIConfig(n_p=10, n_d=8)
    P, _ = plain_play_bank(x, truth.play_thresholds())
    z = P @ rng.uniform(0.02, 0.15, 10)
    y = z + 0.3 * np.maximum(z - 0.3, 0) + 0.01 * rng.standard_normal(x.size)
    data = FitData.from_arrays(x, y, compress_rows=False)
    for start in ("convex", "random", "continuation"):
        cfg = MPIConfig(n_p=10, n_d=8, start=start, seed=3)
        rows, moments = fit_mpi(data, cfg, method="rows"), fit_mpi(data, cfg, method="moments")
        assert moments.method == "moments" and rows.method == "rows"
        assert moments.rmse == pytest.approx(rows.rmse, rel=1e-9)
        assert moments.nfev == rows.nfev and moments.status == rows.status
        np.testing.assert_allclose(moments.model.w, rows.model.w, rtol=1e-6, atol=1e-7)
