"""The phases of one state that the task-space and the joint-space kernels share.

For each leg i (rotary link i + middle link i): its position (:func:`leg_p`, the IK
:func:`leg_ik` or a given theta_i), its frame (:func:`leg_frame`: n_i, k_i, w_i, eqs. 9-11), its
velocity terms (:func:`leg_vel`, eq. 13) and the Gibbs-Appell partials of its two bodies
(:func:`leg_acc`, eqs. 24-40).  For the platform and the serial bodies: R (:func:`rotation`,
eq. 2), the carriages, piston and platform partials and the sum over bodies with the chain rule
through W (:func:`assemble`, eqs. 16, 18-23, 45-53).

Every phase returns a named record (numba compiles namedtuples of floats to plain structs, so
the records cost nothing).  The arithmetic is the numpy reference's (:mod:`pp3rss.kinematics`,
:mod:`pp3rss.bodies`) written out scalar by scalar; it differs only by algebraically equal
rewrites (cos theta_i and sin theta_i from E1, E2, E3 directly instead of
cos(atan2(E1, E2) + s acos(..)), multiplication by 1/l instead of division by l, the platform
inertia applied in {M}).
"""
from __future__ import annotations

from collections import namedtuple
from math import sqrt

from .layout import OFF
from .jit import jit

#: R = Rz(yaw) Ry(pitch) Rx(roll), row-major entries
Rotation = namedtuple("Rotation", "r00 r01 r02 r10 r11 r12 r20 r21 r22")
#: leg i at a configuration: p_i = R b v'_i [m], cos and sin theta_i, n_i, n_i . t_i (type I
#: measure), k_i = a n_i . t_i [m], w_i = p_i x n_i [m] (row i of W)
LegGeometry = namedtuple("LegGeometry", "px py pz cth sth nx ny nz nt k wx wy wz")
#: velocity terms of leg i: dv = B_i-dot - A_i-dot [m/s], Omega x (Omega x p_i) [m/s^2],
#: a theta_i-dot^2 [m/s^2] and the velocity part c of the acceleration closure (eq. 13) [m/s^2]
LegVelocity = namedtuple("LegVelocity", "dvx dvy dvz oopx oopy oopz athd2 c")
#: Gibbs-Appell partials of rotary link i and middle link i (gravity in): dS/d a_M [N],
#: dS/d Omega-dot [N m], dS/d theta_i-ddot [N m]
LegPartials = namedtuple("LegPartials", "fvx fvy fvz fox foy foz fth")
#: adj(W) by columns c12 = w_2 x w_3, c20 = w_3 x w_1, c01 = w_1 x w_2, and det(W) [m^3]
Adjugate = namedtuple("Adjugate", "c12x c12y c12z c20x c20y c20z c01x c01y c01z det")
#: generalized forces Q = [F_x, F_y, F_z, tau_1, tau_2, tau_3] [N, N m] and det(W) [m^3]
Forces = namedtuple("Forces", "fx fy fz tau1 tau2 tau3 det")


@jit(inline="always")
def rotation(cf, sf, ct, st, cp, sp):
    """R = Rz(yaw) Ry(pitch) Rx(roll) (eq. 2) from cos, sin of roll, pitch, yaw."""
    return Rotation(cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf,
                    sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf,
                    -st, ct * sf, ct * cf)


@jit(inline="always")
def angular_velocity(ct, st, cp, sp, rolld, pitchd, yawd, rolldd, pitchdd, yawdd):
    """(Omega, Omega-dot) of the platform in {F} [rad/s, rad/s^2] from cos, sin of pitch and
    yaw and the Euler-angle rates and accelerations: Omega = E eta-dot (the columns of E:
    Rz Ry e1, Rz e2, e3) and Omega-dot = E eta-ddot + E-dot eta-dot
    (:func:`pp3rss.rotation.omega_from_euler_rates`)."""
    Ox = cp * ct * rolld - sp * pitchd
    Oy = sp * ct * rolld + cp * pitchd
    Oz = yawd - st * rolld
    Odx = (cp * ct * rolldd - sp * pitchdd) + ((-sp * yawd * ct - cp * st * pitchd) * rolld
                                               - cp * yawd * pitchd)
    Ody = (sp * ct * rolldd + cp * pitchdd) + ((cp * yawd * ct - sp * st * pitchd) * rolld
                                               - sp * yawd * pitchd)
    Odz = (rolldd * -st + yawdd) - ct * pitchd * rolld
    return Ox, Oy, Oz, Odx, Ody, Odz


@jit(inline="always")
def platform_wrench(c, R, Ox, Oy, Oz, Odx, Ody, Odz, xdd, ydd, zdd, g0, g1, g2):
    """The platform's (payload included) centre of mass c = R c_P [m], f = m_P (a_G - g) [N]
    with a_G = a_M + Omega-dot x c + Omega x (Omega x c) (eqs. 18-23), and tau_b = I_P wd +
    w x I_P w [N m] in {M} (w = R^T Omega, wd = R^T Omega-dot; tau = R tau_b in {F}):
    (cx, cy, cz, fx, fy, fz, tbx, tby, tbz)."""
    cpx, cpy, cpz = c[OFF.c_P], c[OFF.c_P + 1], c[OFF.c_P + 2]
    cx = R.r00 * cpx + R.r01 * cpy + R.r02 * cpz
    cy = R.r10 * cpx + R.r11 * cpy + R.r12 * cpz
    cz = R.r20 * cpx + R.r21 * cpy + R.r22 * cpz
    Ocx = Oy * cz - Oz * cy
    Ocy = Oz * cx - Ox * cz
    Ocz = Ox * cy - Oy * cx
    mp = c.m_P
    fx = mp * ((xdd + (Ody * cz - Odz * cy) + (Oy * Ocz - Oz * Ocy)) - g0)
    fy = mp * ((ydd + (Odz * cx - Odx * cz) + (Oz * Ocx - Ox * Ocz)) - g1)
    fz = mp * ((zdd + (Odx * cy - Ody * cx) + (Ox * Ocy - Oy * Ocx)) - g2)
    # tau = I Omega-dot + Omega x I Omega with I = R I_P R^T, evaluated in {M}:
    # tau = R (I_P wd + w x I_P w), w = R^T Omega, wd = R^T Omega-dot
    wx = R.r00 * Ox + R.r10 * Oy + R.r20 * Oz
    wy = R.r01 * Ox + R.r11 * Oy + R.r21 * Oz
    wz = R.r02 * Ox + R.r12 * Oy + R.r22 * Oz
    wdx = R.r00 * Odx + R.r10 * Ody + R.r20 * Odz
    wdy = R.r01 * Odx + R.r11 * Ody + R.r21 * Odz
    wdz = R.r02 * Odx + R.r12 * Ody + R.r22 * Odz
    ip = OFF.I_P
    I00, I01, I02 = c[ip], c[ip + 1], c[ip + 2]
    I10, I11, I12 = c[ip + 3], c[ip + 4], c[ip + 5]
    I20, I21, I22 = c[ip + 6], c[ip + 7], c[ip + 8]
    Iwx = I00 * wx + I01 * wy + I02 * wz
    Iwy = I10 * wx + I11 * wy + I12 * wz
    Iwz = I20 * wx + I21 * wy + I22 * wz
    tbx = (I00 * wdx + I01 * wdy + I02 * wdz) + (wy * Iwz - wz * Iwy)
    tby = (I10 * wdx + I11 * wdy + I12 * wdz) + (wz * Iwx - wx * Iwz)
    tbz = (I20 * wdx + I21 * wdy + I22 * wdz) + (wx * Iwy - wy * Iwx)
    return cx, cy, cz, fx, fy, fz, tbx, tby, tbz


@jit(inline="always")
def leg_p(c, i, R):
    """p_i = R b v'_i [m] (v'_i has no z component): (p_ix, p_iy, p_iz)."""
    pvx, pvy = c[OFF.pvx + i], c[OFF.pvy + i]
    Px = R.r00 * pvx + R.r01 * pvy
    Py = R.r10 * pvx + R.r11 * pvy
    Pz = R.r20 * pvx + R.r21 * pvy
    return Px, Py, Pz


@jit(inline="always")
def leg_ik(c, i, Px, Py, Pz, z):
    """IK of leg i (eqs. 4-8, branch s_i) from p_i and z [m]: (bad, cos theta_i, sin theta_i);
    bad if the leg cannot close (|E3| > sqrt(E1^2 + E2^2), or NaN)."""
    # eqs. 5-7: E1 sin(theta) + E2 cos(theta) = E3
    E1 = c.two_a * Py
    E2 = c.two_a * Px
    Pzz = Pz + z
    E3 = Px * Px + Py * Py + Pzz * Pzz + c.a2_l2
    rho = sqrt(E1 * E1 + E2 * E2)
    cc = E3 / rho
    bad = not (abs(cc) <= 1.0)         # also NaN (NaN pose, rho = 0)
    # eq. 8: theta = phi + s gamma, phi = atan2(E1, E2), gamma = acos(cc), so with
    # cos(phi) = E2/rho, sin(phi) = E1/rho, cos(gamma) = cc, sin(gamma) = sqrt(1 - cc^2):
    s = c[OFF.s + i]
    sg = sqrt(max((1.0 - cc) * (1.0 + cc), 0.0))
    irho = 1.0 / rho
    cph = E2 * irho
    sph = E1 * irho
    cth = cph * cc - s * (sph * sg)
    sth = sph * cc + s * (cph * sg)
    return bad, cth, sth


@jit(inline="always")
def leg_frame(c, Px, Py, Pz, z, cth, sth):
    """Leg frame (eqs. 9-11) at p_i, z and theta_i: a :class:`LegGeometry`."""
    a = c.a
    invl = c.inv_l
    # u_i = [cth, sth, 0], t_i = e3 x u_i = [-sth, cth, 0];  n_i = (z e3 + p_i - a u_i) / l
    nx = (Px - a * cth) * invl
    ny = (Py - a * sth) * invl
    nz = (Pz + z) * invl
    nt = ny * cth - nx * sth            # n_i . t_i  (type I measure)
    k = a * nt                          # k_i (eq. 10)
    # w_i = p_i x n_i (row i of W, eq. 11)
    wx = Py * nz - Pz * ny
    wy = Pz * nx - Px * nz
    wz = Px * ny - Py * nx
    return LegGeometry(Px, Py, Pz, cth, sth, nx, ny, nz, nt, k, wx, wy, wz)


@jit(inline="always")
def leg_vel(c, G, Ox, Oy, Oz, thd, zd):
    """Velocity terms of leg i (:class:`LegVelocity`) from its geometry G, Omega [rad/s],
    theta_i-dot [rad/s] and z-dot [m/s]."""
    a = c.a
    invl = c.inv_l
    Px, Py, Pz, cth, sth = G.px, G.py, G.pz, G.cth, G.sth
    # Omega x p_i, and dv = B_i-dot - A_i-dot = z-dot e3 + Omega x p_i - a theta-dot t_i
    OPx = Oy * Pz - Oz * Py
    OPy = Oz * Px - Ox * Pz
    OPz = Ox * Py - Oy * Px
    athd = a * thd
    dvx = OPx + athd * sth
    dvy = OPy - athd * cth
    dvz = OPz + zd
    # Omega x (Omega x p_i)
    OOPx = Oy * OPz - Oz * OPy
    OOPy = Oz * OPx - Ox * OPz
    OOPz = Ox * OPy - Oy * OPx
    athd2 = athd * thd                  # a theta-dot^2
    # eq. 13: k_i theta-ddot = n_iz z-ddot + w_i . Omega-dot + n_i . cen + |dv|^2 / l,
    # cen = Omega x (Omega x p_i) + a theta-dot^2 u_i
    cen_n = G.nx * (OOPx + athd2 * cth) + G.ny * (OOPy + athd2 * sth) + G.nz * OOPz
    cval = cen_n + (dvx * dvx + dvy * dvy + dvz * dvz) * invl
    return LegVelocity(dvx, dvy, dvz, OOPx, OOPy, OOPz, athd2, cval)


@jit(inline="always")
def leg_acc(c, G, V, thd, thdd, Odx, Ody, Odz, xdd, ydd, zdd, g0, g1, g2):
    """Gibbs-Appell partials of rotary link i and middle link i (eqs. 24-40), a
    :class:`LegPartials`, from the leg's geometry G and velocity terms V, theta_i-dot,
    theta_i-ddot, Omega-dot, the platform's acceleration a_M and gravity g (in {F})."""
    a = c.a
    invl = c.inv_l
    Px, Py, Pz, cth, sth, nx, ny, nz = G.px, G.py, G.pz, G.cth, G.sth, G.nx, G.ny, G.nz
    dvx, dvy, dvz, athd2 = V.dvx, V.dvy, V.dvz, V.athd2
    # accelerations of B_i (with the platform) and A_i (with the base and rotary link, eq. 14)
    aBx = (Ody * Pz - Odz * Py) + V.oopx + xdd
    aBy = (Odz * Px - Odx * Pz) + V.oopy + ydd
    aBz = (Odx * Py - Ody * Px) + V.oopz + zdd
    athdd = a * thdd
    aAx = xdd - athdd * sth - athd2 * cth
    aAy = ydd + athdd * cth - athd2 * sth
    # aAz = 0
    # rotary link (eqs. 32-40): a_G = a_base + c_a theta-ddot t_i - c_a theta-dot^2 u_i
    ca = c.c_a
    ma = c.m_a
    cthdd = ca * thdd
    cthd2 = ca * thd * thd
    fax = ma * ((xdd - cthdd * sth - cthd2 * cth) - g0)
    fay = ma * ((ydd + cthdd * cth - cthd2 * sth) - g1)
    Fth = ca * (cth * fay - sth * fax) + c.I_aG * thdd
    # middle link (eqs. 24-31): omega_l = n x dv / l, alpha_l = n x (a_B - a_A) / l
    wlx = (ny * dvz - nz * dvy) * invl
    wly = (nz * dvx - nx * dvz) * invl
    wlz = (nx * dvy - ny * dvx) * invl
    rx, ry, rz = aBx - aAx, aBy - aAy, aBz
    alx = (ny * rz - nz * ry) * invl
    aly = (nz * rx - nx * rz) * invl
    alz = (nx * ry - ny * rx) * invl
    # I_G v = I_lt v + (I_la - I_lt) n (n . v)
    ilt = c.I_lt
    idl = c.dI_l
    nw = idl * (nx * wlx + ny * wly + nz * wlz)
    Iwx = ilt * wlx + nw * nx
    Iwy = ilt * wly + nw * ny
    Iwz = ilt * wlz + nw * nz
    na = idl * (nx * alx + ny * aly + nz * alz)
    # tau = I alpha + omega x I omega
    tx = (ilt * alx + na * nx) + (wly * Iwz - wlz * Iwy)
    ty = (ilt * aly + na * ny) + (wlz * Iwx - wlx * Iwz)
    tz = (ilt * alz + na * nz) + (wlx * Iwy - wly * Iwx)
    # f = m_l (a_G - g), a_G = (1 - lambda) a_A + lambda a_B
    lam = c.lam
    ml = c.m_l
    oml = 1.0 - lam
    flx = ml * ((oml * aAx + lam * aBx) - g0)
    fly = ml * ((oml * aAy + lam * aBy) - g1)
    flz = ml * (lam * aBz - g2)
    # point forces F_B = lambda f + tau x n / l at B_i, F_A = (1 - lambda) f - tau x n / l at A_i
    txnx = (ty * nz - tz * ny) * invl
    txny = (tz * nx - tx * nz) * invl
    txnz = (tx * ny - ty * nx) * invl
    FBx = lam * flx + txnx
    FBy = lam * fly + txny
    FBz = lam * flz + txnz
    FAx = oml * flx - txnx
    FAy = oml * fly - txny
    # B_i moves with the platform (v_M + Omega x p_i); A_i with the base and a theta-dot t_i
    Fvx = FBx + FAx + fax
    Fvy = FBy + FAy + fay
    Fvz = FBz
    FOx = Py * FBz - Pz * FBy
    FOy = Pz * FBx - Px * FBz
    FOz = Px * FBy - Py * FBx
    Fth = Fth + a * (cth * FAy - sth * FAx)
    return LegPartials(Fvx, Fvy, Fvz, FOx, FOy, FOz, Fth)


@jit(inline="always")
def adjugate(G1, G2, G3):
    """adj(W) (W^-1 = adj / det) and det(W) = w_1 . (w_2 x w_3), W with rows w_i of the legs'
    geometries: an :class:`Adjugate`."""
    w1x, w1y, w1z = G1.wx, G1.wy, G1.wz
    w2x, w2y, w2z = G2.wx, G2.wy, G2.wz
    w3x, w3y, w3z = G3.wx, G3.wy, G3.wz
    c12x = w2y * w3z - w2z * w3y
    c12y = w2z * w3x - w2x * w3z
    c12z = w2x * w3y - w2y * w3x
    c20x = w3y * w1z - w3z * w1y
    c20y = w3z * w1x - w3x * w1z
    c20z = w3x * w1y - w3y * w1x
    c01x = w1y * w2z - w1z * w2y
    c01y = w1z * w2x - w1x * w2z
    c01z = w1x * w2y - w1y * w2x
    det = w1x * c12x + w1y * c12y + w1z * c12z
    return Adjugate(c12x, c12y, c12z, c20x, c20y, c20z, c01x, c01y, c01z, det)


@jit(inline="always")
def wsolve(A, b1, b2, b3):
    """x (3) with W x = b, A = :func:`adjugate` of W (as kinematics._solve3)."""
    det = A.det
    return ((A.c12x * b1 + A.c20x * b2 + A.c01x * b3) / det,
            (A.c12y * b1 + A.c20y * b2 + A.c01y * b3) / det,
            (A.c12z * b1 + A.c20z * b2 + A.c01z * b3) / det)


@jit(inline="always")
def assemble(c, R, Ox, Oy, Oz, Odx, Ody, Odz, xdd, ydd, zdd, g0, g1, g2,
             G1, G2, G3, F1, F2, F3):
    """Q and det(W) of a state (:class:`Forces`): the carriages, piston and platform partials,
    the sum over bodies (eq. 16) and the chain rule mu = W^-T dS/d Omega-dot, given the legs'
    geometries G_i and partials F_i, R, Omega, Omega-dot, a_M and gravity g."""
    # X carriage, Y carriage, piston (eqs. 45-53)
    mz = c.m_z
    Fvx = c.m_x * (xdd - g0) + c.m_y * (xdd - g0) + mz * (xdd - g0)
    Fvy = c.m_y * (ydd - g1) + mz * (ydd - g1)
    Fvz = mz * (zdd - g2)
    cx, cy, cz, fx, fy, fz, tbx, tby, tbz = platform_wrench(c, R, Ox, Oy, Oz, Odx, Ody, Odz,
                                                            xdd, ydd, zdd, g0, g1, g2)
    # dS/d Omega-dot of the platform: c x f + tau
    FOx = (cy * fz - cz * fy) + (R.r00 * tbx + R.r01 * tby + R.r02 * tbz)
    FOy = (cz * fx - cx * fz) + (R.r10 * tbx + R.r11 * tby + R.r12 * tbz)
    FOz = (cx * fy - cy * fx) + (R.r20 * tbx + R.r21 * tby + R.r22 * tbz)
    # sum over bodies (eq. 16)
    Fvx = Fvx + fx + F1.fvx + F2.fvx + F3.fvx
    Fvy = Fvy + fy + F1.fvy + F2.fvy + F3.fvy
    Fvz = Fvz + fz + F1.fvz + F2.fvz + F3.fvz
    FOx = FOx + F1.fox + F2.fox + F3.fox
    FOy = FOy + F1.foy + F2.foy + F3.foy
    FOz = FOz + F1.foz + F2.foz + F3.foz
    # chain rule through W Omega-dot = K theta-ddot - n_z z-ddot + ...: mu = W^-T dS/dOmega-dot
    A = adjugate(G1, G2, G3)
    idet = 1.0 / A.det
    mu1 = (A.c12x * FOx + A.c12y * FOy + A.c12z * FOz) * idet
    mu2 = (A.c20x * FOx + A.c20y * FOy + A.c20z * FOz) * idet
    mu3 = (A.c01x * FOx + A.c01y * FOy + A.c01z * FOz) * idet
    Q2 = Fvz - (G1.nz * mu1 + G2.nz * mu2 + G3.nz * mu3)
    Q3 = F1.fth + G1.k * mu1
    Q4 = F2.fth + G2.k * mu2
    Q5 = F3.fth + G3.k * mu3
    return Forces(Fvx, Fvy, Q2, Q3, Q4, Q5, A.det)
