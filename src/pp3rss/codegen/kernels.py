"""The one kernel of the generated C that the package's compiled kernels have no single-pose
version of: the admissibility of one pose reduced to its smallest normalised margin.

It calls the batch kernel :func:`pp3rss.fast.admissibility.evaluate` on one pose (the C
translation sets that kernel's chunk width to 1, so that its buffers hold one pose) and reduces
the margins as :attr:`pp3rss.admissibility.Admissibility.worst` does (margin / scale, the
smallest, NaN if any is NaN).  Plain Python: it runs as it is (calling the numba kernel), which
the tests compare with the reference, and it is translated into C with the kernels.
"""
from __future__ import annotations

from math import isfinite

import numpy as np

from ..fast.admissibility import evaluate
from ..fast.geometry import nan_min
from ..fast.jit import LEG_UNREACHABLE, NONFINITE

#: status bit of :func:`admissible_one`: a stroke, cone or clearance margin is negative
OUTSIDE_LIMIT = 128


def admissible_one(c, cols, kind, scale, tol, pose, worst):
    """Admissibility of one pose (6,) [m, rad]: the smallest normalised margin into worst (1,)
    (>= 0 iff admissible), and a status, 0 iff admissible: the bit ``kind[k]`` of each column k
    whose margin is negative (UNREACHABLE for reach, SINGULAR for singularity, OUTSIDE_LIMIT
    for the others), LEG_UNREACHABLE << i for each leg i that cannot close, NONFINITE for a pose
    that is not finite.

    c, cols, tol : the arguments of :func:`pp3rss.fast.admissibility.evaluate`; kind (K,) int,
    scale (K,) the normalisation of each of the K columns (:class:`Admissibility`'s scale)."""
    P = np.empty((1, 6))
    for i in range(6):
        P[0, i] = pose[i]
    margin = np.empty((1, cols.shape[0]))
    value = np.empty((1, cols.shape[0]))
    limit = np.empty((1, cols.shape[0]))
    reachable = np.empty((1, 3), dtype=np.bool_)
    qout = np.empty((1, 6))
    type1 = np.empty((1, 3))
    type2 = np.empty(1)
    euler = np.empty(1)
    evaluate(c, cols, tol, P, P, False, margin, value, limit, reachable, qout, type1, type2,
             euler)
    w = np.inf
    status = 0
    for k in range(cols.shape[0]):
        w = nan_min(w, margin[0, k] / scale[k])
        if margin[0, k] < 0.0:
            status |= kind[k]
    for i in range(3):
        if not reachable[0, i]:
            status |= LEG_UNREACHABLE << i
    if not isfinite(pose[0] + pose[1] + pose[2] + pose[3] + pose[4] + pose[5]):
        status |= NONFINITE
    worst[0] = w
    return status
