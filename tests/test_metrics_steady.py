"""Seed 000 steady-state error statistics (softact.metrics section 5) against hand-computed values
and a plain-Python reference."""

import math

import numpy as np
import pytest

from softact import metrics
from softact.protocols.seed000 import seed000_full, seed000_half


# --------------------------------------------------------------------------- phases
def test_step_phases_follow_the_set_point_direction():
    ph = metrics.step_phases([3.5, 4.5, 4.5, 3.5, 3.5, 5.0])
    assert ph.tolist() == ["inflation", "inflation", "inflation", "deflation", "deflation",
                           "inflation"]
    assert metrics.step_phases([2.0, 1.0], first="deflation").tolist() == ["deflation"] * 2


def test_step_phases_of_the_seed000_trajectories_count_18_17_and_8_7_steps():
    for traj, n_up, n_down in ((seed000_full(), 18, 17), (seed000_half(), 8, 7)):
        ph = metrics.step_phases(traj.targets)
        assert (ph == "inflation").sum() == n_up and (ph == "deflation").sum() == n_down
        assert traj.targets[ph == "inflation"].max() == traj.targets.max()


def test_step_phases_rejects_bad_input():
    with pytest.raises(ValueError, match=r"targets\[1\]"):
        metrics.step_phases([1.0, math.nan])
    with pytest.raises(ValueError, match="first"):
        metrics.step_phases([1.0], first="up")


# --------------------------------------------------------------------------- one trial
def _three_steps():
    """1 Hz samples, steps 2 -> 4 -> 3 mm of 4, 4 and 5 s."""
    t = np.arange(13.0)
    target = np.array([2, 2, 2, 2, 4, 4, 4, 4, 3, 3, 3, 3, 3], float)
    measured = np.array([0.0, 1.0, 2.5, 1.5,      # step 0: steady (t >= 2): 2.5, 1.5
                         2.0, 3.0, 4.2, 4.6,      # step 1: steady: 4.2, 4.6
                         4.0, 3.5, 3.3, 2.9, 3.1])  # step 2: steady: 3.3, 2.9, 3.1
    return t, target, measured


def test_steady_state_errors_match_hand_computed_values():
    t, target, measured = _three_steps()
    ss = metrics.steady_state_errors(t, target, measured, settle_s=2.0)
    s0, s1, s2 = ss.steps
    assert [s.phase for s in ss.steps] == ["inflation", "inflation", "deflation"]
    assert [s.n for s in ss.steps] == [2, 2, 3]
    # step 0: errors +0.5, -0.5
    assert s0.mean_abs == pytest.approx(0.5) and s0.max_abs == pytest.approx(0.5)
    assert s0.mean_error == pytest.approx(0.0) and s0.std == pytest.approx(math.sqrt(0.5))
    # step 1: errors +0.2, +0.6 -> std sqrt(((0.2)^2 + (0.2)^2) / 1)
    assert s1.mean_abs == pytest.approx(0.4) and s1.max_abs == pytest.approx(0.6)
    assert s1.mean_error == pytest.approx(0.4) and s1.std == pytest.approx(math.sqrt(0.08))
    # step 2: errors +0.3, -0.1, +0.1 -> mean 0.1, deviations 0.2, -0.2, 0
    assert s2.mean_abs == pytest.approx(0.5 / 3) and s2.max_abs == pytest.approx(0.3)
    assert s2.mean_error == pytest.approx(0.1) and s2.std == pytest.approx(math.sqrt(0.04))
    infl, defl, both = (ss.phases[k] for k in ("inflation", "deflation", "all"))
    assert (infl.n_steps, infl.n_samples, defl.n_steps, defl.n_samples) == (2, 4, 1, 3)
    assert infl.mean_abs == pytest.approx((0.5 + 0.5 + 0.2 + 0.6) / 4)
    assert infl.max_abs == pytest.approx(0.6)
    assert infl.mean_std == pytest.approx((math.sqrt(0.5) + math.sqrt(0.08)) / 2)
    # pooled over samples (7), not the mean of the step means
    assert both.mean_abs == pytest.approx((1.8 + 0.5) / 7)
    assert ss.t.tolist() == [2, 3, 6, 7, 10, 11, 12]
    assert ss.step.tolist() == [0, 0, 1, 1, 2, 2, 2]
    assert ss.error == pytest.approx([0.5, -0.5, 0.2, 0.6, 0.3, -0.1, 0.1])
    table = ss.table()
    assert list(table["target"]) == [2.0, 4.0, 3.0] and list(table["n"]) == [2, 2, 3]


def test_window_missing_samples_and_phase_override():
    t, target, measured = _three_steps()
    # last 1.5 s of each step only: t = 3 | 7 | 12 (the last step ends one sample after t = 12)
    ss = metrics.steady_state_errors(t, target, measured, settle_s=0.0, window_s=1.5)
    assert [s.n for s in ss.steps] == [1, 1, 1]
    assert ss.t.tolist() == [3, 7, 12]
    assert ss.steps[0].mean_abs == pytest.approx(0.5) and math.isnan(ss.steps[0].std)
    measured = measured.copy()
    measured[[2, 3]] = np.nan            # no camera frame in step 0's steady state
    ss = metrics.steady_state_errors(t, target, measured, settle_s=2.0,
                                     phases=["inflation", "deflation", "deflation"])
    assert ss.steps[0].n == 0 and math.isnan(ss.steps[0].mean_abs)
    assert ss.phases["inflation"].n_samples == 0 and math.isnan(ss.phases["inflation"].mean_abs)
    assert ss.phases["deflation"].n_steps == 2
    assert ss.phases["deflation"].mean_abs == pytest.approx((0.2 + 0.6 + 0.5) / 5)


def test_steady_state_errors_against_a_plain_python_reference():
    rng = np.random.default_rng(4)
    levels = [3.5, 5.5, 7.5, 6.5, 4.5]
    dt, dwell, settle = 0.1333, 5.0, 2.5
    t, target = [], []
    for k, h in enumerate(levels):
        tk = np.arange(k * dwell, (k + 1) * dwell - 1e-9, dt)
        t += list(tk)
        target += [h] * tk.size
    t, target = np.array(t), np.array(target)
    measured = target + 0.3 * rng.standard_normal(t.size) + 0.2
    ss = metrics.steady_state_errors(t, target, measured, settle_s=settle)
    for k, h in enumerate(levels):
        start = k * dwell
        errs = [m - h for tt, r, m in zip(t, target, measured) if r == h and start + settle
                <= tt < (k + 1) * dwell]
        mean = sum(errs) / len(errs)
        assert ss.steps[k].n == len(errs)
        assert ss.steps[k].mean_abs == pytest.approx(sum(abs(e) for e in errs) / len(errs))
        assert ss.steps[k].max_abs == pytest.approx(max(abs(e) for e in errs))
        assert ss.steps[k].std == pytest.approx(
            math.sqrt(sum((e - mean) ** 2 for e in errs) / (len(errs) - 1)))
    assert [s.phase for s in ss.steps] == ["inflation"] * 3 + ["deflation"] * 2


def test_steady_state_errors_rejects_bad_input():
    t, target, measured = _three_steps()
    with pytest.raises(ValueError, match="shape"):
        metrics.steady_state_errors(t, target, measured[:-1])
    bad = measured.copy()
    bad[4] = np.inf
    with pytest.raises(ValueError, match=r"measured\[4\]"):
        metrics.steady_state_errors(t, target, bad)
    with pytest.raises(ValueError, match=r"target\[1\]"):
        metrics.steady_state_errors(t, np.r_[2.0, np.nan, target[2:]], measured)
    with pytest.raises(ValueError, match="settle_s"):
        metrics.steady_state_errors(t, target, measured, settle_s=-1.0)
    with pytest.raises(ValueError, match="window_s"):
        metrics.steady_state_errors(t, target, measured, window_s=0.0)
    with pytest.raises(ValueError, match="one per step"):
        metrics.steady_state_errors(t, target, measured, phases=["inflation"])
    with pytest.raises(ValueError, match="unknown phase"):
        metrics.steady_state_errors(t, target, measured, phases=["up", "up", "down"])


# --------------------------------------------------------------------------- across trials
def test_improvement_pct_reproduces_seed000_percentages():
    assert metrics.improvement_pct(2.79, 0.807) == pytest.approx(71.075, abs=1e-3)
    assert metrics.improvement_pct(1.34, 0.393) == pytest.approx(70.672, abs=1e-3)
    assert metrics.improvement_pct(1.0, 1.5) == pytest.approx(-50.0)
    with pytest.raises(ValueError, match="positive reference"):
        metrics.improvement_pct(0.0, 0.1)


def _trial(offsets):
    """Two 3 s steps (1 -> 2 mm) at 1 Hz, steady from t >= 1 s: errors given per sample."""
    t = np.arange(6.0)
    target = np.array([1, 1, 1, 2, 2, 2], float)
    measured = target.copy()
    measured[[1, 2, 4, 5]] += offsets
    return metrics.steady_state_errors(t, target, measured, settle_s=1.0)


def test_steady_repeatability_pools_each_step_over_trials():
    a = _trial([0.1, -0.1, 0.0, 0.0])
    b = _trial([0.1, 0.1, 0.2, 0.2])
    rep = metrics.steady_repeatability([a, b])
    # step 0: [0.1, -0.1, 0.1, 0.1] -> sample std 0.1; step 1: [0, 0, 0.2, 0.2] -> sqrt(0.04/3)
    assert rep.per_step == pytest.approx([0.1, math.sqrt(0.04 / 3)])
    assert rep.n_trials == 2
    assert rep.phases["inflation"] == pytest.approx((0.1 + math.sqrt(0.04 / 3)) / 2)
    assert math.isnan(rep.phases["deflation"])
    assert rep.overall == rep.phases["all"]
    single = metrics.steady_repeatability([a])   # one trial: no repeatability, not its scatter
    assert single.n_trials == 1 and np.isnan(single.per_step).all()
    assert all(math.isnan(value) for value in single.phases.values())
    assert math.isnan(metrics.steady_state_summary([a]).loc["all", "repeatability_mm"])


def test_steady_state_summary_mean_spread_and_maximum():
    a = _trial([0.1, -0.1, 0.0, 0.0])     # mean abs 0.05, max 0.1
    b = _trial([0.1, 0.1, 0.2, 0.4])      # mean abs 0.2, max 0.4
    table = metrics.steady_state_summary([a, b])
    row = table.loc["inflation"]
    assert row["trials"] == 2
    assert row["mean_abs_mm"] == pytest.approx(0.125)
    assert row["mean_abs_sd_mm"] == pytest.approx(math.sqrt(2 * 0.075 ** 2))
    assert (row["mean_abs_min_mm"], row["mean_abs_max_mm"]) == pytest.approx((0.05, 0.2))
    assert row["max_abs_mm"] == pytest.approx(0.4)
    assert row["repeatability_mm"] == pytest.approx(
        metrics.steady_repeatability([a, b]).phases["inflation"])
    assert list(table.index) == ["inflation", "deflation", "all"]
    assert math.isnan(table.loc["deflation", "mean_abs_mm"])
    assert math.isnan(metrics.steady_state_summary([a]).loc["inflation", "mean_abs_sd_mm"])


def test_trials_with_different_steps_are_refused():
    a = _trial([0.0] * 4)
    t = np.arange(6.0)
    other = metrics.steady_state_errors(t, [1, 1, 1, 3, 3, 3], [1, 1, 1, 3, 3, 3], settle_s=1.0)
    with pytest.raises(ValueError, match="trial 1 has a different step sequence"):
        metrics.steady_repeatability([a, other])
    with pytest.raises(ValueError, match="at least one trial"):
        metrics.steady_state_summary([])
