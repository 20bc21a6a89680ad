"""Step metrics against python-control's step_info, analytic integrals, edge cases; pose, repeatability."""

import math
from statistics import NormalDist

import control
import numpy as np
import pytest

from softact.metrics import (plateaus, pose_error, repeatability, sigma_interval, step_metrics,
                             tail_mean)

T = np.linspace(0.0, 20.0, 20001)


def second_order(zeta, wn=2.0):
    sys = control.tf([wn ** 2], [1, 2 * zeta * wn, wn ** 2])
    return control.step_response(sys, T).outputs


@pytest.mark.parametrize("zeta", [0.3, 0.6, 1.0, 2.0])
def test_matches_step_info_on_clean_responses(zeta):
    y = second_order(zeta)
    ref = control.step_info(y, T=T, yfinal=1.0)
    m = step_metrics(T, y, 1.0, y0=0.0)
    dt = T[1] - T[0]
    assert m.rise_time_s == pytest.approx(ref["RiseTime"], abs=2 * dt)
    assert m.settling_time_s == pytest.approx(ref["SettlingTime"], abs=2 * dt)
    assert m.overshoot_pct == pytest.approx(ref["Overshoot"], abs=1e-6)
    assert m.reached_90 and m.settled


@pytest.mark.parametrize("y0, target", [(20.0, 80.0), (80.0, 20.0), (-5.0, 3.0)])
def test_nonzero_start_and_downward_steps(y0, target):
    s = second_order(0.5)
    y = y0 + (target - y0) * s
    m = step_metrics(T, y, target, y0=y0)
    ref = control.step_info(s, T=T, yfinal=1.0)
    dt = T[1] - T[0]
    assert m.rise_time_s == pytest.approx(ref["RiseTime"], abs=2 * dt)
    assert m.settling_time_s == pytest.approx(ref["SettlingTime"], abs=2 * dt)
    assert m.overshoot_pct == pytest.approx(ref["Overshoot"], abs=1e-6)
    assert m.initial_value == y0 and m.final_value == target


def test_step_inside_a_record_uses_the_pre_step_mean():
    t = np.arange(0, 10, 1e-3)
    tau = 0.5
    y = np.where(t < 2.0, 20.0, 80.0 - 60.0 * np.exp(-(t - 2.0) / tau))
    m = step_metrics(t, y, 80.0, t_step=2.0)
    assert m.initial_value == pytest.approx(20.0)
    assert m.rise_time_s == pytest.approx(tau * math.log(9), abs=2e-3)
    assert m.settling_time_s == pytest.approx(tau * math.log(50), abs=2e-3)
    # analytic integrals of a first-order error 60 exp(-t/tau) over 8 s
    assert m.iae == pytest.approx(60 * tau, rel=1e-4)
    assert m.ise == pytest.approx(3600 * tau / 2, rel=1e-4)
    assert m.overshoot_pct == 0.0 and m.steady_state_error == pytest.approx(0.0, abs=1e-4)


def test_noisy_response_with_smoothing_recovers_clean_metrics():
    rng = np.random.default_rng(0)
    clean = 20 + 60 * second_order(0.7)
    noisy = clean + rng.normal(0, 0.3, clean.size)
    a = step_metrics(T, clean, 80.0, y0=20.0)
    b = step_metrics(T, noisy, 80.0, y0=20.0, smooth=101)
    assert b.rise_time_s == pytest.approx(a.rise_time_s, rel=0.02)
    assert b.settling_time_s == pytest.approx(a.settling_time_s, rel=0.05)
    assert b.overshoot_pct == pytest.approx(a.overshoot_pct, abs=0.2)
    assert abs(b.steady_state_error) < 0.05
    raw = step_metrics(T, noisy, 80.0, y0=20.0)        # unsmoothed: noise fakes an overshoot
    assert raw.overshoot_pct > a.overshoot_pct + 1.0


def test_never_reaching_90_percent_is_reported_not_raised():
    y = 0.8 * (1 - np.exp(-T))
    m = step_metrics(T, y, 1.0, y0=0.0)
    assert not m.reached_90 and math.isnan(m.rise_time_s) and math.isnan(m.t90_s)
    assert not m.settled and math.isnan(m.settling_time_s)
    assert m.steady_state_error == pytest.approx(0.2, abs=1e-3)
    with pytest.raises(IndexError):                       # step_info gives up on such data
        control.step_info(y, T=T, yfinal=1.0)


def test_final_reference_follows_step_info_convention():
    y = 0.8 * (1 - np.exp(-T))
    m = step_metrics(T, y, 1.0, y0=0.0, reference="final")
    ref = control.step_info(y, T=T)                       # yfinal = last value
    assert m.rise_time_s == pytest.approx(ref["RiseTime"], abs=2e-3)
    assert m.final_value == pytest.approx(0.8, abs=1e-6)


def test_total_variation_of_the_command():
    t = np.arange(6.0)
    u = np.array([0.0, 100.0, 100.0, 40.0, 60.0, 50.0])
    m = step_metrics(t, np.array([0, 0.5, 1, 1, 1, 1.0]), 1.0, y0=0.0, u=u)
    assert m.total_variation == 100 + 60 + 20 + 10
    assert math.isnan(step_metrics(t, np.array([0, 0.5, 1, 1, 1, 1.0]), 1.0).total_variation)


def test_plateaus_and_tail_mean_split_a_staircase():
    t = np.arange(0, 15, 0.01)
    r = np.minimum(10 + 10 * np.floor(t / 5), 30)
    segs = plateaus(t, r)
    assert [(s.value, s.previous) for s in segs] == [(10, 10), (20, 10), (30, 20)]
    assert segs[1].t_start_s == pytest.approx(5.0) and segs[-1].stop == t.size
    assert tail_mean(t, r + 0.5, segs[1].t_start_s, segs[1].t_stop_s, 1.0) == pytest.approx(20.5)


def test_pose_error_eq18():
    e = pose_error([3.0, -4.0], [4.0, 0.0], [3.3, -4.2], [4.4, 0.0])
    np.testing.assert_allclose(e, [10.0, 5.0])
    with pytest.raises(ValueError, match="origin"):
        pose_error([0.0], [0.0], [1.0], [1.0])


def test_sigma_interval_coverage_by_simulation():
    rng = np.random.default_rng(11)
    n, sigma = 30, 0.5
    s = rng.normal(0, sigma, (4000, n)).std(axis=1, ddof=1)
    lo, hi = sigma_interval(s, n)
    coverage = np.mean((lo <= sigma) & (sigma <= hi))
    assert coverage == pytest.approx(0.95, abs=0.012)


# Chi-square percentage points chi2_{p, df} for p = 0.025 and 0.975, as printed (3 decimals) in
# standard tables (e.g. NIST/SEMATECH e-Handbook of Statistical Methods, 1.3.6.7.4).
CHI2_TABLE = {4: (0.484, 11.143), 9: (2.700, 19.023), 29: (16.047, 45.722)}


@pytest.mark.parametrize("df", sorted(CHI2_TABLE))
def test_sigma_interval_uses_n_minus_1_degrees_of_freedom_published_table(df):
    q_lo, q_hi = CHI2_TABLE[df]
    lo, hi = sigma_interval(0.35, df + 1)                      # n = df + 1 samples
    # sigma sqrt(nu / q): the printed 3 decimals leave a relative error of 0.5e-3 / (2 q)
    assert float(lo) == pytest.approx(0.35 * math.sqrt(df / q_hi), rel=0.3e-3 / q_hi + 1e-9)
    assert float(hi) == pytest.approx(0.35 * math.sqrt(df / q_lo), rel=0.3e-3 / q_lo + 1e-9)


@pytest.mark.parametrize("confidence", [0.9, 0.95, 0.99])
def test_sigma_interval_closed_forms_for_one_and_two_degrees_of_freedom(confidence):
    a = 1 - confidence
    # df = 2: chi-square is the exponential with mean 2, quantile -2 ln(1 - p)
    q2 = {p: -2 * math.log(1 - p) for p in (a / 2, 1 - a / 2)}
    lo, hi = sigma_interval(2.0, 3, confidence)
    assert float(lo) == pytest.approx(2.0 * math.sqrt(2 / q2[1 - a / 2]), rel=1e-12)
    assert float(hi) == pytest.approx(2.0 * math.sqrt(2 / q2[a / 2]), rel=1e-12)
    # df = 1: the square of a standard normal, quantile z_{(1 + p) / 2}^2
    z = NormalDist().inv_cdf
    lo, hi = sigma_interval(2.0, 2, confidence)
    assert float(lo) == pytest.approx(2.0 / abs(z(1 - a / 4)), rel=1e-9)
    assert float(hi) == pytest.approx(2.0 / abs(z(0.5 + a / 4)), rel=1e-9)


def test_repeatability_statistics():
    rng = np.random.default_rng(2)
    x, y = 10 + rng.normal(0, 0.3, 30), -5 + rng.normal(0, 0.3, 30)
    r = repeatability(x, y, 10.0, -5.0)
    e = [math.sqrt((a - 10) ** 2 + (b + 5) ** 2) for a, b in zip(x, y)]   # Eq. 19, by hand
    mean = sum(e) / 30
    s = math.sqrt(sum((v - mean) ** 2 for v in e) / 29)                     # sample sigma, n - 1
    assert r.n == 30 and r.mean == pytest.approx(mean, rel=1e-12)
    assert r.sigma == pytest.approx(s, rel=1e-12) and r.band_3sigma == pytest.approx(3 * s, rel=1e-12)
    q_lo, q_hi = CHI2_TABLE[29]                                             # nu = 30 - 1
    assert r.ci_low == pytest.approx(s * math.sqrt(29 / q_hi), rel=1e-5)
    assert r.ci_high == pytest.approx(s * math.sqrt(29 / q_lo), rel=2e-5)
    assert r.confidence == 0.95


def test_input_validation():
    with pytest.raises(ValueError, match="not finite"):
        step_metrics([0, 1, 2], [0, np.nan, 1], 1.0)
    with pytest.raises(ValueError, match="increase"):
        step_metrics([0, 2, 1], [0, 1, 1], 1.0)
    with pytest.raises(ValueError, match="step size is zero"):
        step_metrics([0, 1, 2], [1, 1, 1], 1.0)
    with pytest.raises(ValueError, match="smooth"):
        step_metrics([0, 1, 2], [0, 1, 1], 1.0, smooth=2)
