"""Adaptive fuzzy PID of seed 001 (§2.4, Eq. 13-16, Table 1).

The PID of Eq. 14 acts on the compensated error ``e_h`` (Eq. 13); its gains are
``K(t) = K_0 + K_hat(t)`` (Eq. 15), with ``K_hat`` from a fuzzy rule base whose inputs are ``e_h``
and its derivative. Each input is normalised by a scale factor and covered by three triangular
sets (Eq. 16) N, Z, P (EN/EZ/EP for the error, SN/SZ/SP for its rate); the rule table (seed 001
Table 1, ``data/paper/seed001_table1.csv``) names one of three output sets N, Z, P for each of
``K_p``, ``K_i``, ``K_d``. :func:`rules_from_table` turns such a table into rule tables; the
controller takes them as an argument (seed 001's: :func:`softact.protocols.seed001.seed001_rules`).

Seed 001 gives the triangle of Eq. 16, ``f(x; a, b, c)``, but no values of ``a, b, c`` ("all
parameters of fuzzy rules and membership function are the parameters of adaptive control
methods"). The workbook's assumption: on the normalised universe ``[-1, 1]`` the three sets of
every input and output are triangles with centres -1, 0, 1 and 50 % overlap (``(a, b, c) =
(-2, -1, 0), (-1, 0, 1), (0, 1, 2)``), inputs beyond +-1 saturating in the end sets.

Defuzzification (``inference="mamdani"``: min, max, centroid) on that universe cannot reach +-1:
the P set alone, fired fully, is the triangle rising from 0 to 1, whose centroid is
:data:`MAMDANI_FULL_SCALE` = 2/3, and every other firing pattern gives less. The controller
therefore divides the centroid by 2/3, so that ``dK`` spans exactly ``[-1, 1]`` per gain and
``K_hat = dK * dk_max``: ``dk_max`` is the largest gain change. (``inference="product"``, the
weighted mean of the set centres, spans ``[-1, 1]`` as it is.) Gains are kept ``>= k_min``.

The membership functions, the inference and the surface lookup are
:class:`softact.control.fuzzy.FuzzySurface` with three terms; the PID is
:class:`softact.control.pid.PID` (positional, bumpless gain changes, output limits and
anti-windup).

Examples
--------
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

import math
from collections.abc import Mapping, Sequence

import pandas as pd

from softact.control.fuzzy import FuzzySurface
from softact.control.pid import PID, PIDGains

__all__ = ["THREE_TERMS", "MAMDANI_FULL_SCALE", "rules_from_table", "AdaptiveFuzzyPID"]

#: The three linguistic terms of seed 001 (negative, medium, positive).
THREE_TERMS = ("N", "Z", "P")

#: Largest Mamdani centroid of three sets centred at -1, 0, 1 on [-1, 1]: the P set alone,
#: the triangle from 0 (membership 0) to 1 (membership 1), has its centroid at 2/3.
MAMDANI_FULL_SCALE = 2.0 / 3.0

_E = {"EN": 0, "EZ": 1, "EP": 2}
_DE = {"SN": 0, "SZ": 1, "SP": 2}
_OUT = {"K_p": ("dkp", "p"), "K_i": ("dki", "i"), "K_d": ("dkd", "d")}


def rules_from_table(frame: pd.DataFrame, name: str = "rule table"
                     ) -> dict[str, tuple[tuple[str, ...], ...]]:
    """A rule table in the form of seed 001 Table 1 as rule tables for
    :class:`~softact.control.fuzzy.FuzzySurface`.

    Parameters
    ----------
    frame : DataFrame
        Columns ``e, de, K_p, K_i, K_d`` with labels ``EN/EZ/EP``, ``SN/SZ/SP`` and ``pN`` ...
        ``dP`` (seed 001: ``softact.paper.table("seed001_table1")``).
    name : str
        Where the frame came from, for error messages.

    Returns
    -------
    dict
        ``{"dkp", "dki", "dkd"} -> 3x3 table`` of ``"N"/"Z"/"P"``, rows ``e``, columns ``de``.

    Raises
    ------
    ValueError
        Naming the table, the row (1-based data row) and the column of a missing column, an
        unknown label or a duplicated or missing ``(e, de)`` pair.
    """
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


class AdaptiveFuzzyPID:
    """PID with gains ``K_0 + K_hat(e, de/dt)`` from seed 001's fuzzy rules (Eq. 14-16).

    Parameters
    ----------
    kp, ki, kd : float
        Basic gains ``K_0`` (continuous time, as :class:`~softact.control.pid.PID`).
    e_scale : float
        Error that normalises to 1 (the centre of EP).
    de_scale : float
        Error rate (per second) that normalises to 1 (the centre of SP).
    dk_max : (float, float, float)
        Largest gain change (at a defuzzified output of +-1), for ``K_p``, ``K_i``, ``K_d``.
    rules : mapping
        Rule tables ``{"dkp", "dki", "dkd"} -> 3x3`` (:func:`rules_from_table`; seed 001's
        Table 1: :func:`softact.protocols.seed001.seed001_rules`).
    inference : {"mamdani", "product"}
        Defuzzification (module notes); ``mamdani`` is the centroid, divided by
        :data:`MAMDANI_FULL_SCALE` so that it spans ``[-1, 1]``.
    de_tau : float
        Time constant (s) of the first-order filter on the error rate; 0 = raw differences.
    k_min : float
        Lower bound of every adapted gain.
    **pid_options
        Passed to :class:`~softact.control.pid.PID` (``dt``, ``u_min``, ``u_max``,
        ``anti_windup``, ``derivative_on``, ``d_tau``, ...).
    """

    def __init__(self, kp: float, ki: float = 0.0, kd: float = 0.0, *, e_scale: float,
                 de_scale: float, dk_max: Sequence[float] = (0.0, 0.0, 0.0),
                 rules: Mapping[str, Sequence[Sequence[str]]],
                 inference: str = "mamdani", de_tau: float = 0.0, k_min: float = 0.0,
                 **pid_options) -> None:
        for label, v in (("e_scale", e_scale), ("de_scale", de_scale)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{label} must be finite and > 0, got {v!r}")
        if len(dk_max) != 3 or not all(math.isfinite(d) for d in dk_max):
            raise ValueError(f"dk_max must be three finite numbers, got {dk_max!r}")
        if not (math.isfinite(de_tau) and de_tau >= 0):
            raise ValueError(f"de_tau must be finite and >= 0, got {de_tau!r}")
        self.surface = FuzzySurface(rules, terms=THREE_TERMS, inference=inference)
        if self.surface.outputs != ("dkp", "dki", "dkd"):
            raise ValueError(f"rules must name dkp, dki, dkd; got {self.surface.outputs}")
        self.base = PIDGains(kp, ki, kd)
        self.e_scale, self.de_scale = float(e_scale), float(de_scale)
        self.dk_max = tuple(float(d) for d in dk_max)
        self._full_scale = MAMDANI_FULL_SCALE if inference == "mamdani" else 1.0
        self.de_tau, self.k_min = float(de_tau), float(k_min)
        self.pid = PID(kp, ki, kd, **pid_options)
        self.reset()

    @property
    def gains(self) -> PIDGains:
        """Gains used at the last sample."""
        return self.pid.gains

    @property
    def dk(self) -> tuple[float, float, float]:
        """Defuzzified outputs at the last sample, each in ``[-1, 1]`` (Mamdani: the centroid
        divided by :data:`MAMDANI_FULL_SCALE`)."""
        return self._dk

    def reset(self) -> None:
        """Basic gains, PID at rest, error history cleared."""
        self.pid.reset()
        self.pid.set_gains(self.base.kp, self.base.ki, self.base.kd)
        self._dk = (0.0, 0.0, 0.0)
        self._e1: float | None = None
        self._de = 0.0

    def command(self, target: float, measurement: float | None = None,
                dt: float | None = None) -> float:
        """One sample: adapt the gains from ``e = target - measurement`` and its rate, then
        return the PID output."""
        if measurement is None:
            raise ValueError("AdaptiveFuzzyPID.command needs a measurement")
        h = dt if dt is not None else self.pid.dt
        if h is None or not (math.isfinite(h) and h > 0):
            raise ValueError(f"AdaptiveFuzzyPID needs a positive dt (argument or PID dt=...), "
                             f"got {h!r}")
        e = target - measurement
        raw = 0.0 if self._e1 is None else (e - self._e1) / h
        a = 1.0 if self.de_tau == 0.0 else h / (self.de_tau + h)    # first-order filter
        self._de += a * (raw - self._de)
        self._e1 = e
        f = self._full_scale
        self._dk = tuple(min(max(v / f, -1.0), 1.0)                 # the clip catches rounding
                         for v in self.surface.lookup(e / self.e_scale, self._de / self.de_scale))
        b, m, lo = self.base, self.dk_max, self.k_min
        self.pid.set_gains(max(b.kp + m[0] * self._dk[0], lo), max(b.ki + m[1] * self._dk[1], lo),
                           max(b.kd + m[2] * self._dk[2], lo))
        return self.pid.command(target, measurement, h)
