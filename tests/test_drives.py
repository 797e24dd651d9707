"""Drives (issue 13): motor speed and torque against the drive formula written out here, the
actuator-file columns, motor sizing, the torque-speed limits of check, and the reflected rotor
inertia by the energy balance of the simulation."""
import dataclasses
import json

import numpy as np
import pytest

from pp3rss import InputError, Robot
from pp3rss.analysis import actuator_motion
from pp3rss.cli import main
from pp3rss.drives import available_torque, motor_sizing, peak_margin, reflected_inertia
from pp3rss.io import read_actuators
from pp3rss.motions import Motion
from pp3rss.params import Record, default_value, keys_of, verify
from pp3rss.pipeline import dynamics_file, sizing_of
from pp3rss.rig import check
from pp3rss.simulate import simulate
from pp3rss.testing import random_params, smooth_motion

NAMES = ("q_x", "q_y", "q_z", "theta1", "theta2", "theta3")


def _drive(table, **values):
    vals = {k.name: default_value(k) for k in keys_of(f"drives.{table}")}
    vals.update({k: (np.array(v, dtype=float) if isinstance(v, list) else float(v))
                 for k, v in values.items()})
    return Record(f"drives.{table}", vals)


def random_drives(p, seed, tables=("q_x", "q_y", "q_z", "theta")):
    """``p`` with random drives on ``tables``: screws of 5-40 mm lead, gearboxes 10-100:1,
    rotor inertia, friction and efficiency of real servo axes."""
    rng = np.random.default_rng(seed)
    drives = {}
    for name in tables:
        ratio = 2 * np.pi / rng.uniform(0.005, 0.04) if name != "theta" else rng.uniform(10, 100)
        drives[name] = _drive(name, ratio=ratio, rotor_inertia=rng.uniform(1e-5, 1e-3),
                              viscous=rng.uniform(0, 1e-3), coulomb=rng.uniform(0, 0.2),
                              efficiency=rng.uniform(0.6, 1.0))
    q = dataclasses.replace(p, drives=drives, source=f"{p.source} + drives {tables}")
    return verify(q)


def formula(p, qd, qdd, Q):
    """The drive model of robot-model.md, one actuator and one sample at a time: {name:
    (w_m (N,), tau_m (N,))} of the driven actuators."""
    out = {}
    for j, name in enumerate(NAMES):
        d = p.drives.actuator(j)
        if d is None:
            continue
        w, tau = np.empty(len(qd)), np.empty(len(qd))
        for k in range(len(qd)):
            wm = d.ratio * qd[k, j]
            eff = d.efficiency if Q[k, j] * qd[k, j] >= 0 else 1.0 / d.efficiency
            sign = 1.0 if wm > 0 else (-1.0 if wm < 0 else 0.0)
            w[k] = wm
            tau[k] = (d.rotor_inertia * d.ratio * qdd[k, j] + d.viscous * wm + d.coulomb * sign
                      + Q[k, j] / (d.ratio * eff))
        out[name] = (w, tau)
    return out


@pytest.fixture(scope="module")
def run():
    p = random_drives(random_params(6), 1, tables=("q_x", "q_z", "theta"))
    robot = Robot(p)
    t = np.arange(0, 0.6 + 1e-12, 1e-3)
    m = Motion(t, *smooth_motion(p, t, seed=3))
    return robot, m, actuator_motion(robot, m)


@pytest.mark.parametrize("suffix", ["csv", "parquet"])
def test_motor_columns_match_the_drive_formula(tmp_path, run, suffix):
    """The actuator file of `dynamics` (chunked) has the motor columns of the driven actuators
    only (q_y has no drive), equal to the formula written out above; the motion has both
    motoring and regenerating samples, so both efficiency branches are exercised."""
    robot, m, act = run
    out = tmp_path / f"a.{suffix}"
    dynamics_file(robot, m, out, rows=97)
    d = read_actuators(out)
    ref = formula(robot.params, act.qdot, act.qddot, act.Q)
    assert sorted(d["motor_speed"]) == sorted(ref) == ["q_x", "q_z", "theta1", "theta2",
                                                        "theta3"]
    for name, (w, tau) in ref.items():
        np.testing.assert_allclose(d["motor_speed"][name], w, rtol=1e-14, atol=0)
        np.testing.assert_allclose(d["motor_torque"][name], tau, rtol=1e-12,
                                   atol=1e-12 * np.abs(tau).max())
    power = act.Q * act.qdot
    assert (power[:, [0, 2, 3]] < 0).any() and (power[:, [0, 2, 3]] > 0).any()
    if suffix == "csv":
        header = out.read_text().splitlines()[0].split(",")
        assert header[25:] == ["motor_speed_q_x", "motor_speed_q_z", "motor_speed_theta1",
                               "motor_speed_theta2", "motor_speed_theta3", "motor_torque_q_x",
                               "motor_torque_q_z", "motor_torque_theta1",
                               "motor_torque_theta2", "motor_torque_theta3"]


def test_a_held_axis_has_no_coulomb_term_and_drives_its_load(run):
    """At q-dot = 0 exactly with Q != 0 (the piston holding the platform against gravity):
    sign(0) = 0 gives no Coulomb torque, and Q q-dot = 0 counts as the motor driving (eff,
    not 1/eff): tau_m = Q / (ratio eff), as robot-model.md says."""
    from pp3rss.drives import driven, motor_torque
    robot, m, act = run
    p = robot.params
    d = p.drives.q_z
    assert d.coulomb > 0 and d.efficiency < 1                  # both effects are visible
    Q = act.Q[:3].copy()
    qd, qdd = act.qdot[:3].copy(), np.zeros((3, 6))
    qd[:, 2] = 0.0                                            # the piston is held
    tau = motor_torque(p, qd, qdd, Q)[:, list(driven(p)).index(2)]
    np.testing.assert_allclose(tau, Q[:, 2] / (d.ratio * d.efficiency), rtol=1e-15)
    ref = formula(p, qd, qdd, Q)["q_z"][1]
    np.testing.assert_allclose(tau, ref, rtol=1e-15)


def test_no_drives_no_motor_columns(tmp_path):
    robot = Robot.paper()
    t = np.arange(0, 0.01 + 1e-12, 1e-3)
    out = tmp_path / "a.csv"
    dynamics_file(robot, Motion(t, *smooth_motion(robot.params, t)), out)
    assert "motor" not in out.read_text().splitlines()[0]
    d = read_actuators(out)
    assert d["motor_speed"] == {} and d["motor_torque"] == {}


def test_a_partial_motor_pair_is_refused(tmp_path):
    f = tmp_path / "a.csv"
    cols = (["t"] + list(NAMES) + [n + "_dot" for n in NAMES]
            + ["F_x", "F_y", "F_z", "tau1", "tau2", "tau3", "motor_speed_q_x"])
    f.write_text(",".join(cols) + "\n" + ",".join(["0"] * len(cols)) + "\n")
    from pp3rss.errors import DataFileError
    with pytest.raises(DataFileError, match="'motor_speed_q_x' given without 'motor_torque_q_x'"):
        read_actuators(f)


def test_motor_sizing_against_the_samples(run):
    """Sizing in chunks (97 rows) against the figures computed here from the whole formula:
    peak and RMS torque, peak and mean speed, peak motoring and regenerating power, mean power
    and energy with and without regeneration (trapezoidal rule), and the bus total."""
    robot, m, act = run
    s = sizing_of(robot, m, rows=97)["motor"]
    ref = formula(robot.params, act.qdot, act.qddot, act.Q)
    t = m.t
    T = t[-1] - t[0]
    Psum = np.zeros(t.size)
    braking = []
    for name, (w, tau) in ref.items():
        P = w * tau
        Psum += P
        got = s["actuators"][name]
        want = {"peak_torque": np.abs(tau).max(),
                "rms_torque": np.sqrt(np.trapezoid(tau ** 2, t) / T),
                "peak_speed": np.abs(w).max(), "mean_speed": np.trapezoid(np.abs(w), t) / T,
                "peak_power": P.max(), "peak_regen_power": max(-P.min(), 0.0),
                "mean_power": np.trapezoid(P, t) / T,
                "mean_power_no_regen": np.trapezoid(np.maximum(P, 0), t) / T,
                "energy": np.trapezoid(P, t), "energy_no_regen": np.trapezoid(np.maximum(P, 0), t)}
        for k, v in want.items():
            assert got[k] == pytest.approx(v, rel=1e-9, abs=1e-9 * abs(want["peak_power"]) * T), \
                (name, k)
        assert got["mean_power_no_regen"] >= got["mean_power"]
        braking.append(got["mean_power_no_regen"] > got["mean_power"])
    assert any(braking)                                          # some axis brakes
    assert s["total"]["energy"] == pytest.approx(np.trapezoid(Psum, t), rel=1e-9)
    assert s["total"]["peak_power"] == pytest.approx(Psum.max(), rel=1e-12)
    assert motor_sizing(Robot.paper().params, t, act.qdot, act.qddot, act.Q) is None


def test_torque_speed_curve_and_margin():
    curve = np.array([[0.0, 10.0], [100.0, 10.0], [200.0, 4.0]])
    w = np.array([0.0, -50.0, 150.0, 200.0, 200.0001, -300.0])
    np.testing.assert_allclose(available_torque(curve, w), [10, 10, 7, 4, 0, 0])
    tau = np.array([10.0, -5.0, 7.0, 4.0, 0.0, 0.0])
    m = peak_margin(curve, w, tau)
    np.testing.assert_allclose(m[:4], [0.0, 0.5, 0.0, 0.0], atol=1e-15)   # (10 - 5) / 10
    assert m[4] < 0 and m[5] < 0        # beyond the last speed: no torque, infeasible
    assert peak_margin(curve, 150.0, 7.01) < 0 < peak_margin(curve, 150.0, 6.99)


def _with_curves(p, peak=None, cont=None):
    drives = dict(p.drives.items())
    for name, r in list(drives.items()):
        if r is None:
            continue
        vals = dict(r.items())
        if peak is not None:
            vals["peak_torque_curve"] = np.asarray(peak(name), dtype=float)
        if cont is not None:
            vals["continuous_torque_curve"] = np.asarray(cont(name), dtype=float)
        drives[name] = Record(r.table, vals)
    return verify(dataclasses.replace(p, drives=drives))


def test_peak_force_bounds_invert_the_drive_model(run):
    """The joint-force bounds of the peak curve (used by the closed loop's saturation) are the
    exact inverse of the drive formula above (both efficiency branches, rotor inertia, friction):
    tau_m(lo) = -T_peak, tau_m(hi) = T_peak to rounding, and a force just inside (outside) is
    inside (outside) the curve; no bounds on the actuators without a curve."""
    from pp3rss.drives import available_torque, peak_force_bounds
    robot, m, act = run
    curve = [[0.0, 3.0], [200.0, 2.0], [400.0, 0.5]]
    drives = {n: _drive(n, **{**{k: v for k, v in robot.params.drives[n].items()
                                 if v is not None}, "peak_torque_curve": curve})
              for n in ("q_x", "theta")}
    drives["q_z"] = robot.params.drives["q_z"]
    p = verify(dataclasses.replace(robot.params, drives=drives))
    lo, hi = peak_force_bounds(p, act.qdot, act.qddot)
    assert np.isinf(lo[:, [1, 2]]).all() and np.isinf(hi[:, [1, 2]]).all()
    for j, name in ((0, "q_x"), (3, "theta1"), (5, "theta3")):
        w = formula(p, act.qdot, act.qddot, act.Q)[name][0]
        T = available_torque(curve, w)
        assert (T > 0).all() and (act.qdot[:, j] != 0).all()   # hi and lo: both branches
        for bound, sign in ((lo, -1.0), (hi, 1.0)):
            Q = act.Q.copy()
            Q[:, j] = bound[:, j]
            tau = formula(p, act.qdot, act.qddot, Q)[name][1]
            np.testing.assert_allclose(tau, sign * T, rtol=1e-12, atol=1e-12 * T.max())
            delta = 1e-6 * (np.abs(bound[:, j]) + 1.0)
            for shift, inside in ((-sign * delta, True), (sign * delta, False)):
                Q[:, j] = bound[:, j] + shift
                tau = formula(p, act.qdot, act.qddot, Q)[name][1]
                assert ((np.abs(tau) <= T) == inside).all()


def test_check_reports_motor_peak_and_continuous(run):
    """Peak curves set between the motion's own torques: the first and worst samples are the
    ones found here from the formula; a speed cut-off below the motion's speed is infeasible
    whatever the torque; continuous curves just above and just below the RMS torque at the
    mean speed decide motor_continuous."""
    robot, m, act = run
    p = robot.params
    ref = formula(p, act.qdot, act.qddot, act.Q)
    wmax = {n: np.abs(w).max() for n, (w, _) in ref.items()}
    table = {"q_x": "q_x", "q_z": "q_z", "theta": "theta1"}

    def peak(name):           # flat at 60 % of the peak torque, to beyond the top speed
        tau = np.abs(ref[table[name]][1]).max()
        return [[0.0, 0.6 * tau], [2 * wmax[table[name]], 0.6 * tau]]
    res = check(Robot(_with_curves(p, peak=peak)), m)
    got = {v.item: v for v in res.violations if v.limit == "motor_peak"}
    expected = set()
    for name, (w, tau) in ref.items():
        lim = 0.6 * np.abs(ref[table[name if name in table else "theta"]][1]).max()
        bad = np.abs(tau) > lim
        if not bad.any():
            continue
        expected.add(name)
        v = got[name]
        assert v.first_sample == int(np.argmax(bad))
        assert v.worst_t == m.t[np.argmax(np.abs(tau))]
        assert v.worst_value == pytest.approx(np.abs(tau).max(), rel=1e-12)
        assert v.limit_value == pytest.approx(lim, rel=1e-12)
        assert v.unit == "N m"
    assert set(got) == expected and {"q_x", "q_z", "theta1"} <= expected
    # a speed cut-off at half the top speed with ample torque: infeasible where |w| exceeds it
    cut = lambda name: [[0.0, 1e6], [0.5 * wmax[table[name]], 1e6]]     # noqa: E731
    res = check(Robot(_with_curves(p, peak=cut)), m)
    v = {v.item: v for v in res.violations if v.limit == "motor_peak"}["q_z"]
    w = ref["q_z"][0]
    assert v.first_sample == int(np.argmax(np.abs(w) > 0.5 * wmax["q_z"]))
    assert v.limit_value == 0.0
    # continuous: RMS torque at the mean |w| against a flat curve 1 % above the largest RMS
    # torque of the table's actuators (feasible), or 1 % below the smallest (all infeasible)
    T = m.t[-1] - m.t[0]
    rms = {n: np.sqrt(np.trapezoid(tau ** 2, m.t) / T) for n, (_, tau) in ref.items()}
    members = {"q_x": ["q_x"], "q_z": ["q_z"], "theta": ["theta1", "theta2", "theta3"]}
    for f, pick, feasible in ((1.01, max, True), (0.99, min, False)):
        cont = lambda name, f=f, pick=pick: [                                # noqa: E731
            [0.0, f * pick(rms[a] for a in members[name])],
            [2 * wmax[table[name]], f * pick(rms[a] for a in members[name])]]
        res = check(Robot(_with_curves(p, cont=cont)), m)
        got = {v.item: v for v in res.violations if v.limit == "motor_continuous"}
        assert ("motor_continuous", "q_z") in res.checked
        if feasible:
            assert got == {} and res.feasible
        else:
            assert set(got) == set(ref)
            for name, v in got.items():
                assert v.first_t is None and v.worst_value == pytest.approx(rms[name], rel=1e-9)


def test_rotor_inertia_energy_balance():
    """Constant forces Q: the input work is Q . (q(t) - q(0)) exactly, and it must equal the
    change of T + T_rotors + V, T_rotors = 1/2 sum ratio^2 J_r q-dot^2, when the simulation puts
    ratio^2 J_r on the diagonal of M (both integrators, both backends).  Without the rotors in M
    the balance holds without T_rotors, and mixing the two fails by far: the test can fail."""
    p = random_drives(random_params(9), 4)
    robot = Robot(p)
    J = reflected_inertia(p)
    assert np.all(J > 0)
    q0 = robot.inverse_kinematics(p.home)
    Q = robot.gravity_forces(p.home) + np.array([5.0, -4.0, 30.0, 1.0, -2.0, 1.5])
    t = np.linspace(0, 0.25, 26)
    Qs = np.tile(Q, (t.size, 1))

    def energy(sim, rotors):
        T, V = robot.energy(sim.motion.pose, sim.motion.pose_dot)
        E = T + V + (0.5 * (J * sim.qdot ** 2).sum(axis=1) if rotors else 0.0)
        return E - E[0], (sim.q - q0) @ Q
    runs = {}
    for integ, backend in (("compiled", "numba"), ("scipy", "numba"), ("scipy", "numpy")):
        for rotors in (True, False):
            sim = simulate(robot, t, Qs, q0, np.zeros(6), rtol=1e-11, atol=1e-13,
                           integrator=integ, backend=backend, rotor_inertia=rotors)
            dE, W = energy(sim, rotors)
            scale = np.abs(W).max()
            assert scale > 0.1                                  # it moves, work is done
            assert np.abs(dE - W).max() < 1e-8 * scale, (integ, backend, rotors)
            runs[integ, backend, rotors] = sim
    sim = runs["compiled", "numba", True]
    dE, W = energy(sim, False)                                  # rotor energy left out
    assert np.abs(dE - W).max() > 0.05 * np.abs(W).max()        # measured: 14 % of the work
    np.testing.assert_allclose(sim.q, runs["scipy", "numpy", True].q, rtol=0, atol=1e-9)
    with pytest.raises(InputError, match="rotor_inertia needs"):
        simulate(Robot.paper(), t, Qs, q0, np.zeros(6), rotor_inertia=True)


def test_example_drives_file_cli(tmp_path, capsys):
    """The example drives (paper robot): dynamics writes the motor columns, sizing --json has
    the motor figures, check of the yaw motion checks both motor limits (and passes: the rotary
    motors run at 94 % of their continuous rating)."""
    from importlib import resources
    rf = str(resources.files("pp3rss").joinpath("data/example_drives.toml"))
    m = tmp_path / "yaw.csv"
    assert main(["motion", "yaw", "--out", str(m)]) == 0
    assert main(["dynamics", str(m), "--robot", rf, "--out", str(tmp_path / "a.csv")]) == 0
    d = read_actuators(tmp_path / "a.csv")
    assert sorted(d["motor_torque"]) == sorted(NAMES)
    assert main(["sizing", str(m), "--robot", rf, "--json", str(tmp_path / "s.json")]) == 0
    s = json.loads((tmp_path / "s.json").read_text())
    th = s["motor"]["actuators"]["theta1"]
    assert 0.9 * 2.39 < th["rms_torque"] < 2.39 and th["peak_torque"] < 8.36
    assert main(["check", str(m), "--robot", rf, "--json", str(tmp_path / "c.json")]) == 0
    assert "FEASIBLE" in capsys.readouterr().out


def test_report_has_the_drives_section(tmp_path):
    """The report of a robot with drives has the drive table and each motion's motor figures,
    the same numbers as pp3rss.drives.motor_sizing (summary.json); without drives one sentence."""
    from importlib import resources

    from pp3rss.report import build_report
    rf = resources.files("pp3rss").joinpath("data/example_drives.toml")
    robot = Robot.from_toml(str(rf))
    # two motions (the figures of all six cost ~5 s): yaw, where the curve is used most, and
    # heave, so that the sentence's maximum is still taken over motions
    summary = build_report(robot, out=tmp_path / "r", engines=(), rate=100.0,
                           motions=["heave", "yaw"], log=lambda m: None)
    md = (tmp_path / "r" / "report.md").read_text()
    assert "## Drives: motor torque, speed, power and energy" in md
    assert "The motors stay within their torque-speed curves on every motion: " in md
    import re
    assert re.search(r"continuous curve used up to 94\.\d % \(theta1, yaw\)", md)   # 2.25 / 2.39
    assert "| theta1 | 50 | 0.0002 | 0.5 |" in md
    yaw = summary["motions"]["yaw"]["motor"]["actuators"]["theta1"]
    assert f"{yaw['rms_torque']:.4g}" in md
    from pp3rss.motions import test_motion as table1
    m = table1("yaw", robot.home, rate=100.0)
    act = actuator_motion(robot, m)
    want = motor_sizing(robot.params, act.t, act.qdot, act.qddot, act.Q)
    assert yaw["rms_torque"] == pytest.approx(want["actuators"]["theta1"]["rms_torque"],
                                              rel=1e-12)

