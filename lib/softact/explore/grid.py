"""The grid explorer (notebook 02): one fit of an MPI grid search against the data.

:func:`grid_cell_view` runs a cell's fit over the data sets it is judged on;
:func:`plot_grid_cell` and :func:`describe_grid_cell` show it; :func:`grid_explorer` is the widgets.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from softact.explore.widgets import explorer
from softact.hysteresis.models import MPIModel

__all__ = ["GridCellView", "grid_heat", "grid_cell_view", "describe_grid_cell", "plot_grid_cell",
           "GridSource", "grid_renderer", "grid_explorer"]


def _scored(samples) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(t, x, y, mask)`` of a data set: ``(t, x, y)``, ``(t, x, y, mask)`` or a ``RawSamples``."""
    if hasattr(samples, "mask"):
        parts = (samples.t, samples.x, samples.y, samples.mask)
    else:
        parts = tuple(samples)
        if len(parts) not in (3, 4):
            raise ValueError(f"a data set is (t, x, y) or (t, x, y, mask), got {len(parts)} "
                             "arrays")
    t, x, y = (np.asarray(a, dtype=float).ravel() for a in parts[:3])
    mask = np.ones(t.size, dtype=bool) if len(parts) == 3 else np.asarray(parts[3], bool).ravel()
    if not t.size == x.size == y.size == mask.size:
        raise ValueError(f"a data set's t, x, y and mask differ in length: {t.size}, {x.size}, "
                         f"{y.size}, {mask.size}")
    if not mask.any():
        raise ValueError("a data set scores no sample (its mask is all False)")
    return t, x, y, mask


@dataclass(frozen=True, eq=False)
class GridCellView:
    """One fit of a grid search against the data (:func:`grid_cell_view`): the grid's heat map of
    ``heat_by``, and per data set its scored samples (physical units) and RMSE."""

    row: pd.Series
    model: MPIModel
    heat: pd.DataFrame
    heat_by: str
    series: dict
    rmse: dict


def grid_heat(table: pd.DataFrame, by: str = "rmse", candidates: bool = False) -> pd.DataFrame:
    """Lowest finite ``by`` per (n_p, n_d) over every other setting and start of a grid table
    (``candidates``: of its candidate fits only, NaN in a cell without one).

    >>> t = pd.DataFrame({"n_p": [1, 1, 2], "n_d": [0, 0, 1], "rmse": [0.5, 0.2, float("nan")],
    ...                   "candidate": [True, False, False]})
    >>> h = grid_heat(t)
    >>> h.index.tolist(), h.columns.tolist(), float(h.loc[1, 0]), bool(np.isnan(h.loc[2, 1]))
    ([1, 2], [0, 1], 0.2, True)
    """
    cells = {"index": sorted(table["n_p"].unique()), "columns": sorted(table["n_d"].unique())}
    if by not in table:
        raise ValueError(f"grid_heat: no column {by!r} in the grid table")
    sel = table[table["candidate"].astype(bool)] if candidates else table
    value = sel[by].astype(float)
    if not np.isfinite(value).any():
        return pd.DataFrame(np.nan, **cells)
    heat = sel[np.isfinite(value)].groupby(["n_p", "n_d"])[by].min().unstack("n_d")
    return heat.reindex(**cells).astype(float)


def grid_cell_view(table: pd.DataFrame, n_p: int, n_d: int, start_index: int, series: dict,
                   scaling, *, heat_by: str = "rmse", **settings) -> GridCellView:
    """A grid cell's fit against the data sets it is judged on.

    Of the cell's fits in ``table``, ``settings`` (e.g. ``lam_play=1e-4``) narrow them down and the
    lowest RMSE is taken. ``series``: data sets in physical units, each run from the demagnetised
    state and scored on its masked samples (so a window keeps its history, as the grid search).
    """
    from softact.identify.fitdata import FitData
    from softact.identify.grid import model_from_row

    sel = table[(table.n_p == int(n_p)) & (table.n_d == int(n_d))
                & (table.start_index == int(start_index))]
    for key, value in settings.items():
        sel = sel[sel[key] == value]
    if sel.empty:
        cells = sorted({(int(a), int(b)) for a, b in zip(table.n_p, table.n_d)})
        raise ValueError(f"no fit with n_p = {n_p}, n_d = {n_d}, start {start_index} "
                         f"{settings or ''} in the grid table; its cells (n_p, n_d): {cells}")
    ok = sel[np.isfinite(sel["rmse"].astype(float))]
    if ok.empty:
        raise ValueError(f"fit {sel.fit_id.iloc[0]} failed: {sel.message.iloc[0]}")
    row = ok.loc[ok["rmse"].astype(float).idxmin()]
    sets = {name: _scored(samples) for name, samples in series.items()}
    _, x0, y0, _ = next(iter(sets.values()))
    data = FitData.from_arrays(scaling.x_to_n(x0), scaling.y_to_n(y0), scaling)
    model = model_from_row(row, data)
    frames, rmse = {}, {}
    for name, (t, x, y, mask) in sets.items():
        y_model = model.predict(x)[0][mask]
        frames[name] = pd.DataFrame({"t_s": t[mask], "x": x[mask], "y": y[mask],
                                     "y_model": y_model, "residual": y_model - y[mask]})
        rmse[name] = float(np.sqrt(np.mean((y_model - y[mask]) ** 2)))
    return GridCellView(row, model, grid_heat(table, heat_by, candidates=True), heat_by, frames,
                        rmse)


def describe_grid_cell(view: GridCellView, y_unit: str = "mm") -> str:
    """One line: the fit, its status and the RMSE of every data set."""
    row = view.row
    flags = "candidate" if row["candidate"] else ", ".join(
        f for f, ok in (("not converged", row["status"] == "converged"),
                        ("unbounded", row["bounded"]), ("not sparse", row["sparse"])) if not ok)
    scores = ", ".join(f"{name} RMSE {value:.4g} {y_unit}" for name, value in view.rmse.items())
    return (f"n_p = {row['n_p']}, n_d = {row['n_d']}, start {row['start_index']} "
            f"({row['start']}): {row['status']}, {flags}; {scores}")


_HEAT_LABELS = {"rmse": "RMSE on the fitted rows", "raw_rmse": "RMSE on the raw samples",
                "val_rmse": "RMSE on the held-out samples"}


def plot_grid_cell(view: GridCellView, x_label: str = "pressure (bar)",
                   y_label: str = "position (mm)") -> Figure:
    """(A) data and model against the input; (B) residuals against time; (C) against the
    input; (D) the grid's heat map (``n_p`` across, ``n_d`` up) with this cell boxed."""
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Rectangle

    fig = Figure(figsize=(9.6, 6.6), layout="constrained")
    (ax_a, ax_d), (ax_b, ax_c) = fig.subplots(2, 2)
    colours = dict(zip(view.series, ("tab:blue", "tab:green", "tab:purple", "tab:brown")))
    for k, (name, frame) in enumerate(view.series.items()):
        c, z = colours[name], 2 + len(view.series) - k      # the first set drawn on top
        ax_a.plot(frame.x, frame.y, ".", ms=2, color=c, alpha=0.35, label=f"{name}: data",
                  zorder=z)
        ax_a.plot(frame.x, frame.y_model, lw=0.9, color=c, label=f"{name}: model", zorder=z)
        ax_b.plot(frame.t_s, frame.residual, lw=0.7, color=c,
                  label=f"{name}: RMSE {view.rmse[name]:.3g}", zorder=z)
        ax_c.plot(frame.x, frame.residual, ".", ms=2, color=c, zorder=z)
    ax_a.set(xlabel=x_label, ylabel=y_label)
    ax_a.set_title(f"(A) loops, n_p = {view.row['n_p']}, n_d = {view.row['n_d']}, start "
                   f"{view.row['start_index']} ({view.row['start']})", fontsize=9)
    ax_a.legend(fontsize=6.5, loc="upper left")
    for ax in (ax_b, ax_c):
        ax.axhline(0.0, color="black", lw=0.6)
        ax.set_ylabel(f"model - data ({y_label.split('(')[-1].rstrip(')')})")
    ax_b.set(xlabel="time (s)")
    ax_b.set_title("(B) residuals against time", fontsize=9)
    ax_b.legend(fontsize=6.5, loc="upper left")
    ax_c.set(xlabel=x_label)
    ax_c.set_title("(C) residuals against the input", fontsize=9)
    heat = view.heat
    values = heat.to_numpy(dtype=float).T                    # rows n_d, columns n_p
    finite = values[np.isfinite(values) & (values > 0)]
    norm = LogNorm(finite.min(), finite.max()) if finite.size and finite.min() < finite.max() \
        else None
    ax_d.set_facecolor("0.85")
    mesh = ax_d.imshow(values, origin="lower", aspect="auto", cmap="viridis", norm=norm,
                       extent=(-0.5, heat.shape[0] - 0.5, -0.5, heat.shape[1] - 0.5))
    fig.colorbar(mesh, ax=ax_d, label=f"lowest {_HEAT_LABELS.get(view.heat_by, view.heat_by)}")
    i = list(heat.index).index(view.row["n_p"])
    j = list(heat.columns).index(view.row["n_d"])
    ax_d.add_patch(Rectangle((i - 0.5, j - 0.5), 1, 1, fill=False, ec="red", lw=2))
    step_p = max(1, heat.shape[0] // 12)
    step_d = max(1, heat.shape[1] // 12)
    ax_d.set_xticks(range(0, heat.shape[0], step_p), [str(c) for c in heat.index[::step_p]],
                    fontsize=7)
    ax_d.set_yticks(range(0, heat.shape[1], step_d), [str(c) for c in heat.columns[::step_d]],
                    fontsize=7)
    ax_d.set(xlabel="play operators n_p", ylabel="dead-zone operators n_d")
    ax_d.grid(False)
    ax_d.set_title("(D) the grid's candidates, this cell boxed; grey: no candidate", fontsize=9)
    return fig


@dataclass(frozen=True, eq=False)
class GridSource:
    """A grid table, the data sets its cells are judged on, their normalisation and the heat map's column."""

    table: pd.DataFrame
    series: dict
    scaling: object
    heat_by: str = "rmse"

    def values(self, column: str) -> list:
        """The grid's distinct values of ``n_p``, ``n_d`` or ``start_index``, ascending."""
        return sorted(int(v) for v in self.table[column].unique())

    def best(self) -> tuple[int, int, int]:
        """``(n_p, n_d, start_index)`` of the candidate with the lowest ``heat_by``, else the first fit."""
        cand = self.table[self.table["candidate"].astype(bool)]
        value = cand[self.heat_by].astype(float)
        row = cand.loc[value.idxmin()] if np.isfinite(value).any() else self.table.iloc[0]
        return int(row["n_p"]), int(row["n_d"]), int(row["start_index"])


def grid_renderer(grids: dict) -> Callable[..., tuple[Figure, str]]:
    """``render(grid, n_p, n_d, start) -> (figure, text)`` over named :class:`GridSource` s (cached)."""
    cache: dict = {}

    def render(grid: str, n_p: int, n_d: int, start: int):
        if grid not in grids:
            raise ValueError(f"no grid {grid!r}; the grids: {list(grids)}")
        key = (grid, int(n_p), int(n_d), int(start))
        if key not in cache:
            src = grids[grid]
            cache[key] = grid_cell_view(src.table, n_p, n_d, start, src.series, src.scaling,
                                        heat_by=src.heat_by)
        view = cache[key]
        return plot_grid_cell(view), f"{grid}: {describe_grid_cell(view)}"

    return render


def grid_explorer(grids: dict, grid: str | None = None, cell: tuple | None = None,
                  name: str = "grid"):
    """The grid explorer: a dropdown of the grids and, for the chosen one, sliders over its
    ``n_p`` and ``n_d`` and a dropdown of its starts (:func:`explorer` over :func:`grid_renderer`).

    Each grid has its own controls (only the chosen grid's shown), so a cell on the screen is always
    one the grid holds; ``grid`` and ``cell`` are shown first (default: the first, its best).
    """
    import ipywidgets as widgets

    grid = grid if grid is not None else next(iter(grids))
    base = grid_renderer(grids)
    controls = {"grid": widgets.Dropdown(options=list(grids), value=grid, description="grid")}
    own = {}
    for key, src in grids.items():
        n_p, n_d, start = cell if (key == grid and cell is not None) else src.best()
        names = src.table.drop_duplicates("start_index").set_index("start_index")["start"]
        own[key] = {
            "n_p": widgets.SelectionSlider(options=src.values("n_p"), value=int(n_p),
                                           description="n_p", continuous_update=False),
            "n_d": widgets.SelectionSlider(options=src.values("n_d"), value=int(n_d),
                                           description="n_d", continuous_update=False),
            "start": widgets.Dropdown(options=[(f"{int(i)} ({names[i]})", int(i))
                                               for i in sorted(names.index)],
                                      value=int(start), description="start")}
        controls.update({f"{key}/{k}": w for k, w in own[key].items()})

    def show(change=None) -> None:
        chosen = controls["grid"].value
        for key, ws in own.items():
            for w in ws.values():
                w.layout.display = None if key == chosen else "none"

    def render(grid: str, **values):
        return base(grid, *(values[f"{grid}/{k}"] for k in ("n_p", "n_d", "start")))

    controls["grid"].observe(show, names="value")
    show()
    rows = [["grid", *(f"{key}/start" for key in grids)],
            [f"{key}/{k}" for key in grids for k in ("n_p", "n_d")]]
    return explorer(render, controls, name=name, rows=rows)
