"""Can this rig do this motion?  ``pp3rss check``: every violated limit of a motion, once.

robot-model.md ("Limits"): a motion is **feasible** when every sample is admissible
(:func:`pp3rss.admissibility.evaluate`: reach, singularity, stroke, cones, clearances) and every
rate, acceleration, force, RMS and power limit holds:

    speed   |q-dot_j|            accel   |q-ddot_j|            force / torque   |Q_j|
    power   |Q_j q-dot_j|        force_rms / torque_rms   sqrt(int Q_j^2 dt / T)

(q-dot, q-ddot from eqs. 9-13, Q from the Gibbs-Appell inverse dynamics, eq. 16, gravity
included; RMS by the trapezoidal rule in time over the whole motion.)  A robot whose drives give
a torque-speed envelope (:mod:`pp3rss.drives`) is also checked on its motors:

    motor_peak        |tau_m| <= T_peak(|w_m|) at every sample, and |w_m| <= the curve's last
                      speed (no torque beyond it)
    motor_continuous  RMS tau_m <= T_cont(mean |w_m|) over the motion (the thermal point)

with w_m and tau_m of :func:`pp3rss.drives.motor_speed` / :func:`~pp3rss.drives.motor_torque`
(items q_x .. theta3; the theta drive's curves apply to each rotary axis).  For them
``worst_value`` is |tau_m| (RMS tau_m) [N m] and ``limit_value`` the curve's torque at that
sample's |w_m| (at the mean |w_m|), 0 beyond the last speed; the worst sample of motor_peak is
the one of smallest :func:`pp3rss.drives.peak_margin`, and that margin is what :func:`margins`
gives.

Unreachable samples and samples within the singularity tolerance do not abort the check: they
are violations (``reach``, ``singularity``) like any other, and the rest of the motion is still
checked.  The actuator limits are evaluated on the samples where the actuator motion is defined
(every leg reachable, no singularity within tolerance; a sample violating only a stroke, cone or
clearance still has its forces checked).  At a sample where a leg cannot close, the pose has no
configuration: only ``reach``, ``stroke`` and ``cone_M`` (which need none) are reported there,
not the singularities, cones and clearances of the nearest configuration that
:func:`~pp3rss.admissibility.evaluate` computes to keep its margins finite.  Where some samples
are undefined, the RMS integrates
over the intervals whose two ends are defined, divided by their total duration.

A motion whose first sample moves (|pose rate| > :data:`REST_TOL`) is checked as given, with a
:class:`NotAtRestWarning` naming the DOFs and their rates (:func:`rest_warnings`).

Each violation names ``limit`` and ``item`` (robot-model.md), ``first_t`` / ``first_sample``
(the first sample beyond the limit, 0-based row of the motion file), ``worst_t``,
``worst_value`` (the measured quantity at its worst sample) and ``limit_value`` (what it is
compared with).  For RMS limits ``first_t``, ``first_sample`` and ``worst_t`` are None (one value
for the whole motion).  For admissibility constraints the measured quantity is the one of
:class:`pp3rss.admissibility.Admissibility` (``value``): an angle [rad] for cones, a distance
[m] for clearances, the coordinate [m] for strokes (``limit_value`` the end crossed), |measure|
for singularities (``limit_value`` the tolerance) and the reach margin sqrt(E1^2 + E2^2) - |E3|
[m^2] (``limit_value`` 0).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from ..admissibility import evaluate
from ..backend import backend_module
from ..errors import Pp3rssWarning
from ..kinematics import state_from_task
from ..names import ACTUATORS
from ..pieces import ahead
from ..trapezoid import Trapezoid

#: constraints defined only where every leg closes (a pose with an unreachable leg has no
#: configuration: there only reach, stroke and cone_M, which need none, are reported)
NEED_CONFIGURATION = ("singularity", "cone_A", "cone_B", "clearance")

#: the per-sample actuator limits, by their column in the compiled reduction
_KIND = {"speed": 0, "accel": 1, "force": 2, "torque": 2, "power": 3}

UNITS = {"reach": "m^2", "singularity": "1", "stroke": "m", "cone_A": "rad", "cone_B": "rad",
         "cone_M": "rad", "clearance": "m", "power": "W", "motor_peak": "N m",
         "motor_continuous": "N m", "motor_speed": "rad/s"}


def _unit(limit, item):
    if limit in UNITS:
        return UNITS[limit]
    rot = item.startswith("theta")
    return {"speed": ("m/s", "rad/s"), "accel": ("m/s^2", "rad/s^2"), "force": ("N", "N"),
            "force_rms": ("N", "N"), "torque": ("N m", "N m"),
            "torque_rms": ("N m", "N m")}[limit][rot]


class NotAtRestWarning(Pp3rssWarning):
    """A motion starts (or ends) moving: a rig starts and ends at rest, so its first (last)
    sample's rate would be a jump in speed."""


#: the pose rate [m/s, rad/s] above which a motion's end sample is not at rest
REST_TOL = 1e-6


def rest_warnings(motion, at="start", tol=REST_TOL):
    """The :class:`NotAtRestWarning` (a list, empty or of one) of a motion whose first
    (``at="start"``) or last (``at="end"``) sample moves: every DOF whose |pose rate| > tol
    [m/s for x, y, z; rad/s for the Euler-angle rates] is named with its rate.  ``motion``: a
    :class:`~pp3rss.trajectory.Motion` (or the piece holding that sample); the caller warns
    them (``warnings.warn(w)``)."""
    if at not in ("start", "end"):
        raise ValueError(f"at must be 'start' or 'end', got {at!r}")
    if np.asarray(motion.t).size == 0:
        return []
    k = 0 if at == "start" else -1
    rate = np.asarray(motion.pose_dot[k], dtype=float)
    moving = [j for j in range(6) if abs(rate[j]) > tol]
    if not moving:
        return []
    from ..motions import DOF_NAMES
    what = ", ".join(f"{DOF_NAMES[j]} {rate[j]:.6g} {'m/s' if j < 3 else 'rad/s'}"
                     for j in moving)
    name = motion.source or motion.name or "the motion"
    verb = "starts" if at == "start" else "ends"
    return [NotAtRestWarning(
        f"{name} {verb} away from rest: at t = {float(motion.t[k]):.6g} s its rate is {what} "
        f"(a rig {verb} at rest: this is a jump in speed)")]


@dataclass
class Violation:
    """One violated limit (module doc for the fields); times [s], values in SI."""

    limit: str
    item: str
    first_t: float | None
    first_sample: int | None
    worst_t: float | None
    worst_value: float
    limit_value: float

    @property
    def unit(self):
        return _unit(self.limit, self.item)

    def to_dict(self):
        return {"limit": self.limit, "item": self.item, "first_t": self.first_t,
                "first_sample": self.first_sample, "worst_t": self.worst_t,
                "worst_value": self.worst_value, "limit_value": self.limit_value}


@dataclass
class Usage:
    """How much of one limit a motion uses: ``used`` the largest fraction of the limit over the
    motion (1 on the limit, > 1 beyond it; :class:`CheckResult` gives each limit's fraction),
    where: ``t`` [s] the time of that sample (None for a limit on the whole motion: RMS),
    ``value`` the measured quantity there and ``bound`` what it is compared with (the fields of
    :class:`Violation`'s ``worst_value`` and ``limit_value``, in the unit :attr:`unit`).
    Rows of other limits (joint loads) use the same fields and are appended with
    :meth:`CheckResult.add_usage`."""

    limit: str
    item: str
    used: float
    t: float | None
    value: float
    bound: float
    unit_: str | None = None        # the unit where :data:`UNITS` does not know the limit

    @property
    def unit(self):
        return self.unit_ if self.unit_ is not None else _unit(self.limit, self.item)

    def to_dict(self):
        """{"limit", "item", "used", "t", "value", "bound", "unit"}; a non-finite number (an
        RMS limit of 0, a singularity measure of exactly 0) is null."""
        def num(x):
            return None if x is None or not np.isfinite(x) else float(x)
        return {"limit": self.limit, "item": self.item, "used": num(self.used),
                "t": num(self.t), "value": num(self.value), "bound": num(self.bound),
                "unit": self.unit}


@dataclass
class CheckResult:
    """feasible : bool; violations : list of :class:`Violation` (ordered by first sample, RMS
    limits last); samples : number of samples; duration [s]; checked : the (limit, item)
    pairs that were checked; undefined : samples without actuator motion (unreachable or
    singular); usage : {(limit, item): the largest fraction of the limit used over the motion}
    (1 on the limit, above 1 beyond it): |value| / limit for actuator limits and RMS; for the
    admissibility constraints 1 - margin / scale with the predicate's normalisation (the
    distance from the stroke's centre over half the stroke, angle / cone, 1 - reach margin /
    (2 a b)), except clearance: the required distance / the distance, and singularity:
    tol / |measure|; motor_peak 1 - :func:`pp3rss.drives.peak_margin` and, a usage of no
    violation of its own, motor_speed |w_m| / the peak curve's last speed); usage_rows : the
    same with where each is used most (:class:`Usage`, in the order of ``checked``, then the
    rows of :meth:`add_usage`)."""

    feasible: bool
    violations: list
    samples: int = 0
    duration: float = 0.0
    checked: list = field(default_factory=list)
    undefined: int = 0
    motion: str = ""
    robot: str = ""
    usage: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    usage_rows: list = field(default_factory=list)

    def to_dict(self):
        """The JSON form: {"feasible": bool, "violations": [...], "usage": [...]} (usage:
        :meth:`Usage.to_dict` of :attr:`usage_rows`)."""
        return {"feasible": self.feasible, "violations": [v.to_dict() for v in self.violations],
                "usage": [u.to_dict() for u in self.usage_rows]}

    def add_usage(self, rows):
        """Append :class:`Usage` rows of further limits (e.g. joint load ratings) to
        :attr:`usage_rows` and :attr:`usage`; the verdict is the caller's (a violated one
        comes with its :class:`Violation`)."""
        for r in rows:
            self.usage_rows.append(r)
            self.usage[(r.limit, r.item)] = r.used

    USAGE_HEADER = ["limit", "item", "used", "t [s]", "value", "bound", "unit"]

    def usage_table(self):
        """The limit usage as text: one row per limit and item, most used first."""
        if not self.usage_rows:
            return "limit usage: no limit checked"

        def f(x):
            return "-" if x is None else f"{x:.6g}"
        order = sorted(self.usage_rows, key=lambda r: -r.used if np.isfinite(r.used)
                       else -np.inf)
        rows = [self.USAGE_HEADER] + [[r.limit, r.item, f(r.used), f(r.t), f(r.value),
                                       f(r.bound), r.unit] for r in order]
        w = [max(len(r[k]) for r in rows) for k in range(len(self.USAGE_HEADER))]
        lines = ["limit usage (the largest fraction of each limit used, 1 = at the limit, "
                 "> 1 beyond it; where: t, value, bound):"]
        for i, r in enumerate(rows):
            lines.append("  ".join(c.ljust(w[k]) if k < 2 or k == 6 else c.rjust(w[k])
                                   for k, c in enumerate(r)).rstrip())
            if i == 0:
                lines.append("-" * len(lines[-1]))
        return "\n".join(lines)

    HEADER = ["limit", "item", "first_t [s]", "first_sample", "worst_t [s]", "worst_value",
              "limit_value", "unit"]

    def rows(self):
        def f(x, fmt="{:.6g}"):
            return "-" if x is None else fmt.format(x)
        return [[v.limit, v.item, f(v.first_t), f(v.first_sample, "{}"), f(v.worst_t),
                 f(v.worst_value), f(v.limit_value), v.unit] for v in self.violations]

    def table(self):
        """A readable summary and table of the violations."""
        head = (f"motion {self.motion or '?'} ({self.samples} samples, {self.duration:.6g} s), "
                f"robot {self.robot}: ")
        if self.feasible:
            return head + (f"FEASIBLE ({len(self.checked)} limits checked, none violated)")
        nv = len(self.violations)
        lines = [head + f"INFEASIBLE ({nv} limit{'s' if nv > 1 else ''} violated)"]
        rows = [self.HEADER] + self.rows()
        w = [max(len(r[k]) for r in rows) for k in range(len(self.HEADER))]
        for i, r in enumerate(rows):
            lines.append("  ".join(c.ljust(w[k]) if k < 2 or k == 7 else c.rjust(w[k])
                                   for k, c in enumerate(r)).rstrip())
            if i == 0:
                lines.append("-" * len(lines[-1]))
        if self.undefined:
            lines.append(f"{self.undefined} samples are unreachable or singular: their "
                         "actuator motion and forces are undefined and were not checked")
        return "\n".join(lines)


@dataclass
class _MotionLimits:
    """Everything a motion's limits are checked on (see :func:`evaluate_motion`)."""

    t: np.ndarray
    ev: object                  # Admissibility of the poses
    closed: np.ndarray          # (N,) every leg closes
    ok: np.ndarray              # (N,) actuator motion defined (closed, no singularity)
    qd: np.ndarray              # (N, 6) q-dot, NaN where undefined
    qdd: np.ndarray             # (N, 6) q-ddot, NaN where undefined
    Q: np.ndarray               # (N, 6) NaN where undefined
    limit_keys: list            # the (limit, item) of the actuator limits the robot gives
    limits: np.ndarray          # (6, 4) their values (:func:`_actuator_limits`)
    curves: dict = field(default_factory=dict)  # ("motor_peak", item) -> (margin (N,), |tau_m|
    #                             (N,), curve torque (N,)), NaN where undefined
    w: np.ndarray = None        # (N, k) motor speeds w_m of the k driven actuators, or None
    tau: np.ndarray = None      # (N, k) motor torques tau_m, or None

    @property
    def series(self):
        """(limit, item) -> (value (N,) NaN where undefined, limit value) of every actuator
        limit: |q-dot_j|, |q-ddot_j|, |Q_j|, |Q_j q-dot_j| (computed when asked: the compiled
        reduction of :class:`CheckAccumulator` needs only qd, qdd, Q)."""
        out = {}
        for limit, act in self.limit_keys:
            j, s = ACTUATORS.index(act), _KIND[limit]
            v = (self.qd[:, j], self.qdd[:, j], self.Q[:, j], self.Q[:, j] * self.qd[:, j])[s]
            out[(limit, act)] = (np.abs(v), float(self.limits[j, s]))
        return out


def _actuator_limits(p):
    """The actuator limits of robot ``p``: ([(limit, item), ...] in actuator order, speed,
    accel, force or torque, power; (6, 4) their values, NaN where not given)."""
    keys, table = [], np.full((6, 4), np.nan)
    for j, act in enumerate(ACTUATORS):
        rec = p.limits.actuator(j)
        if rec is None:
            continue
        for name in ("speed", "accel", "force" if j < 3 else "torque", "power"):
            if rec[name] is not None:
                keys.append((name, act))
                table[j, _KIND[name]] = float(rec[name])
    return keys, table


class GivenForces:
    """Actuator forces given at sample times (an actuator file's t and F_x .. tau3, e.g. those
    ``pp3rss track`` applied) to check instead of the model's inverse dynamics: t (N,) [s]
    strictly increasing, Q (N, 6) [N, N m]; ``source`` names them in errors.  :meth:`at` gives
    the rows of the times of a motion piece, each of which must be one of t exactly (the files
    are written at the same sample times)."""

    def __init__(self, t, Q, source="the forces"):
        self.t = np.asarray(t, dtype=float)
        self.Q = np.asarray(Q, dtype=float)
        self.source = source
        if self.Q.shape != (self.t.size, 6):
            raise ValueError(f"forces must have shape ({self.t.size}, 6), got {self.Q.shape}")

    def at(self, t):
        """Q (n, 6) at the times t (n,); :class:`~pp3rss.errors.DataFileError` naming the
        first time that is not a row of the forces."""
        from ..errors import DataFileError
        t = np.asarray(t, dtype=float)
        if self.t.size == 0:
            i, bad = np.zeros(t.shape, int), np.ones(t.shape, bool)
        else:
            i = np.clip(np.searchsorted(self.t, t), 0, self.t.size - 1)
            bad = self.t[i] != t
        if np.any(bad):
            k = int(np.argmax(bad))
            raise DataFileError(f"{self.source}: no row at t = {float(t[k])!r} s, a sample time "
                                "of the motion (the forces must be given at the motion's "
                                "sample times)")
        return self.Q[i]


def usage_kinds(p):
    """The limit kinds (``limit`` names) whose usage :func:`check` reports for robot ``p``, in
    the order of its usage rows' first appearance: the admissibility columns (reach,
    singularity, stroke, cones, clearance), the per-sample actuator limits, the motors'
    motor_peak and motor_speed, the RMS limits and motor_continuous (present when the robot
    file gives at least one limit of the kind)."""
    from ..drives import driven
    from ..names import constraint_names
    kinds = []

    def add(k):
        if k not in kinds:
            kinds.append(k)
    for limit, _ in constraint_names(p):
        add(limit)
    for limit, _ in _actuator_limits(p)[0]:
        add(limit)
    drives = [p.drives.actuator(j) for j in driven(p)]
    if any(d.peak_torque_curve is not None for d in drives):
        add("motor_peak")
        add("motor_speed")
    for j in range(6):
        rec = p.limits.actuator(j)
        name = ("force" if j < 3 else "torque") + "_rms"
        if rec is not None and rec[name] is not None:
            add(name)
    if any(d.continuous_torque_curve is not None for d in drives):
        add("motor_continuous")
    return kinds


def evaluate_motion(robot, motion, forces=None, actuators=None) -> _MotionLimits:
    """The admissibility of every sample, the actuator motion and forces where defined, the
    per-sample series of every actuator limit the robot gives (speed, accel, force/torque,
    power) and the motors' speeds, torques and peak curves.  The RMS limits need the whole
    motion: :class:`CheckAccumulator` integrates them over the pieces.  ``motion`` is a
    :class:`~pp3rss.trajectory.Motion` (a piece); the record returned is what
    :meth:`CheckAccumulator.update` takes (:func:`check` calls both; a caller may call this on
    two samples to load the kernels first, as :func:`pp3rss.pipeline.check_file` does).
    ``forces``: a :class:`GivenForces`, whose Q replaces the inverse dynamics' where the
    actuator motion is defined (q-dot and q-ddot stay the motion's).  ``actuators``: (q-dot,
    q-ddot, Q) (N, 6) of every sample of ``motion``, from the compiled kernel with no sample
    flagged (as :func:`pp3rss.fast.joint_motion` gives them, e.g. for the sizing of the same
    motion), taken where the actuator motion is defined instead of computing them again (the
    kernel computes each sample alone: the same numbers)."""
    p = robot.params
    t = np.asarray(motion.t, dtype=float)
    pose = np.asarray(motion.pose, dtype=float)
    n = t.size
    ev = evaluate(p, pose, tol=robot.singularity_tol)
    closed = ev.reachable.all(axis=-1)          # the pose has a configuration (every leg closes)
    sing = [k for k, (lim, _) in enumerate(ev.names) if lim == "singularity"]
    ok = closed & np.all(ev.margin[:, sing] >= 0.0, axis=-1)
    if actuators is not None:
        qd, qdd, Q = actuators
        if not ok.all():
            qd, qdd, Q = (np.where(ok[:, None], a, np.nan) for a in (qd, qdd, Q))
    elif ok.all():                  # the common case: no copies
        qd, qdd, Q = _actuator_motion(robot, pose, motion.pose_dot, motion.pose_ddot, ev.q)
    else:
        nan = np.full((n, 6), np.nan)
        qd, qdd, Q = nan.copy(), nan.copy(), nan.copy()
        if np.any(ok):
            qd[ok], qdd[ok], Q[ok] = _actuator_motion(robot, pose[ok], motion.pose_dot[ok],
                                                      motion.pose_ddot[ok], ev.q[ok])
    if forces is not None:
        Q = np.where(ok[:, None], forces.at(t), np.nan)
    keys, table = _actuator_limits(p)
    curves, w, tau = _motor_limits(p, qd, qdd, Q)
    return _MotionLimits(t, ev, closed, ok, qd, qdd, Q, keys, table, curves, w, tau)


def _actuator_motion(robot, pose, pose_dot, pose_ddot, q):
    """(q-dot, q-ddot, Q) (n, 6) at samples where the actuator motion is defined (every leg
    closes, no singularity within tolerance): the compiled kernel (one pass, as
    :func:`pp3rss.fast.evaluate`) where numba imports and q is the robot's working mode, else
    (or for a flagged sample, e.g. an overflow) the numpy reference, which names the error."""
    fast = backend_module(robot.backend)
    if fast is not None and pose.ndim == 2:
        r = fast.evaluate(robot.params, pose, pose_dot, pose_ddot, tol=robot.singularity_tol,
                          check=False)
        if not np.any(r["status"]):
            return r["qdot"], r["qddot"], r["Q"]
    s = state_from_task(robot.params, pose, pose_dot, pose_ddot, q=q)
    return s.qd, s.qdd, robot.inverse_dynamics(pose, pose_dot, pose_ddot, check=False)


def _motor_limits(p, qd, qdd, Q):
    """The motors of the driven actuators (module doc): (curves, w, tau) with curves the
    per-sample (margin, |tau_m|, curve torque) of motor_peak by (limit, item), w and tau the
    motor speeds and torques (N, k) (None without drives)."""
    from ..drives import available_torque, driven, motor_speed, motor_torque, peak_margin
    curves = {}
    idx = driven(p)
    if not idx:
        return curves, None, None
    with np.errstate(invalid="ignore"):
        w = motor_speed(p, qd)
        tau = motor_torque(p, qd, qdd, Q)
    for k, j in enumerate(idx):
        rec, act = p.drives.actuator(j), ACTUATORS[j]
        if rec.peak_torque_curve is not None:
            c = rec.peak_torque_curve
            with np.errstate(invalid="ignore"):
                curves[("motor_peak", act)] = (peak_margin(c, w[:, k], tau[:, k]),
                                               np.abs(tau[:, k]), available_torque(c, w[:, k]))
    return curves, w, tau


def margins(robot, motion):
    """Per-sample dimensionless margins of every limit along a motion, {(limit, item): (N,)}:
    the admissibility constraints normalised as :attr:`Admissibility.normalised` (margin /
    scale: 1 - angle / cone for cones, distance to the nearer stroke end over half the
    stroke, ...), the actuator limits as 1 - |value| / limit; > 0 inside, 0 at the limit,
    NaN where the quantity is undefined (no configuration).  RMS limits are one number per
    motion and are not in it (see :func:`check`)."""
    m = evaluate_motion(robot, motion)
    out = {}
    norm = m.ev.normalised
    for k, (limit, item) in enumerate(m.ev.names):
        col = norm[:, k]
        if limit in NEED_CONFIGURATION:
            col = np.where(m.closed, col, np.nan)
        out[(limit, item)] = col
    for key, (value, lim) in m.series.items():
        out[key] = 1.0 - value / lim
    for key, (margin, _, _) in m.curves.items():
        out[key] = margin
    return out


class _Extreme:
    """The first sample beyond a limit and the worst sample of one per-sample quantity, over
    consecutive pieces: ``first`` (t, sample) and ``worst`` (key, t, value, limit value), the
    smallest key (strictly: the first such sample), with the largest used fraction."""

    def __init__(self):
        self.first, self.worst, self.used = None, None, None

    def bad(self, t, bad, offset):
        if self.first is None and np.any(bad):
            j = int(np.argmax(bad))
            self.first = (float(t[j]), offset + j)

    def candidate(self, key, t, value, limit):
        if self.worst is None or key < self.worst[0]:
            self.worst = (key, t, value, limit)

    def use(self, used):
        self.used = used if self.used is None else max(self.used, used)


#: |pose_dot| [m/s, rad/s] and |pose_ddot| [m/s^2, rad/s^2] above which a motion's last sample
#: is not at rest
END_REST_TOL = (1e-6, 1e-6)


def end_rest_warning(t, pose_dot, pose_ddot, tol=END_REST_TOL):
    """A warning (str) when a motion's last sample, at time t [s] with rates pose_dot and
    pose_ddot (6,), is not at rest (a rig cannot play it as it is: it would have to stop
    abruptly), naming the largest rate; None when it ends at rest."""
    from ..io import POSE_COLUMNS
    v, a = np.abs(np.asarray(pose_dot, float)), np.abs(np.asarray(pose_ddot, float))
    if v.max() <= tol[0] and a.max() <= tol[1]:
        return None
    j, k = int(np.argmax(v)), int(np.argmax(a))
    return (f"the motion ends away from rest at t = {t:.6g} s (largest rate "
            f"{POSE_COLUMNS[j]}_dot = {v[j]:.3g}, acceleration {POSE_COLUMNS[k]}_ddot = "
            f"{a[k]:.3g}): a rig playing it would have to stop abruptly")


class CheckAccumulator:
    """The feasibility of a motion fed in consecutive pieces (:meth:`update`, each a
    :class:`~pp3rss.trajectory.Motion` piece in time order), read by :meth:`result`: the same
    :class:`CheckResult` as :func:`check` of the whole motion (RMS and the motors' thermal
    point integrated across the pieces), in the memory of one piece."""

    def __init__(self, robot):
        self.robot, self.p = robot, robot.params
        self.n, self.t0, self.t1, self.defined, self.name = 0, None, None, 0, ""
        self.names, self.adm, self.series, self.curves = None, {}, {}, {}
        self.speeds = {}                      # ("motor_speed", item) -> _Extreme
        self.rms = Trapezoid(6)
        self.first_sample = None              # (|Q| (6,), ok) of sample 0 (a 1-sample motion)
        from ..drives import driven
        self.driven = driven(self.p)
        self.motor_w, self.motor_tau = Trapezoid(len(self.driven)), Trapezoid(len(self.driven))
        self.any_ok = False
        self._need = self._ratio = None

    def update(self, motion, evaluated=None):
        """Add the next piece (its samples follow the previous piece's); ``evaluated``: a
        callable giving its :func:`evaluate_motion` (computed ahead, see :func:`check`)."""
        from ..errors import Pp3rssError, relocated
        try:
            m = evaluated() if evaluated is not None else evaluate_motion(self.robot, motion)
        except Pp3rssError as exc:
            raise relocated(exc, self.n) from None
        t, ev, off = m.t, m.ev, self.n
        if t.size == 0:
            return
        self.end = (float(t[-1]), motion.pose_dot[-1], motion.pose_ddot[-1])
        if self.names is None:
            self.names, self.scale = list(ev.names), ev.scale
            self.name = motion.source or motion.name
            self.first_sample = (np.abs(m.Q[0]), bool(m.ok[0]))
            for w in rest_warnings(motion, "start"):
                warnings.warn(w, stacklevel=2)
        self.t0 = float(t[0]) if self.t0 is None else self.t0
        self.t1 = float(t[-1])
        self.n += t.size
        self.defined += int(m.ok.sum())
        self.any_ok |= bool(np.any(m.ok))
        self._admissibility(t, m, off)
        self._series(t, m, off)
        for key, (margin, value, lim) in m.curves.items():
            e = self.curves.setdefault(key, _Extreme())
            with np.errstate(invalid="ignore"):
                e.bad(t, margin < 0.0, off)
            if np.any(np.isfinite(margin)):
                j = int(np.nanargmin(margin))
                e.candidate(margin[j], float(t[j]), float(value[j]), float(lim[j]))
                e.use(float(1.0 - margin[j]))
        self.rms.add(t, m.Q ** 2, m.ok)
        if self.driven:
            self.motor_w.add(t, np.abs(m.w), m.ok)
            self.motor_tau.add(t, m.tau ** 2, m.ok)
            if self.n == t.size:
                self.first_motor = (np.abs(m.w[0]), np.abs(m.tau[0]))
            self._motor_speed(t, m)

    def _motor_speed(self, t, m):
        """The largest |w_m| of every motor with a peak curve, as a usage of the curve's last
        speed (beyond it the curve gives no torque: a motor_peak violation)."""
        if not np.any(m.ok):
            return
        for k, j in enumerate(self.driven):
            curve = self.p.drives.actuator(j).peak_torque_curve
            if curve is None:
                continue
            w = np.where(m.ok, np.abs(m.w[:, k]), -np.inf)
            i = int(np.argmax(w))
            v, last = float(w[i]), float(curve[-1, 0])
            e = self.speeds.setdefault(("motor_speed", ACTUATORS[j]), _Extreme())
            e.candidate(-v, float(t[i]), v, last)
            e.use(v / last if last > 0 else (np.inf if v > 0 else 0.0))

    def _admissibility(self, t, m, off):
        """First violating and worst sample and the used fraction of every admissibility
        column of a piece (the module doc gives what each means): the compiled reduction
        (:func:`pp3rss.fast.reduce.column_extremes`) or its numpy reference."""
        ev = m.ev
        if self._need is None:
            self._need = np.array([lim in NEED_CONFIGURATION for lim, _ in ev.names], bool)
            self._ratio = np.array([lim in ("clearance", "singularity") for lim, _ in ev.names],
                                   bool)
        fast = self._fast()
        if fast is not None:
            K = len(ev.names)
            first, worst = np.empty(K, np.int64), np.empty(K, np.int64)
            used, any_used = np.empty(K), np.empty(K, bool)
            fast.kernels.column_extremes(*(np.ascontiguousarray(a) for a in (
                ev.margin, ev.value, ev.limit, m.closed)), self._need, self._ratio,
                np.asarray(ev.scale, dtype=float), first, worst, used, any_used)
            cols = np.arange(K)
            closed = m.closed[worst]
            worst_m = np.where(self._need & ~closed, np.inf, ev.margin[worst, cols])
        else:
            first, worst, used, any_used, worst_m = self._admissibility_numpy(ev, m.closed)
        worst_t, worst_v, worst_l = t[worst], ev.value[worst, np.arange(len(ev.names))], \
            ev.limit[worst, np.arange(len(ev.names))]
        for k, key in enumerate(ev.names):
            e = self.adm.get(key)
            if e is None:
                e = self.adm[key] = _Extreme()
            if first[k] >= 0 and e.first is None:
                e.first = (float(t[first[k]]), off + int(first[k]))
            e.candidate(float(worst_m[k]), float(worst_t[k]), float(worst_v[k]),
                        float(worst_l[k]))
            if any_used[k]:
                e.use(float(used[k]))

    def _admissibility_numpy(self, ev, closed):
        """The numpy reference of :func:`pp3rss.fast.reduce.column_extremes`: (first, worst,
        used, any_used, the margin at worst (+inf where undefined)) per column."""
        need = self._need
        unset = need[None, :] & ~closed[:, None]        # undefined: no configuration there
        bad = (ev.margin < 0.0) & ~unset
        mk = np.where(unset, np.inf, ev.margin)
        first = np.where(bad.any(axis=0), np.argmax(bad, axis=0), -1)
        worst = np.argmin(mk, axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            used = np.where(self._ratio, ev.limit / ev.value, 1.0 - ev.margin / ev.scale)
        used = np.where(unset, -np.inf, used).max(axis=0)
        any_used = ~need | bool(np.any(closed))
        return first, worst, used, any_used, mk[worst, np.arange(len(ev.names))]

    def _series(self, t, m, off):
        """The same for the per-sample actuator limits of a piece (speed, accel, force or
        torque, power of each actuator the robot limits; defined where ``m.ok``): the
        compiled reduction (:func:`pp3rss.fast.reduce.series_extremes`) or its numpy
        reference."""
        if not m.limit_keys:
            return
        fast = self._fast()
        if fast is not None:
            first, worst = np.empty((6, 4), np.int64), np.empty((6, 4), np.int64)
            peak = np.empty((6, 4))
            fast.kernels.series_extremes(*(np.ascontiguousarray(a) for a in (
                m.qd, m.qdd, m.Q, m.ok)), m.limits, first, worst, peak)
        else:
            first, worst, peak = self._series_numpy(m)
        for key in m.limit_keys:
            j, s = ACTUATORS.index(key[1]), _KIND[key[0]]
            lim = float(m.limits[j, s])
            e = self.series.setdefault(key, [_Extreme(), lim])[0]
            if first[j, s] >= 0 and e.first is None:
                e.first = (float(t[first[j, s]]), off + int(first[j, s]))
            if worst[j, s] >= 0:
                v = float(peak[j, s])
                e.candidate(-v, float(t[worst[j, s]]), v, lim)
                e.use(v / lim)

    def _series_numpy(self, m):
        """The numpy reference of :func:`pp3rss.fast.reduce.series_extremes` on the series
        of :func:`evaluate_motion`: (first, worst, peak) (6, 4)."""
        first, worst = np.full((6, 4), -1), np.full((6, 4), -1)
        peak = np.zeros((6, 4))
        for key, (values, lim) in m.series.items():
            j, s = ACTUATORS.index(key[1]), _KIND[key[0]]
            with np.errstate(invalid="ignore"):
                bad = values > lim
            if bad.any():
                first[j, s] = int(np.argmax(bad))
            defined = ~np.isnan(values)
            if defined.any():
                worst[j, s] = int(np.argmax(np.where(defined, values, -np.inf)))
                peak[j, s] = values[worst[j, s]]
        return first, worst, peak

    def _fast(self):
        return backend_module(self.robot.backend)

    def _rms_limits(self):
        """(limit, item) -> (RMS value, limit value, violated) of the RMS limits over the
        motion fed so far (force_rms / torque_rms, motor_continuous; module doc)."""
        from ..drives import available_torque, peak_margin
        p, out = self.p, {}
        rms = self.rms.rms() if self.n > 1 else self.first_sample[0]
        for j, act in enumerate(ACTUATORS):
            rec = p.limits.actuator(j)
            if rec is None:
                continue
            effort = "force" if j < 3 else "torque"
            lim = rec[effort + "_rms"]
            if lim is not None and np.isfinite(rms[j]):
                out[(effort + "_rms", act)] = (float(rms[j]), float(lim), rms[j] > lim)
        if self.n > 1:
            mean_w, rms_tau = self.motor_w.mean(), self.motor_tau.rms()
        elif self.driven:
            mean_w, rms_tau = self.first_motor
        for k, j in enumerate(self.driven):
            rec, act = p.drives.actuator(j), ACTUATORS[j]
            if rec.continuous_torque_curve is not None and self.any_ok \
                    and np.isfinite(rms_tau[k]):
                c = rec.continuous_torque_curve
                lim = float(available_torque(c, mean_w[k]))
                bad = bool(peak_margin(c, mean_w[k], rms_tau[k]) < 0)
                out[("motor_continuous", act)] = (float(rms_tau[k]), lim, bad)
        return out

    def result(self) -> CheckResult:
        """The :class:`CheckResult` of the motion fed so far."""
        from ..errors import DataFileError
        if self.n == 0:
            raise DataFileError("check of an empty motion")
        viol, checked, usage, rows = [], list(self.names), {}, []

        def used(key, e):               # the usage of a per-sample limit, at its worst sample
            if e.used is not None:
                usage[key] = e.used
                rows.append(Usage(*key, e.used, e.worst[1], e.worst[2], e.worst[3]))

        for key, e in self.adm.items():
            if e.first is not None:
                viol.append(Violation(*key, e.first[0], e.first[1], e.worst[1], e.worst[2],
                                      e.worst[3]))
            used(key, e)
        for key, (e, lim) in self.series.items():
            checked.append(key)
            if e.first is not None:
                viol.append(Violation(*key, e.first[0], e.first[1], e.worst[1], e.worst[2],
                                      float(lim)))
            used(key, e)
        for key, e in self.curves.items():
            checked.append(key)
            if e.first is not None:
                viol.append(Violation(*key, e.first[0], e.first[1], e.worst[1], e.worst[2],
                                      e.worst[3]))
            used(key, e)
        for key, e in self.speeds.items():
            used(key, e)
        rms_viol = []
        for (name, act), (value, lim, bad) in self._rms_limits().items():
            checked.append((name, act))
            usage[(name, act)] = value / lim if lim > 0 else float("inf")
            rows.append(Usage(name, act, usage[(name, act)], None, value, lim))
            if bad:
                rms_viol.append(Violation(name, act, None, None, None, value, lim))
        viol.sort(key=lambda v: v.first_sample)
        viol += rms_viol
        return CheckResult(feasible=not viol, violations=viol, samples=self.n,
                           duration=self.t1 - self.t0, checked=checked,
                           undefined=self.n - self.defined, motion=self.name,
                           robot=self.p.source, usage=usage, usage_rows=rows,
                           warnings=[w for w in (end_rest_warning(*self.end),) if w])


#: samples per piece of :func:`check` (a piece's admissibility, with its temporaries, stays
#: within a few tens of MB)
CHECK_ROWS = 8192


def check(robot, motion, rows=CHECK_ROWS, workers=None, forces=None) -> CheckResult:
    """The feasibility of a motion (:class:`~pp3rss.trajectory.Motion`: t (N,), pose,
    pose_dot, pose_ddot (N, 6), Euler-angle rates; or an iterable of consecutive Motion
    pieces, e.g. :func:`pp3rss.io.iter_motion` of a file, for bounded memory) for a robot with
    limits; see the module doc.  A robot without limits is checked for reach and singularity
    only.  A Motion is checked in pieces of ``rows`` samples (:class:`CheckAccumulator`: the
    result does not depend on them but for round-off in the RMS), ``workers`` pieces at a
    time (default :func:`pp3rss.pieces.workers`, the CPUs this process may use), added in
    order.  ``forces``: a :class:`GivenForces` (or a pair t (N,), Q (N, 6)) to check instead
    of the model's inverse dynamics (forces, torques, RMS, power and the motors; the
    kinematic limits are the motion's)."""
    from ..trajectory import Motion
    acc = CheckAccumulator(robot)
    if isinstance(motion, Motion):
        n = motion.t.size
        step = max(int(rows), 1)
        pieces = (Motion(motion.t[j:j + step], motion.pose[j:j + step],
                         motion.pose_dot[j:j + step], motion.pose_ddot[j:j + step],
                         name=motion.name, source=motion.source) for j in range(0, n, step))
        if n == 0:
            pieces = iter([motion])
        if n <= step:                   # one piece: computed here, no thread to start
            workers = 1
    else:
        pieces = motion
    if forces is not None and not isinstance(forces, GivenForces):
        forces = GivenForces(*forces)
    for m, evaluated in ahead(pieces, lambda m: evaluate_motion(robot, m, forces), workers):
        acc.update(m, evaluated)
    return acc.result()
