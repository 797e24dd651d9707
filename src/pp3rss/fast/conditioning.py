"""Compiled condition number of the dimensionally homogeneous Jacobian J_h of the workspace's
slices (:func:`pp3rss.rig.workspace.homogeneous_condition`, whose module doc defines it).

Per pose (x, y, z, roll, pitch, yaw) [m, rad] with theta_i [rad], as :mod:`pp3rss.kinematics`
computes them: R (eq. 2, libm's sin and cos), p_i = R b v'_i, u_i = (cos theta_i, sin theta_i, 0),
t_i = e3 x u_i, n_i = (p_i + z e3 - a u_i) / l, k_i = a n_i . t_i, W with rows w_i = p_i x n_i.
The parallel part's rows and columns of J = J2^-1 J1 (eqs. 9-11) are

    [z-dot, Omega] = [[1, 0], [W^-1 (-n_z), W^-1 diag(k)]] [q_z-dot, theta-dot]

(W^-1 by its adjugate, as :func:`pp3rss.fast.legs.adjugate`), and J_h = diag(1, b, b, b) J_p
diag(1, 1/a, 1/a, 1/a).  Its singular values by one-sided Jacobi rotations (Hestenes: rotate
pairs of columns until every pair is orthogonal to eps; the column norms are then the singular
values, each to a few eps relative, also the smallest), and the condition number their ratio.
Against numpy's SVD (LAPACK gesdd) the results agree to round-off (a few eps times the
condition number; tests/test_rig.py).
"""
from __future__ import annotations

from math import cos, sin, sqrt

import numpy as np

from .jit import jit
from .legs import rotation

#: at most this many sweeps of the Jacobi rotations (4 x 4 converges in 5 to 7)
SWEEPS = 30


@jit(inline="always")
def jacobi_condition(A):
    """sigma_max / sigma_min of the 4 x 4 matrix A (overwritten), by one-sided Jacobi
    rotations of its columns; inf where sigma_min is 0."""
    eps = 2.220446049250313e-16
    for _ in range(SWEEPS):
        rotated = False
        for p in range(3):
            for q in range(p + 1, 4):
                alpha, beta, gamma = 0.0, 0.0, 0.0
                for r in range(4):
                    alpha += A[r, p] * A[r, p]
                    beta += A[r, q] * A[r, q]
                    gamma += A[r, p] * A[r, q]
                if abs(gamma) <= eps * sqrt(alpha * beta) or gamma == 0.0:
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = (1.0 if zeta >= 0 else -1.0) / (abs(zeta) + sqrt(1.0 + zeta * zeta))
                c = 1.0 / sqrt(1.0 + t * t)
                s = c * t
                for r in range(4):
                    ap, aq = A[r, p], A[r, q]
                    A[r, p] = c * ap - s * aq
                    A[r, q] = s * ap + c * aq
        if not rotated:
            break
    hi, lo = 0.0, np.inf
    for q in range(4):
        n = 0.0
        for r in range(4):
            n += A[r, q] * A[r, q]
        n = sqrt(n)
        hi = n if n > hi else hi
        lo = n if n < lo else lo
    return hi / lo if lo > 0.0 else np.inf


@jit()
def homogeneous_condition(a, b, l, bv, pose, theta, out):
    """Condition numbers (M,) of J_h (module doc): a, b, l [m] the robot's lengths, bv (3, 3)
    the rows b v'_i [m]; pose (M, 6) [m, rad] and theta (M, 3) [rad] C-contiguous; written to
    out (M,)."""
    A = np.empty((4, 4))
    w, adj = np.empty((3, 3)), np.empty((3, 3))
    nz, k = np.empty(3), np.empty(3)
    for m in range(pose.shape[0]):
        R = rotation(cos(pose[m, 3]), sin(pose[m, 3]), cos(pose[m, 4]), sin(pose[m, 4]),
                     cos(pose[m, 5]), sin(pose[m, 5]))
        z = pose[m, 2]
        for i in range(3):
            px = R.r00 * bv[i, 0] + R.r01 * bv[i, 1] + R.r02 * bv[i, 2]
            py = R.r10 * bv[i, 0] + R.r11 * bv[i, 1] + R.r12 * bv[i, 2]
            pz = R.r20 * bv[i, 0] + R.r21 * bv[i, 1] + R.r22 * bv[i, 2]
            ct, st = cos(theta[m, i]), sin(theta[m, i])
            nx, ny, nzi = (px - a * ct) / l, (py - a * st) / l, (pz + z) / l
            k[i] = a * (nx * -st + ny * ct)
            nz[i] = nzi
            w[i, 0] = py * nzi - pz * ny
            w[i, 1] = pz * nx - px * nzi
            w[i, 2] = px * ny - py * nx
        # W^-1 = adj(W) / det(W), adj's columns c12 = w_2 x w_3, c20 = w_3 x w_1,
        # c01 = w_1 x w_2 (as pp3rss.fast.legs.adjugate); rows 1..3 of J_p: W^-1 (-n_z) and
        # W^-1 diag(k), scaled to J_h
        for r in range(3):
            r1, r2 = (r + 1) % 3, (r + 2) % 3
            adj[0, r] = w[1, r1] * w[2, r2] - w[1, r2] * w[2, r1]
            adj[1, r] = w[2, r1] * w[0, r2] - w[2, r2] * w[0, r1]
            adj[2, r] = w[0, r1] * w[1, r2] - w[0, r2] * w[1, r1]
        det = w[0, 0] * adj[0, 0] + w[0, 1] * adj[0, 1] + w[0, 2] * adj[0, 2]
        A[0, 0], A[0, 1], A[0, 2], A[0, 3] = 1.0, 0.0, 0.0, 0.0
        for r in range(3):
            g0, g1, g2 = adj[0, r] / det, adj[1, r] / det, adj[2, r] / det
            A[r + 1, 0] = b * -(g0 * nz[0] + g1 * nz[1] + g2 * nz[2])
            A[r + 1, 1] = b * (g0 * k[0]) / a
            A[r + 1, 2] = b * (g1 * k[1]) / a
            A[r + 1, 3] = b * (g2 * k[2]) / a
        out[m] = jacobi_condition(A)
