"""Compiled joint loads: the Newton-Euler reactions of :mod:`pp3rss.loads`, one sample per loop
iteration, from the pose, Euler-angle rates and accelerations.

The same steps as the numpy reference :func:`pp3rss.loads.reactions` (its module doc has the
equations), written out with 3-tuples: per leg the IK, the frame (eqs. 9-11), theta_i-dot and
theta_i-ddot (eq. 13) and the accelerations of A_i, B_i and the centres of mass
(:func:`leg_loads`, from the phases of :mod:`pp3rss.fast.legs`); then the platform's moment
equation s = -W^-T F_Omega, F_M, the rotary links, the piston and the carriages
(:func:`sample_loads`).  Outputs the value columns of :data:`pp3rss.loads.VALUES` and the
recovered actuator forces Q.  A sample gets the status bits of :mod:`pp3rss.fast.jit`
(UNREACHABLE, SINGULAR within ``tol``, NONFINITE); :func:`joint_loads` then returns None and the
caller runs the reference, which raises the located error.
"""
from __future__ import annotations

from collections import namedtuple
from math import isfinite

import numpy as np

from .jit import NONFINITE, SINGULAR, UNREACHABLE, jit
from .layout import OFF, constants
from .legs import (adjugate, angular_velocity, leg_frame, leg_ik, leg_p, leg_vel,
                   platform_wrench, rotation)
from .record import unpack
from .trig import sincos_any

#: number of value columns (len(pp3rss.loads.VALUES)); tests check the two agree
NCOL = 53

#: leg i of a sample: bad (cannot close), its LegGeometry, theta_i-dot, theta_i-ddot, the
#: middle link's f = m_l (a_G - g) and particular solution F0 at B_i (s_i = 0), the rotary
#: link's f_a = m_a (a_G - g)
LegLoads = namedtuple("LegLoads", "bad geometry thd thdd f F0 fa")


@jit(inline="always")
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@jit(inline="always")
def leg_loads(c, i, R, z, Ox, Oy, Oz, Odx, Ody, Odz, xdd, ydd, zdd, zd):
    """Leg i (:class:`LegLoads`) from R, z [m], Omega, Omega-dot, a_M and z-dot."""
    Px, Py, Pz = leg_p(c, i, R)
    bad, cth, sth = leg_ik(c, i, Px, Py, Pz, z)
    G = leg_frame(c, Px, Py, Pz, z, cth, sth)
    ik = 1.0 / G.k
    thd = (G.nz * zd + (G.wx * Ox + G.wy * Oy + G.wz * Oz)) * ik
    V = leg_vel(c, G, Ox, Oy, Oz, thd, zd)
    thdd = (G.nz * zdd + (G.wx * Odx + G.wy * Ody + G.wz * Odz) + V.c) * ik
    g0, g1, g2 = c[OFF.g], c[OFF.g + 1], c[OFF.g + 2]
    a, invl = c.a, c.inv_l
    # accelerations of B_i (with the platform) and A_i (base and rotary link, eq. 14)
    aBx = (Ody * Pz - Odz * Py) + V.oopx + xdd
    aBy = (Odz * Px - Odx * Pz) + V.oopy + ydd
    aBz = (Odx * Py - Ody * Px) + V.oopz + zdd
    athdd = a * thdd
    aAx = xdd - athdd * sth - V.athd2 * cth
    aAy = ydd + athdd * cth - V.athd2 * sth
    # middle link: alpha = n x (a_B - a_A) / l, tau = I_G alpha = I_lt alpha (perpendicular to
    # n: zero spin, omega x I_G omega = 0; the I_la part below is 0 to round-off)
    n = (G.nx, G.ny, G.nz)
    al = cross(n, (aBx - aAx, aBy - aAy, aBz))
    al = (al[0] * invl, al[1] * invl, al[2] * invl)
    na = c.dI_l * (n[0] * al[0] + n[1] * al[1] + n[2] * al[2])
    tau = (c.I_lt * al[0] + na * n[0], c.I_lt * al[1] + na * n[1], c.I_lt * al[2] + na * n[2])
    lam, ml = c.lam, c.m_l
    oml = 1.0 - lam
    f = (ml * ((oml * aAx + lam * aBx) - g0), ml * ((oml * aAy + lam * aBy) - g1),
         ml * (lam * aBz - g2))
    txn = cross(tau, n)
    F0 = (lam * f[0] + txn[0] * invl, lam * f[1] + txn[1] * invl, lam * f[2] + txn[2] * invl)
    # rotary link: a_G = a_base + c_a theta-ddot t_i - c_a theta-dot^2 u_i
    ca, ma = c.c_a, c.m_a
    cthdd = ca * thdd
    cthd2 = ca * thd * thd
    fa = (ma * ((xdd - cthdd * sth - cthd2 * cth) - g0),
          ma * ((ydd + cthdd * cth - cthd2 * sth) - g1), ma * (0.0 - g2))
    return LegLoads(bad, G, thd, thdd, f, F0, fa)


@jit(inline="always")
def _finish_leg(c, L, s):
    """Middle link and rotary link i with the axial force s_i known: (F_Bl, F_A, F_R, M_R), the
    force on the link at B_i and at A_i, the bearing force and the base's moment about B."""
    G = L.geometry
    n = (G.nx, G.ny, G.nz)
    FBl = (L.F0[0] + s * n[0], L.F0[1] + s * n[1], L.F0[2] + s * n[2])
    FA = (L.f[0] - FBl[0], L.f[1] - FBl[1], L.f[2] - FBl[2])
    FR = (L.fa[0] + FA[0], L.fa[1] + FA[1], L.fa[2] + FA[2])
    u = (G.cth, G.sth, 0.0)
    a, ca = c.a, c.c_a
    m1 = cross((ca * u[0], ca * u[1], 0.0), L.fa)
    m2 = cross((a * u[0], a * u[1], 0.0), FA)
    MR = (m1[0] + m2[0], m1[1] + m2[1], (c.I_aG * L.thdd) + (m1[2] + m2[2]))
    return FBl, FA, FR, MR


@jit(inline="always")
def sample_loads(c, x, y, z, roll, pitch, yaw, xd, yd, zd, rolld, pitchd, yawd,
                 xdd, ydd, zdd, rolldd, pitchdd, yawdd, tol, out, Q):
    """The value columns (NCOL,) into ``out`` and Q (6,) into ``Q`` of one sample; returns the
    status bits."""
    sf, cf = sincos_any(roll)
    st, ct = sincos_any(pitch)
    sp, cp = sincos_any(yaw)
    R = rotation(cf, sf, ct, st, cp, sp)
    Ox, Oy, Oz, Odx, Ody, Odz = angular_velocity(ct, st, cp, sp, rolld, pitchd, yawd, rolldd,
                                                 pitchdd, yawdd)
    L1 = leg_loads(c, 0, R, z, Ox, Oy, Oz, Odx, Ody, Odz, xdd, ydd, zdd, zd)
    L2 = leg_loads(c, 1, R, z, Ox, Oy, Oz, Odx, Ody, Odz, xdd, ydd, zdd, zd)
    L3 = leg_loads(c, 2, R, z, Ox, Oy, Oz, Odx, Ody, Odz, xdd, ydd, zdd, zd)
    g0, g1, g2 = c[OFF.g], c[OFF.g + 1], c[OFF.g + 2]
    # platform: c = R c_P, f_P = m_P (a_G - g), tau_P = R (I_P wd + w x I_P w) in {M}
    cx, cy, cz, fx, fy, fz, tbx, tby, tbz = platform_wrench(c, R, Ox, Oy, Oz, Odx, Ody, Odz,
                                                            xdd, ydd, zdd, g0, g1, g2)
    cv = (cx, cy, cz)
    fP = (fx, fy, fz)
    cf_ = cross(cv, fP)
    p1 = cross((L1.geometry.px, L1.geometry.py, L1.geometry.pz), L1.F0)
    p2 = cross((L2.geometry.px, L2.geometry.py, L2.geometry.pz), L2.F0)
    p3 = cross((L3.geometry.px, L3.geometry.py, L3.geometry.pz), L3.F0)
    FOx = cf_[0] + (R.r00 * tbx + R.r01 * tby + R.r02 * tbz) + p1[0] + p2[0] + p3[0]
    FOy = cf_[1] + (R.r10 * tbx + R.r11 * tby + R.r12 * tbz) + p1[1] + p2[1] + p3[1]
    FOz = cf_[2] + (R.r20 * tbx + R.r21 * tby + R.r22 * tbz) + p1[2] + p2[2] + p3[2]
    # W^T s = -F_Omega: s_i = -(adj(W) columns . F_Omega) / det
    A = adjugate(L1.geometry, L2.geometry, L3.geometry)
    idet = 1.0 / A.det
    s1 = -(A.c12x * FOx + A.c12y * FOy + A.c12z * FOz) * idet
    s2 = -(A.c20x * FOx + A.c20y * FOy + A.c20z * FOz) * idet
    s3 = -(A.c01x * FOx + A.c01y * FOy + A.c01z * FOz) * idet
    B1, A1, R1, M1 = _finish_leg(c, L1, s1)
    B2, A2, R2, M2 = _finish_leg(c, L2, s2)
    B3, A3, R3, M3 = _finish_leg(c, L3, s3)
    # F_A (0..8), F_B = -F_Bl (9..17), F_M (18..20), N (21..23)
    legs = ((A1, B1, L1, s1), (A2, B2, L2, s2), (A3, B3, L3, s3))
    lam = c.lam
    for i in range(3):
        FA, FBl, L, s = legs[i]
        G = L.geometry
        for j in range(3):
            out[3 * i + j] = FA[j]
            out[9 + 3 * i + j] = -FBl[j]
        fn = L.f[0] * G.nx + L.f[1] * G.ny + L.f[2] * G.nz
        out[21 + i] = s + (lam - 0.5) * fn
    FM = (fP[0] + B1[0] + B2[0] + B3[0], fP[1] + B1[1] + B2[1] + B3[1],
          fP[2] + B1[2] + B2[2] + B3[2])
    out[18], out[19], out[20] = FM[0], FM[1], FM[2]
    # rotary links' bearings (24 + 5 i: F_R x y z, M_R x y)
    rot = ((R1, M1), (R2, M2), (R3, M3))
    for i in range(3):
        FR, MR = rot[i]
        k = 24 + 5 * i
        out[k], out[k + 1], out[k + 2], out[k + 3], out[k + 4] = FR[0], FR[1], FR[2], MR[0], MR[1]
    # piston: F_b = m_z (a_M - g) + F_M, M_P = z e3 x F_b
    mz = c.m_z
    Fb = (mz * (xdd - g0) + FM[0], mz * (ydd - g1) + FM[1], mz * (zdd - g2) + FM[2])
    MPx, MPy = -z * Fb[1], z * Fb[0]
    out[39], out[40], out[41], out[42] = Fb[0], Fb[1], MPx, MPy
    # Y carriage: F_XY = m_y (a_Y - g) + sum F_R + F_b, M_XY = sum M_R + M_P
    my = c.m_y
    FXY = (my * (xdd - g0) + (R1[0] + R2[0] + R3[0]) + Fb[0],
           my * (ydd - g1) + (R1[1] + R2[1] + R3[1]) + Fb[1],
           my * (0.0 - g2) + (R1[2] + R2[2] + R3[2]) + Fb[2])
    MXY = ((M1[0] + M2[0] + M3[0]) + MPx, (M1[1] + M2[1] + M3[1]) + MPy, M1[2] + M2[2] + M3[2])
    out[43], out[44], out[45], out[46], out[47] = FXY[0], FXY[2], MXY[0], MXY[1], MXY[2]
    # X carriage: F_GX = m_x (a_X - g) + F_XY, M_GX = M_XY
    mx = c.m_x
    FGX = (mx * (xdd - g0) + FXY[0], mx * (0.0 - g1) + FXY[1], mx * (0.0 - g2) + FXY[2])
    out[48], out[49], out[50], out[51], out[52] = FGX[1], FGX[2], MXY[0], MXY[1], MXY[2]
    Q[0], Q[1], Q[2], Q[3], Q[4], Q[5] = FGX[0], FXY[1], Fb[2], M1[2], M2[2], M3[2]
    status = 0
    if L1.bad or L2.bad or L3.bad:
        status = UNREACHABLE
    type2 = A.det * c.inv_b3
    if (abs(L1.geometry.nt) < tol or abs(L2.geometry.nt) < tol or abs(L3.geometry.nt) < tol
            or abs(type2) < tol or abs(ct) < tol):
        status |= SINGULAR
    total = Q[0] + Q[1] + Q[2] + Q[3] + Q[4] + Q[5]
    for k in range(NCOL):
        total += out[k]
    if not isfinite(total):
        status |= NONFINITE
    return status


@jit()
def batch(cst, pose, pd, pdd, tol, out, Q, status):
    """Value columns out (N, NCOL), Q (N, 6) and status (N,) of N samples; pose, pd, pdd (N, 6)
    C-contiguous.  Returns the number of flagged samples."""
    c = unpack(cst)
    nbad = 0
    for k in range(pose.shape[0]):
        st = sample_loads(c, pose[k, 0], pose[k, 1], pose[k, 2], pose[k, 3], pose[k, 4],
                          pose[k, 5], pd[k, 0], pd[k, 1], pd[k, 2], pd[k, 3], pd[k, 4],
                          pd[k, 5], pdd[k, 0], pdd[k, 1], pdd[k, 2], pdd[k, 3], pdd[k, 4],
                          pdd[k, 5], tol, out[k], Q[k])
        status[k] = st
        if st != 0:
            nbad += 1
    return nbad


def joint_loads(p, pose, pose_dot, pose_ddot, tol):
    """(values (N, NCOL), Q (N, 6)) [N, N m] of a motion's pose, Euler-angle rates and
    accelerations (N, 6) [m, rad; m/s, rad/s; m/s^2, rad/s^2], compiled; ``None`` if some
    sample is unreachable, within ``tol`` of a singularity or not finite, or the inputs are not
    (N, 6) floats (the caller's reference path then raises the located error)."""
    try:
        arrs = [np.ascontiguousarray(x, dtype=np.float64) for x in (pose, pose_dot, pose_ddot)]
    except (ValueError, TypeError):
        return None
    if any(a.ndim != 2 or a.shape[1] != 6 or a.shape != arrs[0].shape for a in arrs):
        return None
    n = arrs[0].shape[0]
    out, Q = np.empty((n, NCOL)), np.empty((n, 6))
    status = np.empty(n, dtype=np.int8)
    if batch(constants(p), *arrs, float(tol), out, Q, status):
        return None
    return out, Q
