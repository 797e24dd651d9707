"""Which implementation computes: the compiled kernels of :mod:`pp3rss.fast` or the numpy
reference.

Every function that has both takes ``backend``: "auto" (the compiled kernels where numba is
present, else numpy), "numba" (the kernels; an error without numba) or "numpy" (the
reference).  :func:`backend_module` turns it into the module to call (or None for numpy).
pp3rss.fast, which loads numba, is imported on the first call that needs it.
"""
from __future__ import annotations

from .errors import MissingExtraError

_fast = None   # pp3rss.fast once imported, False if numba is unavailable

BACKENDS = ("auto", "numba", "numpy")


def _fast_module():
    """The compiled backend :mod:`pp3rss.fast`, imported on first use; None without numba."""
    global _fast
    if _fast is None:
        try:
            from . import fast          # heavy (numba): on the first call that needs it
            _fast = fast if fast.available() else False
        except ImportError:
            _fast = False
    return _fast or None


def backend_module(backend):
    """The compiled module for ``backend`` ("auto", "numba" or "numpy"), or None for the numpy
    reference ("numpy", or "auto" without numba); "numba" without numba is an error."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r} (auto, numba or numpy)")
    fast = None if backend == "numpy" else _fast_module()
    if fast is None and backend == "numba":
        raise MissingExtraError("backend 'numba' needs numba: pip install numba")
    return fast
