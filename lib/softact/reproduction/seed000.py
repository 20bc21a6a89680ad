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
from pathlib import Path

import numpy as np
import pandas as pd

from softact import paper, paths
from softact.hysteresis.operators import dead_zone
from softact.protocols import seed000 as protocol
from softact.reproduction.common import (AGREES, DOES_NOT_AGREE, DOES_NOT_HOLD, HOLDS,
                                         INCONSISTENT, LAB, NOT_RUN, RECOMPUTED, TWIN,
                                         UNSTATED, Row, quoted, rounds_to)

__all__ = ["rows", "paper_rows", "grid_rows", "controller_rows", "branch", "inverse_study",
           "GRID_FOLDER", "TRIALS_FOLDER"]

PAPER = "seed 000"
SEED = "seed000"
#: Notebook 02's and 03's result folders under ``results_dir()``.
GRID_FOLDER = "02_mpi_grid_search"
TRIALS_FOLDER = "03_controller_runs"
_PUBLISHED = ("the published model is seed 000's Tables II-III with the normalisation inferred in "
              "softact.paper (0-0.2 bar, 3.3-25.7 mm), standing for the measured loops it was "
              "fitted to (RMSE 0.478 mm)")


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


def paper_rows() -> list[Row]:
    """Seed 000's numbers from its own text, tables and published model."""
    mpi, poly = paper.hbma_mpi(), paper.hbma_poly()
    out = []
    for ph, m_key, p_key, imp_key, extra in (
            ("inflation", "mae_full_inflation_mpi", "mae_full_inflation_poly",
             "improvement_inflation", ("abs_improvement", "abs_full_peak", "conclusion_improvement")),
            ("deflation", "mae_full_deflation_mpi", "mae_full_deflation_poly",
             "improvement_deflation", ())):
        a, b, imp = _q(m_key), _q(p_key), _q(imp_key)
        value = (1 - a.value / b.value) * 100
        lo = (1 - (a.value + 5e-4) / (b.value - 5e-3)) * 100
        hi = (1 - (a.value - 5e-4) / (b.value + 5e-3)) * 100
        out.append(Row(
            PAPER, "III-B" + (", Abstract, IV" if extra else ""),
            f"improvement of MPI over the polynomial, full inflation, {ph} phase",
            f"{imp.text} % ({a} vs {b})", f"100 (1 - {a.text} / {b.text}) = {value:.1f} % "
            f"({lo:.1f}-{hi:.1f} % over the inputs' rounding)", RECOMPUTED,
            AGREES if rounds_to(value, imp.text) else DOES_NOT_AGREE,
            "printed to the unit (+-0.5 percentage point); III-B computes it 'from the ratio of "
            "mean absolute errors'", f"III-B's two mean absolute errors of the {ph} phase",
            "value", _k(m_key, p_key, imp_key, *extra)))
    mi, md = _q("mae_half_inflation"), _q("mae_half_deflation")
    mean = (mi.value + md.value) / 2
    weighted = (8 * mi.value + 7 * md.value) / 15
    out.append(Row(
        PAPER, "Abstract", "mean error of the MPI controller during partial inflation",
        str(_q("abs_half_mean")), f"mean of the phases {mean:.4f} mm; weighted by their 8 and 7 "
        f"steps {weighted:.3f} mm", RECOMPUTED, UNSTATED,
        "printed to 0.001 mm; the phases to 0.001 mm",
        f"the abstract does not say how it combines the phases of III-C ({mi}, {md}); the "
        f"unweighted mean of the two, {mean:.4f} mm, rounds to the printed value within the "
        "phases' rounding (0.6850-0.6860 mm), a step-weighted mean does not", "value",
        _k("abs_half_mean", "mae_half_inflation", "mae_half_deflation")))
    share = _q("abs_half_mean").value / _q("abs_half_range").value * 100
    out.append(Row(
        PAPER, "Abstract", "mean error as a share of the displacement range",
        f"{_q('abs_half_share').text} % of {_q('abs_half_range')}",
        f"{_q('abs_half_mean').text} / {_q('abs_half_range').text} = {share:.2f} %", RECOMPUTED,
        AGREES if rounds_to(share, _q("abs_half_share").text) else DOES_NOT_AGREE,
        "printed to 0.1 % (+-0.05)", "the abstract's own mean error over its own range",
        "value",
        _k("abs_half_share", "abs_half_range", "abs_half_mean")))
    top, floor = _q("half_peak").value, _q("target_floor").value
    out.append(Row(
        PAPER, "Abstract, II-E, III-C", "the half-inflation displacement range",
        f"{_q('abs_half_range')} range; {_q('half_peak')} 'approximately half of the full-scale "
        "range'", f"{top:g} - {floor:g} = {top - floor:g} mm; {(top - floor) / (_q('abs_full_peak').value - floor):.2f}"
        f" of the 3.5-20.5 mm range ({top / _q('abs_full_peak').value:.2f} of the peak)",
        RECOMPUTED, AGREES if top - floor == _q("abs_half_range").value else DOES_NOT_AGREE,
        "exact; 'approximately half' for 0.4-0.6", "the trajectories of II-E: 3.5 -> 10.5 mm "
        "against 3.5 -> 20.5 mm", "identity",
        _k("abs_half_range", "half_peak", "half_reach", "target_floor", "abs_full_peak")))
    for traj, sec, keys, steps in (("full", "III-B", ("sd_full", "sd_full_inflation",
                                                     "sd_full_deflation"), (18, 17)),
                                   ("half", "III-C", ("sd_half", "sd_half_inflation",
                                                      "sd_half_deflation"), (8, 7))):
        total, inf, dfl = (_q(k) for k in keys)
        lo, hi = sorted((inf.value, dfl.value))
        between = lo <= total.value <= hi
        w = (total.value - dfl.value) / (inf.value - dfl.value)
        mean = (inf.value + dfl.value) / 2
        wmean = (steps[0] * inf.value + steps[1] * dfl.value) / sum(steps)
        out.append(Row(
            PAPER, sec, f"overall steady-state standard deviation, {traj} inflation",
            f"{total} (inflation {inf.text}, deflation {dfl.text} mm)",
            f"mean of the phases {mean:.3f} mm; step-weighted ({steps[0]}/{steps[1]} steps) "
            f"{wmean:.3f} mm; the printed value needs an inflation weight of {w:.2f}",
            RECOMPUTED, UNSTATED if between else INCONSISTENT,
            "a pooled value of two phases lies between them for any weighting",
            (f"{total} lies between its phases ({lo:g}-{hi:g} mm), so it is some pooling of them; "
             "the paper does not say which (not the plain or the step-weighted mean)") if between
            else f"{total} lies outside its phases {lo:g}-{hi:g} mm", "bound", _k(*keys)))
    el = _q("elongation")
    ratio = _q("loop1_peak_mm").value / _q("height_initial").value * 100
    out.append(Row(
        PAPER, "III-A", "elongation at the loop-1 peak", f"{el.text} % of the "
        f"{_q('height_initial')} height (II-A: {_q('height_assembled')})",
        f"{_q('loop1_peak_mm').text} / {_q('height_initial').text} = {ratio:.2f} %", RECOMPUTED,
        AGREES if rounds_to(ratio, el.text) else DOES_NOT_AGREE, "printed to 0.1 %",
        "the peak of III-A over the height of II-A and III-A: the 'elongation' is the ratio of "
        "the two heights", "value",
        _k("elongation", "loop1_peak_mm", "height_initial", "height_assembled")))
    span = _q("eps_mm").value / _q("eps_norm").value
    rng = (_q("eps_mm").value / 0.00225, _q("eps_mm").value / 0.00215)
    inferred = mpi.scaling.y_span
    out.append(Row(
        PAPER, "II-E", "the tolerance epsilon in normalised units",
        f"{_q('eps_mm')} '(~{_q('eps_norm').text} in normalised units)'",
        f"{_q('eps_mm').text} / {inferred:.1f} mm = {_q('eps_mm').value / inferred:.5f} with the "
        f"position range inferred from III-A (3.3-25.7 mm)", RECOMPUTED, UNSTATED,
        "0.0022 printed to 0.0001: a position range of "
        f"{rng[0]:.1f}-{rng[1]:.1f} mm", "Eq. 2 normalises by the data's H_min and H_max, which "
        f"the paper does not give; the workbook assumes the 3.3 mm residual and the 25.7 mm peak "
        f"of III-A ({inferred:.1f} mm, inside the {rng[0]:.1f}-{rng[1]:.1f} mm that 0.0022 "
        f"allows; the nominal {span:.1f} mm)", "value", _k("eps_mm", "eps_norm")))
    st = protocol.SETUP.staircase()
    h_st, _ = mpi.predict(st.p_bar)
    rmse_bar = float(np.sqrt(np.mean((poly(h_st) - st.p_bar) ** 2)))
    out.append(Row(
        PAPER, "III-A, Table I", "RMSE of the polynomial P(H)", str(_q("poly_rmse")),
        f"{rmse_bar:.4f} bar: P(H) of Table I against the published model's six loops",
        RECOMPUTED, INCONSISTENT, "a unit",
        "Eq. 1 and Table I define P(H) as a pressure (bar) from a position; III-A gives its RMSE "
        f"as 0.0143 mm. Its error is a pressure: against the published model's loops it is "
        f"{rmse_bar:.4f} bar, the size printed, so 'mm' is most likely a slip for 'bar'", "value",
        ("seed000_table1",) + _k("poly_rmse")))
    t1 = paper.table("seed000_table1")
    out.append(Row(
        PAPER, "II-C, Table I", "degree of the polynomial", f"a {_q('poly_degree').text}th-degree "
        "polynomial", f"Table I lists H^{int(t1.power.min())} ... H^{int(t1.power.max())}",
        RECOMPUTED, AGREES if int(t1.power.max()) == int(_q("poly_degree").value) else
        DOES_NOT_AGREE, "exact", "the powers of data/paper/seed000_table1.csv", "identity",
        ("seed000_table1",) + _k("poly_degree")))
    h = np.linspace(_q("target_floor").value, _q("abs_full_peak").value, 17001)
    slope = np.gradient(poly(h), h)
    neg = h[slope < 0]
    out.append(Row(
        PAPER, "Table I, III-A, II-E", "P(H) over the control range",
        "one pressure per target from 3.5 to 20.5 mm; the position rises with the pressure on "
        "both branches (III-A)", (f"dP/dH < 0 for H = {neg.min():.2f}-{neg.max():.2f} mm: P(H) "
                                  f"falls from {float(poly(neg.min())):.4f} to "
                                  f"{float(poly(neg.max())):.4f} bar") if neg.size else
        "P(H) rises over the whole range", RECOMPUTED, DOES_NOT_AGREE if neg.size else AGREES,
        "the sign of dP/dH on a 0.001 mm grid; any decrease counts",
        "inside the 8.5-14 mm plateau, where the membrane stretches at nearly constant pressure, "
        "the degree-6 fit wiggles: the polynomial controller asks a lower pressure for a higher "
        "target there, although both measured branches rise", "claim",
        ("seed000_table1",) + _k("target_floor", "abs_full_peak")))
    t2, t3 = paper.table("seed000_table2"), paper.table("seed000_table3")
    out.append(Row(
        PAPER, "II-D, Tables II-III", "the selected configuration",
        f"n_p = {_q('selected_np').text}, n_d = {_q('selected_nd').text}",
        f"Table II has {len(t2)} plays, Table III {len(t3)} dead-zones", RECOMPUTED,
        AGREES if (len(t2), len(t3)) == (int(_q("selected_np").value), int(_q("selected_nd").value))
        else DOES_NOT_AGREE, "counts", "the rows of data/paper/seed000_table2.csv and "
        "seed000_table3.csv", "identity",
        ("seed000_table2", "seed000_table3") + _k("selected_np", "selected_nd")))
    raw = [s for f in ("seed000_table2", "seed000_table3")
           for s in pd.read_csv(paths.paper_dir() / f"{f}.csv", comment="#", dtype=str).iloc[:, 1:]
           .to_numpy().ravel()]
    three = sum(len(s.split(".")[1]) == 3 for s in raw if "." in s)
    out.append(Row(
        PAPER, "III-A, Tables II-III", "decimals of the published parameters",
        f"'represented in {_q('table_decimals').text} decimal places'",
        f"{three} of {len(raw)} values printed with 3 decimals", RECOMPUTED,
        AGREES if three == len(raw) else DOES_NOT_AGREE, "exact", "the thresholds and weights "
        "as transcribed, digit for digit", "identity",
        ("seed000_table2", "seed000_table3") + _k("table_decimals")))
    weights = np.concatenate([mpi.w, mpi.v])
    zero = int((np.abs(weights) <= 1e-3).sum())
    out.append(Row(
        PAPER, "II-D, Tables II-III", "sparsity of the selected model",
        f"no more than {_q('sparsity_limit')} near-zero coefficients",
        f"{zero} of {weights.size} weights at |w| <= 0.001 ({zero / weights.size:.1%})",
        RECOMPUTED, AGREES if zero / weights.size <= _q("sparsity_limit").value / 100 else
        DOES_NOT_AGREE, "'near-zero' read as at most 0.001, the printed resolution",
        "the near-zero weights are w_28 = 0.000 and v_28 = 0.001", "bound",
        ("seed000_table2", "seed000_table3") + _k("sparsity_limit")))
    x, up, down = _loop1(mpi)
    out.append(Row(
        PAPER, "III-A", "loop 1 peak", f"{_q('loop1_peak_mm')} at {_q('loop1_peak_bar')}",
        f"published model: {up.max():.2f} mm at {x[np.argmax(up)]:.2f} bar (at 0.19 bar "
        f"{float(np.interp(0.19, x, up)):.2f} mm)", LAB, LAB,
        "for scale only: a measured peak", "the published model is rate-independent, so it peaks "
        "at the sweep's end (0.2 bar); the 0.19 bar is the lag of the measured loop, and the "
        "inferred normalisation takes 25.7 mm as its top", "value",
        _k("loop1_peak_mm", "loop1_peak_bar")))
    end = float(mpi.predict(st.p_bar[st.loop == 1])[0][-1])
    out.append(Row(
        PAPER, "III-A", "start of loop 1 and the residual position below 0.01 bar",
        f"loop 1 begins at ~{_q('loop1_start_mm')} near {_q('loop1_start_bar')}; afterwards a "
        f"residual of ~{_q('residual_mm')} below {_q('residual_below_bar')}",
        f"published model: {float(mpi.predict([0.0])[0][0]):.2f} mm at 0 bar demagnetised, "
        f"{end:.2f} mm back at 0 bar after loop 1", LAB, LAB, "for scale only: measured "
        "positions", "the 3.3 mm deadband is a feature of the data (and of the twin), not of the "
        "fitted model, whose normalisation takes 3.3 mm as its bottom", "value",
        _k("loop1_start_mm", "loop1_start_bar", "residual_mm", "residual_below_bar")))
    out.append(Row(
        PAPER, "III-A", "targets below 3.5 mm excluded", f"desired positions below "
        f"{_q('target_floor')} excluded, the residual being ~{_q('residual_mm')}",
        f"{_q('target_floor').text} > {_q('residual_mm').text} mm", RECOMPUTED,
        AGREES if _q("target_floor").value > _q("residual_mm").value else DOES_NOT_AGREE,
        "a bound", "both numbers from III-A", "bound", _k("target_floor", "residual_mm")))
    band_up = x[(up >= _q("plateau_low").value) & (up <= _q("plateau_high").value)]
    band_dn = x[(down >= _q("plateau_low").value) & (down <= _q("plateau_high").value)]
    out.append(Row(
        PAPER, "III-A", "pressure of the inflation plateau",
        f"during inflation a plateau at {_q('plateau_low').text}-{_q('plateau_high')} 'at roughly "
        f"constant internal pressure (around {_q('plateau_bar')})'; loops 5 and 6 (to "
        f"{_q('loop5_max_bar')} and {_q('loop6_max_bar')}) nearly symmetrical, the ballooning "
        "effect 'not yet reached'", f"published model: the inflation branch crosses 8.5-14 mm at "
        f"{band_up.min():.3f}-{band_up.max():.3f} bar, the deflation branch at "
        f"{band_dn.min():.3f}-{band_dn.max():.3f} bar", RECOMPUTED, INCONSISTENT,
        "the pressure of the plateau to 0.01 bar",
        "III-A puts the inflation plateau (the snap-through, 'ballooning effect') at ~0.08 bar, "
        "and in the same subsection says loops 5 and 6, which inflate to 0.11 and 0.08 bar, do "
        "not reach the ballooning effect; a plateau at 0.08 bar on inflation would be crossed by "
        "loop 5. " + _PUBLISHED + f": its inflation plateau lies at ~{band_up.mean():.2f} bar, "
        f"above loops 5-6, and 0.08-0.09 bar is where its deflation branch crosses 8.5-14 mm",
        "claim", _k("plateau_low", "plateau_high", "plateau_bar", "loops_symmetric_5",
                    "loops_symmetric_6", "loop5_max_bar", "loop6_max_bar")))
    gap = down - up
    i = int(np.argmax(gap))
    lo, hi = _q("offset_low").value, _q("offset_high").value
    ok = abs(up[i] - lo) <= 1 and abs(down[i] - hi) <= 1
    out.append(Row(
        PAPER, "III-A", "where the hysteresis offset is largest",
        f"'the largest pressure-position offset observed in the mid-range ({lo:g}-{hi:g} mm)'",
        f"published model, loop 1: the largest position gap is at {x[i]:.3f} bar, between "
        f"{up[i]:.1f} mm (inflation) and {down[i]:.1f} mm (deflation)", RECOMPUTED,
        AGREES if ok else DOES_NOT_AGREE, "the two branches at that pressure, to 1 mm",
        _PUBLISHED, "claim", _k("offset_low", "offset_high")))
    H = np.linspace(_q("target_floor").value, 25.5, 2201)
    P = poly(H)
    dev = np.maximum(np.abs(H - np.interp(P, x, up)), np.abs(H - np.interp(P, x, down)))
    j = int(np.argmax(dev))
    lo, hi = _q("poly_deviation_low").value, _q("poly_deviation_high").value
    out.append(Row(
        PAPER, "III-A", "where P(H) deviates most from the loops",
        f"'significant deviations in the mid-range ({lo:g}-{hi:g} mm)'",
        f"Table I's P(H) is farthest from the published model's loop-1 branches at H = "
        f"{H[j]:.1f} mm ({dev[j]:.1f} mm off at equal pressure)", RECOMPUTED,
        AGREES if lo <= H[j] <= hi else DOES_NOT_AGREE, "the position of the largest deviation "
        "inside the stated range", _PUBLISHED, "claim",
        ("seed000_table1",) + _k("poly_deviation_low", "poly_deviation_high")))
    study = inverse_study(mpi)
    tr, sw = study["trajectory"], study["sweep"]
    out.append(Row(
        PAPER, "II-E", "bisection iterations per command",
        f"fewer than {_q('iterations_max').text} for all steps, cap {_q('iterations_cap').text}",
        f"published model, full-inflation steps from the demagnetised state: median "
        f"{np.median(tr['iterations']):.0f}, max {tr['iterations'].max()}; "
        f"{int((tr['iterations'] >= 10).sum())} of {tr['iterations'].size} steps take 10 or more",
        RECOMPUTED, UNSTATED, "a count",
        "the paper does not give the bisection's initial bracket or arithmetic; assumption: the "
        "whole normalised pressure range [0, 1] halved until |f| < epsilon, in double precision "
        "(a bracket narrowed around the previous command would take fewer)", "value",
        _k("iterations_max", "iterations_cap", "eps_mm")))
    brk, conv = tr["bracketed"], tr["converged"]
    multi = int((sw["roots"] > 1).sum())
    out.append(Row(
        PAPER, "II-E", "no divergence of the bisection", "'no divergence was observed'",
        f"published model: all {int((brk & conv).sum())} bracketed steps of the trajectory "
        f"converge ({int((~brk).sum())} target(s) lie outside the branch's reach and are "
        f"clamped); on a rising sweep in 0.01 mm steps {int((sw['bracketed'] & sw['converged']).sum())}"
        f" of {int(sw['bracketed'].sum())} bracketed targets converge; "
        f"{tr['cap_hits'] + sw['cap_hits']} commands hit the cap of {_q('iterations_cap').text}",
        RECOMPUTED, AGREES if bool(conv[brk].all() and sw["converged"][sw["bracketed"]].all()
                                   and not tr["cap_hits"] + sw["cap_hits"]) else DOES_NOT_AGREE,
        "every target between the branch's ends from the current state must meet epsilon",
        "from a fixed state the model is continuous in the pressure, so a sign change brackets a "
        "root and the bisection always meets its tolerance. What the published model's dips "
        "(negative cumulative play weights, negative dead-zone slopes) do instead: "
        f"{multi} of the sweep's {sw['targets'].size} targets have several roots, and the chosen "
        f"root jumps: the commanded pressure reverses {sw['reversals']} times on the rising "
        f"sweep, by up to {sw['largest_jump_bar']:.3f} bar between targets 0.01 mm apart",
        "claim", _k("iterations_cap", "eps_mm")))
    for ph, mx, bd, lo_key in (("inflation", "max_half_inflation", "band_half_inflation",
                                "band_half_inflation_low"),
                               ("deflation", "max_half_deflation", "band_half_deflation",
                                "band_half_deflation_low")):
        out.append(Row(
            PAPER, "III-C", f"half inflation, {ph}: errors within the stated band",
            f"'within 0-{_q(bd).text} mm'; maximum {_q(mx)}", f"{_q(mx).text} <= {_q(bd).text} mm",
            RECOMPUTED, AGREES if _q(mx).value <= _q(bd).value else DOES_NOT_AGREE, "a bound",
            f"III-C's maximum of the {ph} phase against its own band", "bound",
            _k(mx, bd, lo_key)))
    out.append(Row(
        PAPER, "III-C", "half inflation: the offset is reduced in the deflation phase",
        f"{_q('mae_half_inflation')} -> {_q('mae_half_deflation')}",
        f"reduced by {(1 - _q('mae_half_deflation').value / _q('mae_half_inflation').value) * 100:.0f} %",
        RECOMPUTED, AGREES if _q("mae_half_deflation").value < _q("mae_half_inflation").value
        else DOES_NOT_AGREE, "a comparison", "III-C's two mean absolute errors", "bound",
        _k("mae_half_inflation", "mae_half_deflation")))
    return out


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
