"""Adaptive fuzzy PID of seed 001 (§2.4, Eq. 13-16, Table 1).

The PID of Eq. 14 acts on the compensated error ``e_h`` (Eq. 13) with gains ``K_0 + K_hat``
(Eq. 15), ``K_hat`` from fuzzy rules (Table 1, :func:`rules_from_table`) on ``e_h`` and its rate,
each normalised and covered by three triangular sets N, Z, P (Eq. 16).

Seed 001 gives no corners for the triangles: the workbook centres them at -1, 0, 1 with 50 %
overlap. Their Mamdani centroid cannot reach +-1 (the P set alone gives
:data:`MAMDANI_FULL_SCALE` = 2/3), so :class:`RuleTableGainLaw` divides by it: ``dK`` spans
``[-1, 1]`` and ``K_hat = dK * dk_max``, gains kept ``>= k_min``.

>>> from softact.protocols.seed001 import seed001_rules
>>> rules = seed001_rules()
>>> rules["dkp"][1]                 # e = EZ: K_p is lowered whatever the error rate does
('N', 'N', 'N')
>>> c = AdaptiveFuzzyPID(0.3, 3.0, 0.0, rules=rules, e_scale=0.05, de_scale=0.5,
...                      dk_max=(0.2, 2.0, 0.0), dt=0.01)
>>> u = c.command(0.05, 0.0)        # e = EP, de = SZ: (pZ, iP, dZ)
>>> c.dk, (c.gains.kp, c.gains.ki)  # iP fired alone: the full change dk_max
((0.0, 1.0, 0.0), (0.3, 5.0))
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import pandas as pd

from softact.control.fuzzy import FuzzyGainPID, FuzzySurface, three_finite
from softact.control.pid import PIDGains

__all__ = ["THREE_TERMS", "MAMDANI_FULL_SCALE", "rules_from_table", "RuleTableGainLaw",
           "AdaptiveFuzzyPID"]

#: The three linguistic terms of seed 001 (negative, medium, positive).
THREE_TERMS = ("N", "Z", "P")

#: Largest Mamdani centroid of three sets centred at -1, 0, 1 on [-1, 1] (the P set alone).
MAMDANI_FULL_SCALE = 2.0 / 3.0

_E = {"EN": 0, "EZ": 1, "EP": 2}
_DE = {"SN": 0, "SZ": 1, "SP": 2}
_OUT = {"K_p": ("dkp", "p"), "K_i": ("dki", "i"), "K_d": ("dkd", "d")}


def rules_from_table(frame: pd.DataFrame, name: str = "rule table"
                     ) -> dict[str, tuple[tuple[str, ...], ...]]:
    """A rule table in the form of seed 001 Table 1 (columns ``e, de, K_p, K_i, K_d``, labels
    ``EN/EZ/EP``, ``SN/SZ/SP``, ``pN`` ... ``dP``) as ``{"dkp", "dki", "dkd"} -> 3x3`` tables of
    N/Z/P, rows ``e``, columns ``de``. Errors name ``name``, the data row and the column."""
    for col in ("e", "de", *_OUT):
        if col not in frame.columns:
            raise ValueError(f"{name}: missing column {col!r}; found {list(frame.columns)}")
    tables = {key: [[None] * 3 for _ in range(3)] for key, _ in _OUT.values()}
    seen: dict[tuple[int, int], int] = {}
    for row, rec in enumerate(frame.to_dict("records"), start=1):
        e, de = str(rec["e"]).strip(), str(rec["de"]).strip()
        if e not in _E:
            raise ValueError(f"{name}: row {row}, column 'e': unknown label {e!r}; expected "
                             f"{list(_E)}")
        if de not in _DE:
            raise ValueError(f"{name}: row {row}, column 'de': unknown label {de!r}; expected "
                             f"{list(_DE)}")
        key = (_E[e], _DE[de])
        if key in seen:
            raise ValueError(f"{name}: row {row}: rule ({e}, {de}) already given in row "
                             f"{seen[key]}")
        seen[key] = row
        for col, (out, prefix) in _OUT.items():
            label = str(rec[col]).strip()
            if len(label) != 2 or label[0] != prefix or label[1] not in THREE_TERMS:
                raise ValueError(f"{name}: row {row}, column {col!r}: unknown label {label!r}; "
                                 f"expected {prefix}N, {prefix}Z or {prefix}P")
            tables[out][key[0]][key[1]] = label[1]
    missing = [f"({e}, {d})" for e, i in _E.items() for d, j in _DE.items() if (i, j) not in seen]
    if missing:
        raise ValueError(f"{name}: no rule for {', '.join(missing)}")
    return {out: tuple(tuple(r) for r in tab) for out, tab in tables.items()}


class RuleTableGainLaw:
    """Seed 001's gain law (Eq. 15): ``K = max(K_0 + dK * dk_max, k_min)`` per gain, ``dK`` from
    the ``rules`` (:func:`rules_from_table`) by ``inference`` ``"mamdani"`` (the centroid
    divided by :data:`MAMDANI_FULL_SCALE`) or ``"product"``."""

    def __init__(self, rules: Mapping[str, Sequence[Sequence[str]]],
                 dk_max: Sequence[float] = (0.0, 0.0, 0.0), inference: str = "mamdani",
                 k_min: float = 0.0) -> None:
        self.dk_max = three_finite("dk_max", dk_max)
        self.surface = FuzzySurface(rules, terms=THREE_TERMS, inference=inference)
        if self.surface.outputs != ("dkp", "dki", "dkd"):
            raise ValueError(f"rules must name dkp, dki, dkd; got {self.surface.outputs}")
        self._full_scale = MAMDANI_FULL_SCALE if inference == "mamdani" else 1.0
        self.k_min = float(k_min)
        self.reset()

    def reset(self) -> None:
        """No gain change."""
        self.dk = (0.0, 0.0, 0.0)

    def __call__(self, base: PIDGains, e: float, de: float) -> tuple[float, float, float]:
        f = self._full_scale
        self.dk = tuple(min(max(v / f, -1.0), 1.0)                  # the clip catches rounding
                        for v in self.surface.lookup(e, de))
        m, lo = self.dk_max, self.k_min
        return (float(max(base.kp + m[0] * self.dk[0], lo)),
                float(max(base.ki + m[1] * self.dk[1], lo)),
                float(max(base.kd + m[2] * self.dk[2], lo)))


class AdaptiveFuzzyPID(FuzzyGainPID):
    """Seed 001's adaptive fuzzy PID (Eq. 14-16): :class:`~softact.control.fuzzy.FuzzyGainPID`
    with a :class:`RuleTableGainLaw` (``rules``, ``dk_max``, ``inference``, ``k_min``) and no
    rate at the first sample; ``e_scale`` and ``de_scale`` are the centres of EP and SP."""

    def __init__(self, kp: float, ki: float = 0.0, kd: float = 0.0, *, e_scale: float,
                 de_scale: float, dk_max: Sequence[float] = (0.0, 0.0, 0.0),
                 rules: Mapping[str, Sequence[Sequence[str]]],
                 inference: str = "mamdani", de_tau: float = 0.0, k_min: float = 0.0,
                 **pid_options) -> None:
        super().__init__(kp, ki, kd, law=RuleTableGainLaw(rules, dk_max, inference, k_min),
                         e_scale=e_scale, de_scale=de_scale, de_tau=de_tau, **pid_options)

    @property
    def dk(self) -> tuple[float, float, float]:
        """Defuzzified outputs at the last sample, each in ``[-1, 1]``."""
        return self.law.dk
