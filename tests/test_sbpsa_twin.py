"""The SBPSA twin against independent references, its workspace, and its log files."""

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator
from scipy.linalg import expm

from softact.hysteresis import operators as ops
from softact.control.pid import PID
from softact.plants import sbpsa as tm
from softact.protocols.seed001 import SINE_CASES, TRIANGLE_CASES
from softact.protocols.seed001 import A_D_MM
from softact.plants.sbpsa import SBPSATwin, TwinPlant, read_tip_log, drive, write_tip_log
from softact.identify.excitation import EQ17, sine_sweep

TWIN = SBPSATwin()


def ref_twin(twin, u, n_sub):
    """Plain-Python twin: the valve's inner loop is softact's PID, then operators.pcpi, creep,
    PCHIP map and the matrix exponential of each axis, one integration step at a time."""
    h = twin.dt_sim_s
    pid = PID(twin.valve_kp, twin.valve_ki, dt=h, u_min=0.0, u_max=1.0, anti_windup="clamp")
    pchip = PchipInterpolator(twin.map_mu_bar, np.column_stack(
        [twin.map_x_mm, twin.map_y_mm, twin.map_z_mm]), axis=0)
    p, plays, creep = 0.0, np.zeros(len(twin.hyst_r_bar)), 0.0
    axes = np.column_stack([pchip(0.0), np.zeros(3)])
    decay = []
    for f, z in zip(twin.f_hz, twin.zeta):
        w = 2 * np.pi * f
        decay.append(expm(np.array([[0.0, 1.0], [-w * w, -2 * z * w]]) * h))
    out_p, out_y = [], []
    for uk in u:
        out_p.append(p)
        out_y.append(axes[:, 0].copy())
        for _ in range(n_sub):
            v = pid.command(uk, p)
            p_inf = twin.p_supply_bar * v
            p = p_inf + (p - p_inf) * np.exp(-h / twin.valve_tau_s)
            mu_h, plays = ops.pcpi([p], twin.hyst_r_bar, twin.hyst_w, twin.hyst_q, plays)
            mu_h = float(mu_h[0])
            creep = twin.creep_gain * mu_h + (creep - twin.creep_gain * mu_h) * np.exp(
                -h / twin.creep_tau_s)
            target = pchip(np.clip(mu_h + creep, twin.map_mu_bar[0], twin.map_mu_bar[-1]))
            for a in range(3):
                # exact response to a held input: x' = A (x - x_eq), x_eq = (target, 0)
                x_eq = np.array([target[a], 0.0])
                axes[a] = x_eq + decay[a] @ (axes[a] - x_eq)
    return np.array(out_p), np.array(out_y)


def test_kernel_matches_the_plain_python_twin():
    u = np.concatenate([np.full(8, 0.25), np.full(6, 0.05), np.linspace(0.1, 0.3, 6)])
    log, _ = drive(TWIN, u)
    p_ref, y_ref = ref_twin(TWIN, u, TWIN.substeps)
    np.testing.assert_allclose(log.p_meas_bar, p_ref, atol=1e-12)
    np.testing.assert_allclose(log.y_true_mm, y_ref, atol=1e-9)


def test_steady_state_is_the_map_of_the_hysteresis_plus_creep():
    p_hold = 0.17
    log, state = drive(TWIN, np.full(4000, p_hold))            # 40 s: valve, axes, creep settle
    mu_h, _ = ops.pcpi([p_hold], TWIN.hyst_r_bar, TWIN.hyst_w, TWIN.hyst_q)
    mu = float(mu_h[0]) * (1 + TWIN.creep_gain)
    assert state.p_bar == pytest.approx(p_hold, abs=1e-9)
    np.testing.assert_allclose(state.y_mm, TWIN.map_mm(mu), atol=1e-3)


def test_hysteresis_depends_on_the_direction():
    up, _ = drive(TWIN, np.concatenate([np.linspace(0, 0.15, 1500), np.full(500, 0.15)]))
    down, _ = drive(TWIN, np.concatenate([np.linspace(0, 0.3, 1500),
                                             np.linspace(0.3, 0.15, 1500), np.full(500, 0.15)]))
    gap = down.y_true_mm[-1] - up.y_true_mm[-1]
    assert gap[1] > 5.0 and gap[2] < -2.0          # further along the curve after unloading


def test_workspace_covers_the_seed001_targets():
    np.testing.assert_allclose(TWIN.map_mm(0.12), A_D_MM, atol=1e-12)
    t = np.arange(0, 2 * EQ17["T0_s"], 0.05)
    log, _ = drive(TWIN, sine_sweep(t))
    y = log.y_true_mm[t > 20]
    lo, hi = y.min(axis=0), y.max(axis=0)
    for case in SINE_CASES + TRIANGLE_CASES:
        ref = case.reference(np.linspace(0, 10, 501))[:, case.axis]
        assert lo[case.axis] < ref.min() and ref.max() < hi[case.axis], case.name


def test_plant_steps_equal_one_simulation_and_noise_is_seeded():
    u = np.linspace(0.0, 0.3, 50)
    log, state = drive(TWIN, u, rng=5)
    plant = TwinPlant(TWIN, rng=5)
    p, y = [], []
    for uk in u:
        pk, yk = plant.measure()
        p.append(pk)
        y.append(yk)
        plant.apply(uk)
    np.testing.assert_allclose(plant.state.y_mm, state.y_mm, atol=1e-12)
    assert np.abs(np.array(y) - log.y_true_mm).max() < 6 * TWIN.mocap_noise_mm
    again, _ = drive(TWIN, u, rng=5)
    other, _ = drive(TWIN, u, rng=6)
    np.testing.assert_array_equal(again.y_mm, log.y_mm)
    assert not np.array_equal(other.y_mm, log.y_mm)
    noise = log.y_mm - log.y_true_mm
    assert noise.std() == pytest.approx(TWIN.mocap_noise_mm, rel=0.2)


def test_continuing_a_run_from_its_state():
    u = np.linspace(0.0, 0.3, 60)
    whole, _ = drive(TWIN, u)
    first, state = drive(TWIN, u[:25])
    second, _ = drive(TWIN, u[25:], state, t0=first.t_s[-1] + TWIN.dt_s)
    np.testing.assert_allclose(second.y_true_mm, whole.y_true_mm[25:], atol=1e-12)
    np.testing.assert_allclose(second.t_s, whole.t_s[25:])


@pytest.mark.parametrize("change, match", [
    ({"hyst_w": (0.5,)}, "weights for 8 thresholds"),
    ({"hyst_r_bar": (0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08)}, "start at 0"),
    ({"map_x_mm": (24.0, 28.0, 35.6, 30.0, 67.0, 84.0, 95.0)}, "strictly monotone"),
    ({"mocap_hz": 300.0}, "whole number"),
    ({"valve_tau_s": 0.0}, "valve_tau_s"),
])
def test_bad_parameters(change, match):
    with pytest.raises(ValueError, match=match):
        SBPSATwin(**change)


def test_bad_command():
    with pytest.raises(ValueError, match="index 2"):
        drive(TWIN, [0.1, 0.1, np.nan])
    with pytest.raises(ValueError, match="t = 0.0 s"):
        TwinPlant(TWIN).apply(np.inf)


def test_log_round_trip(tmp_path):
    log, _ = drive(TWIN, np.linspace(0.0, 0.2, 30), rng=1)
    path = write_tip_log(log, tmp_path / "run.csv")
    back = read_tip_log(path)
    np.testing.assert_allclose(back.t_s, log.t_s, atol=1e-4)
    np.testing.assert_allclose(back.y_mm, log.y_mm, rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(back.p_meas_bar, log.p_meas_bar, rtol=1e-5, atol=1e-9)
    assert path.read_text().splitlines()[0] == ",".join(tm.TIP_LOG_COLUMNS)


@pytest.mark.parametrize("text, match", [
    ("t_s,p_cmd_bar,p_meas_bar,x_mm,y_mm\n0,0,0,1,2\n", r"row 1: missing column\(s\) \['z_mm'\]"),
    ("t_s,p_cmd_bar,p_meas_bar,x_mm,y_mm,z_mm\n0,0,0,1,2,3\n0.01,0,abc,1,2,3\n",
     "row 3, column 'p_meas_bar': not a number"),
    ("t_s,p_cmd_bar,p_meas_bar,x_mm,y_mm,z_mm\n0,0,0,1,2,3\n0.01,0,0,1,2,nan\n",
     "row 3, column 'z_mm': non-finite"),
    ("t_s,p_cmd_bar,p_meas_bar,x_mm,y_mm,z_mm\n0,0,0,1,2,3\n0,0,0,1,2,3\n",
     "row 3, column 't_s': time does not increase"),
    ("t_s,p_cmd_bar,p_meas_bar,x_mm,y_mm,z_mm\n", "no data rows"),
])
def test_read_log_names_file_row_and_column(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=match) as info:
        read_tip_log(path)
    assert str(path) in str(info.value)
