"""Project locations, independent of the current working directory.

Notebooks run from ``notebooks/`` under papermill and from anywhere in JupyterLab;
every file they read or write is found through these functions.

In a checkout of the workbook every location is under its root (:func:`checkout_root`). The
installed package (a wheel, outside any checkout) has no ``data/``; what it writes goes under the
current folder (``./build/``), never into the installed package. Files the package itself needs,
the twin's membrane model, ship inside it (:func:`package_data_dir`) and are found the same way in
both.

What notebooks write goes under ``build/`` unless asked otherwise: figures to
``build/figures/``, results (fitted models, tables, logs) to ``build/results/``. So a notebook
rerun by hand (papermill, JupyterLab) never rewrites the committed ``figures/``.

``$SOFTACT_FIGURES``, when set, is the folder figures go to: ``make run`` sets it to the
project's ``figures/``, which it regenerates. ``$SOFTACT_OUTPUT``, when set, redirects figures
and results into ``$SOFTACT_OUTPUT/figures`` and ``$SOFTACT_OUTPUT/results`` (the test run
uses ``build/ci``); ``$SOFTACT_FIGURES`` wins over it for the figures.

>>> from softact import paths
>>> (paths.project_root() / "pyproject.toml").is_file()
True
>>> paths.figures_dir().name
'figures'
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["checkout_root", "project_root", "package_data_dir", "data_dir", "paper_dir", "runs_dir",
           "figures_dir", "build_dir", "results_dir"]


def checkout_root() -> Path | None:
    """The workbook checkout: ``$SOFTACT_ROOT`` if set, else the folder above this module holding
    ``pyproject.toml`` and ``lib/softact``; ``None`` for an installed package outside a checkout."""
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
    """``softact/data/`` inside the package (in a checkout ``lib/softact/data/``): the model files
    the library ships, seed 000's published model as the twin's membrane."""
    return Path(__file__).resolve().parent / "data"


def data_dir() -> Path:
    """``data/`` of the checkout: bundled measurements and the papers' tables. The installed package
    has none: outside a checkout this raises :class:`FileNotFoundError` naming ``SOFTACT_ROOT``."""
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


def figures_dir() -> Path:
    """Where figures go (created on demand): ``$SOFTACT_FIGURES`` (``make run``: the committed
    ``figures/``), else ``$SOFTACT_OUTPUT/figures``, else ``build/figures/``."""
    env = os.environ.get("SOFTACT_FIGURES")
    if env:
        path = Path(env).resolve()
        path.mkdir(parents=True, exist_ok=True)
        return path
    return _output("figures", project_root() / "build" / "figures")


def results_dir() -> Path:
    """``build/results/`` (created on demand): fitted models, grid tables and experiment logs that
    later notebooks read."""
    return _output("results", project_root() / "build" / "results")


def build_dir() -> Path:
    """``build/`` (created on demand) under :func:`project_root`: executed notebooks and
    intermediate results."""
    path = project_root() / "build"
    path.mkdir(parents=True, exist_ok=True)
    return path
