"""Yeoh fit: independent least-squares reference on Treloar's data, recovery, conversions, CLI."""

import json

import numpy as np
import pytest

from softact import paths
from softact.cli import main
from softact.materials.yeoh import (Specimen, design_matrix, first_invariant, fit_yeoh,
                                    read_test, tensile_to_nominal, yeoh_stress)

def yeoh_energy(i1, c):
    """Yeoh strain energy ``W(I1) = sum_i c_i (I1 - 3)^i``."""
    x = np.asarray(i1, dtype=float) - 3.0
    return sum(ci * x**i for i, ci in enumerate(c, start=1))


TRELOAR = {"uniaxial": "UT.tsv", "equibiaxial": "ET.tsv", "planar": "PS.tsv"}


def treloar(mode):
    return read_test(paths.data_dir() / "treloar" / TRELOAR[mode])


def reference_design(lam, mode, terms):
    """Plain-python nominal stress columns from the principal stretches (no shared code)."""
    rows = []
    for x in lam:
        l1, l2 = {"uniaxial": (x, x ** -0.5), "equibiaxial": (x, x),
                  "planar": (x, 1.0)}[mode]
        l3 = 1.0 / (l1 * l2)
        i1 = l1 ** 2 + l2 ** 2 + l3 ** 2
        # P1 = (sigma1 - sigma3) / l1 with sigma_a - sigma_3 = 2 W1 (l_a^2 - l_3^2)
        g = 2.0 * (l1 ** 2 - l3 ** 2) / l1
        rows.append([g * i * (i1 - 3.0) ** (i - 1) for i in range(1, terms + 1)])
    return np.array(rows)


def closed_form_stress(lam, c, mode):
    """Yeoh nominal stress written out per test (incompressible, stress-free lateral faces).

    uniaxial     I1 = l^2 + 2/l,       P = 2 (l - l^-2) W'(I1)
    equibiaxial  I1 = 2 l^2 + l^-4,    P = 2 (l - l^-5) W'(I1)   (per loaded direction)
    planar       I1 = l^2 + 1 + l^-2,  P = 2 (l - l^-3) W'(I1)
    with W'(I1) = C10 + 2 C20 (I1 - 3) + 3 C30 (I1 - 3)^2.
    """
    c10, c20, c30 = (list(c) + [0.0, 0.0])[:3]
    out = []
    for x in np.atleast_1d(lam):
        if mode == "uniaxial":
            i1, g = x * x + 2.0 / x, 2.0 * (x - 1.0 / x ** 2)
        elif mode == "equibiaxial":
            i1, g = 2.0 * x * x + 1.0 / x ** 4, 2.0 * (x - 1.0 / x ** 5)
        else:
            i1, g = x * x + 1.0 + 1.0 / x ** 2, 2.0 * (x - 1.0 / x ** 3)
        out.append(g * (c10 + 2.0 * c20 * (i1 - 3.0) + 3.0 * c30 * (i1 - 3.0) ** 2))
    return np.array(out)


def test_closed_forms_agree_with_the_principal_stretch_derivation():
    # the test's two references against each other: written-out formulas and reference_design
    lam = np.linspace(1.05, 6.0, 12)
    c = [0.2, -0.002, 5e-5]
    for mode in TRELOAR:
        np.testing.assert_allclose(closed_form_stress(lam, c, mode),
                                   reference_design(lam, mode, 3) @ c, rtol=1e-12)


@pytest.mark.parametrize("mode", list(TRELOAR))
@pytest.mark.parametrize("c", [[0.3], [0.3, 0.002], [0.2, -0.002, 5e-5]])
def test_yeoh_stress_is_the_closed_form(mode, c):
    lam = np.linspace(0.6 if mode == "uniaxial" else 1.0, 7.0, 41)   # uniaxial also in compression
    np.testing.assert_allclose(yeoh_stress(lam, c, mode), closed_form_stress(lam, c, mode),
                               rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(design_matrix(lam, mode, len(c)) @ c, closed_form_stress(lam, c, mode),
                               rtol=1e-12, atol=1e-15)


def test_neo_hookean_values_by_hand():
    # C10 only, at stretch 2: uniaxial 2 (2 - 1/4) = 3.5 C10, equibiaxial 2 (2 - 1/32), planar 2 (2 - 1/8)
    for mode, factor in (("uniaxial", 3.5), ("equibiaxial", 3.9375), ("planar", 3.75)):
        assert float(yeoh_stress(2.0, [0.1], mode)) == pytest.approx(0.1 * factor, rel=1e-14)


def test_treloar_data_shapes():
    lam, p = treloar("uniaxial")
    assert lam.size == 24 and lam[0] == pytest.approx(1.02) and lam[-1] == pytest.approx(7.6)
    assert treloar("equibiaxial")[0].size == 16 and treloar("planar")[0].size == 13


@pytest.mark.parametrize("terms", [2, 3])
def test_uniaxial_fit_matches_plain_lstsq(terms):
    lam, p = treloar("uniaxial")
    fit = fit_yeoh(uniaxial=(lam, p), terms=terms)
    a = reference_design(lam, "uniaxial", terms)
    ref, *_ = np.linalg.lstsq(a, p, rcond=None)
    np.testing.assert_allclose(fit.c, ref, rtol=1e-8)
    resid = a @ ref - p
    assert fit.rmse == pytest.approx(np.sqrt(np.mean(resid ** 2)), rel=1e-8)
    assert fit.r2 == pytest.approx(1 - np.sum(resid ** 2) / np.sum((p - p.mean()) ** 2), rel=1e-8)
    cov = np.sum(resid ** 2) / (lam.size - terms) * np.linalg.inv(a.T @ a)
    np.testing.assert_allclose(fit.stderr, np.sqrt(np.diag(cov)), rtol=1e-6)
    assert fit.stretch_range == {"uniaxial": (1.02, 7.6)}


def test_three_term_treloar_is_the_textbook_fit():
    # the three-term Yeoh fit of Treloar's uniaxial data: C10 ~ 0.18, C20 < 0, C30 > 0
    fit = fit_yeoh(uniaxial=treloar("uniaxial"), terms=3)
    assert 0.15 < fit.c[0] < 0.2 and fit.c[1] < 0 < fit.c[2]
    assert fit.r2 > 0.99 and fit.stable


def test_joint_fit_matches_stacked_lstsq_relative_weights():
    data = {m: treloar(m) for m in TRELOAR}
    fit = fit_yeoh(**data, terms=3, weighting="relative")
    a = np.vstack([reference_design(data[m][0], m, 3) / data[m][1][:, None] for m in TRELOAR])
    y = np.ones(a.shape[0])
    ref, *_ = np.linalg.lstsq(a, y, rcond=None)
    np.testing.assert_allclose(fit.c, ref, rtol=1e-8)
    assert fit.modes == ("uniaxial", "equibiaxial", "planar") and fit.n_points == 53


@pytest.mark.parametrize("c", [[0.3, 0.002], [0.25, -0.003, 8e-5]])
def test_fit_recovers_known_coefficients_from_all_modes(c):
    lam = np.linspace(1.05, 5.0, 30)
    data = {m: (lam, closed_form_stress(lam, c, m)) for m in TRELOAR}    # not the fit's own model
    fit = fit_yeoh(**data, terms=len(c))
    np.testing.assert_allclose(fit.c, c, rtol=1e-10, atol=1e-14)
    assert fit.max_abs_error < 1e-10 and fit.r2 == pytest.approx(1.0)


def test_noisy_recovery_within_standard_errors():
    rng = np.random.default_rng(7)
    c = np.array([0.2, 0.004])
    lam = np.linspace(1.1, 4.0, 400)
    p = closed_form_stress(lam, c, "uniaxial") + rng.normal(0, 0.01, lam.size)
    fit = fit_yeoh(uniaxial=(lam, p), terms=2)
    assert np.all(np.abs(fit.c - c) < 4 * fit.stderr)


def test_stability_flag_detects_softening():
    # strongly negative C20: dP/dlam < 0 within the range
    lam = np.linspace(1.1, 3.0, 20)
    fit = fit_yeoh(uniaxial=(lam, closed_form_stress(lam, [0.2, -0.02], "uniaxial")), terms=2)
    assert not fit.stable and fit.min_slope["uniaxial"] < 0


def test_modes_agree_with_energy_derivative():
    # nominal stress = dW/dlam along each test path (numerical derivative of W(I1(lam)))
    c = [0.2, -0.002, 5e-5]
    lam = np.linspace(1.1, 4.0, 9)
    h = 1e-6
    i1 = {"uniaxial": lambda x: x ** 2 + 2 / x, "equibiaxial": lambda x: 2 * x ** 2 + x ** -4,
          "planar": lambda x: x ** 2 + 1 + x ** -2}                  # written out, not first_invariant
    for mode, factor in (("uniaxial", 1.0), ("equibiaxial", 0.5), ("planar", 1.0)):
        np.testing.assert_allclose(first_invariant(lam, mode), i1[mode](lam), rtol=1e-14)
        w = lambda x: yeoh_energy(i1[mode](x), c)  # noqa: E731
        dw = (w(lam + h) - w(lam - h)) / (2 * h)
        np.testing.assert_allclose(yeoh_stress(lam, c, mode), factor * dw, rtol=1e-6)


def test_design_matrix_times_c_is_stress():
    lam = np.linspace(0.8, 3, 7)
    c = np.array([0.1, 0.01, 0.001])
    for m in TRELOAR:
        np.testing.assert_allclose(design_matrix(lam, m, 3) @ c, yeoh_stress(lam, c, m))


def test_tensile_log_conversion_default_die_c():
    lam, p = tensile_to_nominal([0.0, 6.0, 24.0], [0.0, 16.5, 66.0])
    np.testing.assert_allclose(lam, [1.0, 1.5, 3.0])
    np.testing.assert_allclose(p, [0.0, 0.5, 2.0])          # 6 mm x 2 mm = 12 mm^2
    lam5, p5 = tensile_to_nominal([30.0], [25.0], Specimen(25.0, 6.0, 5.0))
    assert lam5[0] == 2.0 and p5[0] == 1.0


def test_read_test_raw_log_and_errors(tmp_path):
    f = tmp_path / "log.csv"
    f.write_text("# tensile log\nforce_N,displacement_mm\n0,0\n12,33\n")
    lam, p = read_test(f)
    np.testing.assert_allclose(lam, [1, 2]) and np.testing.assert_allclose(p, [0, 1])
    bad = tmp_path / "bad.csv"
    bad.write_text("stretch,nominal_stress_MPa\n1.1,0.1\n1.2,oops\n")
    with pytest.raises(ValueError, match=r"bad.csv: data row 2, column 'nominal_stress_MPa'"):
        read_test(bad)
    other = tmp_path / "other.csv"
    other.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="need columns"):
        read_test(other)


def test_input_validation():
    with pytest.raises(ValueError, match="at least one"):
        fit_yeoh(terms=2)
    with pytest.raises(ValueError, match="terms"):
        fit_yeoh(uniaxial=([1.1, 1.2, 1.3], [0.1, 0.2, 0.3]), terms=4)
    with pytest.raises(ValueError, match=r"stretch\[1\]"):
        yeoh_stress([1.1, np.nan], [0.1])
    with pytest.raises(ValueError, match="mode"):
        yeoh_stress(1.1, [0.1], "shear")


def test_cli_fit_yeoh_all_modes(tmp_path, capsys):
    out = tmp_path / "fit.json"
    folder = paths.data_dir() / "treloar"
    rc = main(["fit-yeoh", str(folder / "UT.tsv"), str(folder / "ET.tsv"), str(folder / "PS.tsv"),
               "--mode", "uniaxial", "equibiaxial", "planar", "--terms", "3", "--json", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "C10 =" in text and "R^2" in text
    summary = json.loads(out.read_text())
    assert summary["schema_version"] == 1 and summary["modes"] == ["uniaxial", "equibiaxial", "planar"]
    data = {m: treloar(m) for m in TRELOAR}
    np.testing.assert_allclose(summary["c_MPa"], fit_yeoh(**data, terms=3).c, rtol=1e-12)


def test_cli_reports_bad_mode_count(capsys):
    folder = paths.data_dir() / "treloar"
    rc = main(["fit-yeoh", str(folder / "UT.tsv"), str(folder / "ET.tsv"),
               "--mode", "uniaxial", "equibiaxial", "planar"])
    assert rc == 1 and "2 data files but 3 modes" in capsys.readouterr().err
