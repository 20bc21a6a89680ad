"""Sliding-mode controller: boundary-layer PI equivalence, rate limit, limits, convergence."""

import math

import numpy as np
import pytest

from softact.control.pid import PID
from softact.control.smc import SlidingMode


def test_inside_the_boundary_layer_it_is_a_pi_controller():
    lam, eta, phi, dt = 12.0, 0.3, 1.2, 0.01
    smc = SlidingMode(lam, eta, phi, dt=dt)
    errors = 0.01 * np.sin(np.arange(200) * 0.05)          # |s| < phi all along
    u = [smc.command(e, 0.0) for e in errors]
    # u_k = u_{k-1} + dt eta/phi (de/dt + lam e) = (eta/phi)(e_k - e_0) + dt lam eta/phi sum e
    kp, ki = eta / phi, lam * eta / phi
    ref = kp * (errors - errors[0]) + ki * dt * np.cumsum(errors)
    np.testing.assert_allclose(u, ref, atol=1e-12)
    pid = PID(kp, ki, dt=dt)                               # the same as the softact PID ...
    pid_u = np.array([pid.command(e, 0.0) for e in errors])
    np.testing.assert_allclose(np.array(u) + kp * errors[0], pid_u, atol=1e-12)  # ... up to kp e_0


def test_outside_the_boundary_layer_the_command_ramps_at_eta():
    smc = SlidingMode(5.0, 0.5, 0.1, dt=0.01)
    u = [smc.command(1.0, 0.0) for _ in range(50)]         # s = 5 >> phi
    np.testing.assert_allclose(np.diff(u), 0.005, atol=1e-15)
    down = [smc.command(-1.0, 0.0) for _ in range(3)]      # reversal: the rate changes sign
    np.testing.assert_allclose(np.diff([u[-1]] + down), [-0.005] * 3, atol=1e-15)
    assert smc.s < -smc.phi


def test_limits_without_windup():
    smc = SlidingMode(5.0, 1.0, 0.1, dt=0.01, u_min=0.0, u_max=0.2)
    for _ in range(200):
        smc.command(1.0, 0.0)
    assert smc.u == 0.2
    u = smc.command(-1.0, 0.0)                             # leaves the limit at once
    assert u == pytest.approx(0.19)


def test_reaches_the_surface_and_slides_to_the_target():
    lam, dt, tau = 4.0, 0.001, 0.05
    smc = SlidingMode(lam, eta=2.0, phi=0.05, dt=dt, de_tau=0.0)
    y, target = 0.0, 0.3
    t_hit, errs = None, []
    for k in range(6000):
        u = smc.command(target, y)
        y += dt / tau * (u - y)
        errs.append(target - y)
        if t_hit is None and abs(smc.s) < smc.phi:
            t_hit = k * dt
    assert t_hit is not None and t_hit < 1.0
    assert abs(errs[-1]) < 1e-4
    # on the surface the error decays about as exp(-lam t): one e-fold in ~1/lam
    k0 = int((t_hit + 0.5) / dt)
    ratio = errs[k0 + int(1 / lam / dt)] / errs[k0]
    assert ratio == pytest.approx(math.exp(-1), rel=0.35)


def test_reset_and_validation():
    smc = SlidingMode(5.0, 0.5, 0.1, dt=0.01, u0=0.05)
    smc.command(1.0, 0.0)
    smc.reset()
    assert (smc.u, smc.s) == (0.05, 0.0)
    bad = [({"lam": 0.0}, "lam"), ({"phi": -1.0}, "phi"), ({"eta": math.inf}, "eta")]
    for kwargs, match in bad:
        args = {"lam": 1.0, "eta": 1.0, "phi": 1.0, **kwargs}
        with pytest.raises(ValueError, match=match):
            SlidingMode(**args)
    with pytest.raises(ValueError, match="u0"):
        SlidingMode(1.0, 1.0, 1.0, u_min=0.0, u_max=1.0, u0=2.0)
    with pytest.raises(ValueError, match="needs a measurement"):
        SlidingMode(1.0, 1.0, 1.0, dt=0.1).command(1.0)
    with pytest.raises(ValueError, match="positive dt"):
        SlidingMode(1.0, 1.0, 1.0).command(1.0, 0.0)
