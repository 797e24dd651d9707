"""Command line: the pipelines work, and bad input gives one clean line and a non-zero exit."""
import subprocess
import sys

import numpy as np
import pytest

from pp3rss import Robot
from pp3rss.cli import main
from pp3rss.io import read_actuators, read_motion, write_motion, write_table, POSE_COLUMNS
from pp3rss.motions import test_motion


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_motion_then_dynamics(tmp_path, capsys):
    m, a = tmp_path / "surge.csv", tmp_path / "act.csv"
    assert run(capsys, "motion", "surge", "--rate", 500, "--out", m)[0] == 0
    code, out, err = run(capsys, "dynamics", m, "--out", a)
    assert code == 0, err
    d = read_actuators(a)
    robot = Robot.paper()
    assert np.abs(d["Q"][:, 0]).max() == pytest.approx(robot.params.total_mass * 1.0, rel=1e-12)
    assert np.abs(d["Q"][:, 1]).max() < 1e-9
    mo = read_motion(m)
    np.testing.assert_allclose(d["Q"], robot.inverse_dynamics(mo.pose, mo.pose_dot, mo.pose_ddot),
                               rtol=0, atol=1e-12 * np.abs(d["Q"]).max())


def test_yaw_angles_continuous_in_files(tmp_path, capsys):
    """Unlimited yaw: theta_i follow yaw without 2 pi jumps through the whole pipeline."""
    t = np.linspace(0, 4, 801)
    pose = np.tile([0, 0, 0.5, 0, 0, 0.0], (t.size, 1))
    pose[:, 5] = 2.5 * t              # 10 rad: more than one and a half turns
    pd = np.zeros_like(pose)
    pd[:, 5] = 2.5
    m = tmp_path / "spin.csv"
    from pp3rss.motions import Motion
    write_motion(m, Motion(t, pose, pd, np.zeros_like(pose)))
    assert run(capsys, "dynamics", m, "--out", tmp_path / "a.csv")[0] == 0
    th = read_actuators(tmp_path / "a.csv")["q"][:, 3:]
    np.testing.assert_allclose(th - th[0], np.tile(pose[:, 5:6], 3), atol=1e-12)


def test_motion_file_without_rates_warns(tmp_path, capsys):
    m = test_motion("heave", [0, 0, 0.5, 0, 0, 0], rate=200)
    f = tmp_path / "pos.csv"
    write_table(f, ["t"] + POSE_COLUMNS, np.column_stack([m.t, m.pose]))
    code, _, err = run(capsys, "dynamics", f, "--out", tmp_path / "a.csv")
    assert code == 0
    assert "warning" in err and "finite differences" in err


def test_ik_fk_single_pose(capsys):
    code, out, _ = run(capsys, "ik", "--pose", 0.01, 0, 0.5, 2, 1, 30, "--deg")
    assert code == 0 and "theta1" in out
    q = Robot.paper().inverse_kinematics(np.array([0.01, 0, 0.5, *np.radians([2, 1, 30])]))
    th = [float(v) for v in out.splitlines()[1].split(":")[1].split()]
    np.testing.assert_allclose(np.radians(th), q[3:], atol=1e-8)
    code, out, _ = run(capsys, "fk", "--q", *q[:3], *np.degrees(q[3:]), "--deg", "--guess",
                       0, 0, 0.5, 0, 0, 25)
    assert code == 0
    ang = [float(v) for v in out.splitlines()[1].split(":")[1].split()]
    np.testing.assert_allclose(ang, [2, 1, 30], atol=1e-6)


def test_ik_fk_files_round_trip(tmp_path, capsys):
    m = tmp_path / "m.csv"
    assert run(capsys, "motion", "pitch", "--rate", 200, "--out", m)[0] == 0
    assert run(capsys, "ik", m, "--out", tmp_path / "j.csv")[0] == 0
    assert run(capsys, "fk", tmp_path / "j.csv", "--out", tmp_path / "back.csv")[0] == 0
    a, b = read_motion(m), read_motion(tmp_path / "back.csv")
    np.testing.assert_allclose(b.pose, a.pose, atol=1e-11)
    np.testing.assert_allclose(b.pose_dot, a.pose_dot, atol=1e-9)
    np.testing.assert_allclose(b.pose_ddot, a.pose_ddot, atol=1e-8)


def _motion_file(tmp_path, pose_edit):
    m = test_motion("surge", [0, 0, 0.5, 0, 0, 0], rate=100)
    pose_edit(m)
    f = tmp_path / "m.csv"
    write_motion(f, m)
    return f


def test_unreachable_sample_named(tmp_path, capsys):
    def edit(m):
        m.pose[7, 2] = 2.0
    f = _motion_file(tmp_path, edit)
    out = tmp_path / "a.csv"
    out.write_text("keep me\n")
    code, _, err = run(capsys, "dynamics", f, "--out", out)
    assert code == 1
    assert err.startswith(f"pp3rss: error: {f}: unreachable pose: sample 7 (t = 0.07 s) "
                          "(leg 1, 2, 3)")
    assert err.count("\n") == 1
    assert out.read_text() == "keep me\n"


def test_singular_sample_named(tmp_path, capsys):
    # the height at which legs 1-3 are stretched to the border of reachability (type I)
    robot = Robot.paper()
    from scipy.optimize import brentq
    z = brentq(lambda z: robot.reach_margin([0, 0, z, 0, 0, 0])[0], 0.5, 0.9)

    def edit(m):
        m.pose[5, 2] = z - 1e-12
    f = _motion_file(tmp_path, edit)
    code, _, err = run(capsys, "dynamics", f, "--out", tmp_path / "a.csv")
    assert code == 1
    assert "too close to a singularity at sample 5 (t = 0.05 s): type I" in err
    assert not (tmp_path / "a.csv").exists()


def test_bad_robot_file(tmp_path, capsys):
    r = tmp_path / "r.toml"
    r.write_text(Robot.paper().params.to_toml().replace("mass = 10.0", "mass = -1.0"))
    code, _, err = run(capsys, "motion", "yaw", "--robot", r, "--out", tmp_path / "m.csv")
    assert code == 1 and "r.toml: key 'inertia.platform.mass': must be > 0" in err


def test_unknown_motion(tmp_path, capsys):
    code, _, err = run(capsys, "motion", "spin", "--out", tmp_path / "m.csv")
    assert code == 1 and "unknown motion 'spin'" in err


def test_no_traceback_from_a_real_process(tmp_path):
    """The installed entry point: one line on stderr, exit status 1, no traceback."""
    f = tmp_path / "m.csv"
    f.write_text("t,x,y,z,roll,pitch,yaw\n0,0,0,0.5,0,0,0\n0.1,0,0,0.5,0,0,x\n")
    r = subprocess.run([sys.executable, "-m", "pp3rss", "dynamics", str(f), "--out",
                        str(tmp_path / "a.csv")], capture_output=True, text=True)
    assert r.returncode == 1
    assert "Traceback" not in r.stderr
    assert r.stderr.strip() == (f"pp3rss: error: {f}: line 3 (t = 0.1 s), column 'yaw': "
                                "not a number: 'x'")


def test_help_explains_units(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    out = capsys.readouterr().out
    assert e.value.code == 0
    for word in ("ZYX", "[m]", "[rad]", "[N m]", "radians", "motion", "dynamics"):
        assert word in out
    for cmd in ("motion", "dynamics", "ik", "fk"):
        with pytest.raises(SystemExit):
            main([cmd, "--help"])
        assert "Euler" in capsys.readouterr().out


def test_every_option_has_help_and_shows_its_default():
    """Issue 21, item 11: every option of every command has a help text (report --rate had
    none) and, where it has a default (not None or a flag), its help shows it (vehicle
    --help showed none: its defaults depend on the drive, so its description lists them);
    the DOF aliases of --move are listed."""
    import argparse

    from pp3rss.cli import build_parser
    top = build_parser()
    sub = next(a for a in top._actions if isinstance(a, argparse._SubParsersAction))
    missing, silent = [], []
    for name, parser in sub.choices.items():
        for a in parser._actions:
            if not a.option_strings or a.help == argparse.SUPPRESS or "-h" in a.option_strings:
                continue
            if not a.help:
                missing.append(f"{name} {a.option_strings[0]}")
                continue
            d = a.default
            if d is not None and not isinstance(d, bool) and "default" not in \
                    parser.formatter_class(name)._get_help_string(a):
                silent.append(f"{name} {a.option_strings[0]}")
    assert missing == [] and silent == []
    vehicle = sub.choices["vehicle"].format_help()
    assert "braking: from speed m/s" in vehicle and "(defaults: duration 12, speed 20" in vehicle
    assert "--rate HZ             sample rate [Hz] of the Table 1 motions (default: 1000.0)" \
        in " ".join(sub.choices["report"].format_help().split("\n")).replace("  ", " ") or \
        "sample rate [Hz] of the Table 1" in sub.choices["report"].format_help()
    assert "surge sway heave are x y z" in " ".join(sub.choices["motion"].format_help().split())


def test_fk_file_without_rates_warns(tmp_path, capsys):
    from pp3rss.io import write_joints
    robot = Robot.paper()
    m = test_motion("roll", robot.home, rate=200)
    q = robot.inverse_kinematics(m.pose, continuous=True)
    f = tmp_path / "j.csv"
    write_joints(f, m.t, q)
    code, _, err = run(capsys, "fk", f, "--out", tmp_path / "m.csv")
    assert code == 0
    assert f"pp3rss: warning: {f}: no joint rate columns" in err
    back = read_motion(tmp_path / "m.csv")
    np.testing.assert_allclose(back.pose, m.pose, atol=1e-11)


@pytest.mark.parametrize("argv, match", [
    (["motion", "yaw", "--rate", "0", "--out", "{d}/m.csv"], "sample rate must be a positive"),
    (["motion", "yaw", "--rate", "-5", "--out", "{d}/m.csv"], "sample rate must be a positive"),
    (["motion", "yaw", "--profile", "scurve", "--jerk", "inf", "--out", "{d}/m.csv"],
     "needs a finite jerk limit"),
    (["motion", "yaw", "--jerk", "30", "--out", "{d}/m.csv"],
     "jerk limit applies to the scurve profile only"),
    (["motion", "yaw", "--out", "{d}"], "is a directory"),
    (["motion", "yaw", "--out", "{d}/no/such/m.csv"], "does not exist"),
    (["dynamics", "{d}/m.csv", "--singularity-tol", "nan", "--out", "{d}/a.csv"],
     "singularity tolerance must be a number"),
    (["fk", "--q", "0", "0", "0.5", "nan", "0", "0"], "--q: values must be finite"),
    (["simulate", "--forces", "{d}/a.csv", "--rtol", "0", "--out", "{d}/s.csv"],
     "rtol must be a positive number"),
    (["report", "--out", "{d}/m.csv", "--engine", "none"], "exists and is not a directory"),
    (["validate", "--engine", "pinocchio", "--json", "{d}/no/x.json"], "does not exist"),
])
def test_bad_requests_are_one_clean_line(tmp_path, capsys, argv, match):
    m = tmp_path / "m.csv"
    assert run(capsys, "motion", "surge", "--rate", 100, "--out", m)[0] == 0
    assert run(capsys, "dynamics", m, "--out", tmp_path / "a.csv")[0] == 0
    code, _, err = run(capsys, *[a.format(d=tmp_path) for a in argv])
    assert code == 1
    assert match in err and err.count("\n") == 1 and "Traceback" not in err


def test_fk_file_error_names_file_and_time(tmp_path, capsys):
    from pp3rss.io import write_joints
    robot = Robot.paper()
    m = test_motion("roll", robot.home, rate=100)
    q = robot.inverse_kinematics(m.pose, continuous=True)
    q[40, 2] = 3.0                                    # no pose has the piston this high
    f = tmp_path / "j.csv"
    write_joints(f, m.t, q)
    code, _, err = run(capsys, "fk", f, "--out", tmp_path / "m.csv")
    assert code == 1
    assert f"pp3rss: error: {f}: sample 40 (t = 0.4 s): forward kinematics failed" in err


def test_outputs_get_normal_permissions(tmp_path, capsys):
    import os
    old = os.umask(0o022)
    try:
        assert run(capsys, "motion", "heave", "--rate", 50, "--out", tmp_path / "m.csv")[0] == 0
    finally:
        os.umask(old)
    assert (tmp_path / "m.csv").stat().st_mode & 0o777 == 0o644


# --- issue 8: defects 1, 6 and 12 ------------------------------------------------------------------

def _value_line(out, label):
    line = next(ln for ln in out.splitlines() if ln.startswith(label))
    return [float(v) for v in line.split(":", 1)[1].split()[:3]]


def test_ik_prints_the_measures_of_the_chosen_working_mode(capsys):
    """`ik --pose ... --branches -1 1 1` prints that mode's singularity measures (it printed the
    robot's own mode's) and says what the condition number is of."""
    robot = Robot.paper()
    pose = [0.01, 0.0, 0.5, 0.02, 0.01, 0.3]
    for branches in ([-1, 1, 1], [1, 1, 1]):
        code, out, _ = run(capsys, "ik", "--pose", *pose, "--branches", *branches)
        assert code == 0
        m = robot.singularity_measures(np.array(pose), branches=branches)
        np.testing.assert_allclose(_value_line(out, "type I"), m["type1"], rtol=1e-3)
        assert "cond(W^-1 diag(k_i))" in out and "not of J" in out
    m_own = robot.singularity_measures(np.array(pose))
    m_other = robot.singularity_measures(np.array(pose), branches=[-1, 1, 1])
    assert abs(m_own["type1"][0] - m_other["type1"][0]) > 0.1   # the two modes differ there


def test_fk_and_simulate_at_large_yaw_without_guess(tmp_path, capsys):
    """fk and the dynamics | simulate round trip work for a motion that starts at 150 deg of yaw
    without --guess (defect 12); a failing fk says that --guess may help."""
    from pp3rss.motions import Motion
    from pp3rss.testing import smooth_motion
    robot = Robot.paper()
    pose0 = robot.home + np.array([0, 0, 0, 0.02, -0.03, np.radians(150)])
    q = robot.inverse_kinematics(pose0)
    code, out, _ = run(capsys, "fk", "--q", *q)
    assert code == 0
    np.testing.assert_allclose(_value_line(out, "roll pitch yaw"), pose0[3:], atol=1e-8)
    t = np.arange(0, 0.03 + 1e-12, 1e-3)
    pose, pd, pdd = smooth_motion(robot.params, t, seed=3)
    pose[:, 5] += np.radians(150)
    m = tmp_path / "m.csv"
    write_motion(m, Motion(t, pose, pd, pdd))
    assert run(capsys, "dynamics", m, "--out", tmp_path / "a.csv")[0] == 0
    code, _, err = run(capsys, "simulate", "--forces", tmp_path / "a.csv", "--out",
                       tmp_path / "s.csv")
    assert code == 0, err
    back = read_motion(tmp_path / "s.csv")
    assert np.abs(back.pose - pose).max() < 1e-6
    code, _, err = run(capsys, "fk", "--q", q[0], q[1], q[2] + 5.0, *q[3:])
    assert code == 1 and "--guess" in err and err.count("\n") == 1


def test_closed_pipe_ends_quietly(tmp_path):
    """`pp3rss motion yaw --out - | head -1`: no BrokenPipeError traceback (defect 6)."""
    r = subprocess.run(f"{sys.executable} -m pp3rss motion yaw --out - | head -1",
                       shell=True, capture_output=True, text=True)
    assert r.stdout.startswith("t,x,y,z,roll,pitch,yaw")
    assert r.stderr == "", r.stderr


@pytest.mark.parametrize("argv", [
    ["motion", "yaw", "--out", "-"],                 # more than a pipe holds: fails mid-write
    ["ik", "--pose", "0", "0", "0.5", "0", "0", "0"],    # a few lines: fail at the flush
    ["fk", "--q", "0", "0", "0", "0", "0", "0"],     # an error (status 1) on stderr
])
def test_program_exits_cleanly_when_the_reader_is_gone(argv):
    """The program (run(): a normal interpreter exit) with its standard output closed before it
    writes: exit status 141 (as SIGPIPE) or the command's own error status, no traceback, and
    no hang at exit (no thread or process of a command left)."""
    proc = subprocess.Popen([sys.executable, "-m", "pp3rss", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    code = proc.wait(timeout=120)
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert code in (141, 1), (code, err)
    assert code == 1 or err == "", err


def test_closed_pipe_exit_status(capsys, monkeypatch):
    """In-process: a BrokenPipeError while writing ends main with status 141 (as SIGPIPE) and
    prints nothing."""
    import io
    import os

    class Closed(io.StringIO):
        def write(self, s):
            raise BrokenPipeError(32, "Broken pipe")

        def fileno(self):
            return os.open(os.devnull, os.O_WRONLY)

        @property
        def buffer(self):        # the binary side that the CSV writer uses
            return self
    monkeypatch.setattr(sys, "stdout", Closed())
    assert main(["motion", "yaw", "--out", "-"]) == 141
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("argv, match", [
    (["motion", "yaw", "--rate", "1e12", "--out", "-"],
     "a sample rate of 1e+12 Hz over 2.886 s gives 2.89e+12 samples, more than the limit of "
     "10,000,000"),
    (["peaks", "--rate", "1e9"], "more than the limit of 10,000,000"),
])
def test_absurd_sizes_refused_up_front(capsys, argv, match):
    """--rate 1e12 used to end in a MemoryError traceback: refused before any allocation."""
    code, out, err = run(capsys, *argv)
    assert code == 1 and match in err and err.count("\n") == 1 and out == ""


def test_memory_error_is_one_clean_line(capsys, monkeypatch):
    from pp3rss.cli import core

    def huge(args):
        raise MemoryError
    monkeypatch.setattr(core, "cmd_peaks", huge)
    code, _, err = run(capsys, "peaks")
    assert code == 1 and err.startswith("pp3rss: error: out of memory") and err.count("\n") == 1
