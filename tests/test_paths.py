"""Where notebooks write: under build/ unless asked otherwise, the committed figures/ and
REPRODUCTION.md only when asked (make run)."""

from pathlib import Path

import pytest

from softact import paths


def test_figures_results_and_report_go_under_build_by_default(monkeypatch, tmp_path):
    for name in ("SOFTACT_FIGURES", "SOFTACT_REPORT", "SOFTACT_OUTPUT"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("SOFTACT_ROOT", str(tmp_path))
    assert paths.figures_dir() == tmp_path / "build" / "figures"
    assert paths.results_dir() == tmp_path / "build" / "results"
    assert paths.report_dir() == tmp_path / "build"      # not the committed REPRODUCTION.md's root
    assert (tmp_path / "build" / "figures").is_dir() and not (tmp_path / "figures").exists()


def test_softact_output_redirects_all_three(monkeypatch, tmp_path):
    monkeypatch.delenv("SOFTACT_FIGURES", raising=False)
    monkeypatch.delenv("SOFTACT_REPORT", raising=False)
    monkeypatch.setenv("SOFTACT_OUTPUT", str(tmp_path / "ci"))
    assert paths.figures_dir() == tmp_path / "ci" / "figures"
    assert paths.results_dir() == tmp_path / "ci" / "results"
    assert paths.report_dir() == tmp_path / "ci"


def test_softact_figures_and_report_win(monkeypatch, tmp_path):
    monkeypatch.setenv("SOFTACT_OUTPUT", str(tmp_path / "ci"))
    monkeypatch.setenv("SOFTACT_FIGURES", str(tmp_path / "figs"))
    monkeypatch.setenv("SOFTACT_REPORT", str(tmp_path / "report"))
    assert paths.figures_dir() == tmp_path / "figs"
    assert paths.report_dir() == tmp_path / "report" and (tmp_path / "report").is_dir()
    assert paths.results_dir() == tmp_path / "ci" / "results"


def test_make_run_writes_the_committed_figures_and_report():
    makefile = (paths.project_root() / "Makefile").read_text()
    rule = makefile[makefile.index("define notebook_rule"):makefile.index("endef")]  # make run's
    assert "SOFTACT_FIGURES=$(CURDIR)/figures SOFTACT_REPORT=$(CURDIR) $(BIN)/papermill" in rule
    assert Path(paths.project_root() / "figures").is_dir()
    assert Path(paths.project_root() / "REPRODUCTION.md").is_file()


def _installed(monkeypatch, tmp_path):
    """paths as in a wheel installed outside any checkout, run from ``tmp_path / "work"``."""
    site = tmp_path / "site-packages" / "softact"
    site.mkdir(parents=True)
    monkeypatch.setattr(paths, "__file__", str(site / "paths.py"))
    for name in ("SOFTACT_ROOT", "SOFTACT_FIGURES", "SOFTACT_REPORT", "SOFTACT_OUTPUT"):
        monkeypatch.delenv(name, raising=False)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    return site, work


def test_installed_package_writes_under_the_current_folder(monkeypatch, tmp_path):
    site, work = _installed(monkeypatch, tmp_path)
    assert paths.checkout_root() is None and paths.project_root() == work
    assert paths.figures_dir() == work / "build" / "figures"
    assert paths.results_dir() == work / "build" / "results"
    assert paths.build_dir() == work / "build" == paths.report_dir()
    assert paths.package_data_dir() == site / "data"
    assert not any(p.name == "build" for p in (tmp_path / "site-packages").rglob("*"))


def test_installed_package_has_no_workbook_data(monkeypatch, tmp_path):
    _installed(monkeypatch, tmp_path)
    with pytest.raises(FileNotFoundError, match="SOFTACT_ROOT"):
        paths.paper_dir()


def test_softact_root_names_the_checkout(monkeypatch, tmp_path):
    monkeypatch.setenv("SOFTACT_ROOT", str(tmp_path))
    assert paths.checkout_root() == tmp_path and paths.data_dir() == tmp_path / "data"


def test_the_membrane_model_ships_as_package_data():
    """The twin's model file is in the package folder and declared as package data for the wheel."""
    import tomllib

    from softact.plants import hbma

    assert (paths.package_data_dir() / hbma.DEFAULT_MEMBRANE).is_file()
    pyproject = tomllib.loads((paths.project_root() / "pyproject.toml").read_text())
    declared = pyproject["tool"]["setuptools"]["package-data"]["softact"]
    assert hbma.DEFAULT_MEMBRANE.endswith(".json") and "data/*.json" in declared
