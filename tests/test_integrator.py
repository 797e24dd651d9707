"""The compiled RK45 loop of simulate (issue 13) against scipy's solve_ivp (the reference):
the same method, so on 1 kHz samples (one step per sample) the same numbers to round-off; on
coarse samples (several steps per interval, the step size carried from one to the next) both
meet their tolerance against a DOP853 run at rtol 1e-12; the singularity stop at the same time;
the same located errors."""
import numpy as np
import pytest

from pp3rss import Robot, SingularityError
from pp3rss.analysis import actuator_motion
from pp3rss.motions import Motion
from pp3rss.simulate import simulate
from pp3rss.testing import random_params, smooth_motion


def _forces(seed, dt, T):
    robot = Robot(random_params(seed))
    t = np.arange(0, T + 1e-12, dt)
    pose, pd, pdd = smooth_motion(robot.params, t, seed=seed)
    return robot, t, actuator_motion(robot, Motion(t, pose, pd, pdd))


@pytest.mark.parametrize("seed", [1, 7])
def test_one_step_per_sample_is_scipys_arithmetic(seed):
    """At 1 kHz both take one step per sample interval (the restart limits the step): the same
    stages, weights and sums, so the states agree to a few ulps (the forward kinematics inside
    starts from different guesses: pose and q-ddot to the Newton tolerance's effect, 1e-11)."""
    robot, t, act = _forces(seed, 1e-3, 0.3)
    a = simulate(robot, t, act.Q, act.q[0], act.qdot[0], integrator="compiled")
    b = simulate(robot, t, act.Q, act.q[0], act.qdot[0], integrator="scipy")
    assert a.stats["integrator"] == "compiled RK45" and b.stats["integrator"].startswith("scipy")
    assert a.stats["steps"] == b.stats["steps"] == t.size - 1
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-14)
    np.testing.assert_allclose(a.qdot, b.qdot, rtol=0, atol=1e-13)
    np.testing.assert_allclose(a.motion.pose, b.motion.pose, rtol=0, atol=1e-11)
    np.testing.assert_allclose(a.qddot, b.qddot, rtol=0, atol=1e-9 * np.abs(b.qddot).max())
    # the default is the compiled loop
    assert simulate(robot, t[:5], act.Q[:5], act.q[0], act.qdot[0]).stats["integrator"] == \
        "compiled RK45"


@pytest.mark.parametrize("rtol, atol", [(1e-6, 1e-9), (1e-9, 1e-12)])
def test_coarse_samples_meet_the_tolerance(rtol, atol):
    """Samples every 20 ms: several adaptive steps per interval.  Against DOP853 at rtol 1e-12,
    each integrator's global error stays within 100 local tolerances (50 intervals; measured
    ~1e-11 for both at either tolerance: the motion is smooth), and the compiled loop needs no
    more steps than scipy (which re-selects its first step in every interval)."""
    robot, t, act = _forces(3, 2e-2, 1.0)
    ref = simulate(robot, t, act.Q, act.q[0], act.qdot[0], rtol=1e-12, atol=1e-14,
                   method="DOP853")
    runs = {i: simulate(robot, t, act.Q, act.q[0], act.qdot[0], rtol=rtol, atol=atol,
                        integrator=i) for i in ("compiled", "scipy")}
    scale = np.abs(ref.q).max()
    for name, r in runs.items():
        assert np.abs(r.q - ref.q).max() < 100 * (rtol * scale + atol), name
        assert np.abs(r.qdot - ref.qdot).max() < 100 * (rtol * np.abs(ref.qdot).max() + atol)
    assert runs["compiled"].stats["steps"] <= runs["scipy"].stats["steps"]
    assert runs["compiled"].stats["rhs_evaluations"] < runs["scipy"].stats["rhs_evaluations"]


def test_singular_stop_at_the_same_time():
    """Both locate the event where the margin reaches the tolerance: scipy by brentq on its
    dense output, the compiled loop by bisection on the same quartic; the times agree to the
    dense output's accuracy, and the partial motions attached to the errors too."""
    robot = Robot.paper()
    q0 = robot.inverse_kinematics(robot.home)
    Q = robot.gravity_forces(robot.home) + np.array([0, 0, 600.0, 0, 0, 0])
    t = np.linspace(0, 2.0, 201)
    stops = {}
    for integ in ("compiled", "scipy"):
        with pytest.raises(SingularityError, match=r"simulation stopped at t = ") as info:
            simulate(robot, t, np.tile(Q, (t.size, 1)), q0, np.zeros(6), integrator=integ)
        stops[integ] = info.value
    a, b = stops["compiled"], stops["scipy"]
    assert abs(a.time - b.time) < 1e-9
    assert a.simulation.t.size == b.simulation.t.size
    np.testing.assert_allclose(a.simulation.q, b.simulation.q, rtol=0, atol=1e-7)
    assert a.simulation.stats["stopped"]["time"] == pytest.approx(a.time, abs=1e-15)


def test_workspace_left_is_a_located_error_in_both():
    """Forces that pull the piston far down: the legs can no longer close (forward kinematics
    fails inside a step) with the singularity stop switched off; both name the interval."""
    robot = Robot.paper()
    q0 = robot.inverse_kinematics(robot.home)
    Q = robot.gravity_forces(robot.home) + np.array([0, 0, -3000.0, 0, 0, 0])
    t = np.linspace(0, 1.0, 101)
    msgs = []
    for integ in ("compiled", "scipy"):
        with pytest.raises(SingularityError, match=r"simulation stopped between t = .* left the "
                                                   r"workspace") as info:
            simulate(robot, t, np.tile(Q, (t.size, 1)), q0, np.zeros(6), integrator=integ,
                     singularity_tol=0.0)
        msgs.append(str(info.value))
    assert msgs[0] == msgs[1]


def test_integrator_option_errors():
    from pp3rss import InputError
    robot = Robot.paper()
    q0 = robot.inverse_kinematics(robot.home)
    t = np.linspace(0, 0.01, 3)
    Q = np.tile(robot.gravity_forces(robot.home), (3, 1))
    with pytest.raises(InputError, match="unknown integrator 'euler'"):
        simulate(robot, t, Q, q0, np.zeros(6), integrator="euler")
    with pytest.raises(InputError, match="integrator 'compiled' runs RK45"):
        simulate(robot, t, Q, q0, np.zeros(6), integrator="compiled", method="DOP853")
    with pytest.raises(InputError, match="integrator 'compiled' runs RK45"):
        simulate(robot, t, Q, q0, np.zeros(6), integrator="compiled", backend="numpy")
    # other methods still go through scipy by default
    assert simulate(robot, t, Q, q0, np.zeros(6), method="DOP853").stats["integrator"] == \
        "scipy solve_ivp DOP853"


@pytest.mark.parametrize("seed", [1, 5, 8])
def test_compiled_rates_mass_matrix_and_bias_against_the_reference(seed):
    """The kernels the loop and the controller use, at random states (tilts to 0.3 rad, any
    yaw): task_rates_batch against state_from_joint + task_rates; mass_bias (M with the q_x,
    q_y columns by symmetry, plus an added diagonal) and h against dynamics.mass_matrix and
    bias_forces; to round-off (1e-12 of the largest entry)."""
    from pp3rss import dynamics, fast, kinematics
    from pp3rss.fast.layout import with_added_inertia
    from pp3rss.testing import random_states
    p = random_params(seed)
    pose, pd, pdd = random_states(p, 30, seed)
    s = kinematics.state_from_task(p, pose, pd, pdd)
    out_pd, out_pdd = np.empty_like(pose), np.empty_like(pose)
    fast.joint.task_rates_batch(fast.constants(p), pose, s.q, s.qd, s.qdd, out_pd, out_pdd)
    np.testing.assert_allclose(out_pd, pd, rtol=0, atol=1e-12 * np.abs(pd).max())
    np.testing.assert_allclose(out_pdd, pdd, rtol=0, atol=1e-11 * np.abs(pdd).max())
    added = np.array([1.0, 2.0, 3.0, 0.1, 0.2, 0.3])
    cst = with_added_inertia(fast.constants(p), added)
    M_ref = dynamics.mass_matrix(p, pose, q=s.q) + np.diag(added)
    h_ref = dynamics.bias_forces(p, pose, s.qd, q=s.q)
    M, h = np.empty((6, 6)), np.empty(6)
    for k in range(len(pose)):
        guess = pose[k].copy()
        assert fast.joint.mass_bias(cst, s.q[k], s.qd[k], guess, M, h) == 0
        np.testing.assert_allclose(M, M_ref[k], rtol=0, atol=1e-12 * np.abs(M_ref[k]).max())
        np.testing.assert_allclose(h, h_ref[k], rtol=0, atol=1e-12 * np.abs(h_ref[k]).max())


def test_first_step_estimate_uses_the_force_at_its_own_time():
    """One long interval with a ramped force: scipy's first-step estimate evaluates the
    right-hand side at t0 + h0 with the force of that time; the compiled loop must do the same
    to take scipy's steps (with the force of t0 it chose another first step: different step
    counts and states 1e-8 apart)."""
    robot, t, act = _forces(3, 0.2, 0.4)
    k = [0, 2]                                       # two samples 0.4 s apart: one ramp
    a, b = (simulate(robot, t[k], act.Q[k], act.q[0], act.qdot[0], rtol=1e-6, atol=1e-9,
                     integrator=i) for i in ("compiled", "scipy"))
    assert a.stats["steps"] == b.stats["steps"] > 3
    # the same steps: the states agree to round-off (with the force of t0: 3e-11 apart)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-13)
