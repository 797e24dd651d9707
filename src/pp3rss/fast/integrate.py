"""Compiled time integration of the joint state: scipy's RK45 (Dormand-Prince 5(4)) in one loop.

The method, its coefficients, error norm and step-size control are those of
``scipy.integrate.RK45`` (Dormand & Prince 1980; Hairer, Norsett & Wanner, *Solving Ordinary
Differential Equations I*, II.4-5): a 7-stage embedded pair with the first-same-as-last property,
local extrapolation (the 5th-order solution is kept), the error estimate E of the 4th-order
formula, the RMS norm of err / (atol + rtol max(|y|, |y_new|)), steps accepted below 1 and
changed by min(10, 0.9 norm^(-1/5)) (at most 1 right after a rejection, at least 0.2 on a
rejection), and scipy's quartic dense output (the P matrix) for locating events.  The
right-hand side is :func:`pp3rss.fast.joint.rhs_into` (forward kinematics warm-started from the
last pose, then qddot = (M + diag(rot))^-1 (Q - h)).

The forces are given per interval of a time grid t (M,): on [t_k, t_k+1] Q(t) = Q0[k] + dQ[k]
(t - t_k) (linear interpolation between samples, or a zero-order hold with dQ = 0).  No step
straddles a grid point: the error control restarts on each interval (whose right-hand side is
smooth), carrying the step size proposed by the last step (clipped to the interval) and the last
stage's derivative (first same as last), which is the derivative at the interval's start where
the force is continuous there; where it jumps (``jump[k]``) the derivative is evaluated anew.
The first interval's step is chosen as scipy's ``select_initial_step``.  After every accepted
step the singularity margin (:func:`pp3rss.fast.joint.margin_at`) of the new state is evaluated
from the pose the last stage found; where it reaches 0 the time is located by bisection on the
dense output (to a few ulps, as scipy's brentq at xtol = rtol = 4 eps) and the run stops there.
"""
from __future__ import annotations

from math import sqrt

import numpy as np

from .jit import NO_FK, jit
from .joint import FK_TOL, fk, margin_at, rhs_into
from .record import unpack

#: codes returned by :func:`rk45` (info[0])
OK = 0              #: the grid was integrated to its end
EVENT = 1           #: the singularity margin reached 0: stop time and state in ev
FAIL_FK = 2         #: forward kinematics found no pose of the working mode (workspace left)
FAIL_SINGULAR = 3   #: M + diag(rot) not invertible, or qddot not finite
FAIL_STEP = 4       #: the step size fell below 10 ulps of t (scipy's "step size too small")

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
ERROR_EXPONENT = -0.2       # -1 / (error estimator order 4 + 1)

# Dormand-Prince 5(4) as scipy.integrate.RK45 (C, A, B, E, P)
C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]])
B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
E = np.array([-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
P = np.array([
    [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0.0, 127303824393 / 49829197408, -318862633887 / 49829197408,
     701980252875 / 199316789632],
    [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423]])


@jit(inline="always")
def _force(Q0, dQ, k, dt, out):
    for i in range(6):
        out[i] = Q0[k, i] + dQ[k, i] * dt


@jit(inline="always")
def _status_code(st):
    return FAIL_FK if st & NO_FK else FAIL_SINGULAR


@jit(inline="always")
def _rms_scaled(v, y, rtol, atol):
    """RMS norm of v / (atol + rtol |y|) (12-vectors)."""
    s = 0.0
    for i in range(12):
        x = v[i] / (atol + abs(y[i]) * rtol)
        s += x * x
    return sqrt(s / 12.0)


@jit(inline="always")
def _initial_step(cst, t0, y0, f0, span, rtol, atol, Q0, dQ, k, Q, pose, y1, f1):
    """scipy's select_initial_step for the order-4 error estimator (one right-hand side, at
    t0 + h0 with the force of that time, Q0[k] + dQ[k] h0, into Q): returns (h, status)."""
    d0 = _rms_scaled(y0, y0, rtol, atol)
    d1 = _rms_scaled(f0, y0, rtol, atol)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, span)
    for i in range(12):
        y1[i] = y0[i] + h0 * f0[i]
    _force(Q0, dQ, k, h0, Q)
    st = rhs_into(cst, y1, Q, pose, f1)
    if st != 0:
        return 0.0, st
    s = 0.0
    for i in range(12):
        x = (f1[i] - f0[i]) / (atol + abs(y0[i]) * rtol)
        s += x * x
    d2 = sqrt(s / 12.0) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** 0.2
    return min(100.0 * h0, h1, span), 0


@jit(inline="always")
def _dense(K, y_old, h, x, out):
    """scipy's RK45 dense output at x = (t - t_old) / h in [0, 1]: y_old + h sum_j (K^T P)_j
    x^(j+1)."""
    for i in range(12):
        acc = 0.0
        xp = 1.0
        for j in range(4):
            xp *= x
            q = 0.0
            for s in range(7):
                q += K[s, i] * P[s, j]
            acc += q * xp
        out[i] = y_old[i] + h * acc


@jit()
def rk45(cst, t, Q0, dQ, jump, k0, k1, y, f, hstate, rtol, atol, tol, pose, ev, info, poses,
         qdd):
    """Integrate the joint state over the grid intervals k0 .. k1 - 1 (see the module doc).

    cst : constants vector (SIZE,); t (M,) grid times [s]; Q0, dQ (M - 1, 6) force at each
    interval's start [N, N m] and its slope [N/s, N m/s]; jump (M - 1,) bool: the force jumps at
    the interval's start; y (M, 12) states [q, q-dot]: y[k0] given, rows k0 + 1 .. k1 written;
    f (12,) the derivative at (t[k0], y[k0]) when hstate[1] != 0 (updated: the derivative at the
    last state reached); hstate (2,) [proposed step size, 0 to select one; f valid flag];
    rtol, atol : tolerances; tol : singularity tolerance (the event is min(|n_i . (e3 x u_i)|,
    |det W| / b^3, |cos pitch|) - tol; tol < 0 never stops); pose (6,) the pose of y[k0]
    (warm start, updated); ev (13,) on EVENT: stop time [s] and state (12,); info (4,) int64:
    [code, interval of the stop or k1, accepted steps (added), right-hand sides (added)];
    poses (M, 6) and qdd (M, 6): the pose [m, rad] and q-ddot [m/s^2, rad/s^2] of rows k0 .. k1
    (q-ddot under the force of the interval that starts there; at row k1 under the force at
    the end of the last interval).

    Returns the code (:data:`OK`, :data:`EVENT`, :data:`FAIL_FK`, :data:`FAIL_SINGULAR`,
    :data:`FAIL_STEP`).
    """
    c = unpack(cst)
    K = np.empty((7, 12))
    yk = np.empty(12)
    yn = np.empty(12)
    ys = np.empty(12)
    fn = np.empty(12)
    Q = np.empty(6)
    for i in range(12):
        yk[i] = y[k0, i]
    fvalid = hstate[1] != 0.0
    h_abs = hstate[0]
    for k in range(k0, k1):
        tt = t[k]
        tend = t[k + 1]
        if jump[k] or not fvalid:
            _force(Q0, dQ, k, 0.0, Q)
            st = rhs_into(cst, yk, Q, pose, f)
            info[3] += 1
            if st != 0:
                info[0] = _status_code(st)
                info[1] = k
                return info[0]
            fvalid = True
        for i in range(6):
            poses[k, i] = pose[i]
            qdd[k, i] = f[6 + i]
        if h_abs <= 0.0:
            h_abs, st = _initial_step(cst, tt, yk, f, tend - tt, rtol, atol, Q0, dQ, k, Q, pose,
                                      ys, fn)
            info[3] += 1
            if st != 0:
                info[0] = _status_code(st)
                info[1] = k
                return info[0]
        while tt < tend:
            min_step = 10.0 * (np.nextafter(tt, np.inf) - tt)
            h = h_abs
            if h < min_step:
                h = min_step
            rejected = False
            while True:
                if h < min_step:
                    info[0] = FAIL_STEP
                    info[1] = k
                    return FAIL_STEP
                t_new = tt + h
                if t_new > tend:
                    t_new = tend
                h = t_new - tt
                for i in range(12):
                    K[0, i] = f[i]
                for s in range(1, 6):
                    for i in range(12):
                        acc = 0.0
                        for j in range(s):
                            acc += K[j, i] * A[s, j]
                        ys[i] = yk[i] + acc * h
                    _force(Q0, dQ, k, tt + C[s] * h - t[k], Q)
                    st = rhs_into(cst, ys, Q, pose, K[s])
                    info[3] += 1
                    if st != 0:
                        info[0] = _status_code(st)
                        info[1] = k
                        return info[0]
                for i in range(12):
                    acc = 0.0
                    for j in range(6):
                        acc += K[j, i] * B[j]
                    yn[i] = yk[i] + h * acc
                _force(Q0, dQ, k, t_new - t[k], Q)
                st = rhs_into(cst, yn, Q, pose, K[6])
                info[3] += 1
                if st != 0:
                    info[0] = _status_code(st)
                    info[1] = k
                    return info[0]
                s2 = 0.0
                for i in range(12):
                    acc = 0.0
                    for j in range(7):
                        acc += K[j, i] * E[j]
                    x = acc * h / (atol + max(abs(yk[i]), abs(yn[i])) * rtol)
                    s2 += x * x
                norm = sqrt(s2 / 12.0)
                if norm < 1.0:
                    if norm == 0.0:
                        factor = MAX_FACTOR
                    else:
                        factor = min(MAX_FACTOR, SAFETY * norm ** ERROR_EXPONENT)
                    if rejected:
                        factor = min(1.0, factor)
                    h_abs = h * factor
                    break
                factor = SAFETY * norm ** ERROR_EXPONENT
                if not factor > MIN_FACTOR:        # also for a NaN norm
                    factor = MIN_FACTOR
                h *= factor
                rejected = True
            info[2] += 1
            # the singularity event at the new state; pose is the FK of yn (last stage)
            if tol >= 0.0:
                m_new = margin_at(c, pose[3], pose[4], pose[5], yn[2], yn[3], yn[4], yn[5], tol)
                if not m_new > 0.0:
                    lo, hi = 0.0, 1.0          # margin > 0 at lo, <= 0 at hi (fractions of h)
                    for _ in range(200):
                        if (hi - lo) * h <= 4.0 * 2.220446049250313e-16 * max(abs(tt), abs(h)):
                            break
                        mid = 0.5 * (lo + hi)
                        _dense(K, yk, h, mid, ys)
                        st, r, p_, yw = fk(cst, ys[2], ys[3], ys[4], ys[5], pose[3], pose[4],
                                           pose[5], FK_TOL)
                        if st != 0:
                            info[0] = FAIL_FK
                            info[1] = k
                            return FAIL_FK
                        pose[3], pose[4], pose[5] = r, p_, yw
                        if margin_at(c, r, p_, yw, ys[2], ys[3], ys[4], ys[5], tol) > 0.0:
                            lo = mid
                        else:
                            hi = mid
                    _dense(K, yk, h, hi, ys)
                    ev[0] = tt + hi * h
                    for i in range(12):
                        ev[1 + i] = ys[i]
                    info[0] = EVENT
                    info[1] = k
                    return EVENT
            tt = t_new
            for i in range(12):
                yk[i] = yn[i]
                f[i] = K[6, i]
        for i in range(12):
            y[k + 1, i] = yk[i]
    for i in range(6):
        poses[k1, i] = pose[i]
        qdd[k1, i] = f[6 + i]
    hstate[0] = h_abs
    hstate[1] = 1.0
    info[0] = OK
    info[1] = k1
    return OK
