"""Write the two SBPSA logs of this folder from the seed 001 twin (see README.md here).

    .venv/bin/python data/sbpsa/make_logs.py [--out DIR]

The protocol is notebook 08's with its CI parameters: the default ``SBPSATwin()``, noise seed 1,
one period of the Eq. 17 quasi-static sweep (1257 s) and then, from rest, one period of the
Eq. 12 excitation (24 s), both run at the twin's 100 Hz motion-capture rate. To keep the files
small, the sweep keeps every 100th row (1 Hz) and the excitation every 4th (25 Hz).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from softact.identify.excitation import EQ17, sine_sweep, three_sine
from softact.plants.sbpsa import SBPSATwin, TipLog, drive, write_tip_log

SEED = 1
EXCITATION_B_BAR = (0.30, 0.18, 0.24)
EXCITATION_T_S = (8.0, 6.0, 10.0)
KEEP_EVERY = {"sweep_eq17.csv": 100, "excitation_eq12.csv": 4}


def _every(log: TipLog, k: int) -> TipLog:
    return TipLog(log.t_s[::k], log.p_cmd_bar[::k], log.p_meas_bar[::k], log.y_mm[::k])


def make_logs(out: Path) -> list[Path]:
    """Simulate both runs and write them into ``out``; returns the paths written."""
    twin = SBPSATwin()
    rng = np.random.default_rng(SEED)
    sweep, _ = drive(twin, sine_sweep(np.arange(0.0, 2.0 * EQ17["T0_s"], twin.dt_s)), rng=rng)
    t_exc = np.arange(0.0, sum(EXCITATION_T_S), twin.dt_s)
    exc, _ = drive(twin, three_sine(t_exc, EXCITATION_B_BAR, EXCITATION_T_S), rng=rng)
    out.mkdir(parents=True, exist_ok=True)
    return [write_tip_log(_every(log, KEEP_EVERY[name]), out / name)
            for name, log in (("sweep_eq17.csv", sweep), ("excitation_eq12.csv", exc))]


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent,
                        help="folder to write into (default: this folder)")
    for path in make_logs(parser.parse_args().out):
        print(f"wrote {path}")
