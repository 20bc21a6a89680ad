"""The notebooks' interactive explorers: plain view, plot and description functions.

Every explorer is a *view* from its inputs to a small frozen result, a *plot* of it and a one-line
*description*, which :func:`explorer` wires to widgets. ``mpi``, ``replay`` and ``grid`` are
notebook 00's, 03's and 02's; their public names are re-exported here.

>>> from softact import explore, paper
>>> view = explore.mpi_view(paper.hbma_mpi(), [0.12, 0.0], target_mm=6.0)
>>> explore.describe_mpi_view(view).startswith("after 0 -> 0.12 -> 0 bar")
True
"""

from softact.explore import grid as _grid
from softact.explore import mpi as _mpi
from softact.explore import replay as _replay
from softact.explore import widgets as _widgets
from softact.explore.grid import *  # noqa: F401,F403
from softact.explore.mpi import *  # noqa: F401,F403
from softact.explore.replay import *  # noqa: F401,F403
from softact.explore.widgets import *  # noqa: F401,F403

__all__ = [*_mpi.__all__, *_replay.__all__, *_grid.__all__, *_widgets.__all__]
