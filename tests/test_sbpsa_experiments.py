"""Seed 001 §3.2-3.4 on the twin: references as printed, metrics, and the closed loop."""

import math

import numpy as np
import pytest

from softact.protocols.seed001 import (SEED001_CONTROLLERS, SINE_CASES, TRIANGLE_CASES, Run,
                                       point_metrics, point_to_point, run_loop, track,
                                       tracking_metrics, triangle)
from softact.identify.workspace import identify_sbpsa
from softact.identify.excitation import three_sine
from softact.protocols.seed001 import A_D_MM
from softact.plants.sbpsa import SBPSATwin, drive
from softact.identify.excitation import sine_sweep

TWIN = SBPSATwin()


@pytest.fixture(scope="module")
def model():
    sweep, _ = drive(TWIN, sine_sweep(np.arange(0, 400, 0.01), T0_s=200.0), rng=1)
    exc, _ = drive(TWIN, three_sine(np.arange(0, 48, 0.01), T_s=(8.0, 6.0, 10.0)), rng=2)
    return identify_sbpsa(sweep, exc, skip_s=10.0, n_play=6, n_poly=2, r_max=0.3,
                    n_samples=501).model


def ref_triangle(t, s, a, T):
    """Eq. 18 literally: find k, then the rising or the falling branch."""
    k = math.floor(t / T)
    if k * T <= t < k * T + T / 2:
        return s + 2 * a / T * (t - k * T)
    return s + 2 * a - 2 * a / T * (t - k * T)


def test_triangle_is_eq18():
    t = np.linspace(0, 37.3, 997)
    for s, a, T in [(55, 10, 10), (122, 8, 10), (-75, 13, 10), (0.0, 1.0, 3.0)]:
        np.testing.assert_allclose(triangle(t, s, a, T), [ref_triangle(x, s, a, T) for x in t],
                                   atol=1e-12)


def test_cases_are_the_printed_ones():
    t = np.array([0.0, 1.3, 7.7])
    expected = [8.8 * np.sin(np.pi * t / 5 + 2) + 39, 15 * np.sin(np.pi * t / 5 - 4) + 58,
                7.1 * np.sin(np.pi * t / 5 + 3) - 66]
    for case, want, axis in zip(SINE_CASES, expected, range(3)):
        ref = case.reference(t)
        np.testing.assert_allclose(ref[:, axis], want)
        assert np.count_nonzero(np.delete(ref, axis, axis=1)) == 0
        np.testing.assert_array_equal(case.F, np.diag(np.eye(3)[axis]))
    for case, params in zip(TRIANGLE_CASES, [(55, 10, 10), (122, 8, 10), (-75, 13, 10)]):
        np.testing.assert_allclose(case.reference(t)[:, case.axis], triangle(t, *params))
    assert [c.figure for c in SINE_CASES + TRIANGLE_CASES] == [f"Fig. {n}" for n in range(9, 15)]


def synthetic_run(y, t, target):
    n = t.size
    nan = np.full(n, np.nan)
    return Run("demo", t, np.tile(target, (n, 1)), y, y, nan, nan, nan, nan,
               np.full((n, 3), np.nan), np.ones(n, bool), np.eye(3))


def test_point_metrics_on_an_analytic_response():
    t = np.arange(0, 6, 0.001)
    step = np.array([-10.0, -30.0, 40.0])
    y = A_D_MM + np.exp(-2.0 * t)[:, None] * step
    m = point_metrics(synthetic_run(y, t, A_D_MM), band_mm=1.5, window_s=1.0)
    np.testing.assert_allclose(m.settle_s, np.log(np.abs(step) / 1.5) / 2.0, atol=1e-3)
    assert m.reach_s == pytest.approx(np.log(40 / 1.5) / 2.0, abs=1e-3)
    assert m.steady_error_mm.max() < 1e-3 and m.overshoot_pct.max() == 0.0
    never = point_metrics(synthetic_run(y + [0, 0, 5.0], t, A_D_MM), window_s=1.0)
    assert math.isnan(never.reach_s) and math.isnan(never.settle_s[2])
    assert never.steady_error_mm[2] == pytest.approx(5.0, abs=1e-3)


def test_tracking_metrics_window():
    t = np.arange(0, 10, 0.01)
    ref = SINE_CASES[1].reference(t)
    y = ref.copy()
    y[:, 1] += np.where(t < 3.0, 20.0, 2.0 * np.sin(t))
    r = synthetic_run(y, t, A_D_MM)
    r = Run(r.controller, t, ref, y, y, *[getattr(r, f) for f in
            ("p_cmd_bar", "p_meas_bar", "e_p_bar", "e_h_bar", "gains", "converged", "F")])
    m = tracking_metrics(r, SINE_CASES[1], after_s=3.0)
    assert m.max_error_mm == pytest.approx(2.0, abs=1e-3)
    assert m.rms_error_mm == pytest.approx(np.sqrt(2.0), rel=0.05)
    with pytest.raises(ValueError, match="run ends"):
        tracking_metrics(r, SINE_CASES[1], after_s=20.0)


def test_point_to_point_on_the_twin(model):
    runs = point_to_point(TWIN, model, duration_s=3.0, seed=4)
    assert tuple(runs) == SEED001_CONTROLLERS
    m = {name: point_metrics(r, window_s=0.5) for name, r in runs.items()}
    assert m["proposed"].reach_s < 1.0                            # seed 001 §4
    assert m["proposed"].steady_error_mm.max() <= 1.5
    assert m["proposed"].settle_all_s < m["pid"].settle_all_s      # adaptation helps K_0
    assert m["open-loop"].overshoot_pct.max() > 20                 # the "rapid airflow"
    assert np.isnan(runs["open-loop"].gains).all() and np.isfinite(runs["pid"].gains).all()
    assert all(r.converged.all() for r in runs.values())
    k = runs["proposed"].gains
    assert k[:, 1].max() > 3.0 > k[:, 1].min()                    # K_i adapted both ways


def test_single_axis_tracking_through_F(model):
    case = SINE_CASES[2]
    run = track(TWIN, model, case, "proposed", duration_s=5.0, seed=1)
    assert tracking_metrics(run, case, after_s=3.0).max_error_mm <= 4.0
    np.testing.assert_array_equal(run.F, np.diag([0.0, 0.0, 1.0]))


class ReplayRig:
    """A rig without a twin behind it: a first-order tip response to the valve command."""

    def __init__(self, model):
        self.model, self.mu, self.p = model, 0.08, 0.0

    def measure(self):
        return self.p, self.model.workspace(self.mu)

    def apply(self, u):
        self.p = u
        self.mu += 0.2 * (float(self.model.hysteresis.predict([u])[0][0]) - self.mu)


def test_loop_runs_on_any_plant_with_measure_and_apply(model):
    target = model.workspace(0.15)
    run = run_loop(ReplayRig(model), model, "pid", target, duration_s=3.0, dt_s=0.01)
    assert np.isnan(run.y_true_mm).all()
    assert np.abs(run.y_mm[-1] - target).max() < 0.5
    log = run.to_log()
    assert len(log) == 300 and log.meta["controller"] == "pid"


def test_bad_inputs(model):
    with pytest.raises(ValueError, match="unknown controller 'lqr'"):
        run_loop(ReplayRig(model), model, "lqr", A_D_MM, duration_s=0.1, dt_s=0.01)
    with pytest.raises(ValueError, match=r"reference: expected shape \(10, 3\)"):
        run_loop(ReplayRig(model), model, "pid", lambda t: np.zeros((t.size, 2)),
                 duration_s=0.1, dt_s=0.01)
    with pytest.raises(ValueError, match="duration_s and dt_s"):
        run_loop(ReplayRig(model), model, "pid", A_D_MM, duration_s=0.0, dt_s=0.01)
