"""Seed 002 plant: pump inversion against root finding, valve fit, gas balance, loop runner."""

import math

import numpy as np
import pandas as pd
import pytest
from scipy import optimize

from softact import paths
from softact.control import PID
from softact.plants.pressure_loop import (MicroPump, PressureLoopPlant, SolenoidValve,
                                          read_pump_table)
from softact.protocols.seed002 import grid_tune, run_pressure_loop, square_signal, step_signal


@pytest.fixture(scope="module")
def plant():
    return PressureLoopPlant.seed002()


class Hold:
    """Open-loop 'controller': a fixed command sequence."""

    def __init__(self, u):
        self.u, self.k = list(u), 0

    def command(self, target, measurement=None, dt=None):
        self.k += 1
        return self.u[self.k - 1]

    def reset(self):
        self.k = 0


def test_pump_flow_inverts_table3_at_each_level(plant):
    pwm, coef = read_pump_table()
    for level, row in zip(pwm[1:], coef[1:]):           # 30 .. 100 % are monotone quartics
        for p in (10.0, 40.0, 75.0, 110.0):
            grid = np.arange(0.0, 3.5, 0.01)
            first = int(np.flatnonzero(np.polyval(row, grid) < p)[0])
            ref = optimize.brentq(lambda q: np.polyval(row, q) - p, grid[first - 1], grid[first])
            assert plant.pump.flow(p, level) == pytest.approx(ref, abs=2e-3)
    # PWM 20: shut-off pressure a0 = 14.81 kPa; no flow above it
    assert plant.pump.flow(20.0, 20.0) == 0.0 and plant.pump.flow(5.0, 20.0) > 0.0


def test_pump_map_is_physical(plant):
    p = np.linspace(0, 120, 61)       # the loop's range (pump/valve rated 100 kPa)
    u = np.linspace(0, 100, 41)
    q = np.array([[plant.pump.flow(pk, uk) for uk in u] for pk in p])
    assert np.all(q >= 0) and np.all(q[:, u <= 10] == 0)
    assert np.all(np.diff(q, axis=0) <= 1e-12)               # less flow at higher back pressure
    assert np.all(np.diff(q[:, u >= 30], axis=1) >= -1e-12)  # more flow at higher duty
    assert plant.pump.flow(50.0, 100.0) == pytest.approx(1.685, abs=2e-3)


def test_valve_follows_eq8_and_vanishes_at_zero():
    v = SolenoidValve()
    for x in (5.0, 50.0, 120.0):
        assert v.flow(x) == pytest.approx(np.polyval(v.coef, x))
    assert v.flow(0.0) == 0.0 and v.flow(-3.0) == 0.0
    assert v.flow(1.0) == pytest.approx(0.5 * np.polyval(v.coef, 1.0))
    assert v.flow(400.0) == v.flow(200.0)
    assert 8.0 < v.flow(80.0) < 10.0                         # L/min, the negative-lead reading


def test_sealed_system_conserves_gas(plant):
    sealed = plant.with_(leak_conductance=0.0)
    s = sealed.initial_state(0.0)
    s = type(s)(60.0, 20.0, 0.0)                             # unequal pressures, pump off
    for _ in range(2000):
        s = sealed.step(s, 0.0, 1e-3)
    v_acc, v_ch = sealed.accumulator_ml, sealed.chamber_ml
    assert v_acc * s.p_acc_kpa + v_ch * s.p_chamber_kpa == pytest.approx(v_acc * 60 + v_ch * 20)
    assert s.p_acc_kpa == pytest.approx(s.p_chamber_kpa, abs=1e-6)


def test_full_pwm_filling_rate_matches_pump_flow(plant):
    sealed = plant.with_(leak_conductance=0.0, pump_tau_s=0.0)
    res = run_pressure_loop(sealed, Hold([100.0] * 500), np.zeros(500), p0_kpa=30.0)
    total = sealed.accumulator_ml + sealed.chamber_ml
    gained = total * (res.p_acc_kpa[-1] * sealed.accumulator_ml / total
                      + res.p_chamber_kpa[-1] * sealed.chamber_ml / total - 30.0)
    q = np.array([sealed.pump.flow(p, 100.0) for p in res.p_acc_kpa[:-1]]) * 1000 / 60
    assert gained == pytest.approx(sealed.p_atm_kpa * np.sum(q) * 1e-3, rel=1e-9)


def test_euler_at_1khz_is_converged(plant):
    u = [100.0] * 800 + [0.0] * 400 + [-100.0] * 800
    s1 = s2 = plant.initial_state(10.0)
    for x in u:
        s1, s2 = plant.step(s1, x, 1e-3), plant.step(s2, x, 1e-3, substeps=20)
    assert s1.p_chamber_kpa == pytest.approx(s2.p_chamber_kpa, rel=2e-3)
    assert s1.p_acc_kpa == pytest.approx(s2.p_acc_kpa, rel=2e-3)


def test_simulate_matches_stepping_the_plant(plant):
    target = np.r_[np.full(300, 30.0), np.full(300, 10.0)]
    pid = PID(20.0, 30.0, form="incremental", u_min=-100, u_max=100)
    res = run_pressure_loop(plant, pid, target, p0_kpa=20.0)
    pid.reset()
    s = plant.initial_state(20.0)
    for k, r in enumerate(target):
        assert s.p_chamber_kpa == pytest.approx(res.p_chamber_kpa[k], rel=1e-12, abs=1e-12)
        u = max(-100.0, min(100.0, pid.command(r, s.p_chamber_kpa, 1e-3)))
        assert u == pytest.approx(res.u_pct[k], rel=1e-12, abs=1e-12)
        s = plant.step(s, u, 1e-3)


def test_closed_loop_tracks_and_vents(plant):
    t = np.arange(0, 30, 1e-3)
    r = square_signal(t, 20.0, 60.0, 10.0)
    res = run_pressure_loop(plant, PID(20.0, 30.0, form="incremental", u_min=-100, u_max=100), r, p0_kpa=20.0)
    at = lambda s: res.p_chamber_kpa[int(s / 1e-3)]  # noqa: E731
    assert at(19.9) == pytest.approx(60.0, abs=0.5) and at(29.9) == pytest.approx(20.0, abs=0.5)
    assert res.u_pct.min() < 0                              # the valve was used to deflate
    frame = res.to_frame()
    assert list(frame.columns) == ["t_s", "target_kPa", "p_meas_kPa", "p_chamber_kPa", "p_acc_kPa", "u_pct"]


def test_noise_needs_a_seed_and_is_reproducible(plant):
    noisy = plant.with_(noise_kpa=0.2)
    pid = PID(5.0, 5.0, form="incremental", u_min=-100, u_max=100)
    with pytest.raises(ValueError, match="seed"):
        run_pressure_loop(noisy, pid, np.full(10, 20.0))
    a = run_pressure_loop(noisy, pid, np.full(500, 20.0), p0_kpa=20.0, seed=1)
    b = run_pressure_loop(noisy, pid, np.full(500, 20.0), p0_kpa=20.0, seed=1)
    np.testing.assert_array_equal(a.p_meas_kpa, b.p_meas_kpa)
    assert np.std(a.p_meas_kpa - a.p_chamber_kpa) == pytest.approx(0.2, rel=0.15)


def test_reference_signals():
    t = np.arange(0, 50, 0.5)
    s = step_signal(t)
    assert s[0] == 10 and s.max() == 90 and np.all(np.diff(s) >= 0)
    assert np.count_nonzero(np.diff(s)) == 8
    q = square_signal(t)
    assert set(q) == {20.0, 80.0} and q[t.tolist().index(10.0)] == 80.0


def test_grid_tune_picks_lowest_cost_and_records_all():
    r = grid_tune(lambda a, b: a * 10 + b, {"a": [3, 1, 2], "b": [5, 0]}, lambda c: abs(c - 21))
    assert r.params == {"a": 2, "b": 0} and r.cost == 1 and len(r.table) == 6
    with pytest.raises(RuntimeError):
        grid_tune(lambda a: a, {"a": [1]}, lambda c: math.nan)


def test_pump_table_validation(tmp_path):
    bad = tmp_path / "t3.csv"
    text = (paths.paper_dir() / "seed002_table3.csv").read_text().replace("187.24", "x")
    bad.write_text(text)
    with pytest.raises(ValueError, match=r"t3.csv: data row 1, column 'a0_kPa'"):
        read_pump_table(bad)
    frame = pd.read_csv(paths.paper_dir() / "seed002_table3.csv", comment="#")
    assert MicroPump(frame.pwm_pct.to_numpy()[::-1], frame.iloc[::-1, 1:6].to_numpy()).flow(50, 100) > 0
    with pytest.raises(ValueError, match="accumulator_ml"):
        PressureLoopPlant.seed002(accumulator_ml=0.0)
