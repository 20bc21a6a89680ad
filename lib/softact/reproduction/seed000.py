"""Seed 000 (Sowaruth and Herzig, HBMA, MPI feedforward): every finding.

Three groups of rows:

* :func:`paper_rows`: the paper's numbers against its own printed values, tables and published
  model (Tables II-III with the normalisation inferred in :mod:`softact.paper`);
* :func:`grid_rows`: notebook 02's identification (``results_dir()/02_mpi_grid_search``:
  ``grid/best_model.json`` and ``poly_p_of_h.json``, each with its RMSE in ``provenance``);
* :func:`controller_rows`: notebook 03's trials on the virtual rig
  (``results_dir()/03_controller_runs``: ``steps.csv``, one row per step and trial with the
  steady-state statistics of :func:`softact.metrics.steady_state_errors`; ``summary.csv``, per
  phase over the trials (:func:`softact.metrics.steady_state_summary`); and every trial's run
  folder ``TRAJECTORY/CONTROLLER/trial_N`` with ``run.json`` and ``commands.csv``).

A row whose notebook has not run says so (verdict ``not run``). :func:`rows` is all three.

Examples
--------
>>> r = {r.item: r for r in paper_rows()}["overall steady-state standard deviation, full inflation"]
>>> r.verdict, r.workbook_value.split(";")[0]
('unstated in the paper', 'mean of the phases 0.138 mm')
"""

from __future__ import annotations

import json
import math
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from softact import paper, paths
from softact.hysteresis.operators import dead_zone
from softact.protocols import seed000 as protocol
from softact.reproduction import claims
from softact.reproduction.common import Row, decimals

__all__ = ["rows", "paper_rows", "grid_rows", "controller_rows", "branch", "inverse_study",
           "GRID_FOLDER", "TRIALS_FOLDER"]

SEED = "seed000"
#: Notebook 02's and 03's result folders under ``results_dir()``.
GRID_FOLDER = "02_mpi_grid_search"
TRIALS_FOLDER = "03_controller_runs"


# ----------------------------------------------------------------------------- published model
def branch(model, state, x_bar) -> np.ndarray:
    """Model output (mm) at each input of ``x_bar`` (bar) from the fixed play ``state``: the
    trial evaluations of a bisection, which never move the state.

    >>> m = paper.hbma_mpi()
    >>> y, s = m.predict([0.05, 0.12])
    >>> bool(np.isclose(branch(m, m.predict([0.05])[1], [0.12])[0], y[1]))
    True
    """
    xn = np.asarray(model.scaling.x_to_n(np.asarray(x_bar, dtype=float)), dtype=float)
    plays = np.clip(np.asarray(state, dtype=float)[None, :], xn[:, None] - model.r[None, :],
                    xn[:, None] + model.r[None, :])
    z = plays @ model.w
    yn = z + (dead_zone(z, model.d) @ model.v if model.n_d else 0.0)
    return model.scaling.y_from_n(yn)


def inverse_study(model=None, eps_mm: float = protocol.SETUP.eps_mm,
                  max_iter: int = protocol.SETUP.max_iter,
                  sweep_step_mm: float = 0.01, n_grid: int = 2001) -> dict:
    """The paper's stateful bisection (Eq. 6-8) on a model, as the controller runs it.

    Along seed 000's full-inflation trajectory from the demagnetised state, and along a slowly
    rising target sweep (3.5 -> 20.5 mm in ``sweep_step_mm``): for every command, whether the
    target lies between the outputs at the ends of the pressure range from the current state
    (then a sign change brackets it and the bisection must meet ``eps``), whether it converged,
    its iterations, and how many roots the target has on the branch (sign changes on a grid of
    ``n_grid`` pressures). Also the commanded pressure's reversals and largest jump on the sweep.
    """
    model = model if model is not None else paper.hbma_mpi()
    xs = np.linspace(model.scaling.x_min, model.scaling.x_max, n_grid)
    out = {}
    for name, targets in (("trajectory", protocol.seed000_full().targets),
                          ("sweep", np.arange(3.5, 20.5 + 1e-9, sweep_step_mm))):
        state = model.initial_state() if hasattr(model, "initial_state") else np.zeros(model.n_p)
        rec = {"bracketed": [], "converged": [], "iterations": [], "roots": [], "x": []}
        for t in targets:
            y = branch(model, state, xs)
            rec["bracketed"].append(bool(min(y[0], y[-1]) - eps_mm <= t <= max(y[0], y[-1]) + eps_mm))
            rec["roots"].append(int(np.sum(np.diff(np.sign(y - t)) != 0)))
            res = model.invert(np.array([t]), state, eps=eps_mm, max_iter=max_iter,
                               method="bisection")
            rec["converged"].append(bool(res.converged[0]))
            rec["iterations"].append(int(res.iterations[0]))
            rec["x"].append(float(res.x[0]))
            state = res.state
        out[name] = {k: np.asarray(v) for k, v in rec.items()} | {"targets": np.asarray(targets)}
    sw = out["sweep"]
    dx = np.diff(sw["x"])
    for name in ("trajectory", "sweep"):
        out[name]["cap_hits"] = int((out[name]["iterations"] >= max_iter).sum())
    out["sweep"]["reversals"] = int((dx < -1e-12).sum())
    out["sweep"]["largest_jump_bar"] = float(np.abs(dx).max())
    return out


def _loop1(model):
    x = np.linspace(model.scaling.x_min, model.scaling.x_max, 4001)
    up, s_top = model.predict(x)
    down_rev, _ = model.predict(x[::-1], s_top)
    down = down_rev[::-1]                                    # deflation branch, by pressure
    return x, up, down


def improvement_range(a: str, b: str) -> dict:
    """``100 (1 - a / b)`` and its range over the printed rounding of ``a`` and ``b``.

    >>> {k: round(v, 2) for k, v in improvement_range("0.807", "2.79").items()}
    {'value': 71.08, 'lo': 71.01, 'hi': 71.14}
    """
    ha, hb = 0.5 * 10.0 ** -decimals(str(a)), 0.5 * 10.0 ** -decimals(str(b))
    a, b = float(a), float(b)
    return {"value": (1 - a / b) * 100, "lo": (1 - (a + ha) / (b - hb)) * 100,
            "hi": (1 - (a - ha) / (b + hb)) * 100}


def pooled(printed: float, inflation: float, deflation: float, steps: list) -> dict:
    """Two phases' values pooled: their range, plain and step-weighted means, and the inflation
    weight the ``printed`` pooled value needs.

    >>> r = pooled(0.134, 0.157, 0.119, [18, 17])
    >>> round(r["mean"], 3), round(r["weighted"], 3), round(r["weight"], 2), r["lo"]
    (0.138, 0.139, 0.39, 0.119)
    """
    i, d = float(inflation), float(deflation)
    return {"lo": min(i, d), "hi": max(i, d), "mean": (i + d) / 2,
            "weighted": (steps[0] * i + steps[1] * d) / sum(steps),
            "weight": (float(printed) - d) / (i - d)}


def percent(mean: float, range: float) -> dict:
    """``mean`` as a percentage of ``range``.

    >>> round(percent(0.685, 7)["percent"], 2)
    9.79
    """
    return {"percent": float(mean) / float(range) * 100}


def half_range(top: float, floor: float, peak: float) -> dict:
    """The half-inflation trajectory's span and its share of the full one and of its peak.

    >>> half_range(10.5, 3.5, 20.5)["span"]
    7.0
    """
    span = float(top) - float(floor)
    return {"span": span, "of_range": span / (float(peak) - float(floor)),
            "of_peak": float(top) / float(peak)}


def eps_range(eps: float, norm: float) -> dict:
    """The position span (mm) that makes ``eps`` mm the printed ``norm``: the model's inferred
    span, the nominal one and the range the printed rounding allows.

    >>> r = eps_range(0.05, 0.0022)
    >>> round(r["span"], 1), round(r["lo"], 1), round(r["hi"], 1), round(r["nominal"], 1)
    (22.4, 22.2, 23.3, 22.7)
    """
    span = paper.hbma_mpi().scaling.y_span
    half = 0.5 * 10.0 ** -decimals(str(norm))
    return {"span": span, "normalised": float(eps) / span, "nominal": float(eps) / float(norm),
            "lo": float(eps) / (float(norm) + half), "hi": float(eps) / (float(norm) - half)}


@lru_cache(maxsize=None)
def _models() -> tuple:
    """The published MPI model and P(H), and loop 1 of the MPI model (pressure, inflation and
    deflation branches)."""
    mpi, poly = paper.hbma_mpi(), paper.hbma_poly()
    return mpi, poly, *_loop1(mpi)


def published(rmse: float = math.nan) -> dict:
    """The published models' numbers the rows read: P(H)'s RMSE against the MPI model's loops,
    its degree and where it falls (also as a share of the printed ``rmse``), Tables II-III's
    counts, decimals and near-zero weights, and loop 1's peak and ends.

    Examples
    --------
    >>> r = published(0.0143)
    >>> round(r["poly_rmse_bar"], 4), round(r["fall_from"], 2), round(r["fall_share"], 2)
    (0.0159, 9.97, 0.2)
    >>> r["plays"], r["dead_zones"], r["zero"]
    (28, 30, 2)
    """
    mpi, poly, x, up, _ = _models()
    st = protocol.SETUP.staircase()
    h_st, _ = mpi.predict(st.p_bar)
    h = np.linspace(3.5, 20.5, 17001)
    neg = h[np.gradient(poly(h), h) < 0]
    t1 = paper.table("seed000_table1")
    raw = [v for f in ("seed000_table2", "seed000_table3")
           for v in pd.read_csv(paths.paper_dir() / f"{f}.csv", comment="#", dtype=str)
           .iloc[:, 1:].to_numpy().ravel()]
    weights = np.concatenate([mpi.w, mpi.v])
    zero = int((np.abs(weights) <= 1e-3).sum())
    p_from, p_to = float(poly(neg.min())), float(poly(neg.max()))
    rmse = float(np.sqrt(np.mean((poly(h_st) - st.p_bar) ** 2)))
    return {"poly_rmse_bar": rmse, "poly_bottom": int(t1.power.min()),
            "poly_top": int(t1.power.max()), "fall_from": float(neg.min()),
            "fall_to": float(neg.max()), "p_from": p_from, "p_to": p_to,
            "poly_fall": p_from - p_to, "fall_share": (p_from - p_to) / float(rmse),
            "plays": mpi.n_p, "dead_zones": mpi.n_d,
            "three_decimals": sum(len(v.split(".")[1]) == 3 for v in raw if "." in v),
            "printed_values": len(raw), "zero": zero, "weights": weights.size,
            "zero_pct": zero / weights.size * 100, "loop1_peak": float(up.max()),
            "loop1_peak_bar": float(x[np.argmax(up)]),
            "loop1_at_019": float(np.interp(0.19, x, up)),
            "at_zero": float(mpi.predict([0.0])[0][0]),
            "after_loop1": float(mpi.predict(st.p_bar[st.loop == 1])[0][-1])}


def plateau(low: float, high: float) -> dict:
    """The pressures (bar) at which loop 1's branches of the published model cross
    ``low``-``high`` mm.

    >>> r = plateau(8.5, 14)
    >>> round(r["up_lo"], 3), round(r["down_lo"], 3)
    (0.119, 0.083)
    """
    _, _, x, up, down = _models()
    band_up = x[(up >= float(low)) & (up <= float(high))]
    band_dn = x[(down >= float(low)) & (down <= float(high))]
    return {"up_lo": float(band_up.min()), "up_hi": float(band_up.max()),
            "up_mean": float(band_up.mean()), "down_lo": float(band_dn.min()),
            "down_hi": float(band_dn.max())}


def offset(low: float, high: float) -> dict:
    """Where loop 1's branches of the published model are farthest apart: the pressure, both
    positions and their distances from ``low`` and ``high`` mm.

    >>> r = offset(7, 20)
    >>> round(r["at_bar"], 3), round(r["up"], 1), round(r["down"], 1)
    (0.113, 6.6, 20.3)
    """
    _, _, x, up, down = _models()
    i = int(np.argmax(down - up))
    return {"at_bar": float(x[i]), "up": float(up[i]), "down": float(down[i]),
            "off_low": abs(float(up[i]) - float(low)), "off_high": abs(float(down[i]) - float(high))}


def poly_deviation(floor: float) -> dict:
    """Where Table I's P(H) is farthest (mm, at equal pressure) from loop 1's branches of the
    published model, for H from ``floor`` to 25.5 mm.

    >>> round(poly_deviation(3.5)["at_mm"], 1)
    16.9
    """
    _, poly, x, up, down = _models()
    H = np.linspace(float(floor), 25.5, 2201)
    P = poly(H)
    dev = np.maximum(np.abs(H - np.interp(P, x, up)), np.abs(H - np.interp(P, x, down)))
    j = int(np.argmax(dev))
    return {"at_mm": float(H[j]), "deviation": float(dev[j])}


@lru_cache(maxsize=None)
def bisection() -> dict:
    """:func:`inverse_study` of the published model, counted: iterations along the trajectory,
    the commands that fail to converge although bracketed or hit the cap, and the sweep's roots
    and reversals."""
    study = inverse_study(_models()[0])
    tr, sw = study["trajectory"], study["sweep"]
    brk, conv = tr["bracketed"], tr["converged"]
    cap_hits = tr["cap_hits"] + sw["cap_hits"]
    return {"median": float(np.median(tr["iterations"])), "max": int(tr["iterations"].max()),
            "ten_or_more": int((tr["iterations"] >= 10).sum()), "steps": tr["iterations"].size,
            "traj_ok": int((brk & conv).sum()), "clamped": int((~brk).sum()),
            "sweep_ok": int((sw["bracketed"] & sw["converged"]).sum()),
            "sweep_bracketed": int(sw["bracketed"].sum()), "cap_hits": cap_hits,
            "failures": int((brk & ~conv).sum() + (sw["bracketed"] & ~sw["converged"]).sum()
                            + cap_hits),
            "multi": int((sw["roots"] > 1).sum()), "sweep_targets": sw["targets"].size,
            "reversals": sw["reversals"], "largest_jump": sw["largest_jump_bar"]}


def paper_rows() -> list[Row]:
    """Seed 000's numbers from its own text, tables and published model: the claims table's
    ``paper`` rows."""
    return claims.build(SEED, "paper")


# ----------------------------------------------------------------------------- notebook 02
def _json(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.is_file() else None


def fit(fit: str, grid: Path | None = None) -> dict | None:
    """Notebook 02's ``mpi`` (grid-selected MPI model) or ``poly`` (P(H)) fit, from its
    provenance: RMSE, unit, configuration, and the data it was fitted to.

    >>> fit("mpi", Path("/nonexistent")) is None
    True
    """
    folder = Path(grid) if grid is not None else paths.results_dir() / GRID_FOLDER
    best = _json(folder / "grid" / "best_model.json")
    doc = best if fit == "mpi" else _json(folder / "poly_p_of_h.json")
    if best is None or doc is None:
        return None
    data = best.get("provenance", {}).get("data", {}).get("data_file", "")
    prov = doc.get("provenance", {})
    return {"fit_rmse": prov.get("rmse", math.nan), "fit_unit": prov.get("rmse_unit", ""),
            "fit_np": prov.get("config", {}).get("n_p"), "fit_nd": prov.get("config", {}).get("n_d"),
            "data": ("the bundled virtual-rig characterisation" if "virtual" in data
                     else f"data generated from the published model ({Path(data).name})" if data
                     else "notebook 02's data")}


def grid_rows(folder: str | Path | None = None) -> list[Row]:
    """The two published fits against notebook 02's (``results_dir()/02_mpi_grid_search``):
    the claims table's ``grid`` rows."""
    return claims.build(SEED, "grid", grid=folder)


# ----------------------------------------------------------------------------- notebook 03
def _trials(trials, mpi_name: str, poly_name: str, trajectory: str) -> dict | None:
    """Notebook 03's ``steps.csv`` and ``summary.csv`` when they hold ``trajectory`` for both
    controllers (MPI alone for ``half``), and the twin's parameters from a trial's ``run.json``
    (or, for trials on the rig, ``twin``: the text that says so)."""
    folder = Path(trials) if trials is not None else paths.results_dir() / TRIALS_FOLDER
    if not ((folder / "steps.csv").is_file() and (folder / "summary.csv").is_file()):
        return None
    steps, summary = pd.read_csv(folder / "steps.csv"), pd.read_csv(folder / "summary.csv")
    need = {mpi_name, poly_name} if trajectory == "full" else {mpi_name}
    if not need <= set(steps.controller) or trajectory not in set(steps.trajectory):
        return None
    runs = sorted((folder / trajectory / mpi_name.replace("+", "_")).glob("trial_*/run.json"))
    doc = json.loads(runs[0].read_text()) if runs else {}
    twin = doc.get("virtual_rig", {}).get("twin", {}) if doc.get("virtual") else {}
    s = steps[steps.n > 0].assign(total=lambda d: d.n * d.mean_abs)
    g = s.groupby(["trajectory", "controller", "trial", "phase"])
    summ = summary.set_index(["trajectory", "controller", "phase"])

    def val(ctrl, phase, col):
        return float(summ.loc[(trajectory, ctrl, phase), col])

    n = int(summ.loc[(trajectory, mpi_name, "all"), "trials"]) if "trials" in summ else 0
    r = val(mpi_name, "all", "repeatability_mm")
    per = (f" ({val(mpi_name, 'inflation', 'repeatability_mm'):.3f}, "
           f"{val(mpi_name, 'deflation', 'repeatability_mm'):.3f})" if trajectory == "full" else "")
    trials_text = f"{n} trial" + ("" if n == 1 else "s")
    rig = {} if twin else {"twin": "measured on the rig of notebook 03's port"}
    return rig | {k: twin.get(k, "n/a") for k in ("reg_tau_s", "p_deadband_bar", "h_residual_mm",
                                            "creep_tau_s", "sensor_noise_bar", "camera_noise_mm")} | {
        "creep_fraction": twin.get("creep_fraction", 0), "steps": steps, "val": val,
        "phases": pd.DataFrame({"mean_abs": g.total.sum() / g.n.sum()}),
        "repeatability": (f"{r:.3f} mm{per} over {trials_text}" if math.isfinite(r) else
                          f"none from {trials_text} (needs at least 2)")}


def trial_phase(phase: str, trials=None, mpi_name: str = "mpi", poly_name: str = "poly") -> dict | None:
    """Full inflation, one ``phase``: both controllers' mean and largest errors over the trials,
    and in how many trials the MPI controller's mean error is not below P(H)'s."""
    tr, phase = _trials(trials, mpi_name, poly_name, "full"), str(phase)
    if tr is None:
        return None
    by = tr["phases"].xs("full", level="trajectory").xs(phase, level="phase").mean_abs
    a, b = by.xs(mpi_name, level="controller"), by.xs(poly_name, level="controller")
    both = a.index.intersection(b.index)
    val = tr["val"]
    return tr | {"mean_mpi": val(mpi_name, phase, "mean_abs_mm"),
                 "mean_poly": val(poly_name, phase, "mean_abs_mm"),
                 "max_mpi": val(mpi_name, phase, "max_abs_mm"),
                 "max_poly": val(poly_name, phase, "max_abs_mm"),
                 "not_lower": int((a[both] >= b[both]).sum()),
                 "improvements": (100 * (1 - a[both] / b[both])).to_numpy(),
                 "trials_text": f"{len(both)} trial" + ("" if len(both) == 1 else "s")}


def trial_full(trials=None, mpi_name: str = "mpi", poly_name: str = "poly") -> dict | None:
    """Full inflation over both phases: the improvement per phase (mean and trials' range), the
    largest errors, P(H)'s signed error below and above 8.5 mm, and each controller's difference
    between the phases' mean errors."""
    ph = {p: trial_phase(p, trials, mpi_name, poly_name) for p in ("inflation", "deflation")}
    if ph["inflation"] is None:
        return None
    tr = ph["inflation"]
    st = tr["steps"]
    sel = st[(st.trajectory == "full") & (st.controller == poly_name)]
    per = sel.groupby("index").agg(target=("target", "first"), phase=("phase", "first"),
                                   err=("mean_error", "mean"))
    up = per.phase == "inflation"
    spread = ", ".join(f"{p} {v.mean():.1f} % " + (f"(trials {v.min():.1f}-{v.max():.1f} %)"
                                                   if v.size > 1 else "(1 trial)")
                       for p, v in ((p, ph[p]["improvements"]) for p in ph))
    return tr | {f"max_{c}_{p}": ph[p][f"max_{c}"] for c in ("mpi", "poly") for p in ph} | {
        "spread": spread, "lag": float(per.err[up & (per.target <= 8.5)].mean()),
        "over": float(per.err[up & (per.target > 8.5)].max()),
        **{f"asym_{c}": abs(ph["inflation"][f"mean_{c}"] - ph["deflation"][f"mean_{c}"])
           for c in ("mpi", "poly")}}


def trial_iterations(trials=None, mpi_name: str = "mpi", poly_name: str = "poly") -> dict | None:
    """The bisection iterations of every full-inflation command of the MPI controller (each
    trial's ``commands.csv``): median, largest and count."""
    tr = _trials(trials, mpi_name, poly_name, "full")
    if tr is None:
        return None
    folder = Path(trials) if trials is not None else paths.results_dir() / TRIALS_FOLDER
    its = [pd.to_numeric(c.iterations, errors="coerce").dropna().to_numpy()
           for c in (pd.read_csv(f) for f in sorted((folder / "full" / mpi_name)
                                                    .glob("trial_*/commands.csv")))
           if "iterations" in c]
    its = np.concatenate(its) if its else np.array([])
    if not its.size:
        return None
    return tr | {"median": float(np.median(its)), "most": int(its.max()), "commands": its.size}


def trial_half(trials=None, mpi_name: str = "mpi") -> dict | None:
    """Half inflation: the MPI controller's mean and largest errors per phase and its
    repeatability."""
    tr = _trials(trials, mpi_name, mpi_name, "half")
    if tr is None:
        return None
    return tr | {f"{m}_{p}": tr["val"](mpi_name, p, f"{m}_abs_mm")
                 for m in ("mean", "max") for p in ("inflation", "deflation")}


def controller_rows(folder: str | Path | None = None, mpi: str = "mpi",
                    poly: str = "poly") -> list[Row]:
    """Seed 000's controller results against notebook 03's trials (``mpi``, ``poly``: the
    controller names in its tables): the claims table's ``trials`` rows."""
    return claims.build(SEED, "trials", trials=folder, mpi_name=mpi, poly_name=poly)


def rows(grid_folder=None, trials_folder=None) -> list[Row]:
    """Every seed 000 row, in the claims table's order: the paper's own numbers, notebook 02's
    fits, notebook 03's trials."""
    return claims.build(SEED, None, grid=grid_folder, trials=trials_folder, mpi_name="mpi",
                        poly_name="poly")
