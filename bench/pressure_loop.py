"""Benchmark: 60 s of seed 002's 1 kHz pressure loop with the fuzzy PID.

Prints (medians of several runs):
  * wall time of the 60 000-sample closed loop (plant + fuzzy PID), target <= 1 s, and its ratio
    to the same loop with the plain incremental PID (baseline measured in the same run);
  * the per-step cost of the fuzzy inference (precomputed surface) against scikit-fuzzy doing
    the same inference per step: its ControlSystem ``compute()`` when networkx is installed,
    otherwise the Mamdani inference built from scikit-fuzzy's functions (trimf, interp_membership,
    fmin/fmax aggregation, defuzz centroid).

Run: .venv/bin/python bench/pressure_loop.py
"""

from __future__ import annotations


import numpy as np
import skfuzzy as fuzz

from softact.control import PID, FuzzyPID, FuzzySurface
from softact.control.fuzzy import FIVE_TERMS
from softact.plants.pressure_loop import PressureLoopPlant
from softact.protocols.seed002 import SEED002_ALPHA, run_pressure_loop, seed002_rules, square_signal
from _timing import median_time

SEED002_RULES = seed002_rules()

TARGET_S = 1.0
RUNS = 5


def skfuzzy_step():
    """One inference per call with scikit-fuzzy; returns (callable, description)."""
    universe = np.linspace(-1, 1, 201)
    centres = np.linspace(-1, 1, 5)
    try:
        from skfuzzy import control as ctrl
    except ImportError:              # skfuzzy.control needs networkx
        ctrl = None
    if ctrl is not None:
        e, ec = ctrl.Antecedent(universe, "e"), ctrl.Antecedent(universe, "ec")
        outs = {k: ctrl.Consequent(universe, k) for k in SEED002_RULES}
        for var in (e, ec, *outs.values()):
            for t, c in zip(FIVE_TERMS, centres):
                var[t] = fuzz.trimf(universe, [c - 0.5, c, c + 0.5])
        rules = [ctrl.Rule(e[a] & ec[b], tuple(outs[k][SEED002_RULES[k][i][j]] for k in outs))
                 for i, a in enumerate(FIVE_TERMS) for j, b in enumerate(FIVE_TERMS)]
        sim = ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))

        def step(x, y):
            sim.input["e"], sim.input["ec"] = x, y
            sim.compute()
            return tuple(sim.output[k] for k in outs)

        return step, "scikit-fuzzy ControlSystemSimulation.compute()"
    mfs = [fuzz.trimf(universe, [c - 0.5, c, c + 0.5]) for c in centres]
    index = {t: i for i, t in enumerate(FIVE_TERMS)}

    def step(x, y):
        me = [fuzz.interp_membership(universe, mf, x) for mf in mfs]
        mc = [fuzz.interp_membership(universe, mf, y) for mf in mfs]
        out = []
        for table in SEED002_RULES.values():
            agg = np.zeros_like(universe)
            for i in range(5):
                for j in range(5):
                    agg = np.fmax(agg, np.fmin(min(me[i], mc[j]), mfs[index[table[i][j]]]))
            out.append(fuzz.defuzz(universe, agg, "centroid"))
        return tuple(out)

    return step, "scikit-fuzzy functions (skfuzzy.control unavailable: networkx not installed)"


def main() -> None:
    plant = PressureLoopPlant.seed002()
    dt = 1e-3
    t = np.arange(0.0, 60.0, dt)
    target = square_signal(t, 20.0, 80.0, 10.0)
    # the tunings of notebook 07 (default parameters, seed 002 plant)
    fuzzy = FuzzyPID(64.0, 160.0, 0.0, surface=FuzzySurface(SEED002_RULES), alpha=SEED002_ALPHA,
                     e_scale=2.0, de_scale=10.0, dt=dt, u_min=-100, u_max=100)
    pid = PID(64.0, 160.0, 0.0, form="incremental", u_min=-100, u_max=100)
    run_pressure_loop(plant, fuzzy, target[:1000], p0_kpa=20.0)          # warm caches
    t_fuzzy = median_time(lambda: run_pressure_loop(plant, fuzzy, target, p0_kpa=20.0), RUNS, warmup=False)
    t_pid = median_time(lambda: run_pressure_loop(plant, pid, target, p0_kpa=20.0), RUNS, warmup=False)
    print("60 s loop at 1 kHz (60 000 samples), seed 002 plant, 20 <-> 80 kPa square wave")
    print(f"  fuzzy PID : {t_fuzzy:.3f} s wall (median of {RUNS}); target <= {TARGET_S:.1f} s: "
          f"{'PASS' if t_fuzzy <= TARGET_S else 'FAIL'}")
    print(f"  plain PID : {t_pid:.3f} s wall (baseline); fuzzy / plain = {t_fuzzy / t_pid:.2f}")
    print(f"  per sample: fuzzy {t_fuzzy / t.size * 1e6:.2f} us, plain {t_pid / t.size * 1e6:.2f} us "
          f"(budget at 1 kHz: 1000 us)")

    rng = np.random.default_rng(0)
    pts = rng.uniform(-1, 1, (200, 2)).tolist()
    surface = FuzzySurface(SEED002_RULES)

    def ours():
        for x, y in pts:
            surface.lookup(x, y)

    sk, label = skfuzzy_step()
    n_sk = 50

    def theirs():
        for x, y in pts[:n_sk]:
            sk(x, y)

    per_ours = median_time(ours, RUNS, warmup=False) / len(pts)
    per_sk = median_time(theirs, 3, warmup=False) / n_sk
    print("per-step fuzzy inference (three outputs dKp, dKi, dKd)")
    print(f"  precomputed surface (FuzzySurface.lookup): {per_ours * 1e6:.2f} us")
    print(f"  {label}: {per_sk * 1e6:.0f} us")
    print(f"  ratio scikit-fuzzy / surface = {per_sk / per_ours:.0f}x")


if __name__ == "__main__":
    main()
