"""The sequential loops of the cueing filters (and the per-step FOH discretisation), compiled with numba when it imports (the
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


def foh_steps(A, B, steps, Phi, G0, G1):
    """The FOH matrices of :func:`pp3rss.cueing.lti.foh_matrices` for every step h of ``steps``
    (K,), into Phi (K, n, n), G0, G1 (K, n, m): a jittered drive needs one per sample.

    The same exponential of the augmented matrix M = [[A h, B h, 0], [0, 0, I], [0, 0, 0]], by
    its blocks: with h' = h / 2^s (s the least with ||A h'||_1 <= 1/4) and c = 2^-s,
    exp(M / 2^s) = [[P, a, b], [0, I, c I], [0, 0, I]] with P = sum (A h')^q / q!,
    a = sum (A h')^q B h' / (q + 1)!, b = c sum (A h')^q B h' / (q + 2)! (the Taylor series to
    below 2^-56 of the leading term's norm, at most 20 terms), then s squarings of that block
    form: [[P^2, P a + a, P b + c a + b], [0, I, 2 c I], [0, 0, I]].  n x n products only (the
    identity block of M would make its norm >= 1, and each squaring of the whole
    (n + 2m)-square matrix cost more); equal to expm of M to round-off (tested)."""
    n = A.shape[0]
    m = B.shape[1]
    X = np.zeros((n, n))
    P = np.zeros((n, n))
    Q = np.zeros((n, n))
    R = np.zeros((n, n))
    a = np.zeros((n, m))
    b = np.zeros((n, m))
    a2 = np.zeros((n, m))
    b2 = np.zeros((n, m))
    for k in range(steps.shape[0]):
        h = steps[k]
        norm = 0.0
        for j in range(n):
            col = 0.0
            for i in range(n):
                col += abs(A[i, j] * h)
            if col > norm:
                norm = col
        s = 0
        if norm > 0.25:
            s = int(math.ceil(math.log2(norm / 0.25)))
        cs = 2.0 ** -s
        hs = h * cs
        for i in range(n):
            for j in range(n):
                X[i, j] = A[i, j] * hs
                Q[i, j] = 1.0 if i == j else 0.0
                P[i, j] = Q[i, j]
            for j in range(m):
                a[i, j] = B[i, j] * hs
                b[i, j] = 0.5 * B[i, j] * hs
        for q in range(1, 21):
            # Q = (A h')^q / q!; its B terms Q B h' / (q + 1) and that / (q + 2)
            tn = 0.0
            iq = 1.0 / q
            f1 = hs / (q + 1)
            f2 = 1.0 / (q + 2)
            for i in range(n):
                for j in range(n):
                    acc = 0.0
                    for r in range(n):
                        acc += Q[i, r] * X[r, j]
                    R[i, j] = acc * iq
            for j in range(n):
                col = 0.0
                for i in range(n):
                    Q[i, j] = R[i, j]
                    P[i, j] += R[i, j]
                    col += abs(R[i, j])
                if col > tn:
                    tn = col
            for i in range(n):
                for j in range(m):
                    acc = 0.0
                    for r in range(n):
                        acc += Q[i, r] * B[r, j]
                    acc *= f1
                    a[i, j] += acc
                    b[i, j] += acc * f2
            if tn <= 1.4e-17:
                break
        for i in range(n):
            for j in range(m):
                b[i, j] *= cs
        c = cs
        for _ in range(s):
            for i in range(n):
                for j in range(m):
                    sa = a[i, j]
                    sb = b[i, j] + c * a[i, j]
                    for r in range(n):
                        sa += P[i, r] * a[r, j]
                        sb += P[i, r] * b[r, j]
                    a2[i, j] = sa
                    b2[i, j] = sb
                for j in range(n):
                    acc = 0.0
                    for r in range(n):
                        acc += P[i, r] * P[r, j]
                    R[i, j] = acc
            for i in range(n):
                for j in range(n):
                    P[i, j] = R[i, j]
                for j in range(m):
                    a[i, j] = a2[i, j]
                    b[i, j] = b2[i, j]
            c = 2.0 * c
        for i in range(n):
            for j in range(n):
                Phi[k, i, j] = P[i, j]
            for j in range(m):
                G1[k, i, j] = b[i, j]
                G0[k, i, j] = a[i, j] - b[i, j]
    return Phi


_compiled = None


def compiled():
    """(recurrence, rate_limiter_rk4, foh_steps, recurrence_foh), compiled by :func:`pp3rss.fast.jit.jit` (numba's cache
    where a directory is writable, uncached where none is; the Python functions without
    numba).  Imported on first use: importing the kernels imports numba."""
    global _compiled
    if _compiled is None:
        from ..fast.jit import jit
        _compiled = (jit()(recurrence), jit()(rate_limiter_rk4), jit()(foh_steps),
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
