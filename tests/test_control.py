"""Closed-loop control (issue 13): computed torque with the exact model converges to the motion
with the error of the zero-order hold (first order in the control period, and of the size the
hold predicts); under model mismatch CTC beats PD at equal gains; saturation, noise, delay, a
plant of another geometry and bad inputs."""
import dataclasses
import json

import numpy as np
import pytest

from pp3rss import InputError, Robot, SingularityError
from pp3rss.analysis import actuator_motion
from pp3rss.cli import main
from pp3rss.control import default_gains, parse_gains, parse_noise, track
from pp3rss.io import read_motion, write_motion
from pp3rss.motions import Motion, test_motion
from pp3rss.params import Record, verify
from pp3rss.testing import random_params, smooth_motion


@pytest.fixture(scope="module")
def smooth():
    """A random robot and a smooth motion sampled at 4 kHz (the control instants at 1 and
    2 kHz are samples: the reference is exact there)."""
    robot = Robot(random_params(2))
    t = np.arange(0, 1.0 + 1e-12, 1 / 4000)
    return robot, Motion(t, *smooth_motion(robot.params, t, seed=2))


def test_ctc_with_the_exact_model_has_the_error_of_the_hold(smooth):
    """Plant = model, no noise: during a hold u = u*(t_k) while the law would give u*(t), so
    e'' + K_d e' + K_p e = M^-1 du*/dt (t - t_k) (e = q_r - q): a sawtooth forcing of mean
    M^-1 du*/dt T / 2, which the error dynamics (bandwidth 10 Hz, far above the motion's
    0.6 Hz) follow quasi-statically: q - q_r ~ -M^-1 dQ/dt T / (2 K_p), Q the reference's
    inverse dynamics.  After the first 0.1 s the error is that to within 20 % of its peak (the
    lag 2 / omega_n of the error dynamics is the rest; measured <= 12 %), and halving T halves
    it: the ratio is 2 - O(T) (measured 1.979 from 1 to 2 kHz, 1.958 from 0.5 to 1 kHz)."""
    robot, m = smooth
    kp, _ = default_gains()
    act = actuator_motion(robot, m)
    dQ = np.gradient(act.Q, m.t, axis=0)
    Minv = np.linalg.inv(robot.mass_matrix(m.pose))
    errs = {}
    for rate in (1000.0, 2000.0):
        res = track(robot, m, controller="ctc", rate=rate)
        assert res.notes == [] and res.metrics["saturation"]["time"] == 0.0
        e = res.q - res.q_desired
        est = -np.einsum("nij,nj->ni", Minv, dQ) / rate / (2 * kp[0])
        late = m.t >= 0.1
        peak = np.abs(est[late]).max(axis=0)
        assert np.all(np.abs(e[late] - est[late]).max(axis=0) < 0.2 * peak)
        errs[rate] = np.abs(e).max()
        # the pose follows the joints (plant = model): the motion's pose to the same order
        assert np.abs(res.motion.pose - m.pose).max() < 10 * errs[rate]
    assert abs(errs[1000.0] / errs[2000.0] - 2.0) < 0.05


def heavier(robot, factor=1.2):
    p = robot.params
    return Robot(dataclasses.replace(p, m_p=p.m_p * factor, I_p=p.I_p * factor,
                                     source="20 % heavier platform"))


def test_ctc_beats_pd_under_model_mismatch():
    """The Table 1 yaw motion, plant with a 20 % heavier platform, the same K_p, K_d: CTC's
    errors are those of the 20 % of the platform's inertial forces it does not know, PD's those
    of all of them (no feedforward): CTC is better by more than 20 times in yaw and heave
    (measured 200 and 87 times); both say that the plant differs."""
    robot = Robot.paper()
    m = test_motion("yaw", robot.home, rate=1000)
    plant = heavier(robot)
    r = {c: track(robot, m, plant=plant, controller=c) for c in ("ctc", "pd")}
    for c in r:
        assert "inertia.platform.mass 10 -> 12" in r[c].notes[0]
    e = {c: r[c].metrics["pose_error"] for c in r}
    for dof in ("yaw", "z"):
        assert e["ctc"][dof]["rms"] * 20 < e["pd"][dof]["rms"]
        assert e["ctc"][dof]["max"] * 20 < e["pd"][dof]["max"]
    # and the mismatch is what CTC suffers from: with the exact plant it is 10 times better
    exact = track(robot, m, controller="ctc").metrics["pose_error"]
    assert exact["yaw"]["rms"] * 10 < e["ctc"]["yaw"]["rms"]


def _limited(p, torque):
    vals = dict(p.limits.theta.items())
    vals["torque"] = float(torque)
    limits = dict(p.limits.items())
    limits["theta"] = Record("limits.theta", vals)
    return verify(dataclasses.replace(p, limits=limits))


def test_saturation_at_the_torque_limit_and_the_motor_curve():
    """A rotary torque limit below what the yaw motion needs: the applied torques never exceed
    it, the commands do, the saturation time is the held time of the saturated steps; the error
    grows.  A drive's peak curve saturates the same way (ratio T_peak at the plant's speed)."""
    robot = Robot.paper()
    m = test_motion("yaw", robot.home, rate=1000)
    free = track(robot, m)
    need = free.metrics["effort"]["theta1"]["peak"]
    plant = Robot(_limited(robot.params, 0.9 * need))
    res = track(robot, m, plant=plant)
    u = res.u[:, 3:]
    assert np.abs(u).max() <= 0.9 * need * (1 + 1e-15)
    assert np.abs(res.u_command[:, 3:]).max() > 0.9 * need
    dt = np.diff(res.t_control)
    sat = res.metrics["saturation"]
    assert sat["time"] == pytest.approx(dt[res.saturated.any(axis=1)].sum(), rel=1e-12)
    assert sat["time"] > 0.05 and sat["per_actuator"]["theta1"] > 0
    assert res.metrics["pose_error"]["yaw"]["max"] > 10 * free.metrics["pose_error"]["yaw"]["max"]
    off = track(robot, m, plant=plant, saturate=False)
    assert off.metrics["saturation"]["time"] == 0.0
    # the same through a motor curve: flat at 0.7 need / ratio, beyond any speed of the motion
    from test_drives import _drive
    ratio = 50.0
    d = _drive("theta", ratio=ratio, peak_torque_curve=[[0.0, 0.9 * need / ratio],
                                                        [1e4, 0.9 * need / ratio]])
    p = verify(dataclasses.replace(robot.params, drives={"theta": d}))
    res2 = track(Robot(p), m)          # model = plant, with its drive (rotor inertia 0)
    assert np.abs(res2.u[:, 3:]).max() <= 0.9 * need * (1 + 1e-12)
    assert res2.metrics["saturation"]["time"] > 0.05


def test_saturated_forces_are_within_the_checks_motor_peak_model():
    """Issue 21, item 9: a drive with friction and efficiency 0.8 whose peak curve is below
    what the yaw motion needs.  The saturated forces at the control instants (the motion's
    samples, rate = sample rate), fed with the plant's rates there to the check's motor_peak
    model (:func:`~pp3rss.drives.motor_torque`, :func:`~pp3rss.drives.peak_margin`), are within
    the curve (margin >= -1e-12: the rounding of the inverse), on the curve where saturated, in
    both directions of the power flow (motoring and driven back).  The old saturation (ratio
    T_peak, an ideal transmission) went beyond it by the efficiency and the friction."""
    from test_drives import _drive

    from pp3rss.drives import motor_torque, peak_margin
    robot = Robot.paper()
    m = test_motion("yaw", robot.home, rate=1000)
    need = track(robot, m).metrics["effort"]["theta1"]["peak"]
    ratio = 50.0
    curve = [[0.0, 0.9 * need / ratio], [1e4, 0.9 * need / ratio]]
    d = _drive("theta", ratio=ratio, peak_torque_curve=curve, efficiency=0.8, viscous=1e-3,
               coulomb=0.05)
    p = verify(dataclasses.replace(robot.params, drives={"theta": d}))
    res = track(Robot(p), m)           # rotor inertia 0: u is the mechanism's joint force
    K = res.u.shape[0]
    np.testing.assert_array_equal(res.t_control[:K], m.t[:K])
    qd = res.qdot[:K]
    tau = motor_torque(p, qd, np.zeros_like(qd), res.u)      # theta1..3
    margin = peak_margin(curve, ratio * qd[:, 3:], tau)
    assert margin.min() >= -1e-12
    sat = res.saturated[:, 3:]
    assert sat.sum() > 50 and np.abs(margin[sat]).max() < 1e-12
    power = (res.u[:, 3:] * qd[:, 3:])[sat]
    assert (power > 0).sum() > 10 and (power < 0).sum() > 10


def test_noise_is_seeded_and_delay_costs_accuracy(smooth):
    robot, m = smooth
    short = Motion(m.t[:1001], m.pose[:1001], m.pose_dot[:1001], m.pose_ddot[:1001])
    clean = track(robot, short)
    a = track(robot, short, noise=(1e-5, 1e-4), seed=3)
    b = track(robot, short, noise=(1e-5, 1e-4), seed=3)
    c = track(robot, short, noise=(1e-5, 1e-4), seed=4)
    np.testing.assert_array_equal(a.q, b.q)
    assert np.abs(a.q - c.q).max() > 0
    ea, e0 = (r.metrics["joint_error"]["q_z"]["rms"] for r in (a, clean))
    assert ea > 3 * e0
    late = track(robot, short, delay=2e-3)
    assert late.metrics["joint_error"]["q_z"]["rms"] > 2 * e0


def test_plant_of_another_geometry_is_allowed_and_said():
    robot = Robot.paper()
    m = test_motion("heave", robot.home, rate=500)
    other = Robot(dataclasses.replace(robot.params, l=0.71, source="longer links"))
    res = track(robot, m, plant=other)
    assert any("geometry differs" in n for n in res.notes)
    assert "geometry.middle_link_length 0.7 -> 0.71" in res.notes[0]
    # the plant follows the model's joints, so its pose is off by the geometry, not by the
    # control: longer links at the same theta_i turn the platform (measured 0.065 rad of yaw)
    dyaw = np.abs(res.motion.pose[:, 5] - m.pose[:, 5])
    assert np.all(dyaw > 0.05)
    assert max(v["max"] for v in res.metrics["joint_error"].values()) < 1e-4


@pytest.mark.parametrize("kw, match", [
    ({"controller": "lqr"}, r"unknown controller 'lqr' \(expected one of ctc, pd\)"),
    ({"gains": [1.0, 2.0, 3.0]}, r"gains: give 2 numbers .* or 12 .*, got 3"),
    ({"gains": [1.0, -2.0]}, r"gains must be finite and >= 0"),
    ({"noise": [1.0] * 5}, r"noise: give 2 numbers .* got 5"),
    ({"rate": 0.0}, r"rate must be a positive number"),
    ({"delay": -1e-3}, r"delay must be a number of seconds >= 0"),
])
def test_bad_inputs(kw, match):
    robot = Robot.paper()
    m = test_motion("heave", robot.home, rate=100)
    with pytest.raises(InputError, match=match):
        track(robot, m, **kw)


def test_parsers():
    kp, kd = parse_gains([4.0, 3.0])
    assert kp.tolist() == [4.0] * 6 and kd.tolist() == [3.0] * 6
    kp, kd = parse_gains(list(range(12)))
    assert kp.tolist() == list(range(6)) and kd.tolist() == list(range(6, 12))
    assert parse_noise(None)[0].tolist() == [0.0] * 6


def test_unstable_gains_stop_at_a_singularity_with_the_run_so_far():
    """A 50 Hz loop with K_p far beyond what its period allows diverges: the plant reaches a
    singularity or leaves its workspace; the error says when and carries the run up to there."""
    robot = Robot.paper()
    m = test_motion("heave", robot.home, rate=1000)
    with pytest.raises(SingularityError, match=r"the plant .* \(between t = ") as info:
        track(robot, m, rate=50, gains=[2e5, 0.0])
    part = info.value.result
    assert part is not None and 0 < part.t[-1] < m.t[-1]
    # its metrics cover the samples reached: the held forces' RMS ends with the last of them,
    # not with the control period it falls in
    assert part.t_control[-1] > part.t[-1]
    edges = np.append(part.t_control[:-1], part.t[-1])
    dt = np.diff(edges)
    rms = np.sqrt((part.u ** 2 * dt[:, None]).sum(axis=0) / (part.t[-1] - part.t[0]))
    got = [part.metrics["effort"][a]["rms"] for a in ("q_x", "q_y", "q_z", "theta1", "theta2",
                                                       "theta3")]
    np.testing.assert_allclose(got, rms, rtol=1e-12)


def test_track_cli_that_stops_writes_what_it_reached(tmp_path, capsys):
    """The CLI of a run that diverges (the unstable gains above): exit status 3, the plant's
    motion up to the stop, the metrics over those samples in the JSON (with why it stopped)
    and on the table, the figure; with --out - the CSV alone on stdout."""
    robot = Robot.paper()
    m = test_motion("heave", robot.home, rate=1000)
    f = tmp_path / "heave.csv"
    write_motion(f, m)
    out, js, fig = tmp_path / "sim.csv", tmp_path / "m.json", tmp_path / "t.png"
    args = ["track", str(f), "--rate", "50", "--gains", "2e5", "0"]
    assert main(args + ["--out", str(out), "--json", str(js), "--plot", str(fig)]) == 3
    cap = capsys.readouterr()
    sim = read_motion(out)
    assert 1 < sim.t.size < m.t.size
    np.testing.assert_array_equal(sim.t, m.t[:sim.t.size])
    d = json.loads(js.read_text())
    assert "the plant" in d["stopped"] and d["samples"] == sim.t.size
    assert d["t_end"] == sim.t[-1] and d["pose_error"]["z"]["max"] > 0
    assert d["stats"]["settings"]["rate"] == 50.0 and d["stats"]["settings"]["kp"][0] == 2e5
    assert "up to the stop" in cap.err and "RMS error" in cap.out
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the same on stdout: the motion file, then nothing else (the table on stderr)
    assert main(args + ["--out", "-"]) == 3
    cap = capsys.readouterr()
    assert cap.out.splitlines()[0].startswith("t,x,y,z") and "RMS error" not in cap.out
    assert len(cap.out.splitlines()) == sim.t.size + 1 and "RMS error" in cap.err


def test_track_cli(tmp_path, capsys):
    robot = Robot.paper()
    m = test_motion("yaw", robot.home, rate=500)
    f = tmp_path / "yaw.csv"
    write_motion(f, m)
    plant = tmp_path / "heavy.toml"
    plant.write_text(heavier(robot).params.to_toml())
    out, js, fig = tmp_path / "sim.csv", tmp_path / "m.json", tmp_path / "t.png"
    assert main(["track", str(f), "--plant", str(plant), "--controller", "pd", "--out",
                 str(out), "--json", str(js), "--plot", str(fig), "--rate", "500"]) == 0
    cap = capsys.readouterr()
    assert "differs from the model" in cap.err and "yaw" in cap.out
    sim = read_motion(out)
    np.testing.assert_array_equal(sim.t, m.t)
    d = json.loads(js.read_text())
    assert d["controller"] == "pd" and d["pose_error"]["yaw"]["rms"] > 1e-3
    # the run can be repeated from its JSON: the gains, noise, seed and delay are in it
    settings = d["stats"]["settings"]
    kp, kd = default_gains()
    assert settings["kp"] == kp.tolist() and settings["kd"] == kd.tolist()
    assert (settings["seed"], settings["delay"], settings["rate"]) == (0, 0.0, 500.0)
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["track", str(f), "--controller", "lqr", "--out", str(out)]) == 1
    assert "--controller: unknown controller 'lqr'" in capsys.readouterr().err
    assert main(["track", str(f), "--gains", "1", "2", "3", "--out", str(out)]) == 1
    assert "gains: give 2 numbers" in capsys.readouterr().err


@pytest.mark.parametrize("controller", ["ctc", "pd"])
def test_stepping_is_the_whole_motion_run(controller):
    """ClosedLoop (control at t_k, advance to t_k+1; what serve --plant steps each tick) on
    track's control instants is track's run: the same plant states, forces and saturation
    (a rotary torque limit that binds, a heavier plant)."""
    from pp3rss.analysis import joint_motion
    from pp3rss.control.track import ClosedLoop
    robot = Robot.paper()
    m = test_motion("yaw", robot.home, rate=1000)
    n = 400
    m = Motion(m.t[:n], m.pose[:n], m.pose_dot[:n], m.pose_ddot[:n])
    need = track(robot, m).metrics["effort"]["theta1"]["peak"]
    plant = heavier(Robot(_limited(robot.params, 0.9 * need)))
    res = track(robot, m, plant=plant, controller=controller, rate=1000.0)
    qr, qdr, qddr = joint_motion(robot, m)
    cl = ClosedLoop(robot, plant, controller=controller, t0=m.t[0], q0=qr[0], qd0=qdr[0])
    q, u, sat = [cl.q.copy()], [], []
    for k in range(n - 1):
        u.append(cl.control(qr[k], qdr[k], qddr[k]).copy())
        sat.append(cl.saturated.copy())
        cl.advance(m.t[k + 1])
        q.append(cl.q.copy())
    assert np.abs(np.array(q) - res.q).max() <= 1e-12
    assert np.abs(np.array(u) - res.u).max() <= 1e-9 * np.abs(res.u).max()
    assert np.array_equal(np.array(sat), res.saturated) and res.saturated.any()
