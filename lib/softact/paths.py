"""Project locations, independent of the current working directory.

In a checkout every location is under its root (:func:`checkout_root`); the installed package
has no ``data/`` and writes under ``./build/``. Notebooks write under ``build/`` unless
``$SOFTACT_FIGURES`` and ``$SOFTACT_REPORT`` (``make run``: the committed ``figures/`` and
``REPRODUCTION.md``) or ``$SOFTACT_OUTPUT`` (figures, results and report under it; the test
run's ``build/ci``) say otherwise; ``$SOFTACT_FIGURES`` and ``$SOFTACT_REPORT`` win.

>>> from softact import paths
>>> (paths.project_root() / "pyproject.toml").is_file()
True
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["checkout_root", "project_root", "package_data_dir", "data_dir", "paper_dir", "runs_dir",
           "figures_dir", "build_dir", "results_dir", "report_dir"]


def checkout_root() -> Path | None:
    """The checkout: ``$SOFTACT_ROOT``, else the folder above this module holding
    ``pyproject.toml`` and ``lib/softact``; ``None`` for an installed package."""
    env = os.environ.get("SOFTACT_ROOT")
    if env:
        return Path(env).resolve()
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "pyproject.toml").is_file() and (parent / "lib" / "softact").is_dir():
            return parent
    return None


def project_root() -> Path:
    """Where outputs are rooted: the checkout (:func:`checkout_root`), else the current folder."""
    return checkout_root() or Path.cwd()


def package_data_dir() -> Path:
    """``softact/data/`` inside the package: the model files and C sources the library ships."""
    return Path(__file__).resolve().parent / "data"


def data_dir() -> Path:
    """``data/`` of the checkout (bundled runs, the papers' tables)."""
    root = checkout_root()
    if root is None:
        raise FileNotFoundError(f"the workbook's data/ (the papers' tables, bundled runs) is in a "
                                f"checkout only, not in the installed package at "
                                f"{Path(__file__).resolve().parent}; set SOFTACT_ROOT to a checkout")
    return root / "data"


def paper_dir() -> Path:
    """``data/paper/``: the seeds' tables as CSV."""
    return data_dir() / "paper"


def runs_dir() -> Path:
    """``data/runs/``: recorded rig runs, one folder each with ``run.json``."""
    return data_dir() / "runs"


def _output(name: str, default: Path) -> Path:
    env = os.environ.get("SOFTACT_OUTPUT")
    path = Path(env).resolve() / name if env else default
    path.mkdir(parents=True, exist_ok=True)
    return path


def _chosen(variable: str, name: str, default: Path) -> Path:
    env = os.environ.get(variable)
    if env:
        path = Path(env).resolve()
        path.mkdir(parents=True, exist_ok=True)
        return path
    return _output(name, default)


def figures_dir() -> Path:
    """Where figures go (created): ``$SOFTACT_FIGURES``, ``$SOFTACT_OUTPUT/figures`` or ``build/figures/``."""
    return _chosen("SOFTACT_FIGURES", "figures", project_root() / "build" / "figures")


def report_dir() -> Path:
    """Where the reproduction report goes (created): ``$SOFTACT_REPORT`` (``make run``: the
    project root, the committed ``REPRODUCTION.md``), ``$SOFTACT_OUTPUT`` or ``build/``."""
    return _chosen("SOFTACT_REPORT", "", project_root() / "build")


def results_dir() -> Path:
    """``build/results/`` (or ``$SOFTACT_OUTPUT/results``; created): what later notebooks read."""
    return _output("results", project_root() / "build" / "results")


def build_dir() -> Path:
    """``build/`` under :func:`project_root` (created)."""
    path = project_root() / "build"
    path.mkdir(parents=True, exist_ok=True)
    return path
