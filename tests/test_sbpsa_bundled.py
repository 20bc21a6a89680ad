"""The bundled SBPSA twin logs (data/sbpsa/): reproducible, small, and identified as README says."""

import shlex
import subprocess
import sys

import numpy as np

from softact import cli, paths
from softact.hysteresis import operators as ops
from softact.plants.sbpsa import SBPSATwin, read_tip_log
from softact.hysteresis.models import load_model

BUNDLED = paths.data_dir() / "sbpsa"
NAMES = ("sweep_eq17.csv", "excitation_eq12.csv")


def _readme_command(path):
    """The one ``softact sbpsa-identify`` line of a README (``softact`` or ``.venv/bin/softact``),
    as arguments after the program."""
    (line,) = [ln for ln in path.read_text().splitlines()
               if ln.removeprefix(".venv/bin/").startswith("softact sbpsa-identify data/sbpsa/")]
    return shlex.split(line)[1:]


def test_bundled_logs_are_small_and_as_described():
    sweep, exc = (read_tip_log(BUNDLED / n) for n in NAMES)
    assert sum((BUNDLED / n).stat().st_size for n in NAMES) < 150_000
    assert len(sweep) == 1257 and np.allclose(np.diff(sweep.t_s), 1.0)         # 1 Hz, 1257 s
    assert len(exc) == 600 and np.allclose(np.diff(exc.t_s), 0.04)             # 25 Hz, 24 s
    # Eq. 17 command 0.19 + 0.15 sin(t / 200) bar and Eq. 12's first hump 0.30 sin(pi t / 8)
    np.testing.assert_allclose(sweep.p_cmd_bar, 0.19 + 0.15 * np.sin(sweep.t_s / 200), atol=1e-5)
    first = exc.t_s < 8
    np.testing.assert_allclose(exc.p_cmd_bar[first], 0.30 * np.sin(np.pi * exc.t_s[first] / 8),
                               atol=1e-5)


def test_bundled_logs_are_reproduced_by_the_command_in_their_readme(tmp_path):
    (line,) = [ln for ln in (BUNDLED / "README.md").read_text().splitlines()
               if "data/sbpsa/make_logs.py" in ln and ln.startswith(".venv/bin/python")]
    script = paths.project_root() / line.split()[1]
    subprocess.run([sys.executable, str(script), "--out", str(tmp_path)], check=True,
                   capture_output=True)
    for name in NAMES:
        again, bundled = read_tip_log(tmp_path / name), read_tip_log(BUNDLED / name)
        assert (tmp_path / name).read_text().splitlines()[0] == "t_s,p_cmd_bar,p_meas_bar,x_mm,y_mm,z_mm"
        assert len(again) == len(bundled)
        # the files hold 6 significant digits: allow one unit in the last one
        for field in ("t_s", "p_cmd_bar", "p_meas_bar", "y_mm"):
            np.testing.assert_allclose(getattr(again, field), getattr(bundled, field),
                                       rtol=2e-5, atol=1e-8, err_msg=f"{name}: {field}")


def test_readme_example_identifies_the_twin(tmp_path, monkeypatch, capsys):
    args = _readme_command(paths.project_root() / "README.md")
    assert args == _readme_command(BUNDLED / "README.md")      # both READMEs show the same line
    out = tmp_path / "build" / "sbpsa_model.json"               # a folder that does not exist yet
    args[args.index("-o") + 1] = str(out)
    monkeypatch.chdir(paths.project_root())                    # the paths as written
    assert cli.main(args) == 0
    printed = capsys.readouterr().out
    assert "the feedback inverse contracts" in printed and f"wrote {out}" in printed
    model = load_model(out)
    assert model.workspace.degree == 5 and model.hysteresis.pi.n_p == 6
    # the identified chain Y(H[p]) against the twin's own quasi-static positions (map of the true
    # PC-PI hysteresis plus its settled creep), on a slow rise through the working range
    twin = SBPSATwin()
    p = np.linspace(0.06, 0.32, 80)
    mu, _ = model.hysteresis.predict(p)
    mu_true = ops.pcpi(p, twin.hyst_r_bar, twin.hyst_w, twin.hyst_q)[0] * (1 + twin.creep_gain)
    err = np.abs(model.workspace(mu) - twin.map_mm(mu_true))
    assert err.max() < 5.0, err.max(axis=0)
