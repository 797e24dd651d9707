"""Pipelines on whole motions: inverse dynamics along a motion, and sizing figures."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .motions import Motion


@dataclass
class ActuatorMotion:
    """Actuator positions, rates, accelerations and forces along a motion.

    t (N,) [s]; q, qdot, qddot (N, 6) [m, rad; m/s, rad/s; m/s^2, rad/s^2]; Q (N, 6) [N, N m].
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    Q: np.ndarray
    name: str = ""

    @property
    def power(self):
        """Mechanical power of each actuator Q_i qdot_i (N, 6) [W]."""
        return self.Q * self.qdot


def actuator_motion(robot, motion: Motion, theta_ref=None) -> ActuatorMotion:
    """Inverse kinematics (continuous theta_i) and Gibbs-Appell inverse dynamics of a motion.

    Unreachable or near-singular samples raise errors naming the sample and its time.
    """
    q = robot.inverse_kinematics(motion.pose, continuous=True, theta_ref=theta_ref,
                                 time=motion.t)
    robot.check_singularity(motion.pose, q=q, time=motion.t)
    from .kinematics import state_from_task
    from .dynamics import generalized_forces
    s = state_from_task(robot.params, motion.pose, motion.pose_dot, motion.pose_ddot, q=q)
    Q = generalized_forces(robot.params, s)
    return ActuatorMotion(motion.t, q, s.qd, s.qdd, Q, name=motion.name)


def sizing(act: ActuatorMotion):
    """Per actuator (each (6,)): peak |Q|, RMS Q (time-weighted), peak |qdot|, peak |Q qdot|."""
    t = act.t
    if t.size > 1:
        rms = np.sqrt(np.trapezoid(act.Q ** 2, t, axis=0) / (t[-1] - t[0]))
    else:
        rms = np.abs(act.Q[0])
    return {"peak": np.abs(act.Q).max(axis=0), "rms": rms,
            "peak_speed": np.abs(act.qdot).max(axis=0),
            "peak_power": np.abs(act.power).max(axis=0)}


def power_balance(robot, motion: Motion, act: ActuatorMotion = None, delta=1e-6):
    """Q . q-dot against d(T + V)/dt along a motion.

    dE/dt by a central difference of the energy over t +- delta, with the pose and rates at
    t +- delta from the sample's own rates and accelerations (exact for the piecewise-quadratic
    Table 1 motions, O(delta^2) otherwise).  Returns power (N,), dEdt (N,) [W], peak_power and
    relative = max |power - dEdt| / max |power|.
    """
    if act is None:
        act = actuator_motion(robot, motion)
    power = np.einsum("ij,ij->i", act.Q, act.qdot)

    def energy(sign):
        d = sign * delta
        pose = motion.pose + d * motion.pose_dot + 0.5 * d * d * motion.pose_ddot
        pd = motion.pose_dot + d * motion.pose_ddot
        T, V = robot.energy(pose, pd)
        return T + V
    dEdt = (energy(1.0) - energy(-1.0)) / (2 * delta)
    peak = float(np.abs(power).max())
    return {"power": power, "dEdt": dEdt, "peak_power": peak,
            "relative": float(np.abs(power - dEdt).max() / peak) if peak > 0 else 0.0}
