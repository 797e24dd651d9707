"""``track``'s efforts (issue 24, item 5): the forces the closed loop applied as an actuator file
that ``check --forces`` and ``animate --forces`` take, and the limits they exceed named in the
metrics."""
import dataclasses
import json
from importlib import resources

import numpy as np
import pytest

from pp3rss import Robot
from pp3rss.cli import main
from pp3rss.control import applied_forces, limits_exceeded, track
from pp3rss.io import read_actuators, read_motion, write_motion
from pp3rss.motions import Motion
from pp3rss.params import Record, load_toml
from pp3rss.testing import smooth_motion

ACTS = ("q_x", "q_y", "q_z", "theta1", "theta2", "theta3")
DRIVES = str(resources.files("pp3rss").joinpath("data/example_rig_drives.toml"))


def _smooth(robot, T=0.4, rate=1000.0, seed=4):
    t = np.arange(0.0, T + 1e-12, 1.0 / rate)
    return Motion(t, *smooth_motion(robot.params, t, seed=seed), name="smooth")


@pytest.mark.filterwarnings("ignore::pp3rss.rig.feasibility.NotAtRestWarning")
def test_track_forces_file_is_the_plants_inverse_dynamics_and_checks(tmp_path, capsys):
    """The example rig with drives tracking a smooth motion (plant = model): the forces file's
    F_x .. tau3 are the Gibbs-Appell inverse dynamics of the plant's tracked motion (what the
    mechanism received: u less the rotors' ratio^2 J_r q-ddot), its motor columns the drive
    model of them; check --forces of the two files gives the check of the motion alone (its
    forces are the inverse dynamics), the metrics name the same violated limits, animate's
    reader takes the file."""
    from pp3rss.drives import motor_torque
    from pp3rss.viewer import read_forces
    robot = Robot(load_toml(DRIVES))
    m = _smooth(robot)
    src, sim, act, js = (tmp_path / n for n in ("m.csv", "sim.csv", "act.csv", "t.json"))
    write_motion(src, m)
    assert main(["track", str(src), "--robot", DRIVES, "--out", str(sim), "--forces", str(act),
                 "--json", str(js)]) == 0
    text = capsys.readouterr().out
    tracked = read_motion(sim)
    d = read_actuators(act)
    assert np.array_equal(d["t"], tracked.t)
    Q_id = robot.inverse_dynamics(tracked.pose, tracked.pose_dot, tracked.pose_ddot)
    scale = np.abs(Q_id).max(axis=0)
    # the motion file's rates come from the plant's state by the kinematics: round-off only
    assert np.all(np.abs(d["Q"] - Q_id).max(axis=0) <= 1e-9 * scale + 1e-9)
    tau = motor_torque(robot.params, d["qdot"], d["qddot"], d["Q"])
    for k, a in enumerate(ACTS):
        assert np.array_equal(d["motor_torque"][a], tau[:, k])
    # without the rotor term the forces would differ by ratio^2 J_r q-ddot: visible here
    from pp3rss.drives import reflected_inertia
    assert np.abs(reflected_inertia(robot.params) * d["qddot"]).max(axis=0)[2] > 1e-3 * scale[2]
    # check with the applied forces = check of the motion's own inverse dynamics
    out_f, out_m = tmp_path / "cf.json", tmp_path / "cm.json"
    rf = main(["check", str(sim), "--robot", DRIVES, "--forces", str(act), "--json", str(out_f)])
    rm = main(["check", str(sim), "--robot", DRIVES, "--json", str(out_m)])
    assert rf == rm
    cf, cm = json.loads(out_f.read_text()), json.loads(out_m.read_text())
    assert [(u["limit"], u["item"]) for u in cf["usage"]] == \
        [(u["limit"], u["item"]) for u in cm["usage"]]
    for a, b in zip(cf["usage"], cm["usage"]):
        assert a["used"] == pytest.approx(b["used"], rel=1e-7, abs=1e-9), a
    metrics = json.loads(js.read_text())
    named = {(v["actuator"], v["limit"]) for v in metrics["limits_exceeded"]}
    assert named == {(v["item"], v["limit"]) for v in cf["violations"]}
    assert ("no limit of the plant exceeded" in text) == (not named)
    f = read_forces(act)
    assert f["Q"].shape == (m.t.size, 6) and f["source"] == str(act)


def _torque_limited(p, torque):
    recs = {}
    for name, rec in p.limits.items():
        vals = dict(rec.items())
        if name == "theta":
            vals["torque"] = float(torque)
        recs[name] = Record(f"limits.{name}", vals)
    return dataclasses.replace(p, limits=recs)


def test_track_metrics_name_the_limits_the_applied_forces_exceed():
    """The paper robot with a rotary torque limit at 0.8 of what a smooth motion needs: without
    saturation the applied torque exceeds it, and the metrics say so (actuator, limit, the
    largest applied torque at the samples and its time, the bound), as a per-sample scan of
    the applied forces finds; with saturation the torques stay within it and no torque limit is
    named."""
    robot = Robot.paper()
    m = _smooth(robot, T=0.3)
    free = track(robot, m)
    assert free.metrics["limits_exceeded"] == []     # the paper robot has no limits
    need = np.abs(applied_forces(free, robot)[:, 3:]).max()
    plant = Robot(_torque_limited(robot.params, 0.8 * need))
    off = track(robot, m, plant=plant, saturate=False)
    Q = applied_forces(off, plant)
    named = {(v["actuator"], v["limit"]): v for v in off.metrics["limits_exceeded"]}
    for j in range(3, 6):
        a = ACTS[j]
        k = int(np.argmax(np.abs(Q[:, j])))
        if abs(Q[k, j]) <= 0.8 * need:
            assert (a, "torque") not in named
            continue
        v = named[(a, "torque")]
        assert v["value"] == pytest.approx(abs(Q[k, j]), rel=1e-9)
        assert v["t"] == off.t[k] and v["bound"] == 0.8 * need
        assert v["first_t"] == off.t[int(np.argmax(np.abs(Q[:, j]) > 0.8 * need))]
    assert any(k[1] == "torque" for k in named)
    on = track(robot, m, plant=plant)
    assert np.abs(applied_forces(on, plant)[:, 3:]).max() <= 0.8 * need * (1 + 1e-15)
    assert not any(v["limit"] == "torque" for v in on.metrics["limits_exceeded"])
    assert on.metrics["limits_exceeded"] == limits_exceeded(on, plant)


def test_check_forces_at_other_times_is_an_error(tmp_path, capsys):
    robot = Robot(load_toml(DRIVES))
    m = _smooth(robot, T=0.05)
    src, act = tmp_path / "m.csv", tmp_path / "a.csv"
    write_motion(src, m)
    from pp3rss.io import write_actuators
    z = np.zeros((m.t.size, 6))
    write_actuators(act, m.t + 1e-4, z, z, z, z)
    assert main(["check", str(src), "--robot", DRIVES, "--forces", str(act)]) == 1
    err = capsys.readouterr().err
    assert f"{act}: no row at t = 0.0 s" in err and "Traceback" not in err
