"""Robot's public calls answer finite numbers or raise the project's located error.

A NaN or inf argument is named (argument, sample, component); a result that is not finite at
finite inputs is either a singular configuration (SingularityError naming the kind) or an
overflow of double precision (InputError naming the largest input); nothing returns NaN, and no
bare numpy error (LinAlgError) escapes.  Also: the singularity measures of the working mode
asked for (issue 8, defects 1 and 4).
"""
import numpy as np
import pytest

import pp3rss
from pp3rss import InputError, Robot, SingularityError, kinematics
from pp3rss.testing import random_params

from helpers import explicit_R

ROBOT = Robot(random_params(2))
HOME = ROBOT.home
Q_HOME = ROBOT.inverse_kinematics(HOME)
Z6 = np.zeros(6)

#: every public call, with finite arguments: (name, call(pose, rate, q))
CALLS = [
    ("inverse_kinematics", lambda r, x, v, q: r.inverse_kinematics(x)),
    ("forward_kinematics", lambda r, x, v, q: r.forward_kinematics(q)),
    ("forward_kinematics_trajectory", lambda r, x, v, q: r.forward_kinematics_trajectory(
        np.stack([q, q]))),
    ("reach_margin", lambda r, x, v, q: r.reach_margin(x)),
    ("jacobian", lambda r, x, v, q: r.jacobian(x)),
    ("singularity_measures", lambda r, x, v, q: r.singularity_measures(x)["type2"]),
    ("joint_rates", lambda r, x, v, q: np.concatenate(r.joint_rates(x, v, v))),
    ("task_rates", lambda r, x, v, q: np.concatenate(r.task_rates(x, v, v))),
    ("inverse_dynamics (numba)", lambda r, x, v, q: r.inverse_dynamics(x, v, v)),
    ("inverse_dynamics (numpy)", lambda r, x, v, q: r.inverse_dynamics(x, v, v,
                                                                       backend="numpy")),
    ("inverse_dynamics_joint", lambda r, x, v, q: r.inverse_dynamics_joint(x, v, v)),
    ("mass_matrix", lambda r, x, v, q: r.mass_matrix(x)),
    ("bias_forces", lambda r, x, v, q: r.bias_forces(x, v)),
    ("gravity_forces", lambda r, x, v, q: r.gravity_forces(x)),
    ("forward_dynamics", lambda r, x, v, q: r.forward_dynamics(q, v, v)),
    ("energy", lambda r, x, v, q: np.array(r.energy(x, v))),
]
IDS = [c[0] for c in CALLS]


@pytest.mark.parametrize("name, call", CALLS, ids=IDS)
def test_finite_answers_at_an_ordinary_state(name, call):
    out = call(ROBOT, HOME, np.full(6, 0.1), Q_HOME)
    assert np.all(np.isfinite(out))


@pytest.mark.parametrize("name, call", CALLS, ids=IDS)
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_non_finite_argument_is_named(name, call, bad):
    """NaN in the pose (or q) and in the rates: InputError naming the argument and component."""
    x, v, q = HOME.copy(), np.full(6, 0.1), Q_HOME.copy()
    x[2] = q[2] = bad
    with pytest.raises(InputError, match=r"(pose|q) is not finite(| at sample 0), component 2 "
                                         r"\((z|q_z)\): (nan|inf)"):
        call(ROBOT, x, v, q)
    if name in ("inverse_kinematics", "forward_kinematics", "forward_kinematics_trajectory",
                "reach_margin", "jacobian", "singularity_measures", "mass_matrix",
                "gravity_forces"):
        return                                  # no rate argument
    v[4] = bad
    with pytest.raises(InputError, match=r"is not finite, component 4 \((pitch|theta2)\): "
                                         r"(nan|inf)"):
        call(ROBOT, HOME, v, Q_HOME)


@pytest.mark.parametrize("name", ["joint_rates", "task_rates", "inverse_dynamics (numba)",
                                  "inverse_dynamics (numpy)", "inverse_dynamics_joint",
                                  "bias_forces", "forward_dynamics", "energy"])
def test_an_overflow_is_named(name):
    """A yaw rate of 1e160 rad/s (finite) squares to inf: an InputError naming the overflow
    and the largest input, never NaN."""
    call = dict(CALLS)[name]
    v = np.zeros(6)
    v[5] = 1e160
    with pytest.raises(InputError, match=r"overflow of double precision at the state \(\w+ "
                                         r"reaches 1e\+160\): inputs too large"):
        call(ROBOT, HOME, v, Q_HOME)


def _type2_singular():
    """A robot and a reachable pose with det W = 0 exactly: level platform in the base plane
    (z = 0), so every middle link is horizontal (n_iz = 0) and W = [p_i x n_i] has zero first
    two columns (p_i horizontal too)."""
    p = Robot.paper().params.replace(l=0.5, c_l=0.25, home=[0.0, 0.0, 0.3, 0.0, 0.0, 0.0])
    pose = np.array([0.01, -0.02, 0.0, 0.0, 0.0, 0.4])
    return Robot(p), pose


@pytest.mark.parametrize("name", ["jacobian", "task_rates", "inverse_dynamics (numba)",
                                  "inverse_dynamics (numpy)", "inverse_dynamics_joint",
                                  "mass_matrix", "bias_forces", "gravity_forces",
                                  "forward_dynamics"])
def test_an_exact_type2_singularity_is_named(name):
    """At det W = 0 (exactly) the calls that solve with W raise SingularityError naming type
    II (the Jacobian used to raise a bare LinAlgError, the others returned inf/NaN)."""
    robot, pose = _type2_singular()
    q = robot.inverse_kinematics(pose)
    m = kinematics.singularity_measures(robot.params, pose, q)
    assert m["type2"] == 0.0 and np.all(np.abs(m["type1"]) > 0.1)
    v = np.full(6, 0.1)
    call = dict(CALLS)[name]
    unchecked = {
        "inverse_dynamics (numba)": lambda r, x, v, q: r.inverse_dynamics(x, v, v, check=False),
        "inverse_dynamics (numpy)": lambda r, x, v, q: r.inverse_dynamics(
            x, v, v, check=False, backend="numpy"),
        "inverse_dynamics_joint": lambda r, x, v, q: r.inverse_dynamics_joint(x, v, v,
                                                                              check=False),
        "forward_dynamics": lambda r, x, v, q: r.forward_dynamics(q, v, v, guess=x,
                                                                  check=False),
        "jacobian": lambda r, x, v, q: r.jacobian(x, check=False),
        "task_rates": lambda r, x, v, q: np.concatenate(r.task_rates(x, v, v, check=False)),
        "mass_matrix": lambda r, x, v, q: r.mass_matrix(x, check=False),
        "bias_forces": lambda r, x, v, q: r.bias_forces(x, v, check=False),
        "gravity_forces": lambda r, x, v, q: r.gravity_forces(x, check=False)}[name]
    # checked (the default): too close to a singularity, before any arithmetic
    if not name.startswith("inverse_dynamics") and name != "forward_dynamics":
        with pytest.raises(SingularityError, match=r"too close to a singularity at the "
                                                   r"state: type II \(parallel\)"):
            call(robot, pose, v, q)
    # unchecked: the non-finite result is named as a singular configuration
    with pytest.raises(SingularityError, match=r"not finite at the state, a singular "
                                               r"configuration: type II \(parallel\)"):
        unchecked(robot, pose, v, q)
    # in a batch the sample is named
    poses = np.stack([robot.home, pose, robot.home])
    if name == "jacobian":
        with pytest.raises(SingularityError, match=r"the Jacobian: not finite at sample 1, a "
                                                   r"singular"):
            robot.jacobian(poses, check=False)
        J = robot.jacobian(poses[[0, 2]])
        assert np.all(np.isfinite(J))


def test_singularity_measures_of_the_chosen_working_mode():
    """Robot.singularity_measures(pose, branches=s) is of working mode s (defect 1: it gave the
    robot's own mode), checked against explicit geometry: n_i . (e3 x u_i) with u_i from the
    chosen theta_i."""
    r = Robot.paper()
    pose = r.home + np.array([0.02, -0.01, 0.01, 0.05, -0.04, 0.3])
    R = explicit_R(pose[3:])
    vp = np.stack([np.cos(r.params.beta), np.sin(r.params.beta), np.zeros(3)], axis=-1)
    B = pose[:3] + (R @ (r.params.b * vp).T).T
    own = r.singularity_measures(pose)
    for s in ([-1, 1, 1], [1, -1, -1]):
        q = r.inverse_kinematics(pose, branches=s)
        u = np.stack([np.cos(q[3:]), np.sin(q[3:]), np.zeros(3)], axis=-1)
        n = (B - (np.array([pose[0], pose[1], 0.0]) + r.params.a * u)) / r.params.l
        t = np.cross([0.0, 0.0, 1.0], u)
        m = r.singularity_measures(pose, branches=s)
        np.testing.assert_allclose(m["type1"], np.einsum("ij,ij->i", n, t), rtol=0,
                                   atol=1e-14)
        np.testing.assert_allclose(m["type2"], np.linalg.det(np.cross(B - pose[:3], n))
                                   / r.params.b ** 3, rtol=0, atol=1e-14)
        for key in ("type1", "type2", "cond"):
            np.testing.assert_array_equal(r.singularity_measures(pose, q=q)[key], m[key])
        assert np.abs(m["type1"] - own["type1"]).max() > 0.1     # a different mode indeed


def test_robot_errors_are_project_errors():
    """Every error above is a Pp3rssError (the CLI prints those on one line)."""
    for cls in (InputError, SingularityError):
        assert issubclass(cls, pp3rss.Pp3rssError)


# --- a singular but finite configuration (issue 8, defect 4: finite nonsense) -----------------

def _near_type2(level=1e-13):
    """The paper robot in working mode [1, 1, -1] at a pose with |det W| / b^3 below level,
    found by bisection on the pitch from a pose a review found (|det W| / b^3 = 3e-9 there):
    reachable, with type I and Euler measures far from 0.  There W^-1 and k^-1 give finite
    numbers of 1e20 .. 1e60 that mean nothing."""
    r0 = Robot.paper()
    robot = Robot(r0.params.replace(branches=[1, 1, -1]))
    x = np.array([0.0, 0.0, 0.57528193, -0.30020097, -0.35873229, 1.25262048])

    def det(pitch):
        y = x.copy()
        y[4] = pitch
        return float(robot.singularity_measures(y)["type2"])
    lo, hi = x[4] - 1e-4, x[4] + 1e-4
    assert np.sign(det(lo)) != np.sign(det(hi))
    while abs(det(0.5 * (lo + hi))) > level:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if np.sign(det(mid)) == np.sign(det(lo)) else (lo, mid)
    x[4] = 0.5 * (lo + hi)
    m = robot.singularity_measures(x)
    assert abs(m["type2"]) <= level and np.all(np.abs(m["type1"]) > 0.1) and m["euler"] > 0.9
    return robot, x


#: every Robot method that maps through W^-1, k_i^-1 or E^-1, called at (robot, pose, q, v)
NEAR_CALLS = [
    ("mass_matrix", lambda r, x, q, v, **k: r.mass_matrix(x, **k)),
    ("bias_forces", lambda r, x, q, v, **k: r.bias_forces(x, v, **k)),
    ("gravity_forces", lambda r, x, q, v, **k: r.gravity_forces(x, **k)),
    ("forward_dynamics", lambda r, x, q, v, **k: r.forward_dynamics(q, v, v, guess=x, **k)),
    ("jacobian", lambda r, x, q, v, **k: r.jacobian(x, **k)),
    ("joint_rates", lambda r, x, q, v, **k: np.concatenate(r.joint_rates(x, v, v, **k))),
    ("task_rates", lambda r, x, q, v, **k: np.concatenate(r.task_rates(x, v, v, **k))),
    ("energy", lambda r, x, q, v, **k: np.array(r.energy(x, v, **k))),
    ("state", lambda r, x, q, v, **k: r.state(x, v, v, **k).qd),
    ("joint_state", lambda r, x, q, v, **k: r.joint_state(x, v, v, **k).Omega),
    ("inverse_dynamics_joint", lambda r, x, q, v, **k: r.inverse_dynamics_joint(x, v, v, **k)),
    ("inverse_dynamics", lambda r, x, q, v, **k: r.inverse_dynamics(x, v, v, **k)),
]


@pytest.mark.parametrize("name, call", NEAR_CALLS, ids=[c[0] for c in NEAR_CALLS])
def test_a_singular_finite_configuration_raises_unless_check_false(name, call):
    """At |det W| / b^3 < 1e-13 (finite results: M up to ~1e34) every method raises the
    located SingularityError with the robot's tolerance, in a batch naming the sample;
    check=False answers finite numbers (for users who study singularities) that blow up
    against the ordinary state's."""
    robot, x = _near_type2()
    q = robot.inverse_kinematics(x)
    v = np.full(6, 0.1)
    with pytest.raises(SingularityError, match=r"too close to a singularity at the state: "
                                               r"type II \(parallel\).*tolerance 0\.001"):
        call(robot, x, q, v)
    xs = np.stack([robot.home, x])
    qs = robot.inverse_kinematics(xs)
    if name != "forward_dynamics":
        with pytest.raises(SingularityError, match=r"at sample 1\b"):
            call(robot, xs, qs, v)
    if name == "forward_dynamics":
        # M is numerically singular there (its solve overflows): unchecked, that is the
        # located "not finite" error; a pose at |det W| / b^3 ~ 1e-7 still answers
        with pytest.raises(SingularityError, match=r"not finite at the state, a singular "
                                                   r"configuration: type II"):
            call(robot, x, q, v, check=False)
        robot, x = _near_type2(1e-7)
        q = robot.inverse_kinematics(x)
        with pytest.raises(SingularityError, match=r"too close to a singularity"):
            call(robot, x, q, v)
    out = call(robot, x, q, v, check=False)
    ordinary = call(robot, robot.home, robot.inverse_kinematics(robot.home), v, check=False)
    assert np.all(np.isfinite(out)) and np.all(np.isfinite(ordinary))
    if name in ("mass_matrix", "jacobian", "task_rates", "joint_state"):
        # these solve with W: |det W| ~ 1e-13 blows them up (the task -> joint rates divide by
        # k_i only, which is far from 0 here, so joint_rates and state stay ordinary)
        assert np.abs(out).max() > 1e6 * np.abs(ordinary).max()
    # a looser tolerance than the distance lets it pass
    loose = Robot(robot.params, singularity_tol=0.0)
    assert np.all(np.isfinite(call(loose, x, q, v)))


@pytest.mark.parametrize("name, call", NEAR_CALLS, ids=[c[0] for c in NEAR_CALLS])
def test_inside_the_tolerance_with_finite_answers_raises(name, call):
    """Inside the singularity tolerance but far from overflow (|det W| / b^3 ~ 3e-4 < 1e-3:
    every answer finite, so the compiled paths do not fall back to the reference): the
    tolerance itself refuses the state, single and in a batch (naming the sample)."""
    robot, x = _near_type2()
    x[4] += 2e-4                    # |det W| / b^3 grows ~1.4 per rad of pitch here
    assert 1e-4 < abs(robot.singularity_measures(x)["type2"]) < 1e-3
    q = robot.inverse_kinematics(x)
    v = np.full(6, 0.1)
    assert np.all(np.isfinite(call(robot, x, q, v, check=False)))
    with pytest.raises(SingularityError, match=r"type II \(parallel\).*tolerance 0\.001"):
        call(robot, x, q, v)
    if name != "forward_dynamics":
        xs = np.stack([robot.home, robot.home, x])       # (N, 6) batches: the compiled paths
        with pytest.raises(SingularityError, match=r"at sample 2\b"):
            call(robot, xs, robot.inverse_kinematics(xs), np.tile(v, (3, 1)))


@pytest.mark.parametrize("name", ["joint_rates", "task_rates", "inverse_dynamics (numba)",
                                  "inverse_dynamics (numpy)", "inverse_dynamics_joint",
                                  "bias_forces", "forward_dynamics", "energy"])
def test_rates_of_another_batch_shape_are_named(name):
    """Poses of batch (4,) with rates of batch (3,) raise InputError naming both arguments
    and their shapes (a bare numpy ValueError before)."""
    call = dict(CALLS)[name]
    x = np.tile(HOME, (4, 1))
    q = np.tile(Q_HOME, (4, 1))
    v = np.full((3, 6), 0.1)
    with pytest.raises(InputError, match=r"the batch shapes of .*\(4, 6\).*\(3, 6\).* do not "
                                         r"broadcast together"):
        call(ROBOT, x, v, q)
