"""The exported C inverses (bisection and exact) against the Python ones, compiled with gcc on the
host; the same code runs on the Cortex-M7 under QEMU in `make firmware-check`."""

import shutil
import subprocess

import numpy as np
import pytest

from softact import cli, export_c, paper

gcc = shutil.which("gcc")
pytestmark = pytest.mark.skipif(gcc is None, reason="gcc not on this machine")
DRIVER = __import__("pathlib").Path(__file__).parent / "c" / "mpi_driver.c"


def build(tmp_path, model, real="double"):
    src = tmp_path / "src"
    export_c.export_c(model, src)
    exe = tmp_path / f"driver_{real}"
    flags = ["-DSOFTACT_FLOAT"] if real == "float" else []
    subprocess.run([gcc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", *flags,
                    "-I", str(src), str(src / "softact_mpi.c"), str(DRIVER), "-o", str(exe)],
                   check=True, capture_output=True, text=True)
    return exe


def run(exe, targets, eps=0.05, max_iter=64, method="bisect"):
    args = [str(exe), method] + ([repr(eps), str(max_iter)] if method == "bisect" else [])
    out = subprocess.run(args, input="\n".join(f"{t:.17g}" for t in targets),
                         capture_output=True, text=True, check=True, timeout=60).stdout
    rows = np.array([line.split() for line in out.splitlines()], dtype=float)
    return rows[:, 0], rows[:, 2].astype(int), rows[:, 3].astype(bool), rows[:, 1]


def targets_with_reversals(n=10_000, seed=0):
    """Seed 000's step trajectory, random jumps and small noisy sweeps: many reversals."""
    rng = np.random.default_rng(seed)
    steps = np.concatenate([np.arange(3.5, 21, 1.0), np.arange(19.5, 3, -1.0)])
    m = (n - 3 * steps.size) // 2
    jumps = rng.uniform(5.0, 24.0, m)
    sweeps = 14 + 8 * np.sin(np.linspace(0, 40 * np.pi, n - 3 * steps.size - m)) \
        + rng.normal(0, 0.3, n - 3 * steps.size - m)
    return np.concatenate([steps, jumps, steps, sweeps, steps])


def test_double_matches_python_on_10000_targets(tmp_path):
    model = paper.hbma_mpi()
    targets = targets_with_reversals()
    x_c, it_c, ok_c, _ = run(build(tmp_path, model), targets)
    res = model.invert(targets, eps=0.05, max_iter=64, method="bisection")
    assert targets.size >= 10_000
    assert np.abs(x_c - res.x).max() <= 1e-6          # bar
    np.testing.assert_array_equal(it_c, res.iterations)
    np.testing.assert_array_equal(ok_c, res.converged)


def test_float_meets_stated_tolerance(tmp_path):
    """Float: converged commands reach the target within eps + 0.01 mm when re-evaluated in
    double along the float run's own commands (float rounding may pick another bisection path)."""
    model = paper.hbma_mpi()
    targets = targets_with_reversals(seed=1)
    x_f, _, ok_f, _ = run(build(tmp_path, model, "float"), targets)
    h, _ = model.predict(x_f)
    assert ok_f.mean() > 0.95
    assert np.abs(h - targets)[ok_f].max() <= 0.05 + 0.01
    res = model.invert(targets, eps=0.05, max_iter=64, method="bisection")
    assert np.median(np.abs(x_f - res.x)) <= 1e-6


def test_cli_writes_compilable_sources(tmp_path):
    from softact.hysteresis.models import save_model
    save_model(paper.hbma_mpi(), tmp_path / "model.json")
    assert cli.main(["export-c", str(tmp_path / "model.json"), "--out", str(tmp_path / "c")]) == 0
    assert (tmp_path / "c" / "softact_model.h").read_text().count("SOFTACT_NP 28") == 1


def test_cli_prints_the_models_dips(tmp_path, capsys):
    """export-c says what it exports: seed 000's model dips 0.45 mm (Tables II-III: the
    cumulative play weight is negative at k = 15 and 18)."""
    from softact.hysteresis.models import save_model
    save_model(paper.hbma_mpi(), tmp_path / "model.json")
    assert cli.main(["export-c", str(tmp_path / "model.json"), "--out", str(tmp_path / "c")]) == 0
    out = capsys.readouterr().out
    assert "n_p = 28, n_d = 30" in out
    assert "deepest dip 0.0201 normalised (0.45)" in out
    assert "negative cumulative play weight at k = [15, 18]" in out
    assert "targets with several roots" in out and "reachable outputs" in out


def test_pi_model_exports(tmp_path):
    from softact.hysteresis.models import PIModel, Scaling
    model = PIModel(r=[0.0, 0.2], w=[0.7, 0.3], scaling=Scaling(0, 1, 0, 1))
    x_c, _, ok, _ = run(build(tmp_path, model), [0.2, 0.5, 0.1], eps=1e-6)
    np.testing.assert_allclose(x_c, model.invert([0.2, 0.5, 0.1], eps=1e-6, max_iter=64, method="bisection").x,
                               atol=1e-12)
    x_c, _, ok, _ = run(build(tmp_path, model), [0.2, 0.5, 0.1], method="exact")
    np.testing.assert_allclose(x_c, model.invert([0.2, 0.5, 0.1]).x, atol=1e-12)


def test_exact_double_matches_python_to_1e9_on_10000_targets(tmp_path):
    """Same commands, outputs, piece counts and flags as softact.hysteresis.inverses.mpi_inverse_exact."""
    model = paper.hbma_mpi()
    targets = targets_with_reversals(seed=2)
    x_c, it_c, ok_c, y_c = run(build(tmp_path, model), targets, method="exact")
    res = model.invert(targets)
    assert np.abs(model.scaling.x_to_n(x_c) - model.scaling.x_to_n(res.x)).max() <= 1e-9
    assert np.abs(model.scaling.y_to_n(y_c) - model.scaling.y_to_n(res.y)).max() <= 1e-9
    np.testing.assert_array_equal(it_c, res.iterations)
    np.testing.assert_array_equal(ok_c, res.reachable)
    assert (~ok_c).sum() > 0          # the clamped path ran too


@pytest.mark.parametrize("seed", range(3))
def test_exact_matches_python_on_random_models(tmp_path, seed):
    """Models with negative dead-zone thresholds, flat and falling dead-zone pieces."""
    from softact.hysteresis.models import MPIModel, Scaling
    rng = np.random.default_rng(seed)
    r = np.concatenate([[0.0], np.sort(rng.uniform(0, 0.9, 9))])
    d = np.sort(np.concatenate([[0.0, -0.2], rng.uniform(-0.4, 0.9, 6)]))
    v = rng.normal(0, 0.5, d.size)
    v[-1] = -1.0 - v[:-1][d[:-1] >= 0].sum()          # F is flat above the last threshold
    model = MPIModel(r=r, w=rng.normal(0.3, 0.5, 10), d=d, v=v, scaling=Scaling(0, 1, 0, 1))
    targets = rng.uniform(-0.3, 1.2, 3000)
    x_c, it_c, ok_c, y_c = run(build(tmp_path, model), targets, method="exact")
    res = model.invert(targets)
    assert np.abs(x_c - res.x).max() <= 1e-9 and np.abs(y_c - res.y).max() <= 1e-9
    np.testing.assert_array_equal(ok_c, res.reachable)


def test_exact_float_meets_targets_to_float_precision(tmp_path):
    """Float: the commands, re-evaluated in double along the float run's own commands, meet the
    targets it reached to 0.001 mm; rounding can make a target just at the branch's end count
    as unreachable, or the other way round, so the flags agree for almost all."""
    model = paper.hbma_mpi()
    targets = targets_with_reversals(seed=3)
    x_f, _, ok_f, y_f = run(build(tmp_path, model, "float"), targets, method="exact")
    h, _ = model.predict(x_f)
    assert np.abs(h - targets)[ok_f].max() <= 0.001
    assert np.abs(y_f - h).max() <= 0.001
    assert (ok_f == model.invert(targets).reachable).mean() > 0.99
