"""Input sequences for characterisation: the staircase protocol of seed 000 II-B.

Examples
--------
>>> st = staircase(loops=(0.01,), step=0.005, dwell_s=5.0)
>>> st.p_bar.tolist(), st.t_s.tolist()
([0.0, 0.005, 0.01, 0.01, 0.005, 0.0], [0.0, 5.0, 10.0, 15.0, 20.0, 25.0])
>>> st.duration_s
30.0
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Staircase", "staircase", "SEED000_LOOPS"]

#: Peak pressures of the six characterisation loops of seed 000 (bar).
SEED000_LOOPS = (0.20, 0.15, 0.13, 0.12, 0.11, 0.08)


@dataclass(frozen=True)
class Staircase:
    """A sample-and-hold command sequence: step ``k`` holds ``p_bar[k]`` from ``t_s[k]`` on.

    Attributes
    ----------
    t_s : ndarray
        Start time of each step (s).
    p_bar : ndarray
        Commanded pressure of each step (bar).
    loop : ndarray of int
        Loop number (1-based) of each step.
    duration_s : float
        Total duration (the last step ends at ``duration_s``).
    """

    t_s: np.ndarray
    p_bar: np.ndarray
    loop: np.ndarray
    duration_s: float

    def sample(self, rate_hz: float, t0: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Zero-order-hold samples ``(t, p, loop)`` on a uniform clock of ``rate_hz``."""
        if not rate_hz > 0:
            raise ValueError(f"rate_hz: expected > 0, got {rate_hz!r}")
        t = t0 + np.arange(int(np.floor((self.duration_s - t0) * rate_hz))) / rate_hz
        k = np.searchsorted(self.t_s, t, side="right") - 1
        return t, self.p_bar[k], self.loop[k]


def staircase(loops=SEED000_LOOPS, step: float = 0.005, dwell_s: float = 5.0,
              peak_dwell_s: float = 5.0) -> Staircase:
    """Seed 000's characterisation protocol: loops 0 -> peak -> 0 in ``step`` increments.

    Each level is held ``dwell_s``; the peak is held an extra ``peak_dwell_s`` (seed 000: "an
    additional wait period of 5 s"). The default is the published six loops, 1,640 s in all.

    Parameters
    ----------
    loops : sequence of float
        Peak pressure of each loop (bar), each a positive multiple of ``step``.
    step : float
        Pressure increment (bar).
    dwell_s, peak_dwell_s : float
        Hold times (s).
    """
    loops = np.asarray(loops, dtype=float).reshape(-1)
    if loops.size == 0 or not np.isfinite(loops).all() or (loops <= 0).any():
        raise ValueError(f"loops: expected positive peak pressures, got {loops.tolist()}")
    if not (step > 0 and dwell_s > 0 and peak_dwell_s >= 0):
        raise ValueError("step and dwell_s must be > 0 and peak_dwell_s >= 0")
    levels, loop_ids, holds = [], [], []
    for n, peak in enumerate(loops, start=1):
        k = int(round(peak / step))
        if abs(k * step - peak) > 1e-9:
            raise ValueError(f"loops[{n - 1}] = {peak} is not a multiple of step = {step}")
        up = np.arange(k + 1) * step
        seq = np.concatenate([up, [up[-1]], up[::-1][1:]])
        hold = np.full(seq.size, dwell_s)
        hold[k + 1] = peak_dwell_s
        keep = hold > 0
        levels.append(np.round(seq[keep], 12))
        holds.append(hold[keep])
        loop_ids.append(np.full(keep.sum(), n))
    hold = np.concatenate(holds)
    t = np.concatenate([[0.0], np.cumsum(hold)[:-1]])
    return Staircase(t, np.concatenate(levels), np.concatenate(loop_ids), float(hold.sum()))
