"""The first-frames baseline (:func:`softact.vision.baseline.frames_baseline`) called directly:
flat frames of the membrane, every one of them usable, that only the agreement of their apex
rows (``--baseline-spread-px``) can refuse."""

from __future__ import annotations

import pytest

from softact.vision.apex import Apex
from softact.vision.baseline import frames_baseline

FLAT = [0.02, -0.03]          # top bulges of the two frames, px: both flat (<= 0.3 px)


def apices(*rows: float) -> list[Apex]:
    return [Apex(x_px=320.0, y_px=y, quality="ok", contrast=120.0, y_whole_px=float(round(y)),
                 area_px=900.0) for y in rows]


def test_flat_frames_apart_by_more_than_the_spread_allowed_are_refused():
    why = frames_baseline(apices(250.1, 250.9), FLAT, max_spread_px=0.5)
    assert why == ("the first 2 frames disagree (apex rows spread 0.80 px > 0.5 px): the "
                   "membrane moves or is deformed")


@pytest.mark.parametrize("spread_px", [0.5, 1.0])
def test_flat_frames_within_the_spread_allowed_give_the_baseline(spread_px):
    rows = (250.1, 250.5) if spread_px == 0.5 else (250.1, 250.9)
    base = frames_baseline(apices(*rows), FLAT, max_spread_px=spread_px)
    assert base.source == "frames" and base.n == 2
    assert base.y_px == pytest.approx(sum(rows) / 2) and base.x_px == 320.0
