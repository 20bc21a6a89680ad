"""One OpenBLAS thread (numpy's and scipy's bundled libraries) for a ``with`` block: the fits
factor small matrices hundreds of times, where threads cost more than they save."""

from __future__ import annotations

import contextlib
import ctypes
import glob
import os

import numpy
import scipy

__all__ = ["single_thread_blas"]

_NAMES = [("openblas_set_num_threads", "openblas_get_num_threads"),
          ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
          ("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
          ("openblas_set_num_threads64_", "openblas_get_num_threads64_")]


def _controls() -> list[tuple]:
    found = []
    for package in (numpy, scipy):
        root = os.path.dirname(os.path.dirname(package.__file__))
        libs = glob.glob(os.path.join(root, f"{package.__name__}.libs", "*openblas*"))
        for path in libs:
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            for set_name, get_name in _NAMES:
                if hasattr(lib, set_name) and hasattr(lib, get_name):
                    setter, getter = getattr(lib, set_name), getattr(lib, get_name)
                    setter.argtypes, setter.restype = [ctypes.c_int], None
                    getter.argtypes, getter.restype = [], ctypes.c_int
                    found.append((setter, getter))
                    break
    return found


_CONTROLS: list | None = None


@contextlib.contextmanager
def single_thread_blas():
    """Run the block with one OpenBLAS thread (numpy's and scipy's), then restore."""
    global _CONTROLS
    if _CONTROLS is None:
        _CONTROLS = _controls()
    saved = [(setter, getter()) for setter, getter in _CONTROLS]
    for setter, _ in saved:
        setter(1)
    try:
        yield
    finally:
        for setter, count in saved:
            setter(count)
