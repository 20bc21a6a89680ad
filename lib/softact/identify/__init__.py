"""Identification: logs, preprocessing, excitation, every fit (P(H), PI, MPI, PC-PI, workspace)
and the grid search.

``logs`` reads and validates logs (``units``: the units of their columns), ``preprocess``
preprocesses them, ``excitation`` makes the input sequences, ``fitdata`` holds the rows a fit
runs on, ``fit`` the single fits of seed 000, ``moments`` the exact moment sums for long logs,
``scoring`` errors on raw samples and validation splits, ``pipeline`` the choice of
preprocessing, window and held-out samples, ``grid`` the grid search, and ``pcpi`` and
``workspace`` seed 001's PC-PI and workspace fits. The public names of the fits, the grid and
the pipeline are re-exported here.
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
