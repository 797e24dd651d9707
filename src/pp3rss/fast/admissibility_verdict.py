"""Compiled verdict of the admissibility predicate: is each pose admissible, without its margins.

:func:`pp3rss.admissibility.admissible` asks only "every margin >= 0?".  This kernel answers it
for N poses from cheaper surrogates of the margins of :mod:`pp3rss.fast.admissibility` (whose
module doc, and :func:`pp3rss.admissibility.evaluate_reference`'s, define the columns), each with
the sign of the reference's margin wherever it is more than :data:`BAND` from zero:

- the pose's sin and cos by the polynomials of :mod:`pp3rss.fast.trig` (no libm call: the whole
  kernel vectorises across poses), rho = sqrt(E1^2 + E2^2) for hypot, and theta_i not as an
  angle: cos and sin of phi + s_i psi (eq. 8, phi = atan2(E1, E2), psi = acos(E3 / rho)) from
  cos phi = E2 / rho, sin phi = E1 / rho, cos psi = E3 / rho, sin psi = sqrt((1 - c)(1 + c))
  (no atan2, acos or sincos);
- a cone as cosines: angle(a, b) <= cone  <=>  a . b >= cos(cone) for unit a, b (cos decreases
  on [0, pi], |cos x - cos y| <= |x - y|), no atan2; the tilt as (R e3) . e3 = r22 >= cos(cone_M);
- the strokes exactly: min(q - lo, hi - q) >= 0  <=>  lo <= q <= hi (a difference of two
  doubles is rounded with its sign, and is 0 only where they are equal);
- the singularity measures and the clearances (the exact segment distance,
  :func:`pp3rss.fast.geometry.distance`) as the margin kernel computes them.

Per pose the verdict (:data:`INSIDE`, :data:`OUTSIDE`, :data:`UNSURE`) comes from the smallest
normalised surrogate x (the surrogate over its column's scale, as the margins are normalised):
OUTSIDE where a stroke is violated or x < -BAND, INSIDE where x > BAND, else UNSURE; also UNSURE
where a leg closes by less than 1e-6 rho (reach margin rho - |E3| < 1e-6 rho: there theta_i, by
acos(E3 / rho), is steep in its argument and the few-ulp differences of the polynomials could
grow beyond the band).  No surrogate is NaN for poses with |x|, |y|, |z| <=
:data:`POSITION_MAX` and angles within :data:`pp3rss.fast.trig.SINCOS_MAX` (every square stays
finite, every division is guarded as in the margin kernel); the entry point makes other poses
UNSURE.  The caller re-evaluates the UNSURE poses with the numpy reference
(:func:`pp3rss.admissibility.admissible`), so the verdict is the reference's.

Why BAND = 1e-9 suffices: every surrogate differs from the reference's margin (normalised, or
as a cosine) by a few ulp of the quantities it is built from (pose trig 1 ulp; cos and sin of
theta_i a few eps, but for sin psi, whose error ~4 eps / sqrt(1 - c^2) is at most 4 eps /
sqrt(1e-6) = 5e-13 away from the reach boundary; then a few products of quantities of order 1
in the robot's own lengths): below 1e-11, a hundred times under the band.
tests/test_fast_admissibility.py checks the verdicts against the reference on 9 robots at
every kind of pose and at pose pairs 1e-16 apart on the boundary (and fails with BAND = 0).

Layout: the constants vector of :mod:`pp3rss.fast.admissibility_layout` (but -inf and inf for
the ends of an absent stroke: :func:`verdict_constants`), and
``inv`` (NCOL,) 1 / scale of every column of ``ALL`` with ``present`` (NCOL,) bool (the robot's
columns).  In chunks of :data:`CHUNK` poses: :func:`pose_rows` (the pose's rows, R, the strokes,
cos(pitch), the tilt), :func:`leg_rows` (leg by leg), :func:`platform_rows` (det W), then
:func:`compact` (the poses not yet OUTSIDE to the front) and :func:`pair_rows` (the clearances,
to their own rows so that the loops vectorise) on those, then :func:`verdict`.
"""
from __future__ import annotations

from collections import namedtuple
from math import cos, sqrt

import numpy as np

from .admissibility_layout import COL, NCOL, OFF  # noqa: F401 (NCOL: the caller's arrays)
from .geometry import distance
from .jit import jit
from .legs import rotation
from .trig import sincos

#: verdicts (int8)
OUTSIDE, INSIDE, UNSURE = 0, 1, 2
#: the half-width of the undecided band of the normalised surrogates (module doc)
BAND = 1e-9
#: a leg closing by less than this fraction of rho leaves the pose UNSURE
CLOSE = 1e-6
#: poses per chunk
CHUNK = 64
#: the largest |x|, |y|, |z| [m] the kernel takes (its squares stay finite)
POSITION_MAX = 1e100
#: rows of the chunk buffer: the pose (x, y, z, roll, pitch, yaw), R (9), the running minimum
#: x, the stroke flag, then per leg (three rows each, leg i at row + i) A_i (x, y), B_i - B
#: (x, y, z), w_i = p_i x n_i
_B = namedtuple("Rows", "px py z roll pitch yaw r00 r01 r02 r10 r11 r12 r20 r21 r22 x bad "
                        "ax ay bx by bz wx wy wz")(*range(17), *range(17, 41, 3))
_NB = 41


def verdict_constants(c, present):
    """The kernel's constants: ``c`` (:func:`pp3rss.fast.admissibility_layout.constants`) with
    the ends of each absent stroke -inf and inf (read-only copy)."""
    c = np.array(c)
    for i in range(3):
        if not present[COL.stroke_x + i]:
            c[OFF.lo + i], c[OFF.hi + i] = -np.inf, np.inf
    c.setflags(write=False)
    return c


@jit(inline="always")
def lower(x, v, on):
    """min(x, v) where the column is present (``on``), else x (one select: vectorises; no NaN
    arises for the poses the caller passes, module doc)."""
    return v if (on and v < x) else x


@jit(inline="always")
def pose_rows(c, inv, present, tol, pose, j0, m, buf):
    """Poses j0 .. j0 + m - 1: R (eq. 2) from the polynomial sin and cos, the stroke flag
    (exact; c's stroke ends are -inf and inf where the robot has no stroke), and x = the
    smaller of cos(pitch)'s singularity surrogate |cos pitch| - tol and the tilt's
    r22 - cos(cone_M) over its scale."""
    cos_M = cos(c[OFF.cone_M])
    for j in range(m):                      # the chunk's poses by rows (then unit strides)
        for r in range(6):
            buf[_B.px + r, j] = pose[j0 + j, r]
    for j in range(m):
        sf, cf = sincos(buf[_B.roll, j])
        st, ct = sincos(buf[_B.pitch, j])
        sp, cp = sincos(buf[_B.yaw, j])
        R = rotation(cf, sf, ct, st, cp, sp)
        buf[_B.r00, j], buf[_B.r01, j], buf[_B.r02, j] = R.r00, R.r01, R.r02
        buf[_B.r10, j], buf[_B.r11, j], buf[_B.r12, j] = R.r10, R.r11, R.r12
        buf[_B.r20, j], buf[_B.r21, j], buf[_B.r22, j] = R.r20, R.r21, R.r22
        x0, y0, z0 = buf[_B.px, j], buf[_B.py, j], buf[_B.z, j]
        out = ((x0 < c[OFF.lo]) | (x0 > c[OFF.hi]) | (y0 < c[OFF.lo + 1])
               | (y0 > c[OFF.hi + 1]) | (z0 < c[OFF.lo + 2]) | (z0 > c[OFF.hi + 2]))
        buf[_B.bad, j] = 1.0 if out else 0.0          # (| not or: no branch, vectorises)
        x = abs(ct) - tol                                   # singularity, platform (euler)
        x = lower(x, (R.r22 - cos_M) * inv[COL.cM], present[COL.cM])
        buf[_B.x, j] = x


@jit(inline="always")
def leg_rows(c, inv, present, tol, m, buf):
    """Leg by leg over the chunk (vectorised): p_i, E1..E3 (eqs. 5-7), the reach margin with
    rho = sqrt(E1^2 + E2^2), theta_i (eq. 8, nearest angle where the leg cannot close), n_i,
    the type I surrogate |n_i . t_i| - tol, the cones as cosines; A_i, B_i, w_i to ``buf``."""
    a = c[OFF.a]
    sA0, sA1, sA2 = c[OFF.sA], c[OFF.sA + 1], c[OFF.sA + 2]
    cos_A, cos_B = cos(c[OFF.cone_A]), cos(c[OFF.cone_B])
    on_A, on_B = present[COL.cA1], present[COL.cB1]
    for i in range(3):
        s_i = c[OFF.s + i]
        bvx, bvy, bvz = c[OFF.bvx + i], c[OFF.bvy + i], c[OFF.bvz + i]
        lx, ly, lz = c[OFF.lBx + i], c[OFF.lBy + i], c[OFF.lBz + i]
        for j in range(m):
            r00, r01, r02 = buf[_B.r00, j], buf[_B.r01, j], buf[_B.r02, j]
            r10, r11, r12 = buf[_B.r10, j], buf[_B.r11, j], buf[_B.r12, j]
            r20, r21, r22 = buf[_B.r20, j], buf[_B.r21, j], buf[_B.r22, j]
            px = r00 * bvx + r01 * bvy + r02 * bvz
            py = r10 * bvx + r11 * bvy + r12 * bvz
            pz = r20 * bvx + r21 * bvy + r22 * bvz
            bz = pz + buf[_B.z, j]
            E1 = c[OFF.two_a] * py
            E2 = c[OFF.two_a] * px
            E3 = (((px * px + py * py) + bz * bz) + c[OFF.a2]) - c[OFF.l2]
            rho = sqrt(E1 * E1 + E2 * E2)
            reach = rho - abs(E3)
            # theta_i = phi + s_i psi, phi = atan2(E1, E2), psi = acos(c) (eq. 8): its cos and
            # sin from those of phi (E2 / rho, E1 / rho) and psi (c, sqrt((1 - c)(1 + c)))
            cc = E3 / rho if rho > 0 else 0.0
            cc = -1.0 if cc < -1.0 else (1.0 if cc > 1.0 else cc)
            cphi = E2 / rho if rho > 0 else 1.0
            sphi = E1 / rho if rho > 0 else 0.0
            s2 = (1.0 - cc) * (1.0 + cc)
            spsi = s_i * sqrt(s2 if s2 >= 0.0 else 0.0)
            ct = cphi * cc - sphi * spsi
            st = sphi * cc + cphi * spsi
            Ax, Ay = a * ct, a * st
            dx, dy, dz = px - Ax, py - Ay, bz
            dn = sqrt(dx * dx + dy * dy + dz * dz)
            dn = dn if dn > 0 else 1.0
            nx, ny, nz = dx / dn, dy / dn, dz / dn
            xr = reach * inv[COL.reach1 + i]
            xr = 0.0 if (xr >= -BAND and reach < CLOSE * rho) else xr      # steep theta_i
            x = lower(buf[_B.x, j], xr, True)
            x = lower(x, abs(nx * -st + ny * ct) - tol, True)                 # type I
            gA = (nx * (sA0 * ct - sA1 * st) + ny * (sA0 * st + sA1 * ct)) + nz * sA2
            x = lower(x, (gA - cos_A) * inv[COL.cA1 + i], on_A)
            gB = -(nx * (r00 * lx + r01 * ly + r02 * lz) + ny * (r10 * lx + r11 * ly + r12 * lz)
                   + nz * (r20 * lx + r21 * ly + r22 * lz))
            x = lower(x, (gB - cos_B) * inv[COL.cB1 + i], on_B)
            buf[_B.x, j] = x
            buf[_B.ax + i, j], buf[_B.ay + i, j] = Ax, Ay
            buf[_B.bx + i, j], buf[_B.by + i, j], buf[_B.bz + i, j] = px, py, bz
            buf[_B.wx + i, j] = py * nz - pz * ny
            buf[_B.wy + i, j] = pz * nx - px * nz
            buf[_B.wz + i, j] = px * ny - py * nx


@jit(inline="always")
def platform_rows(c, tol, m, buf):
    """Over the chunk (vectorised): the type II surrogate |det W| / b^3 - tol."""
    for j in range(m):
        w1x, w1y, w1z = buf[_B.wx, j], buf[_B.wy, j], buf[_B.wz, j]
        w2x, w2y, w2z = buf[_B.wx + 1, j], buf[_B.wy + 1, j], buf[_B.wz + 1, j]
        w3x, w3y, w3z = buf[_B.wx + 2, j], buf[_B.wy + 2, j], buf[_B.wz + 2, j]
        det = (w1x * (w2y * w3z - w2z * w3y) - w1y * (w2x * w3z - w2z * w3x)
               + w1z * (w2x * w3y - w2y * w3x))
        buf[_B.x, j] = lower(buf[_B.x, j], abs(det / c[OFF.b3]) - tol, True)


@jit(inline="always")
def compact(m, buf, live):
    """Moves the chunk's poses not yet OUTSIDE (no stroke violated, x >= -BAND) to the front
    of the rows the clearances read (z, x, A_i, B_i), their columns to ``live``; returns how
    many (the clearances, the costliest part, then run on those only)."""
    n = 0
    for j in range(m):
        if buf[_B.bad, j] == 0.0 and buf[_B.x, j] >= -BAND:
            live[n] = j
            if n != j:
                buf[_B.z, n], buf[_B.x, n] = buf[_B.z, j], buf[_B.x, j]
                for r in range(_B.ax, _B.wx):
                    buf[r, n] = buf[r, j]
            n += 1
    return n


@jit(inline="always")
def pair_rows(c, inv, present, m, buf, dst):
    """Over the first m columns (vectorised): the clearances of the three pairs of middle links
    and of each link and the piston (the segment distance minus 2 r, or r + r_p, over l), to
    the rows of ``dst`` (inf where absent)."""
    two_r, rr = c[OFF.two_r], c[OFF.rr]
    for k in range(6):
        for j in range(m):
            dst[k, j] = np.inf
    if present[COL.d12]:
        for k, i, jj in ((0, 0, 1), (1, 0, 2), (2, 1, 2)):
            for j in range(m):
                d = distance(buf[_B.ax + i, j], buf[_B.ay + i, j], 0.0,
                             buf[_B.bx + i, j], buf[_B.by + i, j], buf[_B.bz + i, j],
                             buf[_B.ax + jj, j], buf[_B.ay + jj, j], 0.0,
                             buf[_B.bx + jj, j], buf[_B.by + jj, j], buf[_B.bz + jj, j])
                dst[k, j] = (d - two_r) * inv[COL.d12 + k]
    if present[COL.dp1]:
        for i in range(3):
            for j in range(m):
                d = distance(buf[_B.ax + i, j], buf[_B.ay + i, j], 0.0,
                             buf[_B.bx + i, j], buf[_B.by + i, j], buf[_B.bz + i, j],
                             0.0, 0.0, 0.0, 0.0, 0.0, buf[_B.z, j])
                dst[3 + i, j] = (d - rr) * inv[COL.dp1 + i]


@jit(inline="always")
def verdict(x, bad):
    """OUTSIDE, INSIDE or UNSURE from the smallest normalised surrogate x and the stroke flag."""
    if bad != 0.0 or x < -BAND:
        return OUTSIDE
    if x > BAND:
        return INSIDE
    return UNSURE


@jit()
def admissible(c, inv, present, tol, pose, out):
    """Verdicts (int8: :data:`OUTSIDE`, :data:`INSIDE`, :data:`UNSURE`) of N poses.

    c : constants (SIZE,) (:func:`verdict_constants`); inv (NCOL,)
    1 / scale of each column of ``ALL``; present (NCOL,) bool the robot's columns; tol :
    singularity tolerance; pose (N, 6) C-contiguous [m, rad]; written: out (N,) int8.
    """
    buf = np.empty((_NB, CHUNK))
    dst = np.empty((6, CHUNK))
    live = np.empty(CHUNK, dtype=np.int64)
    N = pose.shape[0]
    for j0 in range(0, N, CHUNK):
        m = min(CHUNK, N - j0)
        pose_rows(c, inv, present, tol, pose, j0, m, buf)
        leg_rows(c, inv, present, tol, m, buf)
        platform_rows(c, tol, m, buf)
        for j in range(m):
            out[j0 + j] = OUTSIDE
        n = compact(m, buf, live)
        pair_rows(c, inv, present, n, buf, dst)
        for jj in range(n):
            x = buf[_B.x, jj]
            for k in range(6):
                x = lower(x, dst[k, jj], True)
            out[j0 + live[jj]] = verdict(x, 0.0)
