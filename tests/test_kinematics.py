"""Kinematics (eqs. 2-14): closed-form IK, forward kinematics, Jacobian and acceleration relations,
checked against explicit geometry and finite differences, at the paper robot and at random robots
(pp3rss.testing.random_params: random geometry and working mode) in random states near home.

Finite differences
------------------
8th-order central stencils along the curve pose(t) = pose0 + t pd0 + t^2/2 pdd0, step h = HT.
For a function f of time with |f| <= F:
  first derivative:  truncation h^8 |f^(9)| / 630,   rounding <= 2.08 eps F / h
  second derivative: truncation h^8 |f^(10)| / 3150, rounding <= 6.5 eps F / h^2
The functions differentiated here (theta_i, the points A_i, B_i, n_i, the entries of R) have
F <~ 4 (theta_i wrapped near the reference, |positions| < 1 m).  With HT = 5e-3 s the rounding
bounds are 3.7e-13 (first) and 2.5e-10 (second derivative).  The derivatives of f are analytic
functions of the pose, with the nearest singularity (the acos branch point, k_i = 0) at least
rho ~ 0.1 away in the pose (random_params keeps |n_i . t_i| > 0.1 at home); at the rates used
(|pd0| <~ 0.5 per second) the time scale is tau = rho / |pd0| ~ 0.2 s and the truncation is of
order F (h / tau)^8 ~ 4 (0.025)^8 ~ 6e-13.  Halving or doubling HT changes the measured errors
by less than 10x (rounding-dominated).  Tolerances: FD1_TOL = 1e-10 for first derivatives,
FD2_TOL = 1e-8 for second derivatives (about 40-100 x the bounds, in the units of f per s^k),
scaled by the magnitude of the compared quantity where that exceeds 1.
"""
import numpy as np
import pytest

import pp3rss
from pp3rss import SingularityError, UnreachableError, kinematics
from helpers import explicit_R
from pp3rss.rotation import rotation_matrix
from pp3rss.testing import random_params, smooth_motion

EPS = np.finfo(float).eps
HT = 5e-3
FD1_TOL = 1e-10
FD2_TOL = 1e-8

_D1 = {1: 4 / 5, 2: -1 / 5, 3: 4 / 105, 4: -1 / 280}
_D2 = {0: -205 / 72, 1: 8 / 5, 2: -1 / 5, 3: 8 / 315, 4: -1 / 560}
ALL_MODES = [np.array([s1, s2, s3], float) for s1 in (1, -1) for s2 in (1, -1) for s3 in (1, -1)]


def d1(f, h=HT):
    return sum(c * (f(j * h) - f(-j * h)) for j, c in _D1.items()) / h


def d2(f, h=HT):
    return (_D2[0] * f(0.0) + sum(c * (f(j * h) + f(-j * h))
                                  for j, c in _D2.items() if j)) / h ** 2


def vee(S):
    A = 0.5 * (S - S.T)
    return np.array([A[2, 1], A[0, 2], A[1, 0]])


def close(actual, expected, tol):
    """|actual - expected| <= tol * max(1, |expected|_inf)."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    scale = max(1.0, float(np.max(np.abs(expected))))
    err = float(np.max(np.abs(actual - expected)))
    assert err <= tol * scale, f"error {err:.3g} > {tol:.3g} x {scale:.3g}"
    return err / scale


def geometry(p, pose, branches=None, ref=None):
    """Explicit position-level geometry of robot-model.md (not the package's kinematics):
    theta_i from the closed-form IK, A_i, B_i, n_i."""
    s = p.branches if branches is None else branches
    x, y, z = pose[:3]
    R = rotation_matrix(pose[3:])
    B = np.array([x, y, 0.0])
    M = np.array([x, y, z])
    vp = np.stack([np.cos(p.beta), np.sin(p.beta), np.zeros(3)], axis=-1)
    theta = np.empty(3)
    for i in range(3):
        pi = R @ (p.b * vp[i])
        E1, E2 = 2 * p.a * pi[1], 2 * p.a * pi[0]
        E3 = pi[0] ** 2 + pi[1] ** 2 + (pi[2] + z) ** 2 + p.a ** 2 - p.l ** 2
        theta[i] = np.arctan2(E1, E2) + s[i] * np.arccos(E3 / np.hypot(E1, E2))
    r = np.zeros(3) if ref is None else ref
    theta = r + (theta - r + np.pi) % (2 * np.pi) - np.pi
    u = np.stack([np.cos(theta), np.sin(theta), np.zeros(3)], axis=-1)
    A = B + p.a * u
    Bi = M + (R @ (p.b * vp).T).T
    n = (Bi - A) / p.l
    return {"theta": theta, "R": R, "A": A, "B": Bi, "n": n, "u": u}


ROBOTS = {"paper": pp3rss.Robot.paper().params,
          **{f"random{s}": random_params(s) for s in (0, 1, 2, 3, 4)}}


def random_state(p, seed, speed=1.0):
    """Pose near home, random task rates (Euler-angle rates) and accelerations."""
    rng = np.random.default_rng(seed)
    pose = p.home + rng.uniform(-1, 1, 6) * [0.02, 0.02, 0.01, 0.04, 0.04, 0.3]
    pd = speed * rng.uniform(-1, 1, 6) * [0.1, 0.1, 0.05, 0.3, 0.3, 0.5]
    pdd = speed * rng.uniform(-1, 1, 6) * [0.5, 0.5, 0.3, 1.5, 1.5, 2.0]
    return pose, pd, pdd


CASES = [(name, seed) for name in ROBOTS for seed in (1, 2)]


# --- position level ---------------------------------------------------------------------------

@pytest.mark.parametrize("name,seed", CASES)
def test_ik_closes_the_loop_in_its_working_mode(name, seed):
    """The IK against the geometry it must satisfy, not against a copy of its formula.

    For each working mode s: the returned theta_i close the loop, |B_i - A_i| = l (eq. 3) with
    A_i = B + a u_i(theta_i) and B_i = M + R b v'_i from explicit rotation products; and theta_i
    is the solution of mode s_i.  The circle of A_i meets the sphere |B_i - A_i| = l in two
    points mirrored about the vertical plane through B and p_i's horizontal projection; the
    branch of eq. 8, theta = atan2(p_y, p_x) + s gamma with gamma in [0, pi], puts u_i on the
    side s_i = sign(e3 . (p_i x u_i)).  Tolerances: the closure residual is the rounding of
    |B_i - A_i| ~ 1 m plus a |n_i . t_i| times the angle's rounding, a few eps either way
    (allowed 64 eps); the side is a sign, exact away from gamma = 0 (type I, |n . t| > 0.05 here).
    """
    p = ROBOTS[name]
    robot = pp3rss.Robot(p)
    pose, _, _ = random_state(p, seed)
    R = explicit_R(pose[3:])
    vp = np.stack([np.cos(p.beta), np.sin(p.beta), np.zeros(3)], axis=-1)
    P = (R @ (p.b * vp).T).T                              # p_i = R b v'_i, one row per leg
    Bi = pose[:3] + P
    for s in ALL_MODES:
        q = robot.inverse_kinematics(pose, branches=s)
        np.testing.assert_array_equal(q[:3], pose[:3])
        m = kinematics.singularity_measures(p, pose, q)
        if np.abs(m["type1"]).min() < 0.05:
            continue                      # this mode's legs are near gamma = 0 here
        u = np.stack([np.cos(q[3:]), np.sin(q[3:]), np.zeros(3)], axis=-1)
        A = np.array([pose[0], pose[1], 0.0]) + p.a * u
        np.testing.assert_allclose(np.linalg.norm(Bi - A, axis=-1), p.l, rtol=0, atol=64 * EPS)
        np.testing.assert_array_equal(np.sign(np.cross(P, u)[:, 2]), s)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_ik_fk_round_trip_in_all_eight_working_modes(name):
    p = ROBOTS[name]
    robot = pp3rss.Robot(p)
    rng = np.random.default_rng(7)
    done = 0
    for s in ALL_MODES:
        pose = p.home + rng.uniform(-1, 1, 6) * [0.01, 0.01, 0.005, 0.02, 0.02, 0.1]
        q = robot.inverse_kinematics(pose, branches=s)
        # the working mode is the sign of sin(theta_i - atan2(E1, E2)) (eq. 8)
        E1, E2, _ = kinematics.ik_coefficients(p, pose)
        np.testing.assert_array_equal(np.sign(np.sin(q[3:] - np.arctan2(E1, E2))), s)
        m = kinematics.singularity_measures(p, pose, q)
        if abs(m["type2"]) < 0.02:
            continue          # this mode is close to a parallel singularity here: FK ill-posed
        guess = pose + rng.uniform(-1, 1, 6) * 1e-3
        back = robot.forward_kinematics(q, guess=guess, branches=s)
        # Newton stops at closure residual 1e-12 m; pose error <= residual * |(W E)^-1|
        # <= 1e-12 * cond / b, cond < 1e3 here
        np.testing.assert_allclose(back, pose, rtol=0, atol=1e-8)
        done += 1
    assert done >= 4, "too few working modes away from type II singularities"


def test_fk_refuses_wrong_working_mode():
    p = ROBOTS["paper"]
    robot = pp3rss.Robot(p)
    q = robot.inverse_kinematics(p.home, branches=[1, 1, 1])
    with pytest.raises(pp3rss.ConvergenceError, match="working mode"):
        robot.forward_kinematics(q, guess=p.home, branches=[-1, 1, 1])


@pytest.mark.parametrize("name", list(ROBOTS))
def test_fk_default_guess_works_at_any_yaw(name):
    """Forward kinematics without a guess finds poses of any yaw (defect 12: from home it
    failed beyond ~80-90 deg): the default guess turns home by the yaw the theta_i turned
    (kinematics.fk_guess), exact for a yawed home and near for tilted ones; many turns are
    kept.  Home itself as the guess fails at some of these yaws (so the test can fail)."""
    p = ROBOTS[name]
    robot = pp3rss.Robot(p)
    th_home = robot.inverse_kinematics(p.home)[3:]
    home_fails = 0
    for deg in (60, 100, 150, 180, 230, -100, -179, 3600 + 135):
        for tilt in ((0.0, 0.0, 0.0), (0.02, 0.08, -0.1)):
            pose = p.home.copy()
            pose[5] += np.radians(deg)
            pose[2:5] += tilt
            q = robot.inverse_kinematics(pose, theta_ref=th_home + np.radians(deg))
            guess = kinematics.fk_guess(p, q)
            if tilt == (0.0, 0.0, 0.0):     # exact for a yawed home: theta_i - yaw is constant
                np.testing.assert_allclose(guess, pose, rtol=0, atol=1e-12 * (1 + abs(deg)))
            # Newton stops at closure residual 1e-12 m; pose error <= residual / b * cond
            np.testing.assert_allclose(robot.forward_kinematics(q), pose, rtol=0, atol=1e-8)
            try:
                robot.forward_kinematics(q, guess=p.home)
            except pp3rss.ConvergenceError:
                home_fails += 1
    assert home_fails >= 4


def test_fk_failure_mentions_the_guess():
    p = ROBOTS["paper"]
    q = pp3rss.Robot(p).inverse_kinematics(p.home)
    q[2] += 5.0
    with pytest.raises(pp3rss.ConvergenceError, match="--guess"):
        kinematics.forward_kinematics(p, q)


@pytest.mark.parametrize("name", ["paper", "random1", "random3"])
def test_theta_continuity_over_several_yaw_turns(name):
    p = ROBOTS[name]
    robot = pp3rss.Robot(p)
    yaw = p.home[5] + np.linspace(0, 6 * np.pi, 721)          # three full turns, 1.5 deg steps
    poses = np.tile(p.home, (yaw.size, 1))
    poses[:, 5] = yaw
    q = robot.inverse_kinematics(poses, continuous=True)
    dtheta = np.diff(q[:, 3:], axis=0)
    assert np.all(np.abs(dtheta) < 0.2), "theta jumps along the sweep"
    # the first sample follows the single-pose rule (theta in (-pi, pi])
    np.testing.assert_allclose(q[0], robot.inverse_kinematics(poses[0]), atol=1e3 * EPS)
    # every sample is the single-pose solution up to 2 pi
    single = robot.inverse_kinematics(poses)
    np.testing.assert_allclose(np.angle(np.exp(1j * (q[:, 3:] - single[:, 3:]))), 0,
                               atol=1e3 * EPS)
    level = np.allclose(p.home[3:5], 0)
    if level:
        # a pure yaw at a level pose turns the whole parallel robot: theta_i - yaw constant
        np.testing.assert_allclose(q[:, 3:] - yaw[:, None],
                                   np.broadcast_to(q[0, 3:] - yaw[0], (yaw.size, 3)), rtol=0,
                                   atol=1e3 * EPS * 6 * np.pi)
    else:
        # a yaw about the vertical axis through M with tilt kept: after each full turn the
        # robot is back, so theta_i has grown by exactly 2 pi per turn
        for k in (240, 480, 720):
            np.testing.assert_allclose(q[k, 3:] - q[0, 3:], 2 * np.pi * k / 240, atol=1e-9)
    assert np.all(q[-1, 3:] - q[0, 3:] > 5.9 * np.pi)
    # forward kinematics along the sweep gives back the growing yaw
    sub = q[::8]
    back = robot.forward_kinematics_trajectory(sub, guess=poses[0])
    np.testing.assert_allclose(back, poses[::8], rtol=0, atol=1e-8)


@pytest.mark.parametrize("name", ["paper", "random0", "random2"])
def test_forward_kinematics_trajectory_reproduces_motion(name):
    p = ROBOTS[name]
    robot = pp3rss.Robot(p)
    t = np.linspace(0, 3, 151)
    pose, _, _ = smooth_motion(p, t, amplitude=(0.03, 0.03, 0.01, 0.05, 0.05, 2.0), seed=5)
    q = robot.inverse_kinematics(pose, continuous=True)
    back = robot.forward_kinematics_trajectory(q, guess=pose[0])
    np.testing.assert_allclose(back, pose, rtol=0, atol=1e-8)


# --- velocity and acceleration level ---------------------------------------------------------

@pytest.mark.parametrize("name,seed", CASES)
def test_jacobian_against_finite_differences_of_ik(name, seed):
    p = ROBOTS[name]
    robot = pp3rss.Robot(p)
    pose0, pd0, pdd0 = random_state(p, seed)
    q0 = robot.inverse_kinematics(pose0)

    def curve_q(t):
        return robot.inverse_kinematics(pose0 + t * pd0 + 0.5 * t * t * pdd0, theta_ref=q0[3:])

    def curve_R(t):
        return rotation_matrix((pose0 + t * pd0 + 0.5 * t * t * pdd0)[3:])

    qd_fd = d1(curve_q)
    Omega_fd = vee(d1(curve_R) @ rotation_matrix(pose0[3:]).T)
    J = robot.jacobian(pose0)
    Xd = np.concatenate([pd0[:3], Omega_fd])
    close(J @ qd_fd, Xd, FD1_TOL * np.linalg.norm(J, 2))
    # and the inverse direction (the IK rates from J^-1): column by column along each pose axis
    for j in range(6):
        e = np.eye(6)[j]
        dq = d1(lambda s: robot.inverse_kinematics(pose0 + s * e, theta_ref=q0[3:]), 1e-3)
        dR = d1(lambda s: rotation_matrix((pose0 + s * e)[3:]), 1e-3)
        dX = np.concatenate([e[:3], vee(dR @ rotation_matrix(pose0[3:]).T)])
        # step 1e-3 in the pose: rounding 2.08 eps 4 / 1e-3 ~ 2e-12, truncation (1e-3/0.1)^8
        close(np.linalg.solve(J, dX), dq, FD1_TOL * 10)


def test_jacobian_structure_eqs_9_11():
    p = ROBOTS["random2"]
    pose = random_state(p, 3)[0]
    J, J1, J2 = kinematics.jacobian(p, pose)
    np.testing.assert_array_equal(J[:3, :3], np.eye(3))
    np.testing.assert_array_equal(J[:3, 3:], 0)
    np.testing.assert_array_equal(J[3:, :2], 0)       # x, y do not enter the loop closure
    np.testing.assert_allclose(J2 @ J, J1, rtol=0, atol=1e3 * EPS)


@pytest.mark.parametrize("name,seed", CASES)
def test_joint_rates_against_finite_differences_of_ik(name, seed):
    p = ROBOTS[name]
    robot = pp3rss.Robot(p)
    pose0, pd0, pdd0 = random_state(p, seed)
    q0 = robot.inverse_kinematics(pose0)

    def curve_q(t):
        return robot.inverse_kinematics(pose0 + t * pd0 + 0.5 * t * t * pdd0, theta_ref=q0[3:])

    q, qd, qdd = robot.joint_rates(pose0, pd0, pdd0)
    np.testing.assert_array_equal(q, q0)
    close(qd, d1(curve_q), FD1_TOL)
    close(qdd, d2(curve_q), FD2_TOL)
    # back to Euler-angle rates: the two maps are inverse to rounding (cond(W) < 1e2 here)
    pd_back, pdd_back = robot.task_rates(pose0, qd, qdd)
    close(pd_back, pd0, 1e3 * EPS)
    close(pdd_back, pdd0, 1e3 * EPS)


@pytest.mark.parametrize("name,seed", CASES)
def test_state_from_task_equals_state_from_joint(name, seed):
    p = ROBOTS[name]
    pose0, pd0, pdd0 = random_state(p, seed)
    st = kinematics.state_from_task(p, pose0, pd0, pdd0)
    sj = kinematics.state_from_joint(p, pose0, st.qd, st.qdd)
    # exact relations solved two ways; differences are rounding amplified by cond(W) < 1e2
    for field in ("q", "qd", "qdd", "Omega", "Omega_dot", "omega_l", "alpha_l", "a_A", "a_B",
                  "n", "u", "t", "k", "W"):
        close(getattr(sj, field), getattr(st, field), 1e3 * EPS)


@pytest.mark.parametrize("name,seed", CASES)
def test_leg_velocities_and_accelerations_against_geometry(name, seed):
    """omega_i = n x n-dot, alpha_i = n x n-ddot (eqs. 12, 14), a_A, a_B (eq. 13), Omega, Omega-dot,
    all against finite differences of the explicit geometry in time."""
    p = ROBOTS[name]
    pose0, pd0, pdd0 = random_state(p, seed)
    ref = geometry(p, pose0)["theta"]

    def at(key):
        return lambda t: geometry(p, pose0 + t * pd0 + 0.5 * t * t * pdd0, ref=ref)[key]

    s = kinematics.state_from_task(p, pose0, pd0, pdd0)
    n = geometry(p, pose0, ref=ref)["n"]
    nd, ndd = d1(at("n")), d2(at("n"))
    close(s.n, n, 1e3 * EPS)
    close(s.omega_l, np.cross(n, nd), FD1_TOL)
    close(s.alpha_l, np.cross(n, ndd), FD2_TOL)
    # no spin about the link (eq. 12), and n-dot = omega x n
    np.testing.assert_allclose(np.einsum("ij,ij->i", s.omega_l, s.n), 0, atol=1e3 * EPS)
    close(np.cross(s.omega_l, s.n), nd, FD1_TOL)
    close(s.a_A, d2(at("A")), FD2_TOL)
    close(s.a_B, d2(at("B")), FD2_TOL)
    R0 = rotation_matrix(pose0[3:])
    close(s.Omega, vee(d1(at("R")) @ R0.T), FD1_TOL)
    close(s.Omega_dot, vee(d2(at("R")) @ R0.T), FD2_TOL)
    close(s.qd[3:], d1(at("theta")), FD1_TOL)
    close(s.qdd[3:], d2(at("theta")), FD2_TOL)


# --- errors: unreachable and singular -------------------------------------------------------

def one_leg_out_of_reach(p):
    """A pose of the paper robot where leg 2 alone cannot close: near the top of the workspace,
    tilted about the horizontal axis perpendicular to v'_2 so that B_2 rises and B_1, B_3 drop."""
    axis = np.array([np.sin(p.beta[1]), -np.cos(p.beta[1]), 0.0])   # rotation raises B_2
    eps = 0.1
    pose = np.array([0.0, 0.0, 0.68, -eps * axis[0], -eps * axis[1], 0.0])
    if kinematics.reach_margin(p, pose)[1] > 0:
        pose[3:5] *= -1
    return pose


def test_unreachable_pose_names_leg():
    p = ROBOTS["paper"]
    robot = pp3rss.Robot(p)
    bad = one_leg_out_of_reach(p)
    margin = robot.reach_margin(bad)
    assert margin[1] < 0 and margin[0] > 0 and margin[2] > 0 and np.all(np.isfinite(margin))
    with pytest.raises(UnreachableError, match=r"the pose \(leg 2\)") as exc:
        robot.inverse_kinematics(bad)
    assert exc.value.legs == [[2]]


def test_unreachable_batch_names_the_sample_and_never_returns_nan():
    p = ROBOTS["paper"]
    robot = pp3rss.Robot(p)
    poses = np.tile(p.home, (6, 1))
    poses[:, 0] = np.linspace(0, 0.1, 6)
    poses[4] = one_leg_out_of_reach(p)
    with pytest.raises(UnreachableError, match=r"sample 4 \(leg 2\)") as exc:
        robot.inverse_kinematics(poses)
    assert exc.value.samples.tolist() == [[4]]
    t = np.linspace(0, 0.5, 6)
    with pytest.raises(UnreachableError, match=r"sample 4 \(t = 0\.4 s\)"):
        robot.inverse_kinematics(poses, time=t)
    # every path through the kinematics raises instead of returning NaN
    for call in (lambda: robot.jacobian(poses), lambda: robot.inverse_dynamics(poses, 0, 0),
                 lambda: robot.mass_matrix(poses), lambda: robot.joint_rates(poses, 0, 0),
                 lambda: robot.singularity_measures(poses)):
        with pytest.raises(UnreachableError, match="sample 4"):
            call()
    # a far-away pose (all legs) and a NaN pose
    with pytest.raises(UnreachableError, match="leg 1, 2, 3"):
        robot.inverse_kinematics([0, 0, 5.0, 0, 0, 0])
    nan_pose = p.home.copy()
    nan_pose[2] = np.nan
    # a NaN is bad input, not an unreachable pose (issue 9): the message names it
    with pytest.raises(pp3rss.InputError, match=r"pose is not finite, component 2 \(z\): nan"):
        robot.inverse_kinematics(nan_pose)
    with pytest.raises(pp3rss.InputError, match=r"component 2 \(z\)"):   # the function alone
        kinematics.inverse_kinematics(p, nan_pose)
    q_ok = robot.inverse_kinematics(np.delete(poses, 4, axis=0))
    assert np.all(np.isfinite(q_ok))


def type1_singular_pose(p, leg=1, gap=1e-9):
    """A tilted pose of the paper robot where leg ``leg`` (0-based) has its acos argument at
    1 - gap (the two IK branches meet: n_i . t_i = 0, type I), the other legs well inside."""
    base = one_leg_out_of_reach(p)
    lo, hi = 0.55, base[2]          # leg reachable at lo, not at hi: bisect on z

    def c(z):
        pose = base.copy()
        pose[2] = z
        E1, E2, E3 = kinematics.ik_coefficients(p, pose)
        return (E3 / np.hypot(E1, E2))[leg]

    assert c(lo) < 1 < c(hi)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if c(mid) < 1 - gap else (lo, mid)
    pose = base.copy()
    pose[2] = lo
    return pose


def test_type1_singularity_is_refused_naming_sample_and_leg():
    p = ROBOTS["paper"]
    robot = pp3rss.Robot(p)
    sing = type1_singular_pose(p)
    m = robot.singularity_measures(sing)
    # acos argument 1 - 1e-9: |n . t| ~ sqrt(2e-9) * 2ab/(2al) ~ 1e-5 for leg 2, others O(0.1)
    assert abs(m["type1"][1]) < 1e-4 and np.all(np.abs(m["type1"][[0, 2]]) > 0.05)
    # the Jacobian is singular there: the theta_2 column of J1 vanishes
    J, J1, J2 = kinematics.jacobian(p, sing)
    assert abs(J1[4, 4]) < 1e-4 * p.a
    poses = np.tile(p.home, (5, 1))
    poses[2] = sing
    with pytest.raises(SingularityError, match=r"sample 2\b.*type I.*leg 2"):
        robot.inverse_dynamics(poses, np.zeros(6), np.zeros(6))
    with pytest.raises(SingularityError, match=r"sample 2 \(t = 0\.2 s\)"):
        robot.inverse_dynamics(poses, 0, 0, time=np.linspace(0, 0.4, 5))
    with pytest.raises(SingularityError, match=r"the state.*leg 2"):
        robot.inverse_dynamics(sing, np.zeros(6), np.zeros(6))
    with pytest.raises(SingularityError, match="leg 2"):
        robot.inverse_dynamics_joint(sing, np.zeros(6), np.zeros(6))
    # away from it the same batch is accepted and finite
    assert np.all(np.isfinite(robot.inverse_dynamics(np.delete(poses, 2, 0), 0, 0)))


# --- batch = single ----------------------------------------------------------------------------

def test_batch_equals_single_for_ik_and_jacobian():
    p = ROBOTS["random1"]
    robot = pp3rss.Robot(p)
    rng = np.random.default_rng(3)
    poses = p.home + rng.uniform(-1, 1, (4, 3, 6)) * [0.02, 0.02, 0.01, 0.04, 0.04, 0.5]
    q = robot.inverse_kinematics(poses)
    J = robot.jacobian(poses)
    assert q.shape == (4, 3, 6) and J.shape == (4, 3, 6, 6)
    q2 = robot.inverse_kinematics(poses.reshape(12, 6))
    J2 = robot.jacobian(poses.reshape(12, 6))
    assert q2.shape == (12, 6) and J2.shape == (12, 6, 6)
    for i in range(4):
        for j in range(3):
            qs = robot.inverse_kinematics(poses[i, j])
            Js = robot.jacobian(poses[i, j])
            assert qs.shape == (6,) and Js.shape == (6, 6)
            np.testing.assert_allclose(q[i, j], qs, rtol=0, atol=4 * EPS)
            np.testing.assert_allclose(q2[3 * i + j], qs, rtol=0, atol=4 * EPS)
            # np.linalg.solve on a stack may take a different path than on one matrix
            np.testing.assert_allclose(J[i, j], Js, rtol=0, atol=1e3 * EPS * np.abs(Js).max())
            np.testing.assert_allclose(J2[3 * i + j], Js, rtol=0,
                                       atol=1e3 * EPS * np.abs(Js).max())


def test_continuous_angles_remove_the_turns_np_unwrap_removes():
    """Whole turns counted as np.unwrap counts them: random jumps of up to 6 turns (to the
    round-off of 2 pi times the turns), and jumps of exactly an odd number of half turns,
    where the nearest turn is a tie that np.unwrap breaks towards zero (np.round to even
    would not)."""
    from pp3rss.kinematics import continuous_angles
    rng = np.random.default_rng(0)
    th = rng.uniform(-20.0, 20.0, (5000, 3))
    th[0] = 0.3                             # the first sample already the one nearest 0
    np.testing.assert_allclose(continuous_angles(th), np.unwrap(th, axis=0), rtol=0,
                               atol=1e-11)
    ties = np.zeros((3, 3))
    ties[1] = [3 * np.pi, 5 * np.pi, -3 * np.pi]
    ties[2] = ties[1] + 0.1
    np.testing.assert_allclose(continuous_angles(ties), np.unwrap(ties, axis=0), rtol=0,
                               atol=1e-14)
