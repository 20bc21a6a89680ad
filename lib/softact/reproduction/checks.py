"""The named checks that give a claims-table row its verdict.

A check returns a dict: ``ok`` (pass, fail, or ``None`` when the check names the ``verdict``
itself, and perhaps the ``kind``) and the numbers a row's text quotes.
"""

from __future__ import annotations

import math

from softact.metrics import improvement_pct
from softact.reproduction.common import LAB, half_unit, rounds_to as _rounds_to

__all__ = ["CHECKS", "rounds_to", "overlaps_rounding", "improvement", "reduction_at_least",
           "suppressed", "bound", "between", "identity", "count", "reading"]


def rounds_to(value, printed, scale=1.0) -> dict:
    """Whether ``scale x value`` rounds to ``printed`` at its printed precision; with lists,
    whether each value (times its scale, when ``scale`` is a list) rounds to its printed number.

    >>> rounds_to(70.67, "71")["ok"], rounds_to(70.4, "71")["ok"], rounds_to(0.35, "1.05", 3)
    (True, False, {'ok': True, 'value': 1.05})
    """
    if isinstance(value, (list, tuple)):
        scales = scale if isinstance(scale, (list, tuple)) else [scale] * len(value)
        return {"ok": all(rounds_to(v, p, k)["ok"]
                          for v, p, k in zip(value, printed, scales, strict=True))}
    value = scale * float(value)
    return {"ok": _rounds_to(value, format(printed, "t") if hasattr(printed, "text")
                             else str(printed)), "value": round(value, 12)}


def overlaps_rounding(lo: float, hi: float, printed: str) -> dict:
    """Whether some value in ``[lo, hi]`` (a result over its inputs' rounding) rounds to ``printed``.

    >>> overlaps_rounding(3.013, 3.299, "2.98")["ok"], overlaps_rounding(2.97, 3.1, "2.98")["ok"]
    (False, True)
    """
    p, half = float(printed), half_unit(printed)
    slack = half * (1 + 1e-9)
    return {"ok": bool(lo <= p + slack and hi >= p - slack), "lo": lo, "hi": hi, "half": half}


def improvement(before: float, after: float, printed: float, tol: float = 0.5) -> dict:
    """``100 (1 - after / before)`` against a printed percentage, within ``tol`` points.

    >>> r = improvement(1.00, 0.78, 22)
    >>> round(r["value"], 2), r["ok"]
    (22.0, True)
    """
    value = improvement_pct(before, after, check=False)
    return {"ok": abs(value - printed) <= tol * (1 + 1e-9), "value": value}


def _untestable(floor, *values) -> dict | None:
    """A twin comparison whose values all lie below ``floor``: nothing to compare, the lab's data needed."""
    if floor is not None and max(values) < floor:
        return {"ok": None, "verdict": LAB, "kind": "lab"}
    return None


def reduction_at_least(before: float, after: float, claimed: float, share: float = 0.5,
                       floor: float | None = None) -> dict:
    """A reduction ``100 (1 - after / before)`` of at least ``share`` of the claimed one: the
    direction and order of a claimed advantage on a twin; below ``floor`` the lab's data are needed.

    >>> r = reduction_at_least(6.568, 6.548, 22)
    >>> round(r["value"], 1), r["ok"], r["needed"]
    (0.3, False, 11.0)
    """
    value = improvement_pct(before, after, check=False)
    return (_untestable(floor, before, after) or {"ok": value >= share * claimed}) | {
        "value": value, "needed": share * claimed}


def suppressed(before: float, after: float, limit: float, floor: float | None = None) -> dict:
    """Whether ``after`` lies below the printed ``limit`` and below ``before`` (an overshoot
    suppressed); ``before`` below ``floor`` leaves nothing to suppress: the lab's data are needed.

    >>> suppressed(6.5, 1.8, 2.0)["ok"], suppressed(1.5, 1.8, 2.0)["ok"]
    (True, False)
    """
    return _untestable(floor, before) or {"ok": bool(after < min(limit, before))}


def bound(value, limit, side: str = "above", strict: bool = False) -> dict:
    """Whether ``limit`` bounds ``value`` from ``side``: ``"above"`` (value <= limit, value <
    limit when ``strict``) or ``"below"`` (value >= limit); with lists, each value by its limit.

    >>> bound(10, 10)["ok"], bound(10, 10, strict=True)["ok"]
    (True, False)
    """
    if side not in ("above", "below"):
        raise ValueError(f"bound: side {side!r} is not 'above' or 'below'")
    if isinstance(value, (list, tuple)):
        return {"ok": all(bound(v, m, side, strict)["ok"]
                          for v, m in zip(value, limit, strict=True))}
    low, high = (value, limit) if side == "above" else (limit, value)
    ok = low < high if strict else low <= high
    return {"ok": bool(ok), "value": value, "limit": limit, "margin": limit - value}


def between(value: float, lo: float, hi: float) -> dict:
    """Whether ``lo <= value <= hi``.

    >>> between(0.41, 0.4, 0.6)["ok"], between(0.39, 0.4, 0.6)["ok"]
    (True, False)
    """
    return {"ok": bool(lo <= value <= hi), "value": value}


def identity(a, b) -> dict:
    """Whether two numbers (to 1e-9 relative) or two labels are the same; with lists, each pair.

    >>> identity(20.0, 2 * 10.0)["ok"], identity("ZO", "PS")["ok"], identity(["1", 2], ["1", 2.0])["ok"]
    (True, False, True)
    """
    if isinstance(a, (list, tuple)):
        return {"ok": all(identity(x, y)["ok"] for x, y in zip(a, b, strict=True))}
    if isinstance(a, str) or isinstance(b, str):
        return {"ok": format(a, "t").strip() == format(b, "t").strip() if hasattr(a, "text")
                and hasattr(b, "text") else str(a).strip() == str(b).strip()}
    return {"ok": math.isclose(float(a), float(b), rel_tol=1e-9)}


def count(n: int, expected: int) -> dict:
    """Whether a count equals the printed one.

    >>> count(24, 24)["ok"], count(75, 125)["ok"]
    (True, False)
    """
    return {"ok": int(n) == int(expected), "count": int(n)}


def reading(verdict: str) -> dict:
    """A verdict that is a reading of the paper's text (a cross-reference, a unit, a definition).

    >>> reading("inconsistent within the paper")
    {'ok': None, 'verdict': 'inconsistent within the paper'}
    """
    return {"ok": None, "verdict": verdict}


#: The checks a claims table may name.
CHECKS = {f.__name__: f for f in (rounds_to, overlaps_rounding, improvement, reduction_at_least,
                                  suppressed, bound, between, identity, count, reading)}
