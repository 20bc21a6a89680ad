"""Membrane inflation: equilibrium checks, energy consistency, sphere limit, independent Ritz reference."""

import contextlib
import ctypes
import glob
import math
import os

import numpy as np
import pytest
from scipy import optimize

from softact.materials.membrane import (calibrate_plateau, cap_pressure, inflation_curve,
                                        snap_through, solve_membrane, sphere_limit_stretch,
                                        sphere_pressure)

def yeoh_energy(i1, c, derivative=0):
    """Yeoh strain energy ``W(I1) = sum_i c_i (I1 - 3)^i``, or ``dW/dI1`` (``derivative=1``)."""
    x = np.asarray(i1, dtype=float) - 3.0
    out = np.zeros_like(x)
    for i, ci in enumerate(np.asarray(c, dtype=float), start=1):
        out = out + (ci * x**i if derivative == 0 else i * ci * x ** (i - 1))
    return out


def cap_volume(h, a):
    """Volume under a spherical cap of apex height ``h`` over radius ``a``."""
    return np.pi * h * (3.0 * a**2 + h**2) / 6.0


YEOH = [0.1, 0.002]
SNAP = [0.05, -0.001, 5e-5]       # softening then stiffening: pressure max, valley, rise


@pytest.mark.parametrize("lam0", [1.05, 1.4, 2.2, 3.0])
def test_vertical_force_balance_at_clamp_and_every_radius(lam0):
    s = solve_membrane(lam0, YEOH)
    assert abs(s.clamp_force_residual) < 1e-8
    # cap cut at any radius: 2 pi r T1 sin(phi) = p pi r^2 (a first integral, not used by the ODE)
    t1 = s.meridional_tension
    ratio = 2 * s.r[1:] * t1[1:] * np.sin(s.angle[1:]) / (s.pressure * s.r[1:] ** 2)
    np.testing.assert_allclose(ratio, 1.0, atol=1e-8)
    assert s.stretch_circumferential[-1] == pytest.approx(1.0, abs=1e-9)
    assert s.r[-1] == pytest.approx(10.0, rel=1e-9) and s.z[-1] == 0.0


@pytest.mark.parametrize("c", [YEOH, SNAP, [0.1]])
@pytest.mark.parametrize("lam0", [1.2, 1.8, 2.6])
def test_energy_derivative_is_pressure(c, lam0):
    d = 1e-4
    lo, hi, mid = (solve_membrane(lam0 + k * d, c) for k in (-1, 1, 0))
    assert (hi.energy - lo.energy) / (hi.volume - lo.volume) == pytest.approx(mid.pressure, rel=1e-6)


def test_converged_in_step_count():
    a, b = solve_membrane(2.0, SNAP, n_steps=3000), solve_membrane(2.0, SNAP, n_steps=6000)
    assert a.pressure == pytest.approx(b.pressure, rel=1e-9)
    assert a.apex_height == pytest.approx(b.apex_height, rel=1e-9)


def test_neo_hookean_sphere_peaks_at_seventh_root():
    assert sphere_limit_stretch([0.3]) == pytest.approx(7 ** (1 / 6), rel=1e-9)
    lam = np.linspace(1.01, 4, 50)
    np.testing.assert_allclose(sphere_pressure(lam, [0.3], radius=5.0, thickness=0.2),
                               4 * 0.3 * 0.2 / 5.0 * (1 / lam - lam ** -7.0), rtol=1e-12)
    # a stiffening Yeoh term delays the peak, and a strong one removes it
    assert 7 ** (1 / 6) < sphere_limit_stretch([0.3, 0.003]) < 1.5
    assert math.isnan(sphere_limit_stretch([0.3, 0.3]))  # stiff enough: monotone


def test_cap_pressure_is_energy_derivative_of_the_cap():
    c, a, hthk = SNAP, 10.0, 0.5
    h = np.linspace(1.0, 20.0, 12)
    d = 1e-5

    def energy(x):
        lam = np.sqrt(1 + (x / a) ** 2)
        return math.pi * a ** 2 * hthk * yeoh_energy(2 * lam ** 2 + lam ** -4, c)

    dedv = (energy(h + d) - energy(h - d)) / (cap_volume(h + d, a) - cap_volume(h - d, a))
    np.testing.assert_allclose(cap_pressure(h, c, a, hthk), dedv, rtol=1e-6)


@contextlib.contextmanager
def _one_blas_thread():
    """The Ritz minimiser does thousands of tiny BLAS calls; on a loaded 2-core machine
    OpenBLAS's spinning worker threads make it 30x slower, so run it on one thread."""
    libs = []
    root = os.path.dirname(os.path.dirname(np.__file__))      # site-packages
    names = (("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
             ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
             ("openblas_get_num_threads", "openblas_set_num_threads"))
    for path in glob.glob(os.path.join(root, "*.libs", "*openblas*")):
        lib = ctypes.CDLL(path)          # the already loaded library, not a second copy
        for get, put in names:
            if hasattr(lib, get) and hasattr(lib, put):
                libs.append((getattr(lib, put), getattr(lib, get)()))
                getattr(lib, put)(1)
                break
    try:
        yield
    finally:
        for put, n in libs:
            put(n)


def _ritz_height(c, p, a, thick, n, start):
    """Independent reference: minimise E - pV over a polygonal meridian of n segments.

    ``start`` (a MembraneShape) gives the first guess; the minimiser then moves to the discrete
    optimum, which differs from the exact shape by O(1/n^2).
    """
    rho = np.linspace(0.0, a, n + 1)
    drho = np.diff(rho)
    pm = 0.5 * (rho[1:] + rho[:-1])

    def unpack(x):
        return np.concatenate([[0.0], x[:n - 1], [a]]), np.concatenate([x[n - 1:], [0.0]])

    def fun(x):
        r, z = unpack(x)
        dr, dz = np.diff(r), np.diff(z)
        length = np.hypot(dr, dz)
        l1, l2 = length / drho, 0.5 * (r[1:] + r[:-1]) / pm
        i1 = l1 ** 2 + l2 ** 2 + (l1 * l2) ** -2.0
        wi = yeoh_energy(i1, c, derivative=1)
        w1 = wi * 2 * (l1 - l1 ** -3.0 * l2 ** -2.0)
        w2 = wi * 2 * (l2 - l1 ** -2.0 * l2 ** -3.0)
        k = 2 * math.pi * thick * pm * drho
        energy = np.sum(k * yeoh_energy(i1, c))
        ring = math.pi * (r[1:] ** 2 + r[1:] * r[:-1] + r[:-1] ** 2) / 3
        vol = np.sum(ring * (z[:-1] - z[1:]))
        gr, gz = np.zeros(n + 1), np.zeros(n + 1)
        a1 = k * w1 / (length * drho)          # dE/d(dr) = a1 dr, dE/d(dz) = a1 dz
        gr[1:] += a1 * dr
        gr[:-1] -= a1 * dr
        gz[1:] += a1 * dz
        gz[:-1] -= a1 * dz
        b = k * w2 / (2 * pm)
        gr[1:] += b
        gr[:-1] += b
        dzs = z[:-1] - z[1:]
        gr[1:] -= p * math.pi * (2 * r[1:] + r[:-1]) / 3 * dzs
        gr[:-1] -= p * math.pi * (r[1:] + 2 * r[:-1]) / 3 * dzs
        gz[:-1] -= p * ring
        gz[1:] += p * ring
        return energy - p * vol, np.concatenate([gr[1:n], gz[:n]])

    x0 = np.concatenate([np.interp(rho[1:n], start.rho, start.r), np.interp(rho[:n], start.rho, start.z)])
    res = optimize.minimize(fun, x0, jac=True, method="L-BFGS-B",
                            options={"maxiter": 20000, "ftol": 1e-15, "gtol": 1e-12})
    return unpack(res.x)[1][0]


def test_shooting_matches_independent_energy_minimisation():
    s = solve_membrane(1.25, YEOH)          # on the rising branch: stable under pressure control
    with _one_blas_thread():
        h40, h80 = (_ritz_height(YEOH, s.pressure, 10.0, 0.5, n, s) for n in (40, 80))
    assert h80 == pytest.approx(s.apex_height, rel=3e-4)
    # second-order convergence: the Richardson extrapolation lands on the shooting solution
    assert (4 * h80 - h40) / 3 == pytest.approx(s.apex_height, rel=5e-5)


def test_curve_shows_limit_point_and_snap_through():
    cur = inflation_curve(np.linspace(1.02, 4.0, 60), SNAP)
    snap = snap_through(cur.apex_height, cur.pressure)
    assert snap is not None
    assert snap.h_limit < snap.h_valley < snap.h_jump
    assert snap.p_valley < snap.p_limit
    assert np.all(np.diff(cur.apex_height) > 0) and np.all(np.diff(cur.volume) > 0)
    # neo-Hookean: a pressure maximum, then falling to the end: no valley, no jump
    nh = inflation_curve(np.linspace(1.05, 3.0, 25), [0.1])
    s = snap_through(nh.apex_height, nh.pressure)
    assert s is not None and math.isnan(s.h_valley) and math.isnan(s.h_jump)
    assert 10.0 < s.h_limit < 13.0


def test_small_deflection_follows_membrane_cube_law():
    # without bending stiffness p ~ h^3 as h -> 0 (Hencky); the cap approximation too
    s1, s2 = solve_membrane(1.00005, YEOH), solve_membrane(1.0002, YEOH)
    k1, k2 = s1.pressure / s1.apex_height ** 3, s2.pressure / s2.apex_height ** 3
    assert k1 == pytest.approx(k2, rel=2e-3)
    c1 = cap_pressure(s1.apex_height, YEOH) / s1.apex_height ** 3
    c2 = cap_pressure(s2.apex_height, YEOH) / s2.apex_height ** 3
    assert c1 == pytest.approx(c2, rel=2e-3) and 0.5 < c1 / k1 < 1.0


def test_input_validation():
    with pytest.raises(ValueError, match="apex_stretch"):
        solve_membrane(1.0, YEOH)
    with pytest.raises(ValueError, match="C10"):
        solve_membrane(1.5, [-0.1])
    with pytest.raises(ValueError, match="strictly increasing"):
        inflation_curve([1.2, 1.1], YEOH)
    with pytest.raises(ValueError, match="radius"):
        cap_pressure(1.0, YEOH, radius=0.0)


def test_pressure_scales_with_coefficients_heights_do_not():
    a, b = solve_membrane(1.7, SNAP), solve_membrane(1.7, [3 * x for x in SNAP])
    assert b.pressure == pytest.approx(3 * a.pressure, rel=1e-10)
    assert b.apex_height == pytest.approx(a.apex_height, rel=1e-10)


def test_calibrate_plateau_places_the_snap_through():
    fit = calibrate_plateau(0.008, 9.0, 15.0, model="cap")
    h = np.linspace(1e-3, 30.0, 6000)
    snap = snap_through(h, cap_pressure(h, fit.c))
    assert snap.p_limit == pytest.approx(0.008, rel=1e-4)
    assert snap.h_limit == pytest.approx(9.0, abs=0.01) and snap.h_jump == pytest.approx(15.0, abs=0.01)
    assert fit.c[0] > 0 and fit.c[2] > fit.c[1] ** 2 / (3 * fit.c[0])      # dW/dI1 > 0 throughout
    with pytest.raises(ValueError, match="h_start < h_end"):
        calibrate_plateau(0.008, 15.0, 9.0)
