"""Seed 002 (pump/valve pressure loop): set-point signals, the loop, the tuning of its controllers.

The loop (:func:`run_pressure_loop`) runs on :class:`softact.plants.pressure_loop.PressureLoopPlant`;
Fig. 26's staircase is :func:`step_signal`, Fig. 27's square wave :func:`square_signal`;
:func:`tune_pressure_loop` tunes both controllers alike, as seed 002 says it did. For the
reproduction rows: studies of the paper's own tables, a Yeoh tube of the chamber's wall, and
notebook 07's saved runs.

>>> import numpy as np
>>> from softact.plants.pressure_loop import PressureLoopPlant
>>> target = square_signal(np.arange(3000) * 1e-3, 20.0, 30.0, 10.0)
>>> res = run_pressure_loop(PressureLoopPlant.seed002(), incremental_pid(20.0, 30.0, 0.0), target,
...                         p0_kpa=20.0)
>>> round(float(res.p_chamber_kpa[-1]))
20
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from itertools import product

import numpy as np
import pandas as pd
from scipy import optimize, stats
from tqdm import tqdm

from softact import metrics, paper
from softact.control.fuzzy import FIVE_TERMS, FuzzyPID, FuzzySurface, term_centres
from softact.control.pid import PID, Controller
from softact.materials.yeoh import tube_pressure_kpa, yeoh_stress
from softact.plants.pressure_loop import (MicroPump, PressureLoopPlant, PressureLoopSim,
                                          SolenoidValve)
from softact.protocols.trials import sampled_loop

__all__ = ["SEED002_ALPHA", "seed002_rules", "LoopResult", "run_pressure_loop", "step_signal",
           "square_signal", "grid_tune", "TuneResult", "scale_factor", "pose_error_range",
           "table8_scaling", "sigma_interval_range", "table9_sigmas", "step_integrals",
           "fill_volume_ml", "fill_volume", "pump_flow", "shut_off", "pump_cubics", "valve_flows",
           "yeoh_stresses", "tube_strain", "bending", "rule_tables", "normal_iqr", "chamber_tips",
           "loop_step", "loop_metrics", "loop_signal", "TABLE7_COLUMNS", "run_step",
           "incremental_pid", "tune_pressure_loop", "table7_runs", "signal_runs", "staircase_table",
           "square_table", "relative_gains", "at_limits", "saved_tables"]

#: Seed 002's scaling factors (alpha_p, alpha_i, alpha_d) of Eq. 17.
SEED002_ALPHA = (0.12, 0.08, 0.15)


def seed002_rules() -> dict[str, tuple[tuple[str, ...], ...]]:
    """Seed 002 Tables 4-6 as rule tables ``dkp, dki, dkd``: rows e = NB..PB, columns ec = NB..PB.

    >>> r = seed002_rules()
    >>> r["dkp"][0], r["dkd"][0][0]          # e = NB: raise K_p; the K_d table's corner
    (('PB', 'PB', 'PS', 'PS', 'ZO'), 'PS')
    """
    rules = {}
    for n, name in zip((4, 5, 6), ("dkp", "dki", "dkd")):
        table = f"seed002_table{n}"
        frame = paper.table(table)
        cols = [f"ec_{t}" for t in FIVE_TERMS]
        if "e" not in frame or frame["e"].tolist() != list(FIVE_TERMS) or not set(cols) <= set(frame):
            raise ValueError(f"{table}: expected a column e = {list(FIVE_TERMS)} and columns {cols}")
        rules[name] = tuple(tuple(str(v) for v in row) for row in frame[cols].to_numpy())
    return rules


@dataclass(frozen=True)
class LoopResult:
    """A closed-loop run: samples ``k`` at ``t_s[k]``; ``u[k]`` is held over ``[t_k, t_k+1)``."""

    t_s: np.ndarray
    target_kpa: np.ndarray
    p_meas_kpa: np.ndarray
    p_chamber_kpa: np.ndarray
    p_acc_kpa: np.ndarray
    u_pct: np.ndarray
    gains: np.ndarray | None = None

    def to_frame(self) -> pd.DataFrame:
        """Columns ``t_s, target_kPa, p_meas_kPa, p_chamber_kPa, p_acc_kPa, u_pct`` (+ gains)."""
        frame = pd.DataFrame({"t_s": self.t_s, "target_kPa": self.target_kpa,
                              "p_meas_kPa": self.p_meas_kpa, "p_chamber_kPa": self.p_chamber_kpa,
                              "p_acc_kPa": self.p_acc_kpa, "u_pct": self.u_pct})
        if self.gains is not None:
            frame["kp"], frame["ki"], frame["kd"] = self.gains.T
        return frame


def run_pressure_loop(plant: PressureLoopPlant, controller: Controller, target_kpa,
                      dt: float = 1e-3, p0_kpa: float = 0.0,
                      seed: int | np.random.Generator | None = None, record_gains: bool = False,
                      reset: bool = True, progress: bool = False) -> LoopResult:
    """Seed 002's sampled loop: measure, command (clipped to +-100 %), hold ``u`` for ``dt``,
    integrate the plant (:class:`~softact.plants.pressure_loop.PressureLoopSim`).

    ``seed``: the sensor noise's generator (needed when ``plant.noise_kpa`` > 0); ``record_gains``
    records ``controller.gains`` every sample.
    """
    target = np.asarray(target_kpa, dtype=float)
    if target.ndim != 1 or target.size == 0 or not np.all(np.isfinite(target)):
        raise ValueError("target_kpa must be a non-empty 1-D array of finite values")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be finite and > 0, got {dt!r}")
    if plant.noise_kpa > 0 and seed is None:
        raise ValueError("plant.noise_kpa > 0 needs a seed (or numpy Generator)")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    n = target.size
    noise = rng.normal(0.0, plant.noise_kpa, n) if plant.noise_kpa > 0 else None
    if reset:
        controller.reset()
    sim = PressureLoopSim(plant, dt, p0_kpa, noise)
    targets, command = target.tolist(), controller.command
    ys, pcs, pas, us, gains = [], [], [], [], []

    def decide(k: int, y: float) -> float:
        u = command(targets[k], y, dt)
        u = -100.0 if u < -100.0 else (100.0 if u > 100.0 else u)
        ys.append(y)
        pcs.append(sim.p_chamber_kpa)
        pas.append(sim.p_acc_kpa)
        us.append(u)
        if record_gains:
            g = controller.gains
            gains.append((g.kp, g.ki, g.kd))
        return u

    sampled_loop(sim, decide, n, progress=progress)
    return LoopResult(np.arange(n) * dt, target, np.array(ys), np.array(pcs), np.array(pas),
                      np.array(us), np.array(gains) if record_gains else None)


def step_signal(t_s, start_kpa: float = 10.0, step_kpa: float = 10.0, period_s: float = 5.0,
                stop_kpa: float = 90.0) -> np.ndarray:
    """Staircase set-point: ``start`` then ``+step`` every ``period`` up to ``stop`` (seed 002 Fig. 26).

    >>> step_signal([0, 4.9, 5.0, 12.0, 99.0]).tolist()
    [10.0, 10.0, 20.0, 30.0, 90.0]
    """
    t = np.asarray(t_s, dtype=float)
    return np.minimum(start_kpa + step_kpa * np.floor(t / period_s), stop_kpa)


def square_signal(t_s, low_kpa: float = 20.0, high_kpa: float = 80.0,
                  half_period_s: float = 10.0) -> np.ndarray:
    """Square wave: ``low`` for ``half_period``, then ``high``, ... (seed 002 Fig. 27).

    >>> square_signal([0, 9.99, 10.0, 25.0]).tolist()
    [20.0, 20.0, 80.0, 20.0]
    """
    t = np.asarray(t_s, dtype=float)
    return np.where(np.floor(t / half_period_s) % 2 == 0, low_kpa, high_kpa)


@dataclass(frozen=True)
class TuneResult:
    """Best parameters of :func:`grid_tune`, their cost, and every evaluated point."""

    params: dict
    cost: float
    table: pd.DataFrame


def grid_tune(make_controller: Callable[..., Controller], grid: Mapping[str, Iterable[float]],
              run: Callable[[Controller], float], progress: bool = False) -> TuneResult:
    """Exhaustive search: ``cost = run(make_controller(**params))`` over the product grid;
    non-finite costs are failures, ties keep the first point.

    >>> r = grid_tune(lambda a, b: (a, b), {"a": [1, 2], "b": [0, 3]}, lambda c: (c[0] - 2) ** 2 + c[1])
    >>> r.params, r.cost
    ({'a': 2, 'b': 0}, 0)
    """
    names = list(grid)
    values = [list(grid[k]) for k in names]
    if not names or any(len(v) == 0 for v in values):
        raise ValueError("grid needs at least one parameter with at least one value")
    rows, best, best_cost = [], None, math.inf
    combos = list(product(*values))
    for combo in tqdm(combos, disable=not progress, desc="tune"):
        params = dict(zip(names, combo))
        cost = run(make_controller(**params))
        rows.append(params | {"cost": cost})
        if math.isfinite(cost) and cost < best_cost:
            best, best_cost = params, cost
    if best is None:
        raise RuntimeError("every grid point failed (non-finite cost)")
    return TuneResult(best, best_cost, pd.DataFrame(rows))


# ----------------------------------------------------------------------------- notebook 07's tuning
#: Table 7's columns as notebook 07 prints them and as it saves them.
TABLE7_COLUMNS = {"t_r (s)": "t_r_s", "t_s (s)": "t_s_s", "M_p (%)": "M_p_pct",
                  "ISE (kPa2 s)": "ISE_kPa2_s", "IAE (kPa s)": "IAE_kPa_s", "TV (%PWM)": "TV_pct_pwm"}
_CONTROLLERS = ("PID", "fuzzy PID")


def run_step(plant: PressureLoopPlant, controller: Controller, *, dt: float = 1e-3,
             pre_s: float = 3.0, window_s: float = 10.0) -> tuple[LoopResult, metrics.StepMetrics]:
    """Table 7's step (20 kPa for ``pre_s``, then 80 kPa for ``window_s``): the run and its metrics."""
    n_pre, n_win = int(round(pre_s / dt)), int(round(window_s / dt))
    target = np.r_[np.full(n_pre, 20.0), np.full(n_win + 1, 80.0)]
    res = run_pressure_loop(plant, controller, target, dt=dt, p0_kpa=20.0, record_gains=True)
    return res, metrics.step_metrics(res.t_s, res.p_meas_kpa, 80.0, t_step=pre_s, u=res.u_pct)


def incremental_pid(kp: float, ki: float, kd: float) -> PID:
    """Seed 002's incremental PID (Eq. 13), its command limited to +-100 %PWM."""
    return PID(kp, ki, kd, form="incremental", u_min=-100.0, u_max=100.0)


def tune_pressure_loop(plant: PressureLoopPlant, pid_grid: Mapping, fuzzy_grid: Mapping, *,
                       alpha=SEED002_ALPHA, update: str = "recursive", k_bounds=(0.2, 5.0),
                       dt: float = 1e-3, pre_s: float = 3.0, window_s: float = 10.0) -> dict:
    """Both controllers tuned alike on the IAE of :func:`run_step`: the PID's gains over
    ``pid_grid``, then the fuzzy PID (Tables 4-6, Eq. 17) on those base gains over ``fuzzy_grid``.

    Returns ``{"PID", "fuzzy PID", "pid_params", "fuzzy_params", "costs"}``.
    """
    surface = FuzzySurface(seed002_rules())

    def cost(controller):
        return run_step(plant, controller, dt=dt, pre_s=pre_s, window_s=window_s)[1].iae

    pid_fit = grid_tune(incremental_pid, pid_grid, cost)
    g = pid_fit.params

    def make_fuzzy(e_scale, de_scale):
        return FuzzyPID(g["kp"], g["ki"], g["kd"], surface=surface, alpha=alpha, e_scale=e_scale,
                        de_scale=de_scale, update=update, k_bounds=tuple(k_bounds), dt=dt,
                        u_min=-100.0, u_max=100.0)

    fuzzy_fit = grid_tune(make_fuzzy, fuzzy_grid, cost)
    return {"PID": incremental_pid(**g), "fuzzy PID": make_fuzzy(**fuzzy_fit.params),
            "pid_params": g, "fuzzy_params": fuzzy_fit.params,
            "costs": (pid_fit.cost, fuzzy_fit.cost)}


def table7_runs(plants: Mapping, tuned: Mapping, **step) -> tuple[pd.DataFrame, dict]:
    """Table 7 on the twin: both tuned controllers for every plant, and the runs by (plant, controller)."""
    rows, runs = [], {}
    for name, t in tuned.items():
        for ctrl in _CONTROLLERS:
            res, m = run_step(plants[name], t[ctrl], **step)
            runs[(name, ctrl)] = res
            rows.append({"plant": name, "controller": ctrl, "t_r (s)": m.rise_time_s,
                         "t_s (s)": m.settling_time_s, "M_p (%)": m.overshoot_pct,
                         "e_ss (kPa)": m.steady_state_error, "ISE (kPa2 s)": m.ise,
                         "IAE (kPa s)": m.iae, "TV (%PWM)": m.total_variation})
    return pd.DataFrame(rows), runs


def signal_runs(plant: PressureLoopPlant, tuned: Mapping, target, *, dt: float = 1e-3,
                p0_kpa: float = 0.0) -> dict:
    """Both tuned controllers on one set-point signal (gains recorded), by controller."""
    return {ctrl: run_pressure_loop(plant, tuned[ctrl], target, dt=dt, p0_kpa=p0_kpa,
                                    record_gains=True) for ctrl in _CONTROLLERS}


def _edge(res: LoopResult, seg, dt: float, u=None):
    """Step metrics of one plateau ``seg`` of the set point (its last sample left out)."""
    return metrics.step_metrics(res.t_s, res.p_meas_kpa, seg.value, t_step=seg.t_start_s,
                                t_end=seg.t_stop_s - dt, y0=seg.previous, u=u)


def staircase_table(t_s, target, runs: Mapping, dt: float = 1e-3) -> pd.DataFrame:
    """Settling time, overshoot and IAE of every step of the staircase (Fig. 26) but the first."""
    rows = []
    for seg in metrics.plateaus(t_s, target)[1:]:
        for ctrl, res in runs.items():
            m = _edge(res, seg, dt, u=res.u_pct)
            rows.append({"step (kPa)": f"{seg.previous:.0f}->{seg.value:.0f}", "controller": ctrl,
                         "t_s (s)": m.settling_time_s, "M_p (%)": m.overshoot_pct,
                         "IAE (kPa s)": m.iae})
    return pd.DataFrame(rows)


def square_table(t_s, target, runs: Mapping, dt: float = 1e-3) -> pd.DataFrame:
    """Rise time and overshoot of every edge of the square wave (Fig. 27) but the first."""
    rows = []
    edges = metrics.plateaus(t_s, target)[1:]
    for ctrl, res in runs.items():
        for seg in edges:
            m = _edge(res, seg, dt)
            rows.append({"controller": ctrl,
                         "direction": "inflation" if seg.value > seg.previous else "deflation",
                         "t_r_s": m.rise_time_s, "M_p_pct": m.overshoot_pct})
    return pd.DataFrame(rows)


def relative_gains(res: LoopResult, controller) -> dict:
    """The fuzzy PID's recorded gains over its base gains (``K / K0``) by name; zero bases left out."""
    base = controller.base
    return {name: res.gains[:, k] / b
            for k, (name, b) in enumerate(zip(("Kp", "Ki", "Kd"), (base.kp, base.ki, base.kd)))
            if b != 0}


def at_limits(series, bounds, near: float = 1.1) -> tuple[float, float]:
    """Shares of the samples on a clipping limit of ``bounds`` and within a factor ``near`` of one."""
    lo, hi = bounds
    on = np.isclose(series, lo, rtol=1e-9) | np.isclose(series, hi, rtol=1e-9)
    close = (series <= lo * near) | (series >= hi / near)
    return float(np.mean(on)), float(np.mean(close))


def saved_tables(table7: pd.DataFrame, staircase: pd.DataFrame, square: pd.DataFrame) -> dict:
    """Notebook 07's tables with the column names :func:`loop_step` and the others read."""
    t7 = table7.rename(columns=TABLE7_COLUMNS)
    t7 = t7.assign(e_ss_kPa=t7["e_ss (kPa)"].abs()).drop(columns="e_ss (kPa)")
    return {"table7": t7, "staircase": staircase.rename(columns={
        "step (kPa)": "step_kPa", "t_s (s)": "t_s_s", "M_p (%)": "M_p_pct", "IAE (kPa s)": "IAE_kPa_s"}),
        "square": square}


# ----------------------------------------------------------------------------- Table 8 and Table 9
def scale_factor(folder: Path | None = None, min_mm: float = 1.0) -> tuple[float, float, int]:
    """Mean and standard deviation of simulated / experimental over Table 8's coordinates of
    at least ``min_mm`` (the smaller are dominated by their rounding), and their count.

    >>> k, sd, n = scale_factor()
    >>> round(k, 4), round(sd, 4), n
    (1.0306, 0.0009, 40)
    """
    t8 = paper.strings("seed002_table8", folder)
    pairs = np.concatenate([t8[["x_exp_mm", "x_sim_mm"]].astype(float).to_numpy(),
                            t8[["y_exp_mm", "y_sim_mm"]].astype(float).to_numpy()])
    sel = np.abs(pairs[:, 0]) >= min_mm
    ratio = pairs[sel, 1] / pairs[sel, 0]
    return float(ratio.mean()), float(ratio.std(ddof=1)), int(sel.sum())


def pose_error_range(x_exp: float, y_exp: float, x_sim: float, y_sim: float, printed: str,
                     resolution_mm: float = 0.01) -> dict:
    """Eq. 18's error E (%) of one Table 8 row, and its range over the coordinates' rounding.

    >>> r = pose_error_range(-11.41, -9.74, -11.8, -10.05, "4.12")
    >>> round(r["e"], 3), r["e_decimals"]          # |(0.39, 0.31)| / |(11.41, 9.74)|
    (3.321, 2)
    """
    values = np.array([x_exp, y_exp, x_sim, y_sim], dtype=float)
    corners = np.array(np.meshgrid(*[[-1, 1]] * 4, indexing="ij")).reshape(4, -1).T
    box = metrics.pose_error(*(values + corners * resolution_mm / 2).T)
    return {"e": float(metrics.pose_error(*values)), "lo": float(box.min()),
            "hi": float(box.max()), "e_decimals": paper.decimals(str(printed))}


def table8_scaling(folder: Path | None = None) -> dict:
    """Table 8's E recomputed and printed (range, mean), and the tips' scale (:func:`scale_factor`).

    >>> r = table8_scaling()
    >>> r["rows"], round(r["e_mean"], 3), round(r["e_mean_printed"], 3)
    (24, 3.056, 3.27)
    """
    t8 = paper.strings("seed002_table8", folder)
    e = metrics.pose_error(*t8[["x_exp_mm", "y_exp_mm", "x_sim_mm", "y_sim_mm"]].astype(
        float).to_numpy().T)
    printed = t8.E_pct.astype(float)
    ratio, sd, n = scale_factor(folder)
    return {"rows": len(t8), "e_min": float(e.min()), "e_max": float(e.max()),
            "e_mean": float(e.mean()), "e_min_printed": float(printed.min()),
            "e_max_printed": float(printed.max()), "e_mean_printed": float(printed.mean()),
            "ratio": ratio, "sd": sd, "n": n, "e_scaled": abs(ratio - 1) * 100}


def sigma_interval_range(sigma: str, n: float, level: float, end: int) -> dict:
    """The ``end`` (0 lower, 1 upper) of 6.3's chi-square interval of ``sigma`` from ``n``
    cycles at ``level`` %, and its range over sigma's printed rounding.

    >>> r = sigma_interval_range("0.45", 30, 95, 1)
    >>> round(r["value"], 4), round(r["lo"], 4), r["dof"]
    (0.6049, 0.5982, 29)
    """
    s, h = float(sigma), paper.half_unit(sigma)
    n, level = int(n), float(level) / 100
    rng = metrics.sigma_interval(np.array([s - h, s + h]), n, level)[end]
    return {"value": float(metrics.sigma_interval(s, n, level)[end]), "lo": float(rng[0]),
            "hi": float(rng[1]), "dof": n - 1}


def table9_sigmas(folder: Path | None = None) -> dict:
    """Table 9's largest sigma (mm) and what 6.3's +-3 sigma band covers for normal errors.

    >>> r = table9_sigmas()
    >>> r["sigma_max"], round(r["cover"], 2), round(r["worst"], 2)
    (0.72, 99.73, 2.16)
    """
    sigma_max = float(paper.strings("seed002_table9", folder).sigma_tip_mm.astype(float).max())
    return {"sigma_max": sigma_max, "cover": float(2 * stats.norm.cdf(3) - 1) * 100,
            "worst": 3 * sigma_max}


# ----------------------------------------------------------------------------- Table 7 and the pump
def step_integrals(t_r: float, ise: float, iae: float, step: float, level: float) -> dict:
    """What a step's rise time and ISE imply: the rise's own ISE (error >= 10 % of the step
    for ``t_r``), the largest IAE over ``level`` s (IAE^2 <= T ISE), the shortest window for both.

    >>> r = step_integrals(0.32, 4.21, 18.9, 60.0, 10.0)   # (6 kPa)^2 0.32 s; sqrt(10 x 4.21)
    >>> round(r["ise_min"], 2), round(r["iae_max"], 2), round(r["window"], 1)
    (11.52, 6.49, 84.8)
    """
    return {"ise_min": (0.1 * step) ** 2 * t_r, "iae_max": math.sqrt(level * ise),
            "window": iae ** 2 / ise}


def fill_volume_ml(t_s: float, p_from_kpa: float = 26.0, p_to_kpa: float = 74.0,
                   table3: Path | None = None) -> float:
    """Largest volume (mL) the pump of Table 3 at full PWM can raise from ``p_from`` to ``p_to``
    (gauge kPa) in ``t_s`` seconds, isothermal: ``dt = V dp / (p_atm Q(p))``."""
    pump = MicroPump.seed002(table3)
    p = np.linspace(p_from_kpa, p_to_kpa, 481)
    q = np.array([pump.flow(v, 100.0) for v in p]) * 1000.0 / 60.0   # mL/s of free air
    seconds_per_ml = np.trapezoid(1.0 / (101.325 * q), p)
    return float(t_s / seconds_per_ml)


def fill_volume(t_r: float, accumulator: float, folder: Path | None = None) -> dict:
    """What Table 3's pump fills in ``t_r`` against the ``accumulator`` (mL) plus the twin's chamber.

    >>> r = fill_volume(0.32, 300.0)
    >>> round(r["volume_ml"], 1), round(r["factor"])
    (18.8, 16)
    """
    volume = fill_volume_ml(float(t_r), table3=None if folder is None
                            else folder / "seed002_table3.csv")
    needed = float(accumulator) + PressureLoopPlant.seed002().chamber_ml
    return {"volume_ml": volume, "needed_ml": needed, "factor": needed / volume}


def pump_flow(rated: float, table3: Path | None = None) -> dict:
    """Table 3's pump at full PWM: flow (L/min) at 0, 20 and 60 kPa, the pressure giving ``rated``.

    >>> r = pump_flow(1.5)
    >>> round(r["free"], 2), round(r["at_20"], 2), round(r["at_rated"])
    (3.06, 2.43, 60)
    """
    pump = MicroPump.seed002(table3)
    at = optimize.brentq(lambda p: pump.flow(p, 100.0) - float(rated), 0.0, 150.0)
    return {"free": pump.flow(0.0, 100.0), "at_20": pump.flow(20.0, 100.0),
            "at_60": pump.flow(60.0, 100.0), "at_rated": at}


def shut_off(folder: Path | None = None) -> dict:
    """Table 3's shut-off pressures a0 (kPa): the highest and its duty, those at 60 % and 80 % PWM.

    >>> shut_off()
    {'top': 187.24, 'top_pwm': 100.0, 'at_60': 184.06, 'at_80': 160.61}
    """
    t3 = paper.strings("seed002_table3", folder).astype(float).set_index("pwm_pct").a0_kPa
    return {"top": float(t3.max()), "top_pwm": float(t3.idxmax()), "at_60": float(t3[60.0]),
            "at_80": float(t3[80.0])}


def pump_cubics(folder: Path | None = None) -> dict:
    """Eq. 6's cubics against Table 3 (worst miss relative to each coefficient's range, and the
    least-squares cubics), Eq. 7 against Eq. 6, Table 3's R^2.

    >>> r = pump_cubics()
    >>> r["eq7_equal"], r["eq7_size"], round(r["worst"], 2), r["r2_max"]
    (20, 20, 0.71, 1.0)
    """
    t3 = paper.strings("seed002_table3", folder).astype(float)
    eq6 = paper.strings("seed002_eq6", folder)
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
    v = SolenoidValve()
    return {"flows": ", ".join(f"{v.flow(p):.2f} L/min at {p:g} kPa" for p in (20.0, 50.0, 80.0))}


# ----------------------------------------------------------------------------- materials, geometry
def yeoh_stresses(c10: float, c20: float, stretch: float, strength: float,
                  modulus_100: float) -> dict:
    """Table 1's uniaxial stress (MPa) at ``stretch`` and at 2, against ``strength`` and ``modulus_100``.

    >>> r = yeoh_stresses(0.1, 0.0, 2.0, 1.0, 0.35)   # 2 C10 (2 - 1 / 4) = 0.35
    >>> round(r["stress_2"], 3), round(r["modulus_ratio"], 3), r["mu"]
    (0.35, 1.0, 0.2)
    """
    c = np.array([float(c10), float(c20)])
    top, two = float(yeoh_stress(float(stretch), c)), float(yeoh_stress(2.0, c))
    return {"stress_max": top, "stress_2": two, "mu": 2 * float(c[0]),
            "strength_ratio": top / strength, "modulus_ratio": two / modulus_100}


def tube_strain(c10: float, c20: float, wall: float, at: float, r_in: float, offset: float,
                r_out: float) -> dict:
    """A Yeoh tube with the chamber's radius and thinnest wall: the hoop strain (%) at ``at``
    kPa, the pressure a ``wall`` % strain needs, and the printed strain over the ring's.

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
    """Table 8's single-chamber tips at 60 and 80 kPa, the constant-curvature bend angles of a
    ``length`` mm actuator that give them, and the tip ratio the printed angles imply.

    >>> r = bending(16, 82, 105)
    >>> round(r["tip60"], 2), round(r["angle60"]), round(r["ratio_angles"], 2)
    (17.1, 19, 4.34)
    """
    t8 = paper.strings("seed002_table8", folder).astype(float)

    def tip(theta):        # lateral tip displacement of a constant-curvature bend, mm
        return float(length) * (1 - np.cos(theta)) / theta if theta else 0.0

    single = {p: float(np.hypot(*t8[(t8.p_A_kPa == p) & (t8.p_B_kPa == 0) & (t8.p_C_kPa == 0)]
                                [["x_sim_mm", "y_sim_mm"]].to_numpy()[0])) for p in (60.0, 80.0)}
    angle = {p: math.degrees(optimize.brentq(lambda th: tip(th) - d, 1e-6, math.pi))
             for p, d in single.items()}
    return {"tip60": single[60.0], "tip80": single[80.0], "angle60": angle[60.0],
            "angle80": angle[80.0], "ratio_table": single[80.0] / single[60.0],
            "ratio_angles": float(tip(math.radians(float(a80))) / tip(math.radians(float(a60))))}


# ----------------------------------------------------------------------------- rules, spread, tips
def rule_tables(folder: Path | None = None) -> dict:
    """Tables 4-6 as their labels' centres (NB ... PB = -1 ... 1): the changes in the rows
    of large ``|e|`` and the columns of steep slope, and the antisymmetric cells.

    >>> r = rule_tables()
    >>> r["rules"], r["kp_nb"], r["kp_large_min"], r["ki_large_added"]
    (75, '4 raised, 0 lowered', -1.0, 4)
    """
    centre = dict(zip(FIVE_TERMS, term_centres(len(FIVE_TERMS))))
    kp, ki, kd = (np.array([[centre[t.loc[e, f"ec_{c}"].strip()] for c in FIVE_TERMS]
                            for e in FIVE_TERMS])
                  for t in (paper.strings(f"seed002_table{n}", folder).set_index("e")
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


def normal_iqr(folder: Path | None = None) -> dict:
    """The inter-quartile range (mm) of normal errors with each of Table 9's sigma,
    ``2 x 0.6745 sigma``, as text, with the largest and how many exceed 0.6 mm.

    >>> r = normal_iqr()
    >>> r["iqrs"], round(r["iqr_max"], 3), r["over"]
    ('0.47, 0.61, 0.78, 0.97', 0.971, 3)
    """
    sigma = paper.strings("seed002_table9", folder).sigma_tip_mm.astype(float).to_numpy()
    iqr = 2 * stats.norm.ppf(0.75) * sigma
    return {"iqrs": ", ".join(f"{v:.2f}" for v in iqr), "iqr_max": float(iqr.max()),
            "sigmas": ", ".join(f"{v:g}" for v in sigma), "over": int((iqr > 0.6).sum())}


def chamber_tips(folder: Path | None = None) -> dict:
    """Table 8's single-chamber tips (measured): direction (degrees) and distance (mm) of
    chambers A, B and C per pressure, and the largest departure of their spacing from 120°.

    >>> r = chamber_tips()
    >>> r["a60"], round(r["b60"], 1), round(r["worst"], 1)
    ('0.4, -139.5, 126.0', -139.5, 25.5)
    """
    t8 = paper.strings("seed002_table8", folder).astype(float)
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


# ----------------------------------------------------------------------------- notebook 07's runs
def _loop(results) -> tuple[dict, Callable]:
    """The twin's plants and volumes, and a picker of Table 7's rows by plant and controller."""
    t7, p = results.table("table7"), results.get("plant", {})

    def pick(plant, ctrl):
        return t7[(t7.plant == plant) & (t7.controller == ctrl)].iloc[0]

    return {"main": results["main_plant"], "plants": list(t7.plant.unique()),
            "accumulator_ml": p.get("accumulator_ml", 300),
            "chamber_ml": p.get("chamber_ml", 4.04)}, pick


def loop_step(column: str, results=None) -> dict | None:
    """PID and fuzzy PID on the twin's 20 -> 80 kPa step (notebook 07's ``table7``): ``column``
    on the main plant, the reduction on the others as text, the plant's volumes.

    >>> import pandas as pd
    >>> from softact.results import Results
    >>> t7 = pd.DataFrame({"plant": ["a", "a", "b", "b"], "controller": ["PID", "fuzzy PID"] * 2,
    ...                    "M_p_pct": [4.0, 1.0, 2.0, 1.5]})
    >>> r = loop_step("M_p_pct", Results("07", {"main_plant": "a"}, {"table7": t7}, None))
    >>> r["pid"], r["fuzzy"], r["others"]
    (4.0, 1.0, '; b: +25.0 %')
    """
    if results is None:
        return None
    loop, pick = _loop(results)

    def red(plant):
        return metrics.improvement_pct(pick(plant, "PID")[column], pick(plant, "fuzzy PID")[column],
                                       check=False)

    others = [f"{p}: {red(p):+.1f} %" for p in loop["plants"] if p != loop["main"]]
    return loop | {"pid": float(pick(loop["main"], "PID")[column]),
                   "fuzzy": float(pick(loop["main"], "fuzzy PID")[column]),
                   "others": "; " + ", ".join(others) if others else ""}


def loop_metrics(results=None) -> dict | None:
    """The twin's absolute step metrics on the main plant as text (and the other's rise times)."""
    if results is None:
        return None
    loop, pick = _loop(results)
    main = loop["main"]

    def text(r):
        return (f"t_r {r.t_r_s:.2f} s, t_s {r.t_s_s:.2f} s, M_p {r.M_p_pct:.2f} %, e_ss "
                f"{r.e_ss_kPa:.3f} kPa, ISE {r.ISE_kPa2_s:.0f} kPa^2 s, "
                f"IAE {r.IAE_kPa_s:.1f} kPa s")

    small = [p for p in loop["plants"] if p != main]
    extra = (f"; {small[0]}: PID t_r {pick(small[0], 'PID').t_r_s:.2f} s, fuzzy PID "
             f"{pick(small[0], 'fuzzy PID').t_r_s:.2f} s" if small else "")
    return loop | {"pid_text": text(pick(main, "PID")),
                   "fuzzy_text": text(pick(main, "fuzzy PID")), "extra": extra}


def loop_signal(signal: str, metric: str, results=None) -> dict | None:
    """Mean ``metric`` of PID and fuzzy PID over the steps of ``signal`` (square wave: by direction too)."""
    if results is None:
        return None
    loop, _ = _loop(results)
    tb = results.table(signal)
    means = tb.groupby("controller")[metric].mean()
    detail = ""
    if "direction" in tb:
        by = tb.groupby(["controller", "direction"])[metric].mean()
        detail = "; " + ", ".join(f"{c} {d} {v:.2f} s" for (c, d), v in by.items())
    return loop | {"fuzzy": float(means["fuzzy PID"]), "pid": float(means["PID"]),
                   "detail": detail}
