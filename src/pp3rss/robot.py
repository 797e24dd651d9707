"""The :class:`Robot`: parameters plus every analysis, as methods with SI inputs and outputs."""
from __future__ import annotations

import numpy as np

from . import dynamics, kinematics
from .admissibility import evaluate as admissibility_of
from .backend import backend_module
from .kinematics import SINGULARITY_TOL
from .errors import (ConvergenceError, InputError, SingularityError, describe_samples,
                     relocated)
from .params import RobotParams, load_toml, paper_params


def _check_shapes(**arrays):
    """Each argument must broadcast as (..., 6) (a configuration, pose or q, must be (..., 6))
    and all must broadcast together; raise :class:`InputError` naming them and their
    shapes."""
    for name, a in arrays.items():
        shape = np.shape(a)
        if name in ("pose", "q"):
            ok = len(shape) > 0 and shape[-1] == 6
        else:
            ok = len(shape) == 0 or shape[-1] in (1, 6)
        if not ok:
            raise InputError(f"{name} must have shape (..., 6), got shape {shape}")
    shapes = {name: np.shape(a) for name, a in arrays.items()}
    if len(shapes) > 1:
        try:
            np.broadcast_shapes(*shapes.values())
        except ValueError:
            raise InputError("the batch shapes of " + ", ".join(
                f"{n} {s}" for n, s in shapes.items()) + " do not broadcast together (give "
                "the same leading dimensions, or 1 where one value serves every sample)") \
                from None


def _check_finite(time=None, **arrays):
    """Raise :class:`InputError` naming the first argument, sample and component that is not
    finite (a NaN rate or force would otherwise give NaN results silently)."""
    from .errors import raise_nonfinite
    for name, a in arrays.items():
        a = np.asarray(a, dtype=float)
        if not np.all(np.isfinite(a)):
            raise_nonfinite(name, a, time=time if a.ndim >= 2 else None)


#: a configuration whose smallest singularity measure (|n_i . (e3 x u_i)|, |det W| / b^3,
#: |cos(pitch)|) is below this is "at" a singularity when a result comes out non-finite there
AT_SINGULARITY = 1e-8


def answer(p, what, out, config_pose, config_q=None, time=None, trail=1, **inputs):
    """``out`` if every entry is finite, else the located error: a non-finite input (named),
    a singular configuration (:class:`SingularityError` naming the kind), or an overflow of
    double precision (:class:`InputError` naming the largest input).

    p : RobotParams; what : the quantity, for the message; out : (..., *trail dims) result;
    config_pose : (..., 6) the configuration; config_q : (..., 6) its joint coordinates
    (optional); time :
    (N,) sample times [s] naming samples; trail : number of trailing non-batch axes of out;
    inputs : the arguments, by name.
    """
    out = np.asarray(out)
    finite = np.isfinite(out)
    if np.all(finite):
        return out
    _check_finite(time, **inputs)
    batch = out.shape[:out.ndim - trail]
    bad = ~finite.reshape(batch + (-1,)).all(axis=-1)
    idx = np.argwhere(bad) if bad.ndim else np.zeros((1, 0), dtype=int)
    first = tuple(idx[0])
    where = "the state" if not batch else describe_samples(idx, time)
    pose1 = np.broadcast_to(np.asarray(config_pose, dtype=float), batch + (6,))[first]
    q1 = None if config_q is None else np.broadcast_to(np.asarray(config_q, dtype=float),
                                                       batch + (6,))[first]
    with np.errstate(all="ignore"):
        m = kinematics.singularity_measures(p, pose1, q1)
    kinds = kinematics.singularity_kinds(m, AT_SINGULARITY)
    if kinds:
        raise SingularityError(f"{what}: not finite at {where}, a singular configuration: "
                               f"{kinds}", samples=idx)
    name, value = max(((n, float(np.max(np.abs(np.broadcast_to(
        np.asarray(a, dtype=float), batch + np.shape(a)[-1:])[first]))))
        for n, a in inputs.items()), key=lambda nv: nv[1], default=("input", np.nan))
    raise InputError(f"{what}: overflow of double precision at {where} ({name} reaches "
                     f"{value:.3g}): inputs too large")


#: numpy's floating-point warnings off where :func:`answer` checks the result (a decorator;
#: as a context manager an errstate object can be entered only once, so ``with`` makes its own)
_quiet = np.errstate(over="ignore", invalid="ignore", divide="ignore")


class Robot:
    """A PP-(3RSS-PS) robot.

    Build with :meth:`paper` (Table 2 of the paper), :meth:`from_toml` or from
    :class:`~pp3rss.params.RobotParams`.  Poses are (..., 6) arrays ``x, y, z, roll, pitch, yaw``
    [m, rad] (ZYX Euler angles, eq. 2); joint coordinates are (..., 6) arrays
    ``q_x, q_y, q_z, theta_1, theta_2, theta_3`` [m, rad]; generalized forces are (..., 6) arrays
    ``F_x, F_y, F_z, tau_1, tau_2, tau_3`` [N, N m].  Every method broadcasts over leading batch
    dimensions.
    """

    def __init__(self, params: RobotParams, singularity_tol: float = SINGULARITY_TOL):
        self.params = params
        tol = float(singularity_tol)
        if not (np.isfinite(tol) and 0 <= tol < 1):
            raise InputError(f"singularity tolerance must be a number in [0, 1), got {tol!r}")
        self.singularity_tol = tol

    @classmethod
    def paper(cls, **kw) -> "Robot":
        """The paper's robot (Table 2; piston mass 1 kg and g = 9.81 m/s^2 assumed)."""
        return cls(paper_params(), **kw)

    @classmethod
    def from_toml(cls, path, **kw) -> "Robot":
        """Load a robot file (robot-model.md format); errors name the file and the key."""
        return cls(load_toml(path), **kw)

    def __repr__(self):
        return f"Robot({self.params.source!r})"

    def in_mode(self, branches) -> "Robot":
        """This robot in the working mode ``branches`` (3,) of +1/-1 (the same robot if that is
        its own mode; None: its own): same parameters otherwise, same singularity tolerance
        and backend."""
        if branches is None:
            return self
        b = np.asarray(branches, dtype=float)
        if b.shape == (3,) and np.array_equal(b, self.params.branches):
            return self
        other = type(self)(self.params.replace(branches=b), singularity_tol=self.singularity_tol)
        other.backend = self.backend
        return other

    @property
    def limits(self):
        """The robot file's ``[limits.*]`` tables (:class:`~pp3rss.params.Group`; a limit not
        given is None; the paper robot has none)."""
        return self.params.limits

    def admissibility(self, pose, q=None):
        """Margins of every limit, reach and singularity at poses (..., 6), with this robot's
        singularity tolerance: :func:`pp3rss.admissibility.evaluate` (``.admissible`` (...),
        ``.margin`` (..., K), ``.names``, ``.binding``)."""
        return admissibility_of(self.params, pose, q=q, tol=self.singularity_tol)

    # --- kinematics ---------------------------------------------------------------------------
    #
    # Every method checks its arguments (shape (..., 6), finite: InputError naming the argument,
    # sample and component) and answers finite numbers or raises the located error (see
    # :func:`answer`): no NaN is ever returned silently.  Every method that maps through W^-1,
    # k_i^-1 or E^-1 (the Jacobian, rates, mass matrix, bias and gravity forces, forward
    # dynamics, energies, states) takes ``check=True``: configurations within
    # ``singularity_tol`` of a type I, type II or Euler-angle singularity raise
    # :class:`~pp3rss.errors.SingularityError` naming the sample and the kind (there the
    # results are finite but meaningless, e.g. M with entries of 1e34); ``check=False``
    # answers anyway (for studying singularities) and still never returns NaN silently.

    @property
    def home(self):
        """Home pose (6,) [m, rad]."""
        return self.params.home

    def _inputs(self, time=None, **arrays):
        _check_shapes(**arrays)
        _check_finite(time, **arrays)

    def inverse_kinematics(self, pose, branches=None, theta_ref=None, continuous=False,
                           time=None):
        """Joint coordinates (..., 6) of poses (..., 6), eqs. 4-8; see
        :func:`pp3rss.kinematics.inverse_kinematics`."""
        self._inputs(time, pose=pose)
        return kinematics.inverse_kinematics(self.params, pose, branches=branches,
                                             theta_ref=theta_ref, continuous=continuous,
                                             time=time)

    def forward_kinematics(self, q, guess=None, branches=None):
        """Pose (..., 6) from joint coordinates (..., 6), Newton from ``guess`` (default: home
        with the yaw read from theta_i, :func:`pp3rss.kinematics.fk_guess`)."""
        self._inputs(q=q)
        if guess is not None:
            _check_finite(guess=guess)
        return kinematics.forward_kinematics(self.params, q, guess, branches=branches)

    def forward_kinematics_trajectory(self, q, guess=None, branches=None, time=None):
        """Forward kinematics along a motion q (N, ..., 6), each sample from the previous one
        (``time`` (N,) [s] only names a failing sample)."""
        self._inputs(time, q=q)
        if guess is not None:
            _check_finite(guess=guess)
        q = np.asarray(q, dtype=float)
        own = branches is None or np.array_equal(np.asarray(branches, float), self.params.branches)
        fast = backend_module(self.backend) if own and q.ndim == 2 else None
        if fast is None or q.shape[0] == 0:
            return kinematics.forward_kinematics_trajectory(self.params, q, guess,
                                                            branches=branches, time=time)
        # compiled, each sample from the extrapolation of the two before (the reference's
        # rule); from a failing sample k on, the reference takes over from the same guess and
        # names the sample (or, converging where the kernel did not, carries on)
        pose, k = fast.forward_kinematics_trajectory(self.params, q, guess)
        if k < 0:
            return pose
        g = (guess if guess is not None else None) if k == 0 else \
            (pose[0] if k == 1 else 2.0 * pose[k - 1] - pose[k - 2])
        try:
            rest = kinematics.forward_kinematics_trajectory(
                self.params, q[k:], g, branches=branches,
                time=None if time is None else np.asarray(time)[k:])
        except ConvergenceError as exc:
            raise relocated(exc, k) from None
        pose[k:] = rest
        return pose

    def reach_margin(self, pose):
        """sqrt(E1^2 + E2^2) - |E3| per leg (..., 3) [m^2]; negative where unreachable."""
        self._inputs(pose=pose)
        return kinematics.reach_margin(self.params, pose)

    def _singular(self, check, pose, q, time=None):
        """With ``check``: raise the located SingularityError for configurations (pose, q)
        within ``singularity_tol`` of a singularity (:meth:`check_singularity`)."""
        if check:
            self.check_singularity(pose, q=q, time=time)

    @_quiet
    def jacobian(self, pose, branches=None, time=None, check=True):
        """J (..., 6, 6) with [x-dot, y-dot, z-dot, Omega] = J q-dot (eqs. 9-11), in the working
        mode ``branches`` (default the robot's).  Raises :class:`SingularityError` at a type II
        singularity (J2 singular), naming the sample, and with ``check`` within
        ``singularity_tol`` of any singularity."""
        q = self.inverse_kinematics(pose, branches=branches, time=time)
        self._singular(check, pose, q, time)
        J1, J2 = kinematics.jacobian_matrices(self.params, pose, q=q)
        singular = np.linalg.det(J2) == 0          # LU with a zero pivot: solve would raise
        J = np.linalg.solve(np.where(singular[..., None, None], np.eye(6), J2), J1)
        J[singular] = np.nan                       # named by answer() below
        return answer(self.params, "the Jacobian", J, pose, q, time, trail=2, pose=pose)

    def singularity_measures(self, pose, q=None, branches=None):
        """dict of type1 (..., 3), type2 (...), cond (...), euler (...) of the configuration
        (pose (..., 6), in the working mode given by q (..., 6), or by ``branches``, default the
        robot's); see :func:`pp3rss.kinematics.singularity_measures` (``cond`` is the condition
        number of W^-1 diag(k_i), the orientation part of the Jacobian, not of J)."""
        if q is None:
            q = self.inverse_kinematics(pose, branches=branches)
        else:
            self._inputs(pose=pose, q=q)
        return kinematics.singularity_measures(self.params, pose, q)

    @_quiet
    def joint_rates(self, pose, pose_dot, pose_ddot, time=None, check=True):
        """(q, qdot, qddot), each (..., 6), of a platform motion (eqs. 9-13); ``check`` as
        :meth:`state`."""
        s = self.state(pose, pose_dot, pose_ddot, time=time, check=check)
        return s.q, s.qd, s.qdd

    @_quiet
    def task_rates(self, pose, qdot, qddot, time=None, check=True):
        """(pose_dot, pose_ddot) (..., 6) in Euler-angle rates from joint rates at a pose;
        ``check`` as :meth:`state`."""
        fast = backend_module(self.backend) if check else None
        if fast is not None:
            r = fast.task_rates(self.params, pose, qdot, qddot, tol=self.singularity_tol)
            if r is not None:
                return r
            # not (N, 6), or a flagged state: the reference below names it
        s = self.joint_state(pose, qdot, qddot, time=time, check=check)
        out = kinematics.task_rates(s)
        answer(self.params, "the Euler-angle rates", np.concatenate(out, axis=-1), pose, s.q,
               time, pose=pose, qdot=qdot, qddot=qddot)
        return out

    def state(self, pose, pose_dot, pose_ddot, time=None, check=True):
        """Motion of every body (:class:`pp3rss.kinematics.State`) from a platform motion.
        With ``check``, configurations within ``singularity_tol`` of a singularity raise
        :class:`SingularityError` naming the sample (the rates divide by k_i and solve with
        W)."""
        return self._state(kinematics.state_from_task, "the joint rates", ("qd", "qdd"), time,
                           check, pose, pose_dot=pose_dot, pose_ddot=pose_ddot)

    def joint_state(self, pose, qdot, qddot, time=None, check=True):
        """Motion of every body from the configuration (pose) and joint rates; ``check`` as
        :meth:`state`."""
        return self._state(kinematics.state_from_joint, "the platform's angular velocity",
                           ("Omega", "Omega_dot"), time, check, pose, qdot=qdot, qddot=qddot)

    @_quiet
    def _state(self, build, what, fields, time, check, pose, **rates):
        """A :class:`~pp3rss.kinematics.State` by ``build`` (state_from_task or _joint) from the
        pose and two rates, checked: its ``fields`` must come out finite (:func:`answer`)."""
        self._inputs(time, pose=pose, **rates)
        q = self.inverse_kinematics(pose, time=time)
        self._singular(check, pose, q, time)
        s = build(self.params, pose, *rates.values(), q=q)
        answer(self.params, what, np.concatenate([getattr(s, f) for f in fields], axis=-1),
               pose, q, time, pose=pose, **rates)
        return s

    def check_singularity(self, pose, q=None, time=None, tol=None):
        """Raise :class:`~pp3rss.errors.SingularityError` for states too close to singular."""
        return kinematics.check_singularity(self.params, pose, q=q, time=time,
                                            tol=self.singularity_tol if tol is None else tol)

    # --- dynamics -----------------------------------------------------------------------------

    #: Inverse-dynamics backend: "auto" (compiled :mod:`pp3rss.fast` if numba imports, else
    #: numpy), "numba" (compiled, error if numba is missing) or "numpy" (the reference model).
    backend = "auto"

    def inverse_dynamics(self, pose, pose_dot, pose_ddot, check=True, time=None, backend=None):
        """Actuator forces Q (..., 6) [N, N m] to follow a platform motion (eq. 16).

        pose, pose_dot, pose_ddot : (..., 6) [m, rad], [m/s, rad/s], [m/s^2, rad/s^2]
        (Euler-angle rates).  With ``check``, states within ``singularity_tol`` of a
        singularity raise :class:`~pp3rss.errors.SingularityError` naming the sample.
        ``backend`` : None (``self.backend``), "auto", "numba" or "numpy"; the compiled path
        agrees with the numpy reference to round-off, and any unreachable, too-singular or
        non-finite sample goes through the reference, which raises the located error.
        """
        fast = backend_module(self.backend if backend is None else backend)
        if fast is not None:
            Q = fast.inverse_dynamics(self.params, pose, pose_dot, pose_ddot,
                                      tol=self.singularity_tol, check=check)
            if Q is not None:
                return Q
            # a flagged sample (or bad input): the reference below raises the exact error
        # the reference path; the compiled one flags bad shapes and non-finite results, so only
        # here are the inputs checked, to name a bad argument instead of crashing or NaN
        self._inputs(time, pose=pose, pose_dot=pose_dot, pose_ddot=pose_ddot)
        q = kinematics.inverse_kinematics(self.params, pose, time=time)
        if check:
            self.check_singularity(pose, q=q, time=time)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            Q = dynamics.inverse_dynamics(self.params, pose, pose_dot, pose_ddot, q=q)
        return answer(self.params, "the inverse dynamics", Q, pose, q, time, pose=pose,
                      pose_dot=pose_dot, pose_ddot=pose_ddot)

    @_quiet
    def inverse_dynamics_joint(self, pose, qdot, qddot, check=True):
        """Q (..., 6) from the configuration (pose (..., 6)) and joint rates (..., 6)."""
        self._inputs(pose=pose, qdot=qdot, qddot=qddot)
        q = self.inverse_kinematics(pose)
        self._singular(check, pose, q)
        Q = dynamics.inverse_dynamics_joint(self.params, pose, qdot, qddot, q=q)
        return answer(self.params, "the inverse dynamics", Q, pose, q, pose=pose, qdot=qdot,
                      qddot=qddot)

    @_quiet
    def mass_matrix(self, pose, check=True):
        """Joint-space mass matrix M(q) (..., 6, 6), configuration given by the pose; with
        ``check`` a configuration within ``singularity_tol`` of a singularity raises
        :class:`SingularityError` (M divides by k_i and solves with W)."""
        q = self.inverse_kinematics(pose)
        self._singular(check, pose, q)
        return answer(self.params, "the mass matrix", dynamics.mass_matrix(self.params, pose, q=q),
                      pose, q, trail=2, pose=pose)

    @_quiet
    def bias_forces(self, pose, qdot, check=True):
        """h(q, qdot) (..., 6) with Q = M qddot + h (velocity terms and gravity); ``check`` as
        :meth:`mass_matrix`."""
        self._inputs(pose=pose, qdot=qdot)
        q = self.inverse_kinematics(pose)
        self._singular(check, pose, q)
        return answer(self.params, "the bias forces",
                      dynamics.bias_forces(self.params, pose, qdot, q=q), pose, q, pose=pose,
                      qdot=qdot)

    @_quiet
    def gravity_forces(self, pose, check=True):
        """Actuator forces (..., 6) that hold the robot at rest at a pose; ``check`` as
        :meth:`mass_matrix`."""
        q = self.inverse_kinematics(pose)
        self._singular(check, pose, q)
        return answer(self.params, "the gravity forces",
                      dynamics.gravity_forces(self.params, pose, q=q), pose, q, pose=pose)

    @_quiet
    def forward_dynamics(self, q, qdot, Q, guess=None, check=True):
        """Joint accelerations qddot (..., 6) under actuator forces Q (..., 6) at state (q, qdot).

        The pose of q is found by forward kinematics from ``guess`` (a pose, default home with
        the yaw read from theta_i).  Raises :class:`SingularityError` where M is singular, and
        with ``check`` within ``singularity_tol`` of any singularity.
        """
        self._inputs(q=q, qdot=qdot, Q=Q)
        pose = self.forward_kinematics(q, guess=guess)
        q = np.asarray(q, dtype=float)
        self._singular(check, pose, q)
        try:
            qdd = dynamics.forward_dynamics(self.params, pose, qdot, Q, q=q)
        except np.linalg.LinAlgError:     # M exactly singular somewhere in the batch
            qdd = np.full(np.broadcast_shapes(pose.shape, np.shape(qdot), np.shape(Q)), np.nan)
        return answer(self.params, "the forward dynamics", qdd, pose, q, q=q, qdot=qdot, Q=Q)

    @_quiet
    def energy(self, pose, pose_dot, check=True):
        """(T, V) (...) [J]: kinetic and potential energy of a moving robot; ``check`` as
        :meth:`state`."""
        pose = np.asarray(pose, dtype=float)
        s = self.state(pose, pose_dot, np.zeros(pose.shape), check=check)
        T, V = dynamics.kinetic_energy(self.params, s), dynamics.potential_energy(self.params, s)
        answer(self.params, "the energy", np.stack(np.broadcast_arrays(T, V), axis=-1), s.pose,
               s.q, pose=pose, pose_dot=pose_dot)
        return T, V
