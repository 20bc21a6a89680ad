"""Identification: preprocessing, excitation, every fit (P(H), PI, MPI, PC-PI, workspace) and
the grid search.

``softact.identify.preprocess`` reads and preprocesses logs (``softact.identify.units``: the
units of their columns), ``softact.identify.excitation`` makes the input sequences,
``softact.identify.fit`` holds the single fits of seed 000,
``softact.identify.moments`` the exact moment sums for long logs, ``softact.identify.scoring``
errors on raw samples and validation splits, ``softact.identify.pipeline`` the choice of
preprocessing, window and held-out samples, ``softact.identify.grid`` the grid search, and
``softact.identify.pcpi`` and ``softact.identify.workspace`` seed 001's PC-PI and workspace
fits. The public names of the fits, the grid and the pipeline are re-exported here.
"""

from softact.identify import fit as _fit
from softact.identify import grid as _grid
from softact.identify import moments as _moments
from softact.identify import pcpi as _pcpi
from softact.identify import pipeline as _pipeline
from softact.identify import scoring as _scoring
from softact.identify import workspace as _workspace
from softact.identify.fit import *  # noqa: F401,F403
from softact.identify.grid import *  # noqa: F401,F403
from softact.identify.moments import *  # noqa: F401,F403
from softact.identify.pcpi import *  # noqa: F401,F403
from softact.identify.pipeline import *  # noqa: F401,F403
from softact.identify.scoring import *  # noqa: F401,F403
from softact.identify.workspace import *  # noqa: F401,F403

__all__ = (list(_fit.__all__) + list(_grid.__all__) + list(_moments.__all__)
           + list(_scoring.__all__) + list(_pipeline.__all__) + list(_pcpi.__all__)
           + list(_workspace.__all__))
