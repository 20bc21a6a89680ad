"""Seed 002 (pump/valve pressure loop): its set-point signals and the tuning of its controllers.

The loop runs on :class:`softact.plants.pressure_loop.PressureLoopPlant` (``seed002()``: Table 2,
Table 3's pump, Eq. 8's valve) with :func:`run_pressure_loop`, over the shared runner. Fig. 26 is
the staircase :func:`step_signal` (10 -> 90 kPa, +10 kPa every 5 s), Fig. 27 the square wave
:func:`square_signal` (20 <-> 80 kPa every 10 s); :func:`grid_tune` picks each controller's gains
by the same grid search on a cost of the response (seed 002 says it tuned both alike).

Examples
--------
>>> import numpy as np
>>> from softact.control import PID
>>> from softact.plants.pressure_loop import PressureLoopPlant
>>> t = np.arange(3000) * 1e-3
>>> res = run_pressure_loop(PressureLoopPlant.seed002(), PID(20.0, 30.0, form="incremental",
...                  u_min=-100, u_max=100), square_signal(t, 20.0, 30.0, 10.0), p0_kpa=20.0)
>>> square_signal([0.0, 10.0], 20.0, 30.0, 10.0).tolist(), round(float(res.p_chamber_kpa[-1]))
([20.0, 30.0], 20)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from itertools import product

import numpy as np
import pandas as pd
from tqdm import tqdm

from softact import paper
from softact.control.fuzzy import FIVE_TERMS
from softact.control.pid import Controller
from softact.plants.pressure_loop import PressureLoopPlant, PressureLoopSim
from softact.protocols.trials import sampled_loop

__all__ = ["SEED002_ALPHA", "seed002_rules", "LoopResult", "run_pressure_loop", "step_signal",
           "square_signal", "grid_tune", "TuneResult"]

#: Seed 002's scaling factors (alpha_p, alpha_i, alpha_d) of Eq. 17.
SEED002_ALPHA = (0.12, 0.08, 0.15)


def seed002_rules() -> dict[str, tuple[tuple[str, ...], ...]]:
    """Seed 002 Tables 4-6 (``data/paper/seed002_table4.csv`` .. ``table6``) as the rule tables of
    :class:`softact.control.fuzzy.FuzzySurface`: outputs ``dkp, dki, dkd``, rows e = NB..PB,
    columns ec = NB..PB.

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
    """Seed 002's sampled loop (:func:`softact.protocols.trials.sampled_loop`): measure, command,
    hold ``u`` for ``dt``, integrate the plant (:class:`~softact.plants.pressure_loop.PressureLoopSim`).

    Parameters
    ----------
    plant : PressureLoopPlant
    controller : Controller
        Called as ``controller.command(target, measurement, dt)`` once per sample; its output is
        clipped to [-100, 100] %.
    target_kpa : array_like
        Set-point per sample (1-D); the run has ``len(target_kpa)`` samples.
    dt : float
        Sample time (s), 1 ms for seed 002's loop.
    p0_kpa : float
        Initial gauge pressure of accumulator and chamber.
    seed : int or Generator, optional
        Sensor noise (``plant.noise_kpa``) generator; required when the noise is nonzero.
    record_gains : bool
        Record ``controller.gains`` (kp, ki, kd) every sample (fuzzy tuning).
    reset : bool
        Call ``controller.reset()`` before the run.
    progress : bool
        Show a tqdm bar.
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
    """Exhaustive search: ``cost = run(make_controller(**params))`` over the product grid.

    ``run`` simulates and scores one controller (e.g. IAE of a step from :mod:`softact.metrics`);
    non-finite costs count as failures. Ties keep the first point in grid order.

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
