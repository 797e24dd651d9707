"""One sample of the classical washout (:class:`pp3rss.cueing.online.OnlineClassical`), as one
loop compiled with numba when it imports (the plain Python function is the fallback).

The arithmetic is that of :func:`pp3rss.cueing.washout.classical` for one sample: the FOH steps
of the stacked linear filters (``x1 = Phi x0 + G0 u0 + G1 u1``), the tilt's low pass on the
refined grid with :func:`~pp3rss.cueing.washout._target_angles` and
:func:`~pp3rss.cueing.washout.soft_limit` per point and RK4 of the rate limiter, the head
acceleration a_I, the yaw frame (:func:`~pp3rss.cueing.washout.yaw_frame_to_world`) and
:func:`~pp3rss.cueing.washout.platform_state`; equal to them to round-off (tested against the
batch filters).  numpy's per-call overhead (~1.5 us a call, a few hundred calls a sample) is what
this loop removes: a sample costs a few microseconds.
"""
from __future__ import annotations

import math

import numpy as np

from ..fast.jit import jit
from ..fast.legs import rotation
from .vehicle import G_VEHICLE


@jit()
def _soft(x, lo, hi, knee):
    """soft_limit of one value: (value, derivative), limit lo for x <= 0, hi for x > 0."""
    limit = hi if x > 0 else lo
    a = knee * limit
    b = limit - a
    ax = abs(x)
    if ax > a:
        if b > 0:
            th = math.tanh((ax - a) / b)
            return math.copysign(1.0, x) * (a + b * th) if x != 0 else 0.0, 1.0 - th * th
        return math.copysign(1.0, x) * a if x != 0 else 0.0, 0.0
    return x, 1.0


@jit()
def _targets(yx0, yx1, yy0, yy1, g, lim, out):
    """_target_angles of one point: out[0:2] (phi_d, theta_d), out[2:4] their rates; lim (4,)
    below roll, below pitch, above roll, above pitch."""
    u = min(max(yx0 / g, -0.999), 0.999)
    ud = yx1 / g
    theta = -math.asin(u)
    theta_d = -ud / math.sqrt(1 - u * u)
    ct, st = math.cos(theta), math.sin(theta)
    w = min(max(yy0 / (g * ct), -0.999), 0.999)
    wd = yy1 / (g * ct) + yy0 * st * theta_d / (g * ct * ct)
    phi = math.asin(w)
    phi_d = wd / math.sqrt(1 - w * w)
    v0, s0 = _soft(phi, lim[0], lim[2], 0.8)
    v1, s1 = _soft(theta, lim[1], lim[3], 0.8)
    out[0], out[1], out[2], out[3] = v0, v1, s0 * phi_d, s1 * theta_d


@jit()
def _advance(Phi, G0, G1, x, u0, u1, tmp):
    """x <- Phi x + (G0 u0 + G1 u1) in place (tmp: a buffer of x's size)."""
    n = x.shape[0]
    m = u0.shape[0]
    for i in range(n):
        s = 0.0
        for j in range(m):
            s += G0[i, j] * u0[j] + G1[i, j] * u1[j]
        for j in range(n):
            s += Phi[i, j] * x[j]
        tmp[i] = s
    for i in range(n):
        x[i] = tmp[i]


@jit()
def _output(C, D, x, u, y):
    for i in range(y.shape[0]):
        s = 0.0
        for j in range(x.shape[0]):
            s += C[i, j] * x[j]
        for j in range(u.shape[0]):
            s += D[i, j] * u[j]
        y[i] = s


@jit()
def _rot(eta, R):
    """R = Rz(yaw) Ry(pitch) Rx(roll) (rotation.rotation_matrix) into R (3, 3)."""
    r = rotation(math.cos(eta[0]), math.sin(eta[0]), math.cos(eta[1]), math.sin(eta[1]),
                 math.cos(eta[2]), math.sin(eta[2]))
    R[0, 0], R[0, 1], R[0, 2] = r.r00, r.r01, r.r02
    R[1, 0], R[1, 1], R[1, 2] = r.r10, r.r11, r.r12
    R[2, 0], R[2, 1], R[2, 2] = r.r20, r.r21, r.r22


@jit()
def step(first, h, n_rk, f, omega, scale, rPhi, rG0, rG1, rC, rD, rx, lPhi, lG0, lG1, lx,
         tPhi, tG0, tG1, tC, tD, tx, S, K, lim, out):
    """One sample.  first : no previous sample (the filters at rest); h [s] the step since the
    previous one; n_rk RK4 steps of the tilt (2 n_rk low-pass parts).  fc, wc (3,): the scaled
    cues.  f, omega (3,): the vehicle's specific force and angular velocity; scale (12,): the
    gains and limits of washout step 1 (scale.f, limit.f, scale.omega, limit.omega), giving the
    scaled cues fc, wc.  r* = (Phi, G0, G1, C, D, x) of yaw and the two rotational high passes
    stacked (inputs wc; outputs 9: yaw, roll, pitch channel, 3 each); l* = (Phi, G0, G1, x) of
    the two tilt low passes stacked over a part h / (2 n_rk) (inputs f_x, f_y; outputs their
    states); t* = (Phi, G0, G1, C, D, x) of the three translational high passes (inputs a_I,
    9 outputs).
    S (16,): the carried state, fc_prev (3), wc_prev (3), a_I prev (3), tilt (2), target (2),
    target rate (2), unused (1).  K (23,): home (6), head (3), w0 = R_home head (3), the rest
    term R_home f_rest (3), f_rest = R_home^T (-g) (3), g, r, c (= 1 / (r tau_t)), tau_t,
    flags (1: yawed frame, 2: centre "head").  lim (4,): the tilt targets' limits below
    (roll, pitch) and above.  out (3, 6): pose, pose_dot, pose_ddot."""
    fc = np.empty(3)
    wc = np.empty(3)
    for i in range(3):
        x = ((f[i] - G_VEHICLE) if i == 2 else f[i]) * scale[i]
        fc[i] = min(max(x, -scale[3 + i]), scale[3 + i])
        x = omega[i] * scale[6 + i]
        wc[i] = min(max(x, -scale[9 + i]), scale[9 + i])
    g, r, c, tau_t = K[18], K[19], K[20], K[21]
    flags = int(K[22])
    yawed = (flags & 1) != 0
    head_centre = (flags & 2) != 0
    tmp = np.empty(9)
    if not first:
        _advance(rPhi, rG0, rG1, rx, S[3:6], wc, tmp)
        # the tilt: low passes on 2 n_rk parts, targets, RK4
        parts = 2 * n_rk
        u0 = np.empty(2)
        u1 = np.empty(2)
        u0[0], u0[1] = S[0], S[1]
        tg = np.empty((parts, 4))
        for j in range(1, parts + 1):
            if j == parts:
                u1[0], u1[1] = fc[0], fc[1]
            else:
                u1[0] = S[0] + (j / parts) * (fc[0] - S[0])
                u1[1] = S[1] + (j / parts) * (fc[1] - S[1])
            _advance(lPhi, lG0, lG1, lx, u0, u1, tmp)
            _targets(lx[0], lx[1], lx[2], lx[3], g, lim, tg[j - 1])
            u0[0], u0[1] = u1[0], u1[1]
        H = 2.0 * (h / parts)
        for col in range(2):
            th = S[9 + col]
            d0 = S[11 + col]
            for i in range(n_rk):
                dm = tg[2 * i, col]
                d1 = tg[2 * i + 1, col]
                k1 = r * math.tanh(c * (d0 - th))
                k2 = r * math.tanh(c * (dm - th - 0.5 * H * k1))
                k3 = r * math.tanh(c * (dm - th - 0.5 * H * k2))
                k4 = r * math.tanh(c * (d1 - th - H * k3))
                th = th + H / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
                d0 = d1
            S[9 + col] = th
            S[11 + col] = tg[parts - 1, col]
            S[13 + col] = tg[parts - 1, 2 + col]
    yr = np.empty(9)
    _output(rC, rD, rx, wc, yr)
    d_eta = np.empty(3)
    d_eta_dot = np.empty(3)
    d_eta_ddot = np.empty(3)
    for col in range(2):
        e = S[11 + col] - S[9 + col]
        t_ = math.tanh(c * e)
        rate = r * t_
        acc = (1.0 - t_ * t_) * (S[13 + col] - rate) / tau_t
        d_eta[col] = yr[3 + 3 * col] + S[9 + col]
        d_eta_dot[col] = yr[4 + 3 * col] + rate
        d_eta_ddot[col] = yr[5 + 3 * col] + acc
    d_eta[2], d_eta_dot[2], d_eta_ddot[2] = yr[0], yr[1], yr[2]
    eta = np.empty(3)
    for i in range(3):
        eta[i] = K[3 + i] + d_eta[i]
    R = np.empty((3, 3))
    _rot(eta, R)
    # a_I = R fc + R f_rest - R_home f_rest (washout step 5)
    a_I = np.empty(3)
    for i in range(3):
        s1 = 0.0
        s2 = 0.0
        for j in range(3):
            s1 += R[i, j] * fc[j]
            s2 += R[i, j] * K[15 + j]
        a_I[i] = (s1 + s2) - K[12 + i]
    if yawed:
        cy, sy = math.cos(d_eta[2]), math.sin(d_eta[2])
        a0, a1 = a_I[0], a_I[1]
        a_I[0] = cy * a0 + sy * a1
        a_I[1] = -sy * a0 + cy * a1
    if not first:
        _advance(tPhi, tG0, tG1, tx, S[6:9], a_I, tmp)
    for i in range(3):
        S[i] = fc[i]
        S[3 + i] = wc[i]
        S[6 + i] = a_I[i]
    yt = np.empty(9)
    _output(tC, tD, tx, a_I, yt)
    p = np.empty(3)
    v = np.empty(3)
    a = np.empty(3)
    for i in range(3):
        p[i], v[i], a[i] = yt[3 * i], yt[3 * i + 1], yt[3 * i + 2]
    if yawed:
        w, wd = d_eta_dot[2], d_eta_ddot[2]
        ezp0, ezp1 = -p[1], p[0]
        ezv0, ezv1 = -v[1], v[0]
        vr0, vr1, vr2 = v[0] + w * ezp0, v[1] + w * ezp1, v[2]
        ar0 = a[0] + 2.0 * w * ezv0 + wd * ezp0 - w * w * p[0]
        ar1 = a[1] + 2.0 * w * ezv1 + wd * ezp1 - w * w * p[1]
        ar2 = a[2]
        cy, sy = math.cos(d_eta[2]), math.sin(d_eta[2])
        p0, p1 = p[0], p[1]
        p[0], p[1] = cy * p0 - sy * p1, sy * p0 + cy * p1
        v[0], v[1], v[2] = cy * vr0 - sy * vr1, sy * vr0 + cy * vr1, vr2
        a[0], a[1], a[2] = cy * ar0 - sy * ar1, sy * ar0 + cy * ar1, ar2
    # platform_state
    if head_centre:
        ct, st = math.cos(eta[1]), math.sin(eta[1])
        cp, sp = math.cos(eta[2]), math.sin(eta[2])
        rd, td, pd = d_eta_dot[0], d_eta_dot[1], d_eta_dot[2]
        rdd, tdd, pdd = d_eta_ddot[0], d_eta_ddot[1], d_eta_ddot[2]
        O0 = cp * ct * rd - sp * td
        O1 = sp * ct * rd + cp * td
        O2 = -st * rd + pd
        Od0 = (cp * ct * rdd - sp * tdd) + ((-sp * pd * ct - cp * st * td) * rd - cp * pd * td)
        Od1 = (sp * ct * rdd + cp * tdd) + ((cp * pd * ct - sp * st * td) * rd - sp * pd * td)
        Od2 = (-st * rdd + pdd) + (-ct * td * rd)
        rr = np.empty(3)
        for i in range(3):
            rr[i] = R[i, 0] * K[6] + R[i, 1] * K[7] + R[i, 2] * K[8]
        cy, sy = math.cos(d_eta[2]), math.sin(d_eta[2])
        w0, w1, w2 = cy * K[9] - sy * K[10], sy * K[9] + cy * K[10], K[11]
        e0, e1 = -w1, w0                     # e3 x w
        ee0, ee1 = -e1, e0                   # e3 x (e3 x w)
        # Omega x r, Omega_dot x r, Omega x (Omega x r)
        x0 = O1 * rr[2] - O2 * rr[1]
        x1 = O2 * rr[0] - O0 * rr[2]
        x2 = O0 * rr[1] - O1 * rr[0]
        y0 = Od1 * rr[2] - Od2 * rr[1]
        y1 = Od2 * rr[0] - Od0 * rr[2]
        y2 = Od0 * rr[1] - Od1 * rr[0]
        z0 = O1 * x2 - O2 * x1
        z1 = O2 * x0 - O0 * x2
        z2 = O0 * x1 - O1 * x0
        out[0, 0] = K[0] + p[0] - (rr[0] - w0)
        out[0, 1] = K[1] + p[1] - (rr[1] - w1)
        out[0, 2] = K[2] + p[2] - (rr[2] - w2)
        out[1, 0] = v[0] - (x0 - pd * e0)
        out[1, 1] = v[1] - (x1 - pd * e1)
        out[1, 2] = v[2] - (x2 - pd * 0.0)
        out[2, 0] = a[0] - ((y0 + z0) - pdd * e0 - pd * pd * ee0)
        out[2, 1] = a[1] - ((y1 + z1) - pdd * e1 - pd * pd * ee1)
        out[2, 2] = a[2] - ((y2 + z2) - pdd * 0.0 - pd * pd * 0.0)
    else:
        for i in range(3):
            out[0, i] = K[i] + p[i]
            out[1, i] = v[i]
            out[2, i] = a[i]
    for i in range(3):
        out[0, 3 + i] = eta[i]
        out[1, 3 + i] = d_eta_dot[i]
        out[2, 3 + i] = d_eta_ddot[i]
    return out


