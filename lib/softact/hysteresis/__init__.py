"""Hysteresis and actuator models, their public names re-exported here.

=================  ===========================================================================
``operators``      play, dead-zone, PI, MPI and polynomial-corrected PI operators
``inverses``       Kuhnen's PI inverse, the PC-PI feedback inverse, bisection, exact MPI inverse
``invertibility``  branches, dips, roots and reach of an MPI model; the invertibility report
``workspace``      seed 001's Eq. 2 workspace polynomials and their Eq. 3 search inverse
``models``         the model classes (polynomial, PI, MPI, PC-PI, SBPSA) and their JSON format
=================  ===========================================================================

>>> from softact import hysteresis as hy
>>> y, _ = hy.mpi([0.0, 1.0, 0.0], [0.0, 0.5], [1.0, 0.5])
>>> y.tolist()
[0.0, 1.25, 0.25]
"""

from softact.hysteresis import (inverses as _inverses, invertibility as _invertibility,
                                models as _models, operators as _operators,
                                workspace as _workspace)
from softact.hysteresis.inverses import *  # noqa: F401,F403
from softact.hysteresis.invertibility import *  # noqa: F401,F403
from softact.hysteresis.models import *  # noqa: F401,F403
from softact.hysteresis.operators import *  # noqa: F401,F403
from softact.hysteresis.workspace import *  # noqa: F401,F403

__all__ = [*_operators.__all__, *_inverses.__all__, *_invertibility.__all__, *_workspace.__all__,
           *_models.__all__]
