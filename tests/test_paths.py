"""Where notebooks write: under build/ unless asked otherwise, the committed figures/ only when
asked (make run)."""

from pathlib import Path

from softact import paths


def test_figures_and_results_go_under_build_by_default(monkeypatch, tmp_path):
    monkeypatch.delenv("SOFTACT_FIGURES", raising=False)
    monkeypatch.delenv("SOFTACT_OUTPUT", raising=False)
    monkeypatch.setenv("SOFTACT_ROOT", str(tmp_path))
    assert paths.figures_dir() == tmp_path / "build" / "figures"
    assert paths.results_dir() == tmp_path / "build" / "results"
    assert (tmp_path / "build" / "figures").is_dir() and not (tmp_path / "figures").exists()


def test_softact_output_redirects_both(monkeypatch, tmp_path):
    monkeypatch.delenv("SOFTACT_FIGURES", raising=False)
    monkeypatch.setenv("SOFTACT_OUTPUT", str(tmp_path / "ci"))
    assert paths.figures_dir() == tmp_path / "ci" / "figures"
    assert paths.results_dir() == tmp_path / "ci" / "results"


def test_softact_figures_wins_for_figures(monkeypatch, tmp_path):
    monkeypatch.setenv("SOFTACT_OUTPUT", str(tmp_path / "ci"))
    monkeypatch.setenv("SOFTACT_FIGURES", str(tmp_path / "figs"))
    assert paths.figures_dir() == tmp_path / "figs"
    assert paths.results_dir() == tmp_path / "ci" / "results"


def test_make_run_writes_the_committed_figures():
    makefile = (paths.project_root() / "Makefile").read_text()
    rule = makefile[makefile.index("define notebook_rule"):makefile.index("endef")]  # make run's
    assert "SOFTACT_FIGURES=$(CURDIR)/figures $(BIN)/papermill" in rule
    assert Path(paths.project_root() / "figures").is_dir()
