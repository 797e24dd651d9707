"""Compiled admissibility predicate: :func:`pp3rss.admissibility.evaluate_reference` (the numpy
reference, whose module doc defines every column) written out scalar by scalar, one pose per
loop iteration, no allocation per pose.

For each pose (x, y, z, roll, pitch, yaw) [m, rad] the kernel :func:`evaluate` computes

1. R (eq. 2) and, per leg i, p_i = R b v'_i, E1, E2, E3 (eqs. 5-7), the reach margin
   rho - |E3| [m^2] with rho = hypot(E1, E2), and theta_i = atan2(E1, E2) + s_i acos(clip(E3 /
   rho, -1, 1)) wrapped to [-pi, pi) as (theta + pi) % (2 pi) - pi (eq. 8; the nearest angle
   where the leg cannot close), or the given theta_i;
2. A_i = a u_i, B_i - B = p_i + z e3, n_i = (B_i - A_i) / |B_i - A_i| (guarded for 0), the type I
   measure n_i . (e3 x u_i), w_i = p_i x n_i, det(W) / b^3 (type II) and cos(pitch);
3. every column of :data:`ALL` (reach, singularity, stroke, cone_A, cone_B, cone_M with the
   angles as atan2(|a x b|, a . b), clearance by the exact segment distance
   :func:`pp3rss.fast.geometry.distance`), of which the robot's (:func:`columns`, the order of
   :func:`pp3rss.admissibility.constraint_names`) are copied out.

In chunks of :data:`CHUNK` poses: the libm part pose by pose (:func:`gather`: sin and cos of
the pose's angles, hypot(E1, E2), and with given joint coordinates sin and cos of theta_i;
reused from the previous pose where its angles are the same),
then loops leg by leg (:func:`legs`), over the platform (:func:`platform`) and pair by pair
(:func:`clearances`) that LLVM vectorises across poses (straight-line code: atan2, acos and the
IK's sin and cos are the polynomials of :mod:`pp3rss.fast.trig`; each SIMD lane is one pose and
does exactly the scalar operations).  Writing the legs and the pairs as loops, rather than
every column out, keeps the inlined copies of atan2 and the segment distance few, and numba's
compilation at ~15 s (instead of ~100 s).

Against the reference: the operations are the reference's, in its order, but for atan2, acos
(numpy's SIMD versions are within 1 ulp of libm, fast.trig's within 1 and 2 ulp), sin and cos of
the IK's theta_i (fast.trig.sincos, 1 ulp of 1 from libm), sqrt(x^2 + y^2) for hypot in the
tilt, and the socket axis at B_i, R (s_0 v'_i + s_1 e3 x v'_i + s_2 e3), summed left to right
where ``np.einsum`` adds its three terms in another order.  Where numpy's sin, cos and hypot are
libm's (they are with numpy 2 on x86-64 glibc), the reach margins, ``reachable``, the strokes and
cos(pitch) are bitwise the reference's, and so is the argument of the acos, where it is steepest
(near +-1, at the reach boundary); with given joint coordinates also the singularity measures
and the clearances.  Everything else agrees to a few eps of its scale; tests/
test_fast_admissibility.py derives the bounds.

The robot enters as one float64 vector (:func:`constants`, its layout declared once in
:data:`ENTRIES`, as :mod:`pp3rss.fast.layout` does for the dynamics: the geometry, the
branches and the limits, 0 where absent) and the list of its columns (:func:`columns`), both
defined in :mod:`pp3rss.fast.admissibility_layout` (which does not import numba).
"""
from __future__ import annotations

from collections import namedtuple
from math import copysign, cos, hypot, pi, sin, sqrt

import numpy as np

from .admissibility_layout import (ALL, COL, ENTRIES, NCOL, OFF, SIZE,  # noqa: F401 (re-exported)
                                   columns, constants)
from .geometry import distance, nan_min
from .jit import jit
from .legs import rotation
from .trig import acos, atan2, sincos


@jit(inline="always")
def leg_p(c, i, R):
    """p_i = R b v'_i [m] of leg i, R a :class:`~pp3rss.fast.legs.Rotation`."""
    bvx, bvy, bvz = c[OFF.bvx + i], c[OFF.bvy + i], c[OFF.bvz + i]
    px = R.r00 * bvx + R.r01 * bvy + R.r02 * bvz
    py = R.r10 * bvx + R.r11 * bvy + R.r12 * bvz
    pz = R.r20 * bvx + R.r21 * bvy + R.r22 * bvz
    return px, py, pz


@jit(inline="always")
def angle(ax, ay, az, bx, by, bz):
    """Angle [rad] between the vectors a and b, atan2(|a x b|, a . b), in [0, pi]."""
    cx = ay * bz - az * by
    cy = az * bx - ax * bz
    cz = ax * by - ay * bx
    return atan2(sqrt(cx * cx + cy * cy + cz * cz), ax * bx + ay * by + az * bz)


#: poses per chunk of :func:`evaluate` (its buffers, 130 x 32 doubles, stay in L1)
CHUNK = 32
#: rows of the chunk's input buffer (:func:`gather`): the pose, cos and sin of roll, pitch,
#: yaw, rho = hypot(E1, E2) of each leg, the given theta_i and their cos and sin
_R = namedtuple("Rows", "x y z cf sf ct st cp sp rho th cth sth")(
    0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 12, 15, 18)
_NR = 21
#: rows of the legs' buffer (:func:`legs`), three each (leg i at row + i): A_i = a u_i (x, y;
#: z is 0), B_i - B = (px, py, bz), n_i and w_i = p_i x n_i (a row of W)
_G = namedtuple("Legs", "ax ay px py bz nx ny nz wx wy wz")(*range(0, 33, 3))
_NG = 33
#: rows of the output buffer: margin, value and limit of every column of :data:`ALL` (rows
#: M + k, V + k, L + k), theta_i (3 rows), type I (3) and type II measures
_O = namedtuple("Out", "M V L theta type1 type2")(
    0, NCOL, 2 * NCOL, 3 * NCOL, 3 * NCOL + 3, 3 * NCOL + 6)
_NO = 3 * NCOL + 7


@jit(inline="always")
def put(out, k, j, m, v, lv):
    """Column k of :data:`ALL` at pose j of the chunk: margin m, value v, limit lv."""
    out[_O.M + k, j] = m
    out[_O.V + k, j] = v
    out[_O.L + k, j] = lv


@jit(inline="always")
def rotation_at(buf, j):
    """R (eq. 2) of pose j of the chunk, from the cos and sin rows."""
    return rotation(buf[_R.cf, j], buf[_R.sf, j], buf[_R.ct, j], buf[_R.st, j],
                    buf[_R.cp, j], buf[_R.sp, j])


@jit(inline="always")
def same(x, y):
    """x and y are the same double (equal, and zeros of the same sign: sin(-0) = -0)."""
    return x == y and copysign(1.0, x) == copysign(1.0, y)


@jit(inline="always")
def gather(c, pose, q, has_q, j0, m, buf, memo):
    """Poses j0 .. j0 + m - 1 (and with ``has_q`` their theta_i) into the rows of the chunk
    buffer, with the cos and sin of their angles and rho = hypot(E1, E2) of each leg: by libm,
    pose by pose, as numpy computes them (the reference's bits, so that the acos of E3 / rho,
    steep near +-1, starts from the same argument).  ``memo`` (12,) holds the last pose's
    angles, their cos and sin and its rho: a pose with the same three angles (a grid's
    neighbours, poses that differ in x, y, z only) reuses them, the same bits."""
    for j in range(m):
        k = j0 + j
        buf[_R.x, j], buf[_R.y, j], buf[_R.z, j] = pose[k, 0], pose[k, 1], pose[k, 2]
        if not (same(pose[k, 3], memo[0]) and same(pose[k, 4], memo[1])
                and same(pose[k, 5], memo[2])):
            memo[0], memo[1], memo[2] = pose[k, 3], pose[k, 4], pose[k, 5]
            memo[3], memo[4] = cos(pose[k, 3]), sin(pose[k, 3])
            memo[5], memo[6] = cos(pose[k, 4]), sin(pose[k, 4])
            memo[7], memo[8] = cos(pose[k, 5]), sin(pose[k, 5])
            R = rotation(memo[3], memo[4], memo[5], memo[6], memo[7], memo[8])
            for i in range(3):
                px, py, _ = leg_p(c, i, R)
                memo[9 + i] = hypot(c[OFF.two_a] * py, c[OFF.two_a] * px)
        buf[_R.cf, j], buf[_R.sf, j], buf[_R.ct, j] = memo[3], memo[4], memo[5]
        buf[_R.st, j], buf[_R.cp, j], buf[_R.sp, j] = memo[6], memo[7], memo[8]
        for i in range(3):
            buf[_R.rho + i, j] = memo[9 + i]
    if has_q:
        for j in range(m):
            k = j0 + j
            for i in range(3):
                th = q[k, 3 + i]
                buf[_R.th + i, j] = th
                buf[_R.cth + i, j], buf[_R.sth + i, j] = cos(th), sin(th)


@jit(inline="always")
def legs(c, tol, m, has_q, buf, geo, out):
    """Leg by leg, a loop over the chunk's poses that LLVM vectorises (straight-line code,
    branches that become selects; each SIMD lane one pose): p_i, E1..E3 (eqs. 5-7), the reach
    margin, theta_i (eq. 8, the nearest angle where the leg cannot close, wrapped to [-pi, pi)
    as (theta + pi) % (2 pi) - pi; or the given one), n_i, the type I measure and the cone
    angles at A_i and B_i; the geometry to ``geo``, the columns to ``out``."""
    a = c[OFF.a]
    sA0, sA1, sA2 = c[OFF.sA], c[OFF.sA + 1], c[OFF.sA + 2]
    cone_A, cone_B = c[OFF.cone_A], c[OFF.cone_B]
    for i in range(3):
        s_i = c[OFF.s + i]
        lx, ly, lz = c[OFF.lBx + i], c[OFF.lBy + i], c[OFF.lBz + i]
        for j in range(m):
            R = rotation_at(buf, j)
            px, py, pz = leg_p(c, i, R)
            bz = pz + buf[_R.z, j]
            # eqs. 5-7: E1 sin(theta) + E2 cos(theta) = E3
            E1 = c[OFF.two_a] * py
            E2 = c[OFF.two_a] * px
            E3 = (((px * px + py * py) + bz * bz) + c[OFF.a2]) - c[OFF.l2]
            rho = buf[_R.rho + i, j]
            reach = rho - abs(E3)
            if has_q:
                theta, ct, st = buf[_R.th + i, j], buf[_R.cth + i, j], buf[_R.sth + i, j]
            else:
                cc = E3 / rho if rho > 0 else 0.0
                cc = -1.0 if cc < -1.0 else (1.0 if cc > 1.0 else cc)   # np.clip (builtin
                #                                     min and max are calls: no vectorising)
                theta = atan2(E1, E2) + s_i * acos(cc)
                w = theta + pi           # in [-pi, 3 pi]: numpy's remainder does the same
                w = w + 2 * pi if w < 0.0 else (w - 2 * pi if w >= 2 * pi else w)
                theta = w - pi
                st, ct = sincos(theta)
            # n_i = (B_i - A_i) / |B_i - A_i|, A_i = a u_i (z component a * 0 = 0)
            Ax, Ay = a * ct, a * st
            dx, dy, dz = px - Ax, py - Ay, bz
            dn = sqrt(dx * dx + dy * dy + dz * dz)
            dn = dn if dn > 0 else 1.0
            nx, ny, nz = dx / dn, dy / dn, dz / dn
            type1 = (nx * -st + ny * ct) + nz * 0.0           # n_i . t_i, t_i = e3 x u_i
            # socket axes: at A_i s_0 u_i + s_1 t_i + s_2 e3; at B_i R times its {M} parts
            gA = angle(nx, ny, nz, (sA0 * ct + sA1 * -st) + sA2 * 0.0,
                       (sA0 * st + sA1 * ct) + sA2 * 0.0, (sA0 * 0.0 + sA1 * 0.0) + sA2 * 1.0)
            gB = angle(-nx, -ny, -nz, R.r00 * lx + R.r01 * ly + R.r02 * lz,
                       R.r10 * lx + R.r11 * ly + R.r12 * lz, R.r20 * lx + R.r21 * ly + R.r22 * lz)
            geo[_G.ax + i, j], geo[_G.ay + i, j] = Ax, Ay
            geo[_G.px + i, j], geo[_G.py + i, j], geo[_G.bz + i, j] = px, py, bz
            geo[_G.nx + i, j], geo[_G.ny + i, j], geo[_G.nz + i, j] = nx, ny, nz
            geo[_G.wx + i, j] = py * nz - pz * ny                # w_i = p_i x n_i
            geo[_G.wy + i, j] = pz * nx - px * nz
            geo[_G.wz + i, j] = px * ny - py * nx
            out[_O.theta + i, j] = theta
            out[_O.type1 + i, j] = type1
            put(out, COL.reach1 + i, j, reach, reach, 0.0)
            a1 = abs(type1)
            put(out, COL.sing1 + i, j, a1 - tol, a1, tol)
            put(out, COL.cA1 + i, j, cone_A - gA, gA, cone_A)
            put(out, COL.cB1 + i, j, cone_B - gB, gB, cone_B)


@jit(inline="always")
def platform(c, tol, m, buf, geo, out):
    """The columns of the platform, over the chunk's poses (vectorised): det(W) / b^3 and
    cos(pitch) (singularity), the strokes, the tilt (cone_M)."""
    lo0, lo1, lo2 = c[OFF.lo], c[OFF.lo + 1], c[OFF.lo + 2]
    hi0, hi1, hi2 = c[OFF.hi], c[OFF.hi + 1], c[OFF.hi + 2]
    cone_M = c[OFF.cone_M]
    for j in range(m):
        # det(W) as kinematics._det3, W with rows w_i
        w1x, w1y, w1z = geo[_G.wx, j], geo[_G.wy, j], geo[_G.wz, j]
        w2x, w2y, w2z = geo[_G.wx + 1, j], geo[_G.wy + 1, j], geo[_G.wz + 1, j]
        w3x, w3y, w3z = geo[_G.wx + 2, j], geo[_G.wy + 2, j], geo[_G.wz + 2, j]
        det = (w1x * (w2y * w3z - w2z * w3y) - w1y * (w2x * w3z - w2z * w3x)
               + w1z * (w2x * w3y - w2y * w3x))
        type2 = det / c[OFF.b3]
        out[_O.type2, j] = type2
        ap = nan_min(abs(type2), abs(buf[_R.ct, j]))
        put(out, COL.sing_p, j, ap - tol, ap, tol)
        # strokes: min(q - min, max - q), the limit the nearer end
        for i, lo, hi in ((0, lo0, hi0), (1, lo1, hi1), (2, lo2, hi2)):
            v = buf[_R.x + i, j]
            below = v - lo <= hi - v
            put(out, COL.stroke_x + i, j, v - lo if below else hi - v, v, lo if below else hi)
        R = rotation_at(buf, j)
        tilt = atan2(sqrt(R.r02 * R.r02 + R.r12 * R.r12), R.r22)
        put(out, COL.cM, j, cone_M - tilt, tilt, cone_M)


@jit(inline="always")
def clearances(c, m, buf, geo, out):
    """The clearance columns, pair by pair over the chunk's poses (vectorised): the segment
    distances (:func:`pp3rss.fast.geometry.distance`) of the middle links A_i B_i and A_j B_j,
    and of A_i B_i and the piston B M (B = 0, M = z e3)."""
    two_r, rr = c[OFF.two_r], c[OFF.rr]
    for k, i, jj in ((0, 0, 1), (1, 0, 2), (2, 1, 2)):
        for j in range(m):
            d = distance(geo[_G.ax + i, j], geo[_G.ay + i, j], 0.0,
                         geo[_G.px + i, j], geo[_G.py + i, j], geo[_G.bz + i, j],
                         geo[_G.ax + jj, j], geo[_G.ay + jj, j], 0.0,
                         geo[_G.px + jj, j], geo[_G.py + jj, j], geo[_G.bz + jj, j])
            put(out, COL.d12 + k, j, d - two_r, d, two_r)
    for i in range(3):
        for j in range(m):
            d = distance(geo[_G.ax + i, j], geo[_G.ay + i, j], 0.0,
                         geo[_G.px + i, j], geo[_G.py + i, j], geo[_G.bz + i, j],
                         0.0, 0.0, 0.0, 0.0, 0.0, buf[_R.z, j])
            put(out, COL.dp1 + i, j, d - rr, d, rr)


@jit()
def evaluate(c, cols, tol, pose, q, has_q, margin, value, limit, reachable, qout, type1, type2,
             euler):
    """Every output of :func:`pp3rss.admissibility.evaluate` for N poses.

    c : constants (SIZE,) (:func:`constants`); cols : (K,) the robot's columns
    (:func:`columns`); tol : singularity tolerance; pose (N, 6) C-contiguous [m, rad]; q (N, 6)
    joint coordinates [m, rad] used for theta_i when ``has_q`` (else any (., 6) array, unread).
    Written: margin, value, limit (N, K) in the columns of
    :func:`pp3rss.admissibility.constraint_names`; reachable (N, 3) bool; qout (N, 6)
    [m, rad] (q itself with ``has_q``); type1 (N, 3), type2 (N,), euler (N,).

    In chunks of :data:`CHUNK` poses: :func:`gather` (libm, pose by pose), then loops over the
    chunk that LLVM vectorises across poses (IEEE arithmetic unchanged: each SIMD lane one
    pose): :func:`legs`, :func:`platform`, :func:`clearances`; then the robot's columns are
    copied out pose by pose.
    """
    buf = np.zeros((_NR, CHUNK))
    geo = np.empty((_NG, CHUNK))
    out = np.empty((_NO, CHUNK))
    memo = np.full(12, np.nan)
    N = pose.shape[0]
    K = cols.shape[0]
    for j0 in range(0, N, CHUNK):
        m = min(CHUNK, N - j0)
        gather(c, pose, q, has_q, j0, m, buf, memo)
        legs(c, tol, m, has_q, buf, geo, out)
        platform(c, tol, m, buf, geo, out)
        clearances(c, m, buf, geo, out)
        for j in range(m):
            n = j0 + j
            for kk in range(K):
                r = cols[kk]
                margin[n, kk] = out[_O.M + r, j]
                value[n, kk] = out[_O.V + r, j]
                limit[n, kk] = out[_O.L + r, j]
            if has_q:
                for i in range(6):
                    qout[n, i] = q[n, i]
            else:
                qout[n, 0], qout[n, 1], qout[n, 2] = pose[n, 0], pose[n, 1], pose[n, 2]
                for i in range(3):
                    qout[n, 3 + i] = out[_O.theta + i, j]
            for i in range(3):
                reachable[n, i] = out[_O.M + COL.reach1 + i, j] >= 0.0
                type1[n, i] = out[_O.type1 + i, j]
            type2[n] = out[_O.type2, j]
            euler[n] = buf[_R.ct, j]


@jit(inline="always")
def binding_of(cols, scale, out, j):
    """(smallest normalised margin, its column, every margin >= 0) of pose j of the chunk over
    the robot's columns ``cols`` with scales ``scale``: margin / scale and the first smallest,
    as ``np.min`` and ``np.argmin`` of :attr:`pp3rss.admissibility.Admissibility.normalised`
    (a NaN is the smallest, the first NaN its column)."""
    best, at, ok = np.inf, 0, True
    for kk in range(cols.shape[0]):
        m = out[_O.M + cols[kk], j]
        ok = ok and m >= 0.0
        g = m / scale[kk]
        if g != g:
            if best == best:
                best, at = g, kk
        elif g < best:
            best, at = g, kk
    return best, at, ok


@jit()
def worst(c, cols, scale, tol, pose, worst, binding, admissible, reachable, theta, type1,
          type2):
    """The reduction of :func:`evaluate` that the workspace's grid needs, without the (N, K)
    margins: per pose (N, 6) [m, rad], worst (N,) the smallest normalised margin
    (margin / scale), binding (N,) int its column (:func:`binding_of`), admissible (N,) bool
    (every margin >= 0), reachable (N, 3) bool, theta (N, 3) theta_i [rad] (as ``q[:, 3:6]``),
    type1 (N, 3) and type2 (N,) the signed singularity measures.  The same columns as
    :func:`evaluate` (the same code), so the same bits as ``evaluate``'s margins reduced in
    numpy; theta_i from the inverse kinematics."""
    buf = np.zeros((_NR, CHUNK))
    geo = np.empty((_NG, CHUNK))
    out = np.empty((_NO, CHUNK))
    memo = np.full(12, np.nan)
    N = pose.shape[0]
    for j0 in range(0, N, CHUNK):
        m = min(CHUNK, N - j0)
        gather(c, pose, pose, False, j0, m, buf, memo)
        legs(c, tol, m, False, buf, geo, out)
        platform(c, tol, m, buf, geo, out)
        clearances(c, m, buf, geo, out)
        for j in range(m):
            n = j0 + j
            worst[n], binding[n], admissible[n] = binding_of(cols, scale, out, j)
            for i in range(3):
                reachable[n, i] = out[_O.M + COL.reach1 + i, j] >= 0.0
                theta[n, i] = out[_O.theta + i, j]
                type1[n, i] = out[_O.type1 + i, j]
            type2[n] = out[_O.type2, j]
