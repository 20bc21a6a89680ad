"""Seed 002's pneumatic pressure loop as a simulated plant (1 kHz).

Components, from the paper's Section 4 and Table 2:

* :class:`MicroPump` (370-B): Table 3's quartics ``P(Q)`` (kPa, L/min) per PWM duty, inverted
  on their running minimum (the physical, falling part) to flows ``Q(p)``, interpolated in PWM,
  zero at 10 % PWM (the 20 % level's flow steps to 0.35 L/min just below its 14.8 kPa shut-off).
* :class:`SolenoidValve` (0520D): Eq. 8's quartic flow against pressure difference. The
  extracted text lost its minus signs: the leading coefficient is taken as negative (the
  positive gives 177 L/min at 200 kPa); the fit's 1.34 L/min at zero difference is ramped to
  zero below ``ramp_kpa``, and differences are clipped to the fit's 0-200 kPa.
* :class:`PressureLoopPlant`: pump -> 300 mL accumulator -> tube -> chamber (4.04 mL, plus an
  optional wall compliance) -> exhaust valve, with a leak; isothermal ideal gas,
  ``(V + p_abs dV/dp) dp/dt = p_atm Q``, ``Q`` the free-air flow; the pump motor lags its PWM.

The command is signed, in percent: ``u > 0`` drives the pump at duty ``u``, ``u < 0`` opens the
valve for the fraction ``-u`` of the time. :class:`PressureLoopSim` is the plant in a sampled
loop; seed 002's loop and controllers are in :mod:`softact.protocols.seed002`.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from softact import paths

__all__ = ["MicroPump", "SolenoidValve", "PressureLoopPlant", "PlantState", "PressureLoopSim",
           "read_pump_table"]

_P_GRID_MAX = 250.0     # kPa, upper end of the tabulated pump flows
_P_GRID_STEP = 0.25     # kPa
_ZERO_FLOW_PWM = 10.0   # %


def read_pump_table(path: str | Path | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Seed 002 Table 3 (default ``data/paper/seed002_table3.csv``) as ``(pwm_pct, coef)``,
    ``coef`` rows ``(a4, a3, a2, a1, a0)``; errors name file, row and column."""
    path = Path(path) if path is not None else paths.paper_dir() / "seed002_table3.csv"
    frame = pd.read_csv(path, comment="#")
    cols = ["pwm_pct", "a4_kPa_per_Lpm4", "a3_kPa_per_Lpm3", "a2_kPa_per_Lpm2",
            "a1_kPa_per_Lpm", "a0_kPa"]
    missing = [c for c in cols if c not in frame]
    if missing:
        raise ValueError(f"{path}: missing columns {missing}")
    values = np.empty((len(frame), len(cols)))
    for j, c in enumerate(cols):
        col = pd.to_numeric(frame[c], errors="coerce").to_numpy(float)
        bad = np.flatnonzero(~np.isfinite(col))
        if bad.size:
            raise ValueError(f"{path}: data row {bad[0] + 1}, column {c!r}: not a number")
        values[:, j] = col
    order = np.argsort(values[:, 0])
    pwm = values[order, 0]
    if np.any(np.diff(pwm) <= 0) or pwm[0] <= _ZERO_FLOW_PWM or pwm[-1] > 100:
        raise ValueError(f"{path}: column 'pwm_pct' must hold distinct duties in (10, 100]")
    return pwm, values[order, 1:]


@dataclass(frozen=True)
class MicroPump:
    """Micro pump from quartics ``P = a4 Q^4 + ... + a0`` (kPa, L/min) at ascending duties
    ``pwm_pct``, ``coef`` rows ``a4..a0``; :meth:`seed002` gives Table 3's."""

    pwm_pct: np.ndarray
    coef: np.ndarray
    _levels: np.ndarray = field(init=False, repr=False)
    _flows: np.ndarray = field(init=False, repr=False)
    _rows: list = field(init=False, repr=False)
    _level_list: list = field(init=False, repr=False)

    def __post_init__(self) -> None:
        pwm = np.asarray(self.pwm_pct, dtype=float)
        coef = np.asarray(self.coef, dtype=float)
        if coef.shape != (pwm.size, 5):
            raise ValueError(f"coef must be (n_levels, 5) for {pwm.size} levels, got {coef.shape}")
        grid = np.arange(0.0, _P_GRID_MAX + _P_GRID_STEP / 2, _P_GRID_STEP)
        flows = [np.zeros_like(grid)]
        for row in coef:
            flows.append(self._invert(row, grid))
        object.__setattr__(self, "_levels", np.concatenate([[_ZERO_FLOW_PWM], pwm]))
        object.__setattr__(self, "_flows", np.array(flows))
        object.__setattr__(self, "_rows", [f.tolist() for f in flows])
        object.__setattr__(self, "_level_list", self._levels.tolist())

    @staticmethod
    def _invert(row: np.ndarray, grid: np.ndarray) -> np.ndarray:
        q = np.linspace(0.0, 5.0, 50001)
        env = np.minimum.accumulate(np.polyval(row, q))   # falling envelope of the quartic
        end = np.flatnonzero(env <= 0.0)
        stop = end[0] + 1 if end.size else q.size
        q, env = q[:stop], env[:stop]
        # flow at back pressure p: where the envelope falls to p (0 above the shut-off pressure)
        keep = np.concatenate([[True], np.diff(env) < 0])
        return np.interp(grid, env[keep][::-1], q[keep][::-1], left=q[keep][-1], right=0.0)

    @classmethod
    def seed002(cls, path: str | Path | None = None) -> "MicroPump":
        """The 370-B pump of seed 002 Table 3."""
        pwm, coef = read_pump_table(path)
        return cls(pwm, coef)

    def flow(self, p_kpa: float, pwm_pct: float) -> float:
        """Delivered flow (L/min) against gauge back pressure ``p_kpa`` at duty ``pwm_pct``."""
        return self.flow_function()(p_kpa, pwm_pct)

    def flow_function(self) -> Callable[[float, float], float]:
        """:meth:`flow` as a closure over plain Python data (the 1 kHz loop's fast path)."""
        levels, rows = self._level_list, self._rows
        top, last_j, last_i = levels[-1], len(levels) - 2, len(rows[0]) - 2
        p_max, step = _P_GRID_MAX, _P_GRID_STEP
        left = bisect.bisect_left

        def flow(p_kpa: float, pwm_pct: float) -> float:
            if pwm_pct <= _ZERO_FLOW_PWM:
                return 0.0
            u = pwm_pct if pwm_pct < top else top
            j = left(levels, u) - 1
            if j > last_j:
                j = last_j
            x = (p_kpa if p_kpa < p_max else p_max) / step if p_kpa > 0.0 else 0.0
            i = int(x)
            if i > last_i:
                i = last_i
            fx = x - i
            fu = (u - levels[j]) / (levels[j + 1] - levels[j])
            r0, r1 = rows[j], rows[j + 1]
            return ((1 - fu) * ((1 - fx) * r0[i] + fx * r0[i + 1])
                    + fu * ((1 - fx) * r1[i] + fx * r1[i + 1]))

        return flow


@dataclass(frozen=True)
class SolenoidValve:
    """Exhaust valve: flow (L/min) against pressure difference (kPa), seed 002 Eq. 8's quartic
    ``coef`` (c4 .. c0), ramped to zero below ``ramp_kpa``, held above ``p_max_kpa``."""

    coef: tuple[float, float, float, float, float] = (-5.28469e-8, 1.83288e-5, -0.00237,
                                                      0.19829, 1.34417)
    ramp_kpa: float = 2.0
    p_max_kpa: float = 200.0

    def flow(self, dp_kpa: float) -> float:
        """Open-valve flow at pressure difference ``dp_kpa`` (0 for dp <= 0)."""
        if dp_kpa <= 0.0:
            return 0.0
        x = min(dp_kpa, self.p_max_kpa)
        c4, c3, c2, c1, c0 = self.coef
        q = (((c4 * x + c3) * x + c2) * x + c1) * x + c0
        if x < self.ramp_kpa:
            q *= x / self.ramp_kpa
        return max(q, 0.0)


@dataclass(frozen=True)
class PlantState:
    """Gauge pressures (kPa) of accumulator and chamber, and the pump's effective duty (%)."""

    p_acc_kpa: float
    p_chamber_kpa: float
    pump_pwm_pct: float = 0.0


@dataclass(frozen=True)
class PressureLoopPlant:
    """Pump, accumulator, tube, chamber, exhaust valve and leak (module notes).

    Volumes in mL, conductances in mL/s of free air per kPa, pressures gauge kPa.
    """

    pump: MicroPump
    valve: SolenoidValve = SolenoidValve()
    accumulator_ml: float = 300.0
    chamber_ml: float = 4.04
    chamber_compliance_ml_per_kpa: float = 0.0
    tube_conductance: float = 5.0
    leak_conductance: float = 0.01
    pump_tau_s: float = 0.05
    p_atm_kpa: float = 101.325
    noise_kpa: float = 0.0

    def __post_init__(self) -> None:
        for name in ("accumulator_ml", "chamber_ml", "tube_conductance", "p_atm_kpa"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        for name in ("chamber_compliance_ml_per_kpa", "leak_conductance", "pump_tau_s",
                     "noise_kpa"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")

    @classmethod
    def seed002(cls, **overrides) -> "PressureLoopPlant":
        """Seed 002's hardware (Table 2, 3, Eq. 8, 300 mL accumulator); ``overrides`` replace fields."""
        return cls(pump=MicroPump.seed002(), **overrides)

    def with_(self, **changes) -> "PressureLoopPlant":
        """A copy with some fields changed."""
        return replace(self, **changes)

    def rhs_function(self) -> Callable[[float, float, float, float], tuple[float, float]]:
        """``rhs(p_acc, p_chamber, pump_pwm, u) -> (dp_acc/dt, dp_chamber/dt)`` in kPa/s: a
        closure over the plant constants (fast in the 1 kHz loop); ``pump_pwm`` is the motor's
        effective duty, ``u`` the signed command."""
        patm, v_acc, v_ch = self.p_atm_kpa, self.accumulator_ml, self.chamber_ml
        comp, g_tube, g_leak = self.chamber_compliance_ml_per_kpa, self.tube_conductance, \
            self.leak_conductance
        pump, valve = self.pump.flow_function(), self.valve.flow
        lpm = 1000.0 / 60.0   # L/min -> mL/s

        def rhs(pa: float, pc: float, pwm: float, u: float) -> tuple[float, float]:
            q_pump = pump(pa, pwm) * lpm if pwm > 0.0 else 0.0
            q_tube = g_tube * (pa - pc)
            q_out = g_leak * pc if pc > 0.0 else 0.0
            if u < 0.0:
                q_out += (-u if u > -100.0 else 100.0) * 0.01 * valve(pc) * lpm
            return (patm * (q_pump - q_tube) / v_acc,
                    patm * (q_tube - q_out) / (v_ch + comp * (pc + pc + patm)))

        return rhs

    def initial_state(self, p0_kpa: float = 0.0) -> PlantState:
        """Both volumes at ``p0_kpa``, pump at rest."""
        return PlantState(float(p0_kpa), float(p0_kpa), 0.0)

    def step(self, state: PlantState, u: float, dt: float, substeps: int = 1) -> PlantState:
        """The state after ``dt`` seconds under command ``u`` (held), forward Euler in
        ``substeps``."""
        if not (math.isfinite(u) and math.isfinite(dt) and dt > 0 and substeps >= 1):
            raise ValueError(f"need finite u, dt > 0 and substeps >= 1, got {u!r}, {dt!r}, {substeps!r}")
        h = dt / substeps
        pa, pc, pwm = state.p_acc_kpa, state.p_chamber_kpa, state.pump_pwm_pct
        drive = min(max(u, 0.0), 100.0)
        lag = 1.0 - math.exp(-h / self.pump_tau_s) if self.pump_tau_s > 0 else 1.0
        rhs = self.rhs_function()
        for _ in range(substeps):
            pwm += lag * (drive - pwm)
            da, dc = rhs(pa, pc, pwm, u)
            pa, pc = pa + h * da, pc + h * dc
        return PlantState(pa, pc, pwm)


class PressureLoopSim:
    """The plant in a sampled loop (sample time ``dt``, 1 ms for seed 002's): :meth:`measure`
    reads the chamber pressure plus ``noise_kpa[k]`` (optional), :meth:`apply` holds a command
    for one period; both volumes start at ``p0_kpa``.

    >>> sim = PressureLoopSim(PressureLoopPlant.seed002(), p0_kpa=20.0)
    >>> for _ in range(100):                  # 0.1 s of the exhaust valve fully open
    ...     _ = sim.apply(-100.0 if sim.measure() > 0 else 0.0)
    >>> round(sim.p_chamber_kpa, 2) < 20.0, sim.k
    (True, 100)
    """

    def __init__(self, plant: PressureLoopPlant, dt: float = 1e-3, p0_kpa: float = 0.0,
                 noise_kpa=None) -> None:
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be finite and > 0, got {dt!r}")
        self.plant, self.dt = plant, float(dt)
        self.p_acc_kpa = self.p_chamber_kpa = float(p0_kpa)
        self.pump_pwm_pct = 0.0
        self.k = 0
        self._noise = None if noise_kpa is None else np.asarray(noise_kpa, dtype=float).tolist()
        self._lag = 1.0 - math.exp(-dt / plant.pump_tau_s) if plant.pump_tau_s > 0 else 1.0
        self._rhs = plant.rhs_function()

    def measure(self) -> float:
        """The pressure sensor's reading of the chamber now (kPa)."""
        if self._noise is None:
            return self.p_chamber_kpa
        return self.p_chamber_kpa + self._noise[self.k]

    def apply(self, u: float) -> float:
        """Hold command ``u`` (%, clipped to [-100, 100]) for one period; returns it clipped."""
        u = -100.0 if u < -100.0 else (100.0 if u > 100.0 else u)
        self.pump_pwm_pct += self._lag * ((u if u > 0.0 else 0.0) - self.pump_pwm_pct)
        da, dc = self._rhs(self.p_acc_kpa, self.p_chamber_kpa, self.pump_pwm_pct, u)
        self.p_acc_kpa += self.dt * da
        self.p_chamber_kpa += self.dt * dc
        self.k += 1
        return u
