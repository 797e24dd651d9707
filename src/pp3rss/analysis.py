"""Pipelines on whole motions: inverse dynamics along a motion, and sizing figures."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .backend import backend_module
from .trajectory import Motion


@dataclass
class ActuatorMotion:
    """Actuator positions, rates, accelerations and forces along a motion.

    t (N,) [s]; q, qdot, qddot (N, 6) [m, rad; m/s, rad/s; m/s^2, rad/s^2]; Q (N, 6) [N, N m];
    measures : None, or (from the compiled kernel, :func:`actuator_motion` with ``measures``)
    the singularity measures and reach margins of every sample, as
    :func:`pp3rss.fast.joint_motion` gives them.
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    Q: np.ndarray
    name: str = ""
    measures: dict = None

    @property
    def power(self):
        """Mechanical power of each actuator Q_i qdot_i (N, 6) [W]."""
        return self.Q * self.qdot


def _compiled_motion(robot, motion, theta_ref, backend, measures=False):
    """(q, qdot, qddot, Q) (and with ``measures`` the measures dict) by the compiled kernel
    (:func:`pp3rss.fast.joint_motion`), or None where it is not available or flags a sample
    (the reference then names the error)."""
    fast = backend_module(robot.backend if backend is None else backend)
    if fast is None:
        return None
    return fast.joint_motion(robot.params, motion.pose, motion.pose_dot, motion.pose_ddot,
                             tol=robot.singularity_tol, check=True, theta_ref=theta_ref,
                             measures=measures)


def _reference_motion(robot, motion, branches=None, theta_ref=None):
    """(q, qdot, qddot, state) by the numpy reference; unreachable, near-singular and
    non-finite samples raise errors naming the sample and its time."""
    from .kinematics import state_from_task
    from .robot import answer
    t = motion.t
    q = robot.inverse_kinematics(motion.pose, branches=branches, continuous=True,
                                 theta_ref=theta_ref, time=t)
    robot.check_singularity(motion.pose, q=q, time=t)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        s = state_from_task(robot.params, motion.pose, motion.pose_dot, motion.pose_ddot, q=q)
    answer(robot.params, "the joint rates", np.concatenate([s.qd, s.qdd], axis=-1), motion.pose,
           q, t, pose=motion.pose, pose_dot=motion.pose_dot, pose_ddot=motion.pose_ddot)
    return s.q, s.qd, s.qdd, s


def joint_motion(robot, motion: Motion, branches=None, theta_ref=None, backend=None):
    """Actuator positions, rates and accelerations (q, qdot, qddot, each (N, 6) [m, rad; m/s,
    rad/s; m/s^2, rad/s^2]) along a motion, in the working mode ``branches`` (default the
    robot's).

    theta_i are continuous in time (the first sample nearest ``theta_ref`` (3,), default 0);
    unreachable or near-singular samples raise errors naming the sample and its time.
    ``backend`` as :meth:`pp3rss.robot.Robot.inverse_dynamics`: the compiled kernel where
    numba imports and the working mode is the robot's, the numpy reference otherwise.
    """
    if branches is None or np.array_equal(np.asarray(branches, float), robot.params.branches):
        r = _compiled_motion(robot, motion, theta_ref, backend)
        if r is not None:
            return r[:3]
    return _reference_motion(robot, motion, branches, theta_ref)[:3]


def actuator_motion(robot, motion: Motion, theta_ref=None, backend=None,
                    measures=False) -> ActuatorMotion:
    """Inverse kinematics (continuous theta_i) and Gibbs-Appell inverse dynamics of a motion.

    One backend for every command (``dynamics``, ``report``, ``peaks``, ``validate``): the
    compiled kernel (:func:`pp3rss.fast.joint_motion`) where numba imports (``backend`` None
    follows ``robot.backend``), with the numpy reference as the fallback, which also raises the
    located error of any flagged sample.  Both agree to round-off.  With ``measures`` the
    compiled path also fills :attr:`ActuatorMotion.measures` (the reference leaves it None).
    """
    r = _compiled_motion(robot, motion, theta_ref, backend, measures)
    meas = None
    if r is not None and measures:
        r, meas = r[:4], r[4]
    if r is None:
        from .dynamics import generalized_forces
        from .robot import answer
        q, qd, qdd, s = _reference_motion(robot, motion, theta_ref=theta_ref)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            Q = generalized_forces(robot.params, s)
        r = q, qd, qdd, answer(robot.params, "the inverse dynamics", Q, motion.pose, q, motion.t,
                               pose=motion.pose, pose_dot=motion.pose_dot,
                               pose_ddot=motion.pose_ddot)
    return ActuatorMotion(motion.t, *r, name=motion.name, measures=meas)


def motion_from_joints(robot, t, q, qdot=None, qddot=None, guess=None, branches=None,
                       source="joints"):
    """The platform motion of actuator trajectories: forward kinematics along q (N, 6), each
    sample from the previous one, and the Euler-angle rates from the joint rates.

    Missing rates (qdot, qddot None) are computed by finite differences, with a
    :class:`~pp3rss.io.DerivedRatesWarning` naming ``source``.  Returns a :class:`Motion`.
    """
    import warnings

    from .io import DerivedRatesWarning, differentiate
    robot = robot.in_mode(branches)         # the rates too are those of that working mode
    pose = robot.forward_kinematics_trajectory(q, guess=guess, time=t)
    if qdot is None:
        warnings.warn(f"{source}: no joint rate columns; pose rates computed by finite "
                      "differences",
                      DerivedRatesWarning, stacklevel=2)
        pd = differentiate(t, pose, source)
        pdd = differentiate(t, pd, source)
    elif qddot is None:
        warnings.warn(f"{source}: no joint acceleration columns; pose accelerations computed "
                      "by finite differences", DerivedRatesWarning, stacklevel=2)
        pd, _ = robot.task_rates(pose, qdot, np.zeros_like(qdot))
        pdd = differentiate(t, pd, source)
    else:
        pd, pdd = robot.task_rates(pose, qdot, qddot)
    return Motion(np.asarray(t, dtype=float), pose, pd, pdd)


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


def peak_table(peaks, title=""):
    """Text table of peak |Q| per motion: ``peaks`` maps motion name -> (6,) [N, N m]."""
    names = ["F_x [N]", "F_y [N]", "F_z [N]", "tau1 [Nm]", "tau2 [Nm]", "tau3 [Nm]"]
    lines = [title] if title else []
    lines.append(f"{'motion':8s}" + "".join(f"{n:>12s}" for n in names))
    for name, pk in peaks.items():
        lines.append(f"{name:8s}" + "".join(f"{v:12.4f}" for v in pk))
    return "\n".join(lines)
