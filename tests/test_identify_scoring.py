"""Held-out validation is cut at a turning point of the input, also when the requested time
lies exactly on a sample (where returning the requested time would look plausible)."""

from __future__ import annotations

import numpy as np

from softact.identify.scoring import turning_points, validation_cut


def test_the_cut_is_a_turning_point_for_a_target_on_the_sample_grid():
    t = np.arange(101.0)                                  # one sample a second, 0..100 s
    x = np.abs((t + 20.0) % 40.0 - 20.0)                  # triangle: reversals every 20 s
    turns = t[turning_points(x)]
    np.testing.assert_array_equal(turns, [20.0, 40.0, 60.0, 80.0])
    target = t[-1] - 0.25 * (t[-1] - t[0])                # 75 s: a sample, not a turning point
    assert target in t and target not in turns
    assert validation_cut(t, x, 0.25) == 80.0             # the nearest turning point
    assert validation_cut(t, x, 0.25, start=30.0) == 80.0
    assert validation_cut(t, x, 0.5, start=20.0) == 60.0   # target 60 s is itself one
