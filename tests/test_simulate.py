"""Forward dynamics in time (issue 4): round trips, energy, equilibrium, singular stops, CLI."""
import subprocess
import sys

import numpy as np
import pytest

from pp3rss import Robot, SingularityError
from pp3rss.analysis import actuator_motion
from pp3rss.cli import main
from pp3rss.io import read_motion, write_actuators, write_motion
from pp3rss.motions import Motion
from pp3rss import simulate as simulate_module
from pp3rss.simulate import simulate
from pp3rss.testing import random_params, smooth_motion


def _round_trip(robot, t, seed):
    pose, pd, pdd = smooth_motion(robot.params, t, seed=seed)
    act = actuator_motion(robot, Motion(t, pose, pd, pdd))
    sim = simulate(robot, t, act.Q, act.q[0], act.qdot[0], rtol=1e-9, atol=1e-12)
    return pose, pd, sim


@pytest.mark.parametrize("seed", [1, 7])
def test_round_trip_of_a_smooth_random_motion(seed):
    """Inverse dynamics, then simulation with those forces, follows the motion.

    The forces are sampled at 1 kHz and interpolated linearly; for this motion that smears
    them by |Q''| dt^2 / 8 and leaves a pose error near 1e-8 (the integrator's own error at
    rtol 1e-9 is far below it).  The issue's bound is 1e-6 m / 1e-6 rad.  And the error is the
    interpolation's, so it is second order in the sample interval: at half the sample rate it is
    4 times larger.  The next term is smaller by (omega dt)^2 (omega < 4 rad/s in smooth_motion,
    dt = 2 ms: 6e-5) and the integrator's share is ~1e-11 / 7e-9: the ratio is 4 to within
    2e-3 (allowed 0.05; measured 3.99996 and 4.00006).
    """
    robot = Robot(random_params(seed))
    errors = []
    for dt in (1e-3, 2e-3):
        t = np.arange(0, 0.25 + 1e-12, dt)
        pose, pd, sim = _round_trip(robot, t, seed)
        errors.append(np.abs(sim.motion.pose - pose).max())
        if dt == 1e-3:
            assert errors[0] < 1e-6
            assert np.abs(sim.motion.pose_dot - pd).max() < 1e-5
    assert abs(errors[1] / errors[0] - 4.0) < 0.05


def test_short_last_interval():
    """A last sample off the grid (as Table 1 motions have) gives a shorter last interval."""
    robot = Robot.paper()
    t = np.append(np.arange(0, 0.02 + 1e-12, 1e-3), 0.02 + 1e-5)
    pose, pd, pdd = smooth_motion(robot.params, t, seed=1)
    act = actuator_motion(robot, Motion(t, pose, pd, pdd))
    sim = simulate(robot, t, act.Q, act.q[0], act.qdot[0])
    assert np.abs(sim.motion.pose - pose).max() < 1e-6


@pytest.mark.parametrize("how", [{"method": "DOP853"}, {"integrator": "compiled"}],
                         ids=["scipy-DOP853", "compiled-RK45"])
def test_energy_conserved_without_forces_and_gravity(how):
    p = random_params(4, gravity=False)
    robot = Robot(p)
    rng = np.random.default_rng(0)
    q0 = robot.inverse_kinematics(p.home)
    qd0 = rng.normal(0, 0.1, 6)
    t = np.linspace(0, 0.4, 21)
    sim = simulate(robot, t, np.zeros((t.size, 6)), q0, qd0, rtol=1e-11, atol=1e-13, **how)
    T, V = robot.energy(sim.motion.pose, sim.motion.pose_dot)
    E = T + V
    assert np.ptp(V) == 0.0                           # no gravity: no potential energy
    assert np.abs(sim.q[-1] - q0).max() > 1e-2          # the robot really moves
    # energy is conserved to the integrator's tolerance: rtol 1e-11 per step over ~40 (DOP853)
    # or ~50 (RK45) steps bounds the state's relative error by ~5e-10, the energy's by twice
    # that
    assert np.abs(E - E[0]).max() < 1e-9 * E[0]


def test_locked_actuators_hold_a_static_pose():
    p = random_params(5)
    robot = Robot(p)
    q0 = robot.inverse_kinematics(p.home)
    Qg = robot.gravity_forces(p.home)
    t = np.linspace(0, 1.0, 11)
    sim = simulate(robot, t, np.tile(Qg, (t.size, 1)), q0, np.zeros(6))
    np.testing.assert_allclose(sim.q, np.tile(q0, (t.size, 1)), rtol=0, atol=1e-10)
    np.testing.assert_allclose(sim.motion.pose, np.tile(p.home, (t.size, 1)), rtol=0, atol=1e-10)
    # without the gravity forces it falls: the test can fail
    fall = simulate(robot, t[:3], np.zeros((3, 6)), q0, np.zeros(6))
    assert np.abs(fall.q[-1] - q0).max() > 1e-3


def test_running_into_a_singularity_stops_with_its_time():
    """The stop time is where the motion's own singularity margin reaches the tolerance: runs
    without the event (tolerance 0) to te - d and te - 2 d, linearly extrapolated to te, give
    the tolerance (error |m''| d^2 plus the integrator's, ~1e-9; allowed 1e-7; see
    test_fast.test_simulate_errors_alike for the same check on both backends)."""
    from pp3rss import kinematics
    robot = Robot.paper()
    q0 = robot.inverse_kinematics(robot.home)
    Q = robot.gravity_forces(robot.home) + np.array([0, 0, 600.0, 0, 0, 0])  # piston pushes up
    t = np.linspace(0, 2.0, 201)
    with pytest.raises(SingularityError, match=r"simulation stopped at t = [0-9.]+ s: .*"
                                               r"singularity") as info:
        simulate(robot, t, np.tile(Q, (t.size, 1)), q0, np.zeros(6))
    te, d = info.value.time, 1e-4
    margins = []
    for k in (1, 2):
        sim = simulate(robot, [0.0, te - k * d], np.tile(Q, (2, 1)), q0, np.zeros(6),
                       singularity_tol=0.0)
        m = kinematics.singularity_measures(robot.params, sim.motion.pose[-1], sim.q[-1])
        margins.append(min(np.abs(m["type1"]).min(), abs(m["type2"]), abs(m["euler"])))
    assert margins[1] > margins[0] > robot.singularity_tol
    assert abs(2 * margins[0] - margins[1] - robot.singularity_tol) < 1e-7


def _forces_file(tmp_path, robot, t, seed=2):
    pose, pd, pdd = smooth_motion(robot.params, t, seed=seed)
    act = actuator_motion(robot, Motion(t, pose, pd, pdd))
    f = tmp_path / "act.csv"
    write_actuators(f, act.t, act.q, act.qdot, act.qddot, act.Q)
    return f, pose


def test_cli_simulate(tmp_path, capsys):
    robot = Robot.paper()
    t = np.arange(0, 0.05 + 1e-12, 1e-3)
    f, pose = _forces_file(tmp_path, robot, t)
    assert main(["simulate", "--forces", str(f), "--out", str(tmp_path / "sim.csv")]) == 0
    assert "simulated" in capsys.readouterr().err
    m = read_motion(tmp_path / "sim.csv")
    np.testing.assert_array_equal(m.t, t)
    assert np.abs(m.pose - pose).max() < 1e-6


def test_cli_bad_forces_file_leaves_no_output(tmp_path, capsys):
    f = tmp_path / "act.csv"
    f.write_text("t,q_x,q_y,q_z,theta1,theta2,theta3,F_x\n0,0,0,0.5,0,0,0,1\n")
    out = tmp_path / "sim.csv"
    assert main(["simulate", "--forces", str(f), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "act.csv: line 1: missing column 'q_x_dot'" in err
    assert not out.exists()


def test_cli_singular_run_writes_the_motion_up_to_the_stop(tmp_path, capsys):
    robot = Robot.paper()
    t = np.linspace(0, 2.0, 101)
    q0 = robot.inverse_kinematics(robot.home)
    Q = robot.gravity_forces(robot.home) + np.array([0, 0, 600.0, 0, 0, 0])
    f = tmp_path / "act.csv"
    write_actuators(f, t, np.tile(q0, (t.size, 1)), np.zeros((t.size, 6)), np.zeros((t.size, 6)),
                    np.tile(Q, (t.size, 1)))
    out = tmp_path / "sim.csv"
    out.write_text("old\n")
    # issue 9: the motion up to the stop replaces the old file, exit status 3 (partial)
    assert main(["simulate", "--forces", str(f), "--out", str(out)]) == 3
    assert "singularity" in capsys.readouterr().err
    m = read_motion(out)
    assert 0 < m.t[-1] < t[-1]


def test_pipe_of_two_commands(tmp_path):
    """pp3rss dynamics m.csv --out - | pp3rss simulate --forces - --out sim.csv"""
    robot = Robot.paper()
    t = np.arange(0, 0.04 + 1e-12, 1e-3)
    pose, pd, pdd = smooth_motion(robot.params, t, seed=5)
    m = tmp_path / "m.csv"
    write_motion(m, Motion(t, pose, pd, pdd))
    cmd = (f"{sys.executable} -m pp3rss dynamics {m} --out - | "
           f"{sys.executable} -m pp3rss simulate --forces - --out {tmp_path / 'sim.csv'}")
    r = subprocess.run(cmd, shell=True, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    back = read_motion(tmp_path / "sim.csv")
    assert np.abs(back.pose - pose).max() < 1e-6


def test_bad_simulation_inputs():
    from pp3rss import InputError
    robot = Robot.paper()
    q0 = robot.inverse_kinematics(robot.home)
    t = np.linspace(0, 0.01, 3)
    Q = np.tile(robot.gravity_forces(robot.home), (3, 1))
    for kw, match in [({"rtol": 0.0}, "rtol must be a positive"),
                      ({"atol": -1.0}, "atol must be a positive")]:
        with pytest.raises(InputError, match=match):
            simulate(robot, t, Q, q0, np.zeros(6), **kw)
    Qn = Q.copy()
    Qn[1, 4] = np.nan
    with pytest.raises(InputError, match=r"forces are not finite at sample 1 \(t = 0.005 s\)"):
        simulate(robot, t, Qn, q0, np.zeros(6))
    with pytest.raises(InputError, match="initial q and q-dot"):
        simulate(robot, t, Q, q0, [np.nan] * 6)
    # lengths 5 and 7 (12 in all) were accepted: each is checked on its own now
    with pytest.raises(InputError, match=r"q0 has shape \(5,\)"):
        simulate(robot, t, Q, q0[:5], np.zeros(7))
    with pytest.raises(InputError, match=r"qdot0 has shape \(7,\)"):
        simulate(robot, t, Q, q0, np.zeros(7))
    for tol in (np.nan, -1.0, 1.0, "x"):
        with pytest.raises(InputError, match=r"singularity_tol must be a number in \[0, 1\)"):
            simulate(robot, t, Q, q0, np.zeros(6), singularity_tol=tol)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_singular_mass_matrix_is_a_located_error(backend, monkeypatch):
    """A mass matrix that LAPACK (numpy path) or the kernel's elimination (SINGULAR status)
    cannot invert inside a step stops the simulation with a SingularityError naming the
    interval, not a LinAlgError traceback (defect 5).  M(q) is regular at every reachable
    non-singular state, so the singular solve is injected after t = 4.5 ms."""
    from pp3rss import dynamics
    from pp3rss import fast
    robot = Robot.paper()
    q0 = robot.inverse_kinematics(robot.home)
    t = np.linspace(0, 0.01, 11)
    Qs = np.tile(robot.gravity_forces(robot.home), (t.size, 1))
    if backend == "numpy":
        solve = dynamics.forward_dynamics
        clock = {"t": 0.0}

        def singular(p, pose, qdot, Q, q=None):
            if clock["t"] > 4.5e-3:
                raise np.linalg.LinAlgError("Singular matrix")
            return solve(p, pose, qdot, Q, q=q)
        monkeypatch.setattr(dynamics, "forward_dynamics", singular)
        rhs = simulate_module._Model.rhs

        def timed(self, t0, Q0, dQ):
            f = rhs(self, t0, Q0, dQ)
            return lambda tt, yy: (clock.__setitem__("t", tt), f(tt, yy))[1]
        monkeypatch.setattr(simulate_module._Model, "rhs", timed)
    else:
        kernel = fast.joint.rhs

        def singular(cst, y, tt, t0, Q0, dQ, pose, status):
            out = kernel(cst, y, tt, t0, Q0, dQ, pose, status)
            if tt > 4.5e-3:
                status[0] = fast.SINGULAR
            return out
        monkeypatch.setattr(fast.joint, "rhs", singular)
    with pytest.raises(SingularityError, match=r"simulation stopped between t = 0\.004 s and "
                                               r"0\.005 s: the mass matrix M\(q\) is singular"):
        simulate(robot, t, Qs, q0, np.zeros(6), backend=backend, integrator="scipy")


def test_singular_mass_matrix_in_the_compiled_loop(monkeypatch):
    """The compiled integration loop reports a singular M(q) (the kernel's SINGULAR status) with
    the same located error: a robot whose constants have every mass and inertia zero has M = 0,
    so the first interval fails."""
    from pp3rss import fast
    from pp3rss.fast.layout import OFF
    robot = Robot.paper()
    q0 = robot.inverse_kinematics(robot.home)
    t = np.linspace(0, 0.01, 11)
    Qs = np.tile(robot.gravity_forces(robot.home), (t.size, 1))
    real = fast.constants

    def massless(p):
        c = np.array(real(p))
        for name, n in (("m_x", 1), ("m_y", 1), ("m_z", 1), ("m_a", 1), ("I_aG", 1),
                        ("m_l", 1), ("I_lt", 1), ("dI_l", 1), ("m_P", 1), ("I_P", 9)):
            c[getattr(OFF, name):getattr(OFF, name) + n] = 0.0
        c.setflags(write=False)     # read-only as fast.constants' own: the kernels compiled for
        return c                    # those serve (a writable one compiles the loop anew: ~85 s)
    monkeypatch.setattr(fast, "constants", massless)
    with pytest.raises(SingularityError, match=r"simulation stopped between t = 0 s and "
                                               r"0\.001 s: the mass matrix M\(q\) is singular"):
        simulate(robot, t, Qs, q0, np.zeros(6), integrator="compiled")


def test_round_trip_of_the_jerk_limited_yaw_test_motion():
    """The Table 1 yaw motion with the S-curve profile (jerk 10 a_max per second), 1 kHz: the
    forces are continuous, so linear interpolation leaves O(dt^2) and the pose comes back to
    better than 1e-6 (measured 6.0e-7 rad, 4.8e-7 m).  With the default trapezoid the forces
    jump between samples and the round trip is off by ~ a_max dt T (measured 6e-3 rad): that
    is the sampling of the forces, not the model, and it shrinks with the sample interval."""
    from pp3rss.motions import TABLE1, test_motion
    robot = Robot.paper()
    j = 10 * TABLE1["yaw"].a_max
    m = test_motion("yaw", robot.home, rate=1000, profile="scurve", j_max=j)
    act = actuator_motion(robot, m)
    sim = simulate(robot, m.t, act.Q, act.q[0], act.qdot[0])
    assert np.abs(sim.motion.pose - m.pose).max() < 1e-6
    trap = test_motion("yaw", robot.home, rate=1000)
    act = actuator_motion(robot, trap)
    coarse = simulate(robot, trap.t, act.Q, act.q[0], act.qdot[0])
    assert np.abs(coarse.motion.pose - trap.pose).max() > 1e-4
