"""Hysteresis of the SBPSA (seed 001 §2.2-2.4): identification, model file and compensator.

The effective pressure ``mu`` that places the tip along its workspace curve lags the valve
pressure ``p`` by a hysteresis, modelled as a PI model with a polynomial correction (Eq. 8-9),

.. math::  \\mu = H[p] = \\sum_i \\beta_i T_{\\varepsilon_i}[p] + \\sum_{j=1}^{N_p} \\omega_j p^j ,

identified from a fast three-hump sine excitation (Eq. 12) by linear least squares: ``mu`` is not
measured, so it is recovered from the tip position with the workspace inverse,
``mu = Y^{-1}(y)`` (Eq. 3 with ``F = I``), and the play weights (kept ``>= 0``, so that the PI
part stays invertible) and the polynomial weights are fitted to it. The model is stored in
normalised units as a :class:`~softact.models.PIModel` (with its :class:`~softact.models.Scaling`)
plus the polynomial coefficients.

Its inverse (Eq. 10) is the feedback loop around Kuhnen's analytic PI inverse,
:func:`softact.operators.pcpi_inverse`, which converges under the small-gain condition and says
whether it did.

:class:`Compensator` forms the errors of Eq. 13,
``e_p = Y^{-1}(y_d) - Y^{-1}(y)`` and ``e_h = H^{-1}(e_p)``. Read literally, a stateful
hysteresis inverse applied to an error signal keeps the offsets of its play operators when the
error returns to zero, so ``e_h = 0`` would no longer mean ``e_p = 0``. The compensator applies
``H^{-1}`` at the current operating point instead: with the model's play states driven by the
valve's pressure reading,

.. math::  e_h = H^{-1}_s(\\mu + e_p) - H^{-1}_s(\\mu)
           = H^{-1}_s\\big(Y^{-1}(y_d)\\big) - H^{-1}_s\\big(Y^{-1}(y)\\big),

the pressure step that moves the effective pressure by ``e_p`` from the state ``s`` (both
inverses are trial evaluations that leave ``s`` unchanged). ``e_h`` vanishes exactly with ``e_p``
and carries the branch-dependent slope of the hysteresis.

Examples
--------
>>> import numpy as np
>>> three_sine([0.5, 1.0, 2.5], b_bar=(0.3, 0.2, 0.1), T_s=(1.0, 2.0, 1.0)).round(3).tolist()
[0.3, 0.0, 0.141]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import lsq_linear

from softact import __version__
from softact import operators as ops
from softact.files import check_output_file, write_json
from softact.models import PIModel, Scaling
from softact.sbpsa.twin import Log, read_log
from softact.sbpsa.workspace import Workspace, WorkspaceSearch, fit_workspace, workspace_inverse

__all__ = ["three_sine", "PCPIModel", "PCPIFit", "fit_pcpi", "SBPSAModel", "Identification",
           "identify", "save_sbpsa_model", "load_sbpsa_model", "Compensated", "Compensator",
           "SCHEMA_VERSION", "cli_sbpsa_identify"]

SCHEMA_VERSION = 1


def three_sine(t_s, b_bar=(0.30, 0.18, 0.24), T_s=(4.0, 3.0, 5.0)) -> np.ndarray:
    """Seed 001 Eq. 12: three sine humps of amplitudes ``b`` and durations ``T_1, T_2, T_3``,
    repeated with period ``T = T_1 + T_2 + T_3``.

    Eq. 12 as printed writes ``sin(pi t / T_1)``, ``sin(pi (t - T_1) / T_2)``, ... with the
    absolute time ``t``: for ``n >= 1`` the humps would then not start at zero and the pressure
    would jump at every boundary. The evident intent, used here, is the time within the period,
    ``t - n T``.

    Parameters
    ----------
    t_s : array_like
        Time (s).
    b_bar : (float, float, float)
        Amplitudes ``b_1, b_2, b_3``.
    T_s : (float, float, float)
        Durations of the humps.
    """
    b = np.asarray(b_bar, dtype=float)
    T = np.asarray(T_s, dtype=float)
    if b.shape != (3,) or T.shape != (3,) or not (T > 0).all() or not np.isfinite(b).all():
        raise ValueError(f"b_bar, T_s: expected three amplitudes and three positive durations, "
                         f"got {b_bar!r}, {T_s!r}")
    tau = np.mod(np.asarray(t_s, dtype=float), T.sum())
    edges = np.concatenate([[0.0], np.cumsum(T)])
    seg = np.clip(np.searchsorted(edges, tau, side="right") - 1, 0, 2)
    return b[seg] * np.sin(np.pi * (tau - edges[seg]) / T[seg])


# ----------------------------------------------------------------------------- PC-PI model
@dataclass(frozen=True, eq=False)
class PCPIModel:
    """Polynomial-corrected PI model (Eq. 8-9) from valve pressure to effective pressure.

    Attributes
    ----------
    pi : PIModel
        Play thresholds and weights in normalised units, and the scaling: input = pressure
        (bar), output = effective pressure (bar), both from 0 (so that 0 maps to 0).
    q : ndarray
        Polynomial weights ``omega_1 .. omega_Np`` on the normalised input.

    Examples
    --------
    >>> m = PCPIModel(PIModel(r=[0.0, 0.2], w=[0.8, 0.2], scaling=Scaling(0.0, 0.4, 0.0, 0.4)),
    ...               q=[0.0, 0.1])
    >>> mu, s = m.predict([0.0, 0.4, 0.2])
    >>> mu.round(4).tolist()
    [0.0, 0.424, 0.226]
    >>> res = m.invert(mu[1:2])
    >>> bool(res.converged.all()), round(float(res.x[0]), 6)
    (True, 0.4)
    """

    pi: PIModel
    q: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        if not isinstance(self.pi, PIModel):
            raise ValueError(f"PCPIModel.pi: expected a PIModel, got {type(self.pi).__name__}")
        q = np.asarray(self.q, dtype=float).reshape(-1)
        if not np.isfinite(q).all():
            raise ValueError("PCPIModel.q: non-finite weight")
        q.setflags(write=False)
        object.__setattr__(self, "q", q)

    @property
    def scaling(self) -> Scaling:
        return self.pi.scaling

    def initial_state(self) -> np.ndarray:
        """Demagnetised play states."""
        return self.pi.initial_state()

    def predict(self, p_bar, state=None) -> tuple[np.ndarray, np.ndarray]:
        """Effective pressure (bar) for a pressure series; returns ``(mu, state)``."""
        sc = self.scaling
        yn, s = ops.pcpi(sc.x_to_n(p_bar), self.pi.r, self.pi.w, self.q, state)
        return sc.y_from_n(yn), s

    def step(self, p_bar: float, state) -> np.ndarray:
        """Play states after one more pressure sample."""
        xn = float(self.scaling.x_to_n(p_bar))
        return np.minimum(np.maximum(np.asarray(state, float), xn - self.pi.r), xn + self.pi.r)

    def invert(self, mu_bar, state=None, tol: float = 1e-9, max_iter: int = 100
               ) -> ops.PCPIInverse:
        """Eq. 10 feedback inverse in physical units: the pressures (``x``, bar) that drive the
        model along ``mu_bar`` from ``state``, with per-sample convergence flags; ``residual``
        is in bar of effective pressure."""
        sc = self.scaling
        res = ops.pcpi_inverse(sc.y_to_n(mu_bar), self.pi.r, self.pi.w, self.q, state, tol=tol,
                               max_iter=max_iter)
        return ops.PCPIInverse(sc.x_from_n(res.x), res.iterations, res.converged,
                               res.residual * sc.y_span, res.state)

    def loop_gain(self, p_bar) -> np.ndarray:
        """Small-gain ratio ``|Q'(p)| / beta_1`` of the Eq. 10 loop right after a reversal (only
        the first play moves); below 1 the feedback inverse contracts from every state."""
        xn = self.scaling.x_to_n(p_bar)
        dq = np.polynomial.polynomial.polyval(xn, np.arange(1, self.q.size + 1) * self.q) \
            if self.q.size else np.zeros_like(np.asarray(xn, float))
        return np.abs(dq) / self.pi.w[0]

    def to_dict(self) -> dict:
        sc = self.scaling
        return {"r_norm": self.pi.r.tolist(), "w": self.pi.w.tolist(), "q_norm": self.q.tolist(),
                "scaling": {"p_min_bar": sc.x_min, "p_max_bar": sc.x_max,
                            "mu_min_bar": sc.y_min, "mu_max_bar": sc.y_max},
                "provenance": self.pi.provenance}

    @classmethod
    def from_dict(cls, doc: dict, where: str = "hysteresis") -> "PCPIModel":
        if not isinstance(doc, dict):
            raise ValueError(f"{where}: expected an object, got {type(doc).__name__}")
        for key in ("r_norm", "w", "q_norm", "scaling"):
            if key not in doc:
                raise ValueError(f"{where}: missing field {key!r}")
        sc = doc["scaling"]
        for key in ("p_min_bar", "p_max_bar", "mu_min_bar", "mu_max_bar"):
            if key not in sc:
                raise ValueError(f"{where}: scaling: missing field {key!r}")
        try:
            scaling = Scaling(sc["p_min_bar"], sc["p_max_bar"], sc["mu_min_bar"], sc["mu_max_bar"])
            return cls(PIModel(r=doc["r_norm"], w=doc["w"], scaling=scaling,
                               provenance=dict(doc.get("provenance", {}))), doc["q_norm"])
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: {exc}") from None


@dataclass(frozen=True)
class PCPIFit:
    """Result of :func:`fit_pcpi`.

    Attributes
    ----------
    model : PCPIModel
    rmse_bar : float
        RMS error of the effective pressure over the rows used.
    rows_used : int
        Rows inside the fit mask.
    max_loop_gain : float
        Largest :meth:`PCPIModel.loop_gain` over the data's pressure range.
    """

    model: PCPIModel
    rmse_bar: float
    rows_used: int
    max_loop_gain: float


def fit_pcpi(p_bar, mu_bar, n_play: int = 10, n_poly: int = 2, r_max: float = 0.4,
             mask=None, w_min: float = 1e-3, provenance: dict | None = None) -> PCPIFit:
    """Least-squares PC-PI model (Eq. 8-9) from pressure and effective-pressure series.

    Play thresholds are uniform on ``[0, r_max]`` (normalised input); play weights are bounded
    below (``w_1 >= w_min``, the others ``>= 0``) so that the PI part is invertible; the
    polynomial weights are free.

    The linear term of Eq. 9, ``omega_1 p``, is the same function as the play with threshold 0:
    the two weights cannot be told apart by any data, and how a solver splits their sum changes
    the loop gain of the Eq. 10 inverse (``|Q'| / beta_1``). The fit therefore folds it into
    ``beta_1`` (``omega_1 = 0``), the split with the smallest loop gain.

    Parameters
    ----------
    p_bar, mu_bar : array_like, shape (n,)
        Valve pressure and effective pressure, in time order (the plays need the history).
    n_play : int
        Number of play operators ``N_v`` (the first has threshold 0).
    n_poly : int
        Degree ``N_p`` of the polynomial correction (0 or 1: a plain PI model).
    r_max : float
        Largest threshold, normalised.
    mask : array_like of bool, optional
        Rows that enter the cost (all by default); the play states still follow every row.
    w_min : float
        Lower bound of the first play weight.
    provenance : dict, optional

    Examples
    --------
    >>> t = np.linspace(0, 6, 601)
    >>> p = 0.15 + 0.15 * np.sin(t) * np.exp(-0.1 * t)
    >>> truth = PCPIModel(PIModel(r=[0.0, 0.2], w=[0.7, 0.3],
    ...                           scaling=Scaling(0.0, p.max(), 0.0, 0.3)), q=[0.0, 0.2])
    >>> mu, _ = truth.predict(p)
    >>> fit = fit_pcpi(p, mu, n_play=2, n_poly=2, r_max=0.2)
    >>> fit.rmse_bar < 1e-9
    True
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
    scaling = Scaling(0.0, float(p.max()), 0.0, float(max(mu.max(), 1e-12)))
    xn, yn = scaling.x_to_n(p), scaling.y_to_n(mu)
    r = np.linspace(0.0, r_max, n_play) if n_play > 1 else np.zeros(1)
    plays = ops.play_bank(xn, r)[0]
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


# ----------------------------------------------------------------------------- SBPSA model
@dataclass(frozen=True, eq=False)
class SBPSAModel:
    """Everything the compensator needs: workspace polynomials (Eq. 2) and hysteresis (Eq. 8).

    Attributes
    ----------
    workspace : Workspace
    hysteresis : PCPIModel
    provenance : dict
    """

    workspace: Workspace
    hysteresis: PCPIModel
    provenance: dict = field(default_factory=dict)


def save_sbpsa_model(model: SBPSAModel, path: str | Path) -> Path:
    """Write the model as JSON (``schema_version``, ``kind = "sbpsa"``).

    Examples
    --------
    >>> import tempfile
    >>> ws = Workspace([[0.0, 100.0], [0.0, 200.0], [0.0, -100.0]], 0.0, 0.4)
    >>> hy = PCPIModel(PIModel(r=[0.0, 0.1], w=[0.9, 0.1], scaling=Scaling(0.0, 0.4, 0.0, 0.4)))
    >>> path = save_sbpsa_model(SBPSAModel(ws, hy), Path(tempfile.mkdtemp()) / "sbpsa.json")
    >>> load_sbpsa_model(path).hysteresis.pi.w.tolist()
    [0.9, 0.1]
    """
    doc = {"schema_version": SCHEMA_VERSION, "kind": "sbpsa",
           "workspace": model.workspace.to_dict(), "hysteresis": model.hysteresis.to_dict(),
           "provenance": model.provenance}
    return write_json(path, doc, indent=1)


def load_sbpsa_model(path: str | Path) -> SBPSAModel:
    """Read a model written by :func:`save_sbpsa_model`; ``ValueError`` names file and field."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: expected a JSON object")
    if doc.get("schema_version") != SCHEMA_VERSION:
        raise ValueError(f"{path}: unknown schema_version {doc.get('schema_version')!r} "
                         f"(this softact reads {SCHEMA_VERSION})")
    if doc.get("kind") != "sbpsa":
        raise ValueError(f"{path}: kind {doc.get('kind')!r} is not 'sbpsa'")
    for key in ("workspace", "hysteresis"):
        if key not in doc:
            raise ValueError(f"{path}: missing field {key!r}")
    return SBPSAModel(Workspace.from_dict(doc["workspace"], f"{path}: workspace"),
                      PCPIModel.from_dict(doc["hysteresis"], f"{path}: hysteresis"),
                      dict(doc.get("provenance", {})))


@dataclass(frozen=True)
class Identification:
    """Result of :func:`identify`.

    Attributes
    ----------
    model : SBPSAModel
    workspace_rmse_mm : ndarray, shape (3,)
        Eq. 2 fit residual on the quasi-static sweep, per axis.
    hysteresis_rmse_bar : float
        Eq. 8 fit residual of the effective pressure.
    hysteresis_rmse_mm : ndarray, shape (3,)
        Position error of ``Y(H[p])`` against the excitation's measured positions, per axis
        (rows inside the workspace range).
    mu_bar : ndarray
        Effective pressure recovered from the excitation's positions (Eq. 3).
    mask : ndarray of bool
        Rows of the excitation inside the workspace's sampled range (used by the fit).
    max_loop_gain : float
        See :attr:`PCPIFit.max_loop_gain`.
    """

    model: SBPSAModel
    workspace_rmse_mm: np.ndarray
    hysteresis_rmse_bar: float
    hysteresis_rmse_mm: np.ndarray
    mu_bar: np.ndarray
    mask: np.ndarray
    max_loop_gain: float


def identify(sweep: Log, excitation: Log, *, degree: int = 5, n_samples: int = 2001,
             skip_s: float = 0.0, n_play: int = 10, n_poly: int = 2,
             r_max: float = 0.4) -> Identification:
    """Seed 001 §2.3: workspace from the quasi-static sweep, hysteresis from the excitation.

    Parameters
    ----------
    sweep : Log
        Quasi-static sine sweep (Eq. 11 / 17): fits Eq. 2 against the valve's pressure reading.
    excitation : Log
        Three-hump excitation (Eq. 12): ``mu = Y^{-1}(y)`` (Eq. 3, ``F = I``), then Eq. 8-9 by
        least squares; rows whose ``mu`` is clamped at an end of the workspace range are left
        out of the cost.
    degree, n_samples : int
        Eq. 2 degree and number of sampled pairs.
    skip_s : float
        Leading part of the sweep left out (the approach from rest to the sweep's bias).
    n_play, n_poly, r_max
        See :func:`fit_pcpi`.
    """
    keep = sweep.t_s >= sweep.t_s[0] + skip_s
    if keep.sum() <= degree:
        raise ValueError(f"sweep: {int(keep.sum())} rows after skip_s = {skip_s} s")
    ws_fit = fit_workspace(sweep.p_meas_bar[keep], sweep.y_mm[keep], degree, n_samples,
                           provenance={"data": sweep.meta.get("source", "log"),
                                       "skip_s": float(skip_s)})
    ws = ws_fit.workspace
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
    return Identification(model, ws_fit.rmse_mm, hf.rmse_bar,
                          np.sqrt(np.mean(pos_err ** 2, axis=0)), inv.mu_bar, inside,
                          hf.max_loop_gain)


# ----------------------------------------------------------------------------- compensator
@dataclass(frozen=True)
class Compensated:
    """One sample of the Eq. 13 errors.

    Attributes
    ----------
    mu_d_bar, mu_bar : float
        ``Y^{-1}(y_d)`` and ``Y^{-1}(y)``.
    e_p_bar : float
        ``mu_d - mu``.
    p_d_bar, p_hat_bar : float
        ``H^{-1}_s(mu_d)`` (the feedforward pressure) and ``H^{-1}_s(mu)``.
    e_h_bar : float
        ``p_d - p_hat``: the compensated error.
    converged : bool
        Both Eq. 10 feedback inverses met their tolerance. When one diverges (the small-gain
        condition fails), its pressure is replaced by the one the model state stands at.
    """

    mu_d_bar: float
    mu_bar: float
    e_p_bar: float
    p_d_bar: float
    p_hat_bar: float
    e_h_bar: float
    converged: bool


class Compensator:
    """Polynomial and hysteresis compensators of seed 001 Fig. 2 (Eq. 3, 10, 13).

    Parameters
    ----------
    model : SBPSAModel
    F : array_like, optional
        Eq. 3 weight matrix (default identity: 3-D target; ``diag(1, 0, 0)``: x only, ...).
    tol, max_iter
        Tolerance (normalised) and iteration cap of the Eq. 10 feedback inverse.
    mode : {"operating-point", "literal"}
        ``"operating-point"`` (default): ``e_h = H^{-1}_s(mu_d) - H^{-1}_s(mu)`` (module notes).
        ``"literal"``: Eq. 13 as printed, the stateful inverse ``H^{-1}`` run on the error
        signal ``e_p`` itself (its own play states); then ``p_d = e_h`` and ``p_hat = 0``. Kept
        to show what the printed form does: its play offsets stay when ``e_p`` returns to 0.

    Examples
    --------
    >>> ws = Workspace([[0.0, 100.0], [0.0, 200.0], [0.0, -100.0]], 0.0, 0.4)
    >>> hy = PCPIModel(PIModel(r=[0.0, 0.1], w=[0.9, 0.1], scaling=Scaling(0.0, 0.4, 0.0, 0.4)))
    >>> comp = Compensator(SBPSAModel(ws, hy))
    >>> c = comp.update([20.0, 40.0, -20.0], [10.0, 20.0, -10.0], p_meas_bar=0.1)
    >>> round(c.e_p_bar, 4), round(c.e_h_bar, 4), c.converged
    (0.1, 0.1, True)
    """

    def __init__(self, model: SBPSAModel, F=None, *, tol: float = 1e-9, max_iter: int = 100,
                 mode: str = "operating-point"):
        if mode not in ("operating-point", "literal"):
            raise ValueError(f"mode must be 'operating-point' or 'literal', got {mode!r}")
        self.model, self.mode = model, mode
        self.search = WorkspaceSearch(model.workspace, F)
        self.F = self.search.F
        self.tol, self.max_iter = float(tol), int(max_iter)
        self.reset()

    def reset(self) -> None:
        """Demagnetised hysteresis state, no target cached."""
        self.state = self.model.hysteresis.initial_state()
        self.error_state = self.model.hysteresis.initial_state()
        self._target: tuple | None = None
        self._mu_d = 0.0
        self.n_unconverged = 0

    def inverse_position(self, y_mm) -> float:
        """``Y^{-1}(y)`` under this compensator's ``F``."""
        return float(self.search(y_mm).mu_bar[0])

    def feedforward(self, y_d, p_meas_bar: float, mu_d_bar: float | None = None
                    ) -> tuple[float, bool]:
        """``H^{-1}_s(Y^{-1}(y_d))`` after moving the state with ``p_meas_bar``: the open-loop
        command, and whether the feedback inverse converged (``mu_d_bar`` as in :meth:`update`)."""
        self.state = self.model.hysteresis.step(p_meas_bar, self.state)
        p_d, ok = self._inv(self._desired(y_d) if mu_d_bar is None else float(mu_d_bar))
        self.n_unconverged += not ok
        return p_d, ok

    def _desired(self, y_d) -> float:
        key = tuple(np.asarray(y_d, dtype=float).reshape(-1))
        if key != self._target:
            self._target, self._mu_d = key, self.inverse_position(key)
        return self._mu_d

    def _inv(self, mu: float) -> tuple[float, bool]:
        hy = self.model.hysteresis
        with np.errstate(over="ignore", invalid="ignore"):   # a diverging loop is reported
            res = hy.invert([mu], self.state, tol=self.tol, max_iter=self.max_iter)
        x = float(res.x[0])
        if not np.isfinite(x):  # diverged: hold the pressure the model state stands at
            x = float(hy.scaling.x_from_n(self.state[0]))
        return x, bool(res.converged[0])

    def update(self, y_d, y_mm, p_meas_bar: float, mu_d_bar: float | None = None) -> Compensated:
        """Eq. 13 for one sample: target ``y_d``, measured tip ``y_mm``, valve reading.

        ``mu_d_bar`` may carry ``Y^{-1}(y_d)`` computed beforehand for a whole reference (one
        vectorised search, see :class:`~softact.sbpsa.workspace.WorkspaceSearch`); by default it
        is searched here, once per distinct target."""
        self.state = self.model.hysteresis.step(p_meas_bar, self.state)
        mu_d = self._desired(y_d) if mu_d_bar is None else float(mu_d_bar)
        mu = self.inverse_position(y_mm)
        if self.mode == "literal":
            with np.errstate(over="ignore", invalid="ignore"):
                res = self.model.hysteresis.invert([mu_d - mu], self.error_state, tol=self.tol,
                                                   max_iter=self.max_iter)
            e_h, ok = float(res.x[0]), bool(res.converged[0])
            if np.isfinite(e_h):
                self.error_state = res.state
            else:
                e_h = 0.0
            self.n_unconverged += not ok
            return Compensated(mu_d, mu, mu_d - mu, e_h, 0.0, e_h, ok)
        p_d, ok_d = self._inv(mu_d)
        p_hat, ok = self._inv(mu)
        converged = ok_d and ok
        self.n_unconverged += not converged
        return Compensated(mu_d, mu, mu_d - mu, p_d, p_hat, p_d - p_hat, converged)


# ----------------------------------------------------------------------------- command line
def cli_sbpsa_identify(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``softact sbpsa-identify SWEEP.csv EXCITATION.csv -o MODEL.json``."""
    parser.add_argument("sweep", type=Path,
                        help="log of the quasi-static sweep (Eq. 11/17), columns t_s, p_cmd_bar, "
                             "p_meas_bar, x_mm, y_mm, z_mm")
    parser.add_argument("excitation", type=Path, help="log of the Eq. 12 excitation, same columns")
    parser.add_argument("-o", "--out", type=Path, required=True,
                        help="SBPSA model JSON to write (its folder is created if missing)")
    parser.add_argument("--degree", type=int, default=5, help="Eq. 2 degree per axis")
    parser.add_argument("--n-samples", type=int, default=1001, help="Eq. 3 sampled pairs")
    parser.add_argument("--skip-s", type=float, default=0.0,
                        help="leading seconds of the sweep left out (approach to its bias)")
    parser.add_argument("--n-play", type=int, default=6, help="Eq. 5 play operators")
    parser.add_argument("--n-poly", type=int, default=2, help="Eq. 9 polynomial degree")
    parser.add_argument("--r-max", type=float, default=0.3,
                        help="largest play threshold (normalised pressure)")
    parser.set_defaults(func=_run_identify)


def _run_identify(args: argparse.Namespace) -> int:
    check_output_file(args.out, option="--out")
    ident = identify(read_log(args.sweep), read_log(args.excitation), degree=args.degree,
                     n_samples=args.n_samples, skip_s=args.skip_s, n_play=args.n_play,
                     n_poly=args.n_poly, r_max=args.r_max)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_sbpsa_model(ident.model, args.out)
    ws = ident.model.workspace
    print(f"workspace: degree {ws.degree}, mu {ws.mu_min_bar:.3f}-{ws.mu_max_bar:.3f} bar, "
          f"RMSE per axis {np.round(ident.workspace_rmse_mm, 2).tolist()} mm")
    print(f"hysteresis: RMSE {ident.hysteresis_rmse_bar * 1000:.2f} mbar, tip RMSE per axis "
          f"{np.round(ident.hysteresis_rmse_mm, 2).tolist()} mm on {ident.mask.mean():.0%} of rows")
    gain = ident.max_loop_gain
    print(f"Eq. 10 loop gain {gain:.2f}: "
          + ("the feedback inverse contracts" if gain < 1 else
             "NOT below 1, the feedback inverse may not converge (try --n-poly 1)"))
    print(f"wrote {args.out}")
    return 0
