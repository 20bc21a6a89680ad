"""Yeoh hyperelastic solid: homogeneous-test stresses and a finite-element-free fit.

An incompressible Yeoh solid has the strain energy ``W = sum_i c_i (I1 - 3)**i`` (``i = 1..N``,
``N = 2`` or ``3``; ``c_1 = C10``, ``c_2 = C20``, ``c_3 = C30``). In the three homogeneous tests the
nominal (first Piola-Kirchhoff) stress along the stretch ``lam`` is

===============  ========================  ==========================
mode             principal stretches       nominal stress
===============  ========================  ==========================
``uniaxial``     lam, lam^-1/2, lam^-1/2   2 (lam - lam^-2) dW/dI1
``equibiaxial``  lam, lam, lam^-2          2 (lam - lam^-5) dW/dI1
``planar``       lam, 1, lam^-1            2 (lam - lam^-3) dW/dI1
===============  ========================  ==========================

The stress is linear in the coefficients, so :func:`fit_yeoh` is a linear least-squares fit,
jointly over any of the three tests (seed 002 fits the uniaxial ASTM D412 test for Abaqus; here
the coefficients feed :mod:`softact.materials.membrane`). Stresses are in the coefficients' unit
(MPa throughout the workbook).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import integrate

from softact.errors import DataError, MissingFileError, show
from softact.files import unusable

__all__ = ["MODES", "Specimen", "YeohFit", "first_invariant", "yeoh_stress", "tube_pressure_kpa",
           "design_matrix", "fit_yeoh", "tensile_to_nominal", "read_test"]

#: The homogeneous tests understood by :func:`yeoh_stress` and :func:`fit_yeoh`.
MODES = ("uniaxial", "equibiaxial", "planar")

_YEOH_SCHEMA_VERSION = 1


def _check_mode(mode: str) -> str:
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    return mode


def _stretch(stretch, what: str = "stretch") -> np.ndarray:
    lam = np.asarray(stretch, dtype=float)
    if lam.ndim > 1:
        raise ValueError(f"{what} must be a scalar or 1-D array, got shape {lam.shape}")
    bad = np.flatnonzero(~np.isfinite(np.atleast_1d(lam)) | (np.atleast_1d(lam) <= 0))
    if bad.size:
        raise ValueError(f"{what}[{bad[0]}] = {show(np.atleast_1d(lam)[bad[0]])}: must be finite "
                         f"and > 0")
    return lam


def _coefficients(c) -> np.ndarray:
    c = np.asarray(c, dtype=float)
    if c.ndim != 1 or not 1 <= c.size <= 3 or not np.all(np.isfinite(c)):
        raise ValueError(f"Yeoh coefficients must be 1 to 3 finite numbers (C10, C20[, C30]), got {c!r}")
    return c


def first_invariant(stretch, mode: str = "uniaxial") -> np.ndarray:
    """First invariant ``I1`` of an incompressible homogeneous test at ``stretch``.

    >>> float(first_invariant(2.0, "equibiaxial"))
    8.0625
    """
    lam = _stretch(stretch)
    _check_mode(mode)
    if mode == "uniaxial":
        return lam**2 + 2.0 / lam
    if mode == "equibiaxial":
        return 2.0 * lam**2 + lam**-4
    return lam**2 + 1.0 + lam**-2


def _geometric_factor(lam: np.ndarray, mode: str) -> np.ndarray:
    """``2 (lam - lam^-k)``: the nominal stress divided by dW/dI1."""
    k = {"uniaxial": 2.0, "equibiaxial": 5.0, "planar": 3.0}[mode]
    return 2.0 * (lam - lam**-k)


def design_matrix(stretch, mode: str = "uniaxial", terms: int = 3) -> np.ndarray:
    """Columns ``dP/dc_i``: the nominal stress is ``design_matrix(lam, mode, N) @ c``.

    >>> design_matrix([2.0], "planar", 2).round(3)
    array([[ 3.75 , 16.875]])
    """
    lam = np.atleast_1d(_stretch(stretch))
    if terms not in (1, 2, 3):
        raise ValueError(f"terms must be 1, 2 or 3, got {terms!r}")
    x = first_invariant(lam, mode) - 3.0
    g = _geometric_factor(lam, mode)
    return np.column_stack([g * i * x ** (i - 1) for i in range(1, terms + 1)])


def yeoh_stress(stretch, c, mode: str = "uniaxial") -> np.ndarray:
    """Nominal (first Piola-Kirchhoff) stress of an incompressible Yeoh solid with coefficients
    ``c = (C10, C20[, C30])`` at the stretch ``lam > 0`` of a homogeneous test ``mode``.

    >>> round(float(yeoh_stress(6.2, [0.886022692, 7.401624909e-05])), 2)  # seed 002 Table 1
    11.0
    """
    lam = _stretch(stretch)
    c = _coefficients(c)
    _check_mode(mode)
    x = first_invariant(lam, mode) - 3.0
    w1 = sum(i * ci * x ** (i - 1) for i, ci in enumerate(c, start=1))
    return _geometric_factor(lam, mode) * w1


def tube_pressure_kpa(stretch: float, c10_mpa: float, c20_mpa: float, r_in_mm: float,
                      r_out_mm: float) -> float:
    """Inflation pressure (kPa) of an incompressible Yeoh tube in plane strain whose inner wall
    reaches hoop ``stretch``: ``p = int_{l_b}^{l_a} W'(l) / (l^2 - 1) dl``, ``W(l)`` the energy
    at hoop stretch ``l``, ``l_b^2 = 1 + (l_a^2 - 1) A^2 / B^2``. A thin wall is close to the
    membrane formula ``2 C10 (t/r)(1 - l^-4)`` (1.035 kPa at stretch 1.2):

    >>> round(tube_pressure_kpa(1.2, 0.1, 0.0, 1.0, 1.01), 3)
    1.025
    """
    def dw(lam):
        i1 = lam * lam + lam ** -2 + 1.0
        return 2.0 * (lam - lam ** -3) * (c10_mpa + 2.0 * c20_mpa * (i1 - 3.0))

    lam_b = math.sqrt(1.0 + (stretch ** 2 - 1.0) * r_in_mm ** 2 / r_out_mm ** 2)
    return 1000.0 * integrate.quad(lambda lam: dw(lam) / (lam * lam - 1.0), lam_b, stretch)[0]


@dataclass(frozen=True)
class Specimen:
    """Tensile specimen geometry for converting force/displacement logs (ASTM D412 die C: a
    6 mm x 33 mm narrow section, the gauge length for crosshead displacement, 25 mm bench marks
    for an extensometer; 2.0 mm standard thickness, seed 002 used 2.5 and 5 mm)."""

    gauge_length_mm: float = 33.0
    width_mm: float = 6.0
    thickness_mm: float = 2.0

    def __post_init__(self) -> None:
        for name in ("gauge_length_mm", "width_mm", "thickness_mm"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"Specimen.{name} must be finite and > 0, got {value!r}")

    @property
    def area_mm2(self) -> float:
        """Undeformed cross-section of the narrow section, mm^2."""
        return self.width_mm * self.thickness_mm


def tensile_to_nominal(force_N, displacement_mm, specimen: Specimen = Specimen()):
    """A raw tensile log as ``(stretch, nominal stress in MPa)``: ``1 + displacement / gauge
    length`` and ``force / (width * thickness)``.

    >>> lam, p = tensile_to_nominal([0.0, 12.0], [0.0, 33.0])
    >>> lam.tolist(), p.tolist()
    ([1.0, 2.0], [0.0, 1.0])
    """
    force = np.asarray(force_N, dtype=float)
    disp = np.asarray(displacement_mm, dtype=float)
    if force.shape != disp.shape or force.ndim != 1:
        raise ValueError(f"force_N and displacement_mm must be 1-D of equal length, got "
                         f"{force.shape} and {disp.shape}")
    for name, arr in (("force_N", force), ("displacement_mm", disp)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise ValueError(f"{name}[{bad[0]}] is not finite")
    stretch = 1.0 + disp / specimen.gauge_length_mm
    if np.any(stretch <= 0):
        raise ValueError(f"displacement_mm[{int(np.argmin(stretch))}] compresses the specimen "
                         f"below zero length")
    return stretch, force / specimen.area_mm2


def read_test(path: str | Path, specimen: Specimen = Specimen()):
    """Read one homogeneous test from CSV/TSV (``.tsv``: tab separated, ``#``: comments) as
    ``(stretch, nominal stress MPa)``: columns ``stretch`` and ``nominal_stress_MPa``
    (``data/treloar/``), or ``force_N`` and ``displacement_mm`` converted with ``specimen``.
    Errors name file, row and column."""
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"{path}: no such file")
    sep = "\t" if path.suffix.lower() == ".tsv" else ","
    try:
        frame = pd.read_csv(path, comment="#", sep=sep, dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, UnicodeDecodeError, ValueError) as exc:
        raise DataError(f"{path}: not a readable CSV/TSV file ({' '.join(str(exc).split())})"
                        ) from None
    cols = {str(c) for c in frame.columns}
    if {"stretch", "nominal_stress_MPa"} <= cols:
        names = ("stretch", "nominal_stress_MPa")
    elif {"force_N", "displacement_mm"} <= cols:
        names = ("force_N", "displacement_mm")
    else:
        raise DataError(f"{path}: need columns stretch,nominal_stress_MPa or force_N,"
                        f"displacement_mm; got {sorted(cols)}")
    if frame.empty:
        raise DataError(f"{path}: no data rows")
    values = []
    for name in names:
        col = pd.to_numeric(frame[name].str.strip(), errors="coerce").to_numpy(float)
        found = unusable(col)  # not finite, or too large for the fit's sums of squares
        if found:
            i, why = found
            raise DataError(f"{path}: data row {i + 1}, column {name!r}: {frame[name].iloc[i]!r} "
                            f"is {why}")
        values.append(col)
    try:
        lam, stress = (tensile_to_nominal(values[0], values[1], specimen)
                       if names[0] == "force_N" else values)
    except ValueError as exc:
        raise DataError(f"{path}: {exc}") from None
    bad = np.flatnonzero(lam <= 0)
    if bad.size:
        raise DataError(f"{path}: data row {bad[0] + 1}, column {names[0]!r}: stretch must be > 0")
    with np.errstate(all="ignore"):  # the fit's stress terms must exist for every mode
        terms = np.hstack([design_matrix(lam, m, 3) for m in MODES])
    limit = np.sqrt(np.finfo(np.float64).max / terms.size) / 2  # as softact.files.unusable
    bad = np.flatnonzero(~(np.abs(terms) <= limit).all(axis=1))
    if bad.size:
        raise DataError(f"{path}: data row {bad[0] + 1}, column {names[0]!r}: stretch "
                        f"{show(lam[bad[0]])} is outside the range the Yeoh stress terms can be "
                        f"computed for")
    return lam, stress


@dataclass(frozen=True)
class YeohFit:
    """Result of :func:`fit_yeoh`: coefficients ``c`` (C10, C20[, C30]), their ``stderr`` and
    ``covariance`` ``s^2 (A^T W A)^-1``; the ``modes`` used in the order of ``residuals``
    (model - data); ``r2``, ``rmse``, ``max_abs_error`` on the unweighted stresses; per mode the
    ``stretch_range`` and the least ``dP/dlam`` over ``[1, max stretch]`` (``min_slope``),
    ``stable`` when it is > 0 for every mode."""

    c: np.ndarray
    stderr: np.ndarray
    covariance: np.ndarray
    modes: tuple[str, ...]
    n_points: int
    r2: float
    rmse: float
    max_abs_error: float
    stretch_range: dict[str, tuple[float, float]]
    min_slope: dict[str, float]
    stable: bool
    residuals: np.ndarray = field(repr=False)
    weighting: str = "absolute"

    @property
    def terms(self) -> int:
        """Number of Yeoh terms (2 or 3)."""
        return int(self.c.size)

    def stress(self, stretch, mode: str = "uniaxial") -> np.ndarray:
        """Fitted nominal stress (see :func:`yeoh_stress`)."""
        return yeoh_stress(stretch, self.c, mode)

    def to_dict(self) -> dict:
        """JSON-ready summary with ``schema_version``."""
        return {
            "schema_version": _YEOH_SCHEMA_VERSION,
            "kind": "yeoh_fit",
            "c_MPa": self.c.tolist(),
            "stderr_MPa": [_or_none(v) for v in self.stderr.tolist()],
            "modes": list(self.modes),
            "n_points": self.n_points,
            "weighting": self.weighting,
            "r2": _or_none(self.r2),
            "rmse_MPa": self.rmse,
            "max_abs_error_MPa": self.max_abs_error,
            "stretch_range": {k: list(v) for k, v in self.stretch_range.items()},
            "min_slope_MPa": self.min_slope,
            "stable": self.stable,
        }


def _or_none(value: float) -> float | None:
    """A number for JSON: ``None`` (null) when it is not determined (NaN)."""
    return None if value != value else value


def _min_slope(c: np.ndarray, mode: str, lam_max: float) -> float:
    lam = np.linspace(1.0, max(lam_max, 1.0 + 1e-9), 2001)
    p = yeoh_stress(lam, c, mode)
    return float(np.min(np.diff(p) / np.diff(lam)))


def fit_yeoh(uniaxial=None, equibiaxial=None, planar=None, *, terms: int = 3,
             weighting: str = "absolute") -> YeohFit:
    """Linear least-squares Yeoh fit, jointly over any of the three homogeneous tests.

    ``uniaxial``, ``equibiaxial``, ``planar``: ``(stretch, nominal_stress)`` of each test, at
    least one; ``terms``: 2 or 3 coefficients; ``weighting="relative"`` divides each row by the
    measured stress, so that small stresses are not swamped by large uniaxial ones.

    >>> lam = np.linspace(1.1, 4.0, 12)
    >>> c = [0.3, -0.004, 1e-4]
    >>> f = fit_yeoh(uniaxial=(lam, yeoh_stress(lam, c)),
    ...              planar=(lam, yeoh_stress(lam, c, "planar")), terms=3)
    >>> np.allclose(f.c, c), f.modes, round(f.r2, 12)
    (True, ('uniaxial', 'planar'), 1.0)
    """
    if terms not in (2, 3):
        raise ValueError(f"terms must be 2 or 3, got {terms!r}")
    if weighting not in ("absolute", "relative"):
        raise ValueError(f"weighting must be 'absolute' or 'relative', got {weighting!r}")
    data = {"uniaxial": uniaxial, "equibiaxial": equibiaxial, "planar": planar}
    rows, targets, modes, ranges = [], [], [], {}
    for mode, pair in data.items():
        if pair is None:
            continue
        if len(pair) != 2:
            raise ValueError(f"{mode}: expected (stretch, stress), got {len(pair)} items")
        lam = np.atleast_1d(_stretch(pair[0], f"{mode} stretch"))
        stress = np.atleast_1d(np.asarray(pair[1], dtype=float))
        if stress.shape != lam.shape:
            raise ValueError(f"{mode}: stretch and stress differ in shape: {lam.shape} vs {stress.shape}")
        bad = np.flatnonzero(~np.isfinite(stress))
        if bad.size:
            raise ValueError(f"{mode} stress[{bad[0]}] is not finite")
        if weighting == "relative" and np.any(stress == 0):
            raise ValueError(f"{mode} stress[{int(np.flatnonzero(stress == 0)[0])}] is 0: "
                             "relative weighting needs nonzero stresses")
        rows.append(design_matrix(lam, mode, terms))
        targets.append(stress)
        modes.append(mode)
        ranges[mode] = (float(lam.min()), float(lam.max()))
    if not modes:
        raise ValueError("fit_yeoh needs data for at least one of uniaxial, equibiaxial, planar")
    a = np.vstack(rows)
    y = np.concatenate(targets)
    n = y.size
    if n < terms:
        raise ValueError(f"{n} points cannot determine {terms} coefficients")
    w = 1.0 / np.abs(y) if weighting == "relative" else np.ones_like(y)
    aw, yw = a * w[:, None], y * w
    c, *_ = np.linalg.lstsq(aw, yw, rcond=None)
    model = a @ c
    resid = model - y
    dof = n - terms
    s2 = float(np.sum((resid * w) ** 2) / dof) if dof > 0 else float("nan")
    cov = s2 * np.linalg.pinv(aw.T @ aw)
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(np.sum(resid**2)) / ss_tot if ss_tot > 0 else float("nan")
    slopes = {m: _min_slope(c, m, ranges[m][1]) for m in modes}
    return YeohFit(
        c=c, stderr=np.sqrt(np.clip(np.diag(cov), 0.0, None)), covariance=cov,
        modes=tuple(modes), n_points=n, r2=r2,
        rmse=float(np.sqrt(np.mean(resid**2))), max_abs_error=float(np.max(np.abs(resid))),
        stretch_range=ranges, min_slope=slopes, stable=all(v > 0 for v in slopes.values()),
        residuals=resid, weighting=weighting,
    )
