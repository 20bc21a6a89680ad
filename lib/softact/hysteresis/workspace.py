"""Seed 001's 3-D workspace model: a polynomial per axis (Eq. 2) and its search inverse (Eq. 3).

The tip position is a polynomial of the effective pressure ``mu`` per axis (fitted by
:func:`softact.identify.workspace.fit_workspace`). Eq. 3, ``u = Y^{-1}(v) = S(F v)``, searches
sampled pairs for the least ``|F (Y(mu) - v)|`` on their piecewise-linear interpolant:

* ``F`` of rank 1 (e.g. ``diag(1, 0, 0)``, single-axis tracking): a binary search and linear
  interpolation when the projected samples are monotone (seed 001 §2.3), else the crossing
  nearest ``hint``;
* rank 2 or 3 (e.g. the identity): the nearest point of the polyline.

Seed 001 requires ``|F| = 1``, yet its own projections have determinant 0; any ``F`` of rank
>= 1 is accepted.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.polynomial import polynomial as P

__all__ = ["Workspace", "WorkspaceInverse", "WorkspaceSearch", "workspace_inverse", "weight_matrix"]

def weight_matrix(F) -> np.ndarray:
    """A checked 3x3 weight matrix ``F`` (finite, rank >= 1; a vector is its diagonal, ``None``
    the identity).

    >>> weight_matrix(None).tolist() == np.eye(3).tolist(), weight_matrix([1, 0, 0]).shape
    (True, (3, 3))
    """
    if F is None:
        return np.eye(3)
    F = np.asarray(F, dtype=float)
    if F.shape == (3,):
        F = np.diag(F)
    if F.shape != (3, 3):
        raise ValueError(f"F: expected a 3x3 matrix or a diagonal of 3, got shape {F.shape}")
    if not np.isfinite(F).all():
        raise ValueError("F: non-finite entry")
    if np.linalg.matrix_rank(F) == 0:
        raise ValueError("F: the zero matrix selects no direction")
    return F


@dataclass(frozen=True, eq=False)
class Workspace:
    """Eq. 2 polynomial model with the sampled input-output pairs its inverse searches.

    ``coef`` (3, N + 1) holds ``theta_i`` of x, y and z in ascending powers of ``mu`` (mm /
    bar^i); ``n_samples`` pairs span ``[mu_min_bar, mu_max_bar]`` (the identification data's
    range).
    """

    coef: np.ndarray
    mu_min_bar: float
    mu_max_bar: float
    n_samples: int = 2001
    provenance: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        coef = np.asarray(self.coef, dtype=float)
        if coef.ndim != 2 or coef.shape[0] != 3 or coef.shape[1] < 2:
            raise ValueError(f"Workspace.coef: expected shape (3, N + 1) with N >= 1, "
                             f"got {coef.shape}")
        if not np.isfinite(coef).all():
            raise ValueError("Workspace.coef: non-finite coefficient")
        if not (np.isfinite(self.mu_min_bar) and np.isfinite(self.mu_max_bar)
                and self.mu_min_bar < self.mu_max_bar):
            raise ValueError(f"Workspace: need mu_min_bar < mu_max_bar, got "
                             f"{self.mu_min_bar!r}, {self.mu_max_bar!r}")
        if int(self.n_samples) != self.n_samples or self.n_samples < 2:
            raise ValueError(f"Workspace.n_samples: expected an integer >= 2, got "
                             f"{self.n_samples!r}")
        coef.setflags(write=False)
        object.__setattr__(self, "coef", coef)
        object.__setattr__(self, "mu_min_bar", float(self.mu_min_bar))
        object.__setattr__(self, "mu_max_bar", float(self.mu_max_bar))
        object.__setattr__(self, "n_samples", int(self.n_samples))
        mu = np.linspace(self.mu_min_bar, self.mu_max_bar, self.n_samples)
        pos = self(mu)
        for arr in (mu, pos):
            arr.setflags(write=False)
        object.__setattr__(self, "_mu", mu)
        object.__setattr__(self, "_pos", pos)

    @property
    def degree(self) -> int:
        """Highest power ``N`` (seed 001: 5 on every axis)."""
        return self.coef.shape[1] - 1

    @property
    def resolution_bar(self) -> float:
        """Spacing of the sampled pairs."""
        return (self.mu_max_bar - self.mu_min_bar) / (self.n_samples - 1)

    @property
    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """The input-output pairs ``(mu (n,), position (n, 3))`` the inverse searches."""
        return self._mu, self._pos

    def __call__(self, mu_bar) -> np.ndarray:
        """Tip position (mm), shape ``(..., 3)``, for effective pressure(s) ``mu_bar``."""
        mu = np.asarray(mu_bar, dtype=float)
        return np.stack([P.polyval(mu, c) for c in self.coef], axis=-1)


@dataclass(frozen=True)
class WorkspaceInverse:
    """Result of :func:`workspace_inverse` per target: the effective pressure found, the
    residual ``|F (Y(mu) - v)|`` and whether it is within ``tol_mm`` (else the nearest answer)."""

    mu_bar: np.ndarray
    residual_mm: np.ndarray
    reachable: np.ndarray


class WorkspaceSearch:
    """The Eq. 3 search ``S(F v)`` prepared for one workspace and one ``F`` (reuse it in a loop);
    arguments as :func:`workspace_inverse`.

    >>> ws = Workspace([[0.0, 100.0], [0.0, 200.0], [0.0, -100.0]], 0.0, 0.4)
    >>> search = WorkspaceSearch(ws, np.diag([0, 1, 0]))
    >>> search.monotone, round(float(search([0.0, 50.0, 0.0]).mu_bar[0]), 4)
    (True, 0.25)
    """

    def __init__(self, ws: Workspace, F=None, tol_mm: float = 0.05) -> None:
        self.ws, self.F, self.tol_mm = ws, weight_matrix(F), float(tol_mm)
        self.rank = int(np.linalg.matrix_rank(self.F))
        mu, pos = ws.samples
        self._mu = mu
        if self.rank == 1:
            self._f = self.F[int(np.argmax(np.linalg.norm(self.F, axis=1)))]
            g = pos @ self._f
            steps = np.diff(g)
            self.monotone = bool((steps > 0).all() or (steps < 0).all())
            inc = self.monotone and steps[0] > 0
            self._g = g
            self._gs, self._ms = (g, mu) if inc or not self.monotone else (g[::-1], mu[::-1])
        else:
            G = pos @ self.F.T
            self.monotone = False
            self._a, self._ab = G[:-1], np.diff(G, axis=0)
            ab2 = np.einsum("ij,ij->i", self._ab, self._ab)
            self._ab2 = np.where(ab2 > 0, ab2, 1.0)

    def __call__(self, v, hint: float | None = None) -> WorkspaceInverse:
        """Search for target(s) ``v`` (shape (3,) or (n, 3)); ``hint`` as in
        :func:`workspace_inverse`."""
        v = np.atleast_2d(np.asarray(v, dtype=float))
        if v.ndim != 2 or v.shape[1] != 3:
            raise ValueError(f"v: expected shape (3,) or (n, 3), got {np.shape(v)}")
        bad = np.flatnonzero(~np.isfinite(v).all(axis=1))
        if bad.size:
            raise ValueError(f"v: non-finite target in row {bad[0]}")
        if self.rank == 1:
            c = v @ self._f
            mu = self._binary(c) if self.monotone else self._crossings(c, hint)
        else:
            mu = self._polyline(v @ self.F.T)
        residual = np.linalg.norm((self.ws(mu) - v) @ self.F.T, axis=1)
        return WorkspaceInverse(mu, residual, residual <= self.tol_mm)

    def _binary(self, c: np.ndarray) -> np.ndarray:
        gs, ms = self._gs, self._ms
        k = np.clip(np.searchsorted(gs, c) - 1, 0, gs.size - 2)        # binary search
        frac = np.clip((c - gs[k]) / (gs[k + 1] - gs[k]), 0.0, 1.0)    # linear interpolation
        return ms[k] + frac * (ms[k + 1] - ms[k])

    def _crossings(self, c: np.ndarray, hint: float | None) -> np.ndarray:
        g, mu = self._g, self._mu
        out = np.empty(c.size)
        for j, cj in enumerate(c):  # non-monotone projection: every crossing, nearest the hint
            d = g - cj
            seg = np.flatnonzero(d[:-1] * d[1:] <= 0)
            if seg.size == 0:
                out[j] = mu[int(np.argmin(np.abs(d)))]
                continue
            den = np.where(g[seg + 1] != g[seg], g[seg + 1] - g[seg], 1.0)
            cand = mu[seg] + np.clip(-d[seg] / den, 0.0, 1.0) * (mu[seg + 1] - mu[seg])
            out[j] = cand[int(np.argmin(np.abs(cand - (mu[0] if hint is None else hint))))]
        return out

    def _polyline(self, q: np.ndarray) -> np.ndarray:
        a, ab, ab2, mu = self._a, self._ab, self._ab2, self._mu
        out = np.empty(q.shape[0])
        for j, qj in enumerate(q):  # nearest point of every segment, then the nearest segment
            d = qj - a
            t = np.clip(np.einsum("ij,ij->i", d, ab) / ab2, 0.0, 1.0)
            r = d - t[:, None] * ab
            k = int(np.argmin(np.einsum("ij,ij->i", r, r)))
            out[j] = mu[k] + t[k] * (mu[k + 1] - mu[k])
        return out


def workspace_inverse(ws: Workspace, v, F=None, *, hint: float | None = None,
                      tol_mm: float = 0.05) -> WorkspaceInverse:
    """Seed 001 Eq. 3: the effective pressure whose position matches ``v`` (mm, shape (3,) or
    (n, 3)) under ``F`` (:func:`weight_matrix`).

    ``hint`` is the preferred ``mu`` where a rank-1 projection is not monotone (default the
    lowest); a weighted residual up to ``tol_mm`` counts as reachable.

    >>> ws = Workspace([[0.0, 100.0], [0.0, 200.0], [0.0, -100.0]], 0.0, 0.4)
    >>> res = workspace_inverse(ws, [[10.0, 20.0, -10.0], [50.0, 0.0, 0.0]], F=np.eye(3))
    >>> res.mu_bar.round(4).tolist(), res.reachable.tolist()
    ([0.1, 0.0833], [True, False])
    """
    return WorkspaceSearch(ws, F, tol_mm)(v, hint)
