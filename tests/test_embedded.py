"""The exported C inverse against the Python one, compiled with gcc on the host."""

import shutil
import subprocess

import numpy as np
import pytest

from softact import cli, embedded, paper

gcc = shutil.which("gcc")
pytestmark = pytest.mark.skipif(gcc is None, reason="gcc not on this machine")
DRIVER = __import__("pathlib").Path(__file__).parent / "c" / "mpi_driver.c"


def build(tmp_path, model, real="double"):
    src = tmp_path / "src"
    embedded.export_c(model, src)
    exe = tmp_path / f"driver_{real}"
    flags = ["-DSOFTACT_FLOAT"] if real == "float" else []
    subprocess.run([gcc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", *flags,
                    "-I", str(src), str(src / "softact_mpi.c"), str(DRIVER), "-o", str(exe)],
                   check=True, capture_output=True, text=True)
    return exe


def run(exe, targets, eps=0.05, max_iter=64):
    out = subprocess.run([str(exe), repr(eps), str(max_iter)], input="\n".join(f"{t:.17g}" for t in targets),
                         capture_output=True, text=True, check=True, timeout=60).stdout
    rows = np.array([line.split() for line in out.splitlines()], dtype=float)
    return rows[:, 0], rows[:, 1].astype(int), rows[:, 2].astype(bool)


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
    x_c, it_c, ok_c = run(build(tmp_path, model), targets)
    res = model.invert(targets, eps=0.05)
    assert targets.size >= 10_000
    assert np.abs(x_c - res.x).max() <= 1e-6          # bar
    np.testing.assert_array_equal(it_c, res.iterations)
    np.testing.assert_array_equal(ok_c, res.converged)


def test_float_meets_stated_tolerance(tmp_path):
    """Float: converged commands reach the target within eps + 0.01 mm when re-evaluated in
    double along the float run's own commands (float rounding may pick another bisection path)."""
    model = paper.hbma_mpi()
    targets = targets_with_reversals(seed=1)
    x_f, _, ok_f = run(build(tmp_path, model, "float"), targets)
    h, _ = model.predict(x_f)
    assert ok_f.mean() > 0.95
    assert np.abs(h - targets)[ok_f].max() <= 0.05 + 0.01
    res = model.invert(targets, eps=0.05)
    assert np.median(np.abs(x_f - res.x)) <= 1e-6


def test_cli_writes_compilable_sources(tmp_path):
    from softact.models import save_model
    save_model(paper.hbma_mpi(), tmp_path / "model.json")
    assert cli.main(["export-c", str(tmp_path / "model.json"), "--out", str(tmp_path / "c")]) == 0
    assert (tmp_path / "c" / "softact_model.h").read_text().count("SOFTACT_NP 28") == 1


def test_pi_model_exports(tmp_path):
    from softact.models import PIModel, Scaling
    model = PIModel(r=[0.0, 0.2], w=[0.7, 0.3], scaling=Scaling(0, 1, 0, 1))
    x_c, _, ok = run(build(tmp_path, model), [0.2, 0.5, 0.1], eps=1e-6)
    np.testing.assert_allclose(x_c, model.invert([0.2, 0.5, 0.1], eps=1e-6).x, atol=1e-12)
