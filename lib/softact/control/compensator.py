"""The compensators of seed 001 Fig. 2, polynomial (Eq. 3) and hysteresis (Eq. 10), and the
errors of Eq. 13 they give the controller: ``e_p = Y^{-1}(y_d) - Y^{-1}(y)``, ``e_h = H^{-1}(e_p)``.

Read literally, a stateful inverse run on an error keeps its play offsets when the error returns
to zero; :class:`Compensator` applies ``H^{-1}`` at the operating point ``s`` (play states driven
by the valve's reading) instead: ``e_h = H^{-1}_s(Y^{-1}(y_d)) - H^{-1}_s(Y^{-1}(y))``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from softact.hysteresis.models import SBPSAModel
from softact.hysteresis.workspace import WorkspaceSearch

__all__ = ["Compensated", "Compensator"]


@dataclass(frozen=True)
class Compensated:
    """One sample of the Eq. 13 errors: ``mu_d = Y^{-1}(y_d)``, ``mu = Y^{-1}(y)``,
    ``e_p = mu_d - mu``, ``p_d = H^{-1}_s(mu_d)`` (the feedforward pressure),
    ``p_hat = H^{-1}_s(mu)``, ``e_h = p_d - p_hat``, and whether both Eq. 10 inverses converged
    (a diverging one gives the pressure the model state stands at)."""

    mu_d_bar: float
    mu_bar: float
    e_p_bar: float
    p_d_bar: float
    p_hat_bar: float
    e_h_bar: float
    converged: bool


class Compensator:
    """Polynomial and hysteresis compensators of seed 001 Fig. 2 (Eq. 3, 10, 13).

    ``F``: the Eq. 3 weight matrix (default identity, a 3-D target); ``tol``, ``max_iter``: the
    Eq. 10 inverse's (normalised) tolerance and cap; ``mode="literal"``: Eq. 13 as printed, the
    stateful inverse run on ``e_p`` itself (``p_d = e_h``, ``p_hat = 0``), to show its offsets.

    >>> from softact.hysteresis.models import PCPIModel, PIModel, Scaling
    >>> from softact.hysteresis.workspace import Workspace
    >>> ws = Workspace([[0.0, 100.0], [0.0, 200.0], [0.0, -100.0]], 0.0, 0.4)
    >>> hy = PCPIModel(PIModel(r=[0.0, 0.1], w=[0.9, 0.1], scaling=Scaling(0.0, 0.4, 0.0, 0.4)))
    >>> comp = Compensator(SBPSAModel(ws, hy))
    >>> round(comp.inverse_position([20.0, 40.0, -20.0]), 4)
    0.2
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
        """Eq. 13 for one sample: target ``y_d``, measured tip ``y_mm``, valve reading;
        ``mu_d_bar``: ``Y^{-1}(y_d)`` searched beforehand for a whole reference (else here,
        once per distinct target)."""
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
