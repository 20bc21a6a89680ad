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
from softact.reproduction.common import (DOES_NOT_HOLD, HOLDS, LAB, NOT_RUN, TWIN, Row,
                                         decimals, quoted)

__all__ = ["rows", "paper_rows", "grid_rows", "controller_rows", "branch", "inverse_study",
           "GRID_FOLDER", "TRIALS_FOLDER"]

PAPER = "seed 000"
SEED = "seed000"
#: Notebook 02's and 03's result folders under ``results_dir()``.
GRID_FOLDER = "02_mpi_grid_search"
TRIALS_FOLDER = "03_controller_runs"



def _q(key: str):
    return quoted(SEED, key)


def _k(*keys: str) -> tuple:
    return tuple(f"{SEED}_text:{k}" for k in keys)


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


def grid_rows(folder: str | Path | None = None) -> list[Row]:
    """The two published fits against notebook 02's (``results_dir()/02_mpi_grid_search``)."""
    folder = Path(folder) if folder is not None else paths.results_dir() / GRID_FOLDER
    best = _json(folder / "grid" / "best_model.json")
    poly = _json(folder / "poly_p_of_h.json")
    tol = "for scale only: the lab's characterisation data are not published"
    src = ""
    if best is not None:
        data = best.get("provenance", {}).get("data", {}).get("data_file", "")
        src = ("the bundled virtual-rig characterisation" if "virtual" in data
               else f"data generated from the published model ({Path(data).name})" if data
               else "notebook 02's data")
    out = []
    paper_value = f"{_q('mpi_rmse')} (n_p = {_q('selected_np').text}, n_d = {_q('selected_nd').text})"
    if best is None:
        out.append(Row(PAPER, "III-A, II-D", "RMSE of the grid-selected MPI model", paper_value,
                       "notebook 02 has not run", LAB, NOT_RUN, tol,
                       sources=_k("mpi_rmse", "selected_np", "selected_nd")))
    else:
        prov = best.get("provenance", {})
        cfg = prov.get("config", {})
        out.append(Row(
            PAPER, "III-A, II-D", "RMSE of the grid-selected MPI model", paper_value,
            f"{prov.get('rmse', math.nan):.3f} mm (n_p = {cfg.get('n_p')}, n_d = {cfg.get('n_d')}) "
            f"on {src}", LAB, LAB, tol,
            "the grid search, the candidates' boundedness and sparsity tests and the selection "
            "by the lowest de-normalised RMSE are seed 000's; the RMSE depends on the lab's data "
            "(noise, creep, membrane)", "value", _k("mpi_rmse", "selected_np", "selected_nd")))
    if poly is None:
        out.append(Row(PAPER, "III-A", "RMSE of the fitted P(H)", str(_q("poly_rmse")),
                       "notebook 02 has not run", LAB, NOT_RUN, tol, sources=_k("poly_rmse")))
    else:
        prov = poly.get("provenance", {})
        out.append(Row(
            PAPER, "III-A", "RMSE of the fitted P(H)", str(_q("poly_rmse")),
            f"{prov.get('rmse', math.nan):.4f} {prov.get('rmse_unit', '')} on {src}", LAB,
            LAB, tol, "a pressure error (see the inconsistency of its unit above)", "value",
            _k("poly_rmse")))
    return out


# ----------------------------------------------------------------------------- notebook 03
def _trials(folder: Path) -> dict | None:
    steps, summary = folder / "steps.csv", folder / "summary.csv"
    if not (steps.is_file() and summary.is_file()):
        return None
    return {"steps": pd.read_csv(steps), "summary": pd.read_csv(summary)}


def _phase_table(steps: pd.DataFrame) -> pd.DataFrame:
    """Per trajectory, controller, trial and phase: pooled mean and max absolute error."""
    s = steps[steps.n > 0].assign(total=lambda d: d.n * d.mean_abs)
    g = s.groupby(["trajectory", "controller", "trial", "phase"])
    return pd.DataFrame({"mean_abs": g.total.sum() / g.n.sum(), "max_abs": g.max_abs.max()})


def _twin_text(folder: Path, trajectory: str, controller: str) -> str:
    runs = sorted((folder / trajectory / controller.replace("+", "_")).glob("trial_*/run.json"))
    twin = {}
    if runs:
        doc = json.loads(runs[0].read_text())
        twin = doc.get("virtual_rig", {}).get("twin", {}) if doc.get("virtual") else {}
    if not twin:
        return "measured on the rig of notebook 03's port"
    return ("the twin's membrane is seed 000's published MPI model (Tables II-III), so that an MPI "
            "inverse beats P(H) on it is partly built in; it adds a regulator lag "
            f"({twin.get('reg_tau_s')} s), a {twin.get('p_deadband_bar')} bar deadband with a "
            f"{twin.get('h_residual_mm')} mm residual, {twin.get('creep_fraction', 0):.0%} creep "
            f"over {twin.get('creep_tau_s')} s and sensor/camera noise ({twin.get('sensor_noise_bar')}"
            f" bar, {twin.get('camera_noise_mm')} mm); both controllers' models are identified "
            "from a twin characterisation, not given the twin's")


def _iterations(folder: Path, trajectory: str, controller: str) -> np.ndarray:
    its = []
    for f in sorted((folder / trajectory / controller).glob("trial_*/commands.csv")):
        c = pd.read_csv(f)
        if "iterations" in c:
            its.append(pd.to_numeric(c.iterations, errors="coerce").dropna().to_numpy())
    return np.concatenate(its) if its else np.array([])


def controller_rows(folder: str | Path | None = None, mpi: str = "mpi",
                    poly: str = "poly") -> list[Row]:
    """Seed 000's controller results against notebook 03's trials (``mpi``, ``poly``: the
    controller names in its tables)."""
    folder = Path(folder) if folder is not None else paths.results_dir() / TRIALS_FOLDER
    tr = _trials(folder)
    out = []

    def not_run(section, item, paper, kind=TWIN, sources=()):
        out.append(Row(PAPER, section, item, paper, "notebook 03 has not run", kind, NOT_RUN,
                       "see the paper's values", test="claim", sources=sources))

    have = tr is not None and {mpi, poly} <= set(tr["steps"].controller)
    full = have and "full" in set(tr["steps"].trajectory)
    half = tr is not None and mpi in set(tr["steps"].controller) and "half" in set(
        tr["steps"].trajectory)
    summ = tr["summary"].set_index(["trajectory", "controller", "phase"]) if tr else None
    phases = _phase_table(tr["steps"]) if tr else None

    def val(traj, ctrl, phase, col):
        return float(summ.loc[(traj, ctrl, phase), col])

    def trials_text(n):
        return f"{n} trial" + ("" if n == 1 else "s")

    def repeatability(traj, phases=True):
        # the scatter across trials: none from a single one
        n = int(summ.loc[(traj, mpi, "all"), "trials"]) if "trials" in summ else 0
        r = val(traj, mpi, "all", "repeatability_mm")
        if not math.isfinite(r):
            return f"none from {trials_text(n)} (needs at least 2)"
        per = (f" ({val(traj, mpi, 'inflation', 'repeatability_mm'):.3f}, "
               f"{val(traj, mpi, 'deflation', 'repeatability_mm'):.3f})") if phases else ""
        return f"{r:.3f} mm{per} over {trials_text(n)}"

    if not full:
        for ph in ("inflation", "deflation"):
            not_run("III-B", f"full inflation, {ph}: MPI's mean steady-state error below P(H)'s",
                    "71 % lower")
            not_run("III-B", f"full inflation, {ph}: mean steady-state errors MPI / P(H)",
                    "see III-B", LAB, _k(f"mae_full_{ph}_mpi", f"mae_full_{ph}_poly"))
            not_run("III-B", f"full inflation, {ph}: maximum errors MPI / P(H)", "see III-B", LAB,
                    _k(f"max_full_{ph}_mpi", f"max_full_{ph}_poly"))
        not_run("III-B", "improvement of 71 %", "71 %", LAB,
                _k("improvement_inflation", "improvement_deflation"))
        not_run("III-B", "full inflation: MPI's maximum errors below P(H)'s", "1.79 vs 8.35 mm")
        not_run("III-B", "the polynomial controller lags early, then overshoots (Fig. 6)",
                "lag, then overshoot")
        not_run("III-B, IV", "the MPI controller's response is the more symmetric",
                "symmetric response")
        not_run("III-B", "repeatability of the MPI controller, full inflation", "0.134 mm", LAB,
                _k("sd_full"))
        not_run("II-E", "bisection iterations per command, fitted model", "fewer than 10")
    else:
        twin = _twin_text(folder, "full", mpi)
        imp = {}
        for ph in ("inflation", "deflation"):
            a = phases.xs(("full", mpi), level=("trajectory", "controller")).xs(ph, level="phase")
            b = phases.xs(("full", poly), level=("trajectory", "controller")).xs(ph, level="phase")
            common = a.index.intersection(b.index)
            v = 100 * (1 - a.loc[common, "mean_abs"] / b.loc[common, "mean_abs"])
            imp[ph] = v.to_numpy()
            lower = bool((a.loc[common, "mean_abs"] < b.loc[common, "mean_abs"]).all())
            m_mpi, m_poly = _q(f"mae_full_{ph}_mpi"), _q(f"mae_full_{ph}_poly")
            out.append(Row(
                PAPER, "III-B", f"full inflation, {ph}: MPI's mean steady-state error below P(H)'s",
                f"{m_mpi} vs {m_poly}", f"{val('full', mpi, ph, 'mean_abs_mm'):.3f} vs "
                f"{val('full', poly, ph, 'mean_abs_mm'):.3f} mm (mean of {trials_text(len(common))})",
                TWIN, HOLDS if lower else DOES_NOT_HOLD,
                "lower in every trial (the direction of the 71 % claim; its size is the lab's)",
                twin, "claim", _k(f"mae_full_{ph}_mpi", f"mae_full_{ph}_poly")))
            out.append(Row(
                PAPER, "III-B", f"full inflation, {ph}: mean steady-state errors MPI / P(H)",
                f"{m_mpi.text} / {m_poly.text} mm", f"{val('full', mpi, ph, 'mean_abs_mm'):.3f} / "
                f"{val('full', poly, ph, 'mean_abs_mm'):.3f} mm", LAB, LAB,
                "for scale only", twin, "value",
                _k(f"mae_full_{ph}_mpi", f"mae_full_{ph}_poly")))
            x_mpi, x_poly = _q(f"max_full_{ph}_mpi"), _q(f"max_full_{ph}_poly")
            out.append(Row(
                PAPER, "III-B", f"full inflation, {ph}: maximum errors MPI / P(H)",
                f"{x_mpi.text} / {x_poly.text} mm", f"{val('full', mpi, ph, 'max_abs_mm'):.2f} / "
                f"{val('full', poly, ph, 'max_abs_mm'):.2f} mm (largest of any trial)", LAB,
                LAB, "for scale only", twin, "value",
                _k(f"max_full_{ph}_mpi", f"max_full_{ph}_poly")))
        spread = ", ".join(f"{ph} {v.mean():.1f} % " + (f"(trials {v.min():.1f}-{v.max():.1f} %)"
                                                        if v.size > 1 else "(1 trial)")
                           for ph, v in imp.items())
        out.append(Row(
            PAPER, "III-B, Abstract, IV", "improvement of 71 % in both phases",
            f"{_q('improvement_inflation').text} % and {_q('improvement_deflation').text} %",
            spread, LAB, LAB, "for scale only: the size of the improvement is the lab "
            "membrane's", twin, "value", _k("improvement_inflation", "improvement_deflation")))
        below = all(val("full", mpi, ph, "max_abs_mm") < val("full", poly, ph, "max_abs_mm")
                    for ph in ("inflation", "deflation"))
        out.append(Row(
            PAPER, "III-B", "full inflation: MPI's maximum errors below P(H)'s in both phases",
            f"{_q('max_full_inflation_mpi').text} vs {_q('max_full_inflation_poly').text} mm, "
            f"{_q('max_full_deflation_mpi').text} vs {_q('max_full_deflation_poly').text} mm",
            "; ".join(f"{ph} {val('full', mpi, ph, 'max_abs_mm'):.2f} vs "
                      f"{val('full', poly, ph, 'max_abs_mm'):.2f} mm" for ph in ("inflation", "deflation")),
            TWIN, HOLDS if below else DOES_NOT_HOLD, "the largest error of any trial, per phase",
            twin, "claim", _k("max_full_inflation_mpi", "max_full_inflation_poly",
                              "max_full_deflation_mpi", "max_full_deflation_poly")))
        st = tr["steps"]
        sel = st[(st.trajectory == "full") & (st.controller == poly)]
        per = sel.groupby("index").agg(target=("target", "first"), phase=("phase", "first"),
                                       err=("mean_error", "mean"))
        up = per.phase == "inflation"
        lag = float(per.err[up & (per.target <= 8.5)].mean())
        over = float(per.err[up & (per.target > 8.5)].max())
        holds = lag < 0 and over > 0.5
        out.append(Row(
            PAPER, "III-B", "the polynomial controller lags early, then overshoots (Fig. 6)",
            "'lags during the early phase of inflation and then overshoots once the balloon enters "
            "its nonlinear deformation region'", f"mean signed error {lag:+.2f} mm for targets <= "
            f"8.5 mm; largest step mean above 8.5 mm {over:+.2f} mm", TWIN,
            HOLDS if holds else DOES_NOT_HOLD, "a negative mean error below 8.5 mm, then a step "
            "mean above +0.5 mm", twin + ("; P(H) averages the two branches, and the twin's "
                                          "inflation branch lies above that average everywhere"
                                          if not holds else ""), "claim"))
        asym = {c: abs(val("full", c, "inflation", "mean_abs_mm") - val("full", c, "deflation",
                                                                          "mean_abs_mm"))
                for c in (mpi, poly)}
        out.append(Row(
            PAPER, "III-B, IV", "the MPI controller's response is the more symmetric",
            "'a symmetric response ... during both inflation and deflation phases'; 'a more "
            "symmetrical position response'", f"|inflation - deflation| of the mean error: MPI "
            f"{asym[mpi]:.2f} mm, P(H) {asym[poly]:.2f} mm", TWIN,
            HOLDS if asym[mpi] < asym[poly] else DOES_NOT_HOLD,
            "a smaller difference between the phases' mean errors", twin, "claim"))
        out.append(Row(
            PAPER, "III-B", "repeatability of the MPI controller, full inflation",
            f"{_q('sd_full')} (inflation {_q('sd_full_inflation').text}, deflation "
            f"{_q('sd_full_deflation').text} mm)", repeatability("full"), LAB, LAB,
            "for scale only", twin + "; on the twin only the sensor and camera noise differ "
            "between trials", "value", _k("sd_full", "sd_full_inflation", "sd_full_deflation")))
        its = _iterations(folder, "full", mpi)
        if its.size:
            out.append(Row(
                PAPER, "II-E", "bisection iterations per command, fitted model",
                f"fewer than {_q('iterations_max').text} for all steps",
                f"median {np.median(its):.0f}, max {int(its.max())} over {its.size} commands", TWIN,
                HOLDS if its.max() < _q("iterations_max").value else DOES_NOT_HOLD,
                "every command below the paper's count", twin + "; the count depends on the "
                "model's slope near each target and on the bracket (the whole pressure range "
                "here)", "claim", _k("iterations_max")))
    if not half:
        not_run("III-C", "half inflation: the offset is smaller in the deflation phase",
                "further reduced")
        for ph in ("inflation", "deflation"):
            not_run("III-C", f"half inflation, {ph}: MPI mean / maximum steady-state error",
                    "see III-C", LAB, _k(f"mae_half_{ph}", f"max_half_{ph}"))
        not_run("III-C", "repeatability of the MPI controller, half inflation", "0.082 mm", LAB,
                _k("sd_half"))
    else:
        twin = _twin_text(folder, "half", mpi)
        a, b = val("half", mpi, "inflation", "mean_abs_mm"), val("half", mpi, "deflation",
                                                                 "mean_abs_mm")
        out.append(Row(
            PAPER, "III-C", "half inflation: the offset is smaller in the deflation phase",
            f"'a small offset ... during the inflation phase which was further reduced during the "
            f"deflation phase' ({_q('mae_half_inflation').text} -> {_q('mae_half_deflation').text} mm)",
            f"{a:.3f} -> {b:.3f} mm", TWIN, HOLDS if b < a else DOES_NOT_HOLD,
            "a lower mean error in the deflation phase", twin, "claim",
            _k("mae_half_inflation", "mae_half_deflation")))
        for ph in ("inflation", "deflation"):
            out.append(Row(
                PAPER, "III-C", f"half inflation, {ph}: MPI mean / maximum steady-state error",
                f"{_q(f'mae_half_{ph}').text} / {_q(f'max_half_{ph}').text} mm",
                f"{val('half', mpi, ph, 'mean_abs_mm'):.3f} / {val('half', mpi, ph, 'max_abs_mm'):.3f} mm",
                LAB, LAB, "for scale only", twin, "value",
                _k(f"mae_half_{ph}", f"max_half_{ph}")))
        out.append(Row(
            PAPER, "III-C", "repeatability of the MPI controller, half inflation",
            f"{_q('sd_half')} (inflation {_q('sd_half_inflation').text}, deflation "
            f"{_q('sd_half_deflation').text} mm)",
            repeatability("half", phases=False), LAB, LAB,
            "for scale only", twin + "; on the twin only the sensor and camera noise differ "
            "between trials", "value", _k("sd_half", "sd_half_inflation", "sd_half_deflation")))
    return out


def rows(grid_folder=None, trials_folder=None) -> list[Row]:
    """Every seed 000 row: the paper's own numbers, notebook 02's fits, notebook 03's trials."""
    return paper_rows() + grid_rows(grid_folder) + controller_rows(trials_folder)
