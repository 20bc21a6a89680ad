"""Input sequences for characterisation: seed 000's staircase (II-B) and continuous excitation.

Every sequence is a sample-and-hold command: step ``k`` holds ``p_bar[k]`` from ``t_s[k]`` on.
:func:`staircase` is seed 000's protocol, :func:`sine`, :func:`am_sine` (nested minor loops) and
:func:`random_walk` continuous excitations; :func:`waveform` builds any by name. Seed 001's
inputs are functions of time: the sweep of Eq. 11 (:func:`sine_sweep`) and the three humps of
Eq. 12 (:func:`three_sine`).

Examples
--------
>>> st = staircase(loops=(0.01,), step=0.005, dwell_s=5.0, peak_dwell_s=5.0)
>>> st.p_bar.tolist(), st.t_s.tolist(), st.duration_s
([0.0, 0.005, 0.01, 0.01, 0.005, 0.0], [0.0, 5.0, 10.0, 15.0, 20.0, 25.0], 30.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Staircase", "staircase", "Waveform", "sine", "am_sine",
           "random_walk", "waveform", "WAVEFORMS", "three_sine", "sine_sweep", "EQ17"]

#: names accepted by :func:`waveform` (and ``softact characterise --waveform``)
WAVEFORMS = ("staircase", "sine", "am-sine", "random")


def _hold_samples(t_s, values, tags, duration_s, rate_hz, t0):
    if not rate_hz > 0:
        raise ValueError(f"rate_hz: expected > 0, got {rate_hz!r}")
    t = t0 + np.arange(int(np.floor((duration_s - t0) * rate_hz))) / rate_hz
    k = np.searchsorted(t_s, t, side="right") - 1
    return t, values[k], tags[k]


@dataclass(frozen=True)
class Staircase:
    """Seed 000's staircase: start (s), pressure (bar) and 1-based loop of each step."""

    t_s: np.ndarray
    p_bar: np.ndarray
    loop: np.ndarray
    duration_s: float

    def sample(self, rate_hz: float, t0: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Zero-order-hold samples ``(t, p, loop)`` on a uniform clock of ``rate_hz``."""
        return _hold_samples(self.t_s, self.p_bar, self.loop, self.duration_s, rate_hz, t0)


def staircase(loops, step: float, dwell_s: float, peak_dwell_s: float) -> Staircase:
    """Seed 000's characterisation protocol: loops 0 -> peak -> 0 in ``step`` increments.

    Each level (bar; peaks multiples of ``step``) is held ``dwell_s``, the peak an extra
    ``peak_dwell_s``. Seed 000's six loops: :meth:`softact.protocols.seed000.Seed000Setup.staircase`.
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


@dataclass(frozen=True)
class Waveform:
    """A command sequence of a kind of :data:`WAVEFORMS`, as :class:`Staircase` with ``cycle``
    for ``loop``, and the parameters it was made with."""

    kind: str
    t_s: np.ndarray
    p_bar: np.ndarray
    cycle: np.ndarray
    duration_s: float
    settings: dict = field(default_factory=dict)

    def sample(self, rate_hz: float, t0: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Zero-order-hold samples ``(t, p, cycle)`` on a uniform clock of ``rate_hz``."""
        return _hold_samples(self.t_s, self.p_bar, self.cycle, self.duration_s, rate_hz, t0)

    def check_limits(self, p_min: float = 0.0, p_max: float = 0.25) -> None:
        """Raise ``ValueError`` when a set point leaves ``[p_min, p_max]`` bar."""
        bad = np.flatnonzero((self.p_bar < p_min - 1e-12) | (self.p_bar > p_max + 1e-12))
        if bad.size:
            k = int(bad[0])
            raise ValueError(f"{self.kind} waveform: set point {self.p_bar[k]:.4g} bar at "
                             f"t = {self.t_s[k]:.4g} s is outside the pressure limits "
                             f"[{p_min:g}, {p_max:g}] bar; lower "
                             f"{'--loops' if self.kind == 'staircase' else '--high'} (or raise "
                             f"--p-max up to the rig's limit)")


def _clock(duration_s: float, update_hz: float) -> np.ndarray:
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration: expected > 0 s, got {duration_s!r}")
    if not (math.isfinite(update_hz) and update_hz > 0):
        raise ValueError(f"update_hz: expected > 0, got {update_hz!r}")
    n = int(math.floor(duration_s * update_hz + 1e-9))
    return np.arange(max(n, 1)) / update_hz


def _check_band(low: float, high: float) -> None:
    if not (math.isfinite(low) and math.isfinite(high) and 0 <= low < high):
        raise ValueError(f"pressure band: expected 0 <= low < high, got low={low!r}, "
                         f"high={high!r}")


def sine(low: float = 0.0, high: float = 0.2, freq_hz: float = 0.1, cycles: float = 3,
         update_hz: float = 20.0) -> Waveform:
    """``p(t) = low + (high - low) (1 - cos(2 pi f t)) / 2``: ``cycles`` loops from ``low``."""
    _check_band(low, high)
    if not (freq_hz > 0 and cycles > 0):
        raise ValueError("freq_hz and cycles must be > 0")
    duration = cycles / freq_hz
    t = _clock(duration, update_hz)
    p = low + (high - low) * 0.5 * (1.0 - np.cos(2 * np.pi * freq_hz * t))
    return Waveform("sine", t, np.round(p, 6), (np.floor(t * freq_hz + 1e-9) + 1).astype(int),
                    float(duration), {"low_bar": low, "high_bar": high, "freq_hz": freq_hz,
                                      "cycles": cycles, "update_hz": update_hz})


def am_sine(low: float = 0.01, high: float = 0.2, freq_hz: float = 1.0, cycles: float = 40,
            depth: float = 0.8, envelopes: float = 2, update_hz: float = 20.0) -> Waveform:
    """``-a(t) cos(2 pi f t)`` scaled to ``[low, high]``, the swing ``a(t)`` modulated
    ``envelopes`` times by ``depth``: nested minor loops while it shrinks."""
    _check_band(low, high)
    if not (freq_hz > 0 and cycles > 0 and envelopes > 0 and 0 <= depth < 1):
        raise ValueError("am_sine: freq_hz, cycles and envelopes must be > 0 and depth in [0, 1)")
    duration = cycles / freq_hz
    t = _clock(duration, update_hz)
    amp = 1.0 - depth * 0.5 * (1.0 - np.cos(2 * np.pi * envelopes * t / duration))
    q = -amp * np.cos(2 * np.pi * freq_hz * t)
    p = low + (high - low) * (q - q.min()) / (q.max() - q.min())
    return Waveform("am-sine", t, np.round(p, 6),
                    (np.floor(t * freq_hz + 1e-9) + 1).astype(int), float(duration),
                    {"low_bar": low, "high_bar": high, "freq_hz": freq_hz, "cycles": cycles,
                     "depth": depth, "envelopes": envelopes, "update_hz": update_hz})


def random_walk(low: float = 0.01, high: float = 0.2, duration_s: float = 120.0,
                step_bar: float = 0.005, update_hz: float = 20.0, seed: int = 0) -> Waveform:
    """Gaussian steps of standard deviation ``step_bar`` per update, reflected into
    ``[low, high]``, starting at ``low`` (seeded)."""
    _check_band(low, high)
    if not step_bar > 0:
        raise ValueError(f"step_bar: expected > 0, got {step_bar!r}")
    t = _clock(duration_s, update_hz)
    rng = np.random.default_rng(seed)
    walk = low + np.concatenate([[0.0], np.cumsum(step_bar * rng.standard_normal(t.size - 1))])
    span = high - low
    folded = np.mod(walk - low, 2 * span)  # reflection at both ends
    p = low + np.where(folded > span, 2 * span - folded, folded)
    return Waveform("random", t, np.round(p, 6), np.ones(t.size, dtype=int), float(duration_s),
                    {"low_bar": low, "high_bar": high, "duration_s": duration_s,
                     "step_bar": step_bar, "update_hz": update_hz, "seed": seed})


def waveform(kind: str, *, p_max: float = 0.25, **params) -> Waveform:
    """A waveform by name (:data:`WAVEFORMS`) from its function's parameters, in ``[0, p_max]``.

    Examples
    --------
    >>> bool(waveform("random", duration_s=10, seed=1).p_bar.max() <= 0.2)
    True
    """
    makers = {"sine": sine, "am-sine": am_sine, "random": random_walk}
    if kind == "staircase":
        st = staircase(**params)
        names = ("loops", "step", "dwell_s", "peak_dwell_s")
        settings = {k: (list(map(float, v)) if k == "loops" else v) for k, v in params.items()
                    if k in names}
        wf = Waveform("staircase", st.t_s, st.p_bar, st.loop, st.duration_s, settings)
    elif kind in makers:
        wf = makers[kind](**params)
    else:
        raise ValueError(f"waveform: expected one of {', '.join(WAVEFORMS)}, got {kind!r}")
    wf.check_limits(0.0, p_max)
    return wf


#: Seed 001 Eq. 17, ``p(t) = 0.19 + 0.15 sin(t / 200)`` bar, in the form of Eq. 11
EQ17 = {"a_bar": 0.15, "a0_bar": 0.19, "T0_s": 200.0 * np.pi}


def sine_sweep(t_s, a_bar: float = EQ17["a_bar"], a0_bar: float = EQ17["a0_bar"],
               T0_s: float = EQ17["T0_s"]) -> np.ndarray:
    """Quasi-static pressure sweep of seed 001 Eq. 11: ``a sin(pi t / T0) + a0`` (bar).

    Examples
    --------
    >>> sine_sweep([0.0, 100.0 * np.pi]).round(3).tolist()    # Eq. 17 at 0 s and at its peak
    [0.19, 0.34]
    """
    if not (T0_s > 0 and np.isfinite(T0_s)):
        raise ValueError(f"T0_s: expected a positive period, got {T0_s!r}")
    return a_bar * np.sin(np.pi * np.asarray(t_s, dtype=float) / T0_s) + a0_bar


def three_sine(t_s, b_bar=(0.30, 0.18, 0.24), T_s=(4.0, 3.0, 5.0)) -> np.ndarray:
    """Seed 001 Eq. 12: sine humps of amplitudes ``b`` and durations ``T``, repeated.

    Eq. 12 as printed uses the absolute time ``t`` in every period, so the pressure would jump
    at each boundary; the evident intent, used here, is the time within the period.
    """
    b = np.asarray(b_bar, dtype=float)
    T = np.asarray(T_s, dtype=float)
    if b.shape != (3,) or T.shape != (3,) or not (T > 0).all() or not np.isfinite(b).all():
        raise ValueError(f"b_bar, T_s: expected three amplitudes and three positive durations, "
                         f"got {b_bar!r}, {T_s!r}")
    tau = np.mod(np.asarray(t_s, dtype=float), T.sum())
    edges = np.concatenate([[0.0], np.cumsum(T)])
    seg = np.clip(np.searchsorted(edges, tau, side="right") - 1, 0, 2)
    return b[seg] * np.sin(np.pi * (tau - edges[seg]) / T[seg])
