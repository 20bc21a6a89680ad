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

from softact.reproduction import claims
from softact.reproduction.common import Row, load_results

__all__ = ["rows", "paper_rows", "twin_rows", "eq12_printed", "eq12_jumps", "RESULTS"]

SEED = "seed001"
#: The results notebook 08 saves.
RESULTS = "08_sbpsa"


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


def pi_inverse() -> dict:
    """The twin's PI hysteresis inverted with Eq. 7's weights summed from j = 1 (Kuhnen): the
    largest error of H(H^-1(z)) = z, the number of weights and their sum.

    >>> r = pi_inverse()
    >>> r["error"] < 1e-12, r["weights"]
    (True, 8)
    """
    from softact.hysteresis.inverses import pi_inverse_params
    from softact.hysteresis.operators import pi
    from softact.plants.sbpsa import SBPSATwin

    tw = SBPSATwin()
    r = np.asarray(tw.hyst_r_bar) / max(tw.hyst_r_bar)
    w = np.asarray(tw.hyst_w)
    r_k, w_k, _ = pi_inverse_params(r, w)
    z, _ = pi(np.linspace(0.0, 1.0, 401), r, w)
    back = pi(pi(z, r_k, w_k)[0], r, w)[0]
    return {"error": float(np.abs(back - z).max()), "weights": int(w.size),
            "cumulative": float(w.sum())}


def sine_range(bias: float, amplitude: float) -> dict:
    """The range (bar) of ``bias + amplitude sin(...)``, gauge and as absolute pressure.

    >>> {k: round(v, 2) for k, v in sine_range(0.19, 0.15).items()}
    {'lo': 0.04, 'hi': 0.34, 'lo_abs': 1.05, 'hi_abs': 1.35}
    """
    lo, hi = float(bias) - float(amplitude), float(bias) + float(amplitude)
    return {"lo": lo, "hi": hi, "lo_abs": lo + 1.01325, "hi_abs": hi + 1.01325}


# ----------------------------------------------------------------------------- twin (notebook 08)
def _twin(results) -> dict:
    """What every twin row's text names: the twin's parameters and the controllers' settings."""
    t = results.get("twin", {})
    return {"valve_tau_s": t.get("valve_tau_s", "n/a"), "plays": len(t.get("hyst_r_bar", [])),
            "creep_gain": t.get("creep_gain", math.nan), "f_hz": t.get("f_hz"),
            "zeta": t.get("zeta"), "mocap_hz": t.get("mocap_hz", "n/a"),
            "mocap_noise_mm": t.get("mocap_noise_mm", "n/a"), "settings": results.get("settings", {}),
            "k0": results.get("settings", {}).get("k0"), "window_s": results.get("window_s", 2)}


def _metrics(m: dict) -> dict:
    """One controller's point-to-point metrics, JSON nulls as NaN, with its worst steady axis."""
    m = {k: _nan(v) for k, v in m.items()}
    return m | {"worst": max(m["steady_error_mm"]), "errors": _fmt3(m["steady_error_mm"])}


def p2p(name: str, results=None) -> dict | None:
    """Controller ``name``'s point-to-point run on the twin (notebook 08's ``p2p``), the
    proposed controller's and the best fixed PID's (the basic gains or the best of the
    ``pid_grid``), and the fastest rise of any controller.

    Examples
    --------
    >>> from softact.reproduction.common import Results
    >>> one = {"rise_s": 0.5, "reach_s": 0.6, "settle_all_s": 0.9, "steady_error_mm": [0.1, 0.2, None],
    ...        "off_curve_mm": 9.0}
    >>> r = p2p("pid", Results("08", {"p2p": {"pid": one, "proposed": one}}, {}, None))
    >>> r["worst"], r["pid_settle"], r["errors"], r["grid"]
    (0.2, 0.9, '[0.10, 0.20, n/a]', '')
    """
    if results is None or name not in results.get("p2p", {}):
        return None
    runs = {k: _metrics(v) for k, v in results["p2p"].items()}
    pid, grid = runs.get("pid"), results.tables.get("pid_grid")
    out = _twin(results) | runs[name] | {"proposed": runs.get("proposed"), "pid": pid,
                                          "fastest_rise": min(v["rise_s"] for v in runs.values()),
                                          "grid": ""}
    if runs.get("proposed"):
        out |= {"proposed_worst": runs["proposed"]["worst"],
                "proposed_off": runs["proposed"]["off_curve_mm"]}
    if pid is not None:
        out |= {"pid_settle": pid["settle_all_s"], "pid_reach": pid["reach_s"]}
    if pid is not None and grid is not None and len(grid):
        best = grid.sort_values("settle_s").iloc[0]
        out |= {"pid_settle": min(pid["settle_all_s"], float(best.settle_s)),
                "pid_reach": min(pid["reach_s"], float(grid.reach_s.min())),
                "grid": f"; the best of a {len(grid)}-point fixed-PID grid (kp = {best.kp:g}, ki = "
                        f"{best.ki:g}) settles in {best.settle_s:.2f} s, the fastest grid PID "
                        f"reaches A_d in {grid.reach_s.min():.2f} s"}
    return out


def gains(results=None) -> dict | None:
    """The adapted K_p over K_p0 at the start and the end of the twin's run."""
    if results is None or results.get("gains") is None:
        return None
    return _twin(results) | results["gains"]


def literal_eq13(results=None) -> dict | None:
    """The steady error of Eq. 13 read literally (e_h = H^-1(e_p)) on the twin."""
    if results is None or results.get("literal_eq13") is None:
        return None
    err = _nan(results["literal_eq13"]["steady_error_mm"])
    return _twin(results) | {"worst": max(err), "errors": _fmt3(err)}


def tracking(group: str, results=None) -> dict | None:
    """The proposed controller's largest tracking error after 3 s in the ``group``'s cases
    (``sine``, ``triangle``; notebook 08's ``tracking`` table)."""
    track = results.tables.get("tracking") if results is not None else None
    if track is None:
        return None
    sel = track[(track.controller == "proposed") & track.case.str.startswith(str(group))]
    if not len(sel):
        return None
    return _twin(results) | {
        "worst": float(sel.max_error_mm.max()), "duration": results.get("track_duration_s", "n/a"),
        "cases": ", ".join(f"{r.case}: {r.max_error_mm:.2f} mm" for r in sel.itertuples())}


def excitation(results=None) -> dict | None:
    """Eq. 12 as printed with the workbook's b and T (:func:`eq12_jumps`) and with durations
    2:1:1."""
    exc = results.get("excitation") if results is not None else None
    if exc is None:
        return None
    T = np.asarray(exc["T_s"], dtype=float)
    jump, low = eq12_jumps(exc["b_bar"], T, exc.get("periods", 3))
    j211, l211 = eq12_jumps(exc["b_bar"], (T[0], T[0] / 2, T[0] / 2))
    return {"b_bar": exc["b_bar"], "T_s": exc["T_s"], "periods": exc.get("periods", 3),
            "jump": jump, "low": low, "jump_211": j211, "low_211": round(l211, 3) + 0.0,
            "ratio": np.round(T / T.min(), 2).tolist()}


def paper_rows() -> list[Row]:
    """Seed 001's formulas against its own statements: the claims table's ``paper`` rows."""
    return claims.build(SEED, "paper")


def twin_rows(results=None) -> list[Row]:
    """Seed 001's claims on the SBPSA twin (notebook 08's saved results unless ``results`` is
    given): the claims table's ``twin`` rows."""
    return claims.build(SEED, "twin", results=results if results is not None
                        else load_results(RESULTS))


def _nan(v):
    """JSON's null (a NaN when saved) back to NaN, in lists too."""
    if isinstance(v, list):
        return [math.nan if x is None else x for x in v]
    return math.nan if v is None else v


def _fmt3(v) -> str:
    return "[" + ", ".join("n/a" if x is None or not math.isfinite(x) else f"{x:.2f}"
                           for x in v) + "]"


def rows(results=None) -> list[Row]:
    """Every seed 001 row, in the claims table's order."""
    return claims.build(SEED, None, results=results if results is not None
                        else load_results(RESULTS))
