"""The publishing configuration: the Binder files reproduce make env, the book's sources are
assembled from the executed notebooks (book/build.py; make book and make book-check build and
open the real thing), every bundled data file has a note of its source and licence."""

import importlib.util
import re
import tomllib

import pytest

from softact import paths

ROOT = paths.project_root()


def _book():
    spec = importlib.util.spec_from_file_location("book_build", ROOT / "book" / "build.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _env_recipe() -> list[str]:
    makefile = (ROOT / "Makefile").read_text()
    recipe = makefile[makefile.index("$(STAMP): environment.lock"):makefile.index("@touch $(STAMP)")]
    # uv's pip interface, written as pip's (Binder installs with pip)
    return [line.strip().replace(" --python $(BIN)/python", "")
            .replace("$(BIN)/uv pip", "python -m pip").replace("$(BIN)/python", "python")
            for line in recipe.splitlines()[1:]]


def test_binder_postbuild_is_make_env():
    """postBuild installs the lock as it stands (pip --no-deps: as uv pip sync does, nothing
    resolved), then softact editable and the kernel, as make env's recipe does."""
    postbuild = (ROOT / "binder" / "postBuild").read_text().splitlines()
    steps = [ln for ln in postbuild if ln.startswith("python ")]
    env = [re.sub(r" --quiet| >/dev/null", "", ln) for ln in _env_recipe()
           if "-e ." in ln or "ipykernel install" in ln]
    assert steps[0] == "python -m pip install --no-deps --require-hashes -r environment.lock"
    assert any(ln.startswith("python -m pip sync ") and "--require-hashes" in ln
               and ln.endswith(" environment.lock") for ln in _env_recipe())
    assert steps[1:] == env and len(env) == 2
    assert (ROOT / "binder" / "postBuild").stat().st_mode & 0o100, "postBuild must be executable"
    assert not (ROOT / "binder" / "requirements.txt").exists(), \
        "repo2docker would pip-install it with dependency resolution"


def test_binder_runtime_is_the_python_pyproject_requires():
    requires = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["requires-python"]
    runtime = (ROOT / "binder" / "runtime.txt").read_text().strip()
    assert requires == f"=={runtime.removeprefix('python-')}.*"


@pytest.fixture()
def executed(tmp_path):
    """A run folder with an (empty) executed copy of every notebook and a report."""
    run = tmp_path / "run"
    run.mkdir()
    for nb in (ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"):
        (run / nb.name).write_text(f'{{"cells": [], "name": "{nb.stem}"}}')
    report = tmp_path / "REPRODUCTION.md"
    report.write_text("# Reproduction report\n")
    return run, report


def test_book_sources_are_the_executed_notebooks_readme_report_docs(executed):
    run, report = executed
    files = _book().sources(run, report)
    stems = sorted(p.stem for p in (ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))
    assert files[f"notebooks/{stems[0]}.ipynb"] == (run / f"{stems[0]}.ipynb").read_bytes()
    assert files["REPRODUCTION.md"] == b"# Reproduction report\n"
    assert {f"docs/{d.name}" for d in (ROOT / "docs").glob("*.md")} <= set(files)
    index = files["index.md"].decode()
    assert index.startswith((ROOT / "README.md").read_text())
    for entry in [f"notebooks/{s}" for s in stems] + ["REPRODUCTION", "api", "docs/ARCHITECTURE"]:
        assert f"\n{entry}\n" in index, entry


def test_book_refuses_a_notebook_not_executed(executed):
    run, report = executed
    missing = sorted(run.glob("*.ipynb"))[-1]
    missing.unlink()
    with pytest.raises(FileNotFoundError, match=missing.name):
        _book().sources(run, report)
    report.unlink()
    with pytest.raises(FileNotFoundError, match="REPRODUCTION.md"):
        _book().sources(run, report)


def test_book_sync_rewrites_only_what_changed(tmp_path):
    book = _book()
    src = tmp_path / "src"
    book.sync({"a.md": b"a", "d/b.md": b"b"}, src)
    (src / "api").mkdir()
    (src / "api" / "softact.rst").write_text("generated")
    stamp = (src / "a.md").stat().st_mtime_ns
    book.sync({"a.md": b"a", "d/c.md": b"c"}, src)
    assert (src / "a.md").stat().st_mtime_ns == stamp
    assert not (src / "d" / "b.md").exists() and (src / "d" / "c.md").read_bytes() == b"c"
    assert (src / "api" / "softact.rst").is_file()


def _book_check(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "tests" / "ui"))      # book_check imports browser
    spec = importlib.util.spec_from_file_location("book_check", ROOT / "tests" / "ui" / "book_check.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_book_check_finds_broken_internal_links(monkeypatch, tmp_path):
    check = _book_check(monkeypatch)
    for rel in ("index.html", "notebooks/00.html", "_static/x.html", "_images/a.png"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("")
    assert check.pages(tmp_path) == ["index.html", "notebooks/00.html"]
    base = "http://127.0.0.1:1/"
    ids = {"index.html": {"top"}, "notebooks/00.html": {"fig-1"}}
    good = [base, base + "index.html#top", base + "notebooks/00.html#fig-1", base + "_images/a.png",
            "https://doi.org/10.3390/act14080399#x"]
    assert check.link_problems({"index.html": good}, ids, tmp_path, base) == []
    bad = [base + "notebooks/01.html", base + "notebooks/00.html#fig-2", base + "api/"]
    problems = check.link_problems({"index.html": bad}, ids, tmp_path, base)
    assert [p.split(": link to ")[1].split(",")[0] for p in problems] == \
        ["notebooks/01.html", "notebooks/00.html#fig-2", "api/index.html"]


def test_browser_checks_report_failures_and_leftovers(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "tests" / "ui"))
    import browser

    assert browser.describe(browser.Failure("page x: no image")) == "page x: no image"
    assert browser.describe(KeyError("k")) == "KeyError: 'k'"
    assert browser.with_leftovers(None, []) is None
    assert browser.with_leftovers("bad", []) == "bad"
    assert browser.with_leftovers(None, ["pid 7"]) == "still running after cleanup: pid 7"
    assert browser.with_leftovers("bad", ["pid 7", "pid 8"]) == \
        "bad; still running after cleanup: pid 7, pid 8"


def test_every_data_folder_says_where_its_files_come_from_and_their_licence():
    """Each folder of data/ that holds files has a README.md or SOURCE note naming their source
    and licence (a folder's note may cover its subfolders, as data/runs/README.md does)."""
    missing = []
    for folder in sorted(p for p in (ROOT / "data").rglob("*") if p.is_dir()):
        if not any(f.is_file() for f in folder.iterdir()):
            continue
        notes = [f for d in (folder, *folder.parents) if d != ROOT.parent
                 for f in d.glob("*") if f.is_file() and re.match(r"(README|SOURCE)", f.name)
                 and ROOT / "data" in (d, *d.parents)]
        text = " ".join(f.read_text().lower() for f in notes)
        if not notes or "licen" not in text:
            missing.append(str(folder.relative_to(ROOT)))
    assert missing == []

