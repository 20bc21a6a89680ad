"""PID: both forms against literal seed 002 Eq. 11/13, anti-windup, derivative options, clock."""

import math

import numpy as np
import pytest

from softact.control import PID, Controller, PIDGains


def errors(n=200, seed=0):
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(0, 0.3, n))


@pytest.mark.parametrize("derivative_on", ["error", "measurement"])
@pytest.mark.parametrize("d_tau", [0.0, 0.05])
def test_positional_and_incremental_agree_unsaturated(derivative_on, d_tau):
    rng = np.random.default_rng(3)
    target = np.repeat(rng.uniform(-2, 2, 10), 20)
    meas = errors(200, 4)
    kw = dict(kp=1.3, ki=0.7, kd=0.05, dt=0.01, derivative_on=derivative_on, d_tau=d_tau, u0=0.4)
    pos, inc = PID(**kw, form="positional"), PID(**kw, form="incremental")
    a = [pos.command(r, y) for r, y in zip(target, meas)]
    b = [inc.command(r, y) for r, y in zip(target, meas)]
    np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10)


def test_incremental_is_seed002_eq13_with_discrete_gains():
    kp, ki, kd, T = 2.0, 5.0, 0.02, 0.001
    e = errors(300, 1)
    gains = PIDGains(kp, ki, kd)
    Kp, Ki, Kd = gains.discrete(T)
    assert (Ki, Kd) == (ki * T, kd / T)
    u, e1, e2, ref = 0.0, 0.0, 0.0, []
    for ek in e:                                   # Eq. 13, verbatim
        u += Kp * (ek - e1) + Ki * ek + Kd * (ek - 2 * e1 + e2)
        ref.append(u)
        e1, e2 = ek, e1
    pid = PID(kp, ki, kd, dt=T, form="incremental")
    got = [pid.command(ek, 0.0) for ek in e]       # target e, measurement 0
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-9)


def test_positional_is_seed002_eq11():
    kp, ti, td, T = 1.5, 0.4, 0.03, 0.01
    e = errors(100, 2)
    ref = [kp * (e[k] + T / ti * e[:k + 1].sum() + td / T * (e[k] - (e[k - 1] if k else 0.0)))
           for k in range(e.size)]
    pid = PID(kp, kp / ti, kp * td, dt=T)
    np.testing.assert_allclose([pid.command(x, 0.0) for x in e], ref, rtol=1e-10, atol=1e-10)


def integrator_step(pid, n=3000, dt=0.01):
    """Plant y' = u, step target 1 from 0; the output limit is +-1."""
    y, ys = 0.0, []
    for _ in range(n):
        u = pid.command(1.0, y, dt)
        y += u * dt
        ys.append(y)
    return np.array(ys)


def test_anti_windup_reduces_overshoot():
    kw = dict(kp=2.0, ki=4.0, u_min=-1.0, u_max=1.0)
    over = {aw: integrator_step(PID(**kw, anti_windup=aw)).max() - 1.0
            for aw in ("none", "clamp", "backcalc")}
    inc = integrator_step(PID(**kw, form="incremental")).max() - 1.0
    assert over["none"] > 0.5
    assert over["clamp"] < 0.5 * over["none"] and over["backcalc"] < 0.5 * over["none"]
    assert inc < 0.5 * over["none"]


def test_output_limits_hold():
    pid = PID(100.0, 50.0, 1.0, dt=0.01, u_min=-3.0, u_max=2.0, anti_windup="none")
    out = [pid.command(r, 0.0) for r in np.linspace(-5, 5, 100)]
    assert min(out) >= -3.0 and max(out) <= 2.0


def test_derivative_on_measurement_has_no_setpoint_kick():
    d_err = PID(0.0, 0.0, 1.0, dt=0.1)
    d_meas = PID(0.0, 0.0, 1.0, dt=0.1, derivative_on="measurement")
    assert d_err.command(0.0, 0.0) == 0.0 and d_meas.command(0.0, 0.0) == 0.0
    assert d_err.command(1.0, 0.0) == pytest.approx(10.0)     # kd * de/dt
    assert d_meas.command(1.0, 0.0) == 0.0
    assert d_meas.command(1.0, 0.5) == pytest.approx(-5.0)    # -kd * dy/dt


def test_injected_clock_gives_the_same_as_explicit_dt():
    times = [0.0, 0.01, 0.025, 0.03, 0.06]
    it = iter(times)
    clocked = PID(1.0, 2.0, 0.01, clock=lambda: next(it), dt=0.01)
    explicit = PID(1.0, 2.0, 0.01)
    dts = [0.01] + list(np.diff(times))
    e = [0.5, 0.4, 0.2, 0.1, 0.0]
    a = [clocked.command(x, 0.0) for x in e]
    b = [explicit.command(x, 0.0, dt) for x, dt in zip(e, dts)]
    np.testing.assert_allclose(a, b)


def test_reset_and_bumpless_gain_change():
    pid = PID(1.0, 1.0, dt=0.1, form="incremental")
    first = [pid.command(1.0, 0.0) for _ in range(5)]
    pid.reset()
    assert [pid.command(1.0, 0.0) for _ in range(5)] == first
    u = pid.command(1.0, 0.0)
    pid.set_gains(10.0, 1.0)          # constant error: a kp change does not bump the output
    assert pid.command(1.0, 0.0) == pytest.approx(u + 0.1)


def test_interface_and_errors():
    pid = PID(1.0, dt=0.1)
    assert isinstance(pid, Controller)
    with pytest.raises(ValueError, match="measurement"):
        pid.command(1.0)
    with pytest.raises(ValueError, match="no dt"):
        PID(1.0).command(1.0, 0.0)
    with pytest.raises(ValueError, match="form"):
        PID(1.0, form="velocity")
    with pytest.raises(ValueError, match="u0"):
        PID(1.0, u_min=0.0, u_max=1.0, u0=2.0)
    with pytest.raises(ValueError, match="finite"):
        pid.command(math.nan, 0.0)
    with pytest.raises(ValueError, match="first sample with a clock"):
        PID(1.0, clock=lambda: 0.0).command(1.0, 0.0)
