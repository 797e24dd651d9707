"""Joint-space kernels: forward kinematics, singularity margin, forward dynamics, and the
simulation's right-hand side.

A joint-space state is q = [q_x, q_y, q_z, theta_1..3] with q-dot; the pose of q is found by
Newton's method from a guess (:func:`fk`, as :func:`pp3rss.kinematics.forward_kinematics`).  The
legs then use the given theta_i (not the IK's), and the platform's angular velocity and
acceleration come from the velocity and acceleration closures (eqs. 9-13, as
:func:`pp3rss.kinematics.state_from_joint`):

    W Omega = K theta-dot - n_z z-dot,    W Omega-dot = K theta-ddot - n_z z-ddot - c

with the same leg phases and assembly as the task-space kernels (:mod:`pp3rss.fast.legs`).
Forward dynamics, qddot = M^-1 (Q - h) (eq. 16 in joint space, :func:`fd`): column j of M is Q
at qddot = e_j, qdot = 0, g = 0, and h is Q at qddot = 0 with qdot and gravity (as
:func:`pp3rss.dynamics.forward_dynamics`), both built by :func:`system`; the 6 x 6 system is
solved by Gaussian elimination with partial pivoting (:func:`solve6`).  The constants vector may
carry an inertia added to M's diagonal (entry ``rot``, 0 for the robot itself; the reflected
rotor inertia of drives, :func:`pp3rss.fast.layout.with_added_inertia`).  :func:`rhs` and
:func:`rhs_into` are the whole right-hand side of :func:`pp3rss.simulate.simulate` (forward
kinematics warm-started from the last pose, then qddot), :func:`margin` its singularity event,
:func:`mass_bias` gives M and h of a joint state (computed-torque control).  (M and h do not
depend on x, y, x-dot, y-dot: the XY table only translates.)
"""
from __future__ import annotations

from math import atan2, isfinite, sqrt

import numpy as np

from .layout import FK_MAXITER, FK_MODE_TOL, FK_TOL, OFF
from .record import unpack
from .jit import NO_FK, NONFINITE, SINGULAR, jit
from .legs import (LegVelocity, adjugate, assemble, leg_acc, leg_frame, leg_ik, leg_p, leg_vel,
                   rotation, wsolve)
from .trig import sincos_any


@jit()
def fk(cst, z, th1, th2, th3, roll, pitch, yaw, tol):
    """Forward kinematics of one configuration (as kinematics.forward_kinematics).

    Newton's method on eta = (roll, pitch, yaw) [rad] from the guess, for the closures
    f_i = (|d_i|^2 - l^2) / (2 l) = 0, d_i = z e3 + R b v'_i - a u_i (eq. 3), Newton matrix
    W E(eta) (eqs. 9-11), steps limited to 0.5 rad; then the working-mode check (the IK of the
    result under the robot's branches gives back theta_i to FK_MODE_TOL).
    z [m], theta_i [rad]; tol [m].  Returns (status, roll, pitch, yaw): status 0, or NO_FK if
    Newton does not reach tol within FK_MAXITER steps or the result is of another working mode.
    """
    maxiter = FK_MAXITER
    c = unpack(cst)
    a = c.a
    ll = c.l
    s1, c1 = sincos_any(th1)
    s2, c2 = sincos_any(th2)
    s3, c3 = sincos_any(th3)
    # base_i = z e3 - a u_i
    b1x, b1y = -a * c1, -a * s1
    b2x, b2y = -a * c2, -a * s2
    b3x, b3y = -a * c3, -a * s3
    l2 = ll * ll
    two_l = 2.0 * ll
    P1x = P1y = P1z = P2x = P2y = P2z = P3x = P3y = P3z = 0.0
    converged = False
    for it in range(maxiter + 1):
        sf, cf = sincos_any(roll)
        st, ct = sincos_any(pitch)
        sp, cp = sincos_any(yaw)
        R = rotation(cf, sf, ct, st, cp, sp)
        P1x, P1y, P1z = leg_p(c, 0, R)
        P2x, P2y, P2z = leg_p(c, 1, R)
        P3x, P3y, P3z = leg_p(c, 2, R)
        d1x, d1y, d1z = b1x + P1x, b1y + P1y, z + P1z
        d2x, d2y, d2z = b2x + P2x, b2y + P2y, z + P2z
        d3x, d3y, d3z = b3x + P3x, b3y + P3y, z + P3z
        f1 = ((d1x * d1x + d1y * d1y + d1z * d1z) - l2) / two_l
        f2 = ((d2x * d2x + d2y * d2y + d2z * d2z) - l2) / two_l
        f3 = ((d3x * d3x + d3y * d3y + d3z * d3z) - l2) / two_l
        if abs(f1) < tol and abs(f2) < tol and abs(f3) < tol:
            converged = True
            break
        if it == maxiter:
            break
        # rows of the Newton matrix A = W E(eta), w_i = p_i x d_i / l, columns of E:
        # Rz Ry e1 = (cp ct, sp ct, -st), Rz e2 = (-sp, cp, 0), e3
        e0x, e0y, e0z = cp * ct, sp * ct, -st
        n1x, n1y, n1z = d1x / ll, d1y / ll, d1z / ll
        n2x, n2y, n2z = d2x / ll, d2y / ll, d2z / ll
        n3x, n3y, n3z = d3x / ll, d3y / ll, d3z / ll
        w1x, w1y, w1z = P1y * n1z - P1z * n1y, P1z * n1x - P1x * n1z, P1x * n1y - P1y * n1x
        w2x, w2y, w2z = P2y * n2z - P2z * n2y, P2z * n2x - P2x * n2z, P2x * n2y - P2y * n2x
        w3x, w3y, w3z = P3y * n3z - P3z * n3y, P3z * n3x - P3x * n3z, P3x * n3y - P3y * n3x
        A00, A01, A02 = w1x * e0x + w1y * e0y + w1z * e0z, w1y * cp - w1x * sp, w1z
        A10, A11, A12 = w2x * e0x + w2y * e0y + w2z * e0z, w2y * cp - w2x * sp, w2z
        A20, A21, A22 = w3x * e0x + w3y * e0y + w3z * e0z, w3y * cp - w3x * sp, w3z
        # step = A^-1 f by the adjugate (as kinematics._solve3)
        k0x, k0y, k0z = A11 * A22 - A12 * A21, A12 * A20 - A10 * A22, A10 * A21 - A11 * A20
        k1x, k1y, k1z = A21 * A02 - A22 * A01, A22 * A00 - A20 * A02, A20 * A01 - A21 * A00
        k2x, k2y, k2z = A01 * A12 - A02 * A11, A02 * A10 - A00 * A12, A00 * A11 - A01 * A10
        det = A00 * k0x + A01 * k0y + A02 * k0z
        dr = (k0x * f1 + k1x * f2 + k2x * f3) / det
        dp = (k0y * f1 + k1y * f2 + k2y * f3) / det
        dy = (k0z * f1 + k1z * f2 + k2z * f3) / det
        dr = dr if isfinite(dr) else 0.0
        dp = dp if isfinite(dp) else 0.0
        dy = dy if isfinite(dy) else 0.0
        # limit the step so that a poor guess cannot throw Newton into another assembly mode
        norm = sqrt(dr * dr + dp * dp + dy * dy)
        if norm > 0.5:
            sc = 0.5 / max(norm, 1e-300)
            dr, dp, dy = dr * sc, dp * sc, dy * sc
        roll, pitch, yaw = roll - dr, pitch - dp, yaw - dy
    if not converged:
        return NO_FK, roll, pitch, yaw
    # the working mode: the IK of the result (robot's branches) must give back theta_i
    for i in range(3):
        if i == 0:
            bad, ci, si = leg_ik(c, 0, P1x, P1y, P1z, z)
            cq, sq = c1, s1
        elif i == 1:
            bad, ci, si = leg_ik(c, 1, P2x, P2y, P2z, z)
            cq, sq = c2, s2
        else:
            bad, ci, si = leg_ik(c, 2, P3x, P3y, P3z, z)
            cq, sq = c3, s3
        # theta_ik - theta_i, wrapped to (-pi, pi]
        if bad or not (abs(atan2(si * cq - ci * sq, ci * cq + si * sq)) < FK_MODE_TOL):
            return NO_FK, roll, pitch, yaw
    return 0, roll, pitch, yaw


@jit()
def fk_single(cst, q, guess, tol, pose):
    """Forward kinematics of q (6,) [m, rad] from the pose ``guess`` (6,) (its angles are
    Newton's start) into pose (6,) [m, rad], by :func:`fk` with the tolerance ``tol`` [m].
    Returns 0, NONFINITE (q or the guess's angles not finite; pose untouched) or NO_FK."""
    if not isfinite(q[0] + q[1] + q[2] + q[3] + q[4] + q[5] + guess[3] + guess[4] + guess[5]):
        return NONFINITE
    st, roll, pitch, yaw = fk(cst, q[2], q[3], q[4], q[5], guess[3], guess[4], guess[5], tol)
    pose[0], pose[1], pose[2] = q[0], q[1], q[2]
    pose[3], pose[4], pose[5] = roll, pitch, yaw
    return st


@jit(inline="always")
def leg_geometry(c, i, R, z, theta):
    """Leg i (:class:`LegGeometry`) at a configuration with given theta_i [rad]."""
    Px, Py, Pz = leg_p(c, i, R)
    sth, cth = sincos_any(theta)
    return leg_frame(c, Px, Py, Pz, z, cth, sth)


@jit(inline="always")
def joint_geometry(c, roll, pitch, yaw, z, th1, th2, th3):
    """R, the three legs' :class:`LegGeometry`, adj(W) and det(W) (:class:`Adjugate`) and
    cos(pitch) at a configuration (pose angles [rad], z [m], theta_i [rad])."""
    sf, cf = sincos_any(roll)
    st, ct = sincos_any(pitch)
    sp, cp = sincos_any(yaw)
    R = rotation(cf, sf, ct, st, cp, sp)
    G1 = leg_geometry(c, 0, R, z, th1)
    G2 = leg_geometry(c, 1, R, z, th2)
    G3 = leg_geometry(c, 2, R, z, th3)
    return R, G1, G2, G3, adjugate(G1, G2, G3), ct


@jit(inline="always")
def margin_at(c, roll, pitch, yaw, z, th1, th2, th3, tol):
    """min(|n_i . (e3 x u_i)|, |det(W)| / b^3, |cos(pitch)|) - tol at a configuration
    (the measures of kinematics.singularity_measures, with the given theta_i)."""
    R, G1, G2, G3, A, ct = joint_geometry(c, roll, pitch, yaw, z, th1, th2, th3)
    return min(abs(G1.nt), abs(G2.nt), abs(G3.nt), abs(A.det * c.inv_b3), abs(ct)) - tol


@jit(inline="always")
def system(c, roll, pitch, yaw, z, zd, th1, th2, th3, thd1, thd2, thd3,
           Q0, Q1, Q2, Q3, Q4, Q5, M):
    """Fill M (6, 7) with the augmented system [M + diag(rot) | Q - h] of one state.

    M (6 x 6) and h (6) are the Gibbs-Appell Q of :func:`pp3rss.fast.legs.assemble` at the unit
    accelerations (no velocity, no gravity; columns q_z and theta_i, the q_x and q_y columns by
    symmetry) and at qddot = 0 (velocity and gravity); rot (6) is
    the constants' added diagonal inertia (0 unless :func:`pp3rss.fast.layout.with_added_inertia`
    set it).  Arguments as :func:`fd`.
    """
    R, G1, G2, G3, A, ct = joint_geometry(c, roll, pitch, yaw, z, th1, th2, th3)
    g0, g1, g2 = c[OFF.g], c[OFF.g + 1], c[OFF.g + 2]
    # Omega from W Omega = K theta-dot - n_z z-dot (eqs. 9-11)
    Ox, Oy, Oz = wsolve(A, G1.k * thd1 - G1.nz * zd, G2.k * thd2 - G2.nz * zd,
                        G3.k * thd3 - G3.nz * zd)
    V1 = leg_vel(c, G1, Ox, Oy, Oz, thd1, zd)
    V2 = leg_vel(c, G2, Ox, Oy, Oz, thd2, zd)
    V3 = leg_vel(c, G3, Ox, Oy, Oz, thd3, zd)
    # h: qddot = 0, so W Omega-dot = -c (eq. 13)
    Odx, Ody, Odz = wsolve(A, -V1.c, -V2.c, -V3.c)
    F1 = leg_acc(c, G1, V1, thd1, 0.0, Odx, Ody, Odz, 0.0, 0.0, 0.0, g0, g1, g2)
    F2 = leg_acc(c, G2, V2, thd2, 0.0, Odx, Ody, Odz, 0.0, 0.0, 0.0, g0, g1, g2)
    F3 = leg_acc(c, G3, V3, thd3, 0.0, Odx, Ody, Odz, 0.0, 0.0, 0.0, g0, g1, g2)
    h = assemble(c, R, Ox, Oy, Oz, Odx, Ody, Odz, 0.0, 0.0, 0.0, g0, g1, g2,
                 G1, G2, G3, F1, F2, F3)
    M[0, 6] = Q0 - h.fx
    M[1, 6] = Q1 - h.fy
    M[2, 6] = Q2 - h.fz
    M[3, 6] = Q3 - h.tau1
    M[4, 6] = Q4 - h.tau2
    M[5, 6] = Q5 - h.tau3
    V0 = LegVelocity(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)      # no velocity
    # columns q_z, theta_1..3 by the unit accelerations; the q_x and q_y columns by the symmetry
    # of M (the Hessian of the kinetic energy): a unit x- or y-acceleration translates every body
    # it carries without turning any, so M_xx is the total mass, M_yy the mass without the X
    # carriage, M_xy = 0, and M_jx = M_xj, M_jy = M_yj come from the other columns
    for j in range(2, 6):
        xdd = 0.0
        ydd = 0.0
        zdd = 1.0 if j == 2 else 0.0
        e1 = 1.0 if j == 3 else 0.0
        e2 = 1.0 if j == 4 else 0.0
        e3 = 1.0 if j == 5 else 0.0
        # W Omega-dot = K theta-ddot - n_z z-ddot (c = 0 without velocity)
        Odx, Ody, Odz = wsolve(A, G1.k * e1 - G1.nz * zdd, G2.k * e2 - G2.nz * zdd,
                               G3.k * e3 - G3.nz * zdd)
        F1 = leg_acc(c, G1, V0, 0.0, e1, Odx, Ody, Odz, xdd, ydd, zdd, 0.0, 0.0, 0.0)
        F2 = leg_acc(c, G2, V0, 0.0, e2, Odx, Ody, Odz, xdd, ydd, zdd, 0.0, 0.0, 0.0)
        F3 = leg_acc(c, G3, V0, 0.0, e3, Odx, Ody, Odz, xdd, ydd, zdd, 0.0, 0.0, 0.0)
        col = assemble(c, R, 0.0, 0.0, 0.0, Odx, Ody, Odz, xdd, ydd, zdd, 0.0, 0.0, 0.0,
                       G1, G2, G3, F1, F2, F3)
        M[0, j] = col.fx
        M[1, j] = col.fy
        M[2, j] = col.fz
        M[3, j] = col.tau1
        M[4, j] = col.tau2
        M[5, j] = col.tau3
    mass_y = c.m_y + c.m_z + 3.0 * c.m_a + 3.0 * c.m_l + c.m_P
    M[0, 0] = c.m_x + mass_y
    M[1, 1] = mass_y
    M[0, 1] = 0.0
    M[1, 0] = 0.0
    for j in range(2, 6):
        M[j, 0] = M[0, j]
        M[j, 1] = M[1, j]
    for j in range(6):
        M[j, j] += c[OFF.rot + j]


@jit(inline="always")
def solve6(M, out):
    """Solve the augmented system M (6, 7) (overwritten) into out (6,) by Gaussian elimination
    with partial pivoting; returns 0, or SINGULAR for a zero pivot or a non-finite result."""
    for k in range(6):
        piv = k
        big = abs(M[k, k])
        for i in range(k + 1, 6):
            if abs(M[i, k]) > big:
                big = abs(M[i, k])
                piv = i
        if big == 0.0:
            return SINGULAR
        if piv != k:
            for j in range(k, 7):
                tmp = M[k, j]
                M[k, j] = M[piv, j]
                M[piv, j] = tmp
        for i in range(k + 1, 6):
            f = M[i, k] / M[k, k]
            for j in range(k + 1, 7):
                M[i, j] -= f * M[k, j]
    status = 0
    for k in range(5, -1, -1):
        s = M[k, 6]
        for j in range(k + 1, 6):
            s -= M[k, j] * out[j]
        x = s / M[k, k]
        out[k] = x
        if not isfinite(x):
            status = SINGULAR
    return status


@jit()
def fd(cst, roll, pitch, yaw, z, zd, th1, th2, th3, thd1, thd2, thd3,
       Q0, Q1, Q2, Q3, Q4, Q5, out):
    """Joint accelerations qddot = (M + diag(rot))^-1 (Q - h) of one state into out (6,).

    Configuration: roll, pitch, yaw [rad] (its pose), z [m], theta_i [rad]; rates z-dot [m/s],
    theta_i-dot [rad/s]; actuator forces Q [N, N m].  M and h as :func:`system` (rot is 0 in
    the robot's own constants vector); the 6 x 6 system is solved by :func:`solve6`.  Returns
    0, or SINGULAR if M has a zero pivot or qddot is not finite.
    """
    c = unpack(cst)
    M = np.empty((6, 7))
    system(c, roll, pitch, yaw, z, zd, th1, th2, th3, thd1, thd2, thd3,
           Q0, Q1, Q2, Q3, Q4, Q5, M)
    return solve6(M, out)


@jit()
def rhs_into(cst, y, Q, pose, out):
    """Time derivative of the joint state y = [q, q-dot] (12,) under forces Q (6,) [N, N m]
    into out (12,): the pose by :func:`fk` from ``pose`` (6,) (the last one found, overwritten
    on success), then qddot by :func:`fd`.  Returns 0, NO_FK (out[6:] NaN, pose kept) or
    SINGULAR."""
    st, roll, pitch, yaw = fk(cst, y[2], y[3], y[4], y[5], pose[3], pose[4], pose[5], FK_TOL)
    for i in range(6):
        out[i] = y[6 + i]
    if st != 0:
        for i in range(6, 12):
            out[i] = np.nan
        return st
    pose[0], pose[1], pose[2] = y[0], y[1], y[2]
    pose[3], pose[4], pose[5] = roll, pitch, yaw
    return fd(cst, roll, pitch, yaw, y[2], y[8], y[3], y[4], y[5], y[9], y[10], y[11],
              Q[0], Q[1], Q[2], Q[3], Q[4], Q[5], out[6:])


@jit()
def mass_bias(cst, q, qd, pose, M6, h):
    """M(q) + diag(rot) (6, 6) into M6 and h(q, q-dot) (6,) into h, with Q = M qddot + h, of
    the joint state q, q-dot (6,) [m, rad; m/s, rad/s]: the pose by :func:`fk` from ``pose``
    (6,), overwritten on success.  Returns 0 or NO_FK (M6, h untouched)."""
    st, roll, pitch, yaw = fk(cst, q[2], q[3], q[4], q[5], pose[3], pose[4], pose[5], FK_TOL)
    if st != 0:
        return st
    pose[0], pose[1], pose[2] = q[0], q[1], q[2]
    pose[3], pose[4], pose[5] = roll, pitch, yaw
    c = unpack(cst)
    M = np.empty((6, 7))
    system(c, roll, pitch, yaw, q[2], qd[2], q[3], q[4], q[5], qd[3], qd[4], qd[5],
           0.0, 0.0, 0.0, 0.0, 0.0, 0.0, M)
    for i in range(6):
        h[i] = -M[i, 6]
        for j in range(6):
            M6[i, j] = M[i, j]
    return 0


@jit()
def rhs(cst, y, tt, t0, Q0, dQ, pose, status):
    """Time derivative (12,) of the joint state y = [q, q-dot] (12,) under forces
    Q0 + dQ (tt - t0) (Q0 (6,) [N, N m], dQ (6,) [N/s, N m/s], times [s]), by :func:`rhs_into`.

    The pose (6,) is found by :func:`fk` from ``pose`` (the last one found), which it
    overwrites on success.  status[0] gets 0, NO_FK (derivative NaN, pose kept) or SINGULAR;
    status[1] counts the calls.
    """
    out = np.empty(12)
    Q = np.empty(6)
    status[1] += 1
    dt = tt - t0
    for i in range(6):
        Q[i] = Q0[i] + dQ[i] * dt
    status[0] = rhs_into(cst, y, Q, pose, out)
    return out


@jit()
def margin(cst, y, pose, tol, status):
    """Singularity margin (:func:`margin_at`) of the configuration y[0:6] (q), its pose by
    :func:`fk` from ``pose``, which it overwrites on success; status[0] gets 0 or NO_FK
    (margin NaN)."""
    st, roll, pitch, yaw = fk(cst, y[2], y[3], y[4], y[5], pose[3], pose[4], pose[5], FK_TOL)
    status[0] = st
    if st != 0:
        return np.nan
    pose[0], pose[1], pose[2] = y[0], y[1], y[2]
    pose[3], pose[4], pose[5] = roll, pitch, yaw
    return margin_at(unpack(cst), roll, pitch, yaw, y[2], y[3], y[4], y[5], tol)


@jit()
def task_rates_batch(cst, pose, q, qd, qdd, pd, pdd):
    """Euler-angle rates pose_dot, pose_ddot (N, 6) into pd, pdd of N joint states (pose, q,
    qd, qdd (N, 6)): Omega and Omega-dot from the velocity and acceleration closures (eqs.
    9-13, as :func:`pp3rss.kinematics.state_from_joint`), then the Euler-angle rates and
    accelerations of eq. 2 in closed form (as :func:`pp3rss.rotation.euler_rates_from_omega`):
    roll-dot = (c_yaw Omega_x + s_yaw Omega_y) / c_pitch, pitch-dot = -s_yaw Omega_x + c_yaw
    Omega_y, yaw-dot = Omega_z + s_pitch roll-dot, and the same map of Omega-dot - E-dot
    eta-dot for the accelerations."""
    c = unpack(cst)
    for k in range(pose.shape[0]):
        roll, pitch, yaw = pose[k, 3], pose[k, 4], pose[k, 5]
        z, zd, zdd = q[k, 2], qd[k, 2], qdd[k, 2]
        R, G1, G2, G3, A, ct = joint_geometry(c, roll, pitch, yaw, z, q[k, 3], q[k, 4], q[k, 5])
        Ox, Oy, Oz = wsolve(A, G1.k * qd[k, 3] - G1.nz * zd, G2.k * qd[k, 4] - G2.nz * zd,
                            G3.k * qd[k, 5] - G3.nz * zd)
        V1 = leg_vel(c, G1, Ox, Oy, Oz, qd[k, 3], zd)
        V2 = leg_vel(c, G2, Ox, Oy, Oz, qd[k, 4], zd)
        V3 = leg_vel(c, G3, Ox, Oy, Oz, qd[k, 5], zd)
        Odx, Ody, Odz = wsolve(A, G1.k * qdd[k, 3] - G1.nz * zdd - V1.c,
                               G2.k * qdd[k, 4] - G2.nz * zdd - V2.c,
                               G3.k * qdd[k, 5] - G3.nz * zdd - V3.c)
        st, ctp = sincos_any(pitch)
        sp, cp = sincos_any(yaw)
        rolld = (cp * Ox + sp * Oy) / ctp
        pitchd = -sp * Ox + cp * Oy
        yawd = Oz + st * rolld
        # E-dot eta-dot (rotation.euler_rate_matrix_dot): columns 0 and 1 only
        e00 = -sp * yawd * ctp - cp * st * pitchd
        e10 = cp * yawd * ctp - sp * st * pitchd
        e20 = -ctp * pitchd
        wx = Odx - (e00 * rolld - cp * yawd * pitchd)
        wy = Ody - (e10 * rolld - sp * yawd * pitchd)
        wz = Odz - e20 * rolld
        rolldd = (cp * wx + sp * wy) / ctp
        for i in range(3):
            pd[k, i] = qd[k, i]
            pdd[k, i] = qdd[k, i]
        pd[k, 3], pd[k, 4], pd[k, 5] = rolld, pitchd, yawd
        pdd[k, 3], pdd[k, 4], pdd[k, 5] = rolldd, -sp * wx + cp * wy, wz + st * rolldd


@jit()
def fk_trajectory(cst, q, guess, tol, pose, status):
    """Forward kinematics along q (N, 6) into pose (N, 6), as
    kinematics.forward_kinematics_trajectory: sample 0 from ``guess`` (6,), sample k from the
    extrapolation 2 pose[k-1] - pose[k-2].  Stops at the first failure; returns its index or -1.
    """
    gr, gp, gy = guess[3], guess[4], guess[5]
    for k in range(q.shape[0]):
        st, r, pi, yw = fk(cst, q[k, 2], q[k, 3], q[k, 4], q[k, 5], gr, gp, gy, tol)
        status[k] = st
        if st != 0:
            return k
        pose[k, 0], pose[k, 1], pose[k, 2] = q[k, 0], q[k, 1], q[k, 2]
        pose[k, 3], pose[k, 4], pose[k, 5] = r, pi, yw
        if k == 0:
            gr, gp, gy = r, pi, yw
        else:
            gr, gp, gy = 2.0 * r - pose[k - 1, 3], 2.0 * pi - pose[k - 1, 4], \
                2.0 * yw - pose[k - 1, 5]
    return -1


@jit()
def fd_batch(cst, pose, q, qd, Q, qdd, status):
    """qddot (N, 6) of N states (pose, q, qdot, Q each (N, 6)) by :func:`fd`; returns the
    number of flagged states."""
    nbad = 0
    for k in range(pose.shape[0]):
        st = fd(cst, pose[k, 3], pose[k, 4], pose[k, 5], q[k, 2], qd[k, 2],
                q[k, 3], q[k, 4], q[k, 5], qd[k, 3], qd[k, 4], qd[k, 5],
                Q[k, 0], Q[k, 1], Q[k, 2], Q[k, 3], Q[k, 4], Q[k, 5], qdd[k])
        status[k] = st
        if st != 0:
            nbad += 1
    return nbad


@jit()
def joint_single(cst, q, qd, Q, guess, tol, pose, qdd, meas):
    """One joint-space state: pose by :func:`fk` from ``guess`` (6,) into pose (6,), then
    qddot (6,) (:func:`fd`) and meas (5,) = type1 (3), type2, euler.  Returns the status."""
    st, roll, pitch, yaw = fk(cst, q[2], q[3], q[4], q[5], guess[3], guess[4], guess[5], tol)
    pose[0], pose[1], pose[2] = q[0], q[1], q[2]
    pose[3], pose[4], pose[5] = roll, pitch, yaw
    if st != 0:
        for i in range(6):
            qdd[i] = np.nan
        for i in range(5):
            meas[i] = np.nan
        return st
    c = unpack(cst)
    R, G1, G2, G3, A, ct = joint_geometry(c, roll, pitch, yaw, q[2], q[3], q[4], q[5])
    meas[0], meas[1], meas[2] = G1.nt, G2.nt, G3.nt
    meas[3] = A.det * c.inv_b3
    meas[4] = ct
    return fd(cst, roll, pitch, yaw, q[2], qd[2], q[3], q[4], q[5], qd[3], qd[4], qd[5],
              Q[0], Q[1], Q[2], Q[3], Q[4], Q[5], qdd)
