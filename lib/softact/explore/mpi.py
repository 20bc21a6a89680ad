"""The MPI explorer (notebook 00): a model's branch from the state a reversal history leaves.

:func:`mpi_view` gives the branch, its dips, a target's roots and the command each inverse picks;
:func:`plot_mpi_view` draws it and :func:`describe_mpi_view` says it in one line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from softact.hysteresis.invertibility import branch_dips, mpi_branch, reversal_memory
from softact.hysteresis.models import MPIModel
from softact.protocols.seed000 import SETUP

__all__ = ["MPIView", "mpi_view", "describe_mpi_view", "plot_mpi_view", "inverse_sweep"]


@dataclass(frozen=True, eq=False)
class MPIView:
    """An MPI model from one reversal history (:func:`mpi_view`), in the model's units.

    ``path_*``: the history as slow ramps; ``branch_*``: the branch from the state, ascending
    (unloading below ``x0_bar``, loading above); ``dips`` in normalised units; ``exact_*`` and
    ``bisection_*``: each inverse's command, output and whether it met the target.
    """

    model: MPIModel
    history_bar: tuple
    x0_bar: float
    state: np.ndarray
    path_bar: np.ndarray
    path_mm: np.ndarray
    branch_bar: np.ndarray
    branch_mm: np.ndarray
    dips: tuple
    target_mm: float
    roots_bar: np.ndarray
    exact_bar: float
    exact_mm: float
    exact_met: bool
    bisection_bar: float
    bisection_mm: float
    bisection_met: bool
    bisection_iterations: int
    eps_mm: float

    @property
    def floor_mm(self) -> float:
        """Lowest output the state can reach (targets below are clamped)."""
        return float(self.branch_mm.min())

    @property
    def ceiling_mm(self) -> float:
        """Highest output the state can reach."""
        return float(self.branch_mm.max())


def mpi_view(model: MPIModel, history_bar, target_mm: float, eps_mm: float = SETUP.eps_mm,
             max_iter: int = SETUP.max_iter, ramp_step_bar: float | None = None) -> MPIView:
    """The branch from the state a reversal history leaves, its dips, the roots of a target and
    the command each inverse picks.

    ``history_bar``: inputs visited from the demagnetised state, reduced to the turning points kept;
    ``ramp_step_bar``: the drawn path's step (default 1/400 of the input range).

    >>> from softact import paper
    >>> v = mpi_view(paper.hbma_mpi(), [0.2], target_mm=10.0)
    >>> v.x0_bar, round(v.floor_mm, 2), round(v.ceiling_mm, 2), bool(v.bisection_met)
    (0.2, 4.0, 25.56, True)
    """
    sc = model.scaling
    if not np.isfinite(target_mm):
        raise ValueError(f"target_mm: expected a finite target, got {target_mm!r}")
    hist = reversal_memory(np.clip(np.asarray(history_bar, dtype=float).reshape(-1),
                                  sc.x_min, sc.x_max), start=sc.x_min)
    if hist:
        _, state = model.predict(np.array(hist))
    else:
        state = model.initial_state()
    x0 = hist[-1] if hist else sc.x_min
    x0n = float(sc.x_to_n(x0))
    xn, yn = mpi_branch(model.r, model.w, model.d, model.v, state, x_prev=x0n)
    hist_n = tuple(float(sc.x_to_n(h)) for h in hist)
    up, down = xn >= x0n, xn <= x0n
    dips = (branch_dips(xn[up], yn[up], hist_n, "inflation")
            + branch_dips(xn[down][::-1], yn[down][::-1], hist_n, "deflation"))
    step = ramp_step_bar or (sc.x_max - sc.x_min) / 400
    ramps = [np.array([sc.x_min])]
    for a, b in zip((sc.x_min, *hist[:-1]), hist):
        ramps.append(np.linspace(a, b, max(int(np.ceil(abs(b - a) / step)), 1) + 1)[1:])
    path = np.concatenate(ramps)
    path_mm, _ = model.predict(path)
    exact = model.invert([target_mm], state, method="exact", x_prev=x0)
    bis = model.invert([target_mm], state, eps=eps_mm, max_iter=max_iter, method="bisection")
    return MPIView(model, hist, float(x0), state, path, path_mm, sc.x_from_n(xn), sc.y_from_n(yn),
                   tuple(sorted(dips, key=lambda d: d.x_start)), float(target_mm),
                   model.roots(target_mm, state, x_prev=x0), float(exact.x[0]),
                   float(exact.y[0]), bool(exact.reachable[0]), float(bis.x[0]), float(bis.y[0]),
                   bool(bis.converged[0]), int(bis.iterations[0]), float(eps_mm))


def _history_text(view: MPIView) -> str:
    return " -> ".join(f"{x:.4g}" for x in (view.model.scaling.x_min, *view.history_bar))


def describe_mpi_view(view: MPIView, x_unit: str = "bar", y_unit: str = "mm") -> str:
    """One line: the state, its reach and dips, the target's roots and both commands.

    >>> from softact import paper
    >>> print(describe_mpi_view(mpi_view(paper.hbma_mpi(), [], target_mm=30.0)))
    ... # doctest: +NORMALIZE_WHITESPACE
    after 0 bar: reach 3.3-25.56 mm, 3 dip(s), deepest 0.299 mm; target 30 mm: out of reach,
    no root; exact 0.2000 bar (clamped, 25.56 mm), bisection 0.2000 bar (clamped, 25.56 mm,
    0 iterations)
    """
    span = view.model.scaling.y_span
    dips = (f"{len(view.dips)} dip(s), deepest {max(d.depth for d in view.dips) * span:.3g} "
            f"{y_unit}" if view.dips else "no dip")
    roots = (f"{view.roots_bar.size} root(s) at " + ", ".join(f"{x:.4f}" for x in view.roots_bar)
             + f" {x_unit}" if view.roots_bar.size else "out of reach, no root")
    ex = "met" if view.exact_met else f"clamped, {view.exact_mm:.4g} {y_unit}"
    bi = ("met" if view.bisection_met else "clamped" if not (
        view.floor_mm - 1e-9 <= view.target_mm <= view.ceiling_mm + 1e-9) else "missed")
    bi = bi if bi == "met" else f"{bi}, {view.bisection_mm:.4g} {y_unit}"
    return (f"after {_history_text(view)} {x_unit}: reach {view.floor_mm:.4g}-"
            f"{view.ceiling_mm:.4g} {y_unit}, {dips}; target {view.target_mm:.4g} {y_unit}: "
            f"{roots}; exact {view.exact_bar:.4f} {x_unit} ({ex}), bisection "
            f"{view.bisection_bar:.4f} {x_unit} ({bi}, {view.bisection_iterations} iterations)")


def plot_mpi_view(view: MPIView, x_label: str = "pressure (bar)",
                  y_label: str = "apex position (mm)") -> Figure:
    """(A) the history and the branch from its state with the dips shaded, the target, its roots
    and both commands; (B) the same around the target's roots.

    >>> from softact import paper
    >>> fig = plot_mpi_view(mpi_view(paper.hbma_mpi(), [0.192, 0.0], target_mm=6.1))
    >>> [ax.get_title()[:3] for ax in fig.axes]
    ['(A)', '(B)']
    """
    sc = view.model.scaling
    fig = Figure(figsize=(9.4, 4.0), layout="constrained")
    ax_a, ax_b = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.5, 1]})
    x0 = view.x0_bar
    up, down = view.branch_bar >= x0, view.branch_bar <= x0
    roots_bar = view.roots_bar
    for ax in (ax_a, ax_b):
        ax.plot(view.path_bar, view.path_mm, color="0.6", lw=0.9, label="history")
        ax.plot(view.branch_bar[up], view.branch_mm[up], color="tab:blue", lw=1.4,
                label="loading branch (inflate from the state)")
        ax.plot(view.branch_bar[down], view.branch_mm[down], color="tab:red", lw=1.4,
                label="unloading branch (deflate from the state)")
        for n, dip in enumerate(view.dips):
            colour = "tab:blue" if dip.direction == "inflation" else "tab:red"
            ax.axvspan(sc.x_from_n(dip.x_start), sc.x_from_n(dip.x_end), color=colour,
                       alpha=0.12, lw=0, label="dips (output runs back)" if n == 0 else None)
        ax.axhline(view.target_mm, color="black", lw=0.8, ls="--",
                   label=f"target {view.target_mm:.2f} mm")
        ax.plot(roots_bar, np.full(roots_bar.size, view.target_mm), "o", mfc="white",
                mec="black", ms=6, label=f"{roots_bar.size} root(s)")
        ax.plot([view.exact_bar], [view.exact_mm], "o", color="black", ms=4,
                label=f"exact inverse: {view.exact_bar:.4f} bar")
        ax.plot([view.bisection_bar], [view.bisection_mm], "x", color="tab:orange", ms=8, mew=2,
                label=f"bisection: {view.bisection_bar:.4f} bar")
        ax.plot([x0], [view.branch_mm[np.argmin(np.abs(view.branch_bar - x0))]], "s",
                color="0.3", ms=4)
        ax.set_xlabel(x_label)
        ax.set_ylabel(y_label)
    ax_a.set_title(f"(A) after {_history_text(view)} bar (state: square)", fontsize=9)
    ax_a.legend(fontsize=6.5, loc="upper left")
    picks = np.concatenate([roots_bar, [view.exact_bar, view.bisection_bar]])
    width = max(float(np.ptp(picks)), 0.004 * (sc.x_max - sc.x_min))
    xa, xb = picks.min() - 0.35 * width, picks.max() + 0.35 * width
    near = (view.branch_bar >= xa) & (view.branch_bar <= xb)
    seen = np.concatenate([np.interp([xa, xb], view.branch_bar, view.branch_mm),
                           view.branch_mm[near], [view.target_mm]])
    pad = 0.1 * max(float(np.ptp(seen)), 4 * view.eps_mm)
    ax_b.axhspan(view.target_mm - view.eps_mm, view.target_mm + view.eps_mm, color="tab:orange",
                 alpha=0.15, lw=0)
    ax_b.set_xlim(xa, xb)
    ax_b.set_ylim(seen.min() - pad, seen.max() + pad)
    ax_b.set_title(f"(B) near the roots; band: the bisection's ±{view.eps_mm:g} mm",
                   fontsize=9)
    return fig


def inverse_sweep(model: MPIModel, history_bar, direction: int, step_mm: float,
                  eps_mm: float = SETUP.eps_mm, max_iter: int = SETUP.max_iter) -> tuple:
    """A slow target sweep from a history's state (``direction`` 1 up, -1 down): each inverse's
    commands and how often their direction reverses.

    >>> from softact import paper
    >>> targets, commands = inverse_sweep(paper.hbma_mpi(), [], 1, 0.5)
    >>> round(float(targets[0]), 2), commands["exact"][1] <= commands["bisection"][1]
    (3.8, True)
    """
    sc = model.scaling
    _, s0 = model.predict(history_bar) if len(history_bar) else (None, model.initial_state())
    x0 = history_bar[-1] if len(history_bar) else sc.x_min
    side = np.linspace(x0, sc.x_max if direction > 0 else sc.x_min, 4001)
    h_side, _ = model.predict(side, s0)
    end = h_side.max() if direction > 0 else h_side.min()
    targets = np.arange(h_side[0] + direction * step_mm, end, direction * step_mm)
    commands = {}
    for method in ("bisection", "exact"):
        res = model.invert(targets, s0, eps=eps_mm, max_iter=max_iter, method=method)
        dx = np.diff(np.concatenate([[x0], res.x]))
        moves = np.sign(dx[np.abs(dx) > 1e-12])
        commands[method] = (res.x, int((moves[1:] != moves[:-1]).sum()))
    return targets, commands
