"""Seed 001 Eq. 2-3: the workspace polynomials and the F-weighted search inverse."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from softact.hysteresis.models import model_from_dict, model_to_dict
from softact.hysteresis.workspace import Workspace, WorkspaceSearch, workspace_inverse
from softact.identify.workspace import fit_workspace
from softact.identify import excitation

# a degree-5 curve shaped like the twin's workspace: x, y rising, z falling then levelling off
COEF = np.array([[24.0, 60.0, 900.0, -2500.0, 3000.0, -1500.0],
                 [34.0, 80.0, 2400.0, -5000.0, 4000.0, -1000.0],
                 [-38.0, -120.0, -2600.0, 9000.0, -12000.0, 6000.0]])


@pytest.fixture(scope="module")
def ws():
    return Workspace(COEF, 0.0, 0.42, n_samples=1001)


def ref_inverse(coef, lo, hi, v, F, n=100001):
    """Brute force: the weighted distance on a grid 100x finer than the sampled pairs."""
    mu = np.linspace(lo, hi, n)
    pos = np.stack([np.polynomial.polynomial.polyval(mu, c) for c in coef], axis=-1)
    d = np.linalg.norm((pos - v) @ np.asarray(F, float).T, axis=1)
    return mu[int(np.argmin(d))]


def test_fit_recovers_a_degree5_polynomial_exactly():
    mu = np.linspace(0.04, 0.34, 500)
    y = np.stack([np.polynomial.polynomial.polyval(mu, c) for c in COEF], axis=-1)
    fit = fit_workspace(mu, y)
    np.testing.assert_allclose(fit.model.coef, COEF, rtol=1e-6, atol=1e-6)
    assert fit.rmse.max() < 1e-9 and fit.model.degree == 5
    assert (fit.model.mu_min_bar, fit.model.mu_max_bar) == (0.04, 0.34)


def test_fit_is_least_squares_per_axis():
    rng = np.random.default_rng(3)
    mu = np.linspace(0.0, 0.3, 300)
    y = np.column_stack([mu, mu ** 2, np.sin(10 * mu)]) + 0.01 * rng.standard_normal((300, 3))
    fit = fit_workspace(mu, y, degree=3)
    V = np.vander(mu, 4, increasing=True)
    for a in range(3):
        ref = np.linalg.lstsq(V, y[:, a], rcond=None)[0]
        np.testing.assert_allclose(fit.model.coef[a], ref, rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("F", [
    np.eye(3),                                       # |F| = 1: the 3-D target of §3.2
    np.diag([1.0, 0.0, 0.0]),                        # the projections of §3.3-3.4
    np.diag([0.0, 1.0, 0.0]),
    np.diag([0.0, 0.0, 1.0]),
    Rotation.from_euler("xyz", [20, -35, 50], degrees=True).as_matrix(),   # rotation, |F| = 1
    np.diag([2.0, 1.0, 0.5]),                        # anisotropic weights, |F| = 1
])
def test_inverse_returns_the_pressure_within_the_sampling_resolution(ws, F):
    rng = np.random.default_rng(7)
    mu_true = rng.uniform(ws.mu_min_bar, ws.mu_max_bar, 60)
    res = workspace_inverse(ws, ws(mu_true), F)
    assert np.abs(res.mu_bar - mu_true).max() <= ws.resolution_bar
    assert res.reachable.all()


def test_inverse_agrees_with_brute_force_off_the_curve(ws):
    rng = np.random.default_rng(11)
    mu_true = rng.uniform(0.02, 0.40, 6)
    targets = ws(mu_true) + rng.normal(0.0, 1.5, (6, 3))           # measured, noisy tips
    for F in (np.eye(3), np.diag([0.0, 1.0, 0.0])):
        res = workspace_inverse(ws, targets, F)
        for v, mu in zip(targets, res.mu_bar):
            assert abs(mu - ref_inverse(COEF, 0.0, 0.42, v, F)) <= ws.resolution_bar


def test_rank1_search_is_binary_search_with_linear_interpolation(ws):
    search = WorkspaceSearch(ws, np.diag([1.0, 0.0, 0.0]))
    assert search.monotone
    mu, pos = ws.samples
    k = 400
    v = np.array([0.3 * pos[k, 0] + 0.7 * pos[k + 1, 0], 0.0, 0.0])
    assert search(v).mu_bar[0] == pytest.approx(0.3 * mu[k] + 0.7 * mu[k + 1], abs=1e-12)


def test_unreachable_targets_are_clamped_and_flagged(ws):
    res = workspace_inverse(ws, [[500.0, 0.0, 0.0], [-500.0, 0.0, 0.0]], np.diag([1, 0, 0]))
    assert res.mu_bar.tolist() == [ws.mu_max_bar, ws.mu_min_bar]
    assert not res.reachable.any()
    far = workspace_inverse(ws, [0.0, 0.0, 0.0])
    assert not far.reachable[0] and far.residual_mm[0] > 50


def test_non_monotone_projection_takes_the_crossing_nearest_the_hint():
    # x = 4 m - 10 m^2 rises, then falls back
    ws = Workspace([[0.0, 4.0, -10.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]], 0.0, 0.4)
    search = WorkspaceSearch(ws, np.diag([1.0, 0.0, 0.0]))
    assert not search.monotone
    v = [0.3, 0.0, 0.0]                                   # x = 0.3 at m = 0.1 and m = 0.3
    assert search(v).mu_bar[0] == pytest.approx(0.1, abs=ws.resolution_bar)
    assert search(v, hint=0.35).mu_bar[0] == pytest.approx(0.3, abs=ws.resolution_bar)


def test_eq17_sweep():
    t = np.array([0.0, 100 * np.pi, 300 * np.pi, 400 * np.pi])
    np.testing.assert_allclose(excitation.sine_sweep(t), [0.19, 0.34, 0.04, 0.19], atol=1e-12)
    np.testing.assert_allclose(excitation.sine_sweep(t[1]), 0.19 + 0.15 * np.sin(t[1] / 200))


@pytest.mark.parametrize("F, match", [
    (np.zeros((3, 3)), "zero matrix"),
    (np.ones((2, 2)), "3x3"),
    ([1.0, np.nan, 0.0], "non-finite"),
])
def test_bad_weight_matrix(ws, F, match):
    with pytest.raises(ValueError, match=match):
        workspace_inverse(ws, [30.0, 60.0, -70.0], F)


def test_bad_targets_and_data(ws):
    with pytest.raises(ValueError, match="row 1"):
        workspace_inverse(ws, [[30.0, 60.0, -70.0], [1.0, np.inf, 0.0]])
    with pytest.raises(ValueError, match=r"shape \(3,\) or \(n, 3\)"):
        workspace_inverse(ws, [1.0, 2.0])
    with pytest.raises(ValueError, match="distinct pressures"):
        fit_workspace(np.full(10, 0.1), np.zeros((10, 3)))
    with pytest.raises(ValueError, match="non-finite value in row 2"):
        fit_workspace([0.0, 0.1, np.nan, 0.3], np.zeros((4, 3)), degree=1)
    with pytest.raises(ValueError, match="mu_min_bar < mu_max_bar"):
        Workspace(COEF, 0.3, 0.1)


def test_dict_round_trip_and_validation(ws):
    back = model_from_dict(model_to_dict(ws), nested=True)
    np.testing.assert_array_equal(back.coef, ws.coef)
    assert (back.mu_min_bar, back.mu_max_bar, back.n_samples) == (0.0, 0.42, 1001)
    doc = model_to_dict(ws)
    assert doc["kind"] == "workspace"
    doc.pop("mu_max_bar")
    with pytest.raises(ValueError, match="model.json: missing field 'mu_max_bar'"):
        model_from_dict(doc, "model.json", nested=True)
