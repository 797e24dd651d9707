"""Closed-loop tracking: a plant robot following a motion under a sampled controller.

The controller (:mod:`pp3rss.control.laws`: ``ctc`` computed torque with the model, ``pd``
independent joint PD with gravity compensation) runs at the control instants t_k = t_0 + k / rate
(and at the motion's last time, if it is not one of them); its force u_k is held constant until
t_k+1 (zero-order hold).  At t_k it reads the plant's joint state at t_k - delay (linearly
interpolated between the integration grid's points; the initial state before t_0) plus white
Gaussian noise (standard deviations sigma_q, sigma_q-dot per joint, seeded), and the reference
r(t_k) = (q_r, q_r-dot, q_r-ddot): the model's inverse kinematics and joint rates (eqs. 4-13) of
the desired motion at t_k (the motion's samples, or between samples its pose by cubic Hermite
interpolation on the pose and its rate, the rate likewise on the rate and the acceleration, the
acceleration linearly).

Saturation: u_k is clipped, per actuator, to the plant's peak force or torque (``[limits.*]``
force / torque) and, for an actuator with a drive and a ``peak_torque_curve``, to the joint
forces whose motor torque is within the curve by the drive model that ``check``'s
``motor_peak`` uses (:func:`pp3rss.drives.peak_force_bounds`: rotor inertia, friction, the
efficiency in the direction of the power flow; no torque beyond the curve's last speed), at the
plant's joint rates at t_k and its accelerations there under the force held before t_k (the
rotor term of the efficiency is one step behind; it vanishes with efficiency 1 or no rotor
inertia, and then the applied forces at t_k are within the curve exactly).

The plant is integrated by the compiled RK45 loop of :func:`pp3rss.simulate.simulate`
(:func:`pp3rss.fast.integrate.rk45`) on the union of the control instants and the motion's sample
times, restarted at every one of them; with drives its M includes the reflected rotor inertia
ratio^2 J_r (:func:`pp3rss.drives.reflected_inertia`) and u is each drive's force before its
rotor (what ``simulate(..., rotor_inertia=True)`` takes).  The model's M (CTC) includes the
model's rotor inertia likewise.  The plant starts on the reference: q(t_0) = q_r(t_0),
q-dot(t_0) = q_r-dot(t_0).

A plant with another geometry than the model is allowed (the reference is the model's joint
motion, so the plant's pose then differs by its geometry): :attr:`TrackResult.notes` says so,
with every key in which the plant's robot file differs from the model's.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, Pp3rssError, SingularityError
from ..names import DOF_NAMES as DOFS
from ..params import ACTUATORS
from ..trajectory import Motion

#: controller names
CONTROLLERS = ("ctc", "pd")
#: default closed-loop bandwidth [Hz]: K_p = (2 pi f)^2, K_d = 2 (2 pi f) (critically damped)
DEFAULT_BANDWIDTH = 10.0


def default_gains():
    """(K_p, K_d) (6,) each [1/s^2, 1/s]: critically damped error dynamics at
    :data:`DEFAULT_BANDWIDTH` Hz on every joint."""
    wn = 2 * np.pi * DEFAULT_BANDWIDTH
    return np.full(6, wn ** 2), np.full(6, 2 * wn)


def _pair(values, what, first, second, unit):
    """Two (6,) arrays from 2 numbers (the same on every joint) or 12 (six, then six), each
    finite and >= 0; :class:`InputError` naming ``what`` otherwise."""
    v = np.asarray(values, dtype=float).ravel()
    if v.size == 2:
        a, b = np.full(6, v[0]), np.full(6, v[1])
    elif v.size == 12:
        a, b = v[:6].copy(), v[6:].copy()
    else:
        raise InputError(f"{what}: give 2 numbers ({first} {second} for every joint) or 12 "
                         f"(six {first}, then six {second}), got {v.size}")
    if not (np.all(np.isfinite(v)) and np.all(v >= 0)):
        raise InputError(f"{what} must be finite and >= 0 {unit}, got {v.tolist()}")
    return a, b


def parse_gains(values):
    """(K_p, K_d) (6,) each from 2 numbers (K_p K_d of every joint) or 12 (six K_p, then six
    K_d), in acceleration units [1/s^2, 1/s] for both controllers; None gives
    :func:`default_gains`.  Raises :class:`InputError` for another count, or values that are not
    finite and >= 0."""
    if values is None:
        return default_gains()
    return _pair(values, "gains", "K_p", "K_d", "[1/s^2, 1/s]")


def parse_noise(values):
    """(sigma_q, sigma_q-dot) (6,) each [m, rad; m/s, rad/s] from None (no noise), 2 numbers
    (the same on every joint) or 12 (six for q, then six for q-dot)."""
    if values is None:
        return np.zeros(6), np.zeros(6)
    return _pair(values, "noise", "sigma_q", "sigma_q-dot", "[m, rad; m/s, rad/s]")


@dataclass
class TrackResult:
    """A closed-loop run (module doc).

    t (N,) the motion's sample times [s]; q, qdot (N, 6) the plant's joint state; motion: the
    plant's :class:`~pp3rss.trajectory.Motion` at t (pose by the plant's forward kinematics);
    desired: the motion followed; q_desired (N, 6) the model's joint motion at t;
    t_control (K + 1,) control instants [s]; u (K, 6) forces applied (after saturation) on
    [t_k, t_k+1) [N, N m]; u_command (K, 6) before saturation; saturated (K, 6) bool;
    metrics (:func:`metrics`); notes: sentences about the run (plant differences); stats;
    qddot (N, 6) the plant's joint accelerations at t, under the force held from t on.
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    motion: Motion
    desired: Motion
    q_desired: np.ndarray
    t_control: np.ndarray
    u: np.ndarray
    u_command: np.ndarray
    saturated: np.ndarray
    metrics: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    stats: dict = field(default_factory=dict)
    qddot: np.ndarray = None


def applied_forces(res, plant):
    """The joint forces the closed loop applied to the mechanism at the motion's samples,
    Q (N, 6) [N, N m] (the F_x .. tau3 of an actuator file): at t the force u_k held on
    [t_k, t_k+1) (the last one at the motion's end), less the reflected rotor inertia's
    ratio^2 J_r q-ddot when ``plant`` (:class:`~pp3rss.robot.Robot`) has drives (u is each
    drive's force before its rotor; the actuator file's forces act on the mechanism, and its
    motor columns add the rotor back: :func:`pp3rss.drives.motor_torque`).  With the plant's
    own q, q-dot, q-ddot these are the inverse dynamics of its motion (to the integrator's
    tolerance)."""
    from ..drives import has_drives, reflected_inertia
    k = np.clip(np.searchsorted(res.t_control, res.t, side="right") - 1, 0,
                max(res.u.shape[0] - 1, 0))
    Q = res.u[k] if res.u.shape[0] else np.zeros((res.t.size, 6))
    if has_drives(plant.params):
        Q = Q - reflected_inertia(plant.params) * res.qddot
    return Q


def limits_exceeded(res, plant):
    """The plant's limits that the tracked motion with the forces applied
    (:func:`applied_forces`) exceeds: ``pp3rss.rig.check`` of the plant's motion with those
    forces, as a list of {"actuator" (the item: q_x .. theta3, or a leg, pair or
    "platform"), "limit", "value", "bound", "t" (the worst sample; null for RMS limits),
    "first_t"}; empty when every limit holds or the plant has none."""
    from ..rig import check
    if not plant.params.has_limits:
        return []
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")     # a start away from rest is the motion's, not ours
        res_c = check(plant, res.motion, forces=(res.t, applied_forces(res, plant)))
    return [{"actuator": v.item, "limit": v.limit, "value": v.worst_value,
             "bound": v.limit_value, "t": v.worst_t, "first_t": v.first_t}
            for v in res_c.violations]


# --- pieces -------------------------------------------------------------------------------------

def _control_instants(t0, t1, rate, samples):
    """t_0 + k / rate up to t1 (and t1 itself if it is not one), each snapped to a motion
    sample within 1e-9 of a control period."""
    n = int(np.floor((t1 - t0) * rate + 1e-9))
    tc = t0 + np.arange(n + 1) / rate
    if t1 - tc[-1] > 1e-9 / rate:
        tc = np.append(tc, t1)
    j = np.clip(np.searchsorted(samples, tc), 1, samples.size - 1)
    near = np.where(np.abs(samples[j - 1] - tc) < np.abs(samples[j] - tc), j - 1, j)
    snap = np.abs(samples[near] - tc) < 1e-9 / rate
    tc = np.where(snap, samples[near], tc)
    return tc


def _hermite(t, x, xd, tq):
    """Cubic Hermite interpolation of x (N, 6) with derivative xd at the times tq (exact at
    the samples)."""
    k = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, t.size - 2)
    h = t[k + 1] - t[k]
    s = ((tq - t[k]) / h)[:, None]
    h = h[:, None]
    h00 = 2 * s ** 3 - 3 * s ** 2 + 1
    h10 = s ** 3 - 2 * s ** 2 + s
    h01 = -2 * s ** 3 + 3 * s ** 2
    h11 = s ** 3 - s ** 2
    return h00 * x[k] + h10 * h * xd[k] + h01 * x[k + 1] + h11 * h * xd[k + 1]


def resample(motion, tq):
    """The motion at the times tq (within its span): the samples themselves where tq is one,
    else pose and rate by cubic Hermite interpolation (pose on pose and rate, rate on rate and
    acceleration) and the acceleration linearly."""
    t = motion.t
    pose = _hermite(t, motion.pose, motion.pose_dot, tq)
    pd = _hermite(t, motion.pose_dot, motion.pose_ddot, tq)
    pdd = np.stack([np.interp(tq, t, motion.pose_ddot[:, i]) for i in range(6)], axis=-1)
    hit = np.searchsorted(t, tq)
    hit = np.clip(hit, 0, t.size - 1)
    exact = t[hit] == tq
    pose[exact], pd[exact], pdd[exact] = (motion.pose[hit[exact]], motion.pose_dot[hit[exact]],
                                          motion.pose_ddot[hit[exact]])
    return Motion(np.asarray(tq, dtype=float), pose, pd, pdd, name=motion.name,
                  source=motion.source)


def plant_differences(model, plant):
    """{dotted key: (model value, plant value)} of every robot-file key in which the plant's
    parameters differ from the model's (keys absent on one side shown as None)."""
    a, b = model.params.values(), plant.params.values()
    out = {}
    for k in list(a) + [k for k in b if k not in a]:
        va, vb = a.get(k), b.get(k)
        if va is None or vb is None or not np.array_equal(np.asarray(va, dtype=float),
                                                          np.asarray(vb, dtype=float)):
            out[k] = (va, vb)
    return out


def _constants(fast, p):
    """The compiled constants of ``p`` with its drives' reflected rotor inertia on M's
    diagonal (none without drives)."""
    from ..drives import has_drives, reflected_inertia
    cst = fast.constants(p)
    if has_drives(p):
        cst = fast.layout.with_added_inertia(cst, reflected_inertia(p))
    return cst


class _Saturation:
    """The plant's actuator bounds: |u_j| <= its force/torque limit, and the joint force of a
    drive within its peak torque curve by the drive model of the check's ``motor_peak``
    (:func:`pp3rss.drives.peak_force_bounds`: friction and the transmission's efficiency in
    the direction of the power flow).  The plant carries the rotor inertia on M's diagonal, so
    the mechanism's joint force is Q = u - ratio^2 J_r q-ddot: the bounds on u are those on Q
    plus ratio^2 J_r q-ddot, at the plant's joint rates and accelerations at t_k (the
    acceleration under the force held before t_k; with efficiency 1 it cancels out)."""

    def __init__(self, p, enabled=True):
        from ..drives import has_drives, reflected_inertia
        self.p = p
        self.static = np.full(6, np.inf)
        self.curves = False
        self.rotor = np.zeros(6)
        if not enabled:
            return
        for j in range(6):
            rec = p.limits.actuator(j)
            lim = rec["force" if j < 3 else "torque"] if rec is not None else None
            if lim is not None:
                self.static[j] = float(lim)
            d = p.drives.actuator(j)
            if d is not None and d.peak_torque_curve is not None:
                self.curves = True
        if has_drives(p):
            self.rotor = reflected_inertia(p)

    @property
    def active(self):
        return bool(np.isfinite(self.static).any() or self.curves)

    def bounds(self, qdot, qddot):
        """(lo, hi) (6,) each [N, N m]: the bounds of u at the plant's joint rates qdot and
        accelerations qddot (6,)."""
        lo, hi = -self.static, self.static.copy()
        if self.curves:
            from ..drives import peak_force_bounds
            a, b = peak_force_bounds(self.p, qdot, qddot)
            r = self.rotor * qddot
            lo, hi = np.maximum(lo, a + r), np.minimum(hi, b + r)
        return lo, hi


def _interp_state(T, Y, row, tm):
    """The state (12,) at time tm <= T[row] from the grid states Y (rows 0..row), linear in
    between; Y[0] before T[0]."""
    if tm <= T[0]:
        return Y[0].copy()
    j = int(np.searchsorted(T[:row + 1], tm, side="right"))
    if j > row:
        return Y[row].copy()
    a = (tm - T[j - 1]) / (T[j] - T[j - 1])
    return (1 - a) * Y[j - 1] + a * Y[j]


def metrics(res):
    """Tracking metrics of a :class:`TrackResult`: pose_error {x .. yaw: {rms, max}} [m, rad]
    over the motion's samples (plant pose minus desired, angles wrapped to (-pi, pi]);
    joint_error {q_x .. theta3: {rms, max}} (plant q minus the model's joint motion);
    effort {q_x .. theta3: {peak, rms}} [N, N m] of the applied u (RMS over time of the held
    force); saturation {"time": time with any actuator saturated [s], "fraction": of the run,
    "per_actuator": {q_x ..: s}}.  RMS over samples (pose, joints)."""
    e = res.motion.pose - res.desired.pose
    e[:, 3:] = (e[:, 3:] + np.pi) % (2 * np.pi) - np.pi
    ej = res.q - res.q_desired
    # the hold intervals up to the last sample (a run that stopped: its last interval ends at
    # the stop's last sample, not one control period later)
    dt = np.diff(np.minimum(res.t_control, res.t[-1]))
    span = float(dt.sum())
    rms = lambda x: float(np.sqrt(np.mean(x ** 2)))     # noqa: E731
    out = {"pose_error": {d: {"rms": rms(e[:, i]), "max": float(np.abs(e[:, i]).max())}
                          for i, d in enumerate(DOFS)},
           "joint_error": {a: {"rms": rms(ej[:, i]), "max": float(np.abs(ej[:, i]).max())}
                           for i, a in enumerate(ACTUATORS)}}
    if res.u.shape[0]:
        eff_rms = np.sqrt((res.u ** 2 * dt[:, None]).sum(axis=0) / span)
        out["effort"] = {a: {"peak": float(np.abs(res.u[:, i]).max()),
                             "rms": float(eff_rms[i])} for i, a in enumerate(ACTUATORS)}
        any_sat = res.saturated.any(axis=1)
        out["saturation"] = {"time": float(dt[any_sat].sum()),
                             "fraction": float(dt[any_sat].sum() / span),
                             "per_actuator": {a: float(dt[res.saturated[:, i]].sum())
                                              for i, a in enumerate(ACTUATORS)}}
    return out


# --- the loop -----------------------------------------------------------------------------------

def track(model, motion: Motion, plant=None, controller="ctc", rate=1000.0, gains=None,
          noise=None, delay=0.0, seed=0, saturate=True, rtol=1e-9, atol=1e-12,
          progress=None) -> TrackResult:
    """Closed-loop simulation of ``plant`` (default: the model itself) following ``motion``
    under ``controller`` (module doc).

    model, plant : :class:`~pp3rss.robot.Robot`; motion : the desired
    :class:`~pp3rss.trajectory.Motion` (t (N,), pose, pose_dot, pose_ddot (N, 6), N >= 2);
    controller : "ctc" or "pd"; rate : control rate [Hz]; gains : None, (K_p, K_d) (6,) each, or
    the 2 or 12 numbers of :func:`parse_gains` [1/s^2, 1/s]; noise : None, (sigma_q,
    sigma_q-dot) or the 2 or 12 numbers of :func:`parse_noise` [m, rad; m/s, rad/s]; delay :
    measurement delay [s] >= 0; seed : of the noise; saturate : clip u to the plant's limits;
    rtol, atol : the plant integrator's tolerances; progress : optional callable(fraction).

    Returns :class:`TrackResult`.  Raises :class:`InputError` for an unknown controller, bad
    gains, noise, rate or delay; :class:`SingularityError` if the plant reaches a singularity
    or leaves its workspace (``exc.result``: the run up to the stop, its metrics over the
    samples reached, or None).
    """
    import time as _time

    from ..analysis import joint_motion
    from ..kinematics import state_from_joint, task_rates
    from ..robot import backend_module
    from .laws import ctc, pd

    if controller not in CONTROLLERS:
        raise InputError(f"unknown controller {controller!r} (expected one of "
                         f"{', '.join(CONTROLLERS)})")
    try:
        rate = float(rate)
        delay = float(delay)
    except (TypeError, ValueError):
        raise InputError(f"rate and delay must be numbers, got {rate!r}, {delay!r}") from None
    if not (np.isfinite(rate) and rate > 0):
        raise InputError(f"rate must be a positive number of Hz, got {rate!r}")
    if not (np.isfinite(delay) and delay >= 0):
        raise InputError(f"delay must be a number of seconds >= 0, got {delay!r}")
    if isinstance(gains, tuple) and len(gains) == 2 and np.shape(gains[0]) == (6,):
        kp, kd = (np.asarray(g, dtype=float) for g in gains)
        parse_gains(np.concatenate([kp, kd]))          # the same checks
    else:
        kp, kd = parse_gains(gains)
    if isinstance(noise, tuple) and len(noise) == 2 and np.shape(noise[0]) == (6,):
        sq, sqd = (np.asarray(g, dtype=float) for g in noise)
        parse_noise(np.concatenate([sq, sqd]))
    else:
        sq, sqd = parse_noise(noise)
    t = np.asarray(motion.t, dtype=float)
    if t.size < 2:
        raise InputError("track needs a motion of at least 2 samples")
    plant = model if plant is None else plant
    fast = backend_module("numba")
    wall = _time.perf_counter()

    notes = []
    diff = plant_differences(model, plant)
    geometry = [k for k in diff if k.startswith(("geometry.", "assembly.branches"))]
    if diff:
        shown = "; ".join(f"{k} {_fmt(a)} -> {_fmt(b)}" for k, (a, b) in diff.items())
        notes.append(f"the plant ({plant.params.source}) differs from the model "
                     f"({model.params.source}): {shown}")
    if geometry:
        notes.append("the plant's geometry differs from the model's: it follows the model's "
                     "joint motion, so its pose differs from the desired one by the geometry")

    # reference at the control instants, and the model's joint motion at the samples
    tc = _control_instants(t[0], t[-1], rate, t)
    ref = resample(motion, tc)
    qr, qdr, qddr = (np.ascontiguousarray(a) for a in joint_motion(model, ref))
    qs, _, _ = joint_motion(model, motion, theta_ref=qr[0, 3:6])

    # the integration grid: control instants and samples
    T = np.union1d(tc, t)
    crow = np.searchsorted(T, tc)
    srow = np.searchsorted(T, t)
    M = T.size
    Y = np.zeros((M, 12))
    Y[0, :6], Y[0, 6:] = qr[0], qdr[0]
    poses, qdd = np.zeros((M, 6)), np.zeros((M, 6))
    Q0, dQ = np.zeros((M - 1, 6)), np.zeros((M - 1, 6))
    jump = np.zeros(M - 1, dtype=np.bool_)
    jump[crow[:-1]] = True

    cst_p = _constants(fast, plant.params)
    cst_m = _constants(fast, model.params)
    pose_p, st = fast.forward_kinematics(plant.params, Y[0, :6], motion.pose[0])
    if st:
        raise Pp3rssError(f"the plant ({plant.params.source}) cannot assemble at the start of "
                          f"the motion: its forward kinematics has no pose for the model's "
                          f"joint coordinates at t = {t[0]:.6g} s")
    pose_p = np.array(pose_p)
    pose_m = np.array(motion.pose[0], dtype=float)
    Mw, hw, u = np.empty((6, 6)), np.empty(6), np.empty(6)
    D = None
    if controller == "pd":
        home_q = model.inverse_kinematics(model.home)
        gp = np.array(model.home, dtype=float)
        if fast.joint.mass_bias(cst_m, np.ascontiguousarray(home_q), np.zeros(6), gp, Mw, hw):
            raise Pp3rssError("the model's mass matrix at home cannot be evaluated")  # pragma: no cover
        D = np.ascontiguousarray(1.0 / np.diag(np.linalg.inv(Mw)))
    sat = _Saturation(plant.params, saturate)
    K = tc.size - 1
    rng = np.random.default_rng(seed)
    noisy = bool(np.any(sq > 0) or np.any(sqd > 0))
    U, Uc = np.zeros((K, 6)), np.zeros((K, 6))
    S = np.zeros((K, 6), dtype=bool)
    f, hstate, ev = np.zeros(12), np.zeros(2), np.zeros(13)
    info = np.zeros(4, dtype=np.int64)
    tol = float(plant.singularity_tol)
    integ = fast.integrate
    law_time = 0.0

    # what the run needs to be repeated, in its stats (a run that stops early too)
    settings = {"controller": controller, "rate": float(rate), "kp": kp.tolist(),
                "kd": kd.tolist(), "noise_q": sq.tolist(), "noise_qdot": sqd.tolist(),
                "seed": seed, "delay": float(delay), "saturate": bool(saturate),
                "rtol": float(rtol), "atol": float(atol)}

    def partial(k_row):
        """The result up to grid row k_row (the samples reached)."""
        n = int(np.searchsorted(srow, k_row, side="right"))
        if n < 1:
            return None
        r = _result(plant, motion, t[:n], Y[srow[:n]], poses[srow[:n]], qdd[srow[:n]],
                    qs[:n], tc, U, Uc, S, notes, state_from_joint, task_rates,
                    stats={"wall_time": _time.perf_counter() - wall, "settings": settings})
        r.metrics = metrics(r)
        r.metrics["limits_exceeded"] = limits_exceeded(r, plant)
        return r

    # one untimed call of the law first: the controller's time per step must not include the
    # first call's compilation (or the loading of its compiled code)
    scratch = np.empty(6)
    if controller == "ctc":
        ctc(cst_m, qr[0].copy(), qdr[0].copy(), qr[0], qdr[0], qddr[0], kp, kd, pose_m.copy(),
            scratch, Mw, hw)
    else:
        pd(cst_m, qr[0].copy(), qdr[0].copy(), qr[0], qdr[0], kp, kd, D, pose_m.copy(), scratch,
           Mw, hw)
    for k in range(K):
        r0, r1 = crow[k], crow[k + 1]
        ym = Y[r0].copy() if delay == 0.0 else _interp_state(T, Y, r0, tc[k] - delay)
        if noisy:
            ym[:6] += sq * rng.standard_normal(6)
            ym[6:] += sqd * rng.standard_normal(6)
        qm, qdm = np.ascontiguousarray(ym[:6]), np.ascontiguousarray(ym[6:])
        c0 = _time.perf_counter()
        if controller == "ctc":
            st = ctc(cst_m, qm, qdm, qr[k], qdr[k], qddr[k], kp, kd, pose_m, u, Mw, hw)
        else:
            st = pd(cst_m, qm, qdm, qr[k], qdr[k], kp, kd, D, pose_m, u, Mw, hw)
        law_time += _time.perf_counter() - c0
        if st:
            exc = SingularityError(f"controller at t = {tc[k]:.6g} s: the model's forward "
                                   "kinematics has no pose for the measured joint coordinates")
            exc.result = partial(r0)
            raise exc
        Uc[k] = u
        if sat.active:
            lo, hi = sat.bounds(Y[r0, 6:], qdd[r0])
            ua = np.clip(u, lo, hi)
            S[k] = ua != u
        else:
            ua = u
        U[k] = ua
        Q0[r0:r1] = ua
        code = integ.rk45(cst_p, T, Q0, dQ, jump, r0, r1, Y, f, hstate, float(rtol),
                          float(atol), tol, pose_p, ev, info, poses, qdd)
        if code != integ.OK:
            row = int(info[1])
            what = {integ.EVENT: f"reached a configuration within {tol:g} of a singularity at "
                                 f"t = {ev[0]:.6g} s",
                    integ.FAIL_FK: "left its workspace (forward kinematics has no solution)",
                    integ.FAIL_SINGULAR: "reached a singular mass matrix"}.get(
                code, "could not be integrated (step size too small)")
            exc = SingularityError(f"the plant {what} (between t = {T[row]:.6g} s and "
                                   f"{T[row + 1]:.6g} s)")
            exc.result = partial(row)
            raise exc
        if progress is not None and k % 500 == 0:
            progress((k + 1) / K)
    stats = {"wall_time": _time.perf_counter() - wall, "control_steps": K,
             "controller_time": law_time, "controller_time_per_step": law_time / max(K, 1),
             "plant_steps": int(info[2]), "plant_rhs_evaluations": int(info[3]),
             "settings": settings}
    res = _result(plant, motion, t, Y[srow], poses[srow], qdd[srow], qs, tc, U, Uc, S, notes,
                  state_from_joint, task_rates, stats)
    res.metrics = metrics(res)
    res.metrics["limits_exceeded"] = limits_exceeded(res, plant)
    return res


def _fmt(v):
    if v is None:
        return "(none)"
    a = np.asarray(v, dtype=float)
    return f"{float(a):.6g}" if a.ndim == 0 else str(np.round(a, 6).tolist())


def _result(plant, motion, t, y, pose, qdd, qs, tc, U, Uc, S, notes, state_from_joint,
            task_rates, stats):
    q, qd = y[:, :6], y[:, 6:]
    s = state_from_joint(plant.params, pose, qd, qdd, q=q)
    pd_, pdd_ = task_rates(s)
    n = t.size
    kmax = int(np.searchsorted(tc, t[-1], side="left"))
    sim = Motion(t, pose, pd_, pdd_, name="tracked")
    desired = Motion(motion.t[:n], motion.pose[:n], motion.pose_dot[:n], motion.pose_ddot[:n],
                     name=motion.name, source=motion.source)
    return TrackResult(t, q, qd, sim, desired, qs[:n], tc[:kmax + 1], U[:kmax], Uc[:kmax],
                       S[:kmax], notes=list(notes), stats=stats, qddot=np.array(qdd))


# --- one control period at a time ---------------------------------------------------------------

class ClosedLoop:
    """The closed loop of :func:`track` one control period at a time, for a loop that gets its
    reference live (``pp3rss serve --plant``): the same controller (:mod:`pp3rss.control.laws`,
    the model's M and h, the PD's decoupled inertias at home), saturation (:class:`_Saturation`)
    and plant integration (the compiled RK45 with the drives' reflected rotor inertia), without
    measurement noise or delay.

    :meth:`control` at time t_k: the force u_k from the plant's state and the reference
    (q_r, q_r-dot, q_r-ddot), saturated; :meth:`advance` to t_k+1: the plant under u_k held
    (zero-order hold).  The plant starts at q0, qd0 (default the model's home at rest) at t0.
    Repeating ``control(r(t_k)); advance(t_k+1)`` on track's control instants is track's run
    (tests/test_control.py).  A plant that reaches a singularity or leaves its workspace raises
    :class:`SingularityError`.
    """

    def __init__(self, model, plant=None, controller="ctc", gains=None, saturate=True,
                 rtol=1e-9, atol=1e-12, t0=0.0, q0=None, qd0=None):
        from ..robot import backend_module
        if controller not in CONTROLLERS:
            raise InputError(f"unknown controller {controller!r} (expected one of "
                             f"{', '.join(CONTROLLERS)})")
        if isinstance(gains, tuple) and len(gains) == 2 and np.shape(gains[0]) == (6,):
            self.kp, self.kd = (np.asarray(g, dtype=float) for g in gains)
            parse_gains(np.concatenate([self.kp, self.kd]))
        else:
            self.kp, self.kd = parse_gains(gains)
        from .laws import ctc, pd
        self.model = model
        self.plant = model if plant is None else plant
        self.controller = controller
        self._law = ctc if controller == "ctc" else pd
        fast = backend_module("numba")
        self._integ = fast.integrate
        self._cst_p = _constants(fast, self.plant.params)
        self._cst_m = _constants(fast, model.params)
        self.rtol, self.atol = float(rtol), float(atol)
        self._tol = float(self.plant.singularity_tol)
        home = np.array(model.home, dtype=float)
        q0 = model.inverse_kinematics(home) if q0 is None else np.asarray(q0, dtype=float)
        qd0 = np.zeros(6) if qd0 is None else np.asarray(qd0, dtype=float)
        pose, st = fast.forward_kinematics(self.plant.params, np.ascontiguousarray(q0), home)
        if st:
            raise Pp3rssError(f"the plant ({self.plant.params.source}) cannot assemble at the "
                              f"start: its forward kinematics has no pose for the joint "
                              f"coordinates {np.round(q0, 6).tolist()}")
        self._pose_p = np.array(pose)
        self._pose_m = np.array(pose)
        self._Mw, self._hw, self._u = np.empty((6, 6)), np.empty(6), np.empty(6)
        self._D = None
        if controller == "pd":
            home_q = model.inverse_kinematics(model.home)
            if fast.joint.mass_bias(self._cst_m, np.ascontiguousarray(home_q), np.zeros(6),
                                    home.copy(), self._Mw, self._hw):
                raise Pp3rssError("the model's mass matrix at home cannot be evaluated")  # pragma: no cover
            self._D = np.ascontiguousarray(1.0 / np.diag(np.linalg.inv(self._Mw)))
        self.sat = _Saturation(self.plant.params, saturate)
        self.t = float(t0)
        self.y = np.zeros((2, 12))
        self.y[0, :6], self.y[0, 6:] = q0, qd0
        self.qdd = np.zeros(6)            # the plant's q-ddot at t under the force held before
        self.u = np.zeros(6)              # the force held from t (after control)
        self.u_command = np.zeros(6)
        self.saturated = np.zeros(6, dtype=bool)
        self._T = np.zeros(2)
        self._Q0, self._dQ = np.zeros((1, 6)), np.zeros((1, 6))
        self._jump = np.ones(1, dtype=np.bool_)
        self._f, self._h, self._ev = np.zeros(12), np.zeros(2), np.zeros(13)
        self._info = np.zeros(4, dtype=np.int64)
        self._poses, self._qdd2 = np.zeros((2, 6)), np.zeros((2, 6))
        # one call of the law first (its compiled code loaded), on a scratch output
        u0, self._u = self._u, np.empty(6)
        self.control(self.y[0, :6].copy(), self.y[0, 6:].copy(), np.zeros(6))
        self._u, self.u, self.saturated = u0, np.zeros(6), np.zeros(6, dtype=bool)

    @property
    def q(self):
        """The plant's joint coordinates at :attr:`t` (6,) [m, rad]."""
        return self.y[0, :6]

    @property
    def qdot(self):
        return self.y[0, 6:]

    @property
    def pose(self):
        """The plant's pose at :attr:`t` (forward kinematics) (6,)."""
        return self._pose_p

    def control(self, qr, qdr, qddr):
        """u (6,) [N, N m] at :attr:`t` for the reference (q_r, q_r-dot, q_r-ddot) (6,) each,
        saturated at the plant's bounds (:attr:`saturated`: which were clipped)."""
        qm = np.ascontiguousarray(self.y[0, :6])
        qdm = np.ascontiguousarray(self.y[0, 6:])
        qr, qdr, qddr = (np.ascontiguousarray(x, dtype=float) for x in (qr, qdr, qddr))
        u = self._u
        if self.controller == "ctc":
            st = self._law(self._cst_m, qm, qdm, qr, qdr, qddr, self.kp, self.kd, self._pose_m,
                           u, self._Mw, self._hw)
        else:
            st = self._law(self._cst_m, qm, qdm, qr, qdr, self.kp, self.kd, self._D,
                           self._pose_m, u, self._Mw, self._hw)
        if st:
            raise SingularityError(f"controller at t = {self.t:.6g} s: the model's forward "
                                   "kinematics has no pose for the measured joint coordinates")
        self.u_command = u.copy()
        if self.sat.active:
            lo, hi = self.sat.bounds(self.y[0, 6:], self.qdd)
            ua = np.clip(u, lo, hi)
            self.saturated = ua != u
        else:
            ua = u.copy()
            self.saturated = np.zeros(6, dtype=bool)
        self.u = ua
        return ua

    def advance(self, t1):
        """Integrate the plant to time t1 > :attr:`t` under the force :attr:`u` held."""
        integ = self._integ
        self._T[0], self._T[1] = self.t, float(t1)
        self._Q0[0] = self.u
        code = integ.rk45(self._cst_p, self._T, self._Q0, self._dQ, self._jump, 0, 1, self.y,
                          self._f, self._h, self.rtol, self.atol, self._tol, self._pose_p,
                          self._ev, self._info, self._poses, self._qdd2)
        if code != integ.OK:
            what = {integ.EVENT: f"reached a configuration within {self._tol:g} of a "
                                 f"singularity at t = {self._ev[0]:.6g} s",
                    integ.FAIL_FK: "left its workspace (forward kinematics has no solution)",
                    integ.FAIL_SINGULAR: "reached a singular mass matrix"}.get(
                code, "could not be integrated (step size too small)")
            raise SingularityError(f"the plant {what} (between t = {self.t:.6g} s and "
                                   f"{float(t1):.6g} s)")
        self.y[0] = self.y[1]
        self.qdd = self._qdd2[1].copy()
        self.t = float(t1)
