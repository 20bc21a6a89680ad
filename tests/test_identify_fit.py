"""Tests of softact.identify.fit: thresholds, the analytic Jacobian, PI/MPI/polynomial fits."""

from __future__ import annotations

import numpy as np
import pytest

from softact import hysteresis as ops, paper
from softact.identify import (FitData, MPIConfig, fit_mpi, fit_mpi_reference, fit_pi, fit_poly,
                              parse_scheme, thresholds)
from softact.protocols.seed000 import SETUP, published_model_log
from softact.identify.fit import _DeadZones, _mpi_python, _output_and_jacobian
from softact.hysteresis.models import load_model, save_model
from softact.identify.preprocess import PreprocessConfig, file_sha256, preprocess, read_log

NOISE_H_MM = 0.1


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """The published model through the seed 000 protocol at 7.5 Hz, with sensor noise."""
    path = tmp_path_factory.mktemp("gen") / "characterisation.csv"
    published_model_log(seed=0, noise_h_mm=NOISE_H_MM).to_csv(path, index=False)
    prep = preprocess(read_log(path), PreprocessConfig(settle_s=1.0))
    return path, prep, FitData.from_prepared(prep)


# ----------------------------------------------------------------------------- thresholds
def test_power_thresholds_reproduce_the_published_tables():
    r_pub = paper.table("seed000_table2")["r_norm"].to_numpy()
    d_pub = paper.table("seed000_table3")["d_norm"].to_numpy()
    # printed to 3 decimals: within half a unit of the last digit
    assert np.abs(thresholds(28, "power:1.4") - r_pub).max() <= 5e-4
    assert np.abs(thresholds(30, "power:1.25") - d_pub).max() <= 5e-4
    assert thresholds(1, "uniform").tolist() == [0.0] and thresholds(0).size == 0


@pytest.mark.parametrize("bad", ["power", "power:-1", "power:x", "cubic", "power:0"])
def test_bad_scheme(bad):
    with pytest.raises(ValueError, match="threshold scheme"):
        parse_scheme(bad)


# ----------------------------------------------------------------------------- Jacobian
def mpi_jacobian(x, r, w, d, v):
    """MPI output and its analytic Jacobian in the weights, from the fit's own blocks."""
    P, _ = ops.play_bank(x, r)
    return _output_and_jacobian(P, w, _DeadZones(d), v)


def test_dead_zone_blocks_match_the_operators():
    rng = np.random.default_rng(2)
    z = rng.uniform(-1.5, 1.5, 200)
    d = np.array([-0.8, -0.2, 0.0, 0.0, 0.3, 0.9])
    dz = _DeadZones(d)
    S, shifted = dz.values(z)
    np.testing.assert_array_equal(S, ops.dead_zone(z, d))
    np.testing.assert_array_equal(dz.slopes(shifted), ops.dead_zone_slope(z, d))


def test_analytic_jacobian_matches_central_differences():
    rng = np.random.default_rng(4)
    x = np.concatenate([np.linspace(0, 1, 40), np.linspace(1, 0.2, 30), np.linspace(0.2, 0.8, 20)])
    r = thresholds(6, "power:1.4")
    d = np.array([-0.1, 0.0, 0.2, 0.5, 0.8])
    w, v = rng.normal(0.3, 0.3, r.size), rng.normal(0, 0.5, d.size)
    y, jw, jv = mpi_jacobian(x, r, w, d, v)
    np.testing.assert_allclose(y, ops.mpi(x, r, w, d, v)[0], atol=1e-13)
    h = 1e-6
    for i in range(r.size):
        e = np.zeros(r.size)
        e[i] = h
        fd = (ops.mpi(x, r, w + e, d, v)[0] - ops.mpi(x, r, w - e, d, v)[0]) / (2 * h)
        np.testing.assert_allclose(jw[:, i], fd, atol=1e-6)
    for j in range(d.size):
        e = np.zeros(d.size)
        e[j] = h
        fd = (ops.mpi(x, r, w, d, v + e)[0] - ops.mpi(x, r, w, d, v - e)[0]) / (2 * h)
        np.testing.assert_allclose(jv[:, j], fd, atol=1e-6)


def test_plain_python_model_matches_the_kernel():
    rng = np.random.default_rng(5)
    x = rng.uniform(0, 1, 300)
    r, d = thresholds(5, "uniform"), np.array([-0.2, 0.0, 0.4])
    w, v = rng.normal(size=5), rng.normal(size=3)
    np.testing.assert_allclose(_mpi_python(x, r, w, d, v), ops.mpi(x, r, w, d, v)[0], atol=1e-12)


# ----------------------------------------------------------------------------- MPI fit
def _staircase_data(model_params, loops=(1.0, 0.6, 0.8, 0.3), noise=0.0, seed=0):
    r, w, d, v = model_params
    levels = np.concatenate([np.concatenate([np.arange(0, p + 1e-9, 0.05),
                                             np.arange(p, -1e-9, -0.05)]) for p in loops])
    x = np.repeat(levels, 6)
    y, _ = ops.mpi(x, r, w, d, v)
    y = y + noise * np.random.default_rng(seed).standard_normal(y.size)
    return x, y


def test_fit_recovers_a_model_with_the_same_thresholds():
    r, d = thresholds(4, "power:1.4"), thresholds(3, "uniform")
    truth = (r, np.array([0.5, 0.2, 0.2, 0.1]), d, np.array([0.1, 0.3, -0.2]))
    x, y = _staircase_data(truth)
    cfg = MPIConfig(n_p=4, n_d=3, r_scheme="power:1.4", d_scheme="uniform", lam_play=0.0,
                    lam_dz=0.0, start="convex", ftol=1e-12, xtol=1e-12, gtol=1e-12)
    fit = fit_mpi(FitData.from_arrays(x, y), cfg)
    assert fit.success and fit.rmse_n < 1e-8
    np.testing.assert_allclose(fit.model.w[:3], truth[1][:3], atol=1e-6)


def test_compressed_fit_equals_the_uncompressed_fit():
    r, d = thresholds(5, "power:1.4"), thresholds(4, "power:1.25")
    truth = (r, np.array([0.4, 0.3, 0.2, 0.1, 0.0]), d, np.array([0.2, 0.4, -0.3, 0.1]))
    x, y = _staircase_data(truth, noise=0.02)
    cfg = MPIConfig(n_p=5, n_d=4, start="random", seed=3)
    comp = fit_mpi(FitData.from_arrays(x, y), cfg)
    full = fit_mpi(FitData.from_arrays(x, y, compress_rows=False), cfg)
    assert comp.nfev == full.nfev
    assert abs(comp.rmse_n - full.rmse_n) < 1e-12
    assert abs(comp.objective - full.objective) < 1e-9 * full.objective
    np.testing.assert_allclose(comp.model.w, full.model.w, atol=1e-8)


@pytest.mark.parametrize("kernel", ["numba", "python"])
def test_fast_fit_reaches_the_reference_optimum(kernel):
    r, d = thresholds(3, "uniform"), thresholds(2, "uniform")
    truth = (r, np.array([0.6, 0.3, 0.0]), d, np.array([0.1, 0.2]))
    x, y = _staircase_data(truth, loops=(1.0, 0.5), noise=0.01)
    cfg = MPIConfig(n_p=3, n_d=2, r_scheme="uniform", d_scheme="uniform")
    fast = fit_mpi(FitData.from_arrays(x, y), cfg)
    ref = fit_mpi_reference(FitData.from_arrays(x, y, compress_rows=False), cfg, kernel=kernel)
    assert fast.success and ref.success
    assert abs(fast.rmse_n - ref.rmse_n) <= 1e-6


def test_fit_reports_eq5_objective_and_rmse_over_the_raw_rows(generated):
    _, prep, data = generated
    cfg = MPIConfig(n_p=8, n_d=4)
    fit = fit_mpi(data, cfg)
    yhat, _ = fit.model.predict_n(prep.xn)
    err = yhat - prep.yn
    w, v = fit.model.w, fit.model.v
    assert fit.objective == pytest.approx(err @ err + 1e-4 * (w @ w + v @ v), rel=1e-9)
    assert fit.rmse_n == pytest.approx(np.sqrt(np.mean(err**2)), rel=1e-9)
    h, _ = fit.model.predict(prep.x)
    assert fit.rmse == pytest.approx(np.sqrt(np.mean((h - prep.y) ** 2)), rel=1e-9)


def test_fit_of_the_published_configuration_recovers_the_published_model(generated):
    _, prep, data = generated
    fit = fit_mpi(data, MPIConfig(n_p=28, n_d=30, start="random"))
    assert fit.success
    assert fit.rmse <= 0.2 + NOISE_H_MM
    # its loops overlay the published ones on the noise-free protocol
    _, p, _ = SETUP.staircase().sample(7.5)
    h_pub, _ = paper.hbma_mpi().predict(p)
    h_fit, _ = fit.model.predict(p)
    assert np.sqrt(np.mean((h_fit - h_pub) ** 2)) < 0.2
    assert np.abs(h_fit - h_pub).max() < 1.0


def test_unconverged_fit_is_reported(generated):
    fit = fit_mpi(generated[2], MPIConfig(n_p=10, n_d=10, max_nfev=2))
    assert fit.status == "max_nfev" and not fit.success
    assert "maximum number" in fit.message


def test_model_json_carries_provenance(generated, tmp_path):
    path, _, data = generated
    fit = fit_mpi(data, MPIConfig(n_p=4, n_d=2))
    out = tmp_path / "model.json"
    save_model(fit.model, out)
    back = load_model(out)
    assert back == fit.model
    prov = back.provenance
    assert prov["data"]["data_sha256"] == file_sha256(path)
    assert prov["data"]["input_col"] == "p_meas_bar" and prov["data"]["output_col"] == "h_mm"
    assert prov["config"]["n_p"] == 4 and prov["config"]["r_scheme"] == "power:1.4"
    assert prov["data"]["preprocess"]["settle_s"] == 1.0


@pytest.mark.parametrize("kwargs, match", [({"n_p": 0}, "n_p"), ({"n_d": -1}, "n_d"),
                                           ({"lam_play": -1.0}, "lam_play"),
                                           ({"start": "best"}, "start"),
                                           ({"r_scheme": "log"}, "threshold scheme"),
                                           ({"r": (0.5, 0.1)}, "sorted ascending")])
def test_bad_mpi_config(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MPIConfig(**kwargs)


# ----------------------------------------------------------------------------- PI fit
def test_pi_fit_recovers_weights_and_respects_non_negativity():
    r = np.array([0.0, 0.2, 0.4, 0.6])
    x, y = _staircase_data((r, np.array([0.5, 0.2, 0.2, 0.1]), np.zeros(0), np.zeros(0)))
    data = FitData.from_arrays(x, y)
    fit = fit_pi(data, r=r)
    np.testing.assert_allclose(fit.model.w, [0.5, 0.2, 0.2, 0.1], atol=1e-10)
    # a truth with a negative weight: the constrained fit keeps w >= 0 and fits worse
    x2, y2 = _staircase_data((r, np.array([0.8, -0.2, 0.3, 0.1]), np.zeros(0), np.zeros(0)))
    data2 = FitData.from_arrays(x2, y2)
    free, nonneg = fit_pi(data2, r=r), fit_pi(data2, r=r, nonneg=True)
    assert free.rmse_n < 1e-10 and (nonneg.model.w >= 0).all() and nonneg.rmse_n > 1e-3
    shrunk = fit_pi(data2, r=r, lam=1.0)
    assert np.linalg.norm(shrunk.model.w) < np.linalg.norm(free.model.w)


# ----------------------------------------------------------------------------- polynomial
def test_poly_fit_recovers_table1_and_reports_rmse_in_bar():
    published = paper.hbma_poly()
    h = np.linspace(3.3, 25.7, 400)
    fit = fit_poly(h, published(h), 6)
    np.testing.assert_allclose(fit.model.coef, published.coef, rtol=1e-6, atol=1e-12)
    assert fit.rmse < 1e-10
    assert fit.model.output_unit == "bar" and fit.model.input_unit == "mm"
    rng = np.random.default_rng(0)
    noisy = fit_poly(h, published(h) + 0.002 * rng.standard_normal(h.size), 6)
    assert noisy.rmse == pytest.approx(0.002, rel=0.15)


def test_poly_fit_bad_input():
    with pytest.raises(ValueError, match="distinct 'h_mm' values cannot determine a degree-6"):
        fit_poly([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="non-finite value at index 1"):
        fit_poly([1.0, np.nan, 3.0], [1.0, 2.0, 3.0], 1)
