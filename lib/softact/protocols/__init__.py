"""The papers as protocols: their settings, trajectories, cases and controller choices.

``trials`` is the shared trial runner; ``seed000``, ``seed001`` and ``seed002`` hold each paper's
settings, signals, models, controllers and the studies its reproduction rows compute with. Only
this package and :mod:`softact.reproduction` read the papers (:mod:`softact.paper`).
"""

__all__ = ["trials", "seed000", "seed001", "seed002"]
