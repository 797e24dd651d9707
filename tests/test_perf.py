"""The fast file commands (issue 9 item 7) and small CLI defects (review of issues 8 and 9).

The speed itself is measured by benchmarks/bench.py (``make bench``, rows "end to end" and
"every file command"); here: that the fast paths compute the same numbers as the references
(the kernel's condition number and reach margins against the numpy SVD and explicit geometry,
the chunked ik and fk against the whole-array reference, the compiled forward kinematics and
Euler-angle rates against the numpy path, check's compiled actuator motion against the
reference), that chunking changes nothing but round-off, and the CLI defects: ``--json -``
keeps stdout parseable, case-insensitive column suggestions, unknown output extensions refused,
a stream that fails part-way.
"""
import json
import subprocess
import sys

import numpy as np
import pytest

import pp3rss.io as pio
from pp3rss import DataFileError, Pp3rssError, Robot, fast
from pp3rss.cli import main
from pp3rss.io import (MOTION_COLUMNS, read_joints, read_motion, write_joints, write_table)
from pp3rss.kinematics import leg_reach, singularity_measures
from pp3rss.pipeline import joints_file, poses_file
from pp3rss.testing import random_params, smooth_motion
from pp3rss.trajectory import Motion

pytestmark = pytest.mark.skipif(not fast.available(), reason="numba not installed")


def _motion(p, n=400, seed=3, rate=200.0):
    t = np.arange(n) / rate
    pose, pd, pdd = smooth_motion(p, t, seed=seed)
    return Motion(t, pose, pd, pdd, name="m")


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


# --- the kernel's margins ---------------------------------------------------------------------

@pytest.mark.parametrize("seed", [0, 4, 7])
def test_kernel_condition_and_reach_equal_the_numpy_reference(seed):
    """cond(W^-1 diag(k_i)) by one-sided Jacobi in the kernel against numpy's SVD, the reach
    margin against kinematics.leg_reach, type I/II/Euler measures against
    singularity_measures, on random robots (anisotropic inertias, CoM offsets) along a smooth
    motion: both are backward stable, so they agree to a few eps times cond."""
    p = random_params(seed)
    m = _motion(p)
    r = fast.joint_motion(p, m.pose, m.pose_dot, m.pose_ddot, measures=True)
    assert r is not None
    meas = r[4]
    ref = singularity_measures(p, m.pose, r[0])
    np.testing.assert_allclose(meas["cond"], ref["cond"], rtol=1e-13 * ref["cond"].max())
    np.testing.assert_allclose(meas["type1"], ref["type1"], rtol=0, atol=1e-14)
    np.testing.assert_allclose(meas["type2"], ref["type2"], rtol=0, atol=1e-14)
    np.testing.assert_allclose(meas["euler"], ref["euler"], rtol=0, atol=1e-15)
    np.testing.assert_allclose(meas["reach"], leg_reach(p, m.pose)["margin"], rtol=0,
                               atol=1e-15)


def test_kernel_condition_of_an_ill_conditioned_leg_set():
    """Near a type II singularity (cond ~ 1e8 .. 1e12) the Jacobi condition number still agrees
    with the SVD's to their common backward error, eps cond relative; at k_i = 0 it is inf."""
    from pp3rss.fast.task import condition_of
    rng = np.random.default_rng(5)
    for scale in (1e-4, 1e-8, 1e-12):
        W = rng.normal(size=(3, 3))
        W[2] = W[0] + scale * rng.normal(size=3)          # nearly dependent rows
        k = rng.uniform(0.5, 2.0, 3)
        sv = np.linalg.svd(W / k[:, None], compute_uv=False)
        ref = sv[0] / sv[-1]
        # both backward stable: the relative difference is within eps cond (measured
        # 0.03 .. 0.2 eps cond)
        args = [v for i in range(3) for v in (*W[i], k[i])]
        assert condition_of(*args) == pytest.approx(ref, rel=2.2e-16 * ref + 1e-15)
    args[3] = 0.0                                          # k_1 = 0
    assert condition_of(*args) == np.inf


def _condition_lanes(rng, n):
    """(38, n) result-buffer columns (pp3rss.fast.task._F) whose w_i, k_i are the lanes of a
    chunk that needs from 1 to 30 Jacobi sweeps: random, nearly dependent (1e-4 .. 1e-14),
    orthogonal already, with a zero row; k_i = 0 or -0.0 where w_i has zeros (so that only
    the k_i = 0 rule gives inf) and together with a NaN; a negative k_i, NaN and inf; all of W
    zero; W scaled by 1e-156 (eps sqrt(alpha beta) underflows: the lane never converges, so
    that the 30-sweep cap decides where it stops)."""
    from pp3rss.fast.task import _F
    res = np.full((len(_F), n), np.nan)
    W = rng.normal(size=(n, 3, 3))
    k = rng.uniform(0.2, 3.0, (n, 3)) * rng.choice([-1.0, 1.0], (n, 3))
    for j in range(n):
        kind, i = j % 12, rng.integers(3)
        if kind == 1:
            W[j, 2] = W[j, 0] + 10.0 ** -rng.uniform(4, 14) * rng.normal(size=3)
        elif kind == 2:
            W[j] = np.diag(rng.uniform(0.1, 5.0, 3))[rng.permutation(3)]
        elif kind == 3:
            W[j, i] = 0.0
        elif kind == 4:                  # k_i = 0, w_i with a zero component
            k[j, i] = 0.0 if j % 24 < 12 else -0.0
            W[j, i, rng.integers(3)] = 0.0
        elif kind == 5:
            W[j, 1, i] = np.nan
        elif kind == 6:
            W[j, 0, 0] = np.inf
        elif kind == 7:                  # k_i = 0 with w_i = 0
            k[j, i], W[j, i] = 0.0, 0.0
        elif kind == 8:                  # k_i = 0 and a NaN in another row
            k[j, i], W[j, (i + 1) % 3, 0] = 0.0, np.nan
        elif kind == 9:
            W[j] = 0.0
        elif kind == 10:
            W[j] *= 1e-156
    for i in range(3):
        for c, name in enumerate(("wx", "wy", "wz")):
            res[getattr(_F, f"{name}{i + 1}")] = W[:, i, c]
        res[getattr(_F, f"k{i + 1}")] = k[:, i]
    return res


@pytest.mark.parametrize("m", [128, 77, 1])
def test_batch_condition_numbers_are_the_single_states_bitwise(m):
    """The batch kernel's condition numbers run the Jacobi sweeps over a whole chunk at once
    (fast.task.conditions, vectorised across samples): each lane must be bitwise what the
    one-state iteration (condition_of) gives, whatever number of sweeps each lane needs and
    for lanes with k_i = 0, NaN, inf, a zero row or matrix, on full and partial chunks.  A
    sweep loop that stopped at the first converged lane or one sweep early, or an early
    return of condition_of missing or out of order, would differ (each of these mutations
    fails this test)."""
    from pp3rss.fast.task import CHUNK, _F, condition_of, conditions
    rng = np.random.default_rng(m)
    res = _condition_lanes(rng, CHUNK)
    work, out = np.empty((9, CHUNK)), np.full(CHUNK, -1.0)
    conditions(res, m, work, out)
    one = np.array([condition_of(*[res[getattr(_F, f"{c}{i}"), j] for i in (1, 2, 3)
                                   for c in ("wx", "wy", "wz", "k")]) for j in range(m)])
    assert out[:m].tobytes() == one.tobytes()
    assert np.all(out[m:] == -1.0)                         # lanes past m are not written
    # the lanes are what their kinds say (so that each rule of condition_of is exercised)
    assert np.isfinite(one[0::12]).all() and (one[1::12] > 1e3).all()
    for kind in (4, 7, 8, 9):
        assert np.isinf(one[kind::12]).all(), kind
    assert np.isnan(one[5::12]).all()


# --- chunked ik and fk -------------------------------------------------------------------------

def test_ik_file_in_chunks_equals_the_whole_reference(tmp_path):
    """joints_file in chunks of 37 rows (theta_i continuous across chunks through a 3-turn
    yaw) equals the numpy reference's joint motion of the whole motion, to round-off."""
    p = random_params(6)
    robot = Robot(p)
    m = _motion(p, n=300)
    m.pose[:, 5] += np.linspace(0, 6 * np.pi, 300)           # three turns of yaw
    m.pose_dot[:, 5] += 6 * np.pi / m.t[-1]
    src = tmp_path / "m.csv"
    write_table(src, MOTION_COLUMNS, np.column_stack([m.t, m.pose, m.pose_dot, m.pose_ddot]))
    out = tmp_path / "j.csv"
    r = joints_file(robot, str(src), str(out), rows=37)
    assert r["samples"] == 300
    d = read_joints(out)
    from pp3rss.analysis import joint_motion
    q, qd, qdd = joint_motion(robot, read_motion(src), backend="numpy")
    np.testing.assert_allclose(d["q"], q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d["qdot"], qd, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(d["qddot"], qdd, rtol=1e-12, atol=1e-10)
    assert d["q"][-1, 3] - d["q"][0, 3] > 5 * np.pi                 # no 2 pi jumps


def test_ik_file_error_names_the_sample_in_the_whole_motion(tmp_path):
    p = Robot.paper().params
    m = _motion(p, n=120)
    m.pose[100, 2] = 5.0                                           # out of reach
    src = tmp_path / "m.csv"
    write_table(src, MOTION_COLUMNS, np.column_stack([m.t, m.pose, m.pose_dot, m.pose_ddot]))
    with pytest.raises(Pp3rssError, match=r"sample 100\b") as info:
        joints_file(Robot.paper(), str(src), str(tmp_path / "j.csv"), rows=32)
    assert "not checked yet" not in str(info.value)
    assert not (tmp_path / "j.csv").exists()
    # bad samples up to the end of a piece (94 .. 103, pieces of 32: 64 .. 95): the message
    # names the first and counts those after the piece too (issue 21: one count)
    m.pose[94:104, 2] = 5.0
    write_table(src, MOTION_COLUMNS, np.column_stack([m.t, m.pose, m.pose_dot, m.pose_ddot]))
    with pytest.raises(Pp3rssError, match=r"sample 94\b.*sample 95 \(t = [^)]*\) and 8 "
                                          r"more \(") as info:
        joints_file(Robot.paper(), str(src), str(tmp_path / "j.csv"), rows=32)
    assert "sample 96" not in str(info.value)


def test_fk_file_in_chunks_equals_the_motion_it_came_from(tmp_path):
    """ik then fk (chunks of 29, the compiled forward kinematics and Euler-angle rates) gives
    back the motion: poses to the FK tolerance (1e-12 m of closure), rates to round-off; and
    the compiled path equals the numpy reference (Robot.backend = "numpy")."""
    p = random_params(8)
    robot = Robot(p)
    m = _motion(p, n=200)
    jf = tmp_path / "j.csv"
    q, qd, qdd = robot.joint_rates(m.pose, m.pose_dot, m.pose_ddot)
    q = robot.inverse_kinematics(m.pose, continuous=True)
    write_joints(jf, m.t, q, qd, qdd)
    out = tmp_path / "back.csv"
    poses_file(robot, str(jf), str(out), rows=29)
    back = read_motion(out)
    np.testing.assert_allclose(back.pose, m.pose, rtol=0, atol=1e-10)
    np.testing.assert_allclose(back.pose_dot, m.pose_dot, rtol=0, atol=1e-10)
    np.testing.assert_allclose(back.pose_ddot, m.pose_ddot, rtol=0, atol=1e-8)
    ref = Robot(p)
    ref.backend = "numpy"
    poses_file(ref, str(jf), str(tmp_path / "ref.csv"))
    r = read_motion(tmp_path / "ref.csv")
    # both stop Newton at a closure residual of 1e-12 m, from other starting points at the
    # chunk boundaries (the reference reads the file whole): the poses agree to that residual
    # through the inverse closure Jacobian, ~1e-11 here, not to round-off
    np.testing.assert_allclose(back.pose, r.pose, rtol=0, atol=1e-10)
    np.testing.assert_allclose(back.pose_dot, r.pose_dot, rtol=0, atol=1e-10)
    np.testing.assert_allclose(back.pose_ddot, r.pose_ddot, rtol=0, atol=1e-8)


def test_fk_of_a_joint_file_in_another_working_mode_gives_its_rates(tmp_path, capsys):
    """ik in the mode [1, 1, -1] (not the robot's), then fk reading the mode from the sidecar:
    poses and their rates and accelerations come back (the rates of that mode, not of the
    robot's own; a review found roll rates 0.47 rad/s off and pitch/yaw rates where there were
    none)."""
    from pp3rss.cli import main
    from pp3rss.io import read_motion
    src, jf, back = tmp_path / "m.csv", tmp_path / "j.csv", tmp_path / "back.csv"
    assert main(["motion", "--sine", "roll", "3", "0.5", "--sine", "z", "0.02", "0.7", "--deg",
                 "--duration", "2", "--rate", "200", "--out", str(src)]) == 0
    assert main(["ik", str(src), "--branches", "1", "1", "-1", "--out", str(jf)]) == 0
    assert main(["fk", str(jf), "--out", str(back)]) == 0
    assert "working mode [1, 1, -1] (from its sidecar)" in capsys.readouterr().err
    m, b = read_motion(src), read_motion(back)
    np.testing.assert_allclose(b.pose, m.pose, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.pose_dot, m.pose_dot, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.pose_ddot, m.pose_ddot, rtol=0, atol=1e-8)


def test_compiled_task_rates_and_fk_trajectory_equal_the_reference():
    """Robot.task_rates and forward_kinematics_trajectory (compiled) against the numpy
    reference on a random robot; a singular sample still raises the located error."""
    p = random_params(9)
    robot, ref = Robot(p), Robot(p)
    ref.backend = "numpy"
    m = _motion(p, n=100)
    q = robot.inverse_kinematics(m.pose, continuous=True)
    _, qd, qdd = robot.joint_rates(m.pose, m.pose_dot, m.pose_ddot)
    a, b = robot.task_rates(m.pose, qd, qdd), ref.task_rates(m.pose, qd, qdd)
    np.testing.assert_allclose(a[0], b[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a[1], b[1], rtol=0, atol=1e-10)
    np.testing.assert_allclose(a[0], m.pose_dot, rtol=0, atol=1e-11)
    fk_a = robot.forward_kinematics_trajectory(q)
    fk_b = ref.forward_kinematics_trajectory(q)
    np.testing.assert_allclose(fk_a, fk_b, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fk_a, m.pose, rtol=0, atol=1e-10)


# --- check's actuator motion -----------------------------------------------------------------

def test_check_compiled_actuator_motion_equals_the_reference():
    """The feasibility check takes q-dot, q-ddot and Q from the compiled kernel: the same
    result (violations, usage) as with the numpy reference."""
    from pp3rss.rig import check, example_robot
    robot = example_robot()
    m = _motion(robot.params, n=300, seed=11)
    m.pose_ddot[150:160] *= 40.0                  # some accelerations beyond the rig's limits
    a = check(robot, m)
    robot.backend = "numpy"
    b = check(robot, m)
    assert a.violations, "the test motion must violate some limit"
    assert [(v.limit, v.item, v.first_sample, v.worst_t) for v in a.violations] == \
        [(v.limit, v.item, v.first_sample, v.worst_t) for v in b.violations]
    for va, vb in zip(a.violations, b.violations):
        assert va.worst_value == pytest.approx(vb.worst_value, rel=1e-10)
    assert a.usage.keys() == b.usage.keys()
    for key in a.usage:
        assert a.usage[key] == pytest.approx(b.usage[key], rel=1e-10)


# --- CLI defects -------------------------------------------------------------------------------

def test_sizing_json_on_stdout_is_parseable(tmp_path, capsys):
    code, out, err = _run(capsys, "sizing", "heave", "--rate", "100", "--json", "-")
    assert code == 0
    s = json.loads(out)                          # the whole of stdout is the JSON
    assert set(s["peak"]) == set(pio.FORCE_COLUMNS)
    assert "peak |Q| [N, N m]" in err            # the table went to stderr


def test_ik_pose_with_the_joint_row_on_stdout(capsys):
    code, out, err = _run(capsys, "ik", "--pose", 0.01, 0, 0.5, 0.02, 0.01, 0.3, "--out", "-")
    assert code == 0
    lines = out.strip().splitlines()
    assert lines[0].startswith("t,q_x,q_y") and len(lines) == 2     # CSV only
    assert "type II det(W)/b^3" in err


def test_track_json_on_stdout_is_parseable(tmp_path, capsys):
    from pp3rss.motions import test_motion
    from pp3rss.io import write_motion
    f = tmp_path / "m.csv"
    m = test_motion("heave", Robot.paper().home, rate=200.0)
    n = 60
    write_motion(f, Motion(m.t[:n], m.pose[:n], m.pose_dot[:n], m.pose_ddot[:n]))
    code, out, err = _run(capsys, "track", f, "--rate", "200", "--out", tmp_path / "s.csv",
                          "--json", "-")
    assert code == 0
    assert "pose_error" in json.loads(out) and "RMS error" in err


def test_two_outputs_on_stdout_are_refused(tmp_path, capsys):
    code, _, err = _run(capsys, "track", tmp_path / "m.csv", "--out", "-", "--json", "-")
    assert code == 1 and "both write to standard output" in err


def test_validate_out_to_stdout_takes_one_motion_and_engine(tmp_path, capsys, monkeypatch):
    """Several motions (or engines) name one file each from --out: '-' has no name to derive
    them from (it used to write files called '--heave-pinocchio'), so it is refused."""
    pytest.importorskip("pinocchio")
    monkeypatch.chdir(tmp_path)
    code, out, err = _run(capsys, "validate", "--engine", "pinocchio", "--motion", "heave",
                          "--motion", "yaw", "--rate", "50", "--out", "-")
    assert code == 1 and "--out - takes one motion and one engine (2 motions x 1 engines" in err
    assert out == "" and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("header, guess", [("T,X,Y,Z,Roll,Pitch,Yaw", "t"),
                                           ("t,x,y,Z,roll,pitch,yaw", "z"),
                                           ("t,x,y,z,roll,pitch,YAW", "yaw")])
def test_unknown_column_suggestion_ignores_case(tmp_path, capsys, header, guess):
    f = tmp_path / "m.csv"
    f.write_text(header + "\n0,0,0,0.5,0,0,0\n0.1,0,0,0.5,0,0,0\n0.2,0,0,0.5,0,0,0\n")
    code, _, err = _run(capsys, "dynamics", f, "--out", tmp_path / "a.csv")
    assert code == 1
    assert f"did you mean '{guess}'?" in err


@pytest.mark.parametrize("command", ["motion", "dynamics", "ik", "vehicle", "cue"])
@pytest.mark.parametrize("name", ["a.xlsx", "a.tsv", "a.csv.gz", "a.json"])
def test_unknown_output_extensions_are_refused_before_the_work(tmp_path, capsys, monkeypatch,
                                                               name, command):
    """Refused up front: with the data writer made to fail ("the work ran to the writer"), the
    error is still the extension's, so no command does its work first."""
    src = tmp_path / "src.csv"
    if command in ("dynamics", "ik"):
        main(["motion", "heave", "--rate", "50", "--out", str(src)])
    elif command == "cue":
        main(["vehicle", "lane-change", "--rate", "50", "--out", str(src)])
    argv = {"motion": ["motion", "heave", "--rate", "50"], "dynamics": ["dynamics", src],
            "ik": ["ik", src], "vehicle": ["vehicle", "lane-change", "--rate", "50"],
            "cue": ["cue", src]}[command]

    def reached(*a, **k):
        raise DataFileError("the work ran to the writer")
    monkeypatch.setattr(pio.TableWriter, "__init__", reached)
    capsys.readouterr()
    out = tmp_path / name
    code, _, err = _run(capsys, *argv, "--out", out)
    assert code == 1 and not out.exists()
    assert f"unknown data file extension '{out.suffix}'" in err
    monkeypatch.undo()
    with pytest.raises(DataFileError, match="unknown data file extension"):
        write_table(out, ["t"], np.zeros((1, 1)))


@pytest.mark.parametrize("name, parquet", [("a.csv", False), ("a.txt", False), ("a", False),
                                           ("a.PARQUET", True), ("a.parquet", True)])
def test_data_output_extensions_that_are_written(tmp_path, name, parquet):
    out = tmp_path / name
    write_table(out, ["t", "x"], np.array([[0.0, 1.5], [1.0, 2.5]]))
    head = out.read_bytes()[:4]
    assert (head == b"PAR1") == parquet
    if not parquet:
        assert out.read_text().splitlines()[0] == "t,x"


def test_dynamics_to_stdout_that_fails_part_way(tmp_path, capfd):
    """--out -: the chunks before a bad sample have been sent; the error (exit 1) names the
    sample's line, and the help says so.  With a file name nothing is written."""
    p = Robot.paper().params
    m = _motion(p, n=20000, rate=1000.0)
    rows = np.column_stack([m.t, m.pose, m.pose_dot, m.pose_ddot])
    f = tmp_path / "m.csv"
    write_table(f, MOTION_COLUMNS, rows)
    lines = f.read_text().splitlines()
    lines[18001] = lines[18001].replace(lines[18001].split(",")[3], "nan", 1)
    f.write_text("\n".join(lines) + "\n")
    r = subprocess.run([sys.executable, "-m", "pp3rss", "dynamics", str(f), "--out", "-"],
                       capture_output=True, text=True)
    assert r.returncode == 1
    assert "line 18002" in r.stderr and "finite" in r.stderr
    sent = r.stdout.splitlines()
    assert sent[0].startswith("t,q_x") and 1 < len(sent) <= 18001
    assert main(["dynamics", str(f), "--out", str(tmp_path / "a.csv")]) == 1
    assert not (tmp_path / "a.csv").exists()
    capfd.readouterr()
    with pytest.raises(SystemExit) as e:          # the help in-process (no interpreter start)
        main(["dynamics", "--help"])
    assert e.value.code == 0
    assert "standard output cannot be taken back" in " ".join(capfd.readouterr().out.split())


@pytest.mark.parametrize("robot_file", ["example_rig.toml", "example_drives.toml"])
def test_check_in_chunks_equals_the_whole_motion(tmp_path, robot_file):
    """check() in pieces of 37 samples (CheckAccumulator) gives the result of one piece: the
    same violations (first and worst samples, values), usage, checked limits and undefined
    samples; RMS values and the motors' thermal point to round-off (sums split across the
    pieces).  The motion leaves the workspace for a while (unreachable and undefined samples,
    the RMS over the defined intervals only) and exceeds accelerations and forces."""
    import os

    import pp3rss
    robot = Robot.from_toml(os.path.join(os.path.dirname(pp3rss.__file__), "data", robot_file))
    from pp3rss.rig import check
    m = _motion(robot.params, n=500, seed=12)
    m.pose_ddot[200:230] *= 60.0
    m.pose[300:320, 2] += 0.5                                  # out of reach for a while
    whole = check(robot, m, rows=10 ** 9)
    parts = check(robot, m, rows=37)
    assert not whole.feasible and whole.undefined == 20
    kinds = {v.limit for v in whole.violations}
    assert "reach" in kinds and ({"accel", "force", "torque", "motor_peak"} & kinds)
    assert parts.checked == whole.checked and parts.undefined == whole.undefined
    assert len(parts.violations) == len(whole.violations)
    for a, b in zip(parts.violations, whole.violations):
        assert (a.limit, a.item, a.first_t, a.first_sample, a.worst_t) == \
            (b.limit, b.item, b.first_t, b.first_sample, b.worst_t)
        assert a.worst_value == pytest.approx(b.worst_value, rel=1e-12)
        assert a.limit_value == pytest.approx(b.limit_value, rel=1e-12)
    assert parts.usage.keys() == whole.usage.keys()
    for key in whole.usage:
        assert parts.usage[key] == pytest.approx(whole.usage[key], rel=1e-12)
    # pieces as a file reader gives them
    from pp3rss.io import iter_motion
    f = tmp_path / "m.csv"
    pio.write_motion(f, m)
    res = check(robot, iter_motion(f, rows=53))
    assert [(v.limit, v.item, v.first_sample, v.worst_t) for v in res.violations] == \
        [(v.limit, v.item, v.first_sample, v.worst_t) for v in whole.violations]


def test_check_rms_integrates_the_defined_intervals_only():
    """The RMS limits of a motion with undefined samples (out of reach for a while): int Q^2 dt
    by the trapezoidal rule over the intervals whose two ends are defined, over their total
    duration, by a plain loop over the intervals with the numpy reference's Q; in one piece,
    in pieces of 37 samples (intervals across pieces) and with the undefined run starting a
    piece (rows=100)."""
    from pp3rss.rig import check, example_robot
    robot = example_robot()
    m = _motion(robot.params, n=500, seed=12)
    m.pose[300:320, 2] += 0.5                                  # out of reach: undefined
    defined = np.ones(500, bool)
    defined[300:320] = False
    Q = np.full((500, 6), np.nan)
    Q[defined] = robot.inverse_dynamics(m.pose[defined], m.pose_dot[defined],
                                        m.pose_ddot[defined], backend="numpy")
    total, span = np.zeros(6), 0.0
    for j in range(499):
        if defined[j] and defined[j + 1]:
            dt = m.t[j + 1] - m.t[j]
            total += 0.5 * dt * (Q[j] ** 2 + Q[j + 1] ** 2)
            span += dt
    rms = np.sqrt(total / span)
    lim = robot.params.limits
    assert all(lim.actuator(j) is not None for j in range(6))
    for rows in (10 ** 9, 37, 100):
        res = check(robot, m, rows=rows)
        assert res.undefined == 20
        for j, act in enumerate(("q_x", "q_y", "q_z", "theta1", "theta2", "theta3")):
            name = "force_rms" if j < 3 else "torque_rms"
            got = res.usage[(name, act)] * lim.actuator(j)[name]
            assert got == pytest.approx(rms[j], rel=1e-12), (rows, act)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_check_reductions_compiled_equal_their_numpy_reference(seed):
    """fast.reduce's one-pass reductions equal the numpy reductions of CheckAccumulator
    exactly: first sample beyond the limit, worst sample (the first of ties), used fraction
    (NaN propagated, +inf for a zero measured value), undefined samples left out (no
    configuration; every sample undefined in the last case)."""
    from types import SimpleNamespace

    from pp3rss import fast
    from pp3rss.rig import example_robot
    from pp3rss.rig.feasibility import ACTUATORS, CheckAccumulator
    rng = np.random.default_rng(seed)
    n, k = 257, 9
    margin = np.round(rng.normal(0.3, 0.3, (n, k)), 2)      # ties at the minimum
    value = rng.uniform(0.0, 2.0, (n, k))
    value[5, 1] = 0.0                                          # limit / 0: inf
    limit = rng.uniform(0.5, 1.0, (n, k))
    limit[7, 2], value[7, 2] = 0.0, 0.0                        # 0 / 0: NaN
    closed = rng.random(n) > (0.3 if seed < 2 else 2.0)        # seed 2: nothing closes
    acc = CheckAccumulator(example_robot())
    acc._need = rng.random(k) > 0.5
    acc._need[:3] = [True, True, False]
    acc._ratio = np.zeros(k, bool)
    acc._ratio[[1, 2, 4]] = True
    ev = SimpleNamespace(margin=margin, value=value, limit=limit, scale=rng.uniform(0.5, 2, k),
                         names=[("x", str(c)) for c in range(k)])
    want = acc._admissibility_numpy(ev, closed)
    first, worst = np.empty(k, np.int64), np.empty(k, np.int64)
    used, any_used = np.empty(k), np.empty(k, bool)
    fast.reduce.column_extremes(margin, value, limit, closed, acc._need, acc._ratio,
                                ev.scale, first, worst, used, any_used)
    np.testing.assert_array_equal(first, want[0])
    np.testing.assert_array_equal(any_used, want[3])
    d = any_used
    np.testing.assert_array_equal(used[d], want[2][d])         # NaN == NaN here
    np.testing.assert_array_equal(worst, want[1])
    assert np.any(first >= 0) and (seed == 2 or np.isnan(used).any())
    # the per-sample actuator limits
    ok = rng.random(n) > (0.2 if seed < 2 else 2.0)
    qd, qdd, Q = (np.where(ok[:, None], rng.normal(0, s, (n, 6)), np.nan) for s in (1, 5, 50))
    Q[np.flatnonzero(ok)[3:5], 2] = 1e3                          # a tie at the peak
    lims = np.where(rng.random((6, 4)) > 0.3, rng.uniform(0.5, 60, (6, 4)), np.nan)
    lims[2, 2] = 500.0
    series = {}
    for j, act in enumerate(ACTUATORS):
        eff = "force" if j < 3 else "torque"
        for s, (name, v) in enumerate((("speed", qd[:, j]), ("accel", qdd[:, j]),
                                       (eff, Q[:, j]), ("power", Q[:, j] * qd[:, j]))):
            if not np.isnan(lims[j, s]):
                series[(name, act)] = (np.abs(v), float(lims[j, s]))
    want = acc._series_numpy(SimpleNamespace(series=series))
    got = [np.empty((6, 4), np.int64), np.empty((6, 4), np.int64), np.empty((6, 4))]
    fast.reduce.series_extremes(qd, qdd, Q, ok, lims, *got)
    given = ~np.isnan(lims)
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g[given], w[given])
    assert (got[0][given] >= 0).any() == (seed < 2)


def test_pieces_computed_ahead_in_threads_give_the_sequential_result():
    """check and the actuator pieces computed several at a time (pipeline.ahead, threads)
    equal the one-thread result exactly, in order; an error of a piece is raised at that
    piece, an error of the reader after the pieces before it; a consumer that stops early
    leaves no thread behind."""
    import threading

    from pp3rss.pipeline import ahead, iter_actuators, pieces_of
    from pp3rss.rig import check, example_robot
    robot = example_robot()
    m = _motion(robot.params, n=600, seed=5)
    m.pose_ddot[100:140] *= 50.0
    m.pose[400:420, 2] += 0.5                                  # unreachable for a while
    one, three = check(robot, m, rows=37, workers=1), check(robot, m, rows=37, workers=3)
    assert one.violations and one.undefined == 20
    assert [v.to_dict() for v in one.violations] == [v.to_dict() for v in three.violations]
    assert one.usage == three.usage and one.checked == three.checked
    good = _motion(robot.params, n=600, seed=5)
    a = [x for _, x in iter_actuators(robot, pieces_of(good, 53), workers=1)]
    b = [x for _, x in iter_actuators(robot, pieces_of(good, 53), workers=3)]
    for x, y in zip(a, b, strict=True):
        for k in ("t", "q", "qdot", "qddot", "Q"):
            np.testing.assert_array_equal(getattr(x, k), getattr(y, k))
    assert np.abs(np.diff(np.concatenate([x.q for x in b])[:, 3:6], axis=0)).max() < 0.5

    def items():
        yield from range(5)
        raise ValueError("reader broke")

    def fn(i):
        if i == 3:
            raise KeyError(i)
        return 10 * i

    got = []
    with pytest.raises(ValueError, match="reader broke"):
        for i, result in ahead(items(), fn, 2):
            try:
                got.append(result())
            except KeyError:
                got.append("bad")
    assert got == [0, 10, 20, "bad", 40]
    gen = ahead(iter(range(100)), fn, 2)
    next(gen)
    gen.close()
    assert not [t for t in threading.enumerate() if t.name.startswith("pp3rss-piece")]
