"""Paper-style figures and deterministic saving.

:func:`savefig` writes PNG and PDF without creation dates or software versions, so a rerun gives
byte-identical files. It first :func:`snap` s every plotted data coordinate to ``2**-SNAP_BITS`` of
its axis's span (in the axis's scale), below 0.1 pixel, so that CPU-dependent last bits (OpenCV's
code paths: about 1e-7 relative) change a saved byte only for the rare value near a grid boundary.

>>> import matplotlib
>>> matplotlib.use("Agg")
>>> import matplotlib.pyplot as plt
>>> import tempfile
>>> fig, ax = plt.subplots()
>>> _ = ax.plot([0, 1], [0, 1 + 1e-12])
>>> out = savefig(fig, "demo", directory=tempfile.mkdtemp())
>>> sorted(p.suffix for p in out), ax.lines[0].get_ydata().tolist()
(['.pdf', '.png'], [0.0, 1.0])
>>> plt.close(fig)
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import matplotlib.scale
import matplotlib.transforms
import numpy as np
from matplotlib import colors as mcolors
from matplotlib.collections import QuadMesh
from matplotlib.image import AxesImage
from matplotlib.patches import Polygon, Rectangle
from matplotlib.path import Path as MplPath
from matplotlib.text import Annotation, Text

from softact import paths

__all__ = ["savefig", "style", "snap", "SNAP_BITS"]

#: Plotted data are rounded to 2**-SNAP_BITS of their axis's data span before saving.
SNAP_BITS = 14

_RC = {
    "figure.dpi": 110,
    "savefig.dpi": 150,
    "font.size": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.frameon": False,
    "svg.hashsalt": "softact",
    "pdf.fonttype": 42,
}


def style() -> None:
    """Apply the workbook's figure style (small fonts, light grid) to matplotlib."""
    matplotlib.rcParams.update(_RC)


class _Grid:
    """Rounding of one axis: to its scale, onto multiples of a power-of-two fraction of the span, back."""

    def __init__(self, scale, lo: float, hi: float):
        self.fwd, self.inv = scale, scale.inverted()
        with np.errstate(all="ignore"):
            a, b = (float(v) for v in self.fwd.transform(np.array([lo, hi], dtype=float)))
        span = abs(b - a) if np.isfinite(a) and np.isfinite(b) else 0.0
        if not span > 0:
            m = max(abs(a), abs(b)) if np.isfinite(a) and np.isfinite(b) else 0.0
            span = m if m > 0 else 1.0
        self.step = 2.0 ** (math.floor(math.log2(span)) - SNAP_BITS)

    def __call__(self, values) -> np.ndarray:
        mask = np.ma.getmask(values) if np.ma.isMaskedArray(values) else None
        v = np.array(np.ma.getdata(values), dtype=float)
        if v.size == 0:
            return v
        with np.errstate(all="ignore"):
            t = self.fwd.transform(v.reshape(-1)).reshape(v.shape)
            q = np.round(t / self.step) * self.step
            out = self.inv.transform(q.reshape(-1)).reshape(v.shape)
        keep = ~np.isfinite(t)                    # NaN, inf, and values outside a log scale
        out[keep] = v[keep]
        return out if mask is None or mask is np.ma.nomask else np.ma.array(out, mask=mask)


def _grids(ax) -> tuple[_Grid, _Grid]:
    lim = ax.dataLim
    gx = _Grid(ax.xaxis.get_transform(), *(lim.intervalx if np.isfinite(lim.intervalx).all()
                                           else ax.get_xlim()))
    gy = _Grid(ax.yaxis.get_transform(), *(lim.intervaly if np.isfinite(lim.intervaly).all()
                                           else ax.get_ylim()))
    return gx, gy


def _which(ax, transform) -> tuple[bool, bool]:
    """Whether the x and y coordinates under ``transform`` are data coordinates of ``ax``."""
    try:
        return tuple(bool(b) for b in transform.contains_branch_seperately(ax.transData))
    except (ValueError, AttributeError):
        return (False, False)


def _xy(xy, ox, oy, gx, gy) -> np.ndarray:
    xy = np.array(xy, dtype=float, copy=True)
    if xy.size:
        if ox:
            xy[..., 0] = gx(xy[..., 0])
        if oy:
            xy[..., 1] = gy(xy[..., 1])
    return xy


def _norm_grid(norm) -> _Grid | None:
    if norm is None or norm.vmin is None or norm.vmax is None:
        return None
    scale = (matplotlib.scale.LogTransform(10) if isinstance(norm, mcolors.LogNorm)
             else matplotlib.transforms.IdentityTransform())
    return _Grid(scale, float(norm.vmin), float(norm.vmax))


def _snap_mappable(artist) -> None:
    norm = artist.norm
    g = _norm_grid(norm)
    if g is None:
        return
    arr = artist.get_array()
    if arr is not None and np.issubdtype(np.asarray(arr).dtype, np.floating):
        data = np.ma.getdata(arr)
        snapped = np.ma.array(g(data), mask=np.ma.getmaskarray(arr))
        artist.set_array(snapped)
    norm.vmin, norm.vmax = (float(v) for v in g([norm.vmin, norm.vmax]))


def _snap_2d(ax) -> None:
    gx, gy = _grids(ax)
    for line in ax.get_lines():
        ox, oy = _which(ax, line.get_transform())
        x, y = line.get_xdata(orig=False), line.get_ydata(orig=False)
        if np.issubdtype(np.asarray(x).dtype, np.number) and np.issubdtype(np.asarray(y).dtype,
                                                                           np.number):
            line.set_data(gx(x) if ox else x, gy(y) if oy else y)
    for coll in ax.collections:
        ox, oy = _which(ax, coll.get_offset_transform())
        offsets = coll.get_offsets()
        if len(offsets) and (ox or oy):
            coll.set_offsets(_xy(offsets, ox, oy, gx, gy))
        px, py = _which(ax, coll.get_transform())
        if isinstance(coll, QuadMesh):
            if px or py:
                coll._coordinates = _xy(coll._coordinates, px, py, gx, gy)
        elif (px or py) and coll.get_paths():
            coll._paths = [MplPath(_xy(p.vertices, px, py, gx, gy), p.codes)
                           for p in coll.get_paths()]
            coll.stale = True
        if coll.get_array() is not None:
            _snap_mappable(coll)
    for image in ax.images:
        if isinstance(image, AxesImage):
            _snap_mappable(image)
            ext = image.get_extent()
            image.set_extent([*gx(ext[:2]), *gy(ext[2:])])
    for patch in ax.patches:
        ox, oy = _which(ax, patch.get_transform())
        if not (ox or oy):
            continue
        if isinstance(patch, Rectangle):
            x0, y0 = patch.get_xy()
            x1, y1 = x0 + patch.get_width(), y0 + patch.get_height()
            (x0, x1), (y0, y1) = (gx([x0, x1]) if ox else (x0, x1)), (gy([y0, y1]) if oy else (y0, y1))
            patch.set_xy((x0, y0))
            patch.set_width(x1 - x0)
            patch.set_height(y1 - y0)
        elif isinstance(patch, Polygon):
            patch.set_xy(_xy(patch.get_xy(), ox, oy, gx, gy))
    for text in ax.texts:
        if isinstance(text, Annotation):
            if text.xycoords == "data":
                text.xy = tuple(_xy([text.xy], True, True, gx, gy)[0])
            if text.anncoords == "data":
                text.xyann = tuple(_xy([text.xyann], True, True, gx, gy)[0])
            continue
        if isinstance(text, Text):
            ox, oy = _which(ax, text.get_transform())
            if ox or oy:
                text.set_position(tuple(_xy([text.get_position()], ox, oy, gx, gy)[0]))
    for get, put, g in ((ax.get_xlim, ax.set_xlim, gx), (ax.get_ylim, ax.set_ylim, gy)):
        lo, hi = get()
        put(*(float(v) for v in g([lo, hi])))


def _snap_3d(ax) -> None:
    lims = [ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d()]
    ident = matplotlib.transforms.IdentityTransform()
    grids = [_Grid(ident, *lim) for lim in lims]
    for line in ax.get_lines():
        verts = getattr(line, "_verts3d", None)
        if verts is not None:
            line._verts3d = tuple(g(v) for g, v in zip(grids, verts))
    for coll in ax.collections:
        offsets = getattr(coll, "_offsets3d", None)
        if offsets is not None:
            coll._offsets3d = tuple(g(v) for g, v in zip(grids, offsets))
    for (get, put), g in zip(((ax.get_xlim3d, ax.set_xlim3d), (ax.get_ylim3d, ax.set_ylim3d),
                              (ax.get_zlim3d, ax.set_zlim3d)), grids):
        lo, hi = get()
        put(*(float(v) for v in g([lo, hi])))


def snap(fig: plt.Figure) -> plt.Figure:
    """Round every plotted data coordinate of ``fig``, in place, to ``2**-SNAP_BITS`` of its axis's span.

    >>> fig, ax = plt.subplots()
    >>> _ = ax.plot([0.0, 2.0], [0.0, 0.3 + 1e-9])
    >>> snap(fig).axes[0].lines[0].get_ydata().tolist()     # 0.3 to a grid of 2**-16
    [0.0, 0.3000030517578125]
    >>> plt.close(fig)
    """
    axes, todo = [], list(fig.axes)
    while todo:                                    # inset axes are children of their parent
        ax = todo.pop(0)
        axes.append(ax)
        todo += [c for c in getattr(ax, "child_axes", []) if c not in axes]
    for ax in axes:
        if hasattr(ax, "get_zlim3d"):
            _snap_3d(ax)
        else:
            _snap_2d(ax)
    for ax in axes:
        cb = getattr(ax, "_colorbar", None)
        if cb is not None:
            cb.update_normal(cb.mappable)
    return fig


def savefig(fig: plt.Figure, name: str, directory: str | Path | None = None) -> list[Path]:
    """Save ``fig`` (:func:`snap` first, in place) as ``NAME.png`` and ``NAME.pdf`` in ``directory``
    (default :func:`softact.paths.figures_dir`), byte-stable across reruns and machines."""
    folder = Path(directory) if directory is not None else paths.figures_dir()
    folder.mkdir(parents=True, exist_ok=True)
    png = folder / f"{name}.png"
    pdf = folder / f"{name}.pdf"
    snap(fig)
    fig.savefig(png, metadata={"Software": None}, bbox_inches="tight")
    fig.savefig(pdf, metadata={"CreationDate": None, "ModDate": None, "Producer": None,
                               "Creator": None}, bbox_inches="tight")
    return [png, pdf]
