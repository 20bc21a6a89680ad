"""Seed 002 (Zhang et al., multi-chamber actuator, fuzzy PID): every finding.

:func:`paper_rows` recomputes the paper's numbers from its own tables and text (Table 8's error
E, Table 9's intervals, Table 7 against the text and against physics, Table 1 against a data
sheet, the pump fit of Eq. 6, the rule tables against the rules the text says they follow...);
:func:`pressure_loop_rows` tests Table 7's claims on the pressure-loop twin from what notebook 07
saved (``load_results("07_pressure_loop")``). :func:`rows` is both.

Examples
--------
>>> rows = {r.item: r for r in paper_rows()}
>>> r = rows["Table 8 row 2 (p_A/p_B/p_C = 0/60/0 kPa): error E of Eq. 18"]
>>> r.paper_value, r.verdict
('4.12 %', 'does not agree')
>>> round(sigma_bound(30), 4)
0.5085
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import integrate, optimize, stats

from softact import metrics, paths
from softact.reproduction import claims
from softact.reproduction.common import (AGREES, DISAGREES_OUTSIDE, DOES_NOT_AGREE, DOES_NOT_HOLD,
                                         HOLDS, INCONSISTENT, LAB, NOT_RUN, OUTSIDE,
                                         RECOMPUTED, TWIN, UNSTATED, Row, decimals,
                                         load_results, quoted, rounds_to)

__all__ = ["rows", "paper_rows", "pressure_loop_rows", "sigma_bound", "fill_volume_ml",
           "tube_pressure_kpa", "scale_factor", "RESULTS", "OUTSIDE_SOURCE"]

PAPER = "seed 002"
SEED = "seed002"
#: The results notebook 07 saves (:func:`softact.reproduction.common.save_results`).
RESULTS = "07_pressure_loop"
#: The outside data the Table 1 rows are judged against.
OUTSIDE_SOURCE = ("Smooth-On, Ecoflex 00-20 technical bulletin (a Shore 00-20 platinum silicone): "
                  "tensile strength 160 psi (1.1 MPa), 100 % modulus 8 psi (0.055 MPa), "
                  "elongation at break 845 %")
_ECOFLEX = {"strength_MPa": 1.1, "modulus_100_MPa": 0.055, "elongation_pct": 845.0}


def _q(key: str):
    return quoted(SEED, key)


def _k(*keys: str) -> tuple:
    return tuple(f"{SEED}_text:{k}" for k in keys)


def _strings(name: str, folder: Path | None = None) -> pd.DataFrame:
    path = (folder or paths.paper_dir()) / f"{name}.csv"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such table")
    return pd.read_csv(path, comment="#", dtype=str, keep_default_na=False)


def _half(text: str) -> float:
    return 0.5 * 10.0 ** -decimals(text)


# ----------------------------------------------------------------------------- Table 8
def scale_factor(folder: Path | None = None, min_mm: float = 1.0) -> tuple[float, float, int]:
    """Mean and standard deviation of simulated / experimental over Table 8's coordinates whose
    size is at least ``min_mm`` (the smaller ones are dominated by their 0.01 mm rounding), and
    their count.

    >>> k, sd, n = scale_factor()
    >>> round(k, 4), round(sd, 4), n
    (1.0306, 0.0009, 40)
    """
    t8 = _strings("seed002_table8", folder)
    pairs = np.concatenate([t8[["x_exp_mm", "x_sim_mm"]].astype(float).to_numpy(),
                            t8[["y_exp_mm", "y_sim_mm"]].astype(float).to_numpy()])
    sel = np.abs(pairs[:, 0]) >= min_mm
    ratio = pairs[sel, 1] / pairs[sel, 0]
    return float(ratio.mean()), float(ratio.std(ddof=1)), int(sel.sum())


def pose_error_range(x_exp: float, y_exp: float, x_sim: float, y_sim: float, printed: str,
                     resolution_mm: float = 0.01) -> dict:
    """Eq. 18's error E (%) of one Table 8 row, and its range over the coordinates' rounding to
    ``resolution_mm`` (every corner of the box of half that size around them).

    Examples
    --------
    >>> r = pose_error_range(-11.41, -9.74, -11.8, -10.05, "4.12")
    >>> round(r["e"], 3), r["e_decimals"]          # |(0.39, 0.31)| / |(11.41, 9.74)|
    (3.321, 2)
    """
    values = np.array([x_exp, y_exp, x_sim, y_sim], dtype=float)
    corners = np.array(np.meshgrid(*[[-1, 1]] * 4, indexing="ij")).reshape(4, -1).T
    box = metrics.pose_error(*(values + corners * resolution_mm / 2).T)
    return {"e": float(metrics.pose_error(*values)), "lo": float(box.min()),
            "hi": float(box.max()), "e_decimals": decimals(str(printed))}


def table8_scaling(folder: Path | None = None) -> dict:
    """Table 8's E recomputed (its range and mean), the printed E column's, and the uniform
    scale between the simulated and the experimental tips (:func:`scale_factor`).

    Examples
    --------
    >>> r = table8_scaling()
    >>> r["rows"], round(r["e_mean"], 3), round(r["e_mean_printed"], 3)
    (24, 3.056, 3.27)
    """
    t8 = _strings("seed002_table8", folder)
    e = metrics.pose_error(*t8[["x_exp_mm", "y_exp_mm", "x_sim_mm", "y_sim_mm"]].astype(
        float).to_numpy().T)
    printed = t8.E_pct.astype(float)
    ratio, sd, n = scale_factor(folder)
    return {"rows": len(t8), "e_min": float(e.min()), "e_max": float(e.max()),
            "e_mean": float(e.mean()), "e_min_printed": float(printed.min()),
            "e_max_printed": float(printed.max()), "e_mean_printed": float(printed.mean()),
            "ratio": ratio, "sd": sd, "n": n, "e_scaled": abs(ratio - 1) * 100}


# ----------------------------------------------------------------------------- Table 9
def sigma_bound(n: int) -> float:
    """Largest sample standard deviation of ``n`` values that all lie in [0, 1] (Popoviciu's
    inequality with the sample correction): ``0.5 sqrt(n / (n - 1))``.

    >>> round(sigma_bound(30), 4)
    0.5085
    """
    return 0.5 * math.sqrt(n / (n - 1))


def sigma_allowed(n: float, whisker: float, median: float, iqr: float) -> dict:
    """Largest sample standard deviation of ``n`` (even) errors in [0, ``whisker``] whose median
    is ``median`` = 0 and whose upper quartile (the median of the upper half; the lower one is 0
    with the median) is at most ``iqr``; and Popoviciu's bound without the quartile.

    Sorted, the errors x_1..x_n have n/2 + 1 zeros (median 0, errors >= 0); x up to the upper
    quartile's position are at most ``iqr``, the rest at most ``whisker``. The variance is
    convex, so its largest value is at a corner of that box: m of the capped values at ``iqr``
    and the others 0, the free ones at ``whisker``.

    Examples
    --------
    >>> r = sigma_allowed(30, 1.0, 0.0, 0.6)          # 16 zeros, x_17..x_23 <= 0.6, 7 free
    >>> round(r["bound"], 4), r["capped"], r["free"], r["m"]
    (0.4354, 7, 7, 3)
    """
    n, half = int(n), int(n) // 2
    if n % 2 or median != 0:
        raise ValueError("sigma_allowed: an even count and a median of 0")
    q3 = half + (half + 1) // 2                        # 1-based position of the upper quartile
    capped, free = q3 - half - 1, n - q3
    sds = [np.std([0.0] * (half + 1 + capped - m) + [float(iqr)] * m + [float(whisker)] * free,
                  ddof=1) for m in range(capped + 1)]
    m = int(np.argmax(sds))
    bound = float(sds[m])
    text = (f"{n} errors in [0, {whisker:g}] mm with median 0 have {half + 1} zeros; an upper "
            f"quartile (x_{q3}, the median of x_{half + 1}..x_{n}) under {iqr:g} mm caps "
            f"x_{half + 2}..x_{q3} at {iqr:g} mm and leaves {free} free up to {whisker:g} mm: the "
            f"largest standard deviation, {m} capped at {iqr:g} mm and {free} at {whisker:g} mm, is "
            f"{bound:.4f} mm")
    return {"bound": bound, "popoviciu": sigma_bound(n) * whisker, "capped": capped,
            "free": free, "m": m, "derivation": text}


def sigma_interval_range(sigma: str, n: float, level: float, end: int) -> dict:
    """The ``end`` (0 lower, 1 upper) of 6.3's chi-square interval of ``sigma`` from ``n``
    cycles at ``level`` %, and its range over sigma's printed rounding.

    Examples
    --------
    >>> r = sigma_interval_range("0.45", 30, 95, 1)
    >>> round(r["value"], 4), round(r["lo"], 4), r["dof"]
    (0.6049, 0.5982, 29)
    """
    s, h = float(sigma), _half(str(sigma))
    n, level = int(n), float(level) / 100
    rng = metrics.sigma_interval(np.array([s - h, s + h]), n, level)[end]
    return {"value": float(metrics.sigma_interval(s, n, level)[end]), "lo": float(rng[0]),
            "hi": float(rng[1]), "dof": n - 1}


def table9_sigmas(folder: Path | None = None) -> dict:
    """Table 9's largest sigma (mm) and what 6.3's +-3 sigma band covers for normal errors.

    Examples
    --------
    >>> r = table9_sigmas()
    >>> r["sigma_max"], round(r["cover"], 2), round(r["worst"], 2)
    (0.72, 99.73, 2.16)
    """
    sigma_max = float(_strings("seed002_table9", folder).sigma_tip_mm.astype(float).max())
    return {"sigma_max": sigma_max, "cover": float(2 * stats.norm.cdf(3) - 1) * 100,
            "worst": 3 * sigma_max}


# ----------------------------------------------------------------------------- Table 7
def fill_volume_ml(t_s: float, p_from_kpa: float = 26.0, p_to_kpa: float = 74.0,
                   table3: Path | None = None) -> float:
    """Largest volume (mL) the pump of Table 3 at full PWM can raise from ``p_from`` to ``p_to``
    (gauge kPa) in ``t_s`` seconds, isothermal: ``dt = V dp / (p_atm Q(p))``."""
    from softact.plants.pressure_loop import MicroPump

    pump = MicroPump.seed002(table3)
    p = np.linspace(p_from_kpa, p_to_kpa, 481)
    q = np.array([pump.flow(v, 100.0) for v in p]) * 1000.0 / 60.0   # mL/s of free air
    seconds_per_ml = np.trapezoid(1.0 / (101.325 * q), p)
    return float(t_s / seconds_per_ml)


def fill_volume(t_r: float, accumulator: float, table3: Path | None = None) -> dict:
    """What Table 3's pump fills in the rise time ``t_r`` (:func:`fill_volume_ml`) against what
    the ``accumulator`` (mL) and the twin's chamber need.

    Examples
    --------
    >>> r = fill_volume(0.32, 300.0)
    >>> round(r["volume_ml"], 1), round(r["factor"])
    (18.8, 16)
    """
    from softact.plants.pressure_loop import PressureLoopPlant

    volume = fill_volume_ml(float(t_r), table3=table3)
    needed = float(accumulator) + PressureLoopPlant.seed002().chamber_ml
    return {"volume_ml": volume, "needed_ml": needed, "factor": needed / volume}


def overshoot_kpa(fuzzy: float, pid: float, step: float) -> dict:
    """Overshoots in % of a ``step`` (kPa) as kPa.

    >>> overshoot_kpa(1.8, 6.5, 60.0)
    {'fuzzy_kpa': 1.08, 'pid_kpa': 3.9}
    """
    return {"fuzzy_kpa": round(fuzzy / 100 * step, 12), "pid_kpa": round(pid / 100 * step, 12)}


def step_integrals(t_r: float, ise: float, iae: float, step: float, level: float) -> dict:
    """What a step's rise time and its ISE imply: the ISE of the rise alone (the error is at
    least 10 % of the ``step`` for the whole 10-90 % rise time ``t_r``), the largest IAE over a
    ``level`` seconds long (Cauchy-Schwarz, IAE^2 <= T ISE) and the shortest window for both.

    Examples
    --------
    >>> r = step_integrals(0.32, 4.21, 18.9, 60.0, 10.0)   # (6 kPa)^2 0.32 s; sqrt(10 x 4.21)
    >>> round(r["ise_min"], 2), round(r["iae_max"], 2), round(r["window"], 1)
    (11.52, 6.49, 84.8)
    """
    return {"ise_min": (0.1 * step) ** 2 * t_r, "iae_max": math.sqrt(level * ise),
            "window": iae ** 2 / ise}


# ----------------------------------------------------------------------------- materials
def tube_pressure_kpa(stretch: float, c10_mpa: float, c20_mpa: float, r_in_mm: float,
                      r_out_mm: float) -> float:
    """Inflation pressure (kPa) of an incompressible Yeoh tube in plane strain whose inner wall
    reaches hoop ``stretch``: ``p = int_{l_b}^{l_a} W'(l) / (l^2 - 1) dl`` with ``W(l)`` the
    strain energy at hoop stretch ``l`` and ``l_b^2 = 1 + (l_a^2 - 1) A^2 / B^2``.

    A thin wall (t / r = 0.01) is close to the membrane formula ``2 C10 (t/r)(1 - l^-4)``, which
    gives 1.035 kPa at the inner wall's stretch 1.2 (the outer wall stretches to 1.196):

    >>> round(tube_pressure_kpa(1.2, 0.1, 0.0, 1.0, 1.01), 3)
    1.025
    """
    def dw(lam):
        i1 = lam * lam + lam ** -2 + 1.0
        return 2.0 * (lam - lam ** -3) * (c10_mpa + 2.0 * c20_mpa * (i1 - 3.0))

    lam_b = math.sqrt(1.0 + (stretch ** 2 - 1.0) * r_in_mm ** 2 / r_out_mm ** 2)
    return 1000.0 * integrate.quad(lambda lam: dw(lam) / (lam * lam - 1.0), lam_b, stretch)[0]


def _material_rows(folder) -> list[Row]:
    from softact.materials.yeoh import yeoh_stress

    t1 = _strings("seed002_table1", folder)
    c10_txt, c20_txt = t1.c10_MPa.iloc[0], t1.c20_MPa.iloc[0]
    c = np.array([float(c10_txt), float(c20_txt)])
    lam_max = _q("stretch_max")
    s_max = float(yeoh_stress(lam_max.value, c))
    s2 = float(yeoh_stress(2.0, c))
    out = [Row(
        PAPER, "Table 1, 3.1", "Table 1: uniaxial nominal stress at the ultimate stretch",
        f"C10 = {c10_txt} MPa, C20 = {c20_txt} MPa; lambda_max ~ {lam_max.text} for a Shore "
        "00-20 silicone", f"{s_max:.2f} MPa at stretch {lam_max.text}", OUTSIDE, DISAGREES_OUTSIDE,
        "an order of magnitude: the data sheet of one Shore 00-20 platinum silicone; grades of "
        "the same hardness differ by far less than a factor 10",
        f"{OUTSIDE_SOURCE}. Table 1 predicts {s_max / _ECOFLEX['strength_MPa']:.0f}x that "
        "silicone's breaking stress at the stretch the paper quotes", "value",
        ("seed002_table1",) + _k("stretch_max")),
        Row(PAPER, "Table 1", "Table 1: uniaxial nominal stress at 100 % strain",
            f"C10 = {c10_txt} MPa for a Shore 00-20 silicone",
            f"{s2:.2f} MPa at stretch 2 (initial shear modulus 2 C10 = {2 * c[0]:.2f} MPa)",
            OUTSIDE, DISAGREES_OUTSIDE,
            "an order of magnitude, as for the row above",
            f"{OUTSIDE_SOURCE}. Table 1 gives {s2 / _ECOFLEX['modulus_100_MPa']:.0f}x the 100 % "
            "modulus: C10 = 0.886 MPa is the stiffness of a Shore A 60-70 rubber", "value",
            ("seed002_table1",) + _k("shear_modulus"))]
    same = rounds_to(c[0], _q("c10_text").text) and rounds_to(c[1] * 1e5, "7.40")
    out.append(Row(
        PAPER, "3.1, Table 1", "Yeoh coefficients quoted in the text against Table 1",
        f"C10 = {_q('c10_text').text} MPa, C20 = 7.40 x 10^-5 MPa", f"Table 1: {c10_txt}, "
        f"{c20_txt} MPa", RECOMPUTED, AGREES if same else DOES_NOT_AGREE,
        "the text rounds Table 1 to 3 significant digits", "3.1's text against Table 1",
        "identity",
        ("seed002_table1",) + _k("c10_text", "c20_text")))
    out.append(Row(
        PAPER, "3.2", "initial shear modulus of the Yeoh model", "mu = 2 C10",
        "d(W)/d(I1) at I1 = 3 is C10, so mu = 2 C10 for the two-term Yeoh energy", RECOMPUTED,
        AGREES, "an identity of the model", "W = C10 (I1 - 3) + C20 (I1 - 3)^2 has dW/dI1 = "
        "C10 in the reference state, and mu = 2 dW/dI1 there", "identity", _k("shear_modulus")))
    strain = (lam_max.value - 1) * 100
    lo, hi = (lam_max.value - 0.05 - 1) * 100, (lam_max.value + 0.05 - 1) * 100
    limit = _q("strain_limit")
    out.append(Row(
        PAPER, "3.1", "strain limit from the ultimate stretch", f"lambda_max ~ {lam_max.text}: a "
        f"strain limit of ~{limit}", f"strain = lambda - 1 = {strain:.0f} % ({lo:.0f}-{hi:.0f} % "
        f"for lambda {lam_max.value - 0.05:.2f}-{lam_max.value + 0.05:.2f})", RECOMPUTED,
        AGREES if lo <= limit.value <= hi else INCONSISTENT,
        "lambda printed to 0.1 (+-0.05)",
        f"3.1 gives lambda_max ~ {lam_max.text} and, in the same sentence, a strain limit of "
        f"~{limit}: a stretch of {lam_max.text} is a strain of {strain:.0f} % (420 % is lambda "
        "= 5.2)", "value", _k("stretch_max", "strain_limit")))
    wall = _q("wall_strain")
    sf = limit.value / wall.value
    out.append(Row(
        PAPER, "3.1", "safety factor of the strain limit over the simulated wall strain",
        f"greater than {_q('safety_factor').text} ({limit} over {wall} at "
        f"{_q('wall_strain_kpa')})", f"{limit.text} / {wall.text} = {sf:.2f} "
        f"({strain:.0f} / {wall.text} = {strain / wall.value:.2f} with lambda - 1)", RECOMPUTED,
        AGREES if min(sf, strain / wall.value) > _q("safety_factor").value else DOES_NOT_AGREE,
        "a bound; holds with either reading of the strain limit",
        "3.1's strain limit over its maximum simulated wall strain", "bound",
        _k("safety_factor", "strain_limit", "wall_strain", "wall_strain_kpa", "stretch_max")))
    r_in = _q("chamber_radius").value
    wall_mm = _q("radius_outer").value - _q("chamber_offset").value - r_in
    p_need = tube_pressure_kpa(1 + wall.value / 100, c[0], c[1], r_in, r_in + wall_mm)
    lam90 = optimize.brentq(lambda lam: tube_pressure_kpa(lam, c[0], c[1], r_in, r_in + wall_mm)
                            - _q("wall_strain_kpa").value, 1.0 + 1e-9, 1 + wall.value / 100)
    out.append(Row(
        PAPER, "3.1, 3.2", "maximum simulated wall strain at 90 kPa",
        f"~{wall} at {_q('wall_strain_kpa')} (Abaqus, Table 1's coefficients)",
        f"a Yeoh tube of Table 1 with the chamber's radius {r_in:g} mm and the thinnest wall "
        f"{wall_mm:g} mm reaches {(lam90 - 1) * 100:.1f} % hoop strain at 90 kPa and needs "
        f"{p_need:.0f} kPa for {wall}", RECOMPUTED, DOES_NOT_AGREE,
        "a plane-strain thick-walled tube (exact for that geometry); the chamber's eccentric "
        "wall has more material on most sides (more pressure) and closed ends allow axial "
        "extension (less): a local concentration would have to be "
        f"~{wall.value / ((lam90 - 1) * 100):.0f}x the ring's strain for the two to agree",
        f"the simulation section also loads the model to {_q('sim_load_max')} at most (3.2); the "
        "FE model itself is not published", "value",
        ("seed002_table1",) + _k("wall_strain", "wall_strain_kpa", "chamber_radius",
                                 "chamber_offset", "radius_outer", "sim_load_max")))
    return out


def _bending_row(folder) -> Row:
    t8 = _strings("seed002_table8", folder).astype(float)
    length = _q("length").value

    def tip(theta):        # lateral tip displacement of a constant-curvature bend, mm
        return length * (1 - np.cos(theta)) / theta if theta else 0.0

    single = {p: float(np.hypot(*t8[(t8.p_A_kPa == p) & (t8.p_B_kPa == 0) & (t8.p_C_kPa == 0)]
                                [["x_sim_mm", "y_sim_mm"]].to_numpy()[0])) for p in (60.0, 80.0)}
    implied = {p: math.degrees(optimize.brentq(lambda th: tip(th) - d, 1e-6, math.pi))
               for p, d in single.items()}
    a60, a80 = _q("bend_60_deg").value, _q("bend_80_deg").value
    ratio_angles = tip(math.radians(a80)) / tip(math.radians(a60))
    ratio_t8 = single[80.0] / single[60.0]
    return Row(
        PAPER, "3.3, Table 8", "Fig. 11: single-chamber bending angles of the simulation",
        f"{_q('bend_60_deg').text}° at {_q('bend_60_kpa')}, about {_q('bend_80_deg').text}° at "
        f"{_q('bend_80_kpa')} (0° at {_q('bend_zero_kpa')})",
        f"Table 8's simulated tips (single chamber) {single[60.0]:.2f} and {single[80.0]:.2f} mm "
        f"imply {implied[60.0]:.0f}° and {implied[80.0]:.0f}° over {length:g} mm; the angles "
        f"imply a tip ratio 80/60 kPa of {ratio_angles:.2f}, Table 8 gives {ratio_t8:.2f}",
        RECOMPUTED, UNSTATED,
        "the ratio of the two tip displacements, which does not depend on the bending length",
        "the paper gives neither the deformed shape nor the bending length; assumption: a "
        "constant-curvature bend whose tip the camera sees in the plane normal to the base axis "
        "(6.1.2). Under it Fig. 11's 16° and 82° and Table 8's simulated tips (both from the "
        "same Abaqus model) cannot both hold; axial elongation would raise the 80 kPa tip "
        "further, not lower it", "value",
        ("seed002_table8",) + _k("bend_60_deg", "bend_60_kpa", "bend_80_deg", "bend_80_kpa",
                                 "bend_zero_kpa", "bend_zero_deg", "length"))


def _fabrication_rows() -> list[Row]:
    d_mold, r_out = _q("mold_diameter"), _q("radius_outer")
    return [
        Row(PAPER, "2.2, 3.2", "mould diameter against the actuator's outer radius",
            f"outer shell inner diameter {d_mold} (2.2)", f"2 x R = 2 x {r_out} = "
            f"{2 * r_out.value:g} mm (3.2)", RECOMPUTED,
            AGREES if d_mold.value == 2 * r_out.value else DOES_NOT_AGREE, "exact",
            "the mould of 2.2 against the model of 3.2", "identity",
            _k("mold_diameter", "radius_outer")),
        Row(PAPER, "2.2, 3.2", "the cast silicone's shape",
            f"a {_q('annular_gap')} annular gap around one concentric PLA core (2.2)",
            f"three chambers of r = {_q('chamber_radius')} at d = {_q('chamber_offset')} inside "
            f"R = {r_out} (3.2) leave walls of {r_out.value - _q('chamber_offset').value - _q('chamber_radius').value:g} mm",
            RECOMPUTED, INCONSISTENT, "the geometry as stated",
            "2.2 casts the silicone into 'the 2 mm annular gap' around 'a fully filled PLA core' "
            "kept 'concentric' (a single-lumen tube of 2 mm wall), yet says this leaves 'a "
            "three-chamber cavity'; 3.2's design has three 3.5 mm chambers 5 mm off the axis",
            "claim", _k("annular_gap", "chamber_radius", "chamber_offset", "radius_outer")),
        Row(PAPER, "2.2", "the mould's inner core",
            f"'made of {_q('core_steel').text} stainless steel' (2.2, paragraph 3)",
            f"'the softened PLA core can be withdrawn' after {_q('core_pla_temperature')} "
            "(2.2, paragraph 4)", RECOMPUTED, INCONSISTENT, "the materials as stated",
            "2.2 first makes the inner core of 304 stainless steel, then of PLA softened at "
            "180 °C and withdrawn; it also describes lost-wax casting, which neither core needs",
            "claim", _k("core_steel", "core_pla_temperature")),
    ]


# ----------------------------------------------------------------------------- pump and valve
def _pump_rows(folder) -> list[Row]:
    t3 = _strings("seed002_table3", folder).astype(float)
    eq6 = _strings("seed002_eq6", folder)
    u = t3.pwm_pct.to_numpy()
    col = {"a4": "a4_kPa_per_Lpm4", "a3": "a3_kPa_per_Lpm3", "a2": "a2_kPa_per_Lpm2",
           "a1": "a1_kPa_per_Lpm", "a0": "a0_kPa"}
    worst, parts = 0.0, []
    for name, c in col.items():
        b = eq6[eq6.coefficient == name].sort_values("power_of_U", ascending=False)
        printed = b.value.astype(float).to_numpy()
        table = t3[c].to_numpy()
        refit = np.polyfit(u, table, 3)
        err = np.polyval(printed, u) - table
        worst = max(worst, float(np.abs(err).max() / np.abs(table).max()))
        parts.append(f"{name}: Eq. 6 misses Table 3 by up to {np.abs(err).max():.0f} "
                     f"(Table 3 range {table.min():g} to {table.max():g}); least squares gives "
                     f"b3..b0 = {', '.join(f'{v:.4g}' for v in refit)}")
    eq7 = eq6.eq7_printed.str.replace(" ", "", regex=False).astype(float).to_numpy()
    eq6_abs = np.abs(eq6.value.astype(float).to_numpy())
    return [
        Row(PAPER, "4.3, Table 3", "Eq. 6: the cubic in PWM of each pump coefficient",
            "the least-squares cubics through Table 3's coefficients (Eq. 6)",
            "; ".join(parts), RECOMPUTED, DOES_NOT_AGREE if worst > 0.05 else AGREES,
            "Eq. 6 evaluated at Table 3's nine duties should stay within the cubic's residual; "
            "it misses by more than the coefficients themselves",
            "signs lost in the text are read from the printed '+' and from Eq. 7 (see "
            "data/paper/seed002_eq6.csv); no choice of the 16 sign patterns per coefficient "
            "brings Eq. 6 within 10 % of Table 3", "value",
            ("seed002_table3", "seed002_eq6") + _k("eq6")),
        Row(PAPER, "4.3", "Eq. 7 is Eq. 6 substituted into Eq. 4",
            "20 coefficients of Eq. 7", f"{int(np.isclose(eq7, eq6_abs).sum())} of {eq7.size} "
            "equal Eq. 6's (202.04 printed as '202.0 4')", RECOMPUTED,
            AGREES if np.allclose(eq7, eq6_abs) else DOES_NOT_AGREE,
            "the same digits", "data/paper/seed002_eq6.csv holds both equations' coefficients as "
            "printed", "identity", ("seed002_eq6",) + _k("eq7")),
        Row(PAPER, "Table 3", "Table 3: goodness of fit R^2 of the pump quartics",
            f"R^2 {t3.r2.min():g}-{t3.r2.max():g}", "the plant model uses the quartics as printed",
            LAB, LAB, "the fits' data (Fig. 17, 20 readings per point) are not published",
            "R^2 needs the measured pressure-flow points, which only Fig. 17 shows", "value",
            ("seed002_table3:r2",)),
    ]


def _valve_row() -> Row:
    from softact.plants.pressure_loop import SolenoidValve

    v = SolenoidValve()
    return Row(
        PAPER, "4.4", "Eq. 8: the valve's pressure-flow fit",
        "quartic fit to 20 averaged measurements (Fig. 19-20)",
        "the plant uses Eq. 8 with its leading coefficient read as negative: "
        + ", ".join(f"{v.flow(p):.2f} L/min at {p:g} kPa" for p in (20.0, 50.0, 80.0)),
        LAB, LAB, "the valve's measurements are not published",
        "the minus signs of Eq. 8 were lost in the text; a positive leading coefficient would make "
        "the flow grow without bound", "value", _k("eq8"))


def _controller_design_rows(folder) -> list[Row]:
    from softact.control.fuzzy import FIVE_TERMS, term_centres

    centre = dict(zip(FIVE_TERMS, term_centres(len(FIVE_TERMS))))
    tables = {}
    for n in (4, 5, 6):
        t = _strings(f"seed002_table{n}", folder).set_index("e")
        tables[n] = np.array([[centre[t.loc[e, f"ec_{c}"].strip()] for c in FIVE_TERMS]
                              for e in FIVE_TERMS])
    out = []
    claimed = {4: ("dKp", "PS"), 5: ("dKi", "NB"), 6: ("dKd", "PB")}
    for n, (what, label) in claimed.items():
        got = _strings(f"seed002_table{n}", folder).set_index("e").loc["PB", "ec_NB"]
        ok = got == label
        out.append(Row(
            PAPER, "5.3 (4), Table %d" % n, f"the rule at e = PB, ec = NB: {what}",
            f"{what} = {label} (5.3 (4))", f"Table {n}: {got}", RECOMPUTED,
            AGREES if ok else INCONSISTENT, "the same label",
            f"Table {n}'s cell at row e = PB, column ec = NB" if ok else
            f"5.3 (4) derives {what} = {label} for e = PB, ec = NB; Table {n}'s "
            f"cell (row e = PB, column ec = NB, both ordered NB ... PB) holds {got}", "identity",
            (f"seed002_table{n}",)))

    def anti(t):
        return int((t == -t[::-1, ::-1]).sum())

    def signs(row):
        return f"{int((row > 0).sum())} raised, {int((row < 0).sum())} lowered"

    kp, ki, kd = tables[4], tables[5], tables[6]
    large = [0, 4]
    kp_ok = bool((kp[large] >= 0).all() and (kp[large].mean(axis=1) > 0).all())
    out.append(Row(
        PAPER, "5.3 (3), Table 4", "Table 4 against 'increase k_p when |e| is large'",
        "'increase k_p when |e| is large'", f"e = NB: {signs(kp[0])}; e = PB: {signs(kp[4])}",
        RECOMPUTED, AGREES if kp_ok else INCONSISTENT,
        "the sign of every change in the rows of large |e| (set centres NB ... PB = -1 ... 1)",
        f"Table 4 never lowers K_p in the rows of large |e| (antisymmetric in {anti(kp)} of 25 "
        "cells)" if kp_ok else f"5.3 (3) says Tables 4-6 follow the Mac Vicar-Whelan heuristics; "
        f"Table 4 is antisymmetric, dKp(-e, -ec) = -dKp(e, ec), in {anti(kp)} of 25 cells: it "
        "raises K_p for a large negative error and lowers it for a large positive one, i.e. it "
        "acts on the sign of e, not on |e|", "claim", ("seed002_table4",)))
    ki_ok = bool((ki[large] <= 0).all())
    out.append(Row(
        PAPER, "5.3 (3), Table 5", "Table 5 against 'add k_i only when |e| is small'",
        "'add k_i only when |e| is small to prevent wind-up'",
        f"K_i added in {int((ki[large] > 0).sum())} of the 10 cells of large |e|",
        RECOMPUTED, AGREES if ki_ok else INCONSISTENT, "the sign of every change in the rows of "
        "large |e|", "Table 5 adds no K_i in the rows of large |e|" if ki_ok else
        f"Table 5 is antisymmetric in {anti(ki)} of 25 cells; "
        "its largest increases (PB) lie in the rows e = PS and PB, where the error is large "
        "and positive, against 5.3 (3)'s rule", "claim", ("seed002_table5",)))
    steep, flat = [0, 4], [1, 2, 3]
    kd_ok = bool((kd[:, steep] >= 0).all()) and kd[:, steep].mean() > kd[:, flat].mean()
    out.append(Row(
        PAPER, "5.3 (3), Table 6", "Table 6 against 'raise k_d when the error slope is steep'",
        "'raise k_d when the error slope is steep to improve phase lead'",
        f"columns ec = NB, PB: {signs(kd[:, steep].ravel())}, mean {kd[:, steep].mean():+.2f}; "
        f"columns ec = NS ... PS: mean {kd[:, flat].mean():+.2f}", RECOMPUTED,
        AGREES if kd_ok else INCONSISTENT, "no lowering in the steep columns, and a higher mean "
        "there", f"steep-slope cells lowering K_d: {int((kd[:, steep] < 0).sum())} of 10",
        "claim", ("seed002_table6",)))
    n_rules = sum(t.size for t in tables.values())
    out.append(Row(
        PAPER, "5.3", "the size of the rule base", "'Three 5 x 5 tables' (5.3 (3)); 'the "
        "resulting 5 x 5 x 5 rule-base'", f"Tables 4-6 hold {n_rules} rules (a 5 x 5 x 5 base "
        "would hold 125)", RECOMPUTED, INCONSISTENT, "a count",
        "5.3 defines three 5 x 5 tables and then calls the result a 5 x 5 x 5 rule base",
        "identity", _k("tables_5x5", "rulebase_555") + ("seed002_table4",)))
    return out


def _design_rows() -> list[Row]:
    rng, band, rating, burst = (_q(k) for k in ("range_monotonic", "limit_band", "rating",
                                                  "burst"))
    top = 90.0 + band.value
    return [
        Row(PAPER, "4.1", "pressure limits of the loop", f"set points in 0-90 kPa, +-{band} "
            f"around them, below the {rating} rating and the >{burst} burst region",
            f"90 + {band.text} = {top:g} kPa", RECOMPUTED,
            AGREES if top < rating.value < burst.value else DOES_NOT_AGREE, "bounds",
            "4.1's own limits", "bound", _k("range_monotonic", "limit_band", "rating", "burst")),
        Row(PAPER, "5.3 (5)", "scaling factors alpha of Eq. 17",
            f"alpha_p = {_q('alpha_p').text}, alpha_i = {_q('alpha_i').text}, alpha_d = "
            f"{_q('alpha_d').text}, optimal by IAE on a 20 -> 70 kPa hardware step",
            "notebook 07 uses them as given and tunes the fuzzy input scales on its plant model",
            LAB, LAB, "tuned on the lab's hardware",
            "the IAE they minimise is the lab actuator's", "value",
            _k("alpha_p", "alpha_i", "alpha_d", "alpha_step")),
        Row(PAPER, "6.1.2, 3.2, Table 8", "image scale against the coordinates' precision",
            f"outer circumference {_q('pixels').text} pixels (6.1.2); coordinates to 0.01 mm "
            "(Table 8)", f"circumference 2 pi x {_q('radius_outer')} = "
            f"{2 * math.pi * _q('radius_outer').value:.1f} mm: "
            f"{2 * math.pi * _q('radius_outer').value / _q('pixels').value:.2f} mm per pixel "
            f"({2 * _q('radius_outer').value / _q('pixels').value:.3f} mm if 160 pixels is the "
            "diameter, the ruler of step 7)", RECOMPUTED, UNSTATED, "one pixel",
            "the paper does not say how positions finer than a pixel were measured; at one "
            "pixel the coordinates carry +-0.06 to +-0.2 mm, 12-39x the printed 0.01 mm",
            "value", _k("pixels", "radius_outer") + ("seed002_table8",)),
    ]


def paper_rows(folder: str | Path | None = None) -> list[Row]:
    """Seed 002's numbers recomputed from its own tables and text (``folder``: the tables,
    default ``data/paper/``)."""
    folder = Path(folder) if folder is not None else None
    return (claims.build(SEED, "paper", folder)
            + _material_rows(folder) + [_bending_row(folder)] + _fabrication_rows()
            + _pump_rows(folder) + [_valve_row()] + _controller_design_rows(folder)
            + _design_rows())


# ----------------------------------------------------------------------------- twin (notebook 07)
#: Below this steady-state error (kPa) the noise-free twin has nothing left to reduce.
_ESS_FLOOR_KPA = 0.01
#: Table 7's claimed reductions: twin column, what, quote key (None: "halves"), claimed %.
_T7_CLAIMS = (("t_s_s", "settling time", "ts_reduction"),
              ("e_ss_kPa", "steady-state error", "ess_reduction"),
              ("ISE_kPa2_s", "ISE", "ise_reduction"),
              ("IAE_kPa_s", "IAE", None),
              ("TV_pct_pwm", "total variation", "tv_reduction"))


def _plant_text(res) -> str:
    p = res.get("plant", {})
    return ("the pressure-loop twin is softact.plants.pressure_loop.PressureLoopPlant.seed002(): Table 3's pump "
            "quartics inverted to flow against back pressure, Eq. 8's valve, a "
            f"{p.get('accumulator_ml', 300):g} mL accumulator, a {p.get('chamber_ml', 4.04):g} mL "
            "chamber, tube and leak conductances, a pump lag and isothermal gas (the volumes and "
            "lags are the workbook's assumptions); PID and fuzzy PID are each tuned by a grid "
            "search on the IAE of the 20 -> 80 kPa step, with seed 002's alpha")


def pressure_loop_rows(results=None) -> list[Row]:
    """Table 7's and 5.4's claims on the pressure-loop twin (notebook 07's saved results)."""
    res = results if results is not None else load_results(RESULTS)
    src7 = ("seed002_table7",) + _k("table7_step")
    out = []
    t7 = None
    if res is not None:
        t7 = res.table("table7")
    main = res.get("main_plant") if res is not None else None

    def pick(plant, ctrl):
        return t7[(t7.plant == plant) & (t7.controller == ctrl)].iloc[0]

    for col, what, key in _T7_CLAIMS:
        claimed_text, claimed = (_q(key).text, _q(key).value) if key else ("'halves', 50", 50.0)
        keys = _k(key) if key else ()
        half = claimed / 2
        tol = (f"a twin cannot give the lab's number, but an advantage of {claimed_text} % should "
               f"show with the same order on a plant like the lab's: holds at a reduction of at "
               f"least half the claimed one ({half:g} %)")
        if res is None:
            out.append(Row(PAPER, "5.4", f"fuzzy PID reduces the {what} on the 20 -> 80 kPa step",
                           f"by {claimed_text} %", "notebook 07 has not run", TWIN, NOT_RUN, tol,
                           test="claim", sources=src7 + keys))
            continue
        pid, fz = pick(main, "PID"), pick(main, "fuzzy PID")
        if col == "e_ss_kPa" and max(pid[col], fz[col]) < _ESS_FLOOR_KPA:
            out.append(Row(
                PAPER, "5.4", f"fuzzy PID reduces the {what} on the 20 -> 80 kPa step",
                f"by {claimed_text} %", f"PID {pid[col]:.4f} kPa, fuzzy PID {fz[col]:.4f} kPa on "
                f"{main}: both below {_ESS_FLOOR_KPA:g} kPa", LAB, LAB,
                f"a steady-state error below {_ESS_FLOOR_KPA:g} kPa is no error to reduce",
                "the twin's loop has integral action and no sensor noise, so both controllers "
                "settle onto the set-point; the lab's residual error comes from its sensor and "
                "valve", "claim", src7 + keys))
            continue
        red = (pid[col] - fz[col]) / pid[col] * 100
        others = [f"{p}: {(pick(p, 'PID')[col] - pick(p, 'fuzzy PID')[col]) / pick(p, 'PID')[col] * 100:+.1f} %"
                  for p in t7.plant.unique() if p != main]
        out.append(Row(
            PAPER, "5.4", f"fuzzy PID reduces the {what} on the 20 -> 80 kPa step",
            f"by {claimed_text} %", f"{red:+.1f} % ({pid[col]:.4g} -> {fz[col]:.4g}) on "
            f"{main}" + (f"; {', '.join(others)}" if others else ""), TWIN,
            HOLDS if red >= half else DOES_NOT_HOLD, tol,
            _plant_text(res) + ("; the TV is of the PWM command (% PWM)" if col == "TV_pct_pwm"
                                else ""), "claim", src7 + keys))
    tol = "the printed bound (below 2 %) and below the PID's overshoot"
    if res is None:
        out.append(Row(PAPER, "5.4", "fuzzy PID overshoot below 2 % and below the PID's",
                       f"below {_q('mp_bound')} (PID 6.5 %)", "notebook 07 has not run", TWIN,
                       NOT_RUN, tol, test="claim", sources=src7 + _k("mp_bound")))
    else:
        pid, fz = pick(main, "PID"), pick(main, "fuzzy PID")
        ok = fz.M_p_pct < min(_q("mp_bound").value, pid.M_p_pct)
        out.append(Row(
            PAPER, "5.4", "fuzzy PID overshoot below 2 % and below the PID's",
            f"below {_q('mp_bound')} (PID 6.5 %)", f"{fz.M_p_pct:.2f} % vs PID {pid.M_p_pct:.2f} "
            f"% on {main}", TWIN, HOLDS if ok else DOES_NOT_HOLD, tol,
            _plant_text(res) + "; the twin's PID barely overshoots either, so the suppression "
            "6.5 -> 1.8 % cannot be tested on it", "claim", src7 + _k("mp_bound")))
    if res is None:
        out.append(Row(PAPER, "Table 7", "Table 7's absolute step metrics", "as printed",
                       "notebook 07 has not run", LAB, NOT_RUN, "for scale only", sources=src7))
    else:
        pid, fz = pick(main, "PID"), pick(main, "fuzzy PID")
        fmt_row = (lambda r: f"t_r {r.t_r_s:.2f} s, t_s {r.t_s_s:.2f} s, M_p {r.M_p_pct:.2f} %, "
                   f"e_ss {r.e_ss_kPa:.3f} kPa, ISE {r.ISE_kPa2_s:.0f} kPa^2 s, IAE "
                   f"{r.IAE_kPa_s:.1f} kPa s")
        small = [p for p in t7.plant.unique() if p != main]
        extra = (f"; {small[0]}: PID t_r {pick(small[0], 'PID').t_r_s:.2f} s, fuzzy PID "
                 f"{pick(small[0], 'fuzzy PID').t_r_s:.2f} s" if small else "")
        out.append(Row(
            PAPER, "Table 7", "Table 7's absolute step metrics", "as printed (Table 7)",
            f"{main}: PID {fmt_row(pid)}; fuzzy PID {fmt_row(fz)}{extra}", LAB, LAB,
            "for scale only: the pump's lag, tubing and chamber volume are not in the paper",
            _plant_text(res), "value", src7))
    for sig, label, claim in (("staircase", "the staircase (Fig. 26)",
                               "'the overall inflation speed and signal-following effect have "
                               "been significantly improved'"),
                              ("square", "the square wave (Fig. 27)",
                               "'faster response speed and the ability to quickly approach the "
                               "set value'")):
        tol = ("the mean over the signal's steps of the settling time (staircase) or of the rise "
               "time in both directions (square wave) is shorter with the fuzzy PID")
        if res is None:
            out.append(Row(PAPER, "5.4", f"fuzzy PID against PID on {label}", claim,
                           "notebook 07 has not run", TWIN, NOT_RUN, tol, test="claim"))
            continue
        tb = res.table(sig)
        metric = "t_s_s" if sig == "staircase" else "t_r_s"
        means = tb.groupby("controller")[metric].mean()
        detail = ""
        if sig == "square":
            by = tb.groupby(["controller", "direction"])[metric].mean()
            detail = "; " + ", ".join(f"{c} {d} {v:.2f} s" for (c, d), v in by.items())
        ok = means["fuzzy PID"] < means["PID"]
        out.append(Row(
            PAPER, "5.4", f"fuzzy PID against PID on {label}", claim,
            f"mean {'settling' if sig == 'staircase' else 'rise'} time fuzzy PID "
            f"{means['fuzzy PID']:.2f} s vs PID {means['PID']:.2f} s{detail}", TWIN,
            HOLDS if ok else DOES_NOT_HOLD, tol, _plant_text(res) + "; both controllers as "
            "tuned on the 20 -> 80 kPa step", "claim"))
    return out


def rows(folder: str | Path | None = None, results=None) -> list[Row]:
    """Every seed 002 row: the paper's own numbers, then the twin's."""
    return paper_rows(folder) + pressure_loop_rows(results)
