"""Compiled admissibility predicate: :func:`pp3rss.admissibility.evaluate_reference` (the numpy
reference, whose module doc defines every column) written out scalar by scalar, one pose per
loop iteration, no allocation per pose.

For each pose (x, y, z, roll, pitch, yaw) [m, rad] the kernel :func:`evaluate` computes

1. R (eq. 2) and, per leg i, p_i = R b v'_i, E1, E2, E3 (eqs. 5-7), the reach margin
   sqrt(E1^2 + E2^2) - |E3| [m^2] and theta_i = atan2(E1, E2) + s_i acos(clip(E3 / rho, -1, 1))
   wrapped to [-pi, pi) (eq. 8; the nearest angle where the leg cannot close), or the given
   theta_i;
2. A_i = a u_i, B_i = p_i + z e3 (from B), n_i = (B_i - A_i) / |B_i - A_i| (guarded for 0), the
   type I measure n_i . (e3 x u_i), w_i = p_i x n_i, det(W) / b^3 (type II) and cos(pitch);
3. the columns of :func:`pp3rss.admissibility.constraint_names`, in that order: reach,
   singularity, stroke, cone_A, cone_B, cone_M (angles as atan2(|a x b|, a . b)), clearance
   (the exact segment distances of :func:`pp3rss.fast.geometry.distance`).

The operations are the reference's, in its order, with two exceptions: acos and atan2 are
libm's, where numpy (with AVX-512) uses its own SIMD versions that differ by up to 1 ulp; and
the socket axis of cone_B, R (s_0 v'_i + s_1 e3 x v'_i + s_2 e3), is summed left to right,
where ``np.einsum`` adds its three terms in another order.  Everything that does not pass
through these (reach, strokes, cos(pitch), and with given joint coordinates the singularity
measures and clearances) is bitwise the reference's; the rest agrees to a few eps of its scale
(tests/test_fast_admissibility.py gives the bounds).

The robot enters as one float64 vector (:func:`constants`, its layout declared once in
:data:`ENTRIES`, as :mod:`pp3rss.fast.layout` does for the dynamics: the geometry, the
branches and the limits, 0 where absent) and the list of its columns (:func:`columns`): the
kernel computes every column of :data:`ALL` and copies out the robot's.
"""
from __future__ import annotations

from collections import namedtuple
from math import cos, hypot, pi, sin, sqrt

import numpy as np

from ..admissibility import (LEG_ITEMS, PAIR_ITEMS, PISTON_ITEMS, STROKE_ITEMS,
                             constraint_names)
from .geometry import _min, distance
from .jit import jit
from .legs import rotation
from .trig import acos, atan2, sincos

#: the constants vector of the kernel, in order: (name, size, meaning [unit])
ENTRIES = (
    ("a", 1, "rotary link length a [m]"),
    ("a2", 1, "a^2 [m^2]"),
    ("l2", 1, "l^2 [m^2]"),
    ("two_a", 1, "2 a [m]"),
    ("b3", 1, "b^3 [m^3]"),
    ("bvx", 3, "x components of b v'_i, leg i [m]"),
    ("bvy", 3, "y components of b v'_i [m]"),
    ("bvz", 3, "z components of b v'_i (0) [m]"),
    ("s", 3, "IK branches s_i (eq. 8)"),
    ("lo", 3, "lower ends of the strokes q_x, q_y, q_z [m] (0 where absent, as every limit)"),
    ("hi", 3, "upper ends of the strokes [m]"),
    ("cone_A", 1, "cone_A [rad]"),
    ("sA", 3, "unit socket axis at A_i in (u_i, t_i, e3)"),
    ("cone_B", 1, "cone_B [rad]"),
    ("lBx", 3, "x components of the socket axis at B_i of leg i in {M}"),
    ("lBy", 3, "y components of it"),
    ("lBz", 3, "z components of it"),
    ("cone_M", 1, "cone_M [rad]"),
    ("two_r", 1, "2 r [m]"),
    ("rr", 1, "r + r_p (r = 0 without middle_link_radius) [m]"),
)


def _offsets():
    off, k = {}, 0
    for name, size, _ in ENTRIES:
        off[name] = k
        k += size
    return off, k


_OFFSETS, SIZE = _offsets()
#: offset of each entry in the vector (``OFF.bvx``)
OFF = namedtuple("Offsets", [e[0] for e in ENTRIES])(**_OFFSETS)
_CACHE: dict = {}
_COLS: dict = {}


def constants(p) -> np.ndarray:
    """The kernel's constants vector (SIZE,) of RobotParams ``p`` (read-only), cached by
    identity (params are frozen).  Each value is computed by the same expression as in
    :func:`pp3rss.admissibility.evaluate_reference` (so the same bits)."""
    hit = _CACHE.get(id(p))
    if hit is not None and hit[0] is p:
        return hit[1]
    lim = p.limits
    c = np.zeros(SIZE)

    def put(name, value):
        k = _OFFSETS[name]
        v = np.ravel(np.asarray(value, dtype=float))
        c[k:k + v.size] = v

    put("a", p.a)
    put("a2", p.a ** 2)
    put("l2", p.l ** 2)
    put("two_a", 2.0 * p.a)
    put("b3", p.b ** 3)
    bv = p.b * p.v_prime
    put("bvx", bv[:, 0])
    put("bvy", bv[:, 1])
    put("bvz", bv[:, 2])
    put("s", p.branches)
    for j, it in enumerate(("q_x", "q_y", "q_z")):
        stroke = lim[it].stroke
        if stroke is not None:
            c[OFF.lo + j], c[OFF.hi + j] = float(stroke[0]), float(stroke[1])
    jt = lim.joints
    if jt.cone_A is not None:
        s = np.asarray(jt.socket_axis_A, dtype=float)
        put("cone_A", jt.cone_A)
        put("sA", s / np.linalg.norm(s))
    if jt.cone_B is not None:
        s = np.asarray(jt.socket_axis_B, dtype=float)
        s = s / np.linalg.norm(s)
        vp = p.v_prime
        wp = np.cross(np.array([0.0, 0.0, 1.0]), vp)
        local = s[0] * vp + s[1] * wp + s[2] * np.array([0.0, 0.0, 1.0])
        put("cone_B", jt.cone_B)
        put("lBx", local[:, 0])
        put("lBy", local[:, 1])
        put("lBz", local[:, 2])
    if jt.cone_M is not None:
        put("cone_M", jt.cone_M)
    r = lim.clearance.middle_link_radius
    if r is not None:
        put("two_r", 2 * r)
    if lim.clearance.piston_radius is not None:
        put("rr", (0.0 if r is None else r) + lim.clearance.piston_radius)
    c.setflags(write=False)
    if len(_CACHE) > 64:
        _CACHE.clear()
    _CACHE[id(p)] = (p, c)
    return c


#: every column the kernel computes, in the order of
#: :func:`pp3rss.admissibility.constraint_names` for a robot with every limit; a robot's own
#: columns are a subsequence (:func:`columns`)
ALL = tuple([("reach", it) for it in LEG_ITEMS] + [("singularity", it) for it in LEG_ITEMS]
            + [("singularity", "platform")] + [("stroke", it) for it in STROKE_ITEMS]
            + [("cone_A", it) for it in LEG_ITEMS] + [("cone_B", it) for it in LEG_ITEMS]
            + [("cone_M", "platform")] + [("clearance", it) for it in PAIR_ITEMS + PISTON_ITEMS])
NCOL = len(ALL)
#: the index of each column in :data:`ALL`
COL = namedtuple("Columns", "reach1 reach2 reach3 sing1 sing2 sing3 sing_p stroke_x stroke_y "
                            "stroke_z cA1 cA2 cA3 cB1 cB2 cB3 cM d12 d13 d23 dp1 dp2 dp3")(
    *range(NCOL))


def columns(p) -> np.ndarray:
    """(K,) int64: the index in :data:`ALL` of each column of
    :func:`pp3rss.admissibility.constraint_names` of RobotParams ``p``, in its order (read-only,
    cached by identity)."""
    hit = _COLS.get(id(p))
    if hit is not None and hit[0] is p:
        return hit[1]
    cols = np.array([ALL.index(name) for name in constraint_names(p)], dtype=np.int64)
    cols.setflags(write=False)
    if len(_COLS) > 64:
        _COLS.clear()
    _COLS[id(p)] = (p, cols)
    return cols


#: leg i at a pose: reach margin [m^2], theta_i [rad], cos and sin theta_i, p_i = R b v'_i
#: (px, py, pz) [m], the height of B_i, bz = p_iz + z [m] (B_i - B = (px, py, bz)), n_i and
#: the type I measure n_i . t_i
Leg = namedtuple("Leg", "reach theta cth sth px py pz bz nx ny nz type1")


@jit(inline="always")
def leg_p(c, i, R):
    """p_i = R b v'_i [m] of leg i, R a :class:`~pp3rss.fast.legs.Rotation`."""
    bvx, bvy, bvz = c[OFF.bvx + i], c[OFF.bvy + i], c[OFF.bvz + i]
    px = R.r00 * bvx + R.r01 * bvy + R.r02 * bvz
    py = R.r10 * bvx + R.r11 * bvy + R.r12 * bvz
    pz = R.r20 * bvx + R.r21 * bvy + R.r22 * bvz
    return px, py, pz


@jit(inline="always")
def leg(c, i, R, z, rho, has_q, theta_q, cth_q, sth_q):
    """Leg i (a :class:`Leg`) at the pose with rotation R and height z [m], given rho =
    hypot(E1, E2) [m^2] (computed in :func:`gather`): theta_i from eq. 8 (the nearest angle
    where the leg cannot close), or with ``has_q`` the given theta_i and its cos, sin."""
    px, py, pz = leg_p(c, i, R)
    bz = pz + z
    # eqs. 5-7: E1 sin(theta) + E2 cos(theta) = E3
    E1 = c[OFF.two_a] * py
    E2 = c[OFF.two_a] * px
    E3 = (((px * px + py * py) + bz * bz) + c[OFF.a2]) - c[OFF.l2]
    reach = rho - abs(E3)
    if has_q:
        theta, ct, st = theta_q, cth_q, sth_q
    else:
        # eq. 8 with the acos argument clipped to +-1 (the nearest angle), wrapped to
        # [-pi, pi) as (theta + pi) % (2 pi) - pi (theta + pi is in [-pi, 3 pi]: the same
        # operations as numpy's remainder there)
        cc = E3 / rho if rho > 0 else 0.0
        cc = -1.0 if cc < -1.0 else (1.0 if cc > 1.0 else cc)    # np.clip (builtin min and
        #                                                   max are calls: no vectorisation)
        theta = atan2(E1, E2) + c[OFF.s + i] * acos(cc)
        w = theta + pi
        w = w + 2 * pi if w < 0.0 else (w - 2 * pi if w >= 2 * pi else w)
        theta = w - pi
        st, ct = sincos(theta)
    a = c[OFF.a]
    # n_i = (B_i - A_i) / |B_i - A_i|, A_i = a u_i (z component a * 0 = 0)
    dx = px - a * ct
    dy = py - a * st
    dz = bz
    dn = sqrt(dx * dx + dy * dy + dz * dz)
    dn = dn if dn > 0 else 1.0
    nx, ny, nz = dx / dn, dy / dn, dz / dn
    type1 = (nx * -st + ny * ct) + nz * 0.0               # n_i . t_i, t_i = e3 x u_i
    return Leg(reach, theta, ct, st, px, py, pz, bz, nx, ny, nz, type1)


@jit(inline="always")
def angle(ax, ay, az, bx, by, bz):
    """Angle [rad] between the vectors a and b, atan2(|a x b|, a . b), in [0, pi]."""
    cx = ay * bz - az * by
    cy = az * bx - ax * bz
    cz = ax * by - ay * bx
    return atan2(sqrt(cx * cx + cy * cy + cz * cz), ax * bx + ay * by + az * bz)


@jit(inline="always")
def cone_A_angle(c, L):
    """Angle [rad] of n_i to the socket axis at A_i, s_0 u_i + s_1 t_i + s_2 e3."""
    s0, s1, s2 = c[OFF.sA], c[OFF.sA + 1], c[OFF.sA + 2]
    ct, st = L.cth, L.sth
    ax = (s0 * ct + s1 * -st) + s2 * 0.0
    ay = (s0 * st + s1 * ct) + s2 * 0.0
    az = (s0 * 0.0 + s1 * 0.0) + s2 * 1.0
    return angle(L.nx, L.ny, L.nz, ax, ay, az)


@jit(inline="always")
def cone_B_angle(c, i, R, L):
    """Angle [rad] of -n_i to the socket axis at B_i, R times its components in {M}."""
    lx, ly, lz = c[OFF.lBx + i], c[OFF.lBy + i], c[OFF.lBz + i]
    ax = R.r00 * lx + R.r01 * ly + R.r02 * lz
    ay = R.r10 * lx + R.r11 * ly + R.r12 * lz
    az = R.r20 * lx + R.r21 * ly + R.r22 * lz
    return angle(-L.nx, -L.ny, -L.nz, ax, ay, az)


@jit(inline="always")
def link_distance(Li, Lj, a):
    """Distance [m] between the middle links A_i B_i and A_j B_j (segments)."""
    return distance(a * Li.cth, a * Li.sth, 0.0, Li.px, Li.py, Li.bz,
                    a * Lj.cth, a * Lj.sth, 0.0, Lj.px, Lj.py, Lj.bz)


@jit(inline="always")
def piston_distance(L, a, z):
    """Distance [m] between the middle link A_i B_i and the piston B M (B = 0, M = z e3)."""
    return distance(a * L.cth, a * L.sth, 0.0, L.px, L.py, L.bz, 0.0, 0.0, 0.0, 0.0, 0.0, z)


#: poses per chunk of :func:`evaluate` (its buffers, 96 x 32 doubles, stay in L1)
CHUNK = 32
#: rows of the chunk's input buffer (:func:`gather`): the pose, cos and sin of roll, pitch,
#: yaw, hypot(E1, E2) of each leg, the given theta_i and their cos and sin
_R = namedtuple("Rows", "x y z cf sf ct st cp sp rho1 rho2 rho3 th1 th2 th3 c1 s1 c2 s2 c3 "
                        "s3")(*range(21))
#: rows of the output buffer (:func:`pose_at`): margin, value and limit of every column of
#: :data:`ALL` (rows M + k, V + k, L + k), theta_i, type I, type II measures
_O = namedtuple("Out", "M V L theta type1 type2 size")(
    0, NCOL, 2 * NCOL, 3 * NCOL, 3 * NCOL + 3, 3 * NCOL + 6, 3 * NCOL + 7)


@jit(inline="always")
def gather(c, pose, q, has_q, j0, m, buf):
    """Poses j0 .. j0 + m - 1 (and with ``has_q`` their theta_i) into the rows of the chunk
    buffer, with the cos and sin of their angles and rho = hypot(E1, E2) of each leg: by libm,
    pose by pose, as numpy computes them (the reference's bits; the acos of E3 / rho, steep
    near +-1, then starts from the same argument)."""
    for j in range(m):
        k = j0 + j
        buf[_R.x, j], buf[_R.y, j], buf[_R.z, j] = pose[k, 0], pose[k, 1], pose[k, 2]
        cf, sf = cos(pose[k, 3]), sin(pose[k, 3])
        ct, st = cos(pose[k, 4]), sin(pose[k, 4])
        cp, sp = cos(pose[k, 5]), sin(pose[k, 5])
        buf[_R.cf, j], buf[_R.sf, j], buf[_R.ct, j] = cf, sf, ct
        buf[_R.st, j], buf[_R.cp, j], buf[_R.sp, j] = st, cp, sp
        R = rotation(cf, sf, ct, st, cp, sp)
        for i in range(3):
            px, py, _ = leg_p(c, i, R)
            buf[_R.rho1 + i, j] = hypot(c[OFF.two_a] * py, c[OFF.two_a] * px)
    if has_q:
        for j in range(m):
            k = j0 + j
            for i in range(3):
                th = q[k, 3 + i]
                buf[_R.th1 + i, j] = th
                buf[_R.c1 + 2 * i, j], buf[_R.s1 + 2 * i, j] = cos(th), sin(th)


@jit(inline="always")
def put(out, k, j, m, v, lv):
    """Column k of :data:`ALL` at pose j of the chunk: margin m, value v, limit lv."""
    out[_O.M + k, j] = m
    out[_O.V + k, j] = v
    out[_O.L + k, j] = lv


@jit(inline="always")
def pose_at(c, tol, buf, j, has_q, out):
    """Every column of :data:`ALL` (and theta_i, the measures) of pose j of the chunk, from the
    rows of ``buf`` into the rows of ``out``: straight-line code (no calls, branches that
    become selects), so that LLVM vectorises a loop over j."""
    cf, sf, ct, st = buf[_R.cf, j], buf[_R.sf, j], buf[_R.ct, j], buf[_R.st, j]
    R = rotation(cf, sf, ct, st, buf[_R.cp, j], buf[_R.sp, j])
    z = buf[_R.z, j]
    L1 = leg(c, 0, R, z, buf[_R.rho1, j], has_q, buf[_R.th1, j], buf[_R.c1, j], buf[_R.s1, j])
    L2 = leg(c, 1, R, z, buf[_R.rho2, j], has_q, buf[_R.th2, j], buf[_R.c2, j], buf[_R.s2, j])
    L3 = leg(c, 2, R, z, buf[_R.rho3, j], has_q, buf[_R.th3, j], buf[_R.c3, j], buf[_R.s3, j])
    # w_i = p_i x n_i (rows of W), det(W) as kinematics._det3
    w1x, w1y, w1z = (L1.py * L1.nz - L1.pz * L1.ny, L1.pz * L1.nx - L1.px * L1.nz,
                     L1.px * L1.ny - L1.py * L1.nx)
    w2x, w2y, w2z = (L2.py * L2.nz - L2.pz * L2.ny, L2.pz * L2.nx - L2.px * L2.nz,
                     L2.px * L2.ny - L2.py * L2.nx)
    w3x, w3y, w3z = (L3.py * L3.nz - L3.pz * L3.ny, L3.pz * L3.nx - L3.px * L3.nz,
                     L3.px * L3.ny - L3.py * L3.nx)
    det = (w1x * (w2y * w3z - w2z * w3y) - w1y * (w2x * w3z - w2z * w3x)
           + w1z * (w2x * w3y - w2y * w3x))
    type2 = det / c[OFF.b3]
    out[_O.theta, j], out[_O.theta + 1, j], out[_O.theta + 2, j] = L1.theta, L2.theta, L3.theta
    out[_O.type1, j], out[_O.type1 + 1, j], out[_O.type1 + 2, j] = L1.type1, L2.type1, L3.type1
    out[_O.type2, j] = type2
    # reach, singularity
    put(out, COL.reach1, j, L1.reach, L1.reach, 0.0)
    put(out, COL.reach2, j, L2.reach, L2.reach, 0.0)
    put(out, COL.reach3, j, L3.reach, L3.reach, 0.0)
    a1, a2, a3 = abs(L1.type1), abs(L2.type1), abs(L3.type1)
    put(out, COL.sing1, j, a1 - tol, a1, tol)
    put(out, COL.sing2, j, a2 - tol, a2, tol)
    put(out, COL.sing3, j, a3 - tol, a3, tol)
    ap = _min(abs(type2), abs(ct))
    put(out, COL.sing_p, j, ap - tol, ap, tol)
    # strokes: min(q - min, max - q), the limit the nearer end
    for i in range(3):
        v, lo, hi = buf[_R.x + i, j], c[OFF.lo + i], c[OFF.hi + i]
        below = v - lo <= hi - v
        put(out, COL.stroke_x + i, j, v - lo if below else hi - v, v, lo if below else hi)
    # cones
    cone = c[OFF.cone_A]
    g1, g2, g3 = cone_A_angle(c, L1), cone_A_angle(c, L2), cone_A_angle(c, L3)
    put(out, COL.cA1, j, cone - g1, g1, cone)
    put(out, COL.cA2, j, cone - g2, g2, cone)
    put(out, COL.cA3, j, cone - g3, g3, cone)
    cone = c[OFF.cone_B]
    g1, g2, g3 = cone_B_angle(c, 0, R, L1), cone_B_angle(c, 1, R, L2), cone_B_angle(c, 2, R, L3)
    put(out, COL.cB1, j, cone - g1, g1, cone)
    put(out, COL.cB2, j, cone - g2, g2, cone)
    put(out, COL.cB3, j, cone - g3, g3, cone)
    cone = c[OFF.cone_M]
    tilt = atan2(sqrt(R.r02 * R.r02 + R.r12 * R.r12), R.r22)
    put(out, COL.cM, j, cone - tilt, tilt, cone)
    # clearances
    a, two_r, rr = c[OFF.a], c[OFF.two_r], c[OFF.rr]
    d1, d2, d3 = link_distance(L1, L2, a), link_distance(L1, L3, a), link_distance(L2, L3, a)
    put(out, COL.d12, j, d1 - two_r, d1, two_r)
    put(out, COL.d13, j, d2 - two_r, d2, two_r)
    put(out, COL.d23, j, d3 - two_r, d3, two_r)
    d1, d2, d3 = piston_distance(L1, a, z), piston_distance(L2, a, z), piston_distance(L3, a, z)
    put(out, COL.dp1, j, d1 - rr, d1, rr)
    put(out, COL.dp2, j, d2 - rr, d2, rr)
    put(out, COL.dp3, j, d3 - rr, d3, rr)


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

    In chunks of :data:`CHUNK` poses: (1) :func:`gather` (libm, pose by pose); (2)
    :func:`pose_at` over the chunk, a loop that LLVM vectorises across poses (each SIMD lane
    one pose, IEEE arithmetic unchanged); (3) the robot's columns copied out, column by column.
    """
    buf = np.zeros((len(_R), CHUNK))
    out = np.empty((_O.size, CHUNK))
    N = pose.shape[0]
    K = cols.shape[0]
    for j0 in range(0, N, CHUNK):
        m = min(CHUNK, N - j0)
        gather(c, pose, q, has_q, j0, m, buf)
        for j in range(m):
            pose_at(c, tol, buf, j, has_q, out)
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
