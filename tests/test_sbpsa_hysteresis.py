"""Seed 001 Eq. 8-13: excitation, PC-PI fit, feedback inverse, compensator, model file."""

import json

import numpy as np
import pytest

from softact import hysteresis as ops
from softact.hysteresis.models import PIModel, Scaling
from softact.control.compensator import Compensator
from softact.hysteresis.models import PCPIModel, SBPSAModel, load_model, save_model
from softact.identify.pcpi import fit_pcpi
from softact.identify.workspace import identify_sbpsa
from softact.identify.excitation import three_sine
from softact.plants.sbpsa import SBPSATwin, drive
from softact.hysteresis.workspace import Workspace
from softact.identify.excitation import sine_sweep

SC = Scaling(0.0, 0.3, 0.0, 0.3)
TRUTH = PCPIModel(PIModel(r=[0.0, 0.1, 0.2, 0.3], w=[0.5, 0.2, 0.15, 0.1], scaling=SC),
                  q=[0.0, 0.15])
LINE = Workspace([[20.0, 100.0], [30.0, 300.0], [-40.0, -200.0]], 0.0, 0.4)


def ref_branch_inverse(model, state, mu_target, lo=-0.5, hi=1.0, n=200):
    """Bisection on the forward PC-PI model from ``state`` (trial evaluations, no state change)."""
    def f(p):
        mu, _ = model.predict([p], state)
        return float(mu[0]) - mu_target
    a, b = lo, hi
    for _ in range(n):
        m = 0.5 * (a + b)
        a, b = (m, b) if f(m) < 0 else (a, m)
    return 0.5 * (a + b)


def test_three_sine_eq12():
    b, T = (0.3, 0.2, 0.25), (2.0, 3.0, 5.0)
    t = np.arange(0, 30, 0.001)
    p = three_sine(t, b, T)
    for n in range(3):                           # every period starts from 0, humps peak at b_i
        start = n * 10.0
        assert p[int(round(start * 1000))] == pytest.approx(0.0, abs=1e-12)
        for bi, t_peak in zip(b, (1.0, 3.5, 7.5)):
            assert three_sine([start + t_peak], b, T)[0] == pytest.approx(bi)
    assert np.abs(np.diff(p)).max() < 1e-3       # continuous, also across the period boundary
    np.testing.assert_allclose(three_sine(t[:5000] + 10.0, b, T), p[:5000], atol=1e-12)
    literal = b[0] * np.sin(np.pi * 10.5 / T[0])  # Eq. 12 as printed at t = nT + 0.5, n = 1
    assert three_sine([10.5], b, T)[0] != pytest.approx(literal, abs=1e-3)


def test_fit_recovers_a_pcpi_model():
    t = np.arange(0, 48, 0.01)
    p = 0.3 * np.clip(three_sine(t, (0.9, 0.5, 0.75), (4.0, 3.0, 5.0)), 0, None) / 0.9
    mu, _ = TRUTH.predict(p)
    fit = fit_pcpi(p, mu, n_play=4, n_poly=2, r_max=0.3)
    assert fit.rmse < 1e-10
    mu_fit, _ = fit.model.predict(p)
    np.testing.assert_allclose(mu_fit, mu, atol=1e-9)
    assert fit.model.q[0] == 0.0 and fit.max_loop_gain < 1


def test_linear_term_folds_into_the_first_play():
    t = np.arange(0, 24, 0.01)
    p = 0.3 * three_sine(t, (1.0, 0.6, 0.8), (4.0, 3.0, 5.0))
    with_linear = PCPIModel(PIModel(r=TRUTH.pi.r, w=TRUTH.pi.w, scaling=SC), q=[0.2, 0.15])
    mu, _ = with_linear.predict(p)
    fit = fit_pcpi(p, mu, n_play=4, n_poly=2, r_max=0.3)
    assert fit.rmse < 1e-10
    # same function, all of the linear slope in beta_1: the smaller loop gain of Eq. 10
    assert fit.max_loop_gain < with_linear.loop_gain(np.linspace(0, 0.3, 50)).max()


def test_inverse_converges_and_round_trips():
    mu_targets = np.array([0.05, 0.2, 0.12, 0.25, 0.02])
    res = TRUTH.invert(mu_targets)
    assert res.converged.all()
    mu, _ = TRUTH.predict(res.x)
    np.testing.assert_allclose(mu, mu_targets, atol=1e-8)


def test_inverse_reports_when_it_does_not_converge():
    strong = PCPIModel(PIModel(r=[0.0, 0.2], w=[0.1, 0.9], scaling=SC), q=[0.0, 0.0, -2.0])
    assert strong.loop_gain([0.3])[0] > 1             # small-gain condition violated
    state = strong.predict([0.25])[1]                   # after loading: the next step reverses
    with np.errstate(over="ignore", invalid="ignore"):
        res = strong.invert([0.05], state, max_iter=50)
    assert not res.converged.all()
    comp = Compensator(SBPSAModel(LINE, strong))
    c = comp.update(LINE(0.05), LINE(0.25), p_meas_bar=0.25)
    assert not c.converged and comp.n_unconverged == 1
    assert np.isfinite(c.e_h_bar) and np.isfinite(c.p_d_bar)


def test_compensated_error_is_the_branch_inverse_difference():
    comp = Compensator(SBPSAModel(LINE, TRUTH))
    for p in np.linspace(0.0, 0.25, 20):                # load to 0.25 bar, then reverse
        comp.update(LINE(0.1), LINE(0.1), p)
    state = TRUTH.predict(np.linspace(0.0, 0.25, 20))[1]
    mu_now = float(TRUTH.predict([0.25], state)[0][0])
    for mu_d in (mu_now - 0.01, mu_now + 0.01):
        c = comp.update(LINE(mu_d), LINE(mu_now), 0.25)
        expected = (ref_branch_inverse(TRUTH, state, mu_d)
                    - ref_branch_inverse(TRUTH, state, mu_now))
        assert c.e_h_bar == pytest.approx(expected, abs=1e-7)
        assert c.e_p_bar == pytest.approx(mu_d - mu_now, abs=1e-4)
    # after a reversal the hysteresis is stiffer going down than going on up
    down = comp.update(LINE(mu_now - 0.01), LINE(mu_now), 0.25).e_h_bar
    up = comp.update(LINE(mu_now + 0.01), LINE(mu_now), 0.25).e_h_bar
    assert abs(down) > abs(up)


def test_compensated_error_vanishes_with_the_position_error():
    comp = Compensator(SBPSAModel(LINE, TRUTH), F=np.diag([0, 1, 0]))
    rng = np.random.default_rng(2)
    for p in rng.uniform(0.0, 0.3, 30):
        y = LINE(float(rng.uniform(0.0, 0.3)))
        c = comp.update(y + [5.0, 0.0, -3.0], y, p)    # only y counts under F = diag(0, 1, 0)
        assert c.e_p_bar == pytest.approx(0.0, abs=1e-12)
        assert c.e_h_bar == pytest.approx(0.0, abs=1e-7)


def test_model_file_round_trip(tmp_path):
    model = SBPSAModel(LINE, TRUTH, {"note": "test"})
    path = save_model(model, tmp_path / "sbpsa.json")
    back = load_model(path)
    np.testing.assert_array_equal(back.workspace.coef, LINE.coef)
    np.testing.assert_array_equal(back.hysteresis.pi.w, TRUTH.pi.w)
    np.testing.assert_array_equal(back.hysteresis.q, TRUTH.q)
    assert back.hysteresis.scaling == SC and back.provenance == {"note": "test"}
    p = np.linspace(0, 0.3, 40)
    np.testing.assert_array_equal(back.hysteresis.predict(p)[0], TRUTH.predict(p)[0])


@pytest.mark.parametrize("mutate, match", [
    (lambda d: d.update(schema_version=7), "unknown schema_version 7"),
    (lambda d: d.update(kind="mpi"), "missing field 'r'"),
    (lambda d: d.pop("hysteresis"), "missing field 'hysteresis'"),
    (lambda d: d["hysteresis"].pop("w"), "hysteresis: missing field 'w'"),
    (lambda d: d["hysteresis"]["scaling"].pop("x_max"), "scaling: missing field 'x_max'"),
    (lambda d: d["hysteresis"].update(w=[1.0]), "1 weights for 4 thresholds"),
    (lambda d: d["workspace"].update(mu_max_bar=-1.0), "workspace: Workspace: need mu_min_bar"),
])
def test_model_file_validation(tmp_path, mutate, match):
    path = save_model(SBPSAModel(LINE, TRUTH), tmp_path / "m.json")
    doc = json.loads(path.read_text())
    mutate(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=match) as info:
        load_model(path)
    assert str(path) in str(info.value)


def test_identify_on_the_twin():
    twin = SBPSATwin()
    sweep, _ = drive(twin, sine_sweep(np.arange(0, 400, 0.01), T0_s=200.0), rng=1)
    exc, _ = drive(twin, three_sine(np.arange(0, 48, 0.01), T_s=(8.0, 6.0, 10.0)), rng=2)
    idn = identify_sbpsa(sweep, exc, skip_s=10.0, n_play=6, n_poly=2, r_max=0.3, n_samples=501)
    assert idn.max_loop_gain < 1
    assert idn.mask.mean() > 0.7
    assert idn.hysteresis_rmse_mm.max() < 2.5          # dynamics and creep are not in Eq. 8
    # the identified chain reproduces the twin's quasi-static positions
    p = np.linspace(0.05, 0.3, 60)
    mu, _ = idn.model.hysteresis.predict(p)
    _, st = drive(twin, np.concatenate([np.zeros(100), np.repeat(p, 100)]))
    truth = twin.map_mm(ops.pcpi(p, twin.hyst_r_bar, twin.hyst_w, twin.hyst_q)[0]
                        * (1 + twin.creep_gain))
    assert np.abs(idn.model.workspace(mu) - truth).max() < 6.0


def test_identify_command_on_log_files(tmp_path, capsys):
    from softact import cli
    from softact.plants.sbpsa import write_tip_log

    twin = SBPSATwin()
    sweep, _ = drive(twin, sine_sweep(np.arange(0, 400, 0.01), T0_s=200.0), rng=1)
    exc, _ = drive(twin, three_sine(np.arange(0, 24, 0.01), T_s=(8.0, 6.0, 10.0)), rng=2)
    write_tip_log(sweep, tmp_path / "sweep.csv")
    write_tip_log(exc, tmp_path / "exc.csv")
    out = tmp_path / "model.json"
    rc = cli.main(["sbpsa-identify", str(tmp_path / "sweep.csv"), str(tmp_path / "exc.csv"),
                   "-o", str(out), "--skip-s", "10", "--n-samples", "501"])
    assert rc == 0 and "the feedback inverse contracts" in capsys.readouterr().out
    model = load_model(out)
    assert model.workspace.degree == 5 and model.hysteresis.pi.n_p == 6
    (tmp_path / "bad.csv").write_text("t_s,p_cmd_bar\n0,0\n")
    assert cli.main(["sbpsa-identify", str(tmp_path / "bad.csv"), str(tmp_path / "exc.csv"),
                     "-o", str(out)]) == 1
    assert "bad.csv: row 1: missing column(s)" in capsys.readouterr().err


def test_literal_eq13_keeps_an_offset_when_the_error_returns_to_zero():
    lit = Compensator(SBPSAModel(LINE, TRUTH), mode="literal")
    op = Compensator(SBPSAModel(LINE, TRUTH))
    e_p = np.concatenate([np.linspace(0.0, 0.15, 30), np.linspace(0.15, 0.0, 30)])
    for e in e_p:                                  # an error that rises and returns to zero
        c_lit = lit.update(LINE(0.1 + e), LINE(0.1), 0.1)
        c_op = op.update(LINE(0.1 + e), LINE(0.1), 0.1)
    assert c_lit.e_p_bar == pytest.approx(0.0, abs=1e-9)
    assert c_op.e_h_bar == pytest.approx(0.0, abs=1e-7)
    x = ops.pcpi_inverse(TRUTH.scaling.y_to_n(e_p), TRUTH.pi.r, TRUTH.pi.w, TRUTH.q).x
    assert c_lit.e_h_bar == pytest.approx(float(TRUTH.scaling.x_from_n(x[-1])), abs=1e-7)
    assert abs(c_lit.e_h_bar) > 0.01               # the play offsets of the printed reading
    with pytest.raises(ValueError, match="mode"):
        Compensator(SBPSAModel(LINE, TRUTH), mode="exact")
