"""Checks for the notebooks' parameters (the cell tagged ``parameters``, ``params/*.yaml``).

papermill's ``-p NAME VALUE`` passes a list as text (``'["half"]'``); :func:`list_parameter`
accepts a list or the text of a JSON or YAML one, and stops with a message naming the parameter
for anything else.

>>> list_parameter("controllers", "[poly, mpi]", choices=("poly", "mpi", "mpi+pid"))
['poly', 'mpi']
"""

from __future__ import annotations

from collections.abc import Sequence

import yaml

__all__ = ["list_parameter"]


def _fix(name: str) -> str:
    return f"with papermill pass a list as YAML: -y '{name}: [a, b]', or put it in a -f file"


def list_parameter(name: str, value, *, kind: type = str, choices: Sequence | None = None,
                   length: int | None = None, allow_empty: bool = False) -> list:
    """The list a notebook parameter holds, from a list or from the text of one.

    Every item of type ``kind`` (``str``, ``int`` or ``float``; ints become floats), one of
    ``choices`` when given, ``length`` items when given, at least one unless ``allow_empty``.
    """
    given = value
    if isinstance(value, str):
        try:
            value = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise ValueError(f"parameter {name}: {given!r} is not a list ({exc.__class__.__name__}"
                             f"); {_fix(name)}") from None
        if not isinstance(value, list):
            raise ValueError(f"parameter {name}: expected a list, got the text {given!r}; "
                             f"{_fix(name)}")
    if not isinstance(value, (list, tuple)):
        raise ValueError(f"parameter {name}: expected a list, got {type(given).__name__} "
                         f"{given!r}; {_fix(name)}")
    items = []
    for i, item in enumerate(value):
        ok = (isinstance(item, (int, float)) and not isinstance(item, bool) if kind is float
              else isinstance(item, kind) and not (kind is int and isinstance(item, bool)))
        if not ok:
            raise ValueError(f"parameter {name}: item {i} ({item!r}): expected {kind.__name__}, "
                             f"got {type(item).__name__}, in {given!r}")
        item = float(item) if kind is float else item
        if choices is not None and item not in choices:
            raise ValueError(f"parameter {name}: item {i} ({item!r}) is not one of "
                             f"{list(choices)}")
        items.append(item)
    if not items and not allow_empty:
        raise ValueError(f"parameter {name}: the list is empty")
    if length is not None and len(items) != length:
        raise ValueError(f"parameter {name}: expected {length} items, got {len(items)}: {given!r}")
    return items
