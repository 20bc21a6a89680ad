"""Identification: logs, preprocessing, input sequences, seed 000's fits and grid search,
seed 001's fits (``pcpi``, ``workspace``); the fits', grid's and pipeline's names re-exported."""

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
