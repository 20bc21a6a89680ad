"""Seed 001's spatial bending pneumatic soft actuator (SBPSA): twin, models, experiments.

=================  ===========================================================================
``twin``           the virtual SBPSA (valve loop, hysteresis, 3-D workspace, per-axis dynamics),
                   a plant object for control loops, and the log file format
``workspace``      Eq. 2 polynomial workspace model, Eq. 3 search inverse with the matrix ``F``
``hysteresis``     Eq. 8-9 PC-PI fit from the Eq. 12 excitation, Eq. 10 inverse, Eq. 13
                   compensator, the SBPSA model file
``experiments``    §3.2-3.4: point-to-point and the sine / triangle (Eq. 18) tracking cases for
                   the four controllers, and their metrics
=================  ===========================================================================

Examples
--------
>>> from softact import sbpsa
>>> sbpsa.A_D_MM.tolist(), [c.name for c in sbpsa.TRIANGLE_CASES][:1]
([35.6, 69.1, -80.5], ['triangle 1'])
"""

from softact.sbpsa.experiments import *  # noqa: F401,F403
from softact.sbpsa.experiments import __all__ as _exp_all
from softact.sbpsa.hysteresis import *  # noqa: F401,F403
from softact.sbpsa.hysteresis import __all__ as _hyst_all
from softact.sbpsa.twin import *  # noqa: F401,F403
from softact.sbpsa.twin import __all__ as _twin_all
from softact.sbpsa.workspace import *  # noqa: F401,F403
from softact.sbpsa.workspace import __all__ as _ws_all

__all__ = [*_twin_all, *_ws_all, *_hyst_all, *_exp_all]
