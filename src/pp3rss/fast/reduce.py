"""Compiled reductions of ``pp3rss check`` over a piece of a motion: per limit the first
sample beyond it, the worst sample and the largest used fraction, in one pass over the
samples instead of a dozen numpy passes over (N, K) temporaries.

Each kernel is the numpy reduction of :class:`pp3rss.rig.feasibility.CheckAccumulator`
(``_admissibility_numpy``, ``_series_numpy``) written out sample by sample with the same
operations and the same tie rules (``np.argmax`` / ``np.argmin``: the first extreme sample), so
that the two agree exactly.
"""
from __future__ import annotations

from math import inf

import numpy as np

from .jit import jit


@jit()
def column_extremes(margin, value, limit, closed, need, ratio, scale, first, worst, used,
                    any_used):
    """Admissibility columns of a piece: margin, value, limit (N, K) as
    :class:`pp3rss.admissibility.Admissibility`; closed (N,) bool (every leg closes); need,
    ratio (K,) bool (the column needs a configuration; its used fraction is limit / value,
    else 1 - margin / scale); scale (K,).  Writes first (K,) int64 (first sample with
    margin < 0 where defined, -1 if none), worst (K,) int64 (sample of the smallest margin,
    +inf where undefined; the first such), used (K,) (largest used fraction over the defined
    samples, NaN if one is NaN) and any_used (K,) bool (some sample defined)."""
    n, k = margin.shape
    best = np.empty(k)
    for c in range(k):
        first[c] = -1
        worst[c] = 0
        used[c] = -inf
        any_used[c] = False
        best[c] = inf if need[c] and not closed[0] else margin[0, c]
    for i in range(n):                  # row by row: the arrays' memory order
        for c in range(k):
            if need[c] and not closed[i]:
                continue
            mk = margin[i, c]
            if mk < 0.0 and first[c] < 0:
                first[c] = i
            if mk < best[c]:
                best[c] = mk
                worst[c] = i
            if ratio[c]:
                u = limit[i, c] / value[i, c]
            else:
                u = 1.0 - mk / scale[c]
            u0 = used[c]
            if u0 == u0 and (u != u or u > u0):
                used[c] = u
            any_used[c] = True


@jit()
def series_extremes(qd, qdd, Q, ok, limits, first, worst, peak):
    """Per-sample actuator limits of a piece: qd, qdd, Q (N, 6) (NaN where undefined), ok
    (N,) bool (defined); limits (6, 4) of speed, accel, force/torque, power (NaN: not
    given).  The quantities |q-dot_j|, |q-ddot_j|, |Q_j|, |Q_j q-dot_j|.  Writes first (6, 4)
    int64 (first defined sample beyond the limit, -1 if none), worst (6, 4) int64 (the first
    sample of the largest value, -1 if none defined) and peak (6, 4) (that value)."""
    n = qd.shape[0]
    for j in range(6):
        for s in range(4):
            first[j, s] = -1
            worst[j, s] = -1
            peak[j, s] = 0.0
    for i in range(n):
        if not ok[i]:
            continue
        for j in range(6):
            a, b, f = qd[i, j], qdd[i, j], Q[i, j]
            for s in range(4):
                lim = limits[j, s]
                if lim != lim:
                    continue
                if s == 0:
                    v = abs(a)
                elif s == 1:
                    v = abs(b)
                elif s == 2:
                    v = abs(f)
                else:
                    v = abs(f * a)
                if v > lim and first[j, s] < 0:
                    first[j, s] = i
                if worst[j, s] < 0 or v > peak[j, s]:
                    worst[j, s] = i
                    peak[j, s] = v
