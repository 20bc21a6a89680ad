"""Seed 001 (Ma et al., spatial bending actuator, adaptive fuzzy PID): every finding.

:func:`paper_rows` checks the paper's formulas against its own statements; :func:`twin_rows`
tests its claims on the SBPSA twin from what notebook 08 saved (``load_results("08_sbpsa")``):
the point-to-point claims against a fixed PID, the sliding-mode controller and the open loop,
the tracking bounds, and Eq. 12 and Eq. 13 as printed. :func:`rows` is both.

Examples
--------
>>> {r.item: r.verdict for r in paper_rows()}["Eq. 7: weights of the inverse PI model"]
'inconsistent within the paper'
>>> eq12_printed([0.0, 4.0, 4.0001], (0.3, 0.18, 0.24), (4.0, 3.0, 5.0)).round(3).tolist()
[0.0, 0.0, 0.0]
"""

from __future__ import annotations

import math

import numpy as np

from softact.reproduction.common import (DOES_NOT_HOLD, HOLDS, INCONSISTENT, NOT_RUN,
                                         RECOMPUTED, TWIN, UNSTATED, Row, load_results, quoted)

__all__ = ["rows", "paper_rows", "twin_rows", "eq12_printed", "eq12_jumps", "RESULTS"]

PAPER = "seed 001"
SEED = "seed001"
#: The results notebook 08 saves.
RESULTS = "08_sbpsa"
_CASES_F = ("sine1_F", "sine2_F", "sine3_F", "triangle1_F", "triangle2_F", "triangle3_F")


def _q(key: str):
    return quoted(SEED, key)


def _k(*keys: str) -> tuple:
    return tuple(f"{SEED}_text:{k}" for k in keys)


# ----------------------------------------------------------------------------- formulas
def eq12_printed(t_s, b_bar, T_s) -> np.ndarray:
    """Seed 001 Eq. 12 exactly as printed: ``b_k sin(pi (t - ...) / T_k)`` with the absolute
    time ``t`` in every period (the workbook's excitation uses the time within the period)."""
    t = np.asarray(t_s, dtype=float)
    b, T = np.asarray(b_bar, dtype=float), np.asarray(T_s, dtype=float)
    edges = np.concatenate([[0.0], np.cumsum(T)])
    tau = np.mod(t, T.sum())
    seg = np.clip(np.searchsorted(edges, tau, side="right") - 1, 0, 2)
    shift = np.concatenate([[0.0], np.cumsum(T)[:2]])[seg]       # T_1, T_1 + T_2 as printed
    return b[seg] * np.sin(np.pi * (t - shift) / T[seg])


def eq12_jumps(b_bar, T_s, periods: int = 3, dt_s: float = 1e-4) -> tuple[float, float]:
    """Largest jump between samples and lowest value of :func:`eq12_printed` over ``periods``.

    >>> jump, low = eq12_jumps((0.3, 0.18, 0.24), (8.0, 4.0, 4.0))   # T1:T2:T3 = 2:1:1
    >>> bool(jump < 1e-3), bool(low > -1e-9)
    (True, True)
    """
    T = np.asarray(T_s, dtype=float)
    t = np.arange(0.0, periods * T.sum(), dt_s)
    p = eq12_printed(t, b_bar, T)
    return float(np.abs(np.diff(p)).max()), float(p.min())


def paper_rows() -> list[Row]:
    """Seed 001's formulas against its own statements."""
    from softact.hysteresis.operators import pi
    from softact.hysteresis.inverses import pi_inverse_params
    from softact.plants.sbpsa import SBPSATwin

    f_src = _k(*_CASES_F)
    out = [Row(
        PAPER, "2.1, 3.3-3.4", "Eq. 3: the determinant of the weight matrix F",
        "|F| = 1 'to ensure that Fv is still in the workspace' (2.1); F = diag(1, 0, 0), "
        "diag(0, 1, 0), diag(0, 0, 1) in every tracking case (3.3-3.4)",
        "det diag(1, 0, 0) = 0 for all six cases", RECOMPUTED, INCONSISTENT, "exact",
        "2.1 requires |F| = 1 for the search of Eq. 3, and 3.3-3.4 use projections of rank 1, "
        "whose determinant is 0; the search works for any F of rank at least 1", "identity",
        _k("eq3_det", "eq3_det_text", "eq3_size") + f_src)]
    tw = SBPSATwin()
    r = np.asarray(tw.hyst_r_bar) / max(tw.hyst_r_bar)
    w = np.asarray(tw.hyst_w)
    cum = np.cumsum(w)
    r_k, w_k, _ = pi_inverse_params(r, w)
    z, _ = pi(np.linspace(0.0, 1.0, 401), r, w)
    back = pi(pi(z, r_k, w_k)[0], r, w)[0]
    out.append(Row(
        PAPER, "2.2", "Eq. 7: weights of the inverse PI model",
        "beta'_i = -beta_i / ((sum_{j=1}^{i} beta_j)(sum_{j=2}^{i-1} beta_j))",
        f"for i = 2 the second sum is empty (0): beta'_2 divides by zero for any weights; with "
        f"the sum from j = 1 (Kuhnen) H(H^-1(z)) = z to {np.abs(back - z).max():.0e}",
        RECOMPUTED, INCONSISTENT, "exact",
        "2.2 says Eq. 6 with the weights of Eq. 7 is the inverse of Eq. 5; as printed Eq. 7 is "
        f"undefined at i = 2 (checked with the twin's {w.size} PI weights, cumulative "
        f"{cum[-1]:.2f}), and the inverse needs the sum from j = 1 to i - 1", "value",
        _k("eq7_denominator")))
    lo = _q("eq17_bias").value - _q("eq17_amplitude").value
    hi = _q("eq17_bias").value + _q("eq17_amplitude").value
    safe_lo, safe_hi = _q("safe_low").value, _q("safe_high").value
    atm = 1.01325
    out.append(Row(
        PAPER, "3.1", "Eq. 17's pressure against the safe working pressure",
        f"p = {_q('eq17_bias').text} + {_q('eq17_amplitude').text} sin(t / "
        f"{_q('eq17_rate').text}) bar; safe working pressure {safe_lo:g}-{safe_hi:g} bar "
        "(1 bar = 0.1 MPa)", f"{lo:.2f}-{hi:.2f} bar; as absolute pressure {lo + atm:.2f}-"
        f"{hi + atm:.2f} bar", RECOMPUTED, UNSTATED,
        "the range of a sine, exact",
        "the paper does not say whether the 1-1.5 bar is gauge or absolute pressure; read as "
        "absolute, Eq. 17 (gauge, as the valve reports it) lies inside it; read as gauge, the "
        "whole sweep lies below the safe range. The workbook assumes absolute (1 bar = 0.1 MPa "
        "is correct either way)", "value",
        _k("eq17_bias", "eq17_amplitude", "eq17_rate", "safe_low", "safe_high", "bar_mpa")))
    return out


# ----------------------------------------------------------------------------- twin (notebook 08)
def _twin_text(res) -> str:
    t = res.get("twin", {})
    return ("the SBPSA twin (softact.plants.sbpsa.SBPSATwin) builds in a proportional valve with its own "
            f"PI loop (tau {t.get('valve_tau_s', 'n/a')} s), a PI hysteresis with "
            f"{len(t.get('hyst_r_bar', []))} plays and a polynomial correction, "
            f"{t.get('creep_gain', float('nan')):.0%} creep, a monotone workspace curve through "
            f"A_d, second-order axes at {t.get('f_hz')} Hz with damping {t.get('zeta')}, and a "
            f"{t.get('mocap_hz', 'n/a')} Hz motion capture with {t.get('mocap_noise_mm', 'n/a')} mm "
            "noise; all are the workbook's assumptions (the paper publishes none), and times "
            "depend on them; the controllers see only the valve's pressure and the measured tip")


def _not_run(section, item, paper, kind=TWIN, tol="see the paper's bound", sources=()):
    return Row(PAPER, section, item, paper, "notebook 08 has not run", kind, NOT_RUN, tol,
               test="claim", sources=sources)


def _nan(v):
    """JSON's null (a NaN when saved) back to NaN, in lists too."""
    if isinstance(v, list):
        return [math.nan if x is None else x for x in v]
    return math.nan if v is None else v


def _fmt3(v) -> str:
    return "[" + ", ".join("n/a" if x is None or not math.isfinite(x) else f"{x:.2f}"
                           for x in v) + "]"


def twin_rows(results=None) -> list[Row]:
    """Seed 001's claims on the SBPSA twin (notebook 08's saved results)."""
    res = results if results is not None else load_results(RESULTS)
    ad = _k("target_ad")
    reach_tol = (f"the paper's bounds: reach within {_q('reach_time')} (every axis within "
                 f"{_q('steady_error')} of A_d)")
    if res is None:
        rows = [
            _not_run("4, 3.2", "proposed method reaches A_d within 1 s", f"within {_q('reach_time')}",
                     tol=reach_tol, sources=ad + _k("reach_time")),
            _not_run("4", "stable error projected on x, y and z", f"no more than {_q('steady_error')}",
                     sources=ad + _k("steady_error")),
            _not_run("3.2", "the proposed method settles sooner and responds faster than the PID "
                     "method", "faster response time and shorter adjustment time"),
            _not_run("3.2", "open loop: fastest reaction, significant steady-state errors, leaves "
                     "the workspace", "qualitative"),
            _not_run("3.2", "the sliding-mode controller drives the tip accurately to A_d",
                     "PID, SMC and proposed method reach the target accurately"),
            _not_run("3.2", "the fixed PID drives the tip accurately to A_d",
                     "PID, SMC and proposed method reach the target accurately"),
            _not_run("3.2", "the adapted gains start high and decrease after a few seconds",
                     "larger gain in the initial stage; after a few seconds the gain decreases"),
            _not_run("2.4, 4", "Eq. 13 read literally: steady error", "no more than 1.5 mm",
                     sources=_k("steady_error")),
            _not_run("3.3, 4", "sine cases 1-3: tracking error after 3 s",
                     f"no more than {_q('tracking_error')} after {_q('tracking_time')}",
                     sources=_k("sine1", "sine2", "sine3", "adjust_tracking", "tracking_time",
                                "tracking_error")),
            _not_run("3.4, 4", "triangle cases 1-3: tracking error after 3 s",
                     f"no more than {_q('tracking_error')} after {_q('tracking_time')}",
                     sources=_k("triangle1", "triangle2", "triangle3", "tracking_time",
                                "tracking_error")),
            _not_run("2.3", "Eq. 12 as printed: the three-hump excitation", "b_k, T_k not given",
                     kind=RECOMPUTED, tol="exact"),
        ]
        return rows
    twin = _twin_text(res)
    p2p = {name: {k: _nan(v) for k, v in m.items()} for name, m in res["p2p"].items()}
    out = []
    prop = p2p.get("proposed")
    if prop is not None:
        ok = prop["reach_s"] <= _q("reach_time").value
        out.append(Row(
            PAPER, "4, 3.2", "proposed method reaches A_d within 1 s", f"within {_q('reach_time')}",
            f"{prop['reach_s']:.2f} s (all axes settled at {prop['settle_all_s']:.2f} s)", TWIN,
            HOLDS if ok else DOES_NOT_HOLD, reach_tol, twin, "claim",
            ad + _k("reach_time")))
        worst = max(prop["steady_error_mm"])
        out.append(Row(
            PAPER, "4", "stable error projected on x, y and z", f"no more than {_q('steady_error')}",
            f"{_fmt3(prop['steady_error_mm'])} mm (mean of the last {res.get('window_s', 2):g} s)",
            TWIN, HOLDS if worst <= _q("steady_error").value else DOES_NOT_HOLD,
            "every axis within the paper's bound", twin, "claim", ad + _k("steady_error")))
    pid = p2p.get("pid")
    grid = res.tables.get("pid_grid")
    if prop is not None and pid is not None:
        best = None
        if grid is not None and len(grid):
            best = grid.sort_values("settle_s").iloc[0]
        ref_settle = min(pid["settle_all_s"], best.settle_s) if best is not None else pid["settle_all_s"]
        ref_reach = (min(pid["reach_s"], float(grid.reach_s.min())) if best is not None
                     else pid["reach_s"])
        ok = prop["settle_all_s"] < ref_settle and prop["reach_s"] < ref_reach
        k0 = res.get("settings", {}).get("k0")
        detail = (f"; the best of a {len(grid)}-point fixed-PID grid (kp = {best.kp:g}, ki = "
                  f"{best.ki:g}) settles in {best.settle_s:.2f} s, the fastest grid PID reaches "
                  f"A_d in {grid.reach_s.min():.2f} s" if best is not None else "")
        out.append(Row(
            PAPER, "3.2", "the proposed method settles sooner and responds faster than the PID "
            "method", "faster response time and shorter adjustment time in three directions",
            f"proposed: reach {prop['reach_s']:.2f} s, settle {prop['settle_all_s']:.2f} s; PID "
            f"with the basic gains K_0 = {k0}: reach {pid['reach_s']:.2f} s, settle "
            f"{pid['settle_all_s']:.2f} s{detail}", TWIN, HOLDS if ok else DOES_NOT_HOLD,
            "shorter reach and settling times than every fixed PID tried: the paper gives no PID "
            "gains, so its PID is taken as the best the workbook found", twin, "claim"))
    ol = p2p.get("open-loop")
    if ol is not None and prop is not None:
        fastest = ol["rise_s"] <= min(v["rise_s"] for v in p2p.values())
        big = max(ol["steady_error_mm"]) > 10 * max(max(prop["steady_error_mm"]), 0.01)
        leaves = ol["off_curve_mm"] > prop["off_curve_mm"]
        out.append(Row(
            PAPER, "3.2", "open loop: fastest reaction, significant steady-state errors, leaves "
            "the workspace", "fastest reaction; significant steady-state errors; the tip leaves "
            "the workspace", f"open loop: rise {ol['rise_s']:.2f} s, steady error "
            f"{max(ol['steady_error_mm']):.2f} mm, {ol['off_curve_mm']:.1f} mm off the workspace "
            f"curve; proposed: {prop['rise_s']:.2f} s, {max(prop['steady_error_mm']):.2f} mm, "
            f"{prop['off_curve_mm']:.1f} mm", TWIN,
            HOLDS if fastest and big and leaves else DOES_NOT_HOLD,
            "the earliest rise to 10 % of the distance, a steady error more than 10x the proposed "
            "controller's, and a larger distance from the workspace curve", twin, "claim"))
    settings = res.get("settings", {})
    for name, label in (("smc", "the sliding-mode controller"), ("pid", "the fixed PID")):
        m = p2p.get(name)
        if m is None:
            continue
        worst = max(m["steady_error_mm"])
        ok = math.isfinite(m["reach_s"]) and worst <= _q("steady_error").value
        extra = (f"; sliding surface lam = {settings.get('smc_lam')} 1/s, rate eta = "
                 f"{settings.get('smc_eta')} bar/s, boundary layer phi = {settings.get('smc_phi')}"
                 " (the workbook's choice: the paper gives no SMC parameters)" if name == "smc"
                 else f"; gains K_0 = {settings.get('k0')}")
        out.append(Row(
            PAPER, "3.2", f"{label} drives the tip accurately to A_d",
            "'the PID method, sliding mode controller (SMC), and proposed method can accurately "
            "drive the end of SBPSAs to reach the target position'",
            f"reach {m['reach_s']:.2f} s, steady error {_fmt3(m['steady_error_mm'])} mm", TWIN,
            HOLDS if ok else DOES_NOT_HOLD, f"reaches A_d and holds every axis within "
            f"{_q('steady_error')} (the paper's accuracy bound of section 4)", twin + extra,
            "claim", ad + _k("steady_error")))
    g = res.get("gains")
    if g is not None:
        ok = g["kp_rel_start"] > 1.0 and g["kp_rel_end"] < g["kp_rel_start"]
        out.append(Row(
            PAPER, "3.2", "the adapted gains start high and decrease after a few seconds",
            "larger gain in the initial stage; after a few seconds the gain decreases",
            f"K_p / K_p0: {g['kp_rel_start']:.2f} over the first {g['start_s']:g} s, "
            f"{g['kp_rel_end']:.2f} over the run's last second (from {g['end_s']:.1f} s)", TWIN,
            HOLDS if ok else DOES_NOT_HOLD,
            "K_p above its basic value at first and lower at the end of the run", twin, "claim"))
    lit = res.get("literal_eq13")
    if lit is not None:
        worst = max(lit["steady_error_mm"])
        out.append(Row(
            PAPER, "2.4, 4", "Eq. 13 read literally: steady error",
            f"no more than {_q('steady_error')}",
            f"{_fmt3(lit['steady_error_mm'])} mm with e_h = H^-1(e_p) on the error signal", TWIN,
            HOLDS if worst <= _q("steady_error").value else DOES_NOT_HOLD,
            "every axis within the paper's bound",
            twin + "; the stateful inverse keeps its play offsets when e_p returns to 0, so the "
            "loop settles where e_h = 0 with e_p != 0; the workbook applies H^-1 at the operating "
            "point, H^-1_s(mu_d) - H^-1_s(mu), which removes the offset", "claim",
            _k("steady_error")))
    track = res.tables.get("tracking")
    for group, section, keys in (("sine", "3.3, 4", ("sine1", "sine2", "sine3", "adjust_tracking")),
                                 ("triangle", "3.4, 4", ("triangle1", "triangle2", "triangle3"))):
        if track is None:
            continue
        sel = track[(track.controller == "proposed") & track.case.str.startswith(group)]
        if not len(sel):
            continue
        ok = float(sel.max_error_mm.max()) <= _q("tracking_error").value
        out.append(Row(
            PAPER, section, f"{group} cases 1-3: tracking error after 3 s (proposed)",
            f"no more than {_q('tracking_error')} after {_q('tracking_time')}",
            ", ".join(f"{r.case}: {r.max_error_mm:.2f} mm" for r in sel.itertuples()), TWIN,
            HOLDS if ok else DOES_NOT_HOLD, "the largest error on the tracked axis after 3 s, "
            "the paper's bound", twin + f"; {res.get('track_duration_s', 'n/a')} s runs, the "
            "cases' signals and F as printed", "claim",
            _k(*keys, "tracking_time", "tracking_error")))
    exc = res.get("excitation")
    if exc is not None:
        jump, low = eq12_jumps(exc["b_bar"], exc["T_s"], exc.get("periods", 3))
        T = np.asarray(exc["T_s"], dtype=float)
        ratio = T / T.min()
        j211, l211 = eq12_jumps(exc["b_bar"], (2 * T[0] / 2, T[0] / 2, T[0] / 2))
        out.append(Row(
            PAPER, "2.3", "Eq. 12 as printed: the three-hump excitation",
            "b_1 sin(pi t / T_1), b_2 sin(pi (t - T_1) / T_2), ... with the absolute time t; "
            "b_k and T_k not given",
            f"with the workbook's b = {exc['b_bar']} bar, T = {exc['T_s']} s: jumps of up to "
            f"{jump:.3f} bar and a minimum of {low:.3f} bar over {exc.get('periods', 3)} periods; "
            f"with T_1:T_2:T_3 = 2:1:1: largest step {j211:.1e} bar, minimum "
            f"{round(l211, 3) + 0.0:.3f} bar",
            RECOMPUTED, UNSTATED, "exact (1e-4 s sampling)",
            "the paper gives no b_k or T_k, and whether the printed formula jumps depends on "
            "them: every hump starts at zero and stays positive only when each T / T_k is an even "
            f"integer, e.g. T_1:T_2:T_3 = 2:1:1; the workbook's durations (ratio "
            f"{np.round(ratio, 2).tolist()}) make it jump, so notebook 08 uses the time within "
            "the period, t - nT (the step of 1e-4 s sampling a continuous hump is ~1e-4 bar)",
            "value"))
    return out


def rows(results=None) -> list[Row]:
    """Every seed 001 row: the paper's formulas, then the twin's."""
    return paper_rows() + twin_rows(results)
