"""Identification: polynomial, PI and MPI fits and the grid search of seed 000.

``softact.identify.fit`` holds the single fits, ``softact.identify.grid`` the grid search,
``softact.identify.data`` the data sources; their public names are re-exported here.
"""

from softact.identify import data as _data
from softact.identify import fit as _fit
from softact.identify import grid as _grid
from softact.identify.data import *  # noqa: F401,F403
from softact.identify.fit import *  # noqa: F401,F403
from softact.identify.grid import *  # noqa: F401,F403

__all__ = list(_fit.__all__) + list(_grid.__all__) + list(_data.__all__)
