"""The characterisation waveforms of softact.identify.excitation."""

from __future__ import annotations

import numpy as np
import pytest

from softact.identify import excitation as ex


def test_sine_spans_the_band_with_whole_cycles():
    wf = ex.sine(low=0.02, high=0.2, freq_hz=0.25, cycles=2, update_hz=40)
    assert wf.kind == "sine" and wf.duration_s == pytest.approx(8.0)
    assert wf.p_bar.min() == pytest.approx(0.02) and wf.p_bar.max() == pytest.approx(0.2, abs=1e-4)
    assert np.all(np.diff(wf.t_s) == pytest.approx(1 / 40)) and set(wf.cycle) == {1, 2}
    t, p, cycle = wf.sample(10.0)
    assert t.size == 80 and np.allclose(p, 0.11 - 0.09 * np.cos(2 * np.pi * 0.25 * np.floor(t * 40) / 40),
                                        atol=1e-6)


def test_am_sine_nests_its_minor_loops():
    wf = ex.am_sine(low=0.01, high=0.2, freq_hz=1.0, cycles=20, depth=0.8, envelopes=1,
                    update_hz=50)
    peaks = np.array([wf.p_bar[wf.cycle == k].max() for k in range(1, 21)])
    troughs = np.array([wf.p_bar[wf.cycle == k].min() for k in range(1, 21)])
    shrinking = slice(0, 10)  # every loop inside the one before while the swing shrinks
    assert np.all(np.diff(peaks[shrinking]) < 0) and np.all(np.diff(troughs[shrinking]) > 0)
    assert peaks.max() <= 0.2 + 1e-9 and troughs.min() >= 0.01 - 1e-9
    assert peaks[9] - troughs[9] < 0.3 * (peaks[0] - troughs[0])


def test_random_walk_is_seeded_and_stays_in_the_band():
    a = ex.random_walk(low=0.01, high=0.15, duration_s=300, step_bar=0.01, seed=4)
    b = ex.random_walk(low=0.01, high=0.15, duration_s=300, step_bar=0.01, seed=4)
    c = ex.random_walk(low=0.01, high=0.15, duration_s=300, step_bar=0.01, seed=5)
    assert np.array_equal(a.p_bar, b.p_bar) and not np.array_equal(a.p_bar, c.p_bar)
    assert a.p_bar.min() >= 0.01 - 1e-9 and a.p_bar.max() <= 0.15 + 1e-9
    steps = np.diff(a.p_bar)
    assert np.std(steps) == pytest.approx(0.01, rel=0.15)  # reflections shorten a few


def test_waveform_by_name_checks_the_pressure_limits():
    assert ex.waveform("staircase", loops=(0.02,), step=0.01, dwell_s=5.0,
                       peak_dwell_s=5.0).kind == "staircase"
    assert ex.waveform("am-sine", cycles=4).kind == "am-sine"
    with pytest.raises(ValueError, match="outside the pressure limits .0, 0.25. bar; lower --high"):
        ex.waveform("sine", high=0.3)
    with pytest.raises(ValueError, match="expected one of staircase, sine, am-sine, random"):
        ex.waveform("square")
    with pytest.raises(ValueError, match="0 <= low < high"):
        ex.sine(low=0.2, high=0.1)
