"""Identification: polynomial, PI and MPI fits and the grid search of seed 000.

``softact.identify.fit`` holds the single fits, ``softact.identify.moments`` the exact
moment sums for long logs, ``softact.identify.scoring`` errors on raw samples and validation
splits, ``softact.identify.pipeline`` the choice of preprocessing, window and held-out samples,
``softact.identify.grid`` the grid search, ``softact.identify.data`` the data sources; their
public names are re-exported here.
"""

from softact.identify import data as _data
from softact.identify import fit as _fit
from softact.identify import grid as _grid
from softact.identify import moments as _moments
from softact.identify import pipeline as _pipeline
from softact.identify import scoring as _scoring
from softact.identify.data import *  # noqa: F401,F403
from softact.identify.fit import *  # noqa: F401,F403
from softact.identify.grid import *  # noqa: F401,F403
from softact.identify.moments import *  # noqa: F401,F403
from softact.identify.pipeline import *  # noqa: F401,F403
from softact.identify.scoring import *  # noqa: F401,F403

__all__ = (list(_fit.__all__) + list(_grid.__all__) + list(_data.__all__)
           + list(_moments.__all__) + list(_scoring.__all__) + list(_pipeline.__all__))
