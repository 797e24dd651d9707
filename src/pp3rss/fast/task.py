"""Task-space kernels: inverse dynamics of platform motions, IK and singularity measures fused.

One pass over a sample (pose, Euler-angle rates and accelerations) computes

1. the platform frame: R (eq. 2), Omega = E(eta) eta-dot and Omega-dot = E eta-ddot + E-dot
   eta-dot;
2. for each leg i (:func:`leg_task`): the IK (eqs. 4-8, the robot's branches s_i), n_i, k_i, w_i
   (eqs. 9-11), theta_i-dot and theta_i-ddot (eq. 13) and the Gibbs-Appell partials of the
   rotary link and the middle link (eqs. 24-40);
3. the carriages, piston and platform partials, det(W), the chain rule mu = W^-T dS/d Omega-dot
   and Q (eq. 16 with gravity) (:func:`pp3rss.fast.legs.assemble`);
4. the singularity measures n_i . (e3 x u_i) = k_i / a, det(W) / b^3, cos(pitch) and a status.

The batch kernels process chunks of :data:`CHUNK` samples through small structure-of-arrays
buffers, so that LLVM vectorises the per-sample code across samples: each SIMD lane is one
sample and does exactly the scalar operations, so batch and single-state results are bitwise
equal.  (Q does not depend on x, y, x-dot, y-dot: the XY table only translates.)
"""
from __future__ import annotations

from collections import namedtuple
from math import atan2, isfinite, pi, sqrt

import numpy as np

from .layout import OFF
from .record import unpack
from .jit import LEG_UNREACHABLE, NONFINITE, SINGULAR, UNREACHABLE, jit
from .legs import (adjugate, angular_velocity, assemble, leg_acc, leg_frame, leg_ik, leg_p,
                   leg_vel, rotation)
from .trig import SINCOS_MAX, sincos, sincos_any

#: leg i along a task-space state: ``bad`` (the leg cannot close), its :class:`LegGeometry`,
#: theta_i-dot [rad/s], theta_i-ddot [rad/s^2] and its :class:`LegPartials`
LegMotion = namedtuple("LegMotion", "bad geometry thd thdd partials")
#: one task-space state: status bits, Q and det(W) (:class:`Forces`), det(W) / b^3 (type II
#: measure), cos(pitch) (Euler measure) and the three legs (:class:`LegMotion`)
Sample = namedtuple("Sample", "status forces type2 euler leg1 leg2 leg3")


@jit(inline="always")
def leg_rates(c, i, R, z, Ox, Oy, Oz, Odx, Ody, Odz, zdd, zd):
    """Leg i's kinematics along a task-space state: (bad, its :class:`LegGeometry`, its
    :class:`LegVelocity`, theta_i-dot [rad/s], theta_i-ddot [rad/s^2]) from R, z [m], Omega,
    Omega-dot in {F}, z-ddot and z-dot (IK eqs. 4-8, rates eqs. 9-13)."""
    Px, Py, Pz = leg_p(c, i, R)
    bad, cth, sth = leg_ik(c, i, Px, Py, Pz, z)
    G = leg_frame(c, Px, Py, Pz, z, cth, sth)
    ik = 1.0 / G.k
    # eq. 9-11 row i: k_i theta_i-dot = n_iz z-dot + w_i . Omega
    thd = (G.nz * zd + (G.wx * Ox + G.wy * Oy + G.wz * Oz)) * ik
    V = leg_vel(c, G, Ox, Oy, Oz, thd, zd)
    thdd = (G.nz * zdd + (G.wx * Odx + G.wy * Ody + G.wz * Odz) + V.c) * ik
    return bad, G, V, thd, thdd


@jit(inline="always")
def leg_task(c, i, R, z, Ox, Oy, Oz, Odx, Ody, Odz, xdd, ydd, zdd, zd):
    """Leg i of a task-space state (:class:`LegMotion`), from R, z [m], Omega, Omega-dot in
    {F}, the platform's accelerations x-, y-, z-ddot and z-dot; gravity in."""
    bad, G, V, thd, thdd = leg_rates(c, i, R, z, Ox, Oy, Oz, Odx, Ody, Odz, zdd, zd)
    F = leg_acc(c, G, V, thd, thdd, Odx, Ody, Odz, xdd, ydd, zdd,
                c[OFF.g], c[OFF.g + 1], c[OFF.g + 2])
    return LegMotion(bad, G, thd, thdd, F)


@jit(inline="always")
def leg_status(bad1, bad2, bad3):
    """UNREACHABLE with the bit LEG_UNREACHABLE << i of each leg i that cannot close, or 0."""
    legs = (bad1 * LEG_UNREACHABLE) | (bad2 * (LEG_UNREACHABLE << 1)) | (
        bad3 * (LEG_UNREACHABLE << 2))
    return (UNREACHABLE | legs) if legs else 0


@jit(inline="always")
def joint_angle(sth, cth):
    """theta = atan2(sin, cos) in (-pi, pi] [rad] (atan2 gives -pi for sin = -0)."""
    th = atan2(sth, cth)
    return -th if th == -pi else th


@jit(inline="always")
def core(c, cf, sf, ct, st, cp, sp, z, zd, rolld, pitchd, yawd,
         xdd, ydd, zdd, rolldd, pitchdd, yawdd, tol, check):
    """One state (:class:`Sample`), given cos and sin of roll, pitch, yaw.

    c : the constants record (:func:`pp3rss.fast.layout.unpack`); z [m]; z-dot and the
    Euler-angle rates [m/s, rad/s]; x-, y-, z-ddot and the Euler-angle accelerations [m/s^2,
    rad/s^2]; tol : singularity tolerance; check : set SINGULAR within it.
    Straight-line code (no calls; branches that LLVM turns into selects), so that a loop over
    samples can be vectorised.
    """
    R = rotation(cf, sf, ct, st, cp, sp)
    Ox, Oy, Oz, Odx, Ody, Odz = angular_velocity(ct, st, cp, sp, rolld, pitchd, yawd, rolldd,
                                                 pitchdd, yawdd)

    L1 = leg_task(c, 0, R, z, Ox, Oy, Oz, Odx, Ody, Odz, xdd, ydd, zdd, zd)
    L2 = leg_task(c, 1, R, z, Ox, Oy, Oz, Odx, Ody, Odz, xdd, ydd, zdd, zd)
    L3 = leg_task(c, 2, R, z, Ox, Oy, Oz, Odx, Ody, Odz, xdd, ydd, zdd, zd)
    Q = assemble(c, R, Ox, Oy, Oz, Odx, Ody, Odz, xdd, ydd, zdd,
                 c[OFF.g], c[OFF.g + 1], c[OFF.g + 2],
                 L1.geometry, L2.geometry, L3.geometry, L1.partials, L2.partials, L3.partials)
    # singularity measures: type I n_i . (e3 x u_i), type II det(W) / b^3, cos(pitch)
    t1, t2, t3 = L1.geometry.nt, L2.geometry.nt, L3.geometry.nt
    type2 = Q.det * c.inv_b3
    status = leg_status(L1.bad, L2.bad, L3.bad)
    if check and (abs(t1) < tol or abs(t2) < tol or abs(t3) < tol or abs(type2) < tol
                  or abs(ct) < tol):
        status |= SINGULAR
    if not isfinite(Q.fx + Q.fy + Q.fz + Q.tau1 + Q.tau2 + Q.tau3):
        status |= NONFINITE      # a NaN/inf input or an overflow: the reference path names it
    return Sample(status, Q, type2, ct, L1, L2, L3)


@jit(inline="always")
def sample(c, x, y, z, roll, pitch, yaw, xd, yd, zd, rolld, pitchd, yawd,
           xdd, ydd, zdd, rolldd, pitchdd, yawdd, tol, check):
    """One state from pose (6), Euler-angle rates (6) and accelerations (6): see :func:`core`."""
    sf, cf = sincos_any(roll)
    st, ct = sincos_any(pitch)
    sp, cp = sincos_any(yaw)
    return core(c, cf, sf, ct, st, cp, sp, z, zd,
                rolld, pitchd, yawd, xdd, ydd, zdd, rolldd, pitchdd, yawdd, tol, check)


# --- batch kernels ---------------------------------------------------------------------------------

#: samples per chunk of the batch kernels (batch's buffers, 26 x 128 doubles, stay in L1;
#: batch_full's 69 x 128 in L2: a 64-sample chunk was no faster)
CHUNK = 128
#: rows of the chunk buffer: cos, sin of roll, pitch, yaw; the inputs Q depends on; the angles
_R = namedtuple("Rows", "cf sf ct st cp sp z zd rolld pitchd yawd xdd ydd zdd rolldd pitchdd "
                        "yawdd roll pitch yaw")(*range(20))


@jit(inline="always")
def gather(pose, pd, pdd, j0, m, buf):
    """Copy samples j0 .. j0 + m - 1 into the rows of the chunk buffer (:data:`_R`), then cos
    and sin of roll, pitch and yaw (:func:`sincos`, vectorised; libm for any angle beyond
    SINCOS_MAX, inf or NaN)."""
    for j in range(m):
        k = j0 + j
        buf[_R.roll, j] = pose[k, 3]
        buf[_R.pitch, j] = pose[k, 4]
        buf[_R.yaw, j] = pose[k, 5]
        buf[_R.z, j] = pose[k, 2]
        buf[_R.zd, j] = pd[k, 2]
        buf[_R.rolld, j] = pd[k, 3]
        buf[_R.pitchd, j] = pd[k, 4]
        buf[_R.yawd, j] = pd[k, 5]
        buf[_R.xdd, j] = pdd[k, 0]
        buf[_R.ydd, j] = pdd[k, 1]
        buf[_R.zdd, j] = pdd[k, 2]
        buf[_R.rolldd, j] = pdd[k, 3]
        buf[_R.pitchdd, j] = pdd[k, 4]
        buf[_R.yawdd, j] = pdd[k, 5]
    nbig = 0
    for j in range(m):
        roll, pitch, yaw = buf[_R.roll, j], buf[_R.pitch, j], buf[_R.yaw, j]
        buf[_R.sf, j], buf[_R.cf, j] = sincos(roll)
        buf[_R.st, j], buf[_R.ct, j] = sincos(pitch)
        buf[_R.sp, j], buf[_R.cp, j] = sincos(yaw)
        # not (|x| <= max): also NaN and inf go to libm
        nbig += ((not (abs(roll) <= SINCOS_MAX)) + (not (abs(pitch) <= SINCOS_MAX))
                 + (not (abs(yaw) <= SINCOS_MAX)))
    if nbig:
        for j in range(m):
            buf[_R.sf, j], buf[_R.cf, j] = sincos_any(buf[_R.roll, j])
            buf[_R.st, j], buf[_R.ct, j] = sincos_any(buf[_R.pitch, j])
            buf[_R.sp, j], buf[_R.cp, j] = sincos_any(buf[_R.yaw, j])


@jit(inline="always")
def core_at(c, buf, j, tol, check):
    """:func:`core` of column j of the chunk buffer."""
    return core(c, buf[_R.cf, j], buf[_R.sf, j], buf[_R.ct, j], buf[_R.st, j], buf[_R.cp, j],
                buf[_R.sp, j], buf[_R.z, j], buf[_R.zd, j], buf[_R.rolld, j],
                buf[_R.pitchd, j], buf[_R.yawd, j], buf[_R.xdd, j], buf[_R.ydd, j],
                buf[_R.zdd, j], buf[_R.rolldd, j], buf[_R.pitchdd, j], buf[_R.yawdd, j],
                tol, check)


@jit()
def batch(cst, pose, pd, pdd, tol, check, Q, status):
    """Q (N, 6) and status (N,) of N states; pose, pd, pdd (N, 6) C-contiguous.

    In chunks of ``CHUNK`` samples: (1) :func:`gather`; (2) the straight-line model :func:`core`
    over the chunk, a loop without calls that LLVM vectorises across samples (SIMD, IEEE
    arithmetic unchanged: each lane is one sample); (3) scatter Q and the status back.
    Returns the number of flagged samples.
    """
    c = unpack(cst)
    n = pose.shape[0]
    buf = np.empty((len(_R), CHUNK))
    res = np.empty((6, CHUNK))
    sta = np.empty(CHUNK, dtype=np.int64)
    nbad = 0
    for j0 in range(0, n, CHUNK):
        m = min(CHUNK, n - j0)
        gather(pose, pd, pdd, j0, m, buf)
        for j in range(m):
            r = core_at(c, buf, j, tol, check)
            sta[j] = r.status
            res[0, j] = r.forces.fx
            res[1, j] = r.forces.fy
            res[2, j] = r.forces.fz
            res[3, j] = r.forces.tau1
            res[4, j] = r.forces.tau2
            res[5, j] = r.forces.tau3
        for j in range(m):
            k = j0 + j
            status[k] = sta[j]
            if sta[j] != 0:
                nbad += 1
            Q[k, 0] = res[0, j]
            Q[k, 1] = res[1, j]
            Q[k, 2] = res[2, j]
            Q[k, 3] = res[3, j]
            Q[k, 4] = res[4, j]
            Q[k, 5] = res[5, j]
    return nbad


@jit(inline="always")
def _orthogonalise(ax, ay, az, bx, by, bz):
    """One Hestenes (one-sided Jacobi) rotation of the vectors a, b (3,): the pair
    (c a - s b, s a + c b) with c, s chosen so that the two are orthogonal.  Returns (rotated,
    a', b'); no rotation (False) when a . b is already below eps |a| |b|."""
    alpha = ax * ax + ay * ay + az * az
    beta = bx * bx + by * by + bz * bz
    gamma = ax * bx + ay * by + az * bz
    if not (abs(gamma) > 2.220446049250313e-16 * sqrt(alpha * beta)):
        return False, ax, ay, az, bx, by, bz
    zeta = (beta - alpha) / (2.0 * gamma)
    if abs(zeta) > 1e150:          # t ~ 1/(2 zeta) (zeta^2 would overflow)
        t = 0.5 / zeta
    else:
        t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + sqrt(1.0 + zeta * zeta))
    cs = 1.0 / sqrt(1.0 + t * t)
    sn = cs * t
    return (True, cs * ax - sn * bx, cs * ay - sn * by, cs * az - sn * bz,
            sn * ax + cs * bx, sn * ay + cs * by, sn * az + cs * bz)


@jit(inline="always")
def condition_of(w1x, w1y, w1z, k1, w2x, w2y, w2z, k2, w3x, w3y, w3z, k3):
    """cond(W^-1 diag(k_i)) = cond(diag(k_i)^-1 W) (a matrix and its inverse share it) of one
    state, from the rows w_i (3,) [m] of W and the k_i [m] (eqs. 9-11), as
    :func:`pp3rss.kinematics.singularity_measures` computes it by an SVD: here by one-sided
    Jacobi (Hestenes) on the rows w_i / k_i until they are orthogonal to eps (at most 30
    sweeps), the singular values being the lengths of the rotated rows; inf where some k_i is
    0, else NaN where a rotated row's length is NaN (NaN input), else inf where the smallest
    singular value is 0.  The batch kernel computes it over a chunk at once
    (:func:`conditions`, the same bits)."""
    if k1 == 0.0 or k2 == 0.0 or k3 == 0.0:
        return np.inf
    i1, i2, i3 = 1.0 / k1, 1.0 / k2, 1.0 / k3
    ax, ay, az = w1x * i1, w1y * i1, w1z * i1
    bx, by, bz = w2x * i2, w2y * i2, w2z * i2
    cx, cy, cz = w3x * i3, w3y * i3, w3z * i3
    for _ in range(30):
        r1, ax, ay, az, bx, by, bz = _orthogonalise(ax, ay, az, bx, by, bz)
        r2, ax, ay, az, cx, cy, cz = _orthogonalise(ax, ay, az, cx, cy, cz)
        r3, bx, by, bz, cx, cy, cz = _orthogonalise(bx, by, bz, cx, cy, cz)
        if not (r1 or r2 or r3):
            break
    s1 = ax * ax + ay * ay + az * az
    s2 = bx * bx + by * by + bz * bz
    s3 = cx * cx + cy * cy + cz * cz
    if s1 != s1 or s2 != s2 or s3 != s3:
        return np.nan                    # (max and min would pass over a NaN)
    hi = max(s1, max(s2, s3))
    lo = min(s1, min(s2, s3))
    if lo == 0.0:
        return np.inf
    return sqrt(hi) / sqrt(lo)


@jit(inline="always")
def conditions(res, m, work, out):
    """:func:`condition_of` of samples 0 .. m - 1 of the result buffer (:data:`_F`) into out
    (m,), bitwise as one sample at a time, vectorised across samples: each sweep of the
    one-sided Jacobi iteration runs over the whole chunk (a lane whose rows are orthogonal
    already is left exactly as it is: :func:`_orthogonalise` does not rotate it), until a
    sweep rotates no lane or 30 sweeps.  work: (9, >= m) scratch."""
    for j in range(m):
        i1, i2, i3 = 1.0 / res[_F.k1, j], 1.0 / res[_F.k2, j], 1.0 / res[_F.k3, j]
        work[0, j], work[1, j], work[2, j] = (res[_F.wx1, j] * i1, res[_F.wy1, j] * i1,
                                              res[_F.wz1, j] * i1)
        work[3, j], work[4, j], work[5, j] = (res[_F.wx2, j] * i2, res[_F.wy2, j] * i2,
                                              res[_F.wz2, j] * i2)
        work[6, j], work[7, j], work[8, j] = (res[_F.wx3, j] * i3, res[_F.wy3, j] * i3,
                                              res[_F.wz3, j] * i3)
    for _ in range(30):
        turned = 0
        for j in range(m):
            ax, ay, az = work[0, j], work[1, j], work[2, j]
            bx, by, bz = work[3, j], work[4, j], work[5, j]
            cx, cy, cz = work[6, j], work[7, j], work[8, j]
            r1, ax, ay, az, bx, by, bz = _orthogonalise(ax, ay, az, bx, by, bz)
            r2, ax, ay, az, cx, cy, cz = _orthogonalise(ax, ay, az, cx, cy, cz)
            r3, bx, by, bz, cx, cy, cz = _orthogonalise(bx, by, bz, cx, cy, cz)
            turned += r1 + r2 + r3
            work[0, j], work[1, j], work[2, j] = ax, ay, az
            work[3, j], work[4, j], work[5, j] = bx, by, bz
            work[6, j], work[7, j], work[8, j] = cx, cy, cz
        if turned == 0:
            break
    for j in range(m):
        s1 = work[0, j] * work[0, j] + work[1, j] * work[1, j] + work[2, j] * work[2, j]
        s2 = work[3, j] * work[3, j] + work[4, j] * work[4, j] + work[5, j] * work[5, j]
        s3 = work[6, j] * work[6, j] + work[7, j] * work[7, j] + work[8, j] * work[8, j]
        hi = max(s1, max(s2, s3))
        lo = min(s1, min(s2, s3))
        v = sqrt(hi) / sqrt(lo)
        # condition_of's early returns, in reverse order: the first of them that applies wins
        v = np.inf if lo == 0.0 else v
        v = np.nan if (s1 != s1 or s2 != s2 or s3 != s3) else v
        v = np.inf if (res[_F.k1, j] == 0.0 or res[_F.k2, j] == 0.0
                       or res[_F.k3, j] == 0.0) else v
        out[j] = v


@jit(inline="always")
def reach(c, G, z):
    """How far the middle link of a leg is from closing [m], as
    :func:`pp3rss.kinematics.leg_reach`: min(l - d_min, d_max - l) with d_min, d_max =
    sqrt((r_i -+ a)^2 + h_i^2), r_i the horizontal distance of B_i from the rotary axis and
    h_i = z + p_iz its height (needs p_i only, not theta_i)."""
    h = G.pz + z
    r = sqrt(G.px * G.px + G.py * G.py)
    dmin = sqrt((r - c.a) * (r - c.a) + h * h)
    dmax = sqrt((r + c.a) * (r + c.a) + h * h)
    lo, hi = c.l - dmin, dmax - c.l
    return hi if hi < lo else lo        # min(lo, hi), as a select (vectorised)


#: a leg's rows in batch_full's result buffer, from its first: n_i . (e3 x u_i), sin and cos
#: theta_i, theta_i-dot, theta_i-ddot, the reach margin, w_i and k_i
_LEG = namedtuple("LegRows", "nt sth cth thd thdd reach wx wy wz k")(*range(10))
#: rows of batch_full's result buffer: Q, det(W) / b^3, cos(pitch), then legs 1, 2, 3
#: (:data:`_LEG` each)
_F = namedtuple("FullRows", "fx fy fz tau1 tau2 tau3 type2 euler " + " ".join(
    f"{name}{i}" for i in (1, 2, 3) for name in _LEG._fields))(*range(8 + 3 * len(_LEG)))


@jit(inline="always")
def _put_leg(res, j, first, c, L, z):
    """Leg L's rows (:data:`_LEG`) of sample j in the result buffer, from row ``first``."""
    G = L.geometry
    res[first + _LEG.nt, j] = G.nt
    res[first + _LEG.sth, j] = G.sth
    res[first + _LEG.cth, j] = G.cth
    res[first + _LEG.thd, j] = L.thd
    res[first + _LEG.thdd, j] = L.thdd
    res[first + _LEG.reach, j] = reach(c, G, z)
    res[first + _LEG.wx, j] = G.wx
    res[first + _LEG.wy, j] = G.wy
    res[first + _LEG.wz, j] = G.wz
    res[first + _LEG.k, j] = G.k


@jit()
def batch_full(cst, pose, pd, pdd, tol, check, Q, status, q, qd, qdd, meas, margins):
    """As :func:`batch`, and also the joint motion q, qd, qdd (N, 6) [m, rad; m/s, rad/s;
    m/s^2, rad/s^2] (theta_i = atan2(sin, cos) in (-pi, pi]) and meas (N, 5) = type1 (3),
    type2, euler; if ``margins`` has N rows (else give it 0 rows), also margins (N, 4) =
    cond(W^-1 diag(k_i)) (:func:`condition_of`) and the reach margin of each leg [m]
    (:func:`reach`).

    As :func:`batch`, in chunks: the straight-line model and the reach margins over the chunk
    into a structure-of-arrays buffer (:data:`_F`; vectorised across samples); with
    ``margins`` the condition numbers of the chunk (:func:`conditions`, vectorised too); then
    a scalar loop scattering the outputs, with libm's atan2 for theta_i."""
    c = unpack(cst)
    n = pose.shape[0]
    more = margins.shape[0] == n
    buf = np.empty((len(_R), CHUNK))
    res = np.empty((len(_F), CHUNK))
    sta = np.empty(CHUNK, dtype=np.int64)
    work = np.empty((9, CHUNK))
    cond = np.empty(CHUNK)
    nbad = 0
    for j0 in range(0, n, CHUNK):
        m = min(CHUNK, n - j0)
        gather(pose, pd, pdd, j0, m, buf)
        for j in range(m):
            r = core_at(c, buf, j, tol, check)
            sta[j] = r.status
            F = r.forces
            res[_F.fx, j] = F.fx
            res[_F.fy, j] = F.fy
            res[_F.fz, j] = F.fz
            res[_F.tau1, j] = F.tau1
            res[_F.tau2, j] = F.tau2
            res[_F.tau3, j] = F.tau3
            res[_F.type2, j] = r.type2
            res[_F.euler, j] = r.euler
            z = buf[_R.z, j]
            _put_leg(res, j, _F.nt1, c, r.leg1, z)
            _put_leg(res, j, _F.nt2, c, r.leg2, z)
            _put_leg(res, j, _F.nt3, c, r.leg3, z)
        if more:
            conditions(res, m, work, cond)
        for j in range(m):
            k = j0 + j
            status[k] = sta[j]
            if sta[j] != 0:
                nbad += 1
            for i in range(6):
                Q[k, i] = res[_F.fx + i, j]
            for i in range(3):
                q[k, i], qd[k, i], qdd[k, i] = pose[k, i], pd[k, i], pdd[k, i]
                L = _F.nt1 + len(_LEG) * i
                meas[k, i] = res[L + _LEG.nt, j]
                q[k, 3 + i] = atan2(res[L + _LEG.sth, j], res[L + _LEG.cth, j])
                qd[k, 3 + i] = res[L + _LEG.thd, j]
                qdd[k, 3 + i] = res[L + _LEG.thdd, j]
            meas[k, 3], meas[k, 4] = res[_F.type2, j], res[_F.euler, j]
            if more:
                margins[k, 0] = cond[j]
                margins[k, 1] = res[_F.reach1, j]
                margins[k, 2] = res[_F.reach2, j]
                margins[k, 3] = res[_F.reach3, j]
    return nbad


@jit()
def single(cst, pose, pd, pdd, tol, check, out):
    """Q (6,) of one state into ``out``; pose, pd, pdd (6,).  Returns the status."""
    c = unpack(cst)
    r = sample(c, pose[0], pose[1], pose[2], pose[3], pose[4], pose[5],
               pd[0], pd[1], pd[2], pd[3], pd[4], pd[5],
               pdd[0], pdd[1], pdd[2], pdd[3], pdd[4], pdd[5], tol, check)
    out[0] = r.forces.fx
    out[1] = r.forces.fy
    out[2] = r.forces.fz
    out[3] = r.forces.tau1
    out[4] = r.forces.tau2
    out[5] = r.forces.tau3
    return r.status


@jit()
def ik_single(cst, pose, q):
    """Inverse kinematics (eqs. 4-8, the robot's branches) of one pose (6,) [m, rad] into q (6,)
    [m, rad], theta_i in (-pi, pi].  Returns the status: 0, UNREACHABLE with the bits of the
    legs that cannot close (:func:`leg_status`; NaN for their theta_i), NONFINITE for a pose
    that is not finite."""
    c = unpack(cst)
    sf, cf = sincos_any(pose[3])
    st, ct = sincos_any(pose[4])
    sp, cp = sincos_any(pose[5])
    R = rotation(cf, sf, ct, st, cp, sp)
    z = pose[2]
    Px, Py, Pz = leg_p(c, 0, R)
    bad1, cth, sth = leg_ik(c, 0, Px, Py, Pz, z)
    q[3] = joint_angle(sth, cth)
    Px, Py, Pz = leg_p(c, 1, R)
    bad2, cth, sth = leg_ik(c, 1, Px, Py, Pz, z)
    q[4] = joint_angle(sth, cth)
    Px, Py, Pz = leg_p(c, 2, R)
    bad3, cth, sth = leg_ik(c, 2, Px, Py, Pz, z)
    q[5] = joint_angle(sth, cth)
    q[0], q[1], q[2] = pose[0], pose[1], pose[2]
    status = leg_status(bad1, bad2, bad3)
    if not isfinite(pose[0] + pose[1] + pose[2] + pose[3] + pose[4] + pose[5]):
        status |= NONFINITE
    return status


@jit()
def rates_single(cst, pose, pd, pdd, tol, check, q, qd, qdd):
    """The joint motion of one task-space state: q, q-dot, q-ddot (6,) [m, rad; m/s, rad/s;
    m/s^2, rad/s^2] (theta_i in (-pi, pi]) of pose, its Euler-angle rates and accelerations (6,)
    (IK eqs. 4-8, rates eqs. 9-13, as :func:`batch_full`).  Returns the status of
    :func:`core`: UNREACHABLE (with the legs' bits), SINGULAR (with ``check``, within ``tol``
    of a type I, type II or Euler-angle singularity), NONFINITE (a rate not finite)."""
    c = unpack(cst)
    sf, cf = sincos_any(pose[3])
    st, ct = sincos_any(pose[4])
    sp, cp = sincos_any(pose[5])
    R = rotation(cf, sf, ct, st, cp, sp)
    Ox, Oy, Oz, Odx, Ody, Odz = angular_velocity(ct, st, cp, sp, pd[3], pd[4], pd[5], pdd[3],
                                                 pdd[4], pdd[5])
    z, zd, zdd = pose[2], pd[2], pdd[2]
    bad1, G1, V1, thd1, thdd1 = leg_rates(c, 0, R, z, Ox, Oy, Oz, Odx, Ody, Odz, zdd, zd)
    bad2, G2, V2, thd2, thdd2 = leg_rates(c, 1, R, z, Ox, Oy, Oz, Odx, Ody, Odz, zdd, zd)
    bad3, G3, V3, thd3, thdd3 = leg_rates(c, 2, R, z, Ox, Oy, Oz, Odx, Ody, Odz, zdd, zd)
    type2 = adjugate(G1, G2, G3).det * c.inv_b3
    for i in range(3):
        q[i], qd[i], qdd[i] = pose[i], pd[i], pdd[i]
    q[3], q[4], q[5] = joint_angle(G1.sth, G1.cth), joint_angle(G2.sth, G2.cth), joint_angle(
        G3.sth, G3.cth)
    qd[3], qd[4], qd[5] = thd1, thd2, thd3
    qdd[3], qdd[4], qdd[5] = thdd1, thdd2, thdd3
    status = leg_status(bad1, bad2, bad3)
    if check and (abs(G1.nt) < tol or abs(G2.nt) < tol or abs(G3.nt) < tol or abs(type2) < tol
                  or abs(ct) < tol):
        status |= SINGULAR
    if not isfinite(thd1 + thd2 + thd3 + thdd1 + thdd2 + thdd3 + pose[0] + pose[1] + pd[0]
                    + pd[1] + pdd[0] + pdd[1]):
        status |= NONFINITE
    return status
