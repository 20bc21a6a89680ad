"""Inflation of a thin clamped circular Yeoh membrane, without finite elements.

Seed 000's ballooning actuator, a 0.5 mm TPE sheet clamped over a 20 mm orifice, shows a
pressure plateau near 0.08 bar (the snap-through). Two models:

* :func:`cap_pressure`: a spherical cap of apex height ``h`` over the clamp radius ``a`` with the
  uniform equibiaxial stretch ``lam = sqrt(1 + h^2/a^2)`` (its areal stretch), for which
  Laplace's law is exactly ``dE/dV`` of the cap energy;
* :func:`solve_membrane`: the exact axisymmetric membrane equations (Adkins and Rivlin 1952; Yang
  and Feng 1970) for a flat disc, integrated from the apex by RK4 in ``t = ln(rho/a)`` and shot
  on the pressure until the circumferential stretch is 1 at the clamp; parametrised by the apex
  stretch, the branch passes the pressure maximum (:func:`inflation_curve`, :func:`snap_through`).

Reference radius ``rho``, deformed radius ``r`` and height ``z``; meridional stretch ``l1``,
circumferential ``l2 = r/rho``; meridian angle ``phi`` from the horizontal. With ``W(l1, l2)`` per
unit reference volume, sheet thickness ``H`` and pressure ``p``::

    d(rho W_1)/d rho = W_2 cos(phi)                            (meridional equilibrium)
    (W_1/(l1 l2)) dphi/d rho + W_2 sin(phi)/(rho l1 l2) = p/H  (normal equilibrium)
    dr/d rho = l1 cos(phi),   dz/d rho = -l1 sin(phi)

Units: coefficients and pressure in MPa, lengths in mm, volume mm^3, energy N mm.

>>> s = solve_membrane(1.3, [0.1], radius=10.0, thickness=0.5)
>>> round(s.pressure * 1e3, 3), round(s.apex_height, 3)     # kPa, mm
(13.099, 6.38)
>>> abs(s.clamp_force_residual) < 1e-6
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np
from scipy import optimize
from tqdm import tqdm

from softact.materials.yeoh import _coefficients, yeoh_stress

__all__ = ["cap_pressure", "sphere_pressure", "sphere_limit_stretch", "MembraneShape",
           "InflationCurve", "SnapThrough", "solve_membrane", "inflation_curve", "snap_through",
           "PlateauFit", "calibrate_plateau"]

_RHO0 = 1e-4  # start of the integration (fraction of the clamp radius), series start below


def _coef3(c) -> np.ndarray:
    c = _coefficients(c)
    if c[0] <= 0:
        raise ValueError(f"C10 must be > 0 for a membrane that resists stretching, "
                         f"got {float(c[0])!r}")
    return np.concatenate([c, np.zeros(3 - c.size)])


def _geometry(radius: float, thickness: float) -> None:
    for name, v in (("radius", radius), ("thickness", thickness)):
        if not np.isfinite(v) or v <= 0:
            raise ValueError(f"{name} must be finite and > 0, got {v!r}")


def cap_pressure(apex_height, c, radius: float = 10.0, thickness: float = 0.5) -> np.ndarray:
    """Spherical-cap approximation of the inflation pressure (MPa) at apex height ``h`` (mm).

    ``p = 2 H P_eq(lam) / (lam R)`` with ``R = (a^2 + h^2) / (2 h)`` the cap radius and ``P_eq`` the
    equibiaxial nominal stress at ``lam = sqrt(1 + h^2/a^2)``; this equals ``dE/dV`` of the cap.

    >>> round(float(cap_pressure(10.0, [0.1])) * 1e3, 3)  # neo-Hookean, hemisphere, kPa
    17.5
    """
    _geometry(radius, thickness)
    h = np.asarray(apex_height, dtype=float)
    if np.any(~np.isfinite(h)) or np.any(h < 0):
        raise ValueError("apex_height must be finite and >= 0")
    lam = np.sqrt(1.0 + (h / radius) ** 2)
    p_eq = yeoh_stress(np.atleast_1d(lam), c, "equibiaxial").reshape(lam.shape)
    return 4.0 * thickness * p_eq * h / (lam * (radius**2 + h**2))


def sphere_pressure(stretch, c, radius: float = 10.0, thickness: float = 0.5) -> np.ndarray:
    """Inflation pressure of a thin spherical balloon, ``p = 2 H P_eq(lam) / (lam^2 R0)``;
    neo-Hookean: ``4 C10 H/R0 (1/lam - 1/lam^7)``, maximal at ``lam = 7**(1/6)``.

    >>> round(float(sphere_pressure(7 ** (1 / 6), [0.5], radius=1.0, thickness=1.0)), 6)
    1.239463
    """
    _geometry(radius, thickness)
    lam = np.asarray(stretch, dtype=float)
    p_eq = yeoh_stress(np.atleast_1d(lam), c, "equibiaxial").reshape(lam.shape)
    return 2.0 * thickness * p_eq / (lam**2 * radius)


def sphere_limit_stretch(c, stretch_max: float = 10.0) -> float:
    """Stretch of the first pressure maximum of a spherical balloon (NaN if none below max).

    >>> round(sphere_limit_stretch([0.5]), 9) == round(7 ** (1 / 6), 9)
    True
    """
    lam = np.linspace(1.0 + 1e-6, stretch_max, 4001)
    p = sphere_pressure(lam, c, 1.0, 1.0)
    inner = np.flatnonzero((p[1:-1] >= p[:-2]) & (p[1:-1] > p[2:]))
    if inner.size == 0:
        return float("nan")
    i = inner[0] + 1
    res = optimize.minimize_scalar(lambda x: -float(sphere_pressure(x, c, 1.0, 1.0)),
                                   bounds=(lam[i - 1], lam[i + 1]), method="bounded",
                                   options={"xatol": 1e-12})
    return float(res.x)


# ---------------------------------------------------------------------------------------------
# exact axisymmetric membrane: numba RK4 kernel in t = ln(rho / a)

@numba.njit(cache=True)
def _w_terms(l1, l2, c1, c2, c3):
    """W and its first and second partial derivatives in (l1, l2) of the Yeoh energy."""
    i1 = l1 * l1 + l2 * l2 + 1.0 / (l1 * l1 * l2 * l2)
    x = i1 - 3.0
    w = c1 * x + c2 * x * x + c3 * x * x * x
    wi = c1 + 2.0 * c2 * x + 3.0 * c3 * x * x
    wii = 2.0 * c2 + 6.0 * c3 * x
    d1 = 2.0 * (l1 - 1.0 / (l1 ** 3 * l2 * l2))
    d2 = 2.0 * (l2 - 1.0 / (l1 * l1 * l2 ** 3))
    d11 = 2.0 * (1.0 + 3.0 / (l1 ** 4 * l2 * l2))
    d12 = 4.0 / (l1 ** 3 * l2 ** 3)
    return w, wi * d1, wi * d2, wii * d1 * d1 + wi * d11, wii * d1 * d2 + wi * d12


@numba.njit(cache=True)
def _rhs(t, y, phat, c1, c2, c3, out):
    rho = math.exp(t)
    l1, l2, phi = y[0], y[1], y[2]
    w, w1, w2, w11, w12 = _w_terms(l1, l2, c1, c2, c3)
    cphi, sphi = math.cos(phi), math.sin(phi)
    dl2 = l1 * cphi - l2
    out[0] = (w2 * cphi - w1 - w12 * dl2) / w11
    out[1] = dl2
    out[2] = rho * phat * l1 * l2 / w1 - w2 * sphi / w1
    out[3] = rho * l1 * sphi
    out[4] = rho * rho * w
    out[5] = rho * rho * rho * l2 * l2 * l1 * sphi
    return w11


@numba.njit(cache=True)
def _store(traj, row, t, y):
    """Row ``row`` of the trajectory: ``t`` and the state ``y``, element by element (numba
    compiles an array-to-slice assignment with its shape-mismatch message: seconds of compile
    time for the same copy)."""
    traj[row, 0] = t
    for j in range(6):
        traj[row, 1 + j] = y[j]


@numba.njit(cache=True)
def _integrate(lam0, phat, c1, c2, c3, n_steps, store):
    """RK4 from rho0 to 1, stopping early if the state degrades (far too high a pressure);
    ``(trajectory, rho_stop)``: rows ``(t, l1, l2, phi, z, e_int, v_int)`` (the last alone
    unless ``store``), ``rho_stop`` 2.0 when the clamp is reached."""
    t0 = math.log(_RHO0)
    dt = -t0 / n_steps
    w, w1, w2, w11, w12 = _w_terms(lam0, lam0, c1, c2, c3)
    y = np.empty(6)
    y[0] = lam0
    y[1] = lam0
    y[2] = phat * lam0 * lam0 / (2.0 * w1) * _RHO0
    y[3] = 0.0
    y[4] = 0.5 * w * _RHO0 * _RHO0
    y[5] = 0.0
    rows = n_steps + 1 if store else 1
    traj = np.empty((rows, 7))
    _store(traj, 0, t0, y)
    k1 = np.empty(6)
    k2 = np.empty(6)
    k3 = np.empty(6)
    k4 = np.empty(6)
    tmp = np.empty(6)
    t = t0
    for step in range(n_steps):
        s1 = _rhs(t, y, phat, c1, c2, c3, k1)
        for j in range(6):
            tmp[j] = y[j] + 0.5 * dt * k1[j]
        s2 = _rhs(t + 0.5 * dt, tmp, phat, c1, c2, c3, k2)
        for j in range(6):
            tmp[j] = y[j] + 0.5 * dt * k2[j]
        s3 = _rhs(t + 0.5 * dt, tmp, phat, c1, c2, c3, k3)
        for j in range(6):
            tmp[j] = y[j] + dt * k3[j]
        s4 = _rhs(t + dt, tmp, phat, c1, c2, c3, k4)
        for j in range(6):
            tmp[j] = y[j] + dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        t_new = t + dt
        bad = not (s1 > 0.0 and s2 > 0.0 and s3 > 0.0 and s4 > 0.0)
        for j in range(6):
            if not math.isfinite(tmp[j]):
                bad = True
        if bad or tmp[0] <= 0.0 or tmp[1] <= 0.1 or tmp[2] >= math.pi:
            last = 0 if not store else step
            _store(traj, last, t, y)
            return traj[: last + 1], math.exp(t)
        for j in range(6):
            y[j] = tmp[j]
        t = t_new
        _store(traj, step + 1 if store else 0, t, y)
    return traj, 2.0


def _miss(lam0: float, phat: float, c: np.ndarray, n_steps: int) -> float:
    """Shooting residual ``l2(clamp) - 1``: smooth in the pressure, > 0 below the root.

    (``l2`` may dip below 1, circumferential compression, on the way to a solution; a
    degraded integration, which only happens far above the root, counts as -1.)
    """
    traj, rho_stop = _integrate(lam0, phat, c[0], c[1], c[2], n_steps, False)
    if rho_stop <= 1.0:
        return -1.0
    return traj[-1, 2] - 1.0


def _shoot(lam0: float, c: np.ndarray, n_steps: int, guess: float | None) -> float:
    """Pressure (scaled) that brings l2 to 1 at the clamp: bracket, then Brent's method."""
    if guess is not None and guess > 0:
        width = 0.01
        lo, hi = guess * (1 - width), guess * (1 + width)
        while _miss(lam0, lo, c, n_steps) <= 0 and lo > 0:   # lo overshoots: move down
            hi, width = lo, 4 * width
            lo = guess * (1 - width) if width < 1 else 0.0
        while _miss(lam0, hi, c, n_steps) > 0:                 # hi undershoots: move up
            lo, width = hi, 4 * width
            hi = guess * (1 + width)
            if width > 1e6:
                raise RuntimeError(f"no pressure bracket found for apex stretch {lam0}")
    else:
        lo, hi = 0.0, 4.0 * c[0] * (lam0 - 1.0)
        for _ in range(200):
            if _miss(lam0, hi, c, n_steps) < 0:
                break
            lo, hi = hi, 2.0 * hi
        else:
            raise RuntimeError(f"no pressure bracket found for apex stretch {lam0}")
    return optimize.brentq(lambda x: _miss(lam0, x, c, n_steps), lo, hi, xtol=1e-300,
                           rtol=1e-13, maxiter=200)


@dataclass(frozen=True)
class MembraneShape:
    """One equilibrium of the inflated clamped membrane (:func:`solve_membrane`).

    Profiles run from the apex (index 0) to the clamp; ``z`` is the height above the clamp
    plane. ``pressure`` MPa, lengths mm, ``volume`` mm^3, ``energy`` (stored strain energy) N mm.
    """

    apex_stretch: float
    pressure: float
    apex_height: float
    volume: float
    energy: float
    radius: float
    thickness: float
    rho: np.ndarray = field(repr=False)
    r: np.ndarray = field(repr=False)
    z: np.ndarray = field(repr=False)
    stretch_meridional: np.ndarray = field(repr=False)
    stretch_circumferential: np.ndarray = field(repr=False)
    angle: np.ndarray = field(repr=False)
    c: np.ndarray = field(repr=False)

    @property
    def meridional_tension(self) -> np.ndarray:
        """``T1 = H W_1 / l2``: meridional force per unit deformed length (N/mm)."""
        return np.array([self.thickness * _w_terms(a, b, *self.c)[1] / b
                         for a, b in zip(self.stretch_meridional, self.stretch_circumferential)])

    @property
    def clamp_force_residual(self) -> float:
        """``(2 pi a T1 sin(phi) - p pi a^2) / (p pi a^2)`` at the clamp: vertical equilibrium."""
        t1 = float(self.meridional_tension[-1])
        a = float(self.r[-1])
        return (2.0 * a * t1 * math.sin(float(self.angle[-1])) - self.pressure * a * a) / (
            self.pressure * a * a)


def solve_membrane(apex_stretch: float, c, radius: float = 10.0, thickness: float = 0.5,
                   n_steps: int = 3000, pressure_guess: float | None = None) -> MembraneShape:
    """Exact axisymmetric inflation of a flat clamped disc at a given apex stretch (> 1).

    ``c``: 1 to 3 Yeoh coefficients (MPa; one is neo-Hookean); ``radius``, ``thickness``: clamp
    radius and sheet thickness (mm); ``n_steps``: RK4 steps in ``ln(rho/a)`` from ``1e-4`` to 0
    (3000: relative errors ~1e-9); ``pressure_guess``: warm start of the shooting (MPa).
    """
    _geometry(radius, thickness)
    c3 = _coef3(c)
    lam0 = float(apex_stretch)
    if not np.isfinite(lam0) or lam0 <= 1.0:
        raise ValueError(f"apex_stretch must be finite and > 1, got {apex_stretch!r}")
    if int(n_steps) < 100:
        raise ValueError(f"n_steps must be >= 100, got {n_steps!r}")
    scale = radius / thickness
    guess = None if pressure_guess is None else float(pressure_guess) * scale
    phat = _shoot(lam0, c3, int(n_steps), guess)
    traj, _ = _integrate(lam0, phat, c3[0], c3[1], c3[2], int(n_steps), True)
    rho = np.exp(traj[:, 0])
    l1, l2, phi, zint, eint, vint = traj[:, 1:].T
    h = float(radius * zint[-1])
    return MembraneShape(
        apex_stretch=lam0, pressure=float(phat / scale), apex_height=h,
        volume=float(math.pi * radius**3 * vint[-1]),
        energy=float(2.0 * math.pi * thickness * radius**2 * eint[-1]),
        radius=radius, thickness=thickness, rho=radius * rho, r=radius * rho * l2,
        z=h - radius * zint, stretch_meridional=l1, stretch_circumferential=l2, angle=phi, c=c3,
    )


@dataclass(frozen=True)
class InflationCurve:
    """Pressure against apex height along the inflation branch (:func:`inflation_curve`)."""

    apex_stretch: np.ndarray
    pressure: np.ndarray
    apex_height: np.ndarray
    volume: np.ndarray
    energy: np.ndarray
    c: np.ndarray
    radius: float
    thickness: float


def inflation_curve(apex_stretch, c, radius: float = 10.0, thickness: float = 0.5,
                    n_steps: int = 3000, progress: bool = False) -> InflationCurve:
    """Solve :func:`solve_membrane` along increasing apex stretches (warm-started).

    >>> cur = inflation_curve([1.1, 1.2, 1.3], [0.1])
    >>> np.round(cur.pressure * 1e3, 2)   # kPa
    array([ 5.28,  9.99, 13.1 ])
    """
    lam = np.asarray(apex_stretch, dtype=float)
    if lam.ndim != 1 or lam.size == 0 or np.any(np.diff(lam) <= 0) or lam[0] <= 1.0:
        raise ValueError("apex_stretch must be a strictly increasing 1-D array of values > 1")
    out = np.empty((lam.size, 4))
    for k, l0 in enumerate(tqdm(lam, disable=not progress, desc="membrane")):
        if k >= 2:    # linear extrapolation along the branch
            guess = out[k - 1, 0] + (out[k - 1, 0] - out[k - 2, 0]) * (l0 - lam[k - 1]) / (
                lam[k - 1] - lam[k - 2])
        else:
            guess = out[k - 1, 0] if k else None
        s = solve_membrane(l0, c, radius, thickness, n_steps, guess)
        out[k] = s.pressure, s.apex_height, s.volume, s.energy
    return InflationCurve(lam, out[:, 0], out[:, 1], out[:, 2], out[:, 3], _coef3(c), radius,
                          thickness)


@dataclass(frozen=True)
class SnapThrough:
    """The first pressure maximum of a pressure-height curve, the following minimum, and where
    a pressure-controlled inflation jumps to (where the curve regains ``p_limit``); NaN what
    the curve does not reach."""

    p_limit: float
    h_limit: float
    p_valley: float
    h_valley: float
    h_jump: float


def snap_through(apex_height, pressure) -> SnapThrough | None:
    """Locate the pressure maximum and snap-through of a sampled curve (None if monotone).

    >>> h = np.linspace(0, 3, 301); p = h ** 3 - 3 * h ** 2 + 2.5 * h
    >>> s = snap_through(h, p)
    >>> round(s.h_limit, 2), round(s.h_valley, 2), round(s.h_jump, 2)
    (0.59, 1.41, 1.82)
    """
    h = np.asarray(apex_height, dtype=float)
    p = np.asarray(pressure, dtype=float)
    if h.shape != p.shape or h.ndim != 1 or h.size < 3:
        raise ValueError("apex_height and pressure must be 1-D of equal length >= 3")
    peaks = np.flatnonzero((p[1:-1] >= p[:-2]) & (p[1:-1] > p[2:])) + 1
    if peaks.size == 0:
        return None
    i = int(peaks[0])
    h_lim, p_lim = _vertex(h, p, i)
    j = i + int(np.argmin(p[i:]))
    if j == p.size - 1:  # still falling at the end of the curve: no valley, no jump
        return SnapThrough(p_lim, h_lim, float("nan"), float("nan"), float("nan"))
    h_val, p_val = _vertex(h, p, j)
    above = np.flatnonzero(p[j:] >= p_lim)
    if above.size == 0:
        h_jump = float("nan")
    else:
        k = j + int(above[0])
        h_jump = float(np.interp(p_lim, [p[k - 1], p[k]], [h[k - 1], h[k]]))
    return SnapThrough(p_lim, h_lim, p_val, h_val, h_jump)


def _vertex(x: np.ndarray, y: np.ndarray, i: int) -> tuple[float, float]:
    """Parabola through samples i-1, i, i+1: its vertex (falls back to the sample)."""
    xs, ys = x[i - 1:i + 2], y[i - 1:i + 2]
    a, b, c = np.polyfit(xs - xs[1], ys, 2)
    if a == 0:
        return float(x[i]), float(y[i])
    dx = -b / (2 * a)
    if abs(dx) > abs(xs[2] - xs[0]):
        return float(x[i]), float(y[i])
    return float(xs[1] + dx), float(c - b * b / (4 * a))


@dataclass(frozen=True)
class PlateauFit:
    """Yeoh coefficients whose snap-through reproduces a pressure plateau (:func:`calibrate_plateau`)."""

    c: np.ndarray
    model: str
    snap: SnapThrough
    curve_height: np.ndarray = field(repr=False)
    curve_pressure: np.ndarray = field(repr=False)


def _branch(c, model: str, h_needed: float, radius: float, thickness: float, n_points: int,
            n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    if model == "cap":
        h = np.linspace(1e-3, 1.5 * h_needed, 20 * n_points)
        return h, cap_pressure(h, c, radius, thickness)
    lam_max = 2.0
    for _ in range(10):
        cur = inflation_curve(np.linspace(1.0 + 1e-3, lam_max, n_points), c, radius, thickness,
                              n_steps)
        if cur.apex_height[-1] >= 1.2 * h_needed:
            return cur.apex_height, cur.pressure
        lam_max = 1.0 + 1.4 * (lam_max - 1.0)
    raise RuntimeError(f"apex height {h_needed} not reached below apex stretch {lam_max:.2f}")


def calibrate_plateau(p_plateau: float, h_start: float, h_end: float, radius: float = 10.0,
                      thickness: float = 0.5, model: str = "exact", n_points: int = 50,
                      n_steps: int = 1500) -> PlateauFit:
    """Three-term Yeoh solid whose pressure-controlled inflation jumps over a measured plateau.

    Under pressure control the membrane follows its branch to the pressure maximum at
    ``h_limit``, then snaps to ``h_jump`` on the stiffening branch: the plateau (``p_plateau``
    MPa from ``h_start`` to ``h_end`` mm). The heights depend only on ``C20/C10`` and
    ``C30/C10``: those are solved for, from the best point of a coarse grid refined by least
    squares, on the exact branch (``model="exact"``, ~20 s; ``n_points`` apex stretches of
    ``n_steps`` RK4 steps) or the spherical cap (``"cap"``); C10 then scales the pressure.
    """
    if model not in ("cap", "exact"):
        raise ValueError(f"model must be 'cap' or 'exact', got {model!r}")
    if not (p_plateau > 0 and 0 < h_start < h_end):
        raise ValueError("need p_plateau > 0 and 0 < h_start < h_end")
    _geometry(radius, thickness)

    def snap_of(ratios, which):
        c = np.array([1.0, ratios[0], ratios[1]])
        h, p = _branch(c, which, h_end, radius, thickness, n_points, n_steps)
        return snap_through(h, p), c, h, p

    def resid(ratios, which):
        try:
            s = snap_of(ratios, which)[0]
        except (RuntimeError, ValueError):
            s = None
        if s is None or not np.isfinite(s.h_jump):
            return np.array([10.0, 10.0])
        return np.array([(s.h_limit - h_start) / radius, (s.h_jump - h_end) / radius])

    # best point of a coarse grid (C30/C10 above (C20/C10)^2 / 3 keeps dW/dI1 > 0), then refine
    if model == "cap":
        grid = [(r2, r2 * r2 / 3.0 * f) for r2 in np.linspace(-0.3, 0.0, 31)
                for f in np.geomspace(1.05, 20.0, 25)]
    else:
        grid = [(r2, r2 * r2 / 3.0 * f) for r2 in (-0.12, -0.09, -0.06, -0.04, -0.02)
                for f in (1.2, 1.6, 2.2, 3.0)]
    costs = [float(np.sum(resid(g, model) ** 2)) for g in grid]
    ratios = optimize.least_squares(resid, np.asarray(grid[int(np.argmin(costs))]),
                                    args=(model,), diff_step=1e-3, xtol=1e-10,
                                    max_nfev=None if model == "cap" else 40).x
    snap, c, h, p = snap_of(ratios, model)
    if snap is None or not np.isfinite(snap.h_jump):
        raise RuntimeError("no snap-through found for the calibrated coefficients")
    k = p_plateau / snap.p_limit
    return PlateauFit(c * k, model, SnapThrough(p_plateau, snap.h_limit, snap.p_valley * k,
                                                snap.h_valley, snap.h_jump), h, p * k)
