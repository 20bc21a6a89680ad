"""Operators against slow plain-Python references, and the properties users rely on."""

import numpy as np
import pytest

from softact import hysteresis as ops
from softact import paper
from softact.protocols.seed000 import SETUP


# ------------------------------------------------------------------ plain-Python references
def ref_play(x, r, y0=0.0):
    out, prev = [], y0
    for xk in x:
        prev = max(xk - r, min(xk + r, prev))  # seed 000 Eq. 4, literally
        out.append(prev)
    return np.array(out), prev


def ref_pi_inverse(z, r, w, state=None):
    """Kuhnen's inverse run as the PI model of :func:`pi_inverse_params`, with the forward
    model's final play states."""
    r_inv, w_inv, s_inv = ops.pi_inverse_params(r, w, state)
    x, _ = ops.pi(z, r_inv, w_inv, s_inv)
    _, s = ops.play_bank(x, r, state)
    return x, s


def ref_dead_zone(z, d):
    if d > 0:
        return max(z - d, 0.0)
    if d < 0:
        return min(z - d, 0.0)
    return z


def ref_mpi(x, r, w, d, v, state=None):
    state = list(np.zeros(len(r)) if state is None else state)
    out = []
    for xk in x:
        z = 0.0
        for i in range(len(r)):
            state[i] = max(xk - r[i], min(xk + r[i], state[i]))
            z += w[i] * state[i]
        out.append(z + sum(v[j] * ref_dead_zone(z, d[j]) for j in range(len(d))))
    return np.array(out), np.array(state)


def random_model(rng, n_p=8, n_d=6, positive=False):
    """Thresholds 0 = r_1 < r_2 ... and sorted dead-zone thresholds: 0, about a third of them
    negative (the mirrored operators ``min(z - d, 0)``), the rest positive."""
    r = np.concatenate([[0.0], np.sort(rng.uniform(0, 0.9, n_p - 1))])
    w = rng.uniform(0.05, 1.0, n_p) if positive else rng.normal(0.3, 0.5, n_p)
    n_neg = (n_d - 1) // 3
    d = np.sort(np.concatenate([[0.0], rng.uniform(-0.5, -0.01, n_neg),
                                rng.uniform(0.01, 0.9, n_d - 1 - n_neg)]))
    v = rng.normal(0.0, 0.3, n_d)
    return r, w, d, v


def random_walk(rng, n=400):
    return np.clip(np.cumsum(rng.normal(0, 0.05, n)), 0, 1)


# ------------------------------------------------------------------ agreement with references
@pytest.mark.parametrize("seed", range(5))
def test_play_bank_matches_reference(seed):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 2, 300)
    r = np.sort(rng.uniform(0, 1, 7))
    s0 = rng.uniform(-0.5, 0.5, 7)
    out, s = ops.play_bank(x, r, s0)
    for i in range(r.size):
        ref, ref_s = ref_play(x, r[i], s0[i])
        np.testing.assert_allclose(out[:, i], ref, rtol=0, atol=1e-15)
        assert s[i] == pytest.approx(ref_s, abs=1e-15)


def test_play_single_and_eq8_form_agree():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 1, 200)
    y, _ = ops.play(x, 0.1, 0.3)
    prev, eq8 = 0.3, []
    for xk in x:  # seed 000 Eq. 8 (min of max) is the same clamp as Eq. 4
        prev = min(max(xk - 0.1, prev), xk + 0.1)
        eq8.append(prev)
    np.testing.assert_array_equal(y, eq8)


@pytest.mark.parametrize("seed", range(5))
def test_mpi_matches_reference(seed):
    rng = np.random.default_rng(seed)
    r, w, d, v = random_model(rng)
    x = np.concatenate([random_walk(rng), rng.uniform(-1.5, 2.5, 200)])  # z of both signs
    s0 = rng.uniform(0, 0.5, r.size)
    y, s = ops.mpi(x, r, w, d, v, s0)
    y_ref, s_ref = ref_mpi(x, r, w, d, v, s0)
    np.testing.assert_allclose(y, y_ref, atol=1e-13)
    np.testing.assert_allclose(s, s_ref, atol=1e-15)
    # both kinds of dead-zone operator were active and inactive along the way
    z = ops.play_bank(x, r, s0)[0] @ w
    crossed = [dj for dj in d if (z < dj).any() and (z > dj).any()]
    assert min(crossed) < 0 < max(crossed)


def test_dead_zone_reference_and_identity_at_zero():
    z = np.linspace(-1, 1, 41)
    d = np.array([-0.4, 0.0, 0.3])
    out = ops.dead_zone(z, d)
    ref = np.array([[ref_dead_zone(zk, dj) for dj in d] for zk in z])
    np.testing.assert_array_equal(out, ref)
    np.testing.assert_array_equal(out[:, 1], z)  # threshold 0 is the identity, negatives included


def test_step_by_step_equals_series():
    rng = np.random.default_rng(3)
    r, w, d, v = random_model(rng)
    x = random_walk(rng, 100)
    y, s_end = ops.mpi(x, r, w, d, v)
    s = np.zeros(r.size)
    for k, xk in enumerate(x):
        s_in, s_copy = s, s.copy()
        yk, s = ops.mpi_step(xk, s_in, r, w, d, v)
        assert yk == pytest.approx(y[k], abs=1e-14)
        np.testing.assert_array_equal(s_in, s_copy)  # the state passed in is not modified
    np.testing.assert_allclose(s, s_end, atol=0)


def test_series_continues_from_final_state():
    rng = np.random.default_rng(4)
    r, w, d, v = random_model(rng)
    x = random_walk(rng, 200)
    y_all, _ = ops.mpi(x, r, w, d, v)
    y1, s1 = ops.mpi(x[:80], r, w, d, v)
    y2, _ = ops.mpi(x[80:], r, w, d, v, s1)
    np.testing.assert_array_equal(np.concatenate([y1, y2]), y_all)


# ------------------------------------------------------------------ properties
def test_play_output_within_band():
    rng = np.random.default_rng(5)
    x = rng.uniform(-2, 2, 1000)
    r = np.array([0.0, 0.1, 0.5, 1.0])
    out, _ = ops.play_bank(x, r, rng.uniform(-3, 3, 4))
    assert np.all(out >= x[:, None] - r - 1e-15) and np.all(out <= x[:, None] + r + 1e-15)


def test_rate_independence():
    """Resampling the input between turning points leaves the output at the turning points."""
    rng = np.random.default_rng(6)
    r, w, d, v = random_model(rng)
    turns = np.array([0.0, 0.8, 0.2, 0.6, 0.1, 1.0, 0.3, 0.5])
    coarse = turns
    fine = np.concatenate([np.linspace(a, b, rng.integers(3, 40), endpoint=False)
                           for a, b in zip(turns[:-1], turns[1:])] + [turns[-1:]])
    y_c, _ = ops.mpi(coarse, r, w, d, v)
    y_f, _ = ops.mpi(fine, r, w, d, v)
    idx, pos = [], 0
    for t in turns:  # first occurrence at or after the previous turn
        j = pos + int(np.flatnonzero(np.isclose(fine[pos:], t))[0])
        idx.append(j)
        pos = j
    assert len(idx) == turns.size and fine.size > 3 * turns.size
    np.testing.assert_allclose(y_f[idx], y_c, atol=1e-12)


# ------------------------------------------------------------------ PI inverse
@pytest.mark.parametrize("seed", range(6))
def test_pi_inverse_then_forward_returns_target(seed):
    rng = np.random.default_rng(seed)
    r, w, _, _ = random_model(rng, n_p=10, positive=True)
    r = np.unique(r)
    w = w[: r.size]
    s0 = np.zeros(r.size)
    x_true = random_walk(rng, 300)
    z, _ = ops.pi(x_true, r, w, s0)
    x, s = ref_pi_inverse(z, r, w, s0)
    z_back, s_back = ops.pi(x, r, w, s0)
    np.testing.assert_allclose(z_back, z, atol=1e-9)
    np.testing.assert_allclose(x, x_true, atol=1e-9)
    np.testing.assert_allclose(s, s_back, atol=1e-12)


def test_pi_inverse_from_nonzero_state():
    rng = np.random.default_rng(11)
    r = np.array([0.0, 0.1, 0.25, 0.4])
    w = np.array([0.6, 0.3, 0.2, 0.4])
    _, s0 = ops.pi(random_walk(rng, 50), r, w)     # a reachable, non-trivial state
    z_target = np.clip(0.5 + np.cumsum(rng.normal(0, 0.05, 200)), 0.0, 1.5)
    x, _ = ref_pi_inverse(z_target, r, w, s0)
    z, _ = ops.pi(x, r, w, s0)
    np.testing.assert_allclose(z, z_target, atol=1e-9)


def test_seed001_eq7_as_printed_is_not_the_inverse():
    """Eq. 7's second denominator factor sum_{j=2}^{i-1} is empty at i = 2: a division by zero."""
    r, w = np.array([0.0, 0.2, 0.4]), np.array([1.0, 0.5, 0.3])
    printed_denominator_i2 = w[:2].sum() * w[1:1].sum()
    assert printed_denominator_i2 == 0.0
    _, w_inv, _ = ops.pi_inverse_params(r, w)
    assert w_inv[1] == pytest.approx(-w[1] / (w[:2].sum() * w[0]))


@pytest.mark.parametrize("r, w, match", [
    ([0.1, 0.2], [1.0, 1.0], "r\\[0\\] == 0"),
    ([0.0, 0.2], [1.0, -1.5], "not invertible"),
    ([0.0, 0.2, 0.2], [1.0, 0.1, 0.1], "strictly increasing"),
])
def test_pi_inverse_rejects_non_invertible(r, w, match):
    with pytest.raises(ValueError, match=match):
        ops.pi_inverse_params(r, w)


# ------------------------------------------------------------------ polynomial-corrected PI
def test_pcpi_inverse_converges_and_inverts():
    rng = np.random.default_rng(7)
    r = np.array([0.0, 0.1, 0.3])
    w = np.array([0.8, 0.3, 0.2])
    q = np.array([0.1, -0.2, 0.15])  # small correction: loop gain < 1
    x_true = random_walk(rng, 200)
    h, _ = ops.pcpi(x_true, r, w, q)
    res = ops.pcpi_inverse(h, r, w, q, tol=1e-12)
    assert res.converged.all()
    np.testing.assert_allclose(res.x, x_true, atol=1e-9)
    np.testing.assert_allclose(res.residual, 0.0, atol=1e-9)


def test_pcpi_inverse_reports_divergence():
    r, w = np.array([0.0]), np.array([1.0])
    q = np.array([-3.0])  # loop gain 3: the feedback iteration cannot converge
    res = ops.pcpi_inverse([0.5], r, w, q, max_iter=50)
    assert not res.converged[0]
    assert res.iterations[0] == 50


# ------------------------------------------------------------------ MPI bisection inverse
def test_bisection_meets_tolerance_on_invertible_model():
    rng = np.random.default_rng(8)
    r, w, _, _ = random_model(rng, positive=True)
    d = np.array([0.0, 0.3, 0.6])
    v = np.array([0.1, 0.4, -0.3])    # slopes 1.1, 1.5, 1.2: monotone
    report = ops.invertibility(r, w, d, v, tol=1e-4, max_iter=64)
    assert report.monotone
    targets, _ = ops.mpi(random_walk(rng, 2000), r, w, d, v)  # outputs the model can reach
    res = ops.mpi_inverse(targets, r, w, d, v, eps=1e-4, max_iter=64)
    assert res.converged.all()
    assert res.iterations.max() <= 64
    y, _ = ops.mpi(res.x, r, w, d, v)
    assert np.abs(y - targets).max() < 1e-4


def test_bisection_trial_evaluations_leave_state_unchanged():
    """The final state is exactly the one produced by the accepted commands alone."""
    rng = np.random.default_rng(9)
    r, w, d, v = random_model(rng, positive=True)
    s0 = rng.uniform(0, 0.3, r.size)
    s0_copy = s0.copy()
    res = ops.mpi_inverse(rng.uniform(0, 1, 300), r, w, d, v, state=s0, eps=1e-3, max_iter=64)
    np.testing.assert_array_equal(s0, s0_copy)                 # input state untouched
    _, s_replay = ops.play_bank(res.x, r, s0)
    np.testing.assert_array_equal(res.state, s_replay)          # only accepted inputs moved it
    one = ops.mpi_inverse(res.x[:1] * 0 + 0.4, r, w, d, v, state=s0, eps=1e-3, max_iter=64)
    _, s_one = ops.play_bank(one.x, r, s0)
    np.testing.assert_array_equal(one.state, s_one)


def test_bisection_clamps_unreachable_targets():
    r, w = np.array([0.0]), np.array([1.0])
    res = ops.mpi_inverse([2.0, -1.0], r, w, eps=0.0022, max_iter=64)
    assert res.x.tolist() == [1.0, 0.0]
    assert not res.converged.any()


# ------------------------------------------------------------------ invertibility report
def test_invertibility_agrees_with_dense_sampling():
    rng = np.random.default_rng(10)
    r, w, d, v = random_model(rng, n_p=10, n_d=8)
    rep = ops.invertibility(r, w, d, v, tol=0.0022, max_iter=64, n_grid=10, n_random=0)
    x = np.linspace(0, 1, 100001)
    y, _ = ops.mpi(x, r, w, d, v)
    first = max((dip.depth for dip in rep.dips if dip.history == ()), default=0.0)
    assert first == pytest.approx(float(np.max(np.maximum.accumulate(y) - y)), abs=1e-4)


def test_published_model_causes_of_the_dips():
    m = paper.hbma_mpi()
    rep = m.invertibility(eps=0.05, max_iter=64, n_grid=10, n_random=0)
    assert not rep.monotone
    # Table II's cumulative weight is negative for plays 15 and 18
    assert np.flatnonzero(rep.pi_cumulative < 0).tolist() == [14, 17]
    # Table III gives the static dead-zone map a negative slope for z in (0.084, 0.140)
    neg = rep.dz_slopes[rep.dz_slopes[:, 2] < 0]
    assert neg[:, 0].min() == pytest.approx(0.084) and neg[:, 1].max() == pytest.approx(0.140)


def test_published_model_loop():
    m = paper.hbma_mpi()
    st = SETUP.staircase()
    h, _ = m.predict(st.p_bar)
    loop1 = st.loop == 1
    assert h[0] == pytest.approx(3.3)
    assert h[loop1].max() == pytest.approx(25.6, abs=0.1)
    k_peak = int(np.argmax(h[loop1]))
    up, down = h[: k_peak + 1], h[k_peak:int(loop1.sum())]
    p_up, p_down = st.p_bar[: k_peak + 1], st.p_bar[k_peak:int(loop1.sum())]
    mid = 0.1
    assert np.interp(mid, p_down[::-1], down[::-1]) > np.interp(mid, p_up, up) + 2.0  # distinct


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("call, match", [
    (lambda: ops.play_bank([0.0, np.nan], [0.1]), "x: non-finite value nan at index 1"),
    (lambda: ops.play_bank([0.0, np.inf], [0.1]), "index 1"),
    (lambda: ops.play_bank([0.0], [0.2, 0.1]), "sorted ascending"),
    (lambda: ops.play_bank([0.0], [-0.1, 0.1]), ">= 0"),
    (lambda: ops.mpi([0.0], [0.0, 0.1], [1.0]), "w: 1 weights for 2 thresholds"),
    (lambda: ops.mpi([0.0], [0.0], [1.0], [0.0, 0.1], [1.0]), "v: 1 weights for 2"),
    (lambda: ops.play_bank([0.0], [0.1], [0.0, 0.0]), "state: 2 values for 1"),
    (lambda: ops.mpi_inverse([0.5], [0.0], [1.0], eps=0.0, max_iter=64), "eps"),
])
def test_bad_input_raises_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_a_models_read_only_arrays_and_plain_lists_share_one_compiled_kernel():
    """The wrappers hand the kernels one array type whether the parameters are a model's
    (read-only) or the caller's own: a second kind of caller compiles nothing new (each new
    type would cost numba seconds of compiling per process, ``mpi_inverse_exact`` about 8)."""
    from softact.hysteresis import operators as kernels
    from softact.hysteresis.models import MPIModel

    r, w, d, v = [0.0, 0.3, 0.6], [1.0, 0.4, 0.2], [-0.2, 0.0, 0.3], [0.2, 0.1, 0.3]
    model = MPIModel(r=r, w=w, d=d, v=v)
    assert not model.r.flags.writeable
    x, targets = np.linspace(0.0, 1.0, 7), np.linspace(0.1, 0.9, 5)
    y_model, _ = ops.mpi(x, model.r, model.w, model.d, model.v)
    u_model = ops.mpi_inverse_exact(targets, model.r, model.w, model.d, model.v)
    compiled = {k: len(k.signatures) for k in (kernels._mpi_series, kernels._exact_inverse)}
    y_plain, _ = ops.mpi(list(x), r, w, d, v)
    u_plain = ops.mpi_inverse_exact(targets, np.array(r), np.array(w), d, v)
    assert {k: len(k.signatures) for k in compiled} == compiled
    np.testing.assert_array_equal(y_model, y_plain)
    np.testing.assert_array_equal(u_model.x, u_plain.x)
