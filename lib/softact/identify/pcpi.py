"""Identification of the polynomial-corrected PI model of the SBPSA (seed 001 §2.2-2.3).

The effective pressure ``mu`` that places the tip on its workspace curve lags the valve
pressure ``p``: ``mu = H[p] = sum_i beta_i T_eps_i[p] + sum_j omega_j p^j`` (Eq. 8-9), fitted by
linear least squares on a three-hump excitation (Eq. 12). The model's inverse (Eq. 10) is
:func:`softact.hysteresis.inverses.pcpi_inverse`.

Examples
--------
>>> import numpy as np
>>> from softact.hysteresis.models import PIModel, Scaling
>>> p = 0.15 + 0.15 * np.sin(np.linspace(0, 6, 601))
>>> truth = PCPIModel(PIModel(r=[0.0, 0.2], w=[0.7, 0.3], scaling=Scaling(0.0, p.max(), 0.0, 0.3)),
...                   q=[0.0, 0.2])
>>> fit = fit_pcpi(p, truth.predict(p)[0], n_play=2, n_poly=2, r_max=0.2)
>>> fit.rmse < 1e-9, fit.n_rows
(True, 601)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear

from softact import __version__
from softact.hysteresis.models import PCPIModel, PIModel, Scaling
from softact.hysteresis.operators import play_bank

__all__ = ["PCPIFit", "fit_pcpi"]


@dataclass(frozen=True)
class PCPIFit:
    """Result of :func:`fit_pcpi`: the model, its RMS error (bar) over the rows of the mask,
    their number, and the largest :meth:`PCPIModel.loop_gain` over the pressure range."""

    model: PCPIModel
    rmse: float
    n_rows: int
    max_loop_gain: float


def fit_pcpi(p_bar, mu_bar, n_play: int = 10, n_poly: int = 2, r_max: float = 0.4,
             mask=None, w_min: float = 1e-3, provenance: dict | None = None) -> PCPIFit:
    """Least-squares PC-PI model (Eq. 8-9) from pressure and effective-pressure series.

    Play thresholds are uniform on ``[0, r_max]`` (normalised), ``w_1 >= w_min`` and the other
    weights ``>= 0`` (an invertible PI part); ``n_poly`` 0 or 1 gives a plain PI model. The
    linear term ``omega_1 p`` equals the play of threshold 0, and how a solver splits their sum
    changes the loop gain of the Eq. 10 inverse: it is folded into ``beta_1`` (``omega_1 = 0``),
    the split with the smallest gain. Only the rows of ``mask`` enter the cost.
    """
    p = np.asarray(p_bar, dtype=float).reshape(-1)
    mu = np.asarray(mu_bar, dtype=float).reshape(-1)
    if p.size != mu.size:
        raise ValueError(f"mu_bar: {mu.size} values for {p.size} pressures")
    for name, arr in (("p_bar", p), ("mu_bar", mu)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise ValueError(f"{name}: non-finite value at index {bad[0]}")
    if n_play < 1 or n_poly < 0:
        raise ValueError(f"n_play >= 1 and n_poly >= 0 required, got {n_play}, {n_poly}")
    keep = np.ones(p.size, bool) if mask is None else np.asarray(mask, bool).reshape(-1)
    if keep.size != p.size:
        raise ValueError(f"mask: {keep.size} flags for {p.size} rows")
    if keep.sum() < n_play + n_poly:
        raise ValueError(f"mask: {int(keep.sum())} rows cannot fix {n_play + n_poly} weights")
    if (p < 0).any():
        raise ValueError(f"p_bar: negative pressure {p.min()!r} (gauge pressure expected)")
    scaling = Scaling.from_data(p, np.append(mu, 1e-12), from_zero=True)
    xn, yn = scaling.x_to_n(p), scaling.y_to_n(mu)
    r = np.linspace(0.0, r_max, n_play) if n_play > 1 else np.zeros(1)
    plays = play_bank(xn, r)[0]
    powers = xn[:, None] ** np.arange(2, n_poly + 1)[None, :]
    A = np.hstack([plays, powers])[keep]
    lower = np.concatenate([[w_min], np.zeros(n_play - 1), np.full(powers.shape[1], -np.inf)])
    sol = lsq_linear(A, yn[keep], bounds=(lower, np.full(A.shape[1], np.inf)), method="bvls")
    w = sol.x[:n_play]
    q = np.concatenate([[0.0], sol.x[n_play:]]) if n_poly >= 2 else np.zeros(0)
    prov = {"fit": "linear least squares, Eq. 8-9", "software": f"softact {__version__}",
            "n_play": int(n_play), "n_poly": int(n_poly), "r_max_norm": float(r_max),
            "rows_used": int(keep.sum()), **(provenance or {})}
    model = PCPIModel(PIModel(r=r, w=w, scaling=scaling, provenance=prov), q)
    rmse = float(np.sqrt(np.mean((A @ sol.x - yn[keep]) ** 2))) * scaling.y_span
    gain = float(model.loop_gain(np.linspace(0.0, scaling.x_max, 201)).max())
    return PCPIFit(model, rmse, int(keep.sum()), gain)
