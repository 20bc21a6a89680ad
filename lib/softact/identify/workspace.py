"""Identification of seed 001's SBPSA: the workspace polynomials (Eq. 2) and, through them, the
hysteresis (Eq. 8-9), from a quasi-static sweep and an excitation (§2.3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from softact import __version__
from softact.hysteresis.models import SBPSAModel
from softact.hysteresis.workspace import Workspace, workspace_inverse
from softact.identify.pcpi import fit_pcpi
from softact.plants.sbpsa import TipLog

__all__ = ["WorkspaceFit", "fit_workspace", "SBPSAFit", "identify_sbpsa"]


@dataclass(frozen=True)
class WorkspaceFit:
    """Result of :func:`fit_workspace`: the workspace and per axis the RMS and largest residual."""

    model: Workspace
    rmse: np.ndarray
    max_error: np.ndarray


def _series(x, name: str, shape_tail=()) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != tuple(shape_tail):
        raise ValueError(f"{name}: expected shape (n, {', '.join(map(str, shape_tail))})"
                         if shape_tail else f"{name}: expected a 1-D series, got {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr.reshape(arr.shape[0], -1)).all(axis=1))
    if bad.size:
        raise ValueError(f"{name}: non-finite value in row {bad[0]}")
    return arr


def fit_workspace(mu_bar, y_mm, degree: int = 5, n_samples: int = 2001,
                  provenance: dict | None = None) -> WorkspaceFit:
    """Least-squares Eq. 2 polynomials of degree ``degree`` (seed 001: 5) on every axis.

    ``y_mm`` holds the tip positions ``X - O`` (Eq. 1); ``n_samples`` pairs over the pressure
    range are kept for the inverse.

    Examples
    --------
    >>> mu = np.linspace(0.0, 0.3, 50)
    >>> fit = fit_workspace(mu, np.column_stack([mu, 2 * mu, 3 * mu]), degree=1)
    >>> fit.model.coef.round(9).tolist(), float(fit.rmse.max()) < 1e-9
    ([[0.0, 1.0], [0.0, 2.0], [0.0, 3.0]], True)
    """
    mu = _series(mu_bar, "mu_bar")
    y = _series(y_mm, "y_mm", (3,))
    if y.shape[0] != mu.size:
        raise ValueError(f"y_mm: {y.shape[0]} rows for {mu.size} pressures")
    if int(degree) != degree or degree < 1:
        raise ValueError(f"degree: expected an integer >= 1, got {degree!r}")
    if np.unique(mu).size <= degree:
        raise ValueError(f"mu_bar: {np.unique(mu).size} distinct pressures cannot fix a degree "
                         f"{degree} polynomial")
    coef = np.empty((3, degree + 1))
    for a in range(3):  # fitted on a scaled variable, converted to powers of mu (Eq. 2 form)
        coef[a] = np.polynomial.Polynomial.fit(mu, y[:, a], degree).convert().coef
    ws = Workspace(coef, float(mu.min()), float(mu.max()), n_samples,
                   {"fit": "least squares, Eq. 2", "degree": int(degree), "rows": int(mu.size),
                    **(provenance or {})})
    res = ws(mu) - y
    return WorkspaceFit(ws, np.sqrt(np.mean(res ** 2, axis=0)), np.abs(res).max(axis=0))


@dataclass(frozen=True)
class SBPSAFit:
    """Result of :func:`identify_sbpsa`: the model, the RMS errors of Eq. 2 on the sweep, of
    Eq. 8 and of ``Y(H[p])`` on the excitation, the ``mu`` recovered from it (Eq. 3), the rows
    fitted (inside the workspace's range) and :attr:`PCPIFit.max_loop_gain`."""

    model: SBPSAModel
    workspace_rmse_mm: np.ndarray
    hysteresis_rmse_bar: float
    hysteresis_rmse_mm: np.ndarray
    mu_bar: np.ndarray
    mask: np.ndarray
    max_loop_gain: float


def identify_sbpsa(sweep: TipLog, excitation: TipLog, *, degree: int = 5,
                   n_samples: int = 2001, skip_s: float = 0.0, n_play: int = 10, n_poly: int = 2,
                   r_max: float = 0.4) -> SBPSAFit:
    """Seed 001 §2.3: workspace from the quasi-static sweep, hysteresis from the excitation.

    Eq. 2 is fitted on the ``sweep`` (Eq. 11 / 17) after its first ``skip_s`` seconds (the
    approach to its bias); along the ``excitation`` (Eq. 12), ``mu = Y^{-1}(y)`` (Eq. 3) and
    Eq. 8-9 (:func:`fit_pcpi`), leaving out rows whose ``mu`` is clamped at the range's ends.
    """
    keep = sweep.t_s >= sweep.t_s[0] + skip_s
    if keep.sum() <= degree:
        raise ValueError(f"sweep: {int(keep.sum())} rows after skip_s = {skip_s} s")
    ws_fit = fit_workspace(sweep.p_meas_bar[keep], sweep.y_mm[keep], degree, n_samples,
                           provenance={"data": sweep.meta.get("source", "log"),
                                       "skip_s": float(skip_s)})
    ws = ws_fit.model
    inv = workspace_inverse(ws, excitation.y_mm)
    half = ws.resolution_bar
    inside = (inv.mu_bar > ws.mu_min_bar + half) & (inv.mu_bar < ws.mu_max_bar - half)
    p = np.clip(excitation.p_meas_bar, 0.0, None)
    hf = fit_pcpi(p, inv.mu_bar, n_play, n_poly, r_max, mask=inside,
                  provenance={"data": excitation.meta.get("source", "log")})
    mu_hat, _ = hf.model.predict(p)
    pos_err = ws(mu_hat)[inside] - excitation.y_mm[inside]
    model = SBPSAModel(ws, hf.model, {"identified": "seed 001 §2.3 (Eq. 2-3, 8-9, 11-12)",
                                      "software": f"softact {__version__}"})
    return SBPSAFit(model, ws_fit.rmse, hf.rmse,
                          np.sqrt(np.mean(pos_err ** 2, axis=0)), inv.mu_bar, inside,
                          hf.max_loop_gain)
