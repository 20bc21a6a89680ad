"""Paper-style figures and deterministic saving.

``savefig`` writes PNG and PDF without creation dates or software versions, so rerunning a
notebook gives byte-identical files and a ``git diff`` of ``figures/`` shows only real changes.

Examples
--------
>>> import matplotlib
>>> matplotlib.use("Agg")
>>> import matplotlib.pyplot as plt
>>> import tempfile, pathlib
>>> fig, ax = plt.subplots()
>>> _ = ax.plot([0, 1], [0, 1])
>>> out = savefig(fig, "demo", directory=tempfile.mkdtemp())
>>> sorted(p.suffix for p in out)
['.pdf', '.png']
>>> plt.close(fig)
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt

from softact import paths

__all__ = ["savefig", "style"]

_RC = {
    "figure.dpi": 110,
    "savefig.dpi": 150,
    "font.size": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.frameon": False,
    "svg.hashsalt": "softact",
    "pdf.fonttype": 42,
}


def style() -> None:
    """Apply the workbook's figure style (small fonts, light grid) to matplotlib."""
    matplotlib.rcParams.update(_RC)


def savefig(fig: plt.Figure, name: str, directory: str | Path | None = None) -> list[Path]:
    """Save ``fig`` as ``NAME.png`` and ``NAME.pdf``, byte-stable across reruns.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure to save.
    name : str
        File stem, e.g. ``"seed000_fig5_published_mpi"``.
    directory : path, optional
        Target folder; default :func:`softact.paths.figures_dir`.

    Returns
    -------
    list of Path
        The PNG and PDF paths written.
    """
    folder = Path(directory) if directory is not None else paths.figures_dir()
    folder.mkdir(parents=True, exist_ok=True)
    png = folder / f"{name}.png"
    pdf = folder / f"{name}.pdf"
    fig.savefig(png, metadata={"Software": None}, bbox_inches="tight")
    fig.savefig(pdf, metadata={"CreationDate": None, "ModDate": None, "Producer": None,
                               "Creator": None}, bbox_inches="tight")
    return [png, pdf]
