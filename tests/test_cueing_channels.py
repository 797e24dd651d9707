"""Adaptive gains per channel of the classical washout: a violated limit cuts the channels that
make it (their influence through the kinematics, checked here against independent routes:
central differences of the inverse kinematics, the head left in place by a rotation about it),
so that on the example rig's braking-and-turn drive the platform's yaw follows the vehicle's
heading while the table's channels are cut, and a limit that yaw loads cuts yaw."""

import numpy as np
import pytest

from helpers import explicit_R, rig_with
from pp3rss import Robot
from pp3rss.cueing import Workspace, config, cue, test_drive
from pp3rss.cueing.channels import influence, select
from pp3rss.cueing.washout import CHANNELS, classical, scaled_cues, yaw_channel
from pp3rss.params import ACTUATORS
from pp3rss.rig import check, example_robot
from pp3rss.testing import random_limits, random_params

#: the adaptive gain loop these tests are about (an option since the causal limiter of
#: issue 22: test_cueing_limiter.py)
OLD_LOOP = {"limiter": {"enabled": False}, "adaptive": {"enabled": True},
            "translational": {"frame": "world"},
            "rest": {"home": False}}

RIG = example_robot()


def heading(v):
    """The vehicle's heading [rad]: the trapezoidal integral of its yaw rate."""
    return np.concatenate([[0.0], np.cumsum(0.5 * (v.omega[1:, 2] + v.omega[:-1, 2])
                                             * np.diff(v.t))])


@pytest.fixture(scope="module")
def brake_turn():
    v = test_drive("brake-turn", rate=50)
    return v, cue(v, RIG, OLD_LOOP, mode="classical")


def test_yaw_follows_the_heading_while_the_table_channels_are_cut(brake_turn):
    """The example rig's strokes (+-0.3 m) cannot hold the brake-turn's translational cue: the
    x and y channels are cut hard, but yaw (unlimited, 2 % of its rate limit) is not: the
    platform turns with the vehicle through its 90 deg, up to the rate prefilter's lag
    (tau max|omega_z|), and its yaw is exactly the ungained yaw channel's."""
    v, res = brake_turn
    m = res.motion
    fe = res.metrics["feasibility"]
    assert check(RIG, m).feasible
    g = {c: fe["gains"][c]["min"] for c in CHANNELS}
    assert g["x"] < 0.3 and g["y"] < 0.3                  # the table's channels are cut
    assert g["yaw"] == 1.0                                # yaw is not
    assert fe["min_gain"] == min(g.values())
    psi = heading(v)
    assert psi[-1] > np.radians(85)
    cfg = res.config
    lag = cfg["rotational"]["prefilter"] * np.abs(v.omega[:, 2]).max()
    yaw = m.pose[:, 5] - RIG.home[5]
    assert np.abs(yaw - psi).max() <= 1.05 * lag         # 0.36 deg
    ungained = yaw_channel(v.t, scaled_cues(v, cfg)[1][:, 2], cfg)[:, 0]
    np.testing.assert_array_equal(yaw, ungained)
    # what the driver feels of the turn: the vehicle's yaw rate, in full
    felt_w = res.signals["felt_platform"][:, 5]
    assert np.abs(felt_w).max() >= 0.99 * np.abs(v.omega[:, 2]).max()
    assert res.metrics["felt"]["omega_z"]["correlation"] > 0.999
    # every cut names its channels and no stroke or XY bound cut yaw
    assert fe["events"]
    for e in fe["events"]:
        assert e["channels"] and "yaw" not in e["channels"]
        assert set(e["channels"]) <= set(CHANNELS)
        if e["check"] == "limits" and e["limit"] == "stroke":
            assert e["item"][-1] in e["channels"]         # q_x -> x, q_y -> y
        if e["reason"][:2] in ("x ", "y "):
            assert e["reason"][0] in e["channels"]
    # the JSON carries the gains of every channel
    assert set(fe["gains"]) == set(CHANNELS)
    assert all(iv[2] < 1 for iv in fe["gains"]["x"]["reduced_intervals"])


def test_the_sustained_braking_cue_survives_the_stroke_cuts(brake_turn):
    """The tilt channel is not cut with the table's: while the vehicle brakes at 5 m/s^2 the
    driver still feels more than a common gain left (0.21 of the whole cue on this rig)."""
    v, res = brake_turn
    felt = res.signals["felt_platform"][:, 0]
    braking = res.signals["felt_vehicle"][:, 0] < -4.0
    assert felt[braking].mean() < -0.4
    assert res.metrics["feasibility"]["gains"]["pitch"]["min"] > \
        res.metrics["feasibility"]["gains"]["x"]["min"]


def test_a_limit_that_yaw_loads_cuts_yaw():
    """The rotary actuators turn with yaw: a theta speed limit below the turn's yaw rate is
    the yaw channel's (its influence, not the table's), and the output keeps it."""
    robot = rig_with(theta={"speed": 0.25})
    v = test_drive("turn", rate=25, duration=12.0, period=5.0)
    # the causal limiter keeps it in one pass, by cutting yaw
    one = cue(v, robot, {"workspace": {"limits": False}})
    assert check(robot, one.motion).feasible
    assert one.metrics["feasibility"]["limiter"]["channels"]["yaw"]["fraction"] > 0
    cfg = config.resolve(OLD_LOOP)
    cfg["workspace"]["limits"] = False             # let pp3rss.rig.check find the limit
    res = cue(v, robot, cfg)
    assert check(robot, res.motion).feasible
    fe = res.metrics["feasibility"]
    ev = [e for e in fe["events"] if e.get("limit") == "speed" and e["item"].startswith("theta")]
    assert ev and all("yaw" in e["channels"] for e in ev)
    assert all(e["influence"]["yaw"] == max(e["influence"].values()) for e in ev)
    assert fe["gains"]["yaw"]["min"] < 0.8
    # the strokes still cut only the table (and the tilt that shifts it), never yaw
    for e in fe["events"]:
        if e.get("limit") == "stroke":
            assert "yaw" not in e["channels"] and e["item"][-1] in e["channels"]


# --- the influence against independent routes ---------------------------------------------------

@pytest.fixture(scope="module")
def random_run():
    robot = Robot(random_limits(random_params(4), 4))
    ws = Workspace.from_robot(robot)
    v = test_drive("brake-turn", rate=50)
    v.omega[:, 0] = 0.05 * np.sin(v.t)                 # every channel active
    v.omega[:, 1] = 0.04 * np.cos(0.7 * v.t) - 0.04
    out = {}
    for centre in ("platform", "head"):
        cfg = config.defaults()
        cfg[""]["centre"] = centre
        out[centre] = classical(v, robot, cfg, workspace=ws)
    return robot, ws, out


def without(robot, m, chan, k, c):
    """The state at sample k without channel c, centre "platform": M = home + p_h."""
    (head_state, euler_state) = chan["parts"]
    pose, rate = m.pose[k].copy(), m.pose_dot[k].copy()
    if c < 3:
        pose[c] -= head_state[0][k, c]
        rate[c] -= head_state[1][k, c]
    else:
        pose[c] = robot.home[c]
        rate[c] = 0.0
    return pose, rate


def qdot_fd(robot, pose, rate, h=1e-6):
    """Actuator rates by central differences of the inverse kinematics along the pose rate."""
    qp = robot.inverse_kinematics(pose + h * rate)
    qm = robot.inverse_kinematics(pose - h * rate)
    return (qp - qm) / (2 * h)


def test_influence_on_a_rate_limit_is_the_jacobian_row(random_run):
    """I_c = (|q-dot_j| - |q-dot_j without channel c|) / limit, with q-dot by central
    differences of the inverse kinematics (not the analytic Jacobian of the code)."""
    robot, ws, out = random_run
    m, chan = out["platform"]
    k = int(np.searchsorted(m.t, 5.0))
    lims = [(j, act) for j, act in enumerate(ACTUATORS)
            if robot.params.limits.actuator(j) is not None
            and robot.params.limits.actuator(j)["speed"] is not None]
    assert any(act.startswith("theta") for _, act in lims)
    for j, act in lims:
        lim = robot.params.limits.actuator(j)["speed"]
        infl = influence(robot, ws, m, chan, (float(m.t[k]), "limits", "", None,
                                              {"limit": "speed", "item": act,
                                               "first_sample": k}))
        full = abs(qdot_fd(robot, m.pose[k], m.pose_dot[k])[j])
        want = [full - abs(qdot_fd(robot, *without(robot, m, chan, k, c))[j])
                for c in range(6)]
        np.testing.assert_allclose(infl, np.array(want) / lim, atol=1e-7)
        if act == "q_x":                   # the table's axis: its own channel only
            assert infl[0] > 0 and not np.any(infl[1:])


def test_turning_about_the_head_leaves_the_head_in_place(random_run):
    """With the rotations about the head, removing roll (or pitch) keeps the head where it
    is and moves M: the stroke of q_y sees roll's shift; removing yaw keeps M (yaw turns about
    the vertical through M) and so has no influence on any stroke."""
    robot, ws, out = random_run
    m, chan = out["head"]
    head = config.defaults()[""]["head"]
    stroke = robot.params.limits["q_y"].stroke
    k = int(np.searchsorted(m.t, 6.0))

    def margin(y):
        return min(y - stroke[0], stroke[1] - y) / (0.5 * (stroke[1] - stroke[0]))
    infl = influence(robot, ws, m, chan, (float(m.t[k]), "limits", "", None,
                                          {"limit": "stroke", "item": "q_y",
                                           "first_sample": k}))
    H = m.pose[k, :3] + explicit_R(m.pose[k, 3:6]) @ head        # the head
    want = np.zeros(6)
    want[1] = margin(m.pose[k, 1] - chan["parts"][0][0][k, 1]) - margin(m.pose[k, 1])
    for c in (3, 4):
        eta = m.pose[k, 3:6].copy()
        eta[c - 3] = robot.home[c]
        want[c] = margin((H - explicit_R(eta) @ head)[1]) - margin(m.pose[k, 1])
    np.testing.assert_allclose(infl, want, atol=1e-12)
    assert infl[3] != 0 and infl[5] == 0 and infl[0] == 0 and infl[2] == 0


def test_selection_rules():
    infl = np.array([0.9, 0.0, 0.0, 0.1, 0.3, -0.2])
    assert select(infl).tolist() == [True, False, False, False, True, False]
    assert select(None).all()                                # a hook: every channel
    assert select(np.array([0.0, -1e-3, 0, 0, 0, 0])).all()  # nothing relieves it: all


def test_translation_first_cuts_the_table_before_the_tilt(brake_turn):
    """adaptive.attribution = "translation-first": a stroke or XY bound cuts only the
    translational channels while they are above adaptive.min_gain (the tilt's shift of M is
    counted as theirs), so the tilt keeps more of the sustained braking cue."""
    v, default = brake_turn
    cfg = config.resolve(OLD_LOOP)
    cfg["adaptive"]["attribution"] = "translation-first"
    res = cue(v, RIG, cfg)
    assert check(RIG, res.motion).feasible
    fe = res.metrics["feasibility"]
    xy = [e for e in fe["events"] if e["reason"][:2] in ("x ", "y ")]
    assert xy
    for e in xy:
        # the axis's own channel alone, or (once it is down to min_gain) the others
        axis = e["reason"][0]
        assert e["channels"] == [axis] or axis not in e["channels"]
    assert fe["gains"]["yaw"]["min"] == 1.0
    pitch = [r.metrics["feasibility"]["gains"]["pitch"]["min"] for r in (res, default)]
    assert pitch[0] > pitch[1]
