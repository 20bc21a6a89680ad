"""Widget wiring of the explorers: :func:`explorer` redraws a render function's figure on every
change of a control, as a PNG image with a state line a browser test reads.
"""

from __future__ import annotations

import hashlib
import html
import io
from typing import Callable

import numpy as np
from matplotlib.figure import Figure

__all__ = ["explorer", "figure_digest", "figure_png", "STATE_CLASS"]

#: CSS class of the element in which :func:`explorer` writes its current state.
STATE_CLASS = "softact-explorer-state"


def figure_digest(fig: Figure) -> str:
    """Short hash of the data a figure draws: every line's points and every patch's path.

    >>> ax = Figure().subplots()
    >>> line, = ax.plot([0, 1], [0, 1])
    >>> a = figure_digest(ax.figure)
    >>> line.set_ydata([0, 2])
    >>> a == figure_digest(ax.figure), len(a)
    (False, 12)
    """
    h = hashlib.sha1()
    for ax in fig.axes:
        for line in ax.lines:
            h.update(np.ascontiguousarray(line.get_xydata(), dtype=np.float64).tobytes())
        for patch in ax.patches:
            xy = patch.get_patch_transform().transform(patch.get_path().vertices)
            h.update(np.ascontiguousarray(xy, dtype=np.float64).tobytes())
    return h.hexdigest()[:12]


def figure_png(fig: Figure) -> bytes:
    """The figure as PNG bytes, cropped as a notebook shows it; a pyplot figure is closed."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def explorer(render: Callable[..., tuple[Figure, str]], controls: dict, *, name: str,
             rows: list | None = None):
    """Wire ipywidgets controls to ``render(**values) -> (figure, text)``: every change of a value
    redraws (a ``ValueError`` it raises is shown instead of the figure).

    ``rows`` lays the controls out by key, one list per row (a row may hold other widgets, e.g. a
    ``Play``). Returns a ``VBox``: the controls, a state line (:data:`STATE_CLASS`, with
    ``data-count`` and ``data-digest``) and the figure; ``draw()`` redraws.

    The figure is an ``ipywidgets.Image``, not an ``Output``: a batch client mimics an ``Output`` by
    writing to the kernel while waiting for the cell's reply and now and then never sees the reply.
    """
    import ipywidgets as widgets

    image = widgets.Image(format="png")
    state = widgets.HTML()
    state.add_class(STATE_CLASS)
    layout = rows or [list(controls)]
    box = widgets.VBox([*(widgets.HBox([controls[k] if isinstance(k, str) else k for k in row])
                          for row in layout), state, image])
    box.add_class(f"softact-explorer-{name}")
    box.count, box.last, box.digest = 0, None, ""

    def draw(_change=None) -> None:
        values = {key: ctrl.value for key, ctrl in controls.items()}
        box.count += 1
        try:
            fig, text = render(**values)
        except ValueError as exc:
            fig, text = None, f"cannot draw: {exc}"
        box.digest = "" if fig is None else figure_digest(fig)
        image.value = b"" if fig is None else figure_png(fig)
        box.last = values
        state.value = (f'<div data-explorer="{html.escape(name)}" data-count="{box.count}" '
                       f'data-digest="{box.digest}">{html.escape(text)}</div>')

    for ctrl in controls.values():
        ctrl.observe(draw, names="value")
    box.draw = draw
    draw()
    return box
