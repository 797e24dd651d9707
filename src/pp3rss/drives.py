"""Drives: from the joint forces to the motors (robot-model.md, "Payload and drives").

A ``[drives.q_x|q_y|q_z|theta]`` table puts a motor and a transmission on that actuator (``theta``:
the same drive on each of the three rotary axes).  For actuator j with joint force Q_j [N, N m]
(the Gibbs-Appell Q, eq. 16), rate q-dot_j and acceleration q-ddot_j:

    w_m   = ratio q-dot_j                                                   [rad/s]
    tau_m = J_r ratio q-ddot_j + viscous w_m + coulomb sign(w_m) + Q_j / (ratio eff)   [N m]

with eff = efficiency where Q_j q-dot_j >= 0 (the motor drives the load) and 1 / efficiency
otherwise (the load drives the motor back through the transmission), sign(0) = 0; ratio is the
motor's rad per joint unit (rad/m for a screw or a belt: 2 pi / lead; rad/rad for a gearbox),
J_r the rotor's inertia (with the transmission's input side) [kg m^2].  The motor's shaft power
is P = tau_m w_m [W] (> 0 motoring, < 0 regenerating).

Actuators without a drive have no motor quantities: their motor columns are left out of
actuator files and their motor figures out of sizing tables (not zero, not NaN).

The reflected rotor inertia: seen from the joint the rotor adds ratio^2 J_r [kg or kg m^2] to
the diagonal of the joint-space mass matrix (the rotor turns at ratio q-dot_j, its kinetic
energy is 1/2 J_r ratio^2 q-dot_j^2).  :func:`reflected_inertia` gives it for forward dynamics
and control (:func:`pp3rss.simulate.simulate` with ``rotor_inertia=True``, :mod:`pp3rss.control`).

Motor limits: the torque-speed envelope of the drive table, two piecewise-linear curves of
[motor speed rad/s, motor torque N m] pairs from speed 0, linear in between, no torque beyond the
last speed (:func:`available_torque`).  ``peak_torque_curve`` bounds every sample,
|tau_m| <= T_peak(|w_m|) (:func:`peak_margin`); ``continuous_torque_curve`` bounds the thermal
operating point of the whole motion, RMS tau_m <= T_cont(mean |w_m|) (:func:`continuous_point`).
The mean absolute speed is the operating speed of the continuous (S1) check as servo sizing
tools use it: the copper losses follow the RMS torque, the speed-dependent (iron, friction)
losses grow about linearly with speed and so follow its time average.  Both are checked by
:func:`pp3rss.rig.check` (limits ``motor_peak`` and ``motor_continuous``); the closed loop
(:func:`pp3rss.control.track`) saturates its forces to the same peak model
(:func:`peak_force_bounds`, its exact inverse).

This module uses the parameters only (no kinematics); the core never imports it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .names import ACTUATORS, MOTOR_SPEED_COLUMNS, MOTOR_TORQUE_COLUMNS
from .trapezoid import Trapezoid


def driven(p):
    """Indices (0..5) of the actuators that have a drive, in actuator order."""
    return tuple(j for j in range(6) if p.drives.actuator(j) is not None)


def has_drives(p):
    """True if the robot file has at least one ``[drives.*]`` table."""
    return bool(driven(p))


def columns(p):
    """The motor columns of an actuator file of robot ``p``: motor_speed_* of the driven
    actuators, then their motor_torque_* (empty without drives)."""
    idx = driven(p)
    return [MOTOR_SPEED_COLUMNS[j] for j in idx] + [MOTOR_TORQUE_COLUMNS[j] for j in idx]


def _table(p):
    """(ratio, J_r, viscous, coulomb, efficiency) (6,) each, zeros (efficiency 1) where an
    actuator has no drive."""
    out = np.zeros((5, 6))
    out[4] = 1.0
    for j in range(6):
        r = p.drives.actuator(j)
        if r is not None:
            out[:, j] = (r.ratio, r.rotor_inertia, r.viscous, r.coulomb, r.efficiency)
    return out


def reflected_inertia(p) -> np.ndarray:
    """ratio^2 J_r (6,) [kg for q_x, q_y, q_z; kg m^2 for theta_i]: the rotor inertia seen at
    each joint (0 where there is no drive), the diagonal added to M(q) in forward dynamics."""
    ratio, J, *_ = _table(p)
    return ratio ** 2 * J


def motor_speed(p, qdot) -> np.ndarray:
    """w_m = ratio q-dot_j (..., k) [rad/s] of the k driven actuators (:func:`driven`), from the
    joint rates qdot (..., 6) [m/s, rad/s]."""
    idx = list(driven(p))
    ratio = _table(p)[0]
    return np.asarray(qdot, dtype=float)[..., idx] * ratio[idx]


def motor_torque(p, qdot, qddot, Q) -> np.ndarray:
    """tau_m (..., k) [N m] of the k driven actuators (module doc): rotor inertia, viscous and
    Coulomb friction at the motor, and the joint force Q (..., 6) [N, N m] through the
    transmission (efficiency eff when the motor drives, 1/eff when the load drives back);
    qdot, qddot (..., 6) [m/s, rad/s; m/s^2, rad/s^2]."""
    idx = list(driven(p))
    ratio, J, visc, coul, eff = (v[idx] for v in _table(p))
    qd = np.asarray(qdot, dtype=float)[..., idx]
    qdd = np.asarray(qddot, dtype=float)[..., idx]
    Qj = np.asarray(Q, dtype=float)[..., idx]
    w = ratio * qd
    return J * ratio * qdd + visc * w + coul * np.sign(w) + Qj / (ratio * _direction(Qj, qd, eff))


def _direction(Q, qd, eff):
    """The transmission's factor of the module doc: eff where Q q-dot >= 0 (the motor drives the
    load), 1 / eff otherwise (the load drives the motor back)."""
    return np.where(Q * qd >= 0.0, eff, 1.0 / eff)


def peak_force_bounds(p, qdot, qddot=None):
    """The joint forces the peak torque curves allow: (lo, hi) (..., 6) [N, N m] such that at
    joint rates qdot and accelerations qddot (..., 6) [m/s, rad/s; m/s^2, rad/s^2] (default 0)
    :func:`motor_torque` is within the peak torque curve, |tau_m| <= T_peak(|w_m|), iff
    lo_j <= Q_j <= hi_j; -inf, inf where an actuator has no drive or no peak curve.

    The exact inverse of the drive model: with a = J_r ratio q-ddot + viscous w_m + coulomb
    sign(w_m), tau_m = a + Q / (ratio eff(Q q-dot)) increases with Q (continuously through
    Q = 0, where tau_m = a), so the bounds are Q(+T_peak) and Q(-T_peak) with Q(tau) = ratio
    eff (tau - a), eff taken in the direction (:func:`motor_torque`) of the sign of tau - a.
    Beyond the curve's last speed T_peak = 0 and lo = hi, the force of tau_m = 0 (the sample
    is still outside the curve for its speed, :func:`peak_margin` < 0)."""
    qd = np.asarray(qdot, dtype=float)
    qdd = np.zeros_like(qd) if qddot is None else np.asarray(qddot, dtype=float)
    shape = np.broadcast_shapes(qd.shape, qdd.shape)
    lo, hi = np.full(shape, -np.inf), np.full(shape, np.inf)
    ratio, J, visc, coul, eff = _table(p)
    for j in range(6):
        d = p.drives.actuator(j)
        if d is None or d.peak_torque_curve is None:
            continue
        v = np.broadcast_to(qd[..., j], shape[:-1])
        w = ratio[j] * v
        a = J[j] * ratio[j] * np.broadcast_to(qdd[..., j], shape[:-1]) + visc[j] * w \
            + coul[j] * np.sign(w)
        T = available_torque(d.peak_torque_curve, w)
        for bound, tau in ((hi, T), (lo, -T)):
            x = tau - a
            bound[..., j] = ratio[j] * _direction(x, v, eff[j]) * x
    return lo, hi


@dataclass
class MotorMotion:
    """Motor speed and torque of the driven actuators along a motion.

    actuators : names (k,) of the driven actuators (q_x .. theta3); index : their indices (k,);
    speed (N, k) [rad/s]; torque (N, k) [N m]; power (N, k) = torque speed [W]."""

    actuators: tuple
    index: tuple
    speed: np.ndarray
    torque: np.ndarray

    @property
    def power(self):
        return self.torque * self.speed


def motor_motion(p, qdot, qddot, Q) -> MotorMotion:
    """:class:`MotorMotion` of joint rates, accelerations and forces (N, 6)."""
    idx = driven(p)
    return MotorMotion(tuple(ACTUATORS[j] for j in idx), idx, motor_speed(p, qdot),
                       motor_torque(p, qdot, qddot, Q))


# --- the torque-speed envelope ----------------------------------------------------------------

def available_torque(curve, w) -> np.ndarray:
    """The torque T(|w|) [N m] a curve [[w, tau], ...] allows at motor speeds w (...) [rad/s]:
    linear between the points, 0 beyond the last speed."""
    curve = np.asarray(curve, dtype=float)
    s = np.abs(np.asarray(w, dtype=float))
    out = np.interp(s, curve[:, 0], curve[:, 1])
    return np.where(s > curve[-1, 0], 0.0, out)


def peak_margin(curve, w, tau) -> np.ndarray:
    """Margin (...) of motor samples against a torque-speed curve: min((T(|w|) - |tau|) /
    max T, 1 - |w| / w_last); > 0 inside, 0 on the curve or at the last speed, < 0 outside
    (dimensionless).  A sample is within the curve iff its margin is >= 0 (|tau| <= T(|w|) and
    |w| <= w_last)."""
    curve = np.asarray(curve, dtype=float)
    tmax = float(curve[:, 1].max())
    wlast = float(curve[-1, 0])
    s = np.abs(np.asarray(w, dtype=float))
    torque = (available_torque(curve, s) - np.abs(tau)) / tmax if tmax > 0 else \
        np.where(np.abs(tau) > 0, -np.inf, 0.0)
    speed = 1.0 - s / wlast if wlast > 0 else np.where(s > 0, -np.inf, 0.0)
    return np.minimum(torque, speed)


def continuous_point(t, w, tau, valid=None):
    """The thermal operating point of a motion for each motor: (mean |w_m| [rad/s], RMS tau_m
    [N m]) (k,) each, by the trapezoidal rule in time over the intervals whose two ends are
    ``valid`` (N,) (default all)."""
    t = np.asarray(t, dtype=float)
    w = np.abs(np.asarray(w, dtype=float))
    tau = np.asarray(tau, dtype=float)
    if t.size < 2:
        return w[0], np.abs(tau[0])
    mean = Trapezoid(w.shape[1]).add(t, w, valid).mean()
    rms = Trapezoid(tau.shape[1]).add(t, tau ** 2, valid).rms()
    return mean, rms


# --- sizing -------------------------------------------------------------------------------------

#: the motor sizing figures (per driven actuator) and their units
SIZING_KEYS = {
    "peak_torque": "N m", "rms_torque": "N m", "peak_speed": "rad/s", "mean_speed": "rad/s",
    "peak_power": "W", "peak_regen_power": "W", "mean_power": "W", "mean_power_no_regen": "W",
    "energy": "J", "energy_no_regen": "J"}
#: the same figures of the sum of the motors' shaft powers (one common DC bus)
TOTAL_KEYS = ("peak_power", "peak_regen_power", "mean_power", "mean_power_no_regen", "energy",
              "energy_no_regen")


class MotorSizing:
    """Motor sizing figures of a motion fed in consecutive pieces (:meth:`update`), read by
    :meth:`result`.

    Per driven actuator, with P = tau_m w_m the motor's shaft power [W] and integrals by the
    trapezoidal rule in time over the whole motion (T its duration):
    peak_torque max |tau_m|, rms_torque sqrt(int tau_m^2 dt / T), peak_speed max |w_m|,
    mean_speed int |w_m| dt / T; peak_power max P (motoring), peak_regen_power max(-P) (fed
    back while braking, 0 if never); mean_power int P dt / T **with regeneration** (the braking
    energy returned to the supply or a shared DC bus and used again) and mean_power_no_regen
    int max(P, 0) dt / T **without** (braking energy burned in a brake resistor); energy and
    energy_no_regen the same integrals [J].  ``total``: these power figures of the sum of the
    motors' powers (all axes on one DC bus, braking axes feeding driving ones).  The drive model
    has no winding resistance, so the motor's own copper losses are not in P: the supply must
    cover P plus those losses.
    """

    def __init__(self, p):
        self.names = tuple(ACTUATORS[j] for j in driven(p))
        k = len(self.names)
        self.n = 0
        self.duration = 0.0
        self._last = None           # t of the last sample
        self.peak_t = np.zeros(k)
        self.peak_w = np.zeros(k)
        self.peak_p = np.full(k + 1, -np.inf)
        self.peak_r = np.zeros(k + 1)
        self.int_t2 = Trapezoid(k)          # int tau_m^2 dt
        self.int_w = Trapezoid(k)           # int |w_m| dt
        self.int_p = Trapezoid(k + 1)       # int P dt (the last: the motors' sum)
        self.int_pp = Trapezoid(k + 1)      # int max(P, 0) dt
        self._first = None

    def update(self, t, w, tau):
        """Add consecutive samples: t (n,) [s], w, tau (n, k) [rad/s, N m]."""
        t = np.asarray(t, dtype=float)
        w = np.asarray(w, dtype=float)
        tau = np.asarray(tau, dtype=float)
        if t.size == 0:
            return
        P = tau * w
        P = np.column_stack([P, P.sum(axis=1)])
        self.peak_t = np.maximum(self.peak_t, np.abs(tau).max(axis=0))
        self.peak_w = np.maximum(self.peak_w, np.abs(w).max(axis=0))
        self.peak_p = np.maximum(self.peak_p, P.max(axis=0))
        self.peak_r = np.maximum(self.peak_r, (-P).max(axis=0))
        if self._first is None:
            self._first = (float(t[0]), np.abs(w[0]), np.abs(tau[0]), P[0].copy())
        # the interval from the previous piece's last sample too
        self.int_t2.add(t, tau ** 2)
        self.int_w.add(t, np.abs(w))
        self.int_p.add(t, P)
        self.int_pp.add(t, np.maximum(P, 0.0))
        self._last = float(t[-1])
        self.n += t.size

    def result(self):
        """{"actuators": {name: {key: value}}, "total": {key: value}} (keys and units:
        :data:`SIZING_KEYS`; one-sample motions: the sample's values, energies 0)."""
        T = self._last - self._first[0] if self.n else 0.0
        int_p, int_pp = self.int_p.integral, self.int_pp.integral
        if T > 0:
            rms, mean_w = np.sqrt(self.int_t2.integral / T), self.int_w.integral / T
            mean_p, mean_pp = int_p / T, int_pp / T
        else:
            _, w0, t0, P0 = self._first
            rms, mean_w, mean_p, mean_pp = t0, w0, P0, np.maximum(P0, 0.0)
        f = lambda x: float(x) + 0.0           # noqa: E731  (no -0.0 in tables and JSON)
        per = {}
        for i, name in enumerate(self.names):
            per[name] = {"peak_torque": f(self.peak_t[i]), "rms_torque": f(rms[i]),
                         "peak_speed": f(self.peak_w[i]), "mean_speed": f(mean_w[i]),
                         "peak_power": f(self.peak_p[i]),
                         "peak_regen_power": f(self.peak_r[i]),
                         "mean_power": f(mean_p[i]),
                         "mean_power_no_regen": f(mean_pp[i]),
                         "energy": f(int_p[i]),
                         "energy_no_regen": f(int_pp[i])}
        total = {"peak_power": f(self.peak_p[-1]),
                 "peak_regen_power": f(self.peak_r[-1]),
                 "mean_power": f(mean_p[-1]), "mean_power_no_regen": f(mean_pp[-1]),
                 "energy": f(int_p[-1]), "energy_no_regen": f(int_pp[-1])}
        return {"actuators": per, "total": total}


def motor_sizing(p, t, qdot, qddot, Q):
    """:meth:`MotorSizing.result` of a whole motion (t (N,), joint rates, accelerations and
    forces (N, 6)), or None if the robot has no drives."""
    if not has_drives(p):
        return None
    mm = motor_motion(p, qdot, qddot, Q)
    acc = MotorSizing(p)
    acc.update(t, mm.speed, mm.torque)
    return acc.result()


def sizing_table(s):
    """Readable text rows of a motor sizing dict (:meth:`MotorSizing.result`)."""
    names = list(s["actuators"])
    labels = {"peak_torque": "peak |tau_m| [N m]", "rms_torque": "RMS tau_m [N m]",
              "peak_speed": "peak |w_m| [rad/s]", "mean_speed": "mean |w_m| [rad/s]",
              "peak_power": "peak P [W]", "peak_regen_power": "peak regen -P [W]",
              "mean_power": "mean P, regen [W]", "mean_power_no_regen": "mean P, no regen [W]",
              "energy": "energy, regen [J]", "energy_no_regen": "energy, no regen [J]"}
    lines = ["  motors (P = tau_m w_m at the shaft):",
             f"  {'':24s}" + "".join(f"{n:>12s}" for n in names) + f"{'total':>12s}"]
    for key, lab in labels.items():
        tot = s["total"].get(key)
        lines.append(f"  {lab:24s}" + "".join(f"{s['actuators'][n][key]:12.5g}" for n in names)
                     + (f"{tot:12.5g}" if tot is not None else f"{'':12s}"))
    return "\n".join(lines)
