"""Forward dynamics along time: the robot driven by given actuator forces.

The joint-space state y = [q, q-dot] (12,) is integrated by an adaptive Runge-Kutta method; the
accelerations are those of the Gibbs-Appell model, q-ddot = M(q)^-1 (Q - h(q, q-dot))
(:func:`pp3rss.dynamics.forward_dynamics`).  The forces are given at sample times and
interpolated linearly between them, so they have a kink at every sample: the integrator is
restarted at each sample time so that no step straddles one (each interval's right-hand side is
smooth, and the adaptive error control holds on it).  The configuration's pose is found by
forward kinematics, each time from the last pose found (so the assembly mode is followed
continuously), and recovered at every output sample.

Two integrators, the same method: ``integrator="compiled"`` runs scipy's RK45 (Dormand-Prince
5(4), its coefficients, error norm and step control) as one compiled loop over the samples
(:func:`pp3rss.fast.integrate.rk45`: the right-hand side and the singularity event called
directly, the step size and the last stage carried from one sample to the next);
``integrator="scipy"`` calls ``scipy.integrate.solve_ivp`` once per sample interval (any of its
methods).  "auto" (default) takes the compiled loop where the compiled kernels are used and the
method is RK45, scipy otherwise.  Both meet the same tolerances (tests/test_simulate.py).

Rotor inertia: with ``rotor_inertia=True`` the drives' reflected rotor inertia ratio^2 J_r
(:func:`pp3rss.drives.reflected_inertia`) is added to the diagonal of M, and the input Q is then
the force of each drive at its joint *before* its rotor: ratio tau_m for an ideal transmission,
i.e. Q_joint + ratio^2 J_r q-ddot (friction and efficiency are not modelled here), so that the
input power Q . q-dot is d(T + T_rotors + V)/dt with T_rotors = 1/2 sum ratio^2 J_r q-dot^2.
Without it (default) Q is the force the actuator applies to the mechanism (the F_x .. tau3 of
an actuator file), in which the rotors play no part.

Two implementations of the right-hand side and of the singularity event, with the same numbers
to round-off: the compiled kernels of :mod:`pp3rss.fast` (used when numba imports; one kernel
call per right-hand side, forward kinematics included, returning the 12-vector derivative
directly) and the numpy reference (:mod:`pp3rss.kinematics`, :mod:`pp3rss.dynamics`).
``backend`` chooses, as for :meth:`pp3rss.robot.Robot.inverse_dynamics`; their speeds are
measured by ``benchmarks/bench.py`` (docs/performance.md).
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass

import numpy as np

from . import dynamics, kinematics
from .backend import backend_module
from .errors import ConvergenceError, InputError, Pp3rssError, SingularityError
from .trajectory import Motion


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
    """Right-hand side with a warm-started forward kinematics and singularity monitoring
    (numpy reference).

    pose : (6,) the last pose found [m, rad], the guess of the next forward kinematics;
    tol : singularity tolerance (dimensionless); nfev : right-hand sides evaluated.
    """

    backend = "numpy"

    def __init__(self, robot, pose0, tol):
        self.robot = robot
        self.p = robot.params
        self.pose = np.array(pose0, dtype=float)
        self.tol = tol
        self.nfev = 0

    def pose_of(self, q):
        """Pose (6,) of q (6,), by forward kinematics from the last pose (ConvergenceError)."""
        self.pose = kinematics.forward_kinematics(self.p, q, self.pose)
        return self.pose

    #: inertia (6,) added to M's diagonal (reflected rotor inertia), or None
    added = None

    def accel(self, q, qd, Q):
        """qddot (6,) at q, qd (6,) under Q (6,) [N, N m]."""
        pose = self.pose_of(q)
        self.nfev += 1
        return dynamics.forward_dynamics(self.p, pose, qd, Q, q=q, **self._added_kw())

    def _added_kw(self):
        return {} if self.added is None else {"added_inertia": self.added}

    def margin(self, q):
        """Smallest distance to a singularity minus the tolerance (event function)."""
        m = kinematics.singularity_measures(self.p, self.pose_of(q), q)
        return min(np.min(np.abs(m["type1"])), abs(float(m["type2"])),
                   abs(float(m["euler"]))) - self.tol

    def rhs(self, t0, Q0, dQ):
        """dy/dt (t, y) -> (12,) on one interval, forces Q0 + dQ (t - t0) (linear)."""
        def rhs(tt, yy):
            return np.concatenate([yy[6:], self.accel(yy[:6], yy[6:], Q0 + dQ * (tt - t0))])
        return rhs

    def event(self):
        """The terminal event function (t, y) -> margin of solve_ivp."""
        def event(_, yy):
            return self.margin(yy[:6])
        event.terminal = True
        return event

    def recover(self, q, qd, Q, guess):
        """Poses (N, 6) and qddot (N, 6) at the samples: forward kinematics along q from
        ``guess`` (the pose of q[0]) and the accelerations under Q (N, 6)."""
        pose = kinematics.forward_kinematics_trajectory(self.p, q, guess=guess)
        return pose, dynamics.forward_dynamics(self.p, pose, qd, Q, q=q, **self._added_kw())


def _fk_failure(p, q, guess):
    """The error of the reference forward kinematics of q (6,) from guess (6,), where the
    compiled one failed (the same Newton iteration: it fails too, with the located message)."""
    try:
        kinematics.forward_kinematics(p, np.asarray(q, dtype=float)[:6], guess)
    except ConvergenceError as exc:
        return exc
    return ConvergenceError(   # pragma: no cover - the two iterations differ by round-off only
        "forward kinematics failed at the configuration (compiled path)")


class _CompiledModel(_Model):
    """The same model through the compiled kernels of :mod:`pp3rss.fast`.

    The right-hand side is one kernel call (forward kinematics from ``pose``, which the kernel
    updates in place, then qddot = M^-1 (Q - h)) that returns the 12-vector derivative; the
    event is one kernel call too.  Failures are reported with the same exceptions as the numpy
    model (forward kinematics: ConvergenceError).
    """

    backend = "numba"

    def __init__(self, robot, pose0, tol, fast, added=None):
        self.robot = robot
        self.p = robot.params
        self.pose = np.array(pose0, dtype=float)      # updated in place by the kernels
        self.tol = tol
        self.fast = fast
        self.added = added
        self.cst = fast.constants(self.p) if added is None else \
            fast.layout.with_added_inertia(fast.constants(self.p), added)
        self.status = np.zeros(2, dtype=np.int64)      # [status of the last call, rhs calls]

    @property
    def nfev(self):
        """Right-hand sides evaluated (counted by the kernel)."""
        return int(self.status[1])

    def pose_of(self, q):
        pose, st = self.fast.forward_kinematics(self.p, q, self.pose)
        if st:
            raise _fk_failure(self.p, q, self.pose)
        self.pose[:] = pose
        return self.pose

    def accel(self, q, qd, Q):
        out = self.rhs(0.0, np.asarray(Q, dtype=float), np.zeros(6))(
            0.0, np.concatenate([np.asarray(q, dtype=float), np.asarray(qd, dtype=float)]))
        return out[6:]

    def margin(self, q):
        y = np.zeros(12)
        y[:6] = q
        return self.event()(0.0, y)

    def rhs(self, t0, Q0, dQ):
        kernel, cst, pose, status = self.fast.joint.rhs, self.cst, self.pose, self.status
        Q0 = np.ascontiguousarray(Q0, dtype=float)
        dQ = np.ascontiguousarray(dQ, dtype=float)
        t0 = float(t0)
        p = self.p

        def rhs(tt, yy):
            out = kernel(cst, yy, tt, t0, Q0, dQ, pose, status)
            if status[0]:
                if status[0] & self.fast.NO_FK:
                    raise _fk_failure(p, yy, pose)
                raise np.linalg.LinAlgError("Singular matrix")   # M (q) not invertible
            return out
        return rhs

    def event(self):
        kernel, cst, pose, status, tol = self.fast.joint.margin, self.cst, self.pose, self.status, \
            float(self.tol)
        p = self.p

        def event(_, yy):
            m = kernel(cst, yy, pose, tol, status)
            if status[0]:
                raise _fk_failure(p, yy, pose)
            return m
        event.terminal = True
        return event

    def recover(self, q, qd, Q, guess):
        pose, k = self.fast.forward_kinematics_trajectory(self.p, q, guess)
        if k >= 0:     # the reference raises the located error
            return super().recover(q, qd, Q, guess)
        arrs = [np.ascontiguousarray(x, dtype=float) for x in (pose, q, qd, Q)]
        qdd = np.empty(arrs[0].shape)
        status = np.zeros(arrs[0].shape[0], dtype=np.int64)
        self.fast.joint.fd_batch(self.cst, *arrs, qdd, status)
        if np.any(status):
            qdd = dynamics.forward_dynamics(self.p, pose, qd, Q, q=q, **self._added_kw())
        return pose, qdd


def _model(robot, pose0, tol, backend, added=None):
    """The compiled model if ``backend`` allows it and numba imports, else the numpy one;
    ``added`` (6,): inertia added to M's diagonal (None: none)."""
    fast = backend_module(getattr(robot, "backend", "auto") if backend is None else backend)
    if fast is None:
        m = _Model(robot, pose0, tol)
        m.added = added
        return m
    return _CompiledModel(robot, pose0, tol, fast, added)


#: intervals integrated per call of the compiled loop (between progress reports)
_CHUNK = 2048


def simulate(robot, t, Q, q0, qdot0, rtol=1e-9, atol=1e-12, method="RK45",
             guess=None, singularity_tol=None, progress=None, backend=None,
             integrator="auto", rotor_inertia=False) -> Simulation:
    """Integrate the robot's motion under actuator forces.

    Parameters
    ----------
    robot : :class:`~pp3rss.robot.Robot`
    t : (N,) sample times [s], strictly increasing, N >= 2
    Q : (N, 6) actuator forces [N, N m] at the samples; linear in between
    q0, qdot0 : (6,) initial joint coordinates and rates at t[0]
    rtol, atol : tolerances of the adaptive integrator (atol in SI units of q and q-dot)
    method : a scipy.integrate.solve_ivp Runge-Kutta method ("DOP853", "RK45", "Radau", ...)
    guess : pose (6,) from which the forward kinematics of q0 starts (default: home with the
        yaw read from q0's theta_i, :func:`pp3rss.kinematics.fk_guess`)
    singularity_tol : in [0, 1): stop with :class:`SingularityError` when a state comes this
        close to a singularity (default the robot's ``singularity_tol``; 0 never stops early)
    progress : optional callable(fraction) called as the integration proceeds
    backend : None (``robot.backend``), "auto" (compiled :mod:`pp3rss.fast` if numba imports,
        else numpy), "numba" or "numpy"; both give the same motion to the integrator's tolerance
    integrator : "auto" (the compiled loop for RK45 on the compiled backend, else scipy),
        "compiled" (RK45 only, compiled backend) or "scipy" (``solve_ivp`` per sample interval)
    rotor_inertia : add the drives' reflected rotor inertia ratio^2 J_r to M's diagonal; Q is
        then each drive's force before its rotor, Q_joint + ratio^2 J_r q-ddot (module doc)

    Returns
    -------
    Simulation
        ``stats["backend"]`` and ``stats["integrator"]`` say which were used.

    Raises
    ------
    SingularityError, ConvergenceError
        :class:`SingularityError` (naming the time) when the motion approaches a singular or
        unreachable configuration or where M(q) is singular, :class:`ConvergenceError` if the
        integrator fails; either carries the motion up to the stop as ``exc.simulation`` (a
        :class:`Simulation` of the samples before the stop and, for a singularity, the state at
        the stop time; None if even that cannot be recovered; ``stats["stopped"]`` gives time
        and reason) and ``exc.stop_time``.

    Notes
    -----
    Accuracy (open loop): the forces are known at the samples only and taken as linear in
    between, so the motion differs from the one the forces were computed for by O(dt) where
    the forces jump between samples (e.g. the bang-coast-bang accelerations of trapezoidal
    profiles) and O(dt^2) where they are smooth, dt the sample interval; the integrator's own
    error (rtol, atol) is far below that by default.
    """
    from scipy.integrate import solve_ivp

    t = np.asarray(t, dtype=float)
    Q = np.asarray(Q, dtype=float)
    if t.ndim != 1 or t.size < 2 or Q.shape != (t.size, 6) or not np.all(np.diff(t) > 0):
        raise InputError("simulate needs strictly increasing times t (N >= 2) and forces "
                         "Q (N, 6)")
    for name, value in (("rtol", rtol), ("atol", atol)):
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"{name} must be a positive number, got {value!r}")
    bad = np.flatnonzero(~np.all(np.isfinite(Q), axis=-1))
    if bad.size:
        raise InputError(f"forces are not finite at sample {bad[0]} (t = {t[bad[0]]:.6g} s)")
    for name, v in (("q0", q0), ("qdot0", qdot0)):
        v = np.asarray(v, dtype=float)
        if v.shape != (6,) or not np.all(np.isfinite(v)):
            raise InputError(f"the initial q and q-dot must be 6 finite numbers each: {name} "
                             f"has shape {v.shape}" + ("" if v.shape != (6,) else
                                                       f" and values {v.tolist()}"))
    y0 = np.concatenate([np.asarray(q0, dtype=float), np.asarray(qdot0, dtype=float)])
    tol = robot.singularity_tol if singularity_tol is None else singularity_tol
    try:
        tol = float(tol)
    except (TypeError, ValueError):
        tol = np.nan
    if not (np.isfinite(tol) and 0 <= tol < 1):
        raise InputError(f"singularity_tol must be a number in [0, 1), got {singularity_tol!r}")
    if integrator not in ("auto", "compiled", "scipy"):
        raise InputError(f"unknown integrator {integrator!r} (auto, compiled or scipy)")
    added = None
    if rotor_inertia:
        from .drives import has_drives, reflected_inertia
        if not has_drives(robot.params):
            raise InputError(f"{robot.params.source}: rotor_inertia needs [drives.*] tables in "
                             "the robot file (it has none)")
        added = reflected_inertia(robot.params)
    pose0 = kinematics.fk_guess(robot.params, y0[:6]) if guess is None else guess
    model = _model(robot, pose0, tol, backend, added)
    compiled = model.backend == "numba" and method == "RK45" and integrator != "scipy"
    if integrator == "compiled" and not compiled:
        raise InputError("integrator 'compiled' runs RK45 on the compiled backend: "
                         f"got method {method!r}, backend {model.backend!r}")
    try:
        pose_start = np.array(model.pose_of(y0[:6]), dtype=float)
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
    event = model.event()

    def stop(exc, k, te=None, ye=None):
        """Attach the motion up to the stop (samples 0..k and, if given, the state ye at the
        stop time te) to ``exc`` as ``exc.simulation``, and return it to be raised."""
        rows_t, rows_y, rows_Q = t[:k + 1], y[:k + 1], Q[:k + 1]
        if te is not None and te > t[k]:
            Qe = Q[k] + (Q[k + 1] - Q[k]) * (te - t[k]) / (t[k + 1] - t[k])
            rows_t = np.append(rows_t, te)
            rows_y = np.vstack([rows_y, ye])
            rows_Q = np.vstack([rows_Q, Qe])
        stats = {"steps": nsteps + int(counts[2]), "rhs_evaluations": nfev(),
                 "wall_time": _time.perf_counter() - wall,
                 "simulated_time": float(rows_t[-1] - t[0]), "rtol": rtol, "atol": atol,
                 "method": method, "backend": model.backend, "integrator": label,
                 "rotor_inertia": added is not None,
                 "stopped": {"time": float(rows_t[-1]), "reason": str(exc)}}
        for n in ((rows_t.size, k + 1) if rows_t.size > k + 1 else (k + 1,)):
            try:
                exc.simulation = _finish(robot, model, rows_t[:n], rows_y[:n], rows_Q[:n],
                                         pose_start, stats)
                break
            except Pp3rssError:      # the last state cannot be recovered: one sample less
                exc.simulation = None
        exc.stop_time = float(rows_t[-1])
        return exc

    label = "compiled RK45" if compiled else f"scipy solve_ivp {method}"
    counts = np.zeros(4, dtype=np.int64)       # compiled loop: code, interval, steps, rhs

    def nfev():
        return int(counts[3]) + model.nfev

    if compiled:
        nsteps, recovered = _run_compiled(model, t, Q, y, rtol, atol, tol, counts, stop,
                                          progress)
        wall = _time.perf_counter() - wall
        stats = {"steps": nsteps, "rhs_evaluations": nfev(), "wall_time": wall,
                 "simulated_time": float(t[-1] - t[0]), "rtol": rtol, "atol": atol,
                 "method": method, "backend": model.backend, "integrator": label,
                 "rotor_inertia": added is not None}
        return _finish(robot, model, t, y, Q, pose_start, stats, recovered)

    for k in range(N - 1):
        t0, t1 = t[k], t[k + 1]
        Q0, dQ = Q[k], (Q[k + 1] - Q[k]) / (t1 - t0)
        try:
            sol = solve_ivp(model.rhs(t0, Q0, dQ), (t0, t1), y[k], method=method, rtol=rtol,
                            atol=atol, events=event)
        except ConvergenceError:
            raise stop(SingularityError(
                f"simulation stopped between t = {t0:.6g} s and {t1:.6g} s: the configuration "
                "left the workspace (forward kinematics has no solution)"), k) from None
        except np.linalg.LinAlgError:
            raise stop(SingularityError(
                f"simulation stopped between t = {t0:.6g} s and {t1:.6g} s: the mass matrix "
                "M(q) is singular or not finite there (the configuration reached a "
                "singularity)"), k) from None
        if sol.status == 1:
            te = sol.t_events[0][0]
            raise stop(SingularityError(
                f"simulation stopped at t = {te:.6g} s: the motion reached a configuration "
                f"within {tol:g} of a singularity (forces cannot drive it further)",
                time=float(te)), k, te, sol.y_events[0][0])
        if sol.status != 0:
            raise stop(ConvergenceError(f"integration failed between t = {t0:.6g} s and "
                                        f"{t1:.6g} s: {sol.message}"), k)
        y[k + 1] = sol.y[:, -1]
        nsteps += sol.t.size - 1
        if progress is not None and (k % 100 == 0 or k == N - 2):
            progress((k + 1) / (N - 1))
    wall = _time.perf_counter() - wall
    stats = {"steps": nsteps, "rhs_evaluations": nfev(), "wall_time": wall,
             "simulated_time": float(t[-1] - t[0]), "rtol": rtol, "atol": atol,
             "method": method, "backend": model.backend, "integrator": label,
             "rotor_inertia": added is not None}
    return _finish(robot, model, t, y, Q, pose_start, stats)


def _run_compiled(model, t, Q, y, rtol, atol, tol, counts, stop, progress):
    """Integrate y (N, 12) (row 0 given) over the samples t (N,) under the forces Q (N, 6),
    linear in between, by the compiled RK45 loop (:func:`pp3rss.fast.integrate.rk45`), in
    chunks of :data:`_CHUNK` intervals between progress reports.  Stops raise the errors of
    the scipy path (through ``stop``).  Returns the number of accepted steps and the poses and
    q-ddot (N, 6) of the samples, found by the loop itself (its last stage's forward
    kinematics and derivative at each sample)."""
    integ = model.fast.integrate
    N = t.size
    Q0 = np.ascontiguousarray(Q[:-1])
    dQ = np.ascontiguousarray(np.diff(Q, axis=0) / np.diff(t)[:, None])
    jump = np.zeros(N - 1, dtype=np.bool_)
    f = np.zeros(12)
    hstate = np.zeros(2)
    ev = np.zeros(13)
    poses, qdd = np.empty((N, 6)), np.empty((N, 6))
    for k0 in range(0, N - 1, _CHUNK):
        k1 = min(N - 1, k0 + _CHUNK)
        code = integ.rk45(model.cst, t, Q0, dQ, jump, k0, k1, y, f, hstate, float(rtol),
                          float(atol), float(model.tol), model.pose, ev, counts, poses, qdd)
        if code != integ.OK:
            k = int(counts[1])
            t0, t1 = t[k], t[k + 1]
            if code == integ.EVENT:
                te = float(ev[0])
                raise stop(SingularityError(
                    f"simulation stopped at t = {te:.6g} s: the motion reached a configuration "
                    f"within {model.tol:g} of a singularity (forces cannot drive it further)",
                    time=te), k, te, ev[1:].copy())
            if code == integ.FAIL_FK:
                raise stop(SingularityError(
                    f"simulation stopped between t = {t0:.6g} s and {t1:.6g} s: the "
                    "configuration left the workspace (forward kinematics has no solution)"), k)
            if code == integ.FAIL_SINGULAR:
                raise stop(SingularityError(
                    f"simulation stopped between t = {t0:.6g} s and {t1:.6g} s: the mass "
                    "matrix M(q) is singular or not finite there (the configuration reached a "
                    "singularity)"), k)
            raise stop(ConvergenceError(
                f"integration failed between t = {t0:.6g} s and {t1:.6g} s: Required step "
                "size is less than spacing between numbers."), k)
        if progress is not None:
            progress(k1 / (N - 1))
    return int(counts[2]), (poses, qdd)


def _finish(robot, model, t, y, Q, pose_start, stats, recovered=None):
    """The :class:`Simulation` of the joint states y (N, 12) at times t (N,) under Q (N, 6):
    poses by forward kinematics from ``pose_start``, accelerations (or both as ``recovered``
    (pose, qddot) (N, 6) each), Euler-angle rates."""
    q, qd = y[:, :6], y[:, 6:]
    try:
        pose, qdd = model.recover(q, qd, Q, pose_start) if recovered is None else recovered
    except np.linalg.LinAlgError:   # pragma: no cover - the steps passed, so M was regular
        raise SingularityError("simulation finished but the mass matrix M(q) is singular at a "
                               "sample") from None
    if recovered is not None and getattr(model, "fast", None) is not None:
        # the compiled loop's samples: the Euler-angle rates by the compiled kernel too (the
        # same closures and formulas as the reference below)
        arrs = [np.ascontiguousarray(x, dtype=float) for x in (pose, q, qd, qdd)]
        pd, pdd = np.empty_like(arrs[0]), np.empty_like(arrs[0])
        model.fast.joint.task_rates_batch(model.cst, *arrs, pd, pdd)
        if np.all(np.isfinite(pd)) and np.all(np.isfinite(pdd)):
            return Simulation(t, q, qd, qdd, Motion(t, pose, pd, pdd, name="simulated"), stats)
    s = kinematics.state_from_joint(robot.params, pose, qd, qdd, q=q)
    pd, pdd = kinematics.task_rates(s)
    return Simulation(t, q, qd, qdd, Motion(t, pose, pd, pdd, name="simulated"), stats)
