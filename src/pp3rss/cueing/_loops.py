"""The sequential loops of the cueing filters, compiled with numba when it imports (the plain
Python versions below are the reference and the fallback; both compute the same floating-point
operations in the same order).  The per-step FOH discretisation is the live loop's
(:func:`pp3rss.cueing._online_kernels.foh_steps`): one exponential for both."""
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


def recurrence_foh(Phi, G0, G1, group, u, x):
    """x[k+1] = Phi[g] x[k] + G0[g] u[k] + G1[g] u[k+1], g = group[k], for k = 0..K-1, in place
    (x[0] given): :func:`recurrence` with its input term formed here, not as (K, n, m) arrays
    of the step's matrices per sample (a jittered clock's)."""
    n = x.shape[1]
    m = u.shape[1]
    for k in range(x.shape[0] - 1):
        g = group[k]
        for i in range(n):
            s = 0.0
            for j in range(m):
                s += G0[g, i, j] * u[k, j] + G1[g, i, j] * u[k + 1, j]
            for j in range(n):
                s += Phi[g, i, j] * x[k, j]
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
    """(recurrence, rate_limiter_rk4, foh_steps, recurrence_foh), compiled by :func:`pp3rss.fast.jit.jit` (numba's cache
    where a directory is writable, uncached where none is; the Python functions without
    numba).  Imported on first use: importing the kernels imports numba."""
    global _compiled
    if _compiled is None:
        from ..fast.jit import jit
        from ._online_kernels import foh_steps      # the live loop's exponential, per step
        _compiled = (jit()(recurrence), jit()(rate_limiter_rk4), foh_steps,
                     jit()(recurrence_foh))
    return _compiled


def run_recurrence(Phi, group, w, x):
    return compiled()[0](np.ascontiguousarray(Phi), np.ascontiguousarray(group, dtype=np.int64),
                         np.ascontiguousarray(w), x)


def run_recurrence_foh(Phi, G0, G1, group, u, x):
    return compiled()[3](np.ascontiguousarray(Phi), np.ascontiguousarray(G0),
                         np.ascontiguousarray(G1), np.ascontiguousarray(group, dtype=np.int64),
                         np.ascontiguousarray(u), x)


def run_foh_steps(A, B, steps):
    """(Phi, G0, G1) (K, n, n), (K, n, m) x 2 of the FOH discretisation at every step (K,)."""
    n, m = A.shape[0], B.shape[1]
    K = steps.shape[0]
    Phi, G0, G1 = np.empty((K, n, n)), np.empty((K, n, m)), np.empty((K, n, m))
    compiled()[2](np.ascontiguousarray(A, dtype=float), np.ascontiguousarray(B, dtype=float),
                  np.ascontiguousarray(steps, dtype=float), Phi, G0, G1)
    return Phi, G0, G1
