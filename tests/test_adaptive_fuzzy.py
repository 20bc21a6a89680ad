"""Adaptive fuzzy PID of seed 001: Table 1 rules, Eq. 15-16 against scikit-fuzzy, the PID."""

import numpy as np
import pandas as pd
import pytest
import skfuzzy as fuzz

from softact import paper
from softact.control.adaptive_fuzzy import THREE_TERMS, AdaptiveFuzzyPID, rules_from_table
from softact.control.pid import PID
from softact.protocols.seed001 import seed001_rules

RULES = seed001_rules()

CENTRES = (-1.0, 0.0, 1.0)
UNIVERSE = np.linspace(-1, 1, 4001)
# the largest centroid on [-1, 1]: the P set alone, fired fully (scikit-fuzzy, not the workbook)
SK_FULL = fuzz.defuzz(UNIVERSE, fuzz.trimf(UNIVERSE, [0.0, 1.0, 2.0]), "centroid")

# seed 001 Table 1 as printed: (e, de) -> (K_p, K_i, K_d)
TABLE1 = {("EN", "SN"): ("pP", "iP", "dN"), ("EN", "SZ"): ("pN", "iP", "dZ"),
          ("EN", "SP"): ("pZ", "iP", "dN"), ("EZ", "SN"): ("pN", "iP", "dZ"),
          ("EZ", "SZ"): ("pN", "iP", "dP"), ("EZ", "SP"): ("pN", "iP", "dZ"),
          ("EP", "SN"): ("pZ", "iN", "dN"), ("EP", "SZ"): ("pZ", "iP", "dZ"),
          ("EP", "SP"): ("pP", "iP", "dZ")}


def sk_triangles(x):
    """Eq. 16 memberships of x (clipped to [-1, 1]) in N, Z, P by scikit-fuzzy."""
    x = float(np.clip(x, -1, 1))
    return [fuzz.interp_membership(UNIVERSE, fuzz.trimf(UNIVERSE, [c - 1, c, c + 1]), x)
            for c in CENTRES]


def sk_dk(e, de):
    """Mamdani (min, max) and centroid with scikit-fuzzy primitives, rule by rule from TABLE1."""
    me, md = sk_triangles(e), sk_triangles(de)
    sets = {t: fuzz.trimf(UNIVERSE, [c - 1, c, c + 1]) for t, c in zip(THREE_TERMS, CENTRES)}
    out = []
    for k in range(3):
        agg = np.zeros_like(UNIVERSE)
        for (le, ld), labels in TABLE1.items():
            fire = min(me[("EN", "EZ", "EP").index(le)], md[("SN", "SZ", "SP").index(ld)])
            agg = np.fmax(agg, np.fmin(fire, sets[labels[k][1]]))
        out.append(fuzz.defuzz(UNIVERSE, agg, "centroid"))
    return np.array(out)


def test_rules_are_table1():
    rules = seed001_rules()
    for (le, ld), labels in TABLE1.items():
        i, j = ("EN", "EZ", "EP").index(le), ("SN", "SZ", "SP").index(ld)
        assert tuple(rules[k][i][j] for k in ("dkp", "dki", "dkd")) == tuple(l[1] for l in labels)
    assert "Table 1" in paper.source("seed001_table1")


@pytest.mark.parametrize("mutate, match", [
    (lambda f: f.drop(columns="K_d"), "missing column 'K_d'"),
    (lambda f: f.assign(e=f["e"].replace("EZ", "EM")), "row 4, column 'e': unknown label 'EM'"),
    (lambda f: f.assign(K_i=f["K_i"].replace("iN", "pN")), "row 7, column 'K_i'"),
    (lambda f: pd.concat([f, f.iloc[[0]]]), r"row 10: rule \(EN, SN\) already given in row 1"),
    (lambda f: f.iloc[1:], r"no rule for \(EN, SN\)"),
])
def test_bad_rule_tables(mutate, match):
    with pytest.raises(ValueError, match=match):
        rules_from_table(mutate(paper.table("seed001_table1")), "seed001_table1")


def test_gains_follow_eq15_with_centroid_defuzzification():
    k0, dk_max = (0.3, 3.0, 0.01), (0.2, 4.0, 0.02)
    pts = [(0.02, 0.1), (-0.04, -0.5), (0.01, -0.2), (0.0, 0.0), (-0.015, 0.35), (0.06, 0.9)]
    for e, rate in pts:
        c = AdaptiveFuzzyPID(*k0, rules=RULES, e_scale=0.03, de_scale=0.3, dk_max=dk_max,
                             dt=0.01)
        c.command(0.0, 0.0)
        c.command(e - rate * 0.01, 0.0)          # previous error, so that de/dt = rate
        c.command(e, 0.0)
        ref = sk_dk(e / 0.03, rate / 0.3)
        np.testing.assert_allclose(c.surface.evaluate(e / 0.03, rate / 0.3), ref, atol=2e-6)
        np.testing.assert_allclose(c.dk, ref / SK_FULL, atol=1e-2)   # bilinear, 101 x 101 surface
        got = np.array([c.gains.kp, c.gains.ki, c.gains.kd])
        np.testing.assert_allclose(got, np.maximum(np.add(k0, np.multiply(dk_max, c.dk)), 0.0),
                                   rtol=1e-14)


_CONTROLLERS = {}


def _dk_at(e, rate, dk_max=(1.0, 1.0, 1.0), inference="mamdani"):
    """The controller's dK at normalised error e and error rate (scales 1, dt 0.01)."""
    key = (tuple(dk_max), inference)
    if key not in _CONTROLLERS:      # building one precomputes its Mamdani surface
        _CONTROLLERS[key] = AdaptiveFuzzyPID(1.0, 1.0, 1.0, rules=RULES, e_scale=1.0, de_scale=1.0,
                                             dk_max=dk_max, dt=0.01, inference=inference)
    c = _CONTROLLERS[key]
    c.reset()
    c.command(0.0, 0.0)
    c.command(e - rate * 0.01, 0.0)
    c.command(e, 0.0)
    return c


def test_mamdani_output_spans_minus_one_to_one():
    assert SK_FULL == pytest.approx(2 / 3, abs=1e-6)     # the raw centroid's true range
    grid = np.linspace(-1.2, 1.2, 13)                     # inputs beyond +-1 saturate
    raw = np.array([[sk_dk(e, r) for r in grid] for e in grid])
    dk = np.array([[_dk_at(e, r).dk for r in grid] for e in grid])
    np.testing.assert_allclose(dk, raw / SK_FULL, atol=1e-2)
    # Table 1 has a P and an N consequent for each gain: every output reaches both ends
    np.testing.assert_allclose(raw.max(axis=(0, 1)), [SK_FULL] * 3, atol=1e-6)
    np.testing.assert_allclose(raw.min(axis=(0, 1)), [-SK_FULL] * 3, atol=1e-6)
    assert dk.max(axis=(0, 1)).tolist() == [1.0, 1.0, 1.0]
    assert dk.min(axis=(0, 1)).tolist() == [-1.0, -1.0, -1.0]
    # so the largest gain change is dk_max itself: (EN, SN) fires pP, iP, dN alone
    c = _dk_at(-1.0, -1.0, dk_max=(0.2, 3.0, 0.01))
    assert c.dk == (1.0, 1.0, -1.0)
    np.testing.assert_allclose([c.gains.kp, c.gains.ki, c.gains.kd], [1.2, 4.0, 0.99], rtol=1e-12)


def test_product_inference_is_not_rescaled():
    # the weighted mean of the centres already spans [-1, 1]: (EP, SN) -> pZ, iN, dN
    assert _dk_at(1.0, -1.0, inference="product").dk == (0.0, -1.0, -1.0)
    # half EZ (pN, iP, dP), half EP (pZ, iP, dZ) at SZ
    assert _dk_at(0.5, 0.0, inference="product").dk == pytest.approx((-0.5, 1.0, 0.5))


def test_no_adaptation_is_the_fixed_pid():
    rng = np.random.default_rng(3)
    meas = np.cumsum(rng.normal(0, 0.01, 300))
    opts = dict(dt=0.01, u_min=0.0, u_max=0.4, derivative_on="measurement", d_tau=0.02)
    a = AdaptiveFuzzyPID(0.3, 3.0, 0.01, rules=RULES,
                         e_scale=0.03, de_scale=0.3, dk_max=(0, 0, 0), **opts)
    p = PID(0.3, 3.0, 0.01, **opts)
    assert [a.command(0.1, y) for y in meas] == [p.command(0.1, y) for y in meas]


def test_first_sample_has_no_rate_kick_and_gains_stay_non_negative():
    c = AdaptiveFuzzyPID(0.05, 0.5, 0.0, rules=RULES,
                         e_scale=0.03, de_scale=0.3, dk_max=(0.2, 2.0, 0.0),
                         dt=0.01)
    c.command(-0.05, 0.0)                         # EN with de = 0 (SZ): pN, iP, dZ
    assert c.dk == (-1.0, 1.0, 0.0)
    assert c.gains.kp == 0.0                      # 0.05 - 0.2 clipped at k_min = 0
    c.reset()
    assert (c.gains.kp, c.gains.ki, c.dk) == (0.05, 0.5, (0.0, 0.0, 0.0))


def test_closes_a_loop_on_a_first_order_plant():
    c = AdaptiveFuzzyPID(0.3, 3.0, 0.0, rules=RULES,
                         e_scale=0.03, de_scale=0.3, dk_max=(0.2, 4.0, 0.0),
                         dt=0.01, u_min=0.0, u_max=0.4)
    y, dt, tau = 0.0, 0.01, 0.1
    for _ in range(300):
        u = c.command(0.15, y)
        y += dt / tau * (u - y)
    assert y == pytest.approx(0.15, abs=1e-3)


def test_bad_arguments():
    with pytest.raises(ValueError, match="e_scale"):
        AdaptiveFuzzyPID(0.3, rules=RULES, e_scale=0.0, de_scale=1.0)
    with pytest.raises(ValueError, match="dk_max"):
        AdaptiveFuzzyPID(0.3, rules=RULES, e_scale=1.0, de_scale=1.0, dk_max=(1.0, 2.0))
    with pytest.raises(ValueError, match="needs a measurement"):
        AdaptiveFuzzyPID(0.3, rules=RULES, e_scale=1.0, de_scale=1.0, dt=0.01).command(1.0)
    with pytest.raises(ValueError, match="positive dt"):
        AdaptiveFuzzyPID(0.3, rules=RULES, e_scale=1.0, de_scale=1.0).command(1.0, 0.0)
