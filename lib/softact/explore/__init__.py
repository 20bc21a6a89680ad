"""The notebooks' interactive explorers: plain view, plot and description functions.

Every explorer is three functions: a *view* from the explorer's inputs to a small frozen result,
a *plot* from that result to a matplotlib figure, and a one-line *description* of it. The
notebooks call them once with their default inputs and show the figure (that is all a batch run
under papermill or nbval does: no widget ever runs), and in JupyterLab :func:`explorer` wires the
same functions to ipywidgets controls, so a slider only changes the inputs.

===========  =====================================================================================
``mpi``      an MPI model from a reversal history (notebook 00): :func:`mpi_view`,
             :func:`plot_mpi_view`, :func:`describe_mpi_view`
``replay``   a recorded controller trial replayed in time (notebook 03): :func:`find_trials`,
             :func:`pick_trial`, :func:`load_replay`, :func:`replay_at`, :func:`plot_replay`,
             :func:`describe_replay`, :func:`replay_renderer`
``grid``     one fit of an MPI grid search against the data (notebook 02): :func:`grid_heat`,
             :func:`grid_cell_view`, :func:`plot_grid_cell`, :func:`describe_grid_cell`,
             :class:`GridSource`, :func:`grid_renderer`, :func:`grid_explorer`
``widgets``  the widget wiring: :func:`explorer`, :func:`figure_digest`, :func:`figure_png`
===========  =====================================================================================

Their public names are re-exported here: the notebooks call them as ``explore.NAME``.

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
