"""Sweep rows for rig design (issue 24, item 3): the motor columns of a robot with drives and
the usage columns, against the commands they stand for on each design's robot file."""
import math
from pathlib import Path

import numpy as np
import pytest

from pp3rss import Robot
from pp3rss.analysis import actuator_motion
from pp3rss.drives import motor_speed, motor_torque
from pp3rss.motions import test_motion
from pp3rss.params import load_toml
from pp3rss.rig import check
from pp3rss.rig.feasibility import usage_kinds
from pp3rss.sweep import SerialExecutor, from_dict, run_sweep

DATA = Path(__file__).resolve().parents[1] / "src" / "pp3rss" / "data"
ACTS = ("q_x", "q_y", "q_z", "theta1", "theta2", "theta3")


@pytest.mark.filterwarnings("ignore::pp3rss.rig.feasibility.NotAtRestWarning")
def test_sweep_motor_and_usage_columns(tmp_path):
    spec = {"robot": str(DATA / "example_rig_drives.toml"), "method": "grid", "levels": 2,
            "motions": ["heave", "yaw"], "rate": 50, "envelope": False, "workspace": False,
            "parameters": {"drives.theta.ratio": [40.0, 60.0]}}
    sw = from_dict(spec, where=str(tmp_path / "s.toml"))
    res = run_sweep(sw, tmp_path / "out", executor=SerialExecutor(), progress=False)
    rows = res.rows
    assert len(rows) == 2 and all(r["status"] == "ok" for r in rows)
    for row in rows:
        robot = Robot(load_toml(tmp_path / "out" / "robots" / f"design-{row['design']}.toml"))
        assert robot.params.drives.theta.ratio == row["drives.theta.ratio"]
        motions = [test_motion(n, robot.home, rate=50) for n in ("heave", "yaw")]
        peak_t, rms_t, peak_w, peak_p = (np.zeros(6) for _ in range(4))
        for m in motions:
            act = actuator_motion(robot, m)
            w = motor_speed(robot.params, act.qdot)
            tau = motor_torque(robot.params, act.qdot, act.qddot, act.Q)
            T = m.t[-1] - m.t[0]
            peak_t = np.maximum(peak_t, np.abs(tau).max(axis=0))
            rms_t = np.maximum(rms_t, np.sqrt(np.trapezoid(tau ** 2, m.t, axis=0) / T))
            peak_w = np.maximum(peak_w, np.abs(w).max(axis=0))
            peak_p = np.maximum(peak_p, (tau * w).max(axis=0))
        for j, a in enumerate(ACTS):
            assert row[f"motor_peak_torque_{a}"] == pytest.approx(peak_t[j], rel=1e-9)
            assert row[f"motor_rms_torque_{a}"] == pytest.approx(rms_t[j], rel=1e-9)
            assert row[f"motor_peak_speed_{a}"] == pytest.approx(peak_w[j], rel=1e-9)
            assert row[f"motor_peak_power_{a}"] == pytest.approx(peak_p[j], rel=1e-9, abs=1e-9)
        # usage: the largest of check's usage of each kind over items and motions
        kinds = usage_kinds(robot.params)
        assert {"motor_peak", "motor_speed", "motor_continuous", "cone_A", "torque_rms"} <= \
            set(kinds)
        want = {}
        for m in motions:
            for (limit, _), u in check(robot, m).usage.items():
                want[limit] = max(want.get(limit, -math.inf), u)
        assert set(want) == set(kinds)
        for k in kinds:
            assert row[f"usage_{k}"] == want[k], k
        # a limit is violated iff it is used beyond 1
        assert row["feasible"] == (max(want.values()) <= 1.0)
    # the gear ratio moves the rotary motors' speed with it
    r40, r60 = sorted(rows, key=lambda r: r["drives.theta.ratio"])
    assert r60["motor_peak_speed_theta1"] == pytest.approx(1.5 * r40["motor_peak_speed_theta1"],
                                                           rel=1e-9)


def test_no_motor_columns_without_drives():
    sw = from_dict({"robot": str(DATA / "example_rig.toml"), "method": "grid", "levels": 2,
                    "motions": ["heave"], "rate": 50,
                    "parameters": {"geometry.rotary_link_length": [0.38, 0.42]}}, where="s")
    cols = sw.metrics()
    assert not any(c.startswith("motor_") for c in cols)
    assert "usage_stroke" in cols and "usage_motor_peak" not in cols
