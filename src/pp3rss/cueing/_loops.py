"""The two sequential loops of the cueing filters, compiled with numba when it imports (the
plain Python versions below are the reference and the fallback; both compute the same
floating-point operations in the same order)."""
from __future__ import annotations

import math

import numpy as np


def recurrence(Phi, group, w, x):
    """x[k+1] = Phi[group[k]] x[k] + w[k] for k = 0..K-1, in place (x[0] given)."""
    n = x.shape[1]
    for k in range(w.shape[0]):
        P = Phi[group[k]]
        for i in range(n):
            s = w[k, i]
            for j in range(n):
                s += P[i, j] * x[k, j]
            x[k + 1, i] = s
    return x


def rate_limiter_rk4(target, dt, r, c, out):
    """RK4 of theta' = r tanh(c (theta_d(t) - theta)) per column, theta(0) = 0; target has the
    values at the stage times (2i, 2i+1, 2i+2 for step i of length dt[i]); out (n+1, m)."""
    m = target.shape[1]
    for j in range(m):
        th = 0.0
        out[0, j] = 0.0
        for i in range(dt.shape[0]):
            d0 = target[2 * i, j]
            dm = target[2 * i + 1, j]
            d1 = target[2 * i + 2, j]
            H = dt[i]
            k1 = r * math.tanh(c * (d0 - th))
            k2 = r * math.tanh(c * (dm - th - 0.5 * H * k1))
            k3 = r * math.tanh(c * (dm - th - 0.5 * H * k2))
            k4 = r * math.tanh(c * (d1 - th - H * k3))
            th = th + H / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            out[i + 1, j] = th
    return out


_compiled = None


def compiled():
    """(recurrence, rate_limiter_rk4), compiled by :func:`pp3rss.fast.jit.jit` (numba's cache
    where a directory is writable, uncached where none is; the Python functions without
    numba).  Imported on first use: importing the kernels imports numba."""
    global _compiled
    if _compiled is None:
        from ..fast.jit import jit
        _compiled = (jit()(recurrence), jit()(rate_limiter_rk4))
    return _compiled


def run_recurrence(Phi, group, w, x):
    return compiled()[0](np.ascontiguousarray(Phi), np.ascontiguousarray(group, dtype=np.int64),
                         np.ascontiguousarray(w), x)
