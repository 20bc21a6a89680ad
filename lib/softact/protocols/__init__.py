"""The papers as protocols: their settings, trajectories, cases and controller choices.

=================  ===========================================================================
``trials``         the shared trial runner: a controller over a step trajectory on a rig,
                   N trials, each a run folder
``seed000``        seed 000's settings (:class:`~softact.protocols.seed000.Seed000Setup`),
                   trajectories, data sources, models and controllers
``seed001``        seed 001's target, tracking cases, controllers and control loop
``seed002``        seed 002's pressure-loop set-point signals and the tuning of its controllers
=================  ===========================================================================

Each seed's module also holds what the reproduction rows compute with: studies of the paper's own
numbers and models, and summaries of what the notebooks ran. Only this package and
:mod:`softact.reproduction` read the papers (:mod:`softact.paper`).
"""

__all__ = ["trials", "seed000", "seed001", "seed002"]
