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
from scipy import integrate, optimize, stats

from softact import metrics
from softact.reproduction import claims
from softact.reproduction.common import Row, decimals, load_results

__all__ = ["rows", "paper_rows", "pressure_loop_rows", "sigma_bound", "fill_volume_ml",
           "tube_pressure_kpa", "scale_factor", "RESULTS"]

SEED = "seed002"
#: The results notebook 07 saves (:func:`softact.reproduction.common.save_results`).
RESULTS = "07_pressure_loop"
_strings = claims.paper_table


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


def fill_volume(t_r: float, accumulator: float, folder: Path | None = None) -> dict:
    """What Table 3's pump fills in the rise time ``t_r`` (:func:`fill_volume_ml`) against what
    the ``accumulator`` (mL) and the twin's chamber need.

    Examples
    --------
    >>> r = fill_volume(0.32, 300.0)
    >>> round(r["volume_ml"], 1), round(r["factor"])
    (18.8, 16)
    """
    from softact.plants.pressure_loop import PressureLoopPlant

    volume = fill_volume_ml(float(t_r), table3=None if folder is None
                            else folder / "seed002_table3.csv")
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


def yeoh_stresses(c10: float, c20: float, stretch: float, strength: float,
                  modulus_100: float) -> dict:
    """Table 1's uniaxial nominal stress (MPa) at ``stretch`` and at stretch 2, and their
    ratios to a data sheet's ``strength`` and 100 % ``modulus_100`` (MPa).

    Examples
    --------
    >>> r = yeoh_stresses(0.1, 0.0, 2.0, 1.0, 0.35)   # 2 C10 (2 - 1 / 4) = 0.35
    >>> round(r["stress_2"], 3), round(r["modulus_ratio"], 3), r["mu"]
    (0.35, 1.0, 0.2)
    """
    from softact.materials.yeoh import yeoh_stress

    c = np.array([float(c10), float(c20)])
    top, two = float(yeoh_stress(float(stretch), c)), float(yeoh_stress(2.0, c))
    return {"stress_max": top, "stress_2": two, "mu": 2 * float(c[0]),
            "strength_ratio": top / strength, "modulus_ratio": two / modulus_100}


def strain_of_stretch(stretch: str, limit: float, wall: float = math.nan) -> dict:
    """The strain ``lambda - 1`` (%) of a printed ``stretch`` and its range over the rounding,
    and the safety factors of a strain ``limit`` and of that strain over a ``wall`` strain.

    Examples
    --------
    >>> r = strain_of_stretch("6.2", 420, 190)
    >>> round(r["strain"]), round(r["lo"]), round(r["safety_limit"], 2), round(r["safety_min"], 2)
    (520, 515, 2.21, 2.21)
    """
    lam, h = float(stretch), _half(str(stretch))
    strain = (lam - 1) * 100
    safety = (limit / wall, strain / wall)
    return {"strain": strain, "lo": (lam - h - 1) * 100, "hi": (lam + h - 1) * 100,
            "lam_lo": lam - h, "lam_hi": lam + h, "safety_limit": safety[0],
            "safety_strain": safety[1], "safety_min": min(safety)}


def tube_strain(c10: float, c20: float, wall: float, at: float, r_in: float, offset: float,
                r_out: float) -> dict:
    """A Yeoh tube with the chamber's radius and its thinnest wall: the hoop strain (%) at
    ``at`` kPa, the pressure a ``wall`` % strain needs, and how many times the ring's strain
    the printed one is (:func:`tube_pressure_kpa`).

    Examples
    --------
    >>> r = tube_strain(0.886, 7.4e-5, 190, 90, 3.5, 5, 10)
    >>> r["wall_mm"], round(r["strain_at"], 1), round(r["p_need"])
    (1.5, 5.5, 615)
    """
    c10, c20, wall = float(c10), float(c20), float(wall)
    wall_mm = float(r_out) - float(offset) - float(r_in)
    outer = float(r_in) + wall_mm

    def pressure(lam):
        return tube_pressure_kpa(lam, c10, c20, float(r_in), outer)

    lam = optimize.brentq(lambda x: pressure(x) - float(at), 1.0 + 1e-9, 1 + wall / 100)
    return {"wall_mm": wall_mm, "strain_at": (lam - 1) * 100, "p_need": pressure(1 + wall / 100),
            "concentration": wall / ((lam - 1) * 100)}


def bending(a60: float, a80: float, length: float, folder: Path | None = None) -> dict:
    """Table 8's simulated single-chamber tips at 60 and 80 kPa, the angles a constant-curvature
    bend of ``length`` mm gives them, and the tip ratio the printed angles imply.

    Examples
    --------
    >>> r = bending(16, 82, 105)
    >>> round(r["tip60"], 2), round(r["angle60"]), round(r["ratio_angles"], 2)
    (17.1, 19, 4.34)
    """
    t8 = _strings("seed002_table8", folder).astype(float)

    def tip(theta):        # lateral tip displacement of a constant-curvature bend, mm
        return float(length) * (1 - np.cos(theta)) / theta if theta else 0.0

    single = {p: float(np.hypot(*t8[(t8.p_A_kPa == p) & (t8.p_B_kPa == 0) & (t8.p_C_kPa == 0)]
                                [["x_sim_mm", "y_sim_mm"]].to_numpy()[0])) for p in (60.0, 80.0)}
    angle = {p: math.degrees(optimize.brentq(lambda th: tip(th) - d, 1e-6, math.pi))
             for p, d in single.items()}
    return {"tip60": single[60.0], "tip80": single[80.0], "angle60": angle[60.0],
            "angle80": angle[80.0], "ratio_table": single[80.0] / single[60.0],
            "ratio_angles": float(tip(math.radians(float(a80))) / tip(math.radians(float(a60))))}


def wall(r: float, d: float, r_out: float) -> dict:
    """The thinnest wall (mm) of a chamber of radius ``r`` at ``d`` from the axis of a
    cylinder of radius ``r_out``.

    >>> wall(3.5, 5, 10)
    {'wall_mm': 1.5}
    """
    return {"wall_mm": float(r_out) - float(d) - float(r)}


def image_scale(pixels: float, r_out: float) -> dict:
    """The outer circumference (mm) and what one pixel of ``pixels`` along it (or along the
    diameter) is in mm.

    >>> {k: round(v, 3) for k, v in image_scale(160, 10).items()}
    {'circumference': 62.832, 'per_pixel': 0.393, 'per_pixel_diameter': 0.125}
    """
    c = 2 * math.pi * float(r_out)
    return {"circumference": c, "per_pixel": c / float(pixels),
            "per_pixel_diameter": 2 * float(r_out) / float(pixels)}


def pressure_top(band: float, top_set: float) -> dict:
    """The highest pressure the loop allows: the top set point plus the band.

    >>> pressure_top(2, 90.0)
    {'top': 92.0}
    """
    return {"top": top_set + float(band)}


# ----------------------------------------------------------------------------- pump and valve
def pump_cubics(folder: Path | None = None) -> dict:
    """Eq. 6's cubics at Table 3's duties against Table 3 (worst miss relative to each
    coefficient's range, and the least-squares cubics), Eq. 7 against Eq. 6, Table 3's R^2.

    Examples
    --------
    >>> r = pump_cubics()
    >>> r["eq7_equal"], r["eq7_size"], round(r["worst"], 2), r["r2_max"]
    (20, 20, 0.71, 1.0)
    """
    t3 = _strings("seed002_table3", folder).astype(float)
    eq6 = _strings("seed002_eq6", folder)
    u = t3.pwm_pct.to_numpy()
    worst, parts = 0.0, []
    for name, col in (("a4", "a4_kPa_per_Lpm4"), ("a3", "a3_kPa_per_Lpm3"),
                      ("a2", "a2_kPa_per_Lpm2"), ("a1", "a1_kPa_per_Lpm"), ("a0", "a0_kPa")):
        b = eq6[eq6.coefficient == name].sort_values("power_of_U", ascending=False)
        table = t3[col].to_numpy()
        miss = np.abs(np.polyval(b.value.astype(float).to_numpy(), u) - table).max()
        worst = max(worst, float(miss / np.abs(table).max()))
        parts.append(f"{name}: Eq. 6 misses Table 3 by up to {miss:.0f} (Table 3 range "
                     f"{table.min():g} to {table.max():g}); least squares gives b3..b0 = "
                     + ", ".join(f"{v:.4g}" for v in np.polyfit(u, table, 3)))
    eq7 = eq6.eq7_printed.str.replace(" ", "", regex=False).astype(float).to_numpy()
    same = np.isclose(eq7, np.abs(eq6.value.astype(float).to_numpy()))
    return {"worst": worst, "parts": "; ".join(parts), "eq7_equal": int(same.sum()),
            "eq7_size": int(same.size), "r2_min": float(t3.r2.min()),
            "r2_max": float(t3.r2.max())}


def valve_flows() -> dict:
    """The twin's valve (Eq. 8, leading coefficient negative) at 20, 50 and 80 kPa, as text.

    >>> valve_flows()["flows"].split(", ")[0]
    '4.50 L/min at 20 kPa'
    """
    from softact.plants.pressure_loop import SolenoidValve

    v = SolenoidValve()
    return {"flows": ", ".join(f"{v.flow(p):.2f} L/min at {p:g} kPa" for p in (20.0, 50.0, 80.0))}


def rule_tables(folder: Path | None = None) -> dict:
    """Tables 4-6 as the set centres of their labels (NB ... PB = -1 ... 1): the changes in the
    rows of large ``|e|`` (NB, PB) and in the columns of steep slope (ec = NB, PB), and how many
    cells are antisymmetric, dK(-e, -ec) = -dK(e, ec).

    Examples
    --------
    >>> r = rule_tables()
    >>> r["rules"], r["kp_nb"], r["kp_large_min"], r["ki_large_added"]
    (75, '4 raised, 0 lowered', -1.0, 4)
    """
    from softact.control.fuzzy import FIVE_TERMS, term_centres

    centre = dict(zip(FIVE_TERMS, term_centres(len(FIVE_TERMS))))
    kp, ki, kd = (np.array([[centre[t.loc[e, f"ec_{c}"].strip()] for c in FIVE_TERMS]
                            for e in FIVE_TERMS])
                  for t in (_strings(f"seed002_table{n}", folder).set_index("e")
                            for n in (4, 5, 6)))

    def signs(cells):
        return f"{int((cells > 0).sum())} raised, {int((cells < 0).sum())} lowered"

    def anti(t):
        return int((t == -t[::-1, ::-1]).sum())

    steep, flat = kd[:, [0, 4]], kd[:, [1, 2, 3]]
    return {"rules": kp.size + ki.size + kd.size, "kp_nb": signs(kp[0]), "kp_pb": signs(kp[4]),
            "kp_large_min": float(kp[[0, 4]].min()), "kp_anti": anti(kp), "ki_anti": anti(ki),
            "ki_large_added": int((ki[[0, 4]] > 0).sum()), "kd_steep": signs(steep.ravel()),
            "kd_steep_min": float(steep.min()), "kd_steep_mean": float(steep.mean()),
            "kd_flat_mean": float(flat.mean()), "kd_steep_lowered": int((steep < 0).sum())}


def paper_rows(folder: str | Path | None = None) -> list[Row]:
    """Seed 002's numbers recomputed from its own tables and text (``folder``: the tables,
    default ``data/paper/``): the claims table's ``paper`` rows."""
    return claims.build(SEED, "paper", folder)


def shut_off(folder: Path | None = None) -> dict:
    """Table 3's shut-off pressures P(Q = 0) = a0 (kPa): the highest and its duty, and those at
    60 % and 80 % PWM.

    >>> shut_off()
    {'top': 187.24, 'top_pwm': 100.0, 'at_60': 184.06, 'at_80': 160.61}
    """
    t3 = _strings("seed002_table3", folder).astype(float).set_index("pwm_pct").a0_kPa
    return {"top": float(t3.max()), "top_pwm": float(t3.idxmax()), "at_60": float(t3[60.0]),
            "at_80": float(t3[80.0])}


def pump_flow(rated: float, table3: Path | None = None) -> dict:
    """Table 3's pump at full PWM (:class:`~softact.plants.pressure_loop.MicroPump`): its flow
    (L/min) at 0, 20 and 60 kPa and the back pressure (kPa) at which it falls to ``rated``.

    >>> r = pump_flow(1.5)
    >>> round(r["free"], 2), round(r["at_20"], 2), round(r["at_rated"])
    (3.06, 2.43, 60)
    """
    from softact.plants.pressure_loop import MicroPump

    pump = MicroPump.seed002(table3)
    at = optimize.brentq(lambda p: pump.flow(p, 100.0) - float(rated), 0.0, 150.0)
    return {"free": pump.flow(0.0, 100.0), "at_20": pump.flow(20.0, 100.0),
            "at_60": pump.flow(60.0, 100.0), "at_rated": at}


def normal_iqr(folder: Path | None = None) -> dict:
    """The inter-quartile range (mm) of normal errors with each of Table 9's sigma,
    ``2 x 0.6745 sigma``, as text, with the largest and how many exceed 0.6 mm.

    >>> r = normal_iqr()
    >>> r["iqrs"], round(r["iqr_max"], 3), r["over"]
    ('0.47, 0.61, 0.78, 0.97', 0.971, 3)
    """
    sigma = _strings("seed002_table9", folder).sigma_tip_mm.astype(float).to_numpy()
    iqr = 2 * stats.norm.ppf(0.75) * sigma
    return {"iqrs": ", ".join(f"{v:.2f}" for v in iqr), "iqr_max": float(iqr.max()),
            "sigmas": ", ".join(f"{v:g}" for v in sigma), "over": int((iqr > 0.6).sum())}


def chamber_tips(folder: Path | None = None) -> dict:
    """Table 8's single-chamber tips (measured): direction (degrees) and distance (mm) of
    chambers A, B and C at each pressure, and the largest departure of their spacing from
    120° (over all pressures, and over 70-90 kPa).

    Examples
    --------
    >>> r = chamber_tips()
    >>> r["a60"], round(r["b60"], 1), round(r["worst"], 1)
    ('0.4, -139.5, 126.0', -139.5, 25.5)
    """
    t8 = _strings("seed002_table8", folder).astype(float)
    p = t8[["p_A_kPa", "p_B_kPa", "p_C_kPa"]].to_numpy()
    single = (p > 0).sum(axis=1) == 1
    tips = {}
    for pressure in sorted(set(p[single].max(axis=1))):
        rows = [t8[single & (p[:, k] == pressure)].iloc[0] for k in range(3)]
        tips[pressure] = [(math.degrees(math.atan2(r.y_exp_mm, r.x_exp_mm)),
                           math.hypot(r.x_exp_mm, r.y_exp_mm)) for r in rows]

    def departure(angles):
        gaps = np.diff(sorted(angles) + [min(angles) + 360.0])
        return float(np.abs(gaps - 120.0).max())

    worst = {k: departure([a for a, _ in v]) for k, v in tips.items()}
    (a, ra), (b, rb), (c, rc) = tips[60.0]
    high = [v for k, v in tips.items() if k > 60.0]
    spread = sorted(abs(x[0] - v[0][0]) for v in high for x in v[1:])
    return {"a60": ", ".join(f"{x:.1f}" for x in (a, b, c)),
            "r60": ", ".join(f"{x:.2f}" for x in (ra, rb, rc)), "b60": b, "ra60": ra,
            "rb60": rb, "rc60": rc, "worst": max(worst.values()),
            "worst_high": max(worst[k] for k in worst if k > 60.0),
            "spread": f"{spread[0]:.0f}-{spread[-1]:.0f}"}


# ----------------------------------------------------------------------------- twin (notebook 07)
def _loop(results) -> dict:
    """The twin's plant volumes and a picker of Table 7's twin rows by plant and controller."""
    t7, p = results.table("table7"), results.get("plant", {})

    def pick(plant, ctrl):
        return t7[(t7.plant == plant) & (t7.controller == ctrl)].iloc[0]

    return {"main": results["main_plant"], "plants": list(t7.plant.unique()), "pick": pick,
            "accumulator_ml": p.get("accumulator_ml", 300), "chamber_ml": p.get("chamber_ml", 4.04)}


def loop_step(column: str, results=None) -> dict | None:
    """PID and fuzzy PID on the twin's 20 -> 80 kPa step (notebook 07's ``table7``): the value
    in ``column`` on the main plant, the reduction on the others as text, the plant's volumes.

    Examples
    --------
    >>> import pandas as pd
    >>> from softact.reproduction.common import Results
    >>> t7 = pd.DataFrame({"plant": ["a", "a", "b", "b"], "controller": ["PID", "fuzzy PID"] * 2,
    ...                    "M_p_pct": [4.0, 1.0, 2.0, 1.5]})
    >>> r = loop_step("M_p_pct", Results("07", {"main_plant": "a"}, {"table7": t7}, None))
    >>> r["pid"], r["fuzzy"], r["others"]
    (4.0, 1.0, '; b: +25.0 %')
    """
    if results is None:
        return None
    loop = _loop(results)
    pick = loop.pop("pick")

    def red(plant):
        return (1 - pick(plant, "fuzzy PID")[column] / pick(plant, "PID")[column]) * 100

    others = [f"{p}: {red(p):+.1f} %" for p in loop["plants"] if p != loop["main"]]
    return loop | {"pid": float(pick(loop["main"], "PID")[column]),
                   "fuzzy": float(pick(loop["main"], "fuzzy PID")[column]),
                   "others": "".join(f"; {o}" for o in others[:1]) + "".join(
                       f", {o}" for o in others[1:])}


def loop_metrics(results=None) -> dict | None:
    """The twin's absolute step metrics, PID and fuzzy PID on the main plant, as text (and the
    rise times on the first other plant)."""
    if results is None:
        return None
    loop = _loop(results)
    pick, main = loop.pop("pick"), loop["main"]

    def text(r):
        return (f"t_r {r.t_r_s:.2f} s, t_s {r.t_s_s:.2f} s, M_p {r.M_p_pct:.2f} %, e_ss "
                f"{r.e_ss_kPa:.3f} kPa, ISE {r.ISE_kPa2_s:.0f} kPa^2 s, IAE {r.IAE_kPa_s:.1f} kPa s")

    small = [p for p in loop["plants"] if p != main]
    extra = (f"; {small[0]}: PID t_r {pick(small[0], 'PID').t_r_s:.2f} s, fuzzy PID "
             f"{pick(small[0], 'fuzzy PID').t_r_s:.2f} s" if small else "")
    return loop | {"pid_text": text(pick(main, "PID")),
                   "fuzzy_text": text(pick(main, "fuzzy PID")), "extra": extra}


def loop_signal(signal: str, metric: str, results=None) -> dict | None:
    """Mean ``metric`` of PID and fuzzy PID over the steps of the twin's ``signal``
    (``staircase`` or ``square``; for the square wave also by direction, as text)."""
    if results is None:
        return None
    loop = _loop(results)
    loop.pop("pick")
    tb = results.table(signal)
    means = tb.groupby("controller")[metric].mean()
    detail = ""
    if "direction" in tb:
        by = tb.groupby(["controller", "direction"])[metric].mean()
        detail = "; " + ", ".join(f"{c} {d} {v:.2f} s" for (c, d), v in by.items())
    return loop | {"fuzzy": float(means["fuzzy PID"]), "pid": float(means["PID"]),
                   "detail": detail}


def pressure_loop_rows(results=None) -> list[Row]:
    """Table 7's and 5.4's claims on the pressure-loop twin (notebook 07's saved results,
    :data:`RESULTS`, unless ``results`` is given): the claims table's ``pressure_loop`` rows."""
    return claims.build(SEED, "pressure_loop", results=results if results is not None
                        else load_results(RESULTS))


def rows(folder: str | Path | None = None, results=None) -> list[Row]:
    """Every seed 002 row, in the claims table's order (notebook 07's saved results unless
    ``results`` is given)."""
    return claims.build(SEED, None, folder, results=results if results is not None
                        else load_results(RESULTS))
