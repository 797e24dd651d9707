"""The per-sample rows of the causal limiter (:meth:`pp3rss.cueing.limiter.MotionLimiter.
constraints`), compiled with numba through :func:`pp3rss.fast.jit.jit`: the same floating-point
operations in the same order as the reference in Python
(:meth:`~pp3rss.cueing.limiter.MotionLimiter.constraints_reference`), without numpy's per-call
overhead on (6,)-sized arrays (the rows are ~40 small operations each sample).

Each row carries a name code ``kind * 6 + index`` (kinds :data:`KINDS`; the actuator's index for
the first six, the pose DOF's for the workspace ones) and its level (0 accel/effort, 1 speed,
2 viability).  Imported on first use (it imports numba)."""
from __future__ import annotations

import math

import numpy as np

from ..fast.admissibility import evaluate as _adm_evaluate
from ..fast.jit import jit
from ..fast.task import batch_full as _batch_full

#: the kinds of rows, in the order of their name codes
KINDS = ("accel", "speed", "force", "torque", "motor_peak", "stroke",
         "workspace accel", "workspace speed", "workspace")

MAX_ROWS = 128


@jit()
def _max_speed_to_stop(q, qd, end, a_b, dt):
    D0 = end - q - 0.5 * qd * dt
    if D0 <= 0:
        return 2.0 * D0 / dt if dt > 0 else 0.0
    return -a_b * dt + math.sqrt(a_b * a_b * dt * dt + 2.0 * a_b * D0)


@jit()
def _interp(s, curve, n):
    """np.interp(s, curve[:n, 0], curve[:n, 1]) for s >= 0 (numpy's formula)."""
    if s <= curve[0, 0]:
        return curve[0, 1]
    if s >= curve[n - 1, 0]:
        return curve[n - 1, 1]
    j = 0
    while curve[j + 1, 0] <= s:
        j += 1
    slope = (curve[j + 1, 1] - curve[j, 1]) / (curve[j + 1, 0] - curve[j, 0])
    return slope * (s - curve[j, 0]) + curve[j, 1]


@jit()
def rows(C, b, qd, D, h, pos, vel, dt, keep, brake, stroke_brake, accel, effort, power,
         stroke, drive, vmax, i_accel, i_speed, i_motor, i_stroke, curves, ncurve,
         has_ws, use_ws, ws_accel, ws_speed, ws_home, ws_upper, ws_lower, i_box, box_brake,
         G, c, lvl, code):
    """Fill G (MAX_ROWS, 6), c, lvl, code with the rows of the admissible accelerations at
    the state; returns their number m."""
    m = 0
    # acceleration |C a + b|_j <= keep accel_j
    for sgn in (1.0, -1.0):
        for j in i_accel:
            for i in range(6):
                G[m, i] = sgn * C[j, i]
            c[m] = keep * accel[j] - sgn * b[j]
            lvl[m] = 0
            code[m] = 0 * 6 + j
            m += 1
    reach = np.empty(6)
    for j in range(6):
        if math.isfinite(accel[j]):
            st = keep * accel[j]
        else:
            sa = 0.0
            for i in range(6):
                sa += abs(C[j, i])
            st = abs(b[j]) + sa * 10.0
        reach[j] = abs(qd[j]) + st * dt
    for sgn in (1.0, -1.0):
        for j in i_speed:
            for i in range(6):
                G[m, i] = sgn * (C[j, i] * dt)
            c[m] = vmax[j] - sgn * qd[j]
            lvl[m] = 1
            code[m] = 1 * 6 + j
            m += 1
    F = np.empty(6)
    for j in range(6):
        pw = keep * power[j] / reach[j] if reach[j] > 0 else np.inf
        F[j] = min(keep * effort[j], pw)
    for kind in (2, 3):
        for sgn in (1.0, -1.0):
            for j in range(3 * (kind - 2), 3 * (kind - 1)):
                if not math.isfinite(F[j]):
                    continue
                for i in range(6):
                    G[m, i] = sgn * D[j, i]
                c[m] = F[j] - sgn * h[j]
                lvl[m] = 0
                code[m] = kind * 6 + j
                m += 1
    nm = i_motor.shape[0]
    if nm:
        T = np.empty(nm)
        fric = np.empty(nm)
        for n in range(nm):
            j = i_motor[n]
            ratio = drive[0, j]
            w = ratio * qd[j]
            s = abs(ratio * min(reach[j], vmax[j]))
            tp = 0.0 if s > curves[j, ncurve[j] - 1, 0] else _interp(s, curves[j], ncurve[j])
            T[n] = keep * tp
            sg = 1.0 if w > 0 else (-1.0 if w < 0 else 0.0)
            fric[n] = drive[2, j] * w + drive[3, j] * sg
        for inv in (False, True):
            for sgn in (1.0, -1.0):
                for n in range(nm):
                    j = i_motor[n]
                    ratio, Jr, e = drive[0, j], drive[1, j], drive[4, j]
                    ee = 1.0 / e if inv else e
                    for i in range(6):
                        G[m, i] = sgn * ((Jr * ratio) * C[j, i] + D[j, i] / (ratio * ee))
                    c0 = Jr * ratio * b[j] + fric[n] + h[j] / (ratio * ee)
                    c[m] = T[n] - sgn * c0
                    lvl[m] = 0
                    code[m] = 4 * 6 + j
                    m += 1
    # what the level-0 rows so far leave each pose DOF alone for braking
    up = np.full(6, np.inf)
    down = np.full(6, np.inf)
    for r in range(m):
        if lvl[r] != 0:
            continue
        cr = max(c[r], 0.0)
        for i in range(6):
            g = G[r, i]
            if g > 1e-12:
                up[i] = min(up[i], cr / g)
            elif g < -1e-12:
                down[i] = min(down[i], cr / -g)
    f = brake / keep
    for i in range(6):
        up[i] = max(f * up[i], 1e-3)
        down[i] = max(f * down[i], 1e-3)
    ns = i_stroke.shape[0]
    if ns:
        x_hi = np.empty(ns)
        x_lo = np.empty(ns)
        for n in range(ns):
            j = i_stroke[n]
            a = accel[j]
            Djj = abs(D[j, j])
            if math.isfinite(effort[j]) and Djj > 0:
                a = min(a, max(effort[j] * keep - abs(h[j]), 0.05 * effort[j]) / Djj)
            if not math.isfinite(a):
                a = ws_accel[j] if has_ws else 2.0
            cap = min(brake * a, stroke_brake)
            abr, abr_lo = min(cap, down[j]), min(cap, up[j])
            lo, hi = stroke[j, 0], stroke[j, 1]
            span = keep * 0.5 * (hi - lo)
            mid = 0.5 * (hi + lo)
            q = pos[j]
            x_hi[n] = _max_speed_to_stop(q, qd[j], mid + span, abr, dt)
            x_lo[n] = _max_speed_to_stop(-q, -qd[j], -(mid - span), abr_lo, dt)
        for sgn in (1.0, -1.0):
            for n in range(ns):
                j = i_stroke[n]
                for i in range(6):
                    G[m, i] = sgn * (C[j, i] * dt)
                if sgn > 0:
                    c[m] = x_hi[n] - qd[j] - b[j] * dt
                else:
                    c[m] = x_lo[n] + qd[j] + b[j] * dt
                lvl[m] = 2
                code[m] = 5 * 6 + j
                m += 1
    if has_ws:
        if use_ws:
            for sgn in (1.0, -1.0):
                for k in range(6):
                    for i in range(6):
                        G[m, i] = sgn * (1.0 if i == k else 0.0)
                    c[m] = keep * ws_accel[k]
                    lvl[m] = 0
                    code[m] = 6 * 6 + k
                    m += 1
            for sgn in (1.0, -1.0):
                for k in range(6):
                    for i in range(6):
                        G[m, i] = sgn * ((1.0 if i == k else 0.0) * dt)
                    c[m] = keep * ws_speed[k] - sgn * vel[k]
                    lvl[m] = 1
                    code[m] = 7 * 6 + k
                    m += 1
        for k in i_box:
            abr = box_brake[k]
            if k < 3:
                abr = min(abr, stroke_brake)
            d = pos[k] - ws_home[k]
            xh = _max_speed_to_stop(d, vel[k], keep * ws_upper[k], min(abr, down[k]), dt)
            xl = _max_speed_to_stop(-d, -vel[k], -keep * ws_lower[k], min(abr, up[k]), dt)
            for i in range(6):
                G[m, i] = dt if i == k else 0.0
                G[m + 1, i] = -dt if i == k else 0.0
            c[m] = xh - vel[k]
            c[m + 1] = xl + vel[k]
            lvl[m] = 2
            lvl[m + 1] = 2
            code[m] = 8 * 6 + k
            code[m + 1] = 8 * 6 + k
            m += 2
    return m



def compiled():
    """The compiled rows kernel (the Python function without numba)."""
    return rows


# --- one sample's fixed work, fused (the Python step only projects when the rows bind) ---------


@jit()
def linearise(cst, tol, P8, V8, A8, Q, st, q, qd, qdd, meas, more, pos, vel, C, b, qdv, D, h):
    """MotionLimiter.linearise at (pos, vel) through task.batch_full at 8 states: C, b, qdv,
    D, h written; False if a state is flagged (the caller takes the reference path)."""
    for k in range(8):
        for i in range(6):
            P8[k, i] = pos[i]
    for i in range(6):
        V8[6, i] = vel[i]
    _batch_full(cst, P8, V8, A8, tol, False, Q, st, q, qd, qdd, meas, more)
    for k in range(8):
        if st[k] != 0:
            return False
    for i in range(6):
        for j in range(6):
            C[i, j] = qdd[j, i]
            D[i, j] = Q[j, i] - Q[7, i]
        b[i] = qdd[6, i]
        qdv[i] = qd[6, i]
        h[i] = Q[6, i]
    return True


@jit()
def passes(G, c, m, a):
    """MotionLimiter._project's test: every row G a - c <= 1e-12 (1 + |c|)."""
    for r in range(m):
        s = 0.0
        for i in range(6):
            s += G[r, i] * a[i]
        if s - c[r] > 1e-12 * (1.0 + abs(c[r])):
            return False
    return True


@jit()
def stop_time(G, c, lvl, m, v, f):
    """MotionLimiter._stop_time over the first m rows, f = brake / (1 - margin)."""
    T = 0.0
    for r in range(m):
        if lvl[r] != 0:
            continue
        gv = 0.0
        for i in range(6):
            gv += G[r, i] * v[i]
        need = -gv / (max(c[r], 1e-9) * f)
        T = max(T, need)
    return T


@jit()
def stop_ok(cst, cols, tol, scale, adm_cols, adm_thr, has_tilt, tilt, keep, th, X, margin,
            value, limit, reachable, qout, type1, type2, euler, pos, p1, v1, T, now, sc):
    """MotionLimiter._stop_ok with ``now`` None: scores (normalised margins above their
    thresholds, and the tilt's) of the present pose, the next and the stop pose p1 + T v1 / 2;
    ``now`` (K',) written with the present pose's; True if the next and the stop pose keep every
    score >= min(now, 0) - 1e-12."""
    for i in range(6):
        X[0, i] = pos[i]
        X[1, i] = p1[i]
        X[2, i] = p1[i] + 0.5 * T * v1[i]
    _adm_evaluate(cst, cols, tol, X, X, False, margin, value, limit, reachable, qout, type1,
                  type2, euler)
    K = adm_cols.shape[0]
    bound = tilt * keep + (1 - keep) * th
    den = max(bound - th, 1e-9)
    for r in range(3):
        for k in range(K):
            sc[r, k] = margin[r, adm_cols[k]] / scale[adm_cols[k]] - adm_thr[k]
        if has_tilt:
            cc = math.cos(X[r, 4]) * math.cos(X[r, 3])
            cc = min(max(cc, -1.0), 1.0)
            sc[r, K] = (bound - math.acos(cc)) / den
    KK = K + 1 if has_tilt else K
    ok = True
    for k in range(KK):
        now[k] = sc[0, k]
        thr = min(now[k], 0.0) - 1e-12
        if not (sc[1, k] >= thr and sc[2, k] >= thr):      # (a NaN score fails)
            ok = False
    return ok


@jit()
def fused(cst, tol, P8, V8, A8, Q, st, q, qd, qdd, meas, more, pos, vel, C, b, qdv, D, h, dt,
          keep, brake, stroke_brake, accel, effort, power, stroke, drive, vmax, i_accel,
          i_speed, i_motor, i_stroke, curves, ncurve, has_ws, use_ws, ws_accel, ws_speed,
          ws_home, ws_upper, ws_lower, i_box, box_brake, G, c, lvl, code, a_ref,
          acst, cols, atol, scale, adm_cols, adm_thr, has_tilt, tilt, keep_t, th, X, margin,
          value, limit, reachable, qout, type1, type2, euler, now, sc, p1, v1, out):
    """One sample in one call: linearise, rows and, where a_ref passes them, the next state
    (p1, v1), the stop time and the stop pose's scores.  out[0] = m (the rows), out[1] = T.
    Returns -1 (a state is flagged or not finite: the caller takes the reference path), 2
    (a_ref violates a row: the caller projects), 0 (passed, the stop is admissible) or 1
    (passed, the stop is not: the braking branch)."""
    for i in range(6):
        if not (math.isfinite(pos[i]) and math.isfinite(vel[i])):
            return -1
    if not linearise(cst, tol, P8, V8, A8, Q, st, q, qd, qdd, meas, more, pos, vel, C, b, qdv,
                     D, h):
        return -1
    m = rows(C, b, qdv, D, h, pos, vel, dt, keep, brake, stroke_brake, accel, effort, power,
             stroke, drive, vmax, i_accel, i_speed, i_motor, i_stroke, curves, ncurve,
             has_ws, use_ws, ws_accel, ws_speed, ws_home, ws_upper, ws_lower, i_box, box_brake,
             G, c, lvl, code)
    out[0] = m
    if not passes(G, c, m, a_ref):
        return 2
    for i in range(6):
        p1[i] = pos[i] + vel[i] * dt + 0.5 * dt * dt * a_ref[i]
        v1[i] = vel[i] + a_ref[i] * dt
    T = stop_time(G, c, lvl, m, v1, brake / keep)
    out[1] = T
    ok = stop_ok(acst, cols, atol, scale, adm_cols, adm_thr, has_tilt, tilt, keep_t, th, X,
                 margin, value, limit, reachable, qout, type1, type2, euler, pos, p1, v1, T,
                 now, sc)
    return 0 if ok else 1
