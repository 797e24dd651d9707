"""Forward dynamics along time: the robot driven by given actuator forces.

The joint-space state y = [q, q-dot] (12,) is integrated with scipy's adaptive Runge-Kutta
methods; the accelerations are those of the Gibbs-Appell model, q-ddot = M(q)^-1 (Q - h(q, q-dot))
(:func:`pp3rss.dynamics.forward_dynamics`).  The forces are given at sample times and
interpolated linearly between them, so they have a kink at every sample: the integrator is
restarted at each sample time so that no step straddles one (each interval's right-hand side is
smooth, and the adaptive error control holds on it).  The configuration's pose is found by
forward kinematics, each time from the last pose found (so the assembly mode is followed
continuously), and recovered at every output sample.
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass

import numpy as np

from . import dynamics, kinematics
from .errors import ConvergenceError, Pp3rssError, SingularityError
from .motions import Motion


@dataclass
class Simulation:
    """Result of :func:`simulate` at the sample times.

    t (N,) [s]; q, qdot, qddot (N, 6) joint space; motion: the platform's pose and Euler-angle
    rates (:class:`~pp3rss.motions.Motion`); stats: solver counts and wall time [s].
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    motion: Motion
    stats: dict


class _Model:
    """Right-hand side with a warm-started forward kinematics and singularity monitoring."""

    def __init__(self, robot, pose0, tol):
        self.robot = robot
        self.p = robot.params
        self.pose = np.array(pose0, dtype=float)
        self.tol = tol
        self.nfev = 0

    def pose_of(self, q):
        self.pose = kinematics.forward_kinematics(self.p, q, self.pose)
        return self.pose

    def accel(self, q, qd, Q):
        pose = self.pose_of(q)
        self.nfev += 1
        return dynamics.forward_dynamics(self.p, pose, qd, Q, q=q)

    def margin(self, q):
        """Smallest distance to a singularity minus the tolerance (event function)."""
        m = kinematics.singularity_measures(self.p, self.pose_of(q), q)
        return min(np.min(np.abs(m["type1"])), abs(float(m["type2"])),
                   abs(float(m["euler"]))) - self.tol


def simulate(robot, t, Q, q0, qdot0, rtol=1e-9, atol=1e-12, method="RK45",
             guess=None, singularity_tol=None, progress=None) -> Simulation:
    """Integrate the robot's motion under actuator forces.

    Parameters
    ----------
    robot : :class:`~pp3rss.robot.Robot`
    t : (N,) sample times [s], strictly increasing, N >= 2
    Q : (N, 6) actuator forces [N, N m] at the samples; linear in between
    q0, qdot0 : (6,) initial joint coordinates and rates at t[0]
    rtol, atol : tolerances of the adaptive integrator (atol in SI units of q and q-dot)
    method : a scipy.integrate.solve_ivp Runge-Kutta method ("DOP853", "RK45", "Radau", ...)
    guess : pose (6,) from which the forward kinematics of q0 starts (default home)
    singularity_tol : stop with :class:`SingularityError` when a state comes this close to a
        singularity (default the robot's ``singularity_tol``)
    progress : optional callable(fraction) called as the integration proceeds

    Returns :class:`Simulation`.  Raises :class:`SingularityError` (naming the time) when the
    motion approaches a singular or unreachable configuration.
    """
    from scipy.integrate import solve_ivp

    t = np.asarray(t, dtype=float)
    Q = np.asarray(Q, dtype=float)
    if t.ndim != 1 or t.size < 2 or Q.shape != (t.size, 6) or not np.all(np.diff(t) > 0):
        raise Pp3rssError("simulate needs strictly increasing times t (N >= 2) and forces "
                          "Q (N, 6)")
    tol = robot.singularity_tol if singularity_tol is None else singularity_tol
    y0 = np.concatenate([np.asarray(q0, dtype=float), np.asarray(qdot0, dtype=float)])
    model = _Model(robot, robot.home if guess is None else guess, tol)
    try:
        model.pose_of(y0[:6])
    except ConvergenceError as exc:
        raise Pp3rssError(f"initial state at t = {t[0]:.6g} s: {exc}") from None
    if model.margin(y0[:6]) <= 0:
        raise SingularityError(f"initial state at t = {t[0]:.6g} s is within {tol:g} of a "
                               "singularity")

    N = t.size
    y = np.empty((N, 12))
    y[0] = y0
    nsteps = 0
    wall = _time.perf_counter()

    def event(_, yy):
        return model.margin(yy[:6])
    event.terminal = True

    for k in range(N - 1):
        t0, t1 = t[k], t[k + 1]
        Q0, dQ = Q[k], (Q[k + 1] - Q[k]) / (t1 - t0)

        def rhs(tt, yy, Q0=Q0, dQ=dQ, t0=t0):
            return np.concatenate([yy[6:], model.accel(yy[:6], yy[6:], Q0 + dQ * (tt - t0))])

        try:
            sol = solve_ivp(rhs, (t0, t1), y[k], method=method, rtol=rtol, atol=atol,
                            events=event)
        except ConvergenceError:
            raise SingularityError(
                f"simulation stopped between t = {t0:.6g} s and {t1:.6g} s: the configuration "
                "left the workspace (forward kinematics has no solution)") from None
        if sol.status == 1:
            te = sol.t_events[0][0]
            raise SingularityError(
                f"simulation stopped at t = {te:.6g} s: the motion reached a configuration "
                f"within {tol:g} of a singularity (forces cannot drive it further)")
        if sol.status != 0:
            raise ConvergenceError(f"integration failed between t = {t0:.6g} s and "
                                   f"{t1:.6g} s: {sol.message}")
        y[k + 1] = sol.y[:, -1]
        nsteps += sol.t.size - 1
        if progress is not None and (k % 100 == 0 or k == N - 2):
            progress((k + 1) / (N - 1))
    wall = _time.perf_counter() - wall

    q, qd = y[:, :6], y[:, 6:]
    pose = kinematics.forward_kinematics_trajectory(robot.params, q, guess=model_guess(robot, q0,
                                                                                       guess))
    qdd = dynamics.forward_dynamics(robot.params, pose, qd, Q, q=q)
    s = kinematics.state_from_joint(robot.params, pose, qd, qdd, q=q)
    pd, pdd = kinematics.task_rates(s)
    stats = {"steps": nsteps, "rhs_evaluations": model.nfev, "wall_time": wall,
             "simulated_time": float(t[-1] - t[0]), "rtol": rtol, "atol": atol,
             "method": method}
    return Simulation(t, q, qd, qdd, Motion(t, pose, pd, pdd, name="simulated"), stats)


def model_guess(robot, q0, guess):
    """Pose of the first sample, from ``guess`` (default home)."""
    return kinematics.forward_kinematics(robot.params, q0, robot.home if guess is None else guess)
