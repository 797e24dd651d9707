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
    (K,), into Phi (K, n, n), G0, G1 (K, n, m): expm of the augmented matrix by the same
    scaling and squaring of its 14-term Taylor series as :func:`pp3rss.cueing.lti.expm_small`
    (M / 2^s with ||M / 2^s||_1 <= 1/4, then s squarings), in plain loops: a jittered drive
    needs one per sample.  Where ||A h||_1 <= 1/4 (every step of a drive at 100 Hz), the same
    series' blocks are summed directly in n x n products without scaling (the identity block
    of M makes its norm >= 1, hence >= 2 squarings of the (n + 2m)-square matrix): ~5x
    fewer operations, equal to round-off."""
    n = A.shape[0]
    m = B.shape[1]
    N = n + 2 * m
    M = np.zeros((N, N))
    E = np.zeros((N, N))
    T = np.zeros((N, N))
    W = np.zeros((N, N))
    X = np.zeros((n, n))
    P = np.zeros((n, n))
    Q = np.zeros((n, n))
    b1 = np.zeros((n, m))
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
        if norm <= 0.25:
            # the blocks of the augmented series directly, no squaring: Phi = sum (A h)^q / q!,
            # G1 + G0 = sum (A h)^q B h / (q + 1)!, G1 = sum (A h)^q B h / (q + 2)!
            for i in range(n):
                for j in range(n):
                    X[i, j] = A[i, j] * h
                    P[i, j] = 1.0 if i == j else 0.0
                    Phi[k, i, j] = P[i, j]
                for j in range(m):
                    b1[i, j] = B[i, j] * h
                    b2[i, j] = 0.5 * B[i, j] * h
            for q in range(1, 15):
                # P = (A h)^q / q!; the B terms of the same power: P B h / (q+1), / ((q+1)(q+2))
                for i in range(n):
                    for j in range(n):
                        acc = 0.0
                        for r in range(n):
                            acc += P[i, r] * X[r, j]
                        Q[i, j] = acc / q
                for i in range(n):
                    for j in range(n):
                        P[i, j] = Q[i, j]
                        Phi[k, i, j] += Q[i, j]
                    for j in range(m):
                        acc = 0.0
                        for r in range(n):
                            acc += Q[i, r] * B[r, j]
                        acc *= h / (q + 1)
                        b1[i, j] += acc
                        b2[i, j] += acc / (q + 2)
            for i in range(n):
                for j in range(m):
                    G1[k, i, j] = b2[i, j]
                    G0[k, i, j] = b1[i, j] - b2[i, j]
            continue
        M[:, :] = 0.0
        for i in range(n):
            for j in range(n):
                M[i, j] = A[i, j] * h
            for j in range(m):
                M[i, n + j] = B[i, j] * h
        for j in range(m):
            M[n + j, n + m + j] = 1.0
        norm = 0.0
        for j in range(N):
            col = 0.0
            for i in range(N):
                col += abs(M[i, j])
            if col > norm:
                norm = col
        s = 0
        if norm > 0:
            s = max(0, int(math.ceil(math.log2(norm / 0.25))))
        sc = 2.0 ** s
        for i in range(N):
            for j in range(N):
                M[i, j] = M[i, j] / sc
                E[i, j] = 1.0 if i == j else 0.0
                T[i, j] = E[i, j]
        for q in range(1, 15):
            for i in range(N):
                for j in range(N):
                    acc = 0.0
                    for r in range(N):
                        acc += T[i, r] * M[r, j]
                    W[i, j] = acc / q
            for i in range(N):
                for j in range(N):
                    T[i, j] = W[i, j]
                    E[i, j] = E[i, j] + W[i, j]
        for _ in range(s):
            for i in range(N):
                for j in range(N):
                    acc = 0.0
                    for r in range(N):
                        acc += E[i, r] * E[r, j]
                    W[i, j] = acc
            for i in range(N):
                for j in range(N):
                    E[i, j] = W[i, j]
        for i in range(n):
            for j in range(n):
                Phi[k, i, j] = E[i, j]
            for j in range(m):
                G1[k, i, j] = E[i, n + m + j]
                G0[k, i, j] = E[i, n + j] - E[i, n + m + j]
    return Phi


_compiled = None


def compiled():
    """(recurrence, rate_limiter_rk4, foh_steps), compiled by :func:`pp3rss.fast.jit.jit` (numba's cache
    where a directory is writable, uncached where none is; the Python functions without
    numba).  Imported on first use: importing the kernels imports numba."""
    global _compiled
    if _compiled is None:
        from ..fast.jit import jit
        _compiled = (jit()(recurrence), jit()(rate_limiter_rk4), jit()(foh_steps))
    return _compiled


def run_recurrence(Phi, group, w, x):
    return compiled()[0](np.ascontiguousarray(Phi), np.ascontiguousarray(group, dtype=np.int64),
                         np.ascontiguousarray(w), x)


def run_foh_steps(A, B, steps):
    """(Phi, G0, G1) (K, n, n), (K, n, m) x 2 of the FOH discretisation at every step (K,)."""
    n, m = A.shape[0], B.shape[1]
    K = steps.shape[0]
    Phi, G0, G1 = np.empty((K, n, n)), np.empty((K, n, m)), np.empty((K, n, m))
    compiled()[2](np.ascontiguousarray(A, dtype=float), np.ascontiguousarray(B, dtype=float),
                  np.ascontiguousarray(steps, dtype=float), Phi, G0, G1)
    return Phi, G0, G1
