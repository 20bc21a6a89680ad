"""The papers as protocols: their settings, trajectories, cases and controller choices.

``trials`` is the shared trial runner (a controller over a step trajectory on a rig, N trials);
``seed000``, ``seed001`` and ``seed002`` hold each paper's settings, signals, models and
controllers, and what its reproduction rows compute with (studies of the paper's own numbers,
summaries of what the notebooks ran). Only this package and :mod:`softact.reproduction` read the
papers (:mod:`softact.paper`).
"""

__all__ = ["trials", "seed000", "seed001", "seed002"]
