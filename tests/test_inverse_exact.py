"""The exact MPI inverse and the invertibility report, against brute-force dense sampling, the
analytic PI inverse and the bisection."""

import numpy as np
import pytest

from softact import hysteresis as ops
from softact import paper

PUB = paper.hbma_mpi()
P = (PUB.r, PUB.w, PUB.d, PUB.v)
GRID = np.linspace(0.0, 1.0, 4001)


def random_model(rng, n_p=8, n_d=6, negative_d=False):
    r = np.concatenate([[0.0], np.sort(rng.uniform(0, 0.9, n_p - 1))])
    w = rng.normal(0.3, 0.5, n_p)
    lo_d = -0.5 if negative_d else 0.01
    d = np.sort(np.concatenate([[0.0], rng.uniform(lo_d, 0.9, n_d - 1)]))
    v = rng.normal(0.0, 0.4, n_d)
    return r, w, d, v


def static_map(s, r, w, d, v, x=GRID):
    """y(x) from state s for every trial input x, by plain numpy (no kernel of the inverse)."""
    play = np.clip(s[None, :], x[:, None] - r[None, :], x[:, None] + r[None, :])
    z = play @ w
    return z + ops.dead_zone(z, d) @ v


def targets_with_reversals(rng, n=10_000):
    """Random jumps (some out of reach), a noisy slow sine and seed 000's staircase."""
    jumps = rng.uniform(-0.05, 1.05, n // 2)
    sine = 0.5 + 0.42 * np.sin(np.linspace(0, 30 * np.pi, n // 2 - 70)) + rng.normal(0, 0.01, n // 2 - 70)
    steps = PUB.scaling.y_to_n(np.concatenate([np.arange(3.5, 20.6, 1.0), np.arange(19.5, 3.4, -1.0)]))
    return np.concatenate([steps, jumps, steps, sine])


def replay_states(x, r):
    """Play states before each command: the demagnetised state, then after every command."""
    out, s = [np.zeros(r.size)], np.zeros(r.size)
    for xk in x[:-1]:
        s = np.clip(s, xk - r, xk + r)
        out.append(s)
    return out


# ------------------------------------------------------------------ exact inverse
def test_exact_meets_every_reachable_target_on_10000_targets_with_reversals():
    rng = np.random.default_rng(0)
    t = targets_with_reversals(rng)
    assert t.size == 10_000
    res = ops.mpi_inverse_exact(t, *P, count_roots=True)
    y, s_end = ops.mpi(res.x, *P)                       # the model driven by the commands
    np.testing.assert_array_equal(s_end, res.state)
    assert np.abs(y - res.y).max() < 1e-12
    ok = res.reachable
    assert ok.sum() > 9000 and (~ok).sum() > 100
    assert np.abs(y - t)[ok].max() <= 1e-9
    assert (res.n_roots[ok] >= 1).all() and (res.n_roots[~ok] == 0).all()
    assert (res.n_roots > 1).sum() > 10
    # every unreachable target lies outside what the state can reach, and the clamped command
    # gives the nearest reachable output (dense sampling can only do worse)
    states = replay_states(res.x, PUB.r)
    for k in np.flatnonzero(~ok):
        ym = static_map(states[k], *P)
        assert not ym.min() - 1e-12 <= t[k] <= ym.max() + 1e-12
        assert abs(res.y[k] - t[k]) <= np.abs(ym - t[k]).min() + 1e-12


def test_exact_takes_the_nearest_root_on_the_branch_the_target_travels():
    rng = np.random.default_rng(1)
    t = targets_with_reversals(rng)
    res = ops.mpi_inverse_exact(t, *P)
    states = replay_states(res.x, PUB.r)
    x_prev = np.concatenate([[0.0], res.x[:-1]])
    checked = 0
    for k in range(0, t.size, 13):
        if not res.reachable[k]:
            continue
        ym = static_map(states[k], *P)
        f = ym - t[k]
        roots = GRID[np.flatnonzero(np.sign(f[:-1]) != np.sign(f[1:]))]
        y0 = static_map(states[k], *P, x=np.array([x_prev[k]]))[0]
        side = roots[(roots - x_prev[k]) * np.sign(t[k] - y0) >= -GRID[1]]
        pool = side if side.size else roots
        expect = pool[np.argmin(np.abs(pool - x_prev[k]))]
        assert res.x[k] == pytest.approx(expect, abs=2 * GRID[1]), k
        checked += 1
    assert checked > 600


@pytest.mark.parametrize("seed", range(6))
def test_exact_on_random_models(seed):
    rng = np.random.default_rng(100 + seed)
    r, w, d, v = random_model(rng, n_p=10, n_d=8, negative_d=seed % 2 == 1)
    t = rng.uniform(-0.5, 1.0, 600)
    res = ops.mpi_inverse_exact(t, r, w, d, v, count_roots=True)
    y, _ = ops.mpi(res.x, r, w, d, v)
    assert np.abs(y - t)[res.reachable].max(initial=0.0) <= 1e-9
    states = replay_states(res.x, r)
    for k in range(0, t.size, 5):
        ym = static_map(states[k], r, w, d, v)
        if res.reachable[k]:
            f = ym - t[k]
            dense = int((np.sign(f[:-1]) != np.sign(f[1:])).sum())
            assert res.n_roots[k] >= dense          # close roots may merge on the grid
        else:
            assert not ym.min() - 1e-12 <= t[k] <= ym.max() + 1e-12


def test_exact_equals_the_analytic_pi_inverse_on_a_monotone_model():
    """Kuhnen's inverse (positive cumulative weights): one root per target, so both agree."""
    rng = np.random.default_rng(3)
    r = np.array([0.0, 0.1, 0.25, 0.4])
    w = np.array([0.4, 0.3, 0.2, 0.1])
    x_true = np.clip(np.cumsum(rng.normal(0, 0.05, 500)), 0, 1)
    z, _ = ops.pi(x_true, r, w)
    res = ops.mpi_inverse_exact(z, r, w, count_roots=True)
    x_ref, _ = ops.pi(z, *ops.pi_inverse_params(r, w))
    np.testing.assert_allclose(res.x, x_ref, atol=1e-12)
    assert res.reachable.all() and (res.n_roots[np.diff(x_true, prepend=-1) != 0] == 1).all()


def test_exact_trial_evaluations_leave_the_state_unchanged():
    rng = np.random.default_rng(4)
    r, w, d, v = random_model(rng)
    s0 = np.clip(rng.uniform(-0.2, 0.2, r.size), 0.3 - r, 0.3 + r)   # consistent with x = 0.3
    s0[0] = 0.3
    copy = s0.copy()
    res = ops.mpi_inverse_exact(rng.uniform(0, 1, 300), r, w, d, v, state=s0, count_roots=True)
    np.testing.assert_array_equal(s0, copy)
    _, s_replay = ops.play_bank(res.x, r, s0)
    np.testing.assert_array_equal(res.state, s_replay)
    y, _ = ops.mpi(res.x, r, w, d, v, s0)
    assert np.abs(y - res.y).max() < 1e-12


@pytest.mark.parametrize("seed", range(4))
def test_exact_from_a_state_whose_plays_start_out_of_order(seed):
    """A state the model cannot reach from rest (plays far apart for close thresholds): the
    inverse sorts the plays by where they start to move, and meets every target the dense
    static map from each state reaches, and no other."""
    rng = np.random.default_rng(40 + seed)
    r, w, d, v = random_model(rng, n_p=10, n_d=8, negative_d=seed % 2 == 1)
    s0 = np.clip(rng.uniform(-0.3, 0.3, r.size), 0.4 - r, 0.4 + r)   # consistent with x = 0.4
    s0[0] = 0.4
    assert (np.abs(np.diff(s0)) > np.diff(r)).any()         # not in index order
    y_any, _ = ops.mpi(rng.uniform(0, 1, 400), r, w, d, v, s0)     # outputs the model gives
    t = y_any + rng.normal(0, 0.05 * np.ptp(y_any), y_any.size)     # some out of reach
    res = ops.mpi_inverse_exact(t, r, w, d, v, state=s0, x_prev=0.4, count_roots=True)
    y, _ = ops.mpi(res.x, r, w, d, v, s0)
    assert 100 < res.reachable.sum() < t.size
    assert np.abs(y - t)[res.reachable].max() <= 1e-9
    s = s0.copy()
    for k in range(t.size):                  # the state before each command
        if k % 2 == 0:
            ym = static_map(s, r, w, d, v)
            if res.reachable[k]:
                f = ym - t[k]
                assert res.n_roots[k] >= int((np.sign(f[:-1]) != np.sign(f[1:])).sum())
            else:
                assert not ym.min() - 1e-12 <= t[k] <= ym.max() + 1e-12
        s = np.clip(s, res.x[k] - r, res.x[k] + r)


def test_exact_continues_from_a_previous_call():
    rng = np.random.default_rng(5)
    t = rng.uniform(0.1, 0.9, 400)
    whole = ops.mpi_inverse_exact(t, *P)
    first = ops.mpi_inverse_exact(t[:150], *P)
    rest = ops.mpi_inverse_exact(t[150:], *P, state=first.state, x_prev=first.x[-1])
    np.testing.assert_array_equal(np.concatenate([first.x, rest.x]), whole.x)


def test_roots_are_every_root():
    s = np.clip(np.zeros(PUB.n_p), 0.96 - PUB.r, 0.96 + PUB.r)
    s = np.clip(s, 0.0 - PUB.r, 0.0 + PUB.r)                     # 0 -> 0.96 -> 0
    roots = ops.mpi_roots(0.758, *P, state=s)
    assert roots.size == 3 and (np.diff(roots) > 0).all()
    for x in roots:
        assert static_map(s, *P, x=np.array([x]))[0] == pytest.approx(0.758, abs=1e-12)
    f = static_map(s, *P) - 0.758
    dense = GRID[np.flatnonzero(np.sign(f[:-1]) != np.sign(f[1:]))]
    np.testing.assert_allclose(roots, dense, atol=GRID[1])


@pytest.mark.parametrize("kwargs, match", [
    ({"state": np.eye(28)[0] * 0.5}, "no input is consistent"),
    ({"x_prev": 0.7}, "x_prev"),
    ({"lo": 1.0, "hi": 0.0}, "lo, hi"),
])
def test_exact_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ops.mpi_inverse_exact([0.5], *P, **kwargs)


# ------------------------------------------------------------------ invertibility report
@pytest.fixture(scope="module")
def report():
    return PUB.invertibility(eps=0.05, max_iter=64)


def dense_depth(s, x0, up, r, w, d, v, n=20001):
    """Deepest dip of one branch by dense sampling with the forward model."""
    x = np.linspace(x0, 1.0 if up else 0.0, n)
    y, _ = ops.mpi(x, r, w, d, v, s)
    return float(((np.maximum.accumulate(y) - y) if up else (y - np.minimum.accumulate(y))).max())


def state_after(history, r, w, d, v):
    x = np.concatenate([[0.0], *(np.linspace(a, b, 50) for a, b in
                                 zip((0.0, *history[:-1]), history))]) if history else [0.0]
    _, s = ops.mpi(x, r, w, d, v)
    return s, (history[-1] if history else 0.0)


def test_report_finds_the_published_models_deepest_dip(report):
    dip = report.deepest
    assert dip.depth >= 0.0201 and dip.direction == "inflation"
    assert dip.history == pytest.approx((0.96, 0.0), abs=0.015)        # 0 -> 0.192 bar -> 0
    assert PUB.scaling.x_from_n(dip.x_deepest) == pytest.approx(0.176, abs=0.001)
    assert dip.depth * PUB.scaling.y_span == pytest.approx(0.45, abs=0.01)
    s, x0 = state_after(dip.history, *P)
    assert dense_depth(s, x0, True, *P) == pytest.approx(dip.depth, abs=1e-6)
    text = report.summary("bar", "mm")
    assert "deepest dip 0.0201" in text and "inflating after 0 -> 0.192 -> 0 bar" in text
    # the dead-zone dip shows on initial loading too (x = 0.140-0.218), not only on deflation
    first = [dp for dp in report.dips if dp.history == ()]
    assert first and first[0].depth == pytest.approx(0.0133, abs=1e-4)


def brute_force_third_order(r, w, d, v, n, seed):
    rng = np.random.default_rng(seed)
    best = 0.0
    for _ in range(n):
        p = rng.uniform(0, 1)
        q = rng.uniform(0, p)
        u = rng.uniform(q, 1)
        s, x0 = state_after((p, q, u), r, w, d, v)
        best = max(best, dense_depth(s, x0, True, r, w, d, v, 3001),
                   dense_depth(s, x0, False, r, w, d, v, 3001))
    return best


def test_report_is_at_least_as_deep_as_a_brute_force_third_order_search(report):
    assert report.max_depth >= brute_force_third_order(*P, n=400, seed=7) - 1e-12


@pytest.mark.parametrize("seed", range(3))
def test_report_beats_brute_force_on_random_models(seed):
    rng = np.random.default_rng(200 + seed)
    r, w, d, v = random_model(rng, n_p=10, n_d=8)
    rep = ops.invertibility(r, w, d, v, tol=0.0022, max_iter=64, n_grid=30, n_random=300)
    assert rep.max_depth >= brute_force_third_order(r, w, d, v, n=150, seed=seed) - 1e-12


def test_report_multiple_roots_and_reach(report):
    assert report.max_roots >= 3 and report.multi_root_states > 0.5 * report.n_states
    band = report.root_bands[0]
    s, x0 = state_after(band.history, *P)
    mid = 0.5 * (band.y_low + band.y_high)
    assert ops.mpi_roots(mid, *P, state=s, x_prev=x0).size >= 2
    demag, top, cycle = report.reach[:3]
    assert demag.floor == pytest.approx(0.0) and cycle.history == (1.0, 0.0)
    # after a full inflation the 3.5 mm target of the full-inflation run is out of reach
    assert PUB.scaling.y_from_n(cycle.floor) > 3.5 + 0.4
    s, x0 = state_after(cycle.history, *P)
    ym = static_map(s, *P)
    assert 0 <= ym.min() - cycle.floor < 1e-4          # the grid can only miss the minimum


def test_report_sweeps_exact_never_reverses_where_bisection_does(report):
    by = {(sw.name, sw.method): sw for sw in report.sweeps}
    for name in ("rising from the demagnetised state", "falling from the top"):
        exact, bis = by[name, "exact"], by[name, "bisection"]
        assert exact.reversals == 0 and exact.backward == 0 and exact.unmet == exact.clamped == 0
        assert bis.reversals > 100
        assert exact.n_targets == bis.n_targets > 1500
        assert exact.max_backward == 0.0 and bis.max_backward > 0.02   # root jumps, not jitter
    # recomputed without the report: the exact command sequence is monotone on the sweep
    y, _ = ops.mpi(GRID, *P)
    t = np.arange(y[0] + 5e-4, y.max(), 5e-4)
    x_exact = ops.mpi_inverse_exact(t, *P).x
    x_bis = ops.mpi_inverse(t, *P, eps=0.05 / 22.4, max_iter=64).x
    assert (np.diff(x_exact) >= 0).all() and (np.diff(x_bis) < 0).sum() > 100


def test_report_on_monotone_and_analytic_models():
    rep = ops.invertibility([0.0, 0.2, 0.5], [0.5, 0.3, 0.2], [0.0, 0.4], [0.1, 0.5], tol=0.0022,
                            max_iter=64, n_grid=10, n_random=20)
    assert rep.monotone and rep.max_roots == 1 and rep.deepest is None
    # the exact command is monotone; the bisection's jitters within its tolerance band only
    for sw in rep.sweeps:
        assert sw.reversals == 0 if sw.method == "exact" else sw.max_backward < 0.01
    # PI with W_2 = 1 - 1.5 < 0 over a travel of 2 (0.5 - 0.3) after a full reversal: the
    # output runs back by 0.5 * 0.4 = 0.2 (on initial loading only by 0.5 * 0.2)
    rep = ops.invertibility([0.0, 0.3, 0.5], [1.0, -1.5, 1.5], tol=0.0022, max_iter=64, n_grid=10,
                            n_random=50)
    assert rep.max_depth == pytest.approx(0.2, abs=1e-9)
    assert [dp.depth for dp in rep.dips if dp.history == ()] == [pytest.approx(0.1)]
    assert "negative cumulative play weight at k = [2]" in rep.summary()
