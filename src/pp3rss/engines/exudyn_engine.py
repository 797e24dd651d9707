"""Independent check of the Gibbs-Appell model with Exudyn (redundant coordinates, index-3 DAE).

Exudyn is the open analogue of MSC-ADAMS that the paper used (Table 3): every body is a free
rigid body (Euler-parameter node at its centre of mass, 7 coordinates), every joint is a hard
algebraic constraint with a Lagrange multiplier, and the equations are integrated in time by
the implicit generalized-alpha method (Arnold-Bruels form, index 3).  Nothing of
:mod:`pp3rss.bodies` or :mod:`pp3rss.dynamics` is used; from :mod:`pp3rss.kinematics` only the
inverse kinematics (to prescribe the actuators) and the body velocities at the first sample
(initial conditions, checked for consistency at every joint) are taken.

The mechanism (all from :class:`~pp3rss.params.RobotParams`; body frames are parallel to {F} at
the first sample, so the inertia tensors below are the {F} tensors at t0):

====================  ===========================================================================
body                  joints
====================  ===========================================================================
X carriage (m_x)      prismatic along e1 against ground (generic joint, 5 locked axes)
Y carriage = base     prismatic along e2 against the X carriage
piston (m_z)          prismatic along e3 against the base
rotary link i         revolute about e3 through B against the base; CoM at c_a along u_i,
                      inertia about its CoM diag(J, J, I_a - m_a c_a^2)
middle link i         spherical at A_i (rotary link) and at B_i (platform); CoM at c_l from A_i,
                      inertia about its CoM I_lt (1 - n n^T) + I_la n n^T
platform (m_p)        spherical at M on the piston; CoM at M + R c_p, inertia R I_p R^T
====================  ===========================================================================

Gravity ``params.gravity`` acts on every body (mass-proportional load).  The carriages and the
piston cannot rotate and the rotary links rotate only about e3, so their other inertia components
(m (0.1 m)^2 for the carriages and the piston, J = max(I_a - m_a c_a^2, m_a a^2/12) transverse
for the rotary links; the paper gives none) only enter joint reactions, never Q.

**Actuators.**  Each actuator coordinate is prescribed by a ``CoordinateConstraint`` between a
ground coordinate and a ``MarkerBodiesRelativeTranslationCoordinate`` (q_x: X carriage against
ground along e1; q_y: Y carriage against X carriage along e2; q_z: piston against base along e3)
or a ``MarkerBodiesRelativeRotationCoordinate`` (theta_i: rotary link against base about e3, with
an angle-continuation data node, so unlimited yaw is fine).  These markers act on both bodies
equal and opposite, so the constraint's Lagrange multiplier lambda is the internal actuator
force/torque; with Exudyn's equation M qdd + C_q^T lambda = f and the constraint
value_1 - value_0 - offset(t) = 0, the actuator applies Q = -lambda.  The tests check this sign
with Exudyn's own states only: the power sum Q . qdot (qdot from the constraints' velocity output)
equals d(T + V)/dt of Exudyn's bodies (``simulate(..., energy=True)``).

**Spin of the S-S middle links.**  A link between two spherical joints has one idle degree of
freedom, the spin about its own axis n_i.  We keep the two spherical joints (no universal joint,
no extra constraint) and start every link with zero spin, omega_i = n_i x (B_i-dot - A_i-dot)/l
(eq. 12).  Both joint centres lie on the axis and the CoM does too, so the joint forces and
gravity exert no moment about n_i; with axisymmetric inertia Euler's equation about the body's
symmetry axis reads I_la d(omega . n)/dt = 0 (the gyroscopic term (I_1 - I_2) omega_1 omega_2
vanishes for I_1 = I_2 = I_lt), so the spin stays zero and the motion is exactly the one our
model assumes (omega_i perpendicular to n_i).  A universal joint at one end would instead force a
spin rate and an axial reaction torque: a different mechanism.  The spin is measured during the
run (``ExudynResult.spin_max``; the tests require it below 1e-6 rad/s).  Because
omega_i . n_i = 0, I_la does not enter Q at all (tested: doubling it changes nothing).

**Redundancy.**  Grubler count: 10 bodies x 6 = 60 DOF; 3 prismatic + 3 revolute joints (5
equations each) and 7 spherical joints (3 each) remove 51, leaving 9 = 6 actuators + 3 spins.
The serial X-Y-piston chain carries no loop, and the three coaxial revolute joints act on
different bodies, so no constraint is redundant: the constraint Jacobian has full rank, which
:func:`degrees_of_freedom` checks numerically with Exudyn's own ``ComputeSystemDegreeOfFreedom``
(9 DOF, 0 redundant constraints).  With the six actuator constraints the system keeps only the
three spins, the augmented Newton matrix is regular and the multipliers are unique.

**Motion between samples.**  Exudyn needs the actuator coordinates at every integrator step, but
the motion comes as samples (pose, rates, accelerations).  Each pose coordinate is rebuilt per
sample interval: as the quintic Hermite polynomial through position, rate and acceleration at
both ends (exact for polynomial motions up to degree 5), or - where the acceleration jumps
inside the interval, as with the paper's trapezoidal velocity profiles - as two quadratics meeting
at the switch time, which is solved from the samples (exact for bang-coast-bang profiles).  The
actuator coordinates then follow from the inverse kinematics of the rebuilt pose at every step.

**Acceleration jumps and the integrator.**  An implicit integrator whose step contains (or
starts at) an acceleration jump sees a kink in the positions; its acceleration estimate, and so
the multipliers, are wrong for the next few steps.  We use generalized-alpha with spectral radius
rho_inf = 0 (asymptotic annihilation): the transient is then wiped out after three steps (with
rho_inf = 0.9 it decays only as 0.9^n).  The smooth pieces between jumps (and the first steps
after t0, where Exudyn's initial accelerations ignore the prescribed accelerations) are
therefore separated: the first ``SETTLE_STEPS`` step ends after each jump are discarded, and a
sample inside that window - in particular a sample exactly at a jump whose accelerations are the
values after the jump, and the first sample - is evaluated by a least-squares cubic through the
``EXTRAP_POINTS`` nearest settled step ends of its own piece (a fit, not an interpolation, so
that the round-off noise of the multipliers is not amplified).  A sample exactly at a jump that
carries the values before the jump is an ordinary step end of the previous piece.  Every sample
is compared, at exactly the state the sample gives.

Accuracy: generalized-alpha is second order, so on a smooth piece its multiplier error is
C h^2 times the motion's fourth derivative (times the inertia it drives).  Index-3 multipliers
also carry round-off noise that grows like 1/h^2: the platform's orientation is fixed by the
legs only to the position round-off divided by the smallest singular value of the constraint
Jacobian (small: the platform's yaw reaches it through the inclined legs), and that jitter is
divided by beta h^2 in the angular acceleration and multiplied by the platform inertia.
:func:`step_refinement` shows both by changing the step; the tests bound the agreement with our
model by that estimate of Exudyn's own error (tests/test_exudyn.py), and docs/performance.md
records the errors measured at the default step (:data:`DEFAULT_STEP`, fitted to the samples by
:func:`grid_step`) and at the step :func:`simulate_auto` chooses per motion from
:data:`AUTO_STEPS` (which ``pp3rss validate`` and ``pp3rss report`` use through
:func:`pp3rss.validation.run_engine` with ``step=None``).
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass, field

import numpy as np

from ..errors import MissingExtraError, Pp3rssError
from ..trajectory import check_size

#: Default integrator step [s]; refined to divide the sample spacing (see :func:`grid_step`).
DEFAULT_STEP = 2.0e-4
#: Spectral radius at infinity of generalized-alpha (0: asymptotic annihilation).
SPECTRAL_RADIUS = 0.0
#: Step ends discarded after each acceleration jump (and after t0); the transient lasts 3.
SETTLE_STEPS = 4
#: Least-squares extrapolation into a transient window: number of step ends and degree.
EXTRAP_POINTS = 32
EXTRAP_DEGREE = 3
#: Newton tolerances of the index-3 solve (Exudyn's residual norm, relative to the first
#: residual of the step, and absolute).  With 1e-10 an occasional step stops early and kicks the
#: multipliers by a few 1e-6 of their peaks for three steps; below 1e-12 the round-off floor is
#: reached and Newton would stall.
NEWTON_RTOL = 1e-12
NEWTON_ATOL = 1e-14
#: Inertia radius [m] given to the rotations of the carriages and the piston, which are locked.
LOCKED_RADIUS = 0.1

_MISSING = "Exudyn is not installed: pip install 'pp3rss[validate]'"


def _exudyn():
    try:
        import exudyn
    except ImportError:  # pragma: no cover - depends on the environment
        raise MissingExtraError(_MISSING) from None
    return exudyn


def available() -> bool:
    """True if Exudyn can be imported."""
    try:
        _exudyn()
    except MissingExtraError:  # pragma: no cover
        return False
    return True


def version() -> str:
    """Exudyn's version string."""
    return str(_exudyn().__version__)


def default_step() -> float:
    """The default integrator step [s] (before :func:`grid_step` fits it to the samples)."""
    return DEFAULT_STEP


def grid_step(t, step=None) -> float:
    """Integrator step [s] used for sample times ``t`` (N,): the largest h <= ``step`` (default
    :data:`DEFAULT_STEP`) that divides the median sample spacing, so that the samples of a
    uniformly sampled motion are step ends."""
    h = DEFAULT_STEP if step is None else float(step)
    if not (h > 0 and np.isfinite(h)):
        raise Pp3rssError(f"integrator step must be a positive number of seconds, got {step!r}")
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return h
    dt = float(np.median(np.diff(t)))
    return dt / max(1, int(np.ceil(dt / h - 1e-9)))


# --- motion between samples ---------------------------------------------------------------------

def _hermite5(p0, v0, a0, p1, v1, a1, d):
    """Coefficients c0..c5 (..., 6) of the quintic in u through (p, v, a) at u = 0 and u = d."""
    D0 = p1 - p0 - v0 * d - 0.5 * a0 * d ** 2
    D1 = (v1 - v0 - a0 * d) * d
    D2 = (a1 - a0) * d ** 2
    x = 10 * D0 - 4 * D1 + 0.5 * D2          # c3 d^3
    y = -15 * D0 + 7 * D1 - D2               # c4 d^4
    z = 6 * D0 - 3 * D1 + 0.5 * D2           # c5 d^5
    return np.stack(np.broadcast_arrays(p0, v0, a0 / 2, x / d ** 3, y / d ** 4, z / d ** 5),
                    axis=-1)


@dataclass
class Reconstruction:
    """A continuous motion rebuilt from samples (see the module doc).

    In sample interval k, pose coordinate c at t = t[k] + tau is the polynomial ``left[k, c]``
    (coefficients of 1, u, ..., u^5) in u = tau for tau <= ``split[k, c]``, and ``right[k, c]``
    in u = tau - split beyond (split = inf: one quintic).  ``breaks`` (B,): times of the
    acceleration jumps [s]; ``side`` (B,): for a jump exactly at a sample, +1 if that sample holds
    the values after the jump, -1 if before; 0 for a jump between samples.
    """

    t: np.ndarray
    left: np.ndarray
    right: np.ndarray
    split: np.ndarray
    breaks: np.ndarray = field(default_factory=lambda: np.zeros(0))
    side: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    def evaluate(self, tq):
        """pose, pose_dot, pose_ddot (M, 6) at times tq (M,) [s] (extrapolated outside t).

        At a jump time the values before the jump are returned."""
        tq = np.atleast_1d(np.asarray(tq, dtype=float))
        k = np.clip(np.searchsorted(self.t, tq, side="left") - 1, 0, self.t.size - 2)
        tau = (tq - self.t[k])[:, None]
        s = self.split[k]
        use_r = tau > s
        u = np.where(use_r, tau - np.where(use_r, s, 0.0), tau)
        c = np.where(use_r[..., None], self.right[k], self.left[k])
        p = ((((c[..., 5] * u + c[..., 4]) * u + c[..., 3]) * u + c[..., 2]) * u
             + c[..., 1]) * u + c[..., 0]
        v = (((5 * c[..., 5] * u + 4 * c[..., 4]) * u + 3 * c[..., 3]) * u
             + 2 * c[..., 2]) * u + c[..., 1]
        a = ((20 * c[..., 5] * u + 12 * c[..., 4]) * u + 6 * c[..., 3]) * u + 2 * c[..., 2]
        return p, v, a


def reconstruct(t, pose, pose_dot, pose_ddot, rel_tol=1e-7) -> Reconstruction:
    """Rebuild a continuous motion from samples, locating the acceleration jumps.

    t : (N,) strictly increasing [s]; pose, pose_dot, pose_ddot : (N, 6) (Euler-angle rates).
    In an interval of length d where coordinate c's acceleration changes from a0 to a1, a single
    jump at t[k] + tau with v1 = v0 + a0 tau + a1 (d - tau) is accepted if it also reproduces v1
    and p1 to ``rel_tol`` |a1 - a0| d (d^2); a smooth motion misses p1 by about
    |a1 - a0| d^2 / 24, so it keeps the quintic Hermite polynomial.  A jump within 1e-6 d of a
    sample is put on the sample.
    """
    t = np.asarray(t, dtype=float)
    P, V, A = (np.asarray(x, dtype=float) for x in (pose, pose_dot, pose_ddot))
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise Pp3rssError("sample times must be a strictly increasing (N,) array with N >= 2")
    if not (P.shape == V.shape == A.shape == (t.size, 6)):
        raise Pp3rssError(f"pose, pose_dot and pose_ddot must be ({t.size}, 6) arrays, got "
                          f"{P.shape}, {V.shape}, {A.shape}")
    d = np.diff(t)[:, None]                                      # (N-1, 1)
    dd = np.broadcast_to(d, (t.size - 1, 6))
    p0, v0, a0, p1, v1, a1 = P[:-1], V[:-1], A[:-1], P[1:], V[1:], A[1:]
    herm = _hermite5(p0, v0, a0, p1, v1, a1, d)
    da = a1 - a0
    scale = np.abs(A).max(axis=0, keepdims=True)
    cand = np.abs(da) > 1e-9 * np.maximum(scale, 1e-300)
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(cand, (v1 - v0 - a1 * d) / np.where(cand, a0 - a1, 1.0), 0.0)
    tau_c = np.clip(tau, 0.0, dd)
    tau_c = np.where(tau_c < 1e-6 * dd, 0.0, tau_c)
    tau_c = np.where(dd - tau_c < 1e-6 * dd, dd, tau_c)
    r = dd - tau_c
    ps = p0 + v0 * tau_c + 0.5 * a0 * tau_c ** 2
    vs = v0 + a0 * tau_c
    ok = (cand & (tau >= -1e-6 * dd) & (tau <= dd * (1 + 1e-6))
          & (np.abs(ps + vs * r + 0.5 * a1 * r ** 2 - p1) <= rel_tol * np.abs(da) * dd ** 2)
          & (np.abs(vs + a1 * r - v1) <= rel_tol * np.abs(da) * dd))
    zeros = np.zeros_like(p0)
    left = np.where(ok[..., None], np.stack([p0, v0, a0 / 2, zeros, zeros, zeros], -1), herm)
    right = np.where(ok[..., None], np.stack([ps, vs, a1 / 2, zeros, zeros, zeros], -1), herm)
    split = np.where(ok, tau_c, np.inf)
    # jump times, merged across coordinates, with the side of a jump that sits on a sample
    raw = []
    for k, c in zip(*np.nonzero(ok)):
        if split[k, c] <= 0.0:
            raw.append((t[k], -1))              # sample k holds the values before the jump
        elif split[k, c] >= d[k, 0]:
            raw.append((t[k + 1], +1))          # sample k+1 holds the values after the jump
        else:
            raw.append((t[k] + split[k, c], 0))
    raw.sort()
    tol = 1e-9 * float(d.min())
    breaks, side = [], []
    for tb, sd in raw:
        if breaks and tb - breaks[-1] <= tol:
            if sd and side[-1] and sd != side[-1]:
                raise Pp3rssError(f"the samples at t = {tb:.9g} s hold the values before an "
                                  "acceleration jump in one coordinate and after it in another")
            side[-1] = side[-1] or sd
            continue
        breaks.append(tb)
        side.append(sd)
    # a jump at the first sample is no jump within the motion, nor one at the last sample
    # whose values are before it
    keep = [i for i, tb in enumerate(breaks)
            if (t[0] + tol < tb < t[-1] - tol) or (tb >= t[-1] - tol and side[i] == +1)]
    return Reconstruction(t, left, right, split, np.array([breaks[i] for i in keep], float),
                          np.array([side[i] for i in keep], int))


# --- the Exudyn model -----------------------------------------------------------------------------

@dataclass
class ExudynResult:
    """Outcome of one Exudyn run along a sampled motion.

    t : (N,) sample times [s]; Q : (N, 6) actuator forces at the samples [N, N, N, N m, N m, N m]
    (what the actuators apply); step : the integrator step used [s]; grid_t (M+1,) and
    grid_Q (M+1, 6): every step end; settled (M+1,) bool: step ends outside the transients after
    t0 and after each acceleration jump; breaks (B,): the jump times [s]; extrapolated (N,) bool:
    samples in a transient window, fitted from the settled step ends of their own piece;
    spin_max: max |omega_i . n_i| of the middle links over the run [rad/s]; wall_time: solver
    time [s]; n_steps; with ``energy=True`` also energy (M+1,) T + V of Exudyn's bodies [J] and
    power (M+1,) Q . qdot with qdot from Exudyn's constraint velocities [W]; with
    ``joint_forces=True`` joint_forces (N, 21) [N]: the spherical joints' reactions at the
    samples, on the middle link at A_i, on the platform at B_i and at M (the columns F_A1_x ..
    F_M_z of robot-model.md "Joint loads"), sampled as Q.
    """

    t: np.ndarray
    Q: np.ndarray
    step: float
    grid_t: np.ndarray
    grid_Q: np.ndarray
    settled: np.ndarray
    breaks: np.ndarray
    extrapolated: np.ndarray
    spin_max: float
    wall_time: float
    n_steps: int
    exudyn_version: str = ""
    energy: np.ndarray | None = None
    power: np.ndarray | None = None
    joint_forces: np.ndarray | None = None


def _initial_state(params, pose0, pd0, pdd0, q0):
    """Position, velocity and angular velocity (each (3,), in {F}) of every body's CoM at t0,
    from the kinematics (eq. 12), checked for consistency at every spherical joint."""
    from ..kinematics import state_from_task
    p = params
    s = state_from_task(p, pose0, pd0, pdd0, q=q0)
    x, y, z = pose0[0:3]
    xd, yd, zd = pd0[0:3]
    B, vB = np.array([x, y, 0.0]), np.array([xd, yd, 0.0])
    M, vM = np.array([x, y, z]), np.array([xd, yd, zd])
    c = s.R @ p.platform_body.com
    thd = s.qd[3:6]
    st = {"x": (np.array([x, 0.0, 0.0]), np.array([xd, 0.0, 0.0]), np.zeros(3)),
          "y": (B, vB, np.zeros(3)),
          "piston": (M, vM, np.zeros(3)),
          "platform": (M + c, vM + np.cross(s.Omega, c), s.Omega.copy())}
    for i in range(3):
        u, tt, n = s.u[i], s.t[i], s.n[i]
        st[f"rotary{i}"] = (B + p.c_a * u, vB + p.c_a * thd[i] * tt, np.array([0, 0, thd[i]]))
        A, vA = B + p.a * u, vB + p.a * thd[i] * tt
        st[f"middle{i}"] = (A + p.c_l * n, vA + np.cross(s.omega_l[i], p.c_l * n), s.omega_l[i])

    def point_velocity(name, point):
        r0, v0, w0 = st[name]
        return v0 + np.cross(w0, point - r0)

    scale = 1.0 + np.abs(pd0).max() * (1.0 + p.a + p.l + p.b)
    for i in range(3):
        for pair, pt in (((f"rotary{i}", f"middle{i}"), B + p.a * s.u[i]),
                         ((f"middle{i}", "platform"), M + s.P[i])):
            dv = point_velocity(pair[0], pt) - point_velocity(pair[1], pt)
            if np.abs(dv).max() > 1e-9 * scale:   # pragma: no cover - kinematics self-check
                raise Pp3rssError(f"inconsistent initial velocities at leg {i + 1} {pair}")
    return s, st


@dataclass
class _Model:
    SC: object
    mbs: object
    constraints: list
    bodies: list          # (name, body number, mass [kg], inertia about the CoM in body frame)
    middles: list         # body numbers of the middle links
    spheres: list = None  # spherical joints at A_1..A_3, B_1..B_3, M (object numbers)


def _axial_inertia(p):
    """The middle links' inertia about n_i for Exudyn: I_la, or 1e-6 I_lt for a slender rod
    (I_la = 0 leaves the free spin about n_i without inertia, and Exudyn's mass matrix
    singular).  I_la never enters Q (the spin stays zero, see above), so the stand-in changes
    no force; tests/test_exudyn.py runs a robot with I_la = 0."""
    return p.I_la if p.I_la > 0 else 1e-6 * p.I_lt


def _build(exu, params, st, s0, offset):
    """The closed-loop mechanism (module doc); ``offset(t, j)`` prescribes actuator j."""
    import exudyn.itemInterface as ii
    from exudyn.rigidBodyUtilities import RigidBodyInertia
    p = params
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    g = [float(x) for x in p.gravity]
    ground = mbs.AddObject(ii.ObjectGround())
    bodies = []
    body = {}

    def rigid(name, mass, inertia):
        r, v, w = st[name]
        I = np.asarray(inertia, dtype=float)
        b = mbs.CreateRigidBody(
            inertia=RigidBodyInertia(mass, I, inertiaTensorAtCOM=True),
            referencePosition=[float(x) for x in r], initialVelocity=[float(x) for x in v],
            initialAngularVelocity=[float(x) for x in w], gravity=g, show=False,
            nodeType=exu.NodeType.RotationEulerParameters)
        body[name] = b
        bodies.append((name, b, mass, I))

    locked = LOCKED_RADIUS ** 2 * np.eye(3)
    rigid("x", p.m_x, p.m_x * locked)
    rigid("y", p.m_y, p.m_y * locked)
    rigid("piston", p.m_z, p.m_z * locked)
    I_za = p.I_a - p.m_a * p.c_a ** 2                   # about the rotary link's own CoM
    J_t = max(I_za, p.m_a * p.a ** 2 / 12.0)            # transverse: locked by the revolute joint
    for i in range(3):
        rigid(f"rotary{i}", p.m_a, np.diag([J_t, J_t, I_za]))
    for i in range(3):
        nn = np.outer(s0.n[i], s0.n[i])
        rigid(f"middle{i}", p.m_l, p.I_lt * (np.eye(3) - nn) + _axial_inertia(p) * nn)
    R0 = s0.R
    plat = p.platform_body                 # the platform with its payload, combined
    rigid("platform", plat.mass, R0 @ plat.inertia @ R0.T)

    def vec(x):
        return [float(v) for v in x]

    ground_marker = mbs.AddMarker(ii.MarkerBodyRigid(bodyNumber=ground, localPosition=[0, 0, 0]))

    def generic(b0, b1, local1, axes):
        m0 = ground_marker if b0 == ground else mbs.AddMarker(
            ii.MarkerBodyRigid(bodyNumber=b0, localPosition=[0.0, 0.0, 0.0]))
        m1 = mbs.AddMarker(ii.MarkerBodyRigid(bodyNumber=b1, localPosition=vec(local1)))
        mbs.AddObject(ii.ObjectJointGeneric(markerNumbers=[m0, m1], constrainedAxes=axes,
                                            visualization=ii.VObjectJointGeneric(show=False)))

    def spherical(b0, local0, b1, local1):
        m0 = mbs.AddMarker(ii.MarkerBodyPosition(bodyNumber=b0, localPosition=vec(local0)))
        m1 = mbs.AddMarker(ii.MarkerBodyPosition(bodyNumber=b1, localPosition=vec(local1)))
        return mbs.AddObject(ii.ObjectJointSpherical(
            markerNumbers=[m0, m1], visualization=ii.VObjectJointSpherical(show=False)))

    zero = np.zeros(3)
    generic(ground, body["x"], zero, [0, 1, 1, 1, 1, 1])            # prismatic along e1
    generic(body["x"], body["y"], zero, [1, 0, 1, 1, 1, 1])         # prismatic along e2
    generic(body["y"], body["piston"], zero, [1, 1, 0, 1, 1, 1])    # prismatic along e3
    for i in range(3):                                               # revolute about e3 at B
        generic(body["y"], body[f"rotary{i}"], -p.c_a * s0.u[i], [1, 1, 1, 1, 1, 0])
    cp0 = R0 @ plat.com
    at_A, at_B = [], []
    for i in range(3):
        n = s0.n[i]
        at_A.append(spherical(body[f"rotary{i}"], (p.a - p.c_a) * s0.u[i], body[f"middle{i}"],
                              -p.c_l * n))
        at_B.append(spherical(body[f"middle{i}"], (p.l - p.c_l) * n, body["platform"],
                              s0.P[i] - cp0))
    at_M = spherical(body["piston"], zero, body["platform"], -cp0)

    # actuators: coordinate constraints on relative coordinates, offsets prescribed in time
    node = mbs.AddNode(ii.NodePointGround())
    m_ground = mbs.AddMarker(ii.MarkerNodeCoordinate(nodeNumber=node, coordinate=0))
    rel = [ii.MarkerBodiesRelativeTranslationCoordinate(bodyNumbers=[ground, body["x"]],
                                                        axis0=[1.0, 0.0, 0.0]),
           ii.MarkerBodiesRelativeTranslationCoordinate(bodyNumbers=[body["x"], body["y"]],
                                                        axis0=[0.0, 1.0, 0.0]),
           ii.MarkerBodiesRelativeTranslationCoordinate(bodyNumbers=[body["y"], body["piston"]],
                                                        axis0=[0.0, 0.0, 1.0])]
    for i in range(3):
        data = mbs.AddNode(ii.NodeGenericData(initialCoordinates=[0.0],
                                              numberOfDataCoordinates=1))   # angle continuation
        rel.append(ii.MarkerBodiesRelativeRotationCoordinate(
            bodyNumbers=[body["y"], body[f"rotary{i}"]], nodeNumber=data, axis0=[0.0, 0.0, 1.0]))
    constraints = []
    for j, marker in enumerate(rel):
        mk = mbs.AddMarker(marker)

        def uf(mbs_, t, itemNumber, lOffset, j=j):
            return offset(t, j)

        constraints.append(mbs.AddObject(ii.CoordinateConstraint(
            markerNumbers=[m_ground, mk], offsetUserFunction=uf,
            visualization=ii.VCoordinateConstraint(show=False))))
    return _Model(SC, mbs, constraints, bodies, [body[f"middle{i}"] for i in range(3)],
                  at_A + at_B + [at_M])


def _settings(exu, t0, h, n_steps):
    ss = exu.SimulationSettings()
    ti = ss.timeIntegration
    ti.startTime = float(t0)
    ti.endTime = float(t0 + n_steps * h)
    ti.numberOfSteps = int(n_steps)
    ti.verboseMode = 0
    ti.adaptiveStep = False
    ti.automaticStepSize = False
    ti.generalizedAlpha.spectralRadius = SPECTRAL_RADIUS
    ti.generalizedAlpha.computeInitialAccelerations = True
    ti.newton.relativeTolerance = NEWTON_RTOL
    ti.newton.absoluteTolerance = NEWTON_ATOL
    ti.newton.maxIterations = 50
    ss.solution.file.write = False
    ss.solution.sensors.writePeriod = 0.25 * h          # record every step end
    ss.show.globalTimers = False
    ss.parallel.numberOfThreads = 1
    return ss


def simulate(params, t, pose, pose_dot, pose_ddot, step=None, energy=False,
             joint_forces=False) -> ExudynResult:
    """Run Exudyn along a platform motion; actuator forces at the samples and every step end.

    Parameters
    ----------
    params : :class:`~pp3rss.params.RobotParams`
    t : (N,) sample times [s], strictly increasing
    pose, pose_dot, pose_ddot : (N, 6) [m, rad], [m/s, rad/s], [m/s^2, rad/s^2] (Euler rates)
    step : integrator step [s] (default :data:`DEFAULT_STEP`; fitted by :func:`grid_step`)
    energy : also record T + V of Exudyn's bodies and the actuator power (power balance check)
    joint_forces : also the spherical joints' reactions at the samples (``joint_forces``
        (N, 21): the columns F_A1_x .. F_M_z of :data:`pp3rss.loads.CONTRACT_COLUMNS`)

    Returns
    -------
    ExudynResult
    """
    exu = _exudyn()
    import exudyn.itemInterface as ii
    from ..kinematics import inverse_kinematics
    p = params
    t = np.asarray(t, dtype=float)
    pose, pose_dot, pose_ddot = (np.asarray(x, dtype=float) for x in (pose, pose_dot, pose_ddot))
    rec = reconstruct(t, pose, pose_dot, pose_ddot)
    h = grid_step(t, step)
    t0 = t[0]
    n = np.ceil((t[-1] - t0) / h - 1e-7)
    check_size(n, f"an integrator step of {h:.3g} s over {t[-1] - t0:.4g} s", unit="steps")
    n_steps = int(n)
    last_piece = rec.breaks[-1] if rec.breaks.size else t0
    if (t[-1] - last_piece) / h < SETTLE_STEPS + EXTRAP_POINTS:
        # the last piece (after the last acceleration jump, e.g. the final stop, or a motion
        # held at rest for a sample or two after it) is too short to hold settled step ends:
        # run on past the last sample along that piece (the rebuilt motion extends its last
        # interval), so that its samples are fitted from their own piece
        n_steps += SETTLE_STEPS + EXTRAP_POINTS
    grid = t0 + h * np.arange(n_steps + 1)
    q_s = inverse_kinematics(p, pose, continuous=True, time=t)
    q_g = inverse_kinematics(p, rec.evaluate(grid)[0], continuous=True, theta_ref=q_s[0, 3:6])
    offsets = q_g.copy()
    offsets[:, 3:6] -= q_s[0, 3:6]             # rotary links: rotation since t0

    table = offsets.tolist()                   # plain floats: the user function runs per call
    t0f, inv_h, last = float(t0), 1.0 / float(h), n_steps

    def offset(tt, j):
        x = (tt - t0f) * inv_h
        k = int(x + 0.5)
        if -1e-6 < x - k < 1e-6 and 0 <= k <= last:
            return table[k][j]
        # off the step grid (not reached with the fixed step): the rebuilt motion itself, on
        # the angle branch of the nearest step end
        near = q_g[min(max(k, 0), last), 3:6]
        q = inverse_kinematics(p, rec.evaluate([tt])[0], theta_ref=near)[0]
        return float(q[j] - (q_s[0, j] if j >= 3 else 0.0))

    s0, st = _initial_state(p, pose[0], pose_dot[0], pose_ddot[0], q_s[0])
    model = _build(exu, p, st, s0, offset)
    mbs = model.mbs
    OV = exu.OutputVariableType

    def sensor(item, kind, is_body=False):
        cls = ii.SensorBody if is_body else ii.SensorObject
        key = "bodyNumber" if is_body else "objectNumber"
        return mbs.AddSensor(cls(**{key: item}, storeInternal=True, writeToFile=False,
                                 outputVariableType=kind))

    force = [sensor(c, OV.Force) for c in model.constraints]
    spin = [sensor(b, OV.AngularVelocityLocal, True) for b in model.middles]
    # a spherical joint's Force output is the force on its marker 0's body (checked on a
    # hanging pendulum): the force on the second body (middle link at A_i, platform at B_i
    # and M) is its negative
    spheres = [sensor(j, OV.Force) for j in model.spheres] if joint_forces else []
    if energy:
        rate = [sensor(c, OV.Velocity) for c in model.constraints]
        kin = [(sensor(b, OV.Position, True), sensor(b, OV.Velocity, True),
                sensor(b, OV.AngularVelocityLocal, True), m, I) for _, b, m, I in model.bodies]
    mbs.Assemble()
    ss = _settings(exu, t0, h, n_steps)
    solver = exu.MainSolverImplicitSecondOrder()
    tic = _time.perf_counter()
    ok = solver.SolveSystem(mbs, ss)
    wall = _time.perf_counter() - tic
    if not ok:
        raise Pp3rssError(f"Exudyn's solver failed: {solver.GetErrorString()}")

    def stored(sn):
        d = mbs.GetSensorStoredData(sn)
        idx = np.rint((d[:, 0] - t0) / h).astype(int)
        if (d.shape[0] != n_steps + 1 or not np.array_equal(idx, np.arange(n_steps + 1))
                or np.abs(d[:, 0] - grid).max() > 1e-6 * h):
            raise Pp3rssError("Exudyn's sensor output does not match the step grid")
        return d[:, 1:]

    gQ = -np.concatenate([stored(sn) for sn in force], axis=1)    # Q = -lambda
    spin_max = max(float(np.abs(stored(sn) @ s0.n[i]).max()) for i, sn in enumerate(spin))
    E = P = None
    if energy:
        qd = np.concatenate([stored(sn) for sn in rate], axis=1)
        P = (gQ * qd).sum(axis=1)
        E = np.zeros(n_steps + 1)
        for s_r, s_v, s_w, m, I in kin:
            r, v, w = stored(s_r), stored(s_v), stored(s_w)
            E += 0.5 * m * (v * v).sum(1) + 0.5 * np.einsum("ni,ij,nj->n", w, I, w)
            E -= m * r @ p.gravity
    Q, settled, extrap = _sample_values(rec, t, grid, gQ, h)
    JF = None
    if joint_forces:
        gF = -np.concatenate([stored(sn) for sn in spheres], axis=1)
        JF = _sample_values(rec, t, grid, gF, h)[0]
    return ExudynResult(t=t, Q=Q, step=h, grid_t=grid, grid_Q=gQ, settled=settled,
                        breaks=rec.breaks, extrapolated=extrap, spin_max=spin_max,
                        wall_time=wall, n_steps=n_steps, exudyn_version=version(),
                        energy=E, power=P, joint_forces=JF)


def _sample_values(rec, t, grid, gQ, h):
    """Q (N, 6) at the samples from the settled step ends of each sample's own smooth piece;
    also the settled mask (M+1,) and the extrapolated mask (N,)."""
    t0 = grid[0]
    eps = 1e-6 * h
    br = rec.breaks
    piece = np.searchsorted(br, grid - eps, side="left")   # a step end at a jump: piece before
    first = np.floor((np.concatenate([[t0], br]) - t0) / h + 1e-6).astype(int) + 1
    settled = np.zeros(grid.size, dtype=bool)
    for P, j1 in enumerate(first):
        m = piece == P
        m[: j1 + SETTLE_STEPS] = False
        settled |= m
    Q = np.empty((t.size, gQ.shape[1]))
    extrap = np.zeros(t.size, dtype=bool)
    for k, tk in enumerate(t):
        P = int(np.searchsorted(br, tk - eps, side="left"))
        at = np.nonzero(np.abs(br - tk) <= eps)[0]
        if at.size and rec.side[at[0]] == +1:
            P += 1                          # the sample holds the values after the jump
        cand = np.nonzero(settled & (piece == P))[0]
        if cand.size < EXTRAP_DEGREE + 1:
            raise Pp3rssError(
                f"sample {k} (t = {tk:.6g} s): its smooth piece between acceleration jumps holds "
                f"only {cand.size} settled integrator steps; use a step below {h:.3g} s")
        x = (tk - t0) / h
        pos = int(np.searchsorted(cand, x - 1e-6))
        jn = int(round(x))
        if abs(x - jn) < 1e-6 and pos < cand.size and cand[pos] == jn:
            Q[k] = gQ[jn]                   # a settled step end: Exudyn's own value
            continue
        if 2 <= pos <= cand.size - 2 and cand[pos + 1] - cand[pos - 2] == 3:
            # between settled step ends: cubic Lagrange interpolation on the 4 nearest
            nodes = cand[pos - 2:pos + 2].astype(float)
            w = np.array([np.prod([(x - nodes[b]) / (nodes[a] - nodes[b])
                                   for b in range(4) if b != a]) for a in range(4)])
            Q[k] = w @ gQ[cand[pos - 2:pos + 2]]
            continue
        # in a transient window (after t0 or after a jump): least-squares polynomial through
        # the nearest settled step ends of the same piece, evaluated at the sample
        nodes = np.sort(cand[np.argsort(np.abs(cand - x), kind="stable")[:EXTRAP_POINTS]])
        xs = (nodes - x) / max(1.0, float(np.abs(nodes - x).max()))
        coef = np.linalg.lstsq(np.vander(xs, EXTRAP_DEGREE + 1, increasing=True), gQ[nodes],
                               rcond=None)[0]
        Q[k] = coef[0]
        extrap[k] = True
    return Q, settled, extrap


def actuator_forces(params, t, pose, pose_dot, pose_ddot, step=None):
    """Exudyn's actuator forces Q (N, 6) [N, N, N, N m, N m, N m] at the sample times t (N,) [s],
    for a motion given in task space: pose, pose_dot, pose_ddot (N, 6) [m, rad; m/s, rad/s;
    m/s^2, rad/s^2] (Euler-angle rates, robot-model.md).

    ``step`` is the integrator step [s] (default :func:`default_step`); the step actually used is
    ``grid_step(t, step)``, also reported as ``simulate(...).step``.
    """
    return simulate(params, t, pose, pose_dot, pose_ddot, step=step).Q


# --- comparison helpers ---------------------------------------------------------------------------

def _scales(peak, floor=1e-9):
    """Per-actuator error scale from the peaks |Q| (6,): (scale, zero), each (6,).

    scale is the actuator's own peak, or - where that peak is at most ``floor`` times the
    largest peak of the same unit (forces F_x..F_z, torques tau_1..3), flagged in ``zero`` (F_x,
    F_y of a symmetric robot in pure yaw) - that largest peak; 1 where a whole unit is zero.
    :func:`compare` and :func:`step_refinement` use floor 1e-9 (zero to round-off),
    :func:`simulate_auto` 1e-6 (too small to judge Exudyn's convergence by)."""
    from . import error_scales
    scale, _, loaded = error_scales(peak, floor)
    return np.where(scale > 0, scale, 1.0), ~loaded


def compare(params, t, pose, pose_dot, pose_ddot, step=None, result=None):
    """Exudyn against the Gibbs-Appell model at the samples.

    Returns a dict with ``rel`` (6,): max |Q_exudyn - Q_ours| / scale per actuator, scale = max
    |Q_ours| of that actuator (or, flagged in ``zero_peak`` (6,), the largest peak of the same
    unit where the actuator's own peak is zero to round-off); ``mse`` (6,) [N^2, (N m)^2];
    ``max_abs`` (6,) [N, N m]; ``peak`` (6,); ``Q_ours``, ``Q_exudyn`` (N, 6); ``result``.
    """
    from ..robot import Robot
    res = result if result is not None else simulate(params, t, pose, pose_dot, pose_ddot, step)
    Q_ours = Robot(params).inverse_dynamics(pose, pose_dot, pose_ddot, time=np.asarray(t))
    diff = res.Q - Q_ours
    peak = np.abs(Q_ours).max(axis=0)
    scale, zero = _scales(peak)
    return {"rel": np.abs(diff).max(axis=0) / scale, "mse": (diff ** 2).mean(axis=0),
            "max_abs": np.abs(diff).max(axis=0), "peak": peak, "zero_peak": zero,
            "Q_ours": Q_ours, "Q_exudyn": res.Q, "result": res}


#: Candidate steps [s] of :func:`simulate_auto`, each half the previous.
AUTO_STEPS = (1.0e-3, 5.0e-4, 2.5e-4)


def simulate_auto(params, t, pose, pose_dot, pose_ddot, candidates=AUTO_STEPS):
    """Run at each candidate step (coarse to fine, each half the previous) and keep the run that
    Exudyn's own convergence favours.

    The error of Q(h) has two parts: truncation, ~h^2 times the motion's fourth derivative, and
    round-off of the index-3 position solve amplified by 1/h^2 (it scales with the platform's
    inertia).  Which wins depends on the motion (a pure translation of the XY table has no
    truncation error at all; heave has much), so no single step is best.  The changes
    c_i = max over actuators of |Q(h_i) - Q(h_i+1)| / scale (scale: the finest run's peak per
    actuator, or the largest of its kind where that peak is below 1e-6 of it) tell the regime:
    halving the step divides a truncation-dominated change by 4 and multiplies a
    noise-dominated one by 4.  Walking from coarse to fine, the step is refined while
    c_i / c_i+1 >= 2 (truncation still dominates); at the first ratio below 2 the run h_i is kept
    if the ratio is <= 1/2 (noise already dominates at h_i+1), else h_i+1 (the balance lies
    between).  Our model plays no part in the choice.

    Returns (ExudynResult, info) with info = {"steps": (S,), "changes": (S-1,), "chosen": h,
    "wall_time": total [s]}.
    """
    runs = [simulate(params, t, pose, pose_dot, pose_ddot, step=h) for h in candidates]
    scale, _ = _scales(np.abs(runs[-1].Q).max(axis=0), floor=1e-6)
    changes = np.array([(np.abs(a.Q - b.Q).max(axis=0) / scale).max()
                        for a, b in zip(runs[:-1], runs[1:])])
    k = len(runs) - 1
    for i in range(len(changes) - 1):
        ratio = changes[i] / max(changes[i + 1], 1e-300)
        if ratio < 2.0:
            k = i if ratio <= 0.5 else i + 1
            break
    else:
        if len(changes) == 1:
            k = 0 if changes[0] == 0 else 1
    info = {"steps": [r.step for r in runs], "changes": changes.tolist(), "chosen": runs[k].step,
            "wall_time": float(sum(r.wall_time for r in runs))}
    return runs[k], info


def step_refinement(params, t, pose, pose_dot, pose_ddot, steps=None, ours=True):
    """Exudyn's own discretisation error, by halving the integrator step.

    steps : integrator steps [s], each half the previous (default 2 h, h, h/2 with h =
    :data:`DEFAULT_STEP`).  Returns a dict with ``steps`` (S,) the steps used; ``Q`` (S, N, 6);
    ``change`` (S-1, 6): max |Q(h_s) - Q(h_s+1)| / scale per actuator (for a second-order
    method the error of Q(h_s) is about 4/3 of it while truncation dominates); with ``ours``
    also ``rel`` (S, 6): max |Q(h_s) - Q_ours| / scale; ``wall_time`` (S,) [s]; ``results``.
    Scales as in :func:`compare` (from Q_ours, or from the finest run if ``ours`` is False).
    """
    if steps is None:
        steps = [2 * DEFAULT_STEP, DEFAULT_STEP, DEFAULT_STEP / 2]
    runs = [simulate(params, t, pose, pose_dot, pose_ddot, step=s) for s in steps]
    Qs = np.stack([r.Q for r in runs])
    out = {"steps": np.array([r.step for r in runs]), "Q": Qs, "results": runs,
           "wall_time": np.array([r.wall_time for r in runs])}
    if ours:
        from ..robot import Robot
        Q_ours = Robot(params).inverse_dynamics(pose, pose_dot, pose_ddot, time=np.asarray(t))
        scale, _ = _scales(np.abs(Q_ours).max(axis=0))
        out["rel"] = np.abs(Qs - Q_ours).max(axis=1) / scale
    else:
        scale, _ = _scales(np.abs(Qs[-1]).max(axis=0))
    out["change"] = np.abs(np.diff(Qs, axis=0)).max(axis=1) / scale
    return out


def degrees_of_freedom(params, pose=None):
    """Exudyn's numerical DOF count of the mechanism at ``pose`` (default home) with the six
    actuator constraints switched off: Exudyn's dict (``degreeOfFreedom``,
    ``redundantConstraints``, ...); expected 9 DOF (6 actuators + 3 idle spins), 0 redundant."""
    exu = _exudyn()
    from ..kinematics import inverse_kinematics
    p = params
    pose0 = np.asarray(p.home if pose is None else pose, dtype=float)
    s0, st = _initial_state(p, pose0, np.zeros(6), np.zeros(6), inverse_kinematics(p, pose0))
    model = _build(exu, p, st, s0, lambda tt, j: 0.0)
    for c in model.constraints:
        model.mbs.SetObjectParameter(c, "activeConnector", False)
    model.mbs.Assemble()
    ss = exu.SimulationSettings()
    ss.solution.file.write = False
    return exu.solver.ComputeSystemDegreeOfFreedom(model.mbs, ss, verbose=False)
