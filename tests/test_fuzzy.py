"""Fuzzy PID: rule tables, inference against scikit-fuzzy, gain update of seed 002 Eq. 17."""

import numpy as np
import pandas as pd
import pytest
import skfuzzy as fuzz

from softact import paths
from softact.control import PID, FuzzyPID, FuzzySurface
from softact.control.fuzzy import FIVE_TERMS, memberships
from softact.protocols.seed002 import SEED002_ALPHA, seed002_rules

SEED002_RULES = seed002_rules()
SURFACE = FuzzySurface(SEED002_RULES)


def _fuzzy(*gains, **options):
    """A FuzzyPID with seed 002's rule tables and (unless given) its alpha."""
    return FuzzyPID(*gains, surface=SURFACE, **{"alpha": SEED002_ALPHA, **options})
#: Seed 002 Tables 4-6 as printed (rows e = NB..PB, columns ec = NB..PB), written out here
PRINTED = {"dkp": ["PB PB PS PS ZO", "PB PS PS ZO NS", "PS PS ZO NS NS", "PS ZO NS NS NB",
                   "ZO NS NS NB NB"],
           "dki": ["NB NB NS NS ZO", "NB NS NS ZO PS", "NS NS ZO PS PS", "NS ZO PS PS PB",
                   "ZO PS PS PB PB"],
           "dkd": ["PS NB NB NB PS", "ZO NS NS NS ZO", "ZO NS NS NS ZO", "ZO ZO ZO ZO ZO",
                   "PB PS PS PS PB"]}

CENTRES = np.linspace(-1, 1, 5)
GRID = np.linspace(-1.2, 1.2, 25)


def sk_memberships(x, universe):
    """Memberships from scikit-fuzzy's trimf and interp_membership."""
    x = float(np.clip(x, -1, 1))
    return np.array([fuzz.interp_membership(universe, fuzz.trimf(universe, [c - 0.5, c, c + 0.5]), x)
                     for c in CENTRES])


def test_rule_tables_match_the_transcribed_csv():
    for n, name in zip((4, 5, 6), ("dkp", "dki", "dkd")):
        frame = pd.read_csv(paths.paper_dir() / f"seed002_table{n}.csv", comment="#")
        assert frame["e"].tolist() == list(FIVE_TERMS)
        table = frame[[f"ec_{t}" for t in FIVE_TERMS]].to_numpy().tolist()
        printed = [r.split() for r in PRINTED[name]]
        assert [list(r) for r in SEED002_RULES[name]] == table == printed
    assert SEED002_ALPHA == (0.12, 0.08, 0.15)


def test_memberships_match_scikit_fuzzy_and_sum_to_one():
    universe = np.linspace(-1, 1, 2001)
    for x in GRID:
        np.testing.assert_allclose(memberships(x), sk_memberships(x, universe), atol=1e-12)
    np.testing.assert_allclose(memberships(GRID).sum(axis=1), 1.0)


def test_product_inference_is_eq15_weighted_centres():
    universe = np.linspace(-1, 1, 2001)
    surface = FuzzySurface(SEED002_RULES)
    for e in GRID[::2]:
        for ec in GRID[::2]:
            me, mc = sk_memberships(e, universe), sk_memberships(ec, universe)
            ref = []
            for name in SEED002_RULES:        # Eq. 15, rule by rule
                num = den = 0.0
                for i in range(5):
                    for j in range(5):
                        m = me[i] * mc[j]
                        num += m * CENTRES[FIVE_TERMS.index(SEED002_RULES[name][i][j])]
                        den += m
                ref.append(num / den)
            np.testing.assert_allclose(surface.evaluate(e, ec), ref, atol=1e-12)
            np.testing.assert_allclose(surface.lookup(e, ec), ref, atol=1e-12)   # Eq. 16


def sk_mamdani(e, ec, universe):
    """Min-AND, clipped output sets, max aggregation, centroid: scikit-fuzzy primitives."""
    me, mc = sk_memberships(e, universe), sk_memberships(ec, universe)
    out_mf = {t: fuzz.trimf(universe, [c - 0.5, c, c + 0.5]) for t, c in zip(FIVE_TERMS, CENTRES)}
    result = []
    for name in SEED002_RULES:
        agg = np.zeros_like(universe)
        for i in range(5):
            for j in range(5):
                fire = np.fmin(me[i], mc[j])
                agg = np.fmax(agg, np.fmin(fire, out_mf[SEED002_RULES[name][i][j]]))
        result.append(fuzz.defuzz(universe, agg, "centroid"))
    return np.array(result)


def test_mamdani_inference_matches_scikit_fuzzy_on_a_grid():
    universe = np.linspace(-1, 1, 4001)
    surface = FuzzySurface(SEED002_RULES, inference="mamdani", resolution=41)
    pts = [(e, ec) for e in np.linspace(-1, 1, 9) for ec in np.linspace(-1, 1, 9)]
    pts += [(0.33, -0.71), (-0.12, 0.58), (0.91, 0.07), (-1.3, 2.0)]
    ref = np.array([sk_mamdani(e, ec, universe) for e, ec in pts])
    exact = np.array([surface.evaluate(e, ec) for e, ec in pts])
    np.testing.assert_allclose(exact, ref, atol=2e-6)
    looked = np.array([surface.lookup(e, ec) for e, ec in pts])
    np.testing.assert_allclose(looked, ref, atol=2e-2)     # bilinear on the 41 x 41 surface


def test_scikit_fuzzy_control_system_when_available():
    pytest.importorskip("networkx")
    from skfuzzy import control as ctrl
    u = np.linspace(-1, 1, 2001)
    e_var, ec_var = ctrl.Antecedent(u, "e"), ctrl.Antecedent(u, "ec")
    outs = {k: ctrl.Consequent(u, k) for k in SEED002_RULES}
    for var in (e_var, ec_var, *outs.values()):
        for t, c in zip(FIVE_TERMS, CENTRES):
            var[t] = fuzz.trimf(u, [c - 0.5, c, c + 0.5])
    rules = [ctrl.Rule(e_var[a] & ec_var[b], tuple(outs[k][SEED002_RULES[k][i][j]] for k in outs))
             for i, a in enumerate(FIVE_TERMS) for j, b in enumerate(FIVE_TERMS)]
    sim = ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))
    surface = FuzzySurface(SEED002_RULES, inference="mamdani", resolution=5)
    for e, ec in [(0.3, -0.2), (-0.7, 0.45), (0.05, 0.95)]:
        sim.input["e"], sim.input["ec"] = e, ec
        sim.compute()
        np.testing.assert_allclose([sim.output[k] for k in outs], surface.evaluate(e, ec), atol=1e-4)


def test_corners_are_the_table_entries():
    s = FuzzySurface(SEED002_RULES)
    for i, e in enumerate(CENTRES):
        for j, ec in enumerate(CENTRES):
            want = [CENTRES[FIVE_TERMS.index(SEED002_RULES[k][i][j])] for k in SEED002_RULES]
            assert s.lookup(e, ec) == pytest.approx(tuple(want))


def test_generic_three_set_surface():
    s = FuzzySurface({"out": [["N", "N", "Z"], ["N", "Z", "P"], ["Z", "P", "P"]]}, terms=("N", "Z", "P"))
    assert s.lookup(1.0, 1.0) == (1.0,) and s.lookup(0.5, 0.0) == (0.5,)
    with pytest.raises(ValueError, match="unknown term 'Q'"):
        FuzzySurface({"out": [["N", "N", "Q"], ["N", "Z", "P"], ["Z", "P", "P"]]}, terms=("N", "Z", "P"))


def test_zero_alpha_fuzzy_pid_is_the_incremental_pid():
    rng = np.random.default_rng(5)
    meas = np.cumsum(rng.normal(0, 0.5, 400))
    f = _fuzzy(2.0, 3.0, 0.01, e_scale=5.0, de_scale=50.0, alpha=(0, 0, 0), dt=1e-3, u_max=50.0)
    p = PID(2.0, 3.0, 0.01, form="incremental", dt=1e-3, u_max=50.0)
    assert [f.command(1.0, y) for y in meas] == [p.command(1.0, y) for y in meas]


def test_recursive_update_follows_eq17_with_bounds():
    f = _fuzzy(1.0, 1.0, 1.0, e_scale=1.0, de_scale=1.0, dt=0.01, k_bounds=(0.5, 1.5))
    s = FuzzySurface(SEED002_RULES)
    k = np.ones(3)
    e_prev = 0.0
    for y in [0.0] * 3 + [0.2] * 4 + [0.9] * 30:
        e = 1.0 - y
        dk = np.array(s.lookup(e, (e - e_prev) / 0.01))
        k = np.clip(k + np.array(SEED002_ALPHA) * dk, 0.5, 1.5)
        e_prev = e
        f.command(1.0, y)
        np.testing.assert_allclose(f.relative_gains, k, atol=1e-12)
    assert f.gains.kd == pytest.approx(k[2]) and 0.5 <= min(k) and max(k) <= 1.5
    f.reset()
    assert f.relative_gains == (1.0, 1.0, 1.0) and f.gains.kp == 1.0


def test_offset_update_has_no_memory():
    f = _fuzzy(2.0, 1.0, 0.5, e_scale=1.0, de_scale=1.0, dt=0.01, update="offset")
    f.command(1.0, 0.5)
    dk = FuzzySurface(SEED002_RULES).lookup(0.5, 0.5 / 0.01)
    np.testing.assert_allclose(f.relative_gains, 1 + np.array(SEED002_ALPHA) * dk)
    f.command(1.0, 0.5)           # unchanged error: ec = 0, gains from (0.5, 0) only
    dk = FuzzySurface(SEED002_RULES).lookup(0.5, 0.0)
    np.testing.assert_allclose(f.relative_gains, 1 + np.array(SEED002_ALPHA) * dk)


def test_error_rate_filter_smooths_the_rule_input():
    raw = _fuzzy(1.0, 1.0, e_scale=1.0, de_scale=100.0, dt=1e-3, update="offset")
    filt = _fuzzy(1.0, 1.0, e_scale=1.0, de_scale=100.0, dt=1e-3, update="offset", de_tau=0.01)
    raw.command(0.05, 0.0)
    filt.command(0.05, 0.0)            # a 50/s jump: raw ec = 0.5, filtered ec ~ 0.045
    assert raw.relative_gains[0] != pytest.approx(filt.relative_gains[0])
    dk = FuzzySurface(SEED002_RULES).lookup(0.05, 50.0 * 1e-3 / 0.011 / 100.0)
    assert filt.relative_gains[0] == pytest.approx(1 + 0.12 * dk[0])


def test_validation():
    with pytest.raises(ValueError, match="e_scale"):
        _fuzzy(1.0, e_scale=0.0, de_scale=1.0, dt=0.01)
    with pytest.raises(ValueError, match="update"):
        _fuzzy(1.0, e_scale=1.0, de_scale=1.0, dt=0.01, update="cumulative")
    with pytest.raises(ValueError, match="needs dt"):
        _fuzzy(1.0, e_scale=1.0, de_scale=1.0).command(1.0, 0.0)
    with pytest.raises(ValueError, match="5 x 5"):
        FuzzySurface({"dkp": SEED002_RULES["dkp"][:4]})
