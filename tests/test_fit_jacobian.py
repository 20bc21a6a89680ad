"""The MPI fit's residual and analytic Jacobian (seed 000 Eq. 5), regularisation rows included.

The residual is written out here independently: weighted errors of the operators' own model
(:func:`softact.hysteresis.operators.mpi` on the fitted rows), the Tikhonov rows ``sqrt(lam) w`` and
``sqrt(lam) v``, and the constant ``sqrt(C)`` of the steady-state compression. The solver's
assembled Jacobian must match central differences of it, and :func:`fit_mpi` must reach the
optimum that ``scipy.optimize.least_squares`` finds on it with finite differences from the same
(convex) start: the same objective and the same weights.

Internals used (kept to these): ``softact.identify.fit._MPIProblem(P, y, weight, d, lam_play,
lam_dz, offset)`` with its ``fun(theta)`` and ``jac(theta)``, ``theta = [w, v]``.
"""

import numpy as np
import pytest
from scipy.optimize import least_squares

from softact.hysteresis import operators as ops
from softact.identify import FitData, MPIConfig, fit_mpi
from softact.identify.fit import _MPIProblem

R = np.array([0.0, 0.1, 0.25, 0.45, 0.7])
D = np.array([-0.2, 0.0, 0.35, 0.7])          # a mirrored (negative) threshold too
LAM = 1e-2                                     # large enough for the Tikhonov rows to matter


def _data(seed: int = 0) -> FitData:
    """Staircase loops of decreasing amplitude through a hysteretic model, with noise."""
    rng = np.random.default_rng(seed)
    peaks = [1.0, 0.8, 0.6, 0.4]
    x = np.concatenate([np.concatenate([np.linspace(0, p, 12), np.linspace(p, 0, 12)[1:]])
                        for p in peaks])
    x = np.repeat(x, 6)                                    # dwell: 6 samples per step
    y, _ = ops.mpi(x, R, [0.5, 0.3, 0.2, 0.15, 0.1], D, [0.1, -0.2, 0.6, -0.5])
    y = y + rng.normal(0.0, 0.01, y.size)
    return FitData.from_arrays(x, y)                       # compressed rows, offset C > 0


def residual(theta, data: FitData, lam_play: float, lam_dz: float) -> np.ndarray:
    """Eq. 5 as residuals: sum of squares = data term + lam ||w||^2 + lam ||v||^2 (+ C)."""
    w, v = theta[: R.size], theta[R.size:]
    yhat, _ = ops.mpi(data.x, R, w, D, v)
    return np.concatenate([data.weight * (yhat - data.y), np.sqrt(lam_play) * w,
                           np.sqrt(lam_dz) * v, [np.sqrt(data.offset)]])


def convex_start(data: FitData, lam_play: float, lam_dz: float) -> np.ndarray:
    """PI weights by regularised linear least squares, then dead-zone weights on the PI output."""
    P, _ = ops.play_bank(data.x, R)
    A = np.vstack([data.weight[:, None] * P, np.sqrt(lam_play) * np.eye(R.size)])
    w0 = np.linalg.lstsq(A, np.concatenate([data.weight * data.y, np.zeros(R.size)]), rcond=None)[0]
    z0 = P @ w0
    S = ops.dead_zone(z0, D)
    A = np.vstack([data.weight[:, None] * S, np.sqrt(lam_dz) * np.eye(D.size)])
    b = np.concatenate([data.weight * (data.y - z0), np.zeros(D.size)])
    return np.concatenate([w0, np.linalg.lstsq(A, b, rcond=None)[0]])


def problem(data: FitData, lam_play: float, lam_dz: float) -> _MPIProblem:
    P, _ = ops.play_bank(data.x, R)
    return _MPIProblem(P, data.y, data.weight, D, lam_play, lam_dz, data.offset)


@pytest.mark.parametrize("lam_play, lam_dz", [(LAM, LAM), (LAM, 1e-4), (0.0, LAM)])
def test_assembled_jacobian_matches_finite_differences(lam_play, lam_dz):
    data = _data()
    prob = problem(data, lam_play, lam_dz)
    rng = np.random.default_rng(1)
    for _ in range(3):
        theta = np.concatenate([rng.uniform(0.05, 0.5, R.size), rng.normal(0.0, 0.4, D.size)])
        f = residual(theta, data, lam_play, lam_dz)
        np.testing.assert_allclose(prob.fun(theta), f, rtol=0, atol=1e-12)
        h = 1e-6
        fd = np.column_stack([(residual(theta + h * e, data, lam_play, lam_dz)
                               - residual(theta - h * e, data, lam_play, lam_dz)) / (2 * h)
                              for e in np.eye(theta.size)])
        J = prob.jac(theta)
        assert J.shape == fd.shape == (data.x.size + theta.size + 1, theta.size)
        m = data.x.size
        # every block: the data rows, the Tikhonov rows and the offset row
        np.testing.assert_allclose(J[:m], fd[:m], rtol=0, atol=1e-6)
        np.testing.assert_allclose(J[m:], fd[m:], rtol=0, atol=1e-9)
        scale = np.concatenate([np.full(R.size, np.sqrt(lam_play)), np.full(D.size, np.sqrt(lam_dz))])
        np.testing.assert_array_equal(J[m:-1], np.diag(scale))
        np.testing.assert_array_equal(J[-1], 0.0)


def test_fit_reaches_the_finite_difference_optimum():
    data = _data(2)
    config = MPIConfig(r=tuple(R), d=tuple(D), lam_play=LAM, lam_dz=LAM, ftol=1e-12,
                       xtol=1e-12, gtol=1e-12)
    fit = fit_mpi(data, config)
    assert fit.success
    theta0 = convex_start(data, LAM, LAM)
    ref = least_squares(residual, theta0, args=(data, LAM, LAM), jac="3-point", method="trf",
                        ftol=1e-12, xtol=1e-12, gtol=1e-12)
    assert ref.success
    objective = float(residual(ref.x, data, LAM, LAM) @ residual(ref.x, data, LAM, LAM))
    # the reported objective is Eq. 5 over the uncompressed rows, at the reference optimum
    assert fit.objective == pytest.approx(objective, rel=1e-9)
    theta = np.concatenate([fit.model.w, fit.model.v])
    np.testing.assert_allclose(theta, ref.x, rtol=0, atol=1e-7)
    # and the regularisation pulled the weights: without it the optimum is elsewhere
    free = least_squares(residual, theta0, args=(data, 0.0, 0.0), jac="3-point", method="trf",
                         ftol=1e-12, xtol=1e-12, gtol=1e-12)
    assert np.abs(free.x - ref.x).max() > 1.0
