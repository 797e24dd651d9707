"""Limit usage of ``pp3rss check`` (issue 24, item 2): the fraction of every limit a motion uses
and where, against a brute-force scan of the same motion sample by sample."""
import dataclasses
import json

import numpy as np
import pytest

from helpers import explicit_geometry
from pp3rss import Robot, kinematics
from pp3rss.errors import UnreachableError
from pp3rss.params import Record, freeze_value
from pp3rss.rig import check
from pp3rss.testing import random_limits, random_params, smooth_motion
from pp3rss.trajectory import Motion

ACTS = ("q_x", "q_y", "q_z", "theta1", "theta2", "theta3")


def with_limits(p, **tables):
    """``p`` with some [limits.NAME] keys replaced: with_limits(p, q_z={"stroke": [0, 1]})."""
    recs = {}
    for name, rec in p.limits.items():
        vals = dict(rec.items())
        vals.update({k: freeze_value(v) for k, v in tables.get(name, {}).items()})
        recs[name] = Record(f"limits.{name}", vals)
    return dataclasses.replace(p, limits=recs)


def brute_usage(robot, m):
    """{(limit, item): (used, t, value, bound)} by a plain loop over the samples: per sample
    the inverse kinematics (its UnreachableError), kinematics.reach_margin and
    singularity_measures, explicit geometry for cones and clearances, the numpy reference
    dynamics of that one sample; the used fraction of each limit as robot-model.md and
    CheckResult define it, its largest value over the samples where the quantity is defined
    (the first sample of the largest) and the value and bound there; RMS limits by the
    trapezoidal rule over the intervals whose two ends are defined, t None."""
    p, lim, tol = robot.params, robot.params.limits, robot.singularity_tol
    best = {}

    def use(key, used, i, value, bound):
        if key not in best or used > best[key][0]:
            best[key] = (float(used), float(m.t[i]), float(value), float(bound))

    Qs = []
    jt, cl = lim.joints, lim.clearance
    for i in range(m.t.size):
        pose, pd, pdd = m.pose[i], m.pose_dot[i], m.pose_ddot[i]
        reach = kinematics.reach_margin(p, pose)
        for leg in range(3):
            use(("reach", f"leg {leg + 1}"), 1.0 - reach[leg] / (2 * p.a * p.b), i, reach[leg],
                0.0)
        for j, it in enumerate(ACTS[:3]):
            s = lim[it].stroke
            if s is not None:
                lo, hi = float(s[0]), float(s[1])
                v = pose[j]
                use(("stroke", it), abs(v - 0.5 * (lo + hi)) / (0.5 * (hi - lo)), i, v,
                    lo if v - lo <= hi - v else hi)
        if jt.cone_M is not None:
            tilt = explicit_geometry(p, pose, np.zeros(3))[("cone_M", "platform")]
            use(("cone_M", "platform"), tilt / jt.cone_M, i, tilt, jt.cone_M)
        try:
            q = kinematics.inverse_kinematics(p, pose)
        except UnreachableError:
            Qs.append(None)
            continue
        meas = kinematics.singularity_measures(p, pose, q)
        for leg in range(3):
            a = abs(meas["type1"][leg])
            use(("singularity", f"leg {leg + 1}"), tol / a, i, a, tol)
        plat = min(abs(meas["type2"]), abs(meas["euler"]))
        use(("singularity", "platform"), tol / plat, i, plat, tol)
        geo = explicit_geometry(p, pose, q[3:])
        for key, angle in geo.items():
            if key[0] in ("cone_A", "cone_B") and jt[key[0]] is not None:
                use(key, angle / jt[key[0]], i, angle, jt[key[0]])
        r, rp = cl.middle_link_radius, cl.piston_radius
        for key, dist in geo.items():
            if key[0] != "clearance":
                continue
            need = ((r or 0.0) + rp if rp is not None else None) if "piston" in key[1] else \
                (2 * r if r is not None else None)
            if need is not None:
                use(key, need / dist, i, dist, need)
        if min(abs(meas["type1"]).min(), plat) < tol:
            Qs.append(None)
            continue
        Q = robot.inverse_dynamics(pose, pd, pdd, backend="numpy", check=False)
        _, qd, qdd = robot.joint_rates(pose, pd, pdd)
        Qs.append(Q)
        for j, act in enumerate(ACTS):
            rec = lim.actuator(j)
            effort = "force" if j < 3 else "torque"
            for name, v in (("speed", abs(qd[j])), ("accel", abs(qdd[j])),
                            (effort, abs(Q[j])), ("power", abs(Q[j] * qd[j]))):
                if rec[name] is not None:
                    use((name, act), v / rec[name], i, v, rec[name])
    # RMS over the intervals whose two ends are defined
    num, den = np.zeros(6), 0.0
    for i in range(m.t.size - 1):
        if Qs[i] is not None and Qs[i + 1] is not None:
            h = m.t[i + 1] - m.t[i]
            num += 0.5 * h * (Qs[i] ** 2 + Qs[i + 1] ** 2)
            den += h
    if den > 0:
        rms = np.sqrt(num / den)
        for j, act in enumerate(ACTS):
            name = ("force" if j < 3 else "torque") + "_rms"
            bound = lim.actuator(j)[name]
            if bound is not None:
                best[(name, act)] = (rms[j] / bound, None, rms[j], bound)
    return best


def _motion(p, seed, amplitude, n=161, T=2.0):
    t = np.linspace(0.0, T, n)
    pose, pd, pdd = smooth_motion(p, t, amplitude=amplitude, seed=seed)
    return Motion(t, pose, pd, pdd, name=f"random {seed}")


#: the used fraction's tolerance: the check and the scan compute the same quantities by
#: different routes (compiled kernels against per-sample numpy; atan2 against the test's arccos,
#: whose error near an angle of 0 is ~sqrt(eps) ~ 1e-8 rad; Brent's segment search to 1e-12 m)
REL, ABS = 1e-9, 1e-7


@pytest.mark.filterwarnings("ignore::pp3rss.rig.feasibility.NotAtRestWarning")
@pytest.mark.parametrize("seed, given", [
    (1, 1.0),           # every sample defined, every limit given
    (3, 0.85),          # unreachable and singular stretches, some limits absent
])
def test_usage_against_a_brute_force_scan(seed, given):
    amplitude = (0.3, 0.3, 0.06, 0.5, 0.5, 3.0)
    p = random_limits(random_params(seed), seed, given=given)
    m = _motion(p, seed, amplitude)
    x, z = m.pose[:, 0], m.pose[:, 2]
    # a stroke exactly met at its lower end and used on that side only (the motion stays in
    # the lower third), one exactly met at its upper end, and a speed limit exactly met
    # (q_y-dot is the pose's y-dot): used 1.0, not violated
    zmin, zspan = float(z.min()), float(z.max() - z.min())
    xmax, xspan = float(x.max()), float(x.max() - x.min())
    p = with_limits(p, q_z={"stroke": [zmin, zmin + 3.0 * zspan]},
                    q_x={"stroke": [xmax - 2.0 * xspan, xmax]}, q_y={"speed": 1.0})
    ref = brute_usage(Robot(p), m)
    # the largest |q_y-dot| where it is defined (the scan's, with the limit 1): the limit
    _, ty, ymax, _ = ref[("speed", "q_y")]
    ref[("speed", "q_y")] = (1.0, ty, ymax, ymax)
    robot = Robot(with_limits(p, q_y={"speed": ymax}))
    res = check(robot, m)
    rows = {(r.limit, r.item): r for r in res.usage_rows}
    assert set(rows) == set(ref)
    assert res.usage == {k: r.used for k, r in rows.items()}
    for key, (used, t, value, bound) in ref.items():
        r = rows[key]
        assert r.used == pytest.approx(used, rel=REL, abs=ABS), key
        assert r.bound == pytest.approx(bound, rel=1e-12), key
        assert r.value == pytest.approx(value, rel=REL, abs=ABS), key
        assert r.t == t, key
    # the limits exactly met: used 1, no violation; the one-sided stroke's bound is its
    # lower end at the lowest sample
    for key, bound in ((("stroke", "q_z"), zmin), (("stroke", "q_x"), xmax),
                       (("speed", "q_y"), ymax)):
        assert rows[key].used == 1.0 and rows[key].bound == bound, key
        assert key not in {(v.limit, v.item) for v in res.violations}
    assert rows[("stroke", "q_z")].t == m.t[np.argmin(z)]
    # every violated limit is used beyond 1, every other one at most 1
    violated = {(v.limit, v.item) for v in res.violations}
    for key, r in rows.items():
        assert (r.used > 1.0) == (key in violated), key
    # the cases exercise what they claim
    assert (res.undefined == 0) == (seed == 1)
    if given == 1.0:
        assert {"reach", "singularity", "stroke", "cone_A", "cone_B", "cone_M", "clearance",
                "speed", "accel", "force", "torque", "power", "force_rms", "torque_rms"} == \
            {k[0] for k in rows}
    d = res.to_dict()
    assert set(d) == {"feasible", "violations", "usage"}
    assert [(u["limit"], u["item"]) for u in d["usage"]] == [k for k in rows]
    json.dumps(d, allow_nan=False)


def test_motor_usage_against_the_drive_model():
    """The motors' usage (motor_peak, motor_speed, motor_continuous) of the example rig with
    drives, against robot-model.md's drive model evaluated here on the check's own joint
    motion (w_m = ratio q-dot, tau_m of the formula, the curves interpolated by np.interp)."""
    from pp3rss.analysis import actuator_motion
    from pp3rss.motions import test_motion
    from importlib import resources
    from pp3rss.params import load_toml
    path = resources.files("pp3rss").joinpath("data/example_rig_drives.toml")
    robot = Robot(load_toml(str(path)))
    m = test_motion("roll", robot.home, rate=100.0)
    res = check(robot, m)
    rows = {(r.limit, r.item): r for r in res.usage_rows}
    act = actuator_motion(robot, m)
    t, qd, qdd, Q = act.t, act.qdot, act.qddot, act.Q
    seen = 0
    for j, name in enumerate(ACTS):
        d = robot.params.drives.actuator(j)
        if d is None or d.peak_torque_curve is None:
            continue
        w = d.ratio * qd[:, j]
        eff = np.where(Q[:, j] * qd[:, j] >= 0, d.efficiency, 1.0 / d.efficiency)
        tau = d.rotor_inertia * d.ratio * qdd[:, j] + d.viscous * w + d.coulomb * np.sign(w) \
            + Q[:, j] / (d.ratio * eff)
        c = np.asarray(d.peak_torque_curve)
        T = np.where(np.abs(w) > c[-1, 0], 0.0, np.interp(np.abs(w), c[:, 0], c[:, 1]))
        margin = np.minimum((T - np.abs(tau)) / c[:, 1].max(), 1.0 - np.abs(w) / c[-1, 0])
        k = int(np.argmin(margin))
        r = rows[("motor_peak", name)]
        assert r.used == pytest.approx(1.0 - margin[k], rel=1e-9), name
        assert (r.t, r.value, r.bound) == pytest.approx((t[k], abs(tau[k]), T[k]), rel=1e-9)
        k = int(np.argmax(np.abs(w)))
        r = rows[("motor_speed", name)]
        assert (r.used, r.t, r.value, r.bound) == pytest.approx(
            (abs(w[k]) / c[-1, 0], t[k], abs(w[k]), c[-1, 0]), rel=1e-9), name
        if d.continuous_torque_curve is not None:
            cc = np.asarray(d.continuous_torque_curve)
            mean_w = np.trapezoid(np.abs(w), t) / (t[-1] - t[0])
            rms = np.sqrt(np.trapezoid(tau ** 2, t) / (t[-1] - t[0]))
            bound = np.interp(mean_w, cc[:, 0], cc[:, 1])
            r = rows[("motor_continuous", name)]
            assert r.t is None
            assert (r.used, r.value, r.bound) == pytest.approx((rms / bound, rms, bound),
                                                               rel=1e-9), name
        seen += 1
    assert seen == 6


def test_check_cli_prints_and_writes_the_usage(tmp_path, capsys):
    from pp3rss.cli import main
    from pp3rss.io import write_motion
    from pp3rss.motions import test_motion
    from pp3rss.rig import EXAMPLE_RIG, example_robot
    from importlib import resources
    robot = example_robot()
    path = tmp_path / "m.csv"
    m = test_motion("heave", robot.home, rate=50.0)
    write_motion(path, m)
    out = tmp_path / "c.json"
    rig = str(resources.files("pp3rss").joinpath(EXAMPLE_RIG))
    assert main(["check", str(path), "--robot", rig, "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "limit usage" in text and "stroke" in text
    d = json.loads(out.read_text())
    assert d["feasible"] is True
    row = next(u for u in d["usage"] if (u["limit"], u["item"]) == ("stroke", "q_z"))
    # heave: z about home 0.5 by up to 0.04, the example rig's stroke [0.35, 0.65]
    k = int(np.argmax(np.abs(m.pose[:, 2] - 0.5)))
    assert row["used"] == pytest.approx(abs(m.pose[k, 2] - 0.5) / 0.15, rel=1e-12)
    assert row["t"] == pytest.approx(m.t[k], rel=1e-12) and row["unit"] == "m"
    assert row["bound"] == (0.65 if m.pose[k, 2] > 0.5 else 0.35)
    assert all(u["used"] <= 1.0 for u in d["usage"])
